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

.PHONY: render test bench install clean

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

clean:
	rm -rf $(VENV) $(TOOLS) outputs/*/
