"""Run to run: evaluating the same weights on the same inputs in two separate processes gives byte-identical
metrics documents and per-scan states (every head: the network with an uncertainty, a calibrator on it),
under the environment the command line sets before torch loads (``pipeline._pin_cpu_code_paths``)."""

from __future__ import annotations

import ast
import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

_EVALUATE = """
import sys
sys.path.insert(0, {root!r})
import pipeline  # noqa: F401  (the command line's environment, before torch loads)
import torch
from pathlib import Path
from reliocc.atomic import write_json
from reliocc.engine.infer import run_evaluation
from reliocc.metrics.scan_states import write_states
from tests.reliocc.fake_camera_batch import make_batch, small_model

torch.set_num_threads({threads})
out = Path(sys.argv[1])
model = small_model("reliocc", seed=3).eval()
loader = [make_batch(2, 3, seed=s) for s in range(3)]


class Temperature(torch.nn.Module):
    def forward(self, logits, *, features=None, depth=None):
        return torch.softmax(logits / 1.7, dim=1)


result = run_evaluation(model, loader, "cpu", calibrators={{"reliocc": None, "temps": Temperature()}},
                        uncertainty=True, metric_kwargs={{"ece_bins": 15, "prr_bins": 2000}}, state_prr_bins=200)
for head, metrics in result.metrics.items():
    write_json(out / f"{{head}}.json", metrics)
    write_states(out / f"{{head}}.npz", result.states[head])
"""


def _evaluate_in_a_process(folder: Path, threads: int) -> dict[str, str]:
    folder.mkdir(parents=True)
    code = _EVALUATE.format(root=str(ROOT), threads=threads)
    done = subprocess.run([sys.executable, "-c", code, str(folder)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.mark.slow
def test_two_processes_write_byte_identical_metrics_and_states(tmp_path: Path) -> None:
    first = _evaluate_in_a_process(tmp_path / "first", threads=2)
    second = _evaluate_in_a_process(tmp_path / "second", threads=2)
    assert set(first) == {"reliocc.json", "reliocc.npz", "temps.json", "temps.npz"}
    assert first == second


def _environment(preset: dict[str, str]) -> dict[str, str]:
    import os

    code = ("import os, sys; sys.path.insert(0, sys.argv[1]); import pipeline; "
            "print(repr({k: os.environ.get(k) for k in ('MKL_DYNAMIC', 'OMP_DYNAMIC', 'ATEN_CPU_CAPABILITY', "
            "'ONEDNN_MAX_CPU_ISA', 'MKL_CBWR')}))")
    env = {k: v for k, v in os.environ.items() if k not in ("MKL_DYNAMIC", "OMP_DYNAMIC", "ATEN_CPU_CAPABILITY",
                                                              "ONEDNN_MAX_CPU_ISA", "MKL_CBWR")}
    done = subprocess.run([sys.executable, "-c", code, str(ROOT)], env={**env, **preset}, capture_output=True,
                          text=True, check=True)
    return ast.literal_eval(done.stdout)


def test_the_command_line_pins_the_cpu_code_paths_and_keeps_a_users_choice() -> None:
    with open("/proc/cpuinfo") as handle:
        flags = next((line.split(":", 1)[1].split() for line in handle if line.startswith("flags")), [])
    pinned = _environment({})
    assert pinned["MKL_DYNAMIC"] == "FALSE" and pinned["OMP_DYNAMIC"] == "FALSE"
    if "avx2" in flags and "fma" in flags:
        assert (pinned["ATEN_CPU_CAPABILITY"], pinned["ONEDNN_MAX_CPU_ISA"], pinned["MKL_CBWR"]) == ("avx2", "AVX2", "AVX2")
    assert _environment({"ATEN_CPU_CAPABILITY": "default"})["ATEN_CPU_CAPABILITY"] == "default"
