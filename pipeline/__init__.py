"""DVC stages and the ``reliocc`` command line: parse, load params, pick device and paths, call the library."""

import os as _os


def _pin_cpu_code_paths() -> None:
    """Make a stage's float results independent of the host, before torch, numpy or MKL load.

    The kernels torch runs (its own ATen kernels, oneDNN's convolutions, MKL's matrix products) are
    chosen at run time from the CPU's instruction set, and each choice rounds differently: on this
    project's machine a different path moves every head's ECE by 1e-11 to 1e-10 (docs/benchmarks.md,
    run to run), the size of the run-to-run differences once seen. So on an x86 host with AVX2 and FMA
    all three are pinned to AVX2 (what such a host picks anyway, so its results do not change), and
    MKL's and OpenMP's dynamic thread adjustment is off, as Intel's reproducibility conditions ask.
    A variable already set is kept (export another value to choose). The library reads none of them.
    """
    settings = {"MKL_DYNAMIC": "FALSE", "OMP_DYNAMIC": "FALSE"}
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as handle:
            flags = next((line.split(":", 1)[1].split() for line in handle if line.startswith("flags")), [])
    except OSError:
        flags = []
    if "avx2" in flags and "fma" in flags:
        settings.update(ATEN_CPU_CAPABILITY="avx2", ONEDNN_MAX_CPU_ISA="AVX2", MKL_CBWR="AVX2")
    for key, value in settings.items():
        _os.environ.setdefault(key, value)


_pin_cpu_code_paths()
