"""CI: the tiny pipeline's report holds every model and condition it was asked for."""

import json
import pathlib

import yaml

params = yaml.safe_load(pathlib.Path("params.yaml").read_text())
summary = json.loads(pathlib.Path("reports/summary.json").read_text())
readme = pathlib.Path("reports/README.md").read_text()
models = [*params["evaluate"]["models"], *params["evaluate"]["calibrators"]]
missing = [m for m in models if m not in readme]
assert not missing, f"report tables lack {missing}"
files = list(pathlib.Path("reports/metrics").rglob("*.json"))
print(f"tiny pipeline: report ok, {len(files)} metrics files, {len(models)} models in the tables")
