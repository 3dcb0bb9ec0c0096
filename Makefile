# Two commands on a fresh machine: `make run` (the main job) and `make test` (the suite).
PY ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

PACKAGES := f18_sil f18_sim f18_refgen f18_outer_ctrl f18_inner_ctrl

.PHONY: run test venv clean study bytecode

$(BIN)/python:
	@command -v $(PY) >/dev/null 2>&1 || { echo "need $(PY) (Python 3.11 or 3.12)"; exit 2; }
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[ros,test,cluster]'
	@touch $(STAMP)

venv: $(STAMP)

# Our modules' bytecode, written once: with PYTHONDONTWRITEBYTECODE set (as on the machines this was measured on) Python
# never caches it and every process of a launch compiled our sources again (docs/PERFORMANCE.md). Up to date: ~0.1 s.
bytecode: $(STAMP)
	@$(BIN)/python -m compileall -q $(PACKAGES)

# The main job: the paper's FC1 climbing turn through the ROS 2 graph (one process per node), recorded to bags/.
run: bytecode
	$(BIN)/f18-sil launch paper-fc1-turn --bag-dir bags

test: bytecode
	$(BIN)/python -m pytest -q

study: bytecode
	$(BIN)/python scripts/reproduce_paper.py --overwrite

clean:
	rm -rf $(VENV) build *.egg-info
