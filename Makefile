# Two entry points that work on a fresh Debian machine:
#   make render   install what is missing, render configs/cornell_box.toml into outputs/
#   make test     install what is missing, run the whole test suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
CONFIG ?= configs/cornell_box.toml

# Dr.Jit needs libLLVM >= 17; the script installs libllvm19 with apt when
# there is none and prints the library's path, pinned for every command below.
LLVM = DRJIT_LIBLLVM_PATH="$$(sh tools/ensure_llvm.sh)"

.PHONY: render test bench install clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@sh tools/ensure_llvm.sh >/dev/null
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,dask]'
	# bytecode for the package, as pip writes it for every installed one (an editable install gets none;
	# with PYTHONDONTWRITEBYTECODE set, every command would compile ~50 modules again: ~0.1 s each run)
	$(BIN)/python -m compileall -q render
	touch $(STAMP)

render: $(STAMP)
	$(LLVM) $(BIN)/render image $(CONFIG)

test: $(STAMP)
	$(BIN)/ruff check .
	$(LLVM) $(BIN)/python -m pytest -q tests

bench: $(STAMP)
	$(LLVM) $(BIN)/python bench/run.py

clean:
	rm -rf $(VENV) outputs/*/
