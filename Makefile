# lerobot-skelwam: the two commands a new user runs are `make demo` and `make test`.
# Each creates .venv with Python 3.12 and installs everything it needs (apt packages included).

SHELL := /bin/bash
VENV ?= .venv
SHARED ?= ../shared
PYTHON ?= $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12; do \
	  $$p -c 'import sys; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1 && { echo $$p; break; }; done)
# OSMesa/EGL for headless MuJoCo; ffmpeg brings FFmpeg's shared libraries, which LeRobot's default
# video decoder (torchcodec) loads (without them it falls back to pyav with a traceback)
APT_PACKAGES := libosmesa6 libgl1 libegl1 ffmpeg
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

# Headless rendering through OSMesa (software); override with MUJOCO_GL=egl on a GPU machine.
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= $(MUJOCO_GL)
# Offline assets: a local Menagerie checkout and the reference files in ../shared when present;
# without them mujoco-menagerie downloads and caches the models on first use.
ifneq ($(wildcard $(SHARED)/assets/menagerie),)
export MENAGERIE_ROOT ?= $(abspath $(SHARED)/assets/menagerie)
endif
# hf-libero reads its paths from LIBERO_CONFIG_PATH/config.yaml (default ~/.libero, written by the first
# venv that imports it, so it can point at another, even a deleted, venv): this venv keeps its own,
# written at install time (importing libero off a terminal writes the package's default paths).
export LIBERO_CONFIG_PATH ?= $(abspath $(VENV))/libero_config
ifneq ($(wildcard $(SHARED)/assets/reference),)
export SKELWAM_REFERENCE_ASSETS ?= $(abspath $(SHARED)/assets/reference)
endif

# Every Python process (each lerobot-train and lerobot-eval run, each test worker) imports several
# thousand modules; with PYTHONDONTWRITEBYTECODE set (as some shells and images do) each one compiles
# them from source again, about 20 s of CPU a process. The venv's bytecode cache is written instead.
unexport PYTHONDONTWRITEBYTECODE

.PHONY: install demo test bench clean

# uv installs what pip installs (compared: the same versions, but for three released since the pip venv) in
# 41 s instead of pip's 133 on a fresh 2-core machine, most of it torch's CUDA wheels, which uv fetches
# and unpacks in parallel; pip stays in the venv (the packaging test builds a wheel with it). uv reads
# its own settings (UV_INDEX_URL, ...), not pip's: `make test INSTALLER=pip` installs with pip instead.
# Neither writes bytecode ahead of time (pip: --no-compile): Python compiles the ~20% of the ~24,000
# installed modules that get imported, on first import (compiling them all made an install 1.4-1.7 min longer).
INSTALLER ?= uv
ifeq ($(INSTALLER),uv)
PIP_INSTALL = $(VENV)/bin/uv pip install -q --python $(VENV)/bin/python
else
PIP_INSTALL = $(VENV)/bin/pip install -q --no-compile
endif
$(VENV)/.installed: pyproject.toml
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then echo "installing system packages: $$missing"; \
	  $(SUDO) apt-get update -qq && $(SUDO) DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; fi
	@[ -n "$(PYTHON)" ] || { echo "Python 3.12 is required (LeRobot 0.6 needs >= 3.12); set PYTHON=/path/to/python3.12"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip $(filter uv,$(INSTALLER))
	$(PIP_INSTALL) -e ".[test]"
	$(VENV)/bin/python -c "import libero.libero" </dev/null >/dev/null
	touch $@

install: $(VENV)/.installed

demo: install
	$(VENV)/bin/skelwam-pipeline --output-dir outputs/demo $(DEMO_ARGS)

# The suite on both cores (pytest-xdist, one test file per worker at a time, the longest files first
# (tests/conftest.py), one intra-op thread per process: torch's two threads per worker made small
# models several times slower), then the
# real-time robot tests apart from the rest, so that no heavy test's load makes a controller lag: two
# files at a time (tests/conftest.py's REALTIME_ORDER), no more than two LeRobot CLI runs at once (they
# also pass beside a busy loop per worker, --cpu-load 1); each part prints its 15 slowest tests.
test: install
	OMP_NUM_THREADS=1 $(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=15 -m "not realtime"
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=15 -m realtime

bench: install
	$(VENV)/bin/python benchmarks/bench_import.py
	$(VENV)/bin/python benchmarks/bench_skeleton.py
	$(VENV)/bin/python benchmarks/bench_decoders.py
	$(VENV)/bin/python benchmarks/bench_policy.py
	$(VENV)/bin/python benchmarks/bench_env.py
	$(VENV)/bin/python benchmarks/bench_vision.py
	$(VENV)/bin/python benchmarks/bench_video_decode.py
	$(VENV)/bin/python benchmarks/bench_convert.py
	$(VENV)/bin/python benchmarks/bench_hardware.py

clean:
	rm -rf $(VENV) outputs build *.egg-info
