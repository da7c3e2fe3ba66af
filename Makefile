# Set-up and checks. `make demo` and `make test` do all set-up on a fresh machine.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SCENE ?= configs/scenes/g.yaml

.PHONY: demo test test-fast lint bench clean system-deps bytecode

# open3d's wheel links against libusb-1.0; Debian does not always ship it.
system-deps:
	@if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then \
		echo "installing libusb-1.0-0 (needed by open3d)"; \
		SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
		$$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi

# setup.py builds the compiled geometry kernels; a changed kernel source is rebuilt by the install.
$(STAMP): pyproject.toml setup.py tamp/_geometry_kernels.c
	$(MAKE) system-deps
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

# The package is installed editable, so its modules are compiled here rather than by pip: the
# `tamp` command then starts without compiling them (PYTHONDONTWRITEBYTECODE stops Python from
# caching them itself). Up-to-date files are skipped; a changed source is recompiled.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q tamp motion bridge >/dev/null

demo: $(STAMP) system-deps bytecode
	$(BIN)/tamp simulate configs/scenes/a.yaml

# Formatting and lint rules are in pyproject.toml ([tool.ruff]; ruff pinned, since its format
# changes between releases); `.venv/bin/ruff format .` fixes the first.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# Two workers, one per core; a module's tests stay on one worker (they share its fixtures).
test: $(STAMP) system-deps bytecode lint
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

test-fast: $(STAMP) system-deps bytecode
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not slow"

# Every benchmark, one after another, into docs/results.md (each section labelled with its commit and
# command; `benchmarks/results.py --only NAME` measures one section again, `--extra` adds MuJoCo's and the random suite's).
bench: $(STAMP) system-deps bytecode
	$(BIN)/python benchmarks/results.py

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info tamp/*.so
