#!/usr/bin/env bash
# The README's main command as a newcomer runs it, on the tiny profile: a scratch copy of the
# repository (tracked + untracked-but-not-ignored files), a shell WITHOUT any virtual environment
# on PATH, `make repro PARAMS=configs/tiny.yaml` (creates its own .venv, then `dvc repro`), a
# second `make repro` that must run no stage, then checks on the outputs. ~5 min on 2 cores.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
git -C "$repo" ls-files -z --cached --others --exclude-standard \
  | (cd "$repo" && xargs -0 cp --parents -t "$scratch" 2>/dev/null || true)
cd "$scratch"
rm -rf reports dvc.lock
git init -q && git add -A && git -c user.email=ci@reliocc -c user.name=ci commit -qm scratch
# A clean shell: no venv on PATH, no VIRTUAL_ENV, no PYTHONPATH (what a newcomer's shell has).
clean_path=$(echo "$PATH" | tr ':' '\n' | grep -v -e '/\.venv/' -e 'virtualenv' | paste -sd: -)
newcomer() { env -u VIRTUAL_ENV -u PYTHONPATH PATH="$clean_path" "$@"; }
if newcomer sh -c 'command -v reliocc' >/dev/null; then echo "reliocc is on the clean PATH: not a newcomer's shell" >&2; exit 1; fi
start=$(date +%s)
newcomer make repro PARAMS=configs/tiny.yaml
echo "tiny pipeline: first make repro (venv + dvc repro) took $(( $(date +%s) - start )) s"
start=$(date +%s)
newcomer make repro PARAMS=configs/tiny.yaml | tee "$scratch/noop.log"
echo "tiny pipeline: no-op make repro took $(( $(date +%s) - start )) s"
if grep -q "Running stage" "$scratch/noop.log"; then echo "no-op repro re-ran a stage" >&2; exit 1; fi
newcomer make dvc DVC_ARGS="plots show -o $scratch/plots" > /dev/null
if grep -q "<script" "$scratch/plots/index.html"; then echo "dvc plots page loads scripts (not readable offline)" >&2; exit 1; fi
echo "tiny pipeline: dvc plots page has $(grep -c '<img' "$scratch/plots/index.html") images, no scripts"
.venv/bin/python .ci/check_report.py
# Training seeds as a DVC experiment (issue: statistics): a second seed trains, calibrates and
# evaluates only what seed 1 adds (seed 0's results are re-used), and the report reads both.
start=$(date +%s)
newcomer make dvc DVC_ARGS="exp run -S 'train.seeds=[0,1]'" | tee "$scratch/seeds.log"
echo "tiny pipeline: dvc exp run with a second seed took $(( $(date +%s) - start )) s"
if grep -q "Running stage 'train@baseline-0'" "$scratch/seeds.log"; then echo "a new seed re-trained seed 0" >&2; exit 1; fi
.venv/bin/python .ci/check_report.py --seeds 0 1
