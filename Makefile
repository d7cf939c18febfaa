# Two entry points for a fresh machine with Python 3.11 and pip:
#   make run    the main job: the simple-channel pipeline (simulate, detect, track, validate, report)
#   make test   the test suite
# Both create or refresh the virtual environment in .venv themselves.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# The CPU build of torch; override (make test TORCH=torch==2.14.1) on a GPU box.
TORCH  ?= torch==2.13.0
# TrackEval's metric classes; its metadata asks for opencv-python (libGL), which they never use
TRACKEVAL ?= trackeval==1.3.0

.PHONY: run test lint format docs bench bench-peer peer-venv venv clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet "$(TORCH)"
	$(PY) -m pip install --quiet -e ".[dev]"
	$(PY) -m pip install --quiet --no-deps "$(TRACKEVAL)"
	@# a venv made before the switch to the headless OpenCV: both builds share the cv2 folder
	@if $(PY) -m pip show --quiet opencv-python >/dev/null 2>&1; then \
		$(PY) -m pip uninstall --quiet -y opencv-python && \
		$(PY) -m pip install --quiet --force-reinstall --no-deps opencv-python-headless; fi
	touch $@

venv: $(VENV)/.installed

run: venv
	$(PY) -m pipelines.simple_channel

test: venv peer-venv
	$(PY) -m pytest -q

lint: venv
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

format: venv
	$(PY) -m ruff check --fix .
	$(PY) -m ruff format .

# the API reference from the docstrings (pdoc), warnings as errors; tests/test_api_docs.py builds it too
API_MODULES := lbtrack pipelines.tables
docs: venv
	$(PY) -W error -m pdoc --docformat numpy --no-show-source $(API_MODULES) -o docs/api
	@echo "API reference: docs/api/index.html"

bench: venv
	$(PY) -m benchmarks.lbm

# lbmpy, the speed peer, in its own venv: lbmpy 1.3.7 pins sympy <= 1.12.1, older than torch needs
PEER_VENV := .peer-venv
$(PEER_VENV)/.installed: benchmarks/peer-requirements.txt
	$(PYTHON) -m venv $(PEER_VENV)
	$(PEER_VENV)/bin/python -m pip install --quiet -r benchmarks/peer-requirements.txt
	touch $@

peer-venv: $(PEER_VENV)/.installed

bench-peer: venv peer-venv
	$(PY) -m benchmarks.lbm --peer lbmpy --workloads simple tapered

clean:
	rm -rf $(VENV) runs
