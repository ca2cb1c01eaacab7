"""CI: the tiny pipeline's report holds every model and condition it was asked for (and every seed)."""

import argparse
import json
import pathlib

import yaml

parser = argparse.ArgumentParser()
parser.add_argument("--seeds", type=int, nargs="*", help="training seeds the metrics must hold (default: train.seeds)")
args = parser.parse_args()
params = yaml.safe_load(pathlib.Path("params.yaml").read_text())
summary = json.loads(pathlib.Path("reports/summary.json").read_text())
readme = pathlib.Path("reports/README.md").read_text()
models = [*params["evaluate"]["models"], *params["evaluate"]["calibrators"]]
missing = [m for m in models if m not in readme]
assert not missing, f"report tables lack {missing}"
seeds = args.seeds if args.seeds else params["train"]["seeds"]
for seed in seeds:
    for condition in params["evaluate"]["conditions"]:
        for model in models:
            path = pathlib.Path("reports/metrics") / condition / f"seed{seed}" / f"{model}.json"
            assert path.is_file(), f"missing {path}"
            assert (pathlib.Path("artifacts/states") / condition / f"seed{seed}" / f"{model}.npz").is_file(), f"no states for {path}"
attribution = params["report"]["attribution"]
for model in attribution["models"]:
    for condition in attribution["conditions"]:
        for variant in ("clean-stereo", "clean-images"):
            name = f"{condition}@{variant}"
            assert name in summary["variants"].get(model, {}), f"summary.json lacks the attribution run {model} / {name}"
external = [e["name"] for e in params["evaluate"].get("external", [])]
if external:
    section = readme.split("## External models beside ours", 1)[-1].split("\n## ", 1)[0]
    for name in external:
        assert f"(`{name}`)" in section, f"the report's external section lacks {name}"
        for condition in params["evaluate"]["conditions"]:
            assert name in summary["metrics"] and condition in summary["metrics"][name], f"summary lacks {name} / {condition}"
lidar = params["evaluate"].get("lidar", [])
for name in lidar:
    section = readme.split("## Camera vs LiDAR", 1)[-1].split("\n## ", 1)[0]
    assert f"| `{name}` | LiDAR |" in section, f"the report's camera-vs-LiDAR table lacks {name}"
    for seed in seeds:
        assert (pathlib.Path("reports/metrics/clean") / f"seed{seed}" / f"{name}.json").is_file(), f"no clean metrics of {name}"
resamples = params["calibrate"].get("resamples", 0)
if resamples and params["evaluate"]["calibrators"]:
    spread = summary["calibrator_spread"]
    assert spread["resamples"] == resamples, f"summary.json's calibrator spread has {spread['resamples']} resamples"
    assert "## How much a calibrator depends on its calib data" in readme, "the report lacks the calibrator spread"
files = list(pathlib.Path("reports/metrics").rglob("*.json"))
print(f"tiny pipeline: report ok, {len(files)} metrics files, {len(models)} models x {len(seeds)} seed(s) "
      f"and {len(external)} external model(s) in the tables")
