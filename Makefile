# Two entry points for a fresh machine with Python 3.11 and pip:
#   make run    the main job: the simple-channel pipeline (simulate, detect, track, validate, report)
#   make test   the test suite
# Both create or refresh the virtual environment in .venv themselves.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# The CPU build of torch; override (make test TORCH=torch==2.14.1) on a GPU box.
TORCH  ?= torch==2.13.0

.PHONY: run test bench venv clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet "$(TORCH)"
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $@

venv: $(VENV)/.installed

run: venv
	$(PY) -m pipelines.simple_channel

test: venv
	$(PY) -m pytest -q

bench: venv
	$(PY) -m benchmarks.lbm

clean:
	rm -rf $(VENV) runs
