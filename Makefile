# tactile_gym: Rust cores (cargo) + the Python package (maturin) in one virtual environment.
#
#   make test      cargo test (pure cores), install the package with [train,dev,ray] into .venv, pytest
#   make compare   install the package with runtime deps only (no torch), run a quick benchmark
#   make develop   (re)build the extension into .venv, editable
#   make stubtest  check python/tactile_gym/_core.pyi against the built extension
#   make bench     steps/s table (single env, vector envs, raw Rust)
#   make lint      cargo fmt --check, clippy -D warnings, ruff check + format --check, mypy

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip

.PHONY: test test-rust test-python develop compare stubtest bench lint clean

test: test-rust test-python

# After `develop`: the ffpm crate's tests load ONNX Runtime from the venv's onnxruntime wheel.
test-rust: develop
	cargo test

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

# Editable: the Python sources are used in place, the extension is built by maturin (release).
# The dependencies go in first with the large wheels one at a time (torch's CUDA libraries: a
# disk peak of 7 GB rather than 11; see the script), then the package itself.
DEV_INSTALL := -e ".[train,dev,ray]"
develop: $(PY)
	$(PY) scripts/pip_install_lean.py $(DEV_INSTALL)
	$(PIP) install $(DEV_INSTALL)

test-python: develop
	$(PY) -m pytest

# A quick subset of the benchmark: the built-in laws and, per observation mode, the shipped card
# that scored best on validation (6 test tracks per speed band, 3 Fig. 8 episodes per band);
# the full leaderboard of every card is docs/results/benchmark_v1.md (its command in its header).
compare: $(PY)
	$(PIP) install .
	$(VENV)/bin/tactile-gym benchmark --controllers laws,best --episodes 6 --fig8-episodes 3 \
		--out results/

stubtest: develop
	$(PY) -m mypy.stubtest tactile_gym._core

bench: develop
	$(VENV)/bin/tactile-gym bench

# Style is checked by machines: rustfmt, clippy (warnings are errors), ruff (lint and format), mypy.
lint: develop
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(PY) -m ruff check python tests scripts examples
	$(PY) -m ruff format --check python tests scripts examples
	$(PY) -m mypy

clean:
	rm -rf target $(VENV) .pytest_cache python/tactile_gym/*.so
