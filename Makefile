# Two entry points for a fresh machine: `make repro` (the whole benchmark) and `make test`.
# Both create (or reuse) the virtual environment .venv.
#
# torch: the CPU build is installed first so that no multi-GB CUDA build is pulled in.
#   Here `pip install torch==2.13.0` resolves to a CPU wheel on disk. Elsewhere on a CPU-only
#   machine:  make TORCH_INDEX=https://download.pytorch.org/whl/cpu repro
#   GPU users: make TORCH_SPEC='torch==2.13.0' TORCH_INDEX=https://download.pytorch.org/whl/cu128 repro
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX ?=
PIP_TORCH_FLAGS := $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX),)

.PHONY: setup repro test tiny

$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(PIP_TORCH_FLAGS) "$(TORCH_SPEC)"
	$(PY) -m pip install -q -c constraints.txt -e ".[test]"
	touch $@

setup: $(VENV)/.installed

repro: $(VENV)/.installed
	$(VENV)/bin/dvc repro

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -q

# The whole pipeline on configs/tiny.yaml in a scratch copy of the repo (what CI runs besides the tests).
tiny: $(VENV)/.installed
	bash .ci/tiny_pipeline.sh
