"""Fitting and inference time of every offline calibrator, with the params.yaml settings.

Synthetic frozen outputs: N voxels (default 10^6, about a default-profile calib split), C = 20,
D = ``models.architecture.feature_dim``; labels drawn from softmax(u), logits z = T_true * u
(an overconfident network, T_true = 2), so each fit's answer is known. For each method it prints,
side by side in one run (cells timed round-robin, medians over ``--repeats``):

- ``fit s`` / ``fit cpu s``: wall and process-CPU seconds of ``fit`` with ``calibrate.steps`` x
  ``calibrate.batch_size`` on ``calibrate.fit_threads`` threads (the frozen network's pass is not
  included); on one thread, CPU seconds are what an unloaded core would take;
- ``1/T eff``: the fitted mean factor on the logits (1 / T_true = 0.5 is the answer);
- ``NLL gap``: calibrated minus true NLL over all N voxels (0 is perfect; uncalibrated shown first);
- ``apply ms``: one forward over a model-grid scan (128 x 128 x 16 = 262,144 voxels) vs plain softmax.

Run: ``.venv/bin/python benchmarks/bench_calibration.py [--voxels N] [--repeats R] [--params P]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params  # noqa: E402
from pipeline.params.calibration import CalibrateParams  # noqa: E402
from pipeline.params.calibration import ModelsParams  # noqa: E402
from reliocc.calibration.fitting import fit_calibrator  # noqa: E402
from reliocc.calibration.registry import CALIBRATORS, CONFIG_SECTIONS, build_calibrator  # noqa: E402
from reliocc.models.outputs import VoxelOutputs  # noqa: E402
from reliocc.seeds import torch_generator  # noqa: E402
from tests.reliocc.calibration_case import known_temperature_case  # noqa: E402

C = 20
T_TRUE = 2.0
SCAN_VOXELS = 128 * 128 * 16


def mean_inverse_temperature(cal, outputs: VoxelOutputs) -> float:
    with torch.no_grad():
        if cal.name in ("temps", "metac"):
            return float(1.0 / cal.temperature)
        if cal.name == "depts":
            return float((1.0 / cal.temperature(outputs.logits, outputs.depth)).mean())
        if cal.name == "diris":
            return float(torch.diagonal(cal.weight).mean())
        sigma = cal.sigma(outputs.features)
        return float((cal.diag_weight[None, :] / cal.temperature(sigma)[:, None]).mean())


def nll(probs: torch.Tensor, labels: torch.Tensor) -> float:
    return float(-probs.gather(1, labels[:, None]).clamp_min(1e-30).log().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voxels", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    args = parser.parse_args()
    p = load_params(args.params, models=ModelsParams, calibrate=CalibrateParams)
    s = p.calibrate.fit
    d = p.models.architecture.feature_dim
    torch.set_num_threads(p.calibrate.fit_threads)
    outputs, head, true_probs = known_temperature_case(args.voxels, T_TRUE, num_classes=C, feature_dim=d, weight_scale=0.5)
    truth = nll(true_probs, outputs.labels)
    raw = nll(outputs.logits.softmax(-1), outputs.labels)
    scan = VoxelOutputs(logits=outputs.logits[:SCAN_VOXELS], features=outputs.features[:SCAN_VOXELS],
                        labels=outputs.labels[:SCAN_VOXELS], depth=outputs.depth[:SCAN_VOXELS])
    print(f"{args.voxels} voxels, C={C}, D={d}, T_true={T_TRUE}; {s.steps} steps x {s.batch_size} voxels, "
          f"lr {s.lr}, {p.calibrate.fit_threads} thread(s); uncalibrated NLL gap {raw - truth:+.4f}")
    fit_times: dict[str, list[float]] = {m: [] for m in CALIBRATORS}
    fit_cpu: dict[str, list[float]] = {m: [] for m in CALIBRATORS}
    apply_times: dict[str, list[float]] = {m: [] for m in ["softmax", *CALIBRATORS]}
    fitted = {}
    for _ in range(args.repeats):
        t = time.perf_counter()
        torch.softmax(scan.logits, dim=-1)
        apply_times["softmax"].append(time.perf_counter() - t)
        for name in CALIBRATORS:
            cal = build_calibrator(name, getattr(p.models.offline, CONFIG_SECTIONS[name]), C, d)
            t, c = time.perf_counter(), time.process_time()
            fit_calibrator(cal, outputs, head=head, epochs=s.steps, max_steps=s.steps, lr=s.lr, batch_size=s.batch_size,
                           weight_decay=s.weight_decay, generator=torch_generator(s.seed, "calibrate", name))
            fit_times[name].append(time.perf_counter() - t)
            fit_cpu[name].append(time.process_time() - c)
            fitted[name] = cal
            with torch.no_grad():
                t = time.perf_counter()
                cal(scan.logits, features=scan.features, depth=scan.depth)
                apply_times[name].append(time.perf_counter() - t)
    base = statistics.median(apply_times["softmax"]) * 1e3
    print(f"{'method':18s} {'fit s':>7s} {'fit cpu s':>9s} {'1/T eff':>8s} {'NLL gap':>8s} {'apply ms':>9s}  (softmax {base:.1f} ms)")
    for name, cal in fitted.items():
        with torch.no_grad():
            probs = torch.cat([cal(outputs.logits[i:i + SCAN_VOXELS], features=outputs.features[i:i + SCAN_VOXELS],
                                   depth=outputs.depth[i:i + SCAN_VOXELS]) for i in range(0, len(outputs), SCAN_VOXELS)])
        print(f"{name:18s} {statistics.median(fit_times[name]):7.2f} {statistics.median(fit_cpu[name]):9.2f} {mean_inverse_temperature(cal, outputs):8.3f} "
              f"{nll(probs, outputs.labels) - truth:+8.4f} {statistics.median(apply_times[name]) * 1e3:9.1f}")


if __name__ == "__main__":
    main()
