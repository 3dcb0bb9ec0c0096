# Two commands on a fresh machine: `make run` (the main job) and `make test` (the suite).
PY ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

PACKAGES := f18_sil f18_sim f18_refgen f18_outer_ctrl f18_inner_ctrl

.PHONY: run test venv clean study bytecode native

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

# The compiled engine ahead of time (f18_sil.core.aot): nodes and simulate then run the laws without importing numba
# (docs/PERFORMANCE.md). About a minute after an edit of a law, into ~/.cache/f18-sil/native; up to date: ~0.1 s.
# Without a C compiler it says so and everything runs on numba's just-in-time engine, as before.
native: bytecode
	@$(BIN)/python -m f18_sil.core.aot || echo "(the just-in-time engine runs instead)"

# The main job: the paper's FC1 climbing turn through the ROS 2 graph (one process per node), recorded to bags/.
run: native
	$(BIN)/f18-sil launch paper-fc1-turn --bag-dir bags

test: native
	$(BIN)/python -m pytest -q

study: native
	$(BIN)/python scripts/reproduce_paper.py --overwrite

clean:
	rm -rf $(VENV) build *.egg-info
