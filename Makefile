# stokes — build, test and the reference white-LED sweep.
#
#   make sweep   build everything and run the reference study (pipelines/sweep.mk)
#   make test    every test: Rust (release) + the Python cross-checks in tests/python
#
# Python (colour-science, trimesh, pytest) is only used by tests and by the
# optional trimesh mesh stage; it lives in .venv, created from
# pipelines/requirements.txt (pinned). trace and analyze never need it.

CARGO  ?= cargo
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STOKES := $(CURDIR)/target/release/stokes

.PHONY: all build venv test test-rust test-python bench clean-sweep
.DEFAULT_GOAL := all

all: build

build:
	$(CARGO) build --release --workspace --bins

venv: $(VENV)/.installed

$(VENV)/.installed: pipelines/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r pipelines/requirements.txt
	touch $@

test: build venv
	$(CARGO) test --release --workspace
	STOKES=$(STOKES) $(PY) -m pytest -q tests/python

bench: build
	$(STOKES) bench

include pipelines/sweep.mk
