# Two entry points on a fresh machine: `make demo` and `make test`. Both create .venv first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: install demo test lint bench clean

$(BIN)/.installed: pyproject.toml Makefile
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first: the CPU build on disk (an unpinned torch would pull a multi-GB CUDA build).
	$(BIN)/pip install -q torch==2.13.0
	# [mjx]: JAX CPU wheels + mujoco-mjx (~100 MB download, ~410 MB installed) so CI tests the MJX backend on the CPU.
	$(BIN)/pip install -q -e ".[test,mjx]"
	# mediapipe 0.10.14 bundles the pose model but depends on opencv-contrib-python, which clashes
	# with the headless build we install; its other runtime deps are in pyproject.toml.
	$(BIN)/pip install -q --no-deps mediapipe==0.10.14
	$(BIN)/python -c "import cv2, mediapipe, mujoco, pinocchio, torch, rsl_rl, jax; print('install ok')"
	touch $@

install: $(BIN)/.installed

demo: install
	$(BIN)/rpgkit demo --out out/demo

test: install
	$(BIN)/python -m pytest -q -ra

lint: install
	$(BIN)/ruff check rpgkit tests benchmarks

# The speed/quality benchmarks (each prints a figure and a ratio to a baseline run alongside it).
# Training-evidence scripts (benchmarks/train_*.py, gating_combo.py) run for a set wall-clock budget: run them by hand.
BENCHMARKS := robot_step motionlib_query sim_throughput retarget_speed retarget_vs_phc video_speed \
	eval_runner_speed deploy_step_latency

bench: install
	for b in $(BENCHMARKS); do $(BIN)/python benchmarks/$$b.py || exit 1; done

clean:
	rm -rf $(VENV) out
