# Python 3.11 where the machine has it, else whatever python3 is (the package needs >= 3.10).
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
# One BLAS thread: prvd's matrices are small, and on 2 shared cores OpenBLAS's spinning worker
# threads made the spline tests 10x slower (tests/test_spline.py: 34 s against 4 s, one run each).
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: venv demo test lint clean

venv: $(BIN)/.installed

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

demo: venv
	$(BIN)/prvd run --task pick_place --demos 5 --robot ur5e --seed 0 --out runs/pick_place --overwrite

test: venv
	$(BIN)/python -m pytest -q

lint: venv
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) demos runs build *.egg-info
