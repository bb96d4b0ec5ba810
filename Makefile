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

# --- fuzzing (optional, never part of `make test`) ---------------------------
# `make fuzz FUZZ_SECONDS=60` runs every fuzz target of fuzz/ for FUZZ_SECONDS
# seconds, one after the other, single process. Needs the nightly toolchain
# and cargo-fuzz (`cargo install cargo-fuzz`); see fuzz/README.md. New inputs
# land in fuzz/corpus/<target>/, crashes in fuzz/artifacts/<target>/.
FUZZ_SECONDS ?= 60
FUZZ_TARGETS := scene spectrum_csv eem_csv ply spectra_file tally report_metrics

.PHONY: fuzz
fuzz:
	cd fuzz && for t in $(FUZZ_TARGETS); do \
	  $(CARGO) +nightly fuzz run --sanitizer none --debug-assertions $$t corpus/$$t $$(test -d regressions/$$t && echo regressions/$$t) -- \
	    -max_total_time=$(FUZZ_SECONDS) -timeout=10 -print_final_stats=1 || exit 1; \
	done
