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
# SemanticKITTI-C of the tiny world (issue: SemanticKITTI-C): written with two processes, rebuilt from its
# records alone, byte for byte, and verified.
newcomer .venv/bin/reliocc corrupt tree data/dataset "$scratch/skc" --condition clean --condition fog-strong \
  --condition frame_drop-strong --jobs 2 --params params.yaml
newcomer .venv/bin/reliocc corrupt replay "$scratch/skc/fog-strong/records.json" --root data/dataset --out "$scratch/skc-replay"
diff -r "$scratch/skc/fog-strong" "$scratch/skc-replay" > /dev/null || { echo "replay differs from the tree" >&2; exit 1; }
for condition in clean fog-strong frame_drop-strong; do
  newcomer .venv/bin/reliocc corrupt verify "$scratch/skc/$condition" --root data/dataset
done
# Minimal deps (issue: architecture round 2): an edit reaches exactly the stages that run its code.
stages_after() {  # the stages `dvc repro --dry` would run after the edit "$@" (then undone)
  "$@"
  newcomer make dvc DVC_ARGS="repro --dry" | sed -n "s/^Running stage '\(.*\)':$/\1/p" | sort
  git checkout -q -- corruptions reliocc
}
fog=$(stages_after sh -c 'echo "# an edit" >> corruptions/fog.py')
echo "tiny pipeline: after an edit to corruptions/fog.py: $(echo $fog | tr '\n' ' ')"
if echo "$fog" | grep -v -e '^condition@fog-' -e '^evaluate@fog-' -e '^external@.*-fog-' -e '^report$' | grep -q .; then
  echo "an edit to corruptions/fog.py re-runs other stages" >&2; exit 1; fi
echo "$fog" | grep -q '^condition@fog-strong$' || { echo "an edit to corruptions/fog.py does not re-run condition@fog-strong" >&2; exit 1; }
calibrator=$(stages_after sh -c 'echo "# an edit" >> reliocc/calibration/temps.py')
echo "tiny pipeline: after an edit to reliocc/calibration/temps.py: $(echo $calibrator | tr '\n' ' ')"
if echo "$calibrator" | grep -q -e '^train@' -e '^condition@' -e '^data$' -e '^stereo$' -e '^reference@'; then
  echo "an edit to a calibrator re-runs training, a condition, the data or the stereo stage" >&2; exit 1; fi
add_snow() {  # a condition the tiny profile does not evaluate, added to evaluate.conditions
  # ruamel's round trip (DVC's own YAML): PyYAML's safe_dump writes the sequence id '08' unquoted, which YAML 1.2
  # (DVC) reads as the integer 8, so data.splits would look changed and the data stage would re-run.
  .venv/bin/python -c "from ruamel.yaml import YAML; y = YAML(); p = y.load(open('params.yaml')); \
p['evaluate']['conditions']['snow-strong'] = {'corruption': 'snow', 'severity': 'strong'}; \
y.dump(p, open('params.yaml', 'w'))"
}
cp params.yaml "$scratch/params.tiny.yaml"
# `dvc status`, not `repro --dry`: a dry run stops at the first stage whose dependency an
# upstream stage has not written yet (treeverse/dvc#9021), here evaluate@snow-strong.
snow=$(add_snow; newcomer .venv/bin/dvc status --json \
  | .venv/bin/python -c "import json, sys; print('\n'.join(sorted(json.load(sys.stdin))))")
cp "$scratch/params.tiny.yaml" params.yaml
echo "tiny pipeline: adding snow-strong runs: $(echo $snow | tr '\n' ' ')"
if echo "$snow" | grep -q -e '^train' -e '^calibrate@' -e '^reference@' -e '^data$' -e '^stereo$'; then echo "adding a condition re-makes data, stereo, trainings or calibrators" >&2; exit 1; fi
echo "$snow" | grep -q '^condition@snow-strong$' || { echo "adding snow-strong does not run condition@snow-strong" >&2; exit 1; }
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
