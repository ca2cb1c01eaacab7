# Two entry points for a fresh machine: `make repro` (the whole benchmark) and `make test`.
# Both create (or reuse) the virtual environment .venv; no shell activation is needed: every
# target runs with the venv's bin/ first on PATH (the DVC stages call `reliocc`).
#
# torch: the CPU build is installed first so that no multi-GB CUDA build is pulled in.
#   Here `pip install torch==2.13.0` resolves to a CPU wheel on disk. Elsewhere on a CPU-only
#   machine:  make TORCH_INDEX=https://download.pytorch.org/whl/cpu repro
#   GPU users: make TORCH_SPEC='torch==2.13.0' TORCH_INDEX=https://download.pytorch.org/whl/cu128 repro
#
# Profiles: `make repro PARAMS=configs/tiny.yaml` copies that file over params.yaml first (the
# README's tiny profile; `git checkout params.yaml` restores the default). An overlay that holds
# only the keys it changes is applied on top: `make repro PROFILE=configs/seeds.yaml` (comments kept).
VENV ?= .venv
VENV_BIN := $(abspath $(VENV))/bin
PY := $(VENV_BIN)/python
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=
PIP_TORCH_FLAGS := $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX),)
PARAMS ?=
PROFILE ?=
DVC_ARGS ?=
# Every recipe sees the venv first on PATH, whatever the calling shell has.
export PATH := $(VENV_BIN):$(PATH)
unexport VIRTUAL_ENV PYTHONPATH

.PHONY: setup repro test tiny dvc deps

$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(PIP_TORCH_FLAGS) "$(TORCH_SPEC)"
	$(PY) -m pip install -q -c constraints.txt -e ".[test]"
	touch $@

setup: $(VENV)/.installed

repro: $(VENV)/.installed
	$(if $(PARAMS),cp $(PARAMS) params.yaml,)
	$(if $(PROFILE),$(PY) -m pipeline.params.overlay $(PROFILE) params.yaml,)
	dvc repro $(DVC_ARGS)

test: $(VENV)/.installed
	python -m pytest -q

# Any dvc command with the venv on PATH, e.g. `make dvc DVC_ARGS="metrics show"`.
dvc: $(VENV)/.installed
	dvc $(DVC_ARGS)

# Rewrite dvc.yaml's code deps from the import graph (tools/dvc_deps.py; a test fails when they are out of date).
deps: $(VENV)/.installed
	python -m tools.dvc_deps

# The README's `make repro` on configs/tiny.yaml in a scratch copy of the repository, from a
# shell without the venv on PATH (what CI runs besides the tests).
tiny:
	bash .ci/tiny_pipeline.sh
