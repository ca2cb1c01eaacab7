#!/usr/bin/env bash
# The whole DVC pipeline on configs/tiny.yaml, end to end, in a scratch copy of the repository:
# a real `dvc repro` from a fresh state, then a no-op `dvc repro`, then checks on the outputs.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
venv="${VENV:-$repo/.venv}"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
git -C "$repo" ls-files -z --cached --others --exclude-standard | (cd "$repo" && xargs -0 cp --parents -t "$scratch" 2>/dev/null || true)
cd "$scratch"
rm -rf reports dvc.lock
git init -q && git add -A && git -c user.email=ci@reliocc -c user.name=ci commit -qm scratch
cp configs/tiny.yaml params.yaml
export PATH="$venv/bin:$PATH"
export PYTHONPATH="$scratch"   # import this copy's code, not the editable install's
start=$(date +%s)
dvc repro
echo "tiny pipeline: first dvc repro took $(( $(date +%s) - start )) s"
start=$(date +%s)
dvc repro | tee /tmp/reliocc-noop.log
echo "tiny pipeline: no-op dvc repro took $(( $(date +%s) - start )) s"
if grep -q "Running stage" /tmp/reliocc-noop.log; then echo "no-op repro re-ran a stage" >&2; exit 1; fi
dvc plots show -o "$scratch/plots" > /dev/null
if grep -q "<script" "$scratch/plots/index.html"; then echo "dvc plots page loads scripts (not readable offline)" >&2; exit 1; fi
echo "tiny pipeline: dvc plots page has $(grep -c '<img' "$scratch/plots/index.html") images, no scripts"
python - <<'PY'
import json, pathlib
summary = json.loads(pathlib.Path("reports/summary.json").read_text())
readme = pathlib.Path("reports/README.md").read_text()
assert "baseline" in readme and "reliocc" in readme, "report tables lack the models"
print("tiny pipeline: report ok,", len(list(pathlib.Path("reports/metrics").rglob("*.json"))), "metrics files")
PY
