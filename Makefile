# Two entry points that work on a fresh Debian machine:
#   make render   install the runtime (the package and what rendering needs), render configs/cornell_box.toml into outputs/
#   make test     install the runtime and the test, dask, video, events and placement extras, run the whole test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
CONFIG ?= configs/cornell_box.toml
# the installer, uv (from PyPI), lives beside the environment, not in it
TOOLS  := .tools
UV     := $(TOOLS)/bin/uv
UV_PIP := $(UV) pip install -q --python $(BIN)/python

# Dr.Jit needs libLLVM >= 17; the script installs libllvm19 with apt when
# there is none and prints the library's path, pinned for every command below.
LLVM = DRJIT_LIBLLVM_PATH="$$(sh tools/ensure_llvm.sh)"

# No install step compiles the dependencies' bytecode (uv compiles none: all of it would take minutes and
# 150 MB), so Python writes each module's on its first import, as it does on any machine; with
# PYTHONDONTWRITEBYTECODE set it could not, and every command would compile numpy, colour, ... again.
unexport PYTHONDONTWRITEBYTECODE

.PHONY: render test bench bench-cycles install clean

install: $(STAMP)

$(UV):
	test -x $(TOOLS)/bin/python || $(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/python -m pip install -q uv

# the runtime: the package and its dependencies, without the Qt that opticalglass asks for (tools/runtime-overrides.txt)
$(STAMP): pyproject.toml tools/runtime-overrides.txt | $(UV)
	@sh tools/ensure_llvm.sh >/dev/null
	test -x $(BIN)/python || $(PYTHON) -m venv --without-pip $(VENV)
	$(UV_PIP) --override tools/runtime-overrides.txt -e .
	# bytecode for the package, as pip writes it for every installed one (an editable install gets none;
	# with PYTHONDONTWRITEBYTECODE set, every command would compile ~50 modules again: ~0.1 s each run)
	$(BIN)/python -m compileall -q render
	touch $(STAMP)

# the suite's extras on top: its outside references (rayoptics brings the Qt), Dask, the MP4 encoder, the event-file writers, placement's physics
$(TEST_STAMP): $(STAMP)
	$(UV_PIP) -e '.[test,dask,video,events,placement]'
	touch $(TEST_STAMP)

render: $(STAMP)
	$(LLVM) $(BIN)/render image $(CONFIG)

# two pytest workers, each test file on one (its module fixtures shared): most of the suite is single-threaded
# Python and kernel compilation, so two halve it on 2 cores (docs/validation.md#the-test-suite); renders use every core
test: $(TEST_STAMP)
	$(BIN)/ruff check .
	$(LLVM) $(BIN)/python -m pytest -q -n 2 --dist loadfile tests

bench: $(TEST_STAMP)
	$(LLVM) $(BIN)/python bench/run.py

# Blender's Cycles for bench/cycles.py and bench/cycles_showcase.py only (docs/cycles.md): bpy 4.5, Blender as a Python
# module, 370 MB and pinned to numpy < 2, so in an environment of its own beside .venv, never in make render or
# make test. bpy's wheel is for Python 3.11 alone. The X11/GL libraries it links are installed with apt when missing.
CYCLES_VENV  := .venv-cycles
CYCLES_STAMP := $(CYCLES_VENV)/.installed
BPY_LIBS     := libx11-6 libxi6 libxxf86vm1 libxfixes3 libxrender1 libxkbcommon0 libsm6 libgl1

$(CYCLES_STAMP): | $(UV)
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { echo "bpy 4.5 needs Python 3.11: make bench-cycles PYTHON=python3.11"; exit 2; }
	test -x $(CYCLES_VENV)/bin/python || $(PYTHON) -m venv --without-pip $(CYCLES_VENV)
	$(UV) pip install -q --python $(CYCLES_VENV)/bin/python 'bpy==4.5.*'
	$(CYCLES_VENV)/bin/python -c 'import bpy' 2>/dev/null || { apt-get update -q && apt-get install -y -q $(BPY_LIBS); }
	$(CYCLES_VENV)/bin/python -c 'import bpy'
	touch $(CYCLES_STAMP)

bench-cycles: $(TEST_STAMP) $(CYCLES_STAMP)
	$(LLVM) $(BIN)/python bench/cycles.py --blender-python $(CYCLES_VENV)/bin/python
	$(LLVM) $(BIN)/python bench/cycles_showcase.py --blender-python $(CYCLES_VENV)/bin/python

clean:
	rm -rf $(VENV) $(CYCLES_VENV) $(TOOLS) outputs/*/
