# Two commands on a fresh machine: `make run` (the main job) and `make test` (the suite).
PY ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test venv clean study

$(BIN)/python:
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) (Python 3.11 or 3.12)"; exit 2; }
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[ros,test,cluster]'
	@touch $(STAMP)

venv: $(STAMP)

# The main job: the paper's FC1 climbing turn through the ROS 2 graph (one process per node), recorded to bags/.
run: $(STAMP)
	$(BIN)/f18-sil launch paper-fc1-turn --bag-dir bags

test: $(STAMP)
	$(BIN)/python -m pytest -q

study: $(STAMP)
	$(BIN)/python scripts/reproduce_paper.py --overwrite

clean:
	rm -rf $(VENV) build *.egg-info
