# stokes — build, test and the reference white-LED sweep.
#
#   make sweep   build everything and run the reference study (pipelines/sweep.mk)
#   make test    every test: Rust (release) + the Python cross-checks in tests/python
#                (needs oiiotool for the EXR tests: installed when run as root
#                with apt-get, else it stops and says how to install it)
#   make test-seeds  the statistical tests under ten other random streams
#                (not part of `make test`), with the failure count
#
# Python (colour-science, trimesh, pytest) is only used by tests and by the
# optional trimesh mesh stage; it lives in .venv, created from
# pipelines/requirements.txt (pinned). trace and analyze never need it.

CARGO  ?= cargo
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STOKES := $(CURDIR)/target/release/stokes

.PHONY: all build venv test test-rust test-python test-seeds require-oiiotool bench curve-bench clean-sweep
.DEFAULT_GOAL := all

all: build

build:
	$(CARGO) build --release --workspace --bins

venv: $(VENV)/.installed

$(VENV)/.installed: pipelines/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r pipelines/requirements.txt
	touch $@

# Tests that cannot run on this machine say so at run time (testkit::skip
# appends a line to this log); the count is printed at the end.
SKIP_LOG := $(CURDIR)/target/test-skips.log

test: build venv require-oiiotool
	@mkdir -p target && rm -f $(SKIP_LOG)
	STOKES_TEST_SKIP_LOG=$(SKIP_LOG) $(CARGO) test --release --workspace
	STOKES=$(STOKES) $(PY) -m pytest -q -rs tests/python
	@if [ -s $(SKIP_LOG) ]; then \
	  echo "make test: $$(wc -l < $(SKIP_LOG)) Rust test(s) skipped at run time:"; cat $(SKIP_LOG); \
	else echo "make test: no Rust test skipped at run time"; fi

# The EXR tests (tests/python/test_exr.py) read image.exr with OpenImageIO.
require-oiiotool:
	@command -v oiiotool >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "make test: installing oiiotool (openimageio-tools) for the EXR tests"; \
	    apt-get update -qq && apt-get install -y -qq openimageio-tools >/dev/null; \
	  else \
	    echo "make test needs oiiotool for the EXR tests. Install it:" >&2; \
	    echo "  sudo apt-get install openimageio-tools   (Debian/Ubuntu)" >&2; \
	    echo "  brew install openimageio                 (macOS)" >&2; \
	    exit 1; \
	  fi; }

bench: build
	$(STOKES) bench

# One reweighted run (the whole curve 9 … 15 %, README "A whole curve from
# one run") against `make sweep` (11 direct runs), side by side in one
# invocation: prints both wall times and their ratio. Same PHOTONS per run
# and the same FARFIELD (pipelines/sweep.mk) for both.
CURVE_PHOTONS ?= 2000000
CURVE_OUT     ?= out/curve-bench
curve-bench: build
	@rm -rf $(CURVE_OUT); mkdir -p $(CURVE_OUT); \
	t0=$$(date +%s.%N); \
	$(STOKES) run data/scenes/white-led.toml -o $(CURVE_OUT)/reweighted --mode mono \
	  --concentration 0.12 --photons $(CURVE_PHOTONS) --reweight 0.75..1.25:21 $(FARFIELD) --quiet > /dev/null || exit 1; \
	t1=$$(date +%s.%N); \
	$(MAKE) --no-print-directory sweep OUT=$(CURVE_OUT)/sweep MODE=mono PHOTONS=$(CURVE_PHOTONS) > $(CURVE_OUT)/sweep.log || exit 1; \
	t2=$$(date +%s.%N); \
	awk -v a=$$t0 -v b=$$t1 -v c=$$t2 'BEGIN { r = b - a; s = c - b; \
	  printf "reweighted run (1 trace, 21 concentrations): %.1f s\nmake sweep (11 traces): %.1f s\nratio: %.3f\n", r, s, r / s }'; \
	grep -h '"x_opt"' $(CURVE_OUT)/reweighted/curve_optimum.json $(CURVE_OUT)/sweep/report/optimum.json

# The statistical tests (fixed seeds, thresholds from their estimators'
# variance with the multiple-comparison correction in each test's doc
# comment) rerun with STOKES_TEST_SEED_OFFSET = 1 … 10, which shifts every
# seed they use: a threshold that holds only for the committed seed shows
# here. Expected failures: about 10 × the files' family false-alarm rates
# (≈ 1e-3 to 1e-2 each), i.e. almost always 0.
SEED_TESTS := trace:transport_modes trace:transport_analytic trace:transport_body \
              trace:samplers_chi2 trace:caps_independent medium:chi2_phase analyze:search_synthetic \
              stokes:plain_reference stokes:py_reference stokes:absolute_numbers stokes:mesh_geometry_cli \
              stokes:cup_reference

test-seeds: build
	@log=$(CURDIR)/target/test-seeds.log; mkdir -p target; : > $$log; fails=0; runs=0; \
	for k in 1 2 3 4 5 6 7 8 9 10; do \
	  for t in $(SEED_TESTS); do \
	    pkg=$${t%%:*}; bin=$${t#*:}; runs=$$((runs+1)); \
	    echo "== STOKES_TEST_SEED_OFFSET=$$k $$pkg/$$bin" >> $$log; \
	    if STOKES_TEST_SEED_OFFSET=$$k $(CARGO) test --release -q -p $$pkg --test $$bin >> $$log 2>&1; then :; else \
	      fails=$$((fails+1)); \
	      echo "FAILED: STOKES_TEST_SEED_OFFSET=$$k cargo test --release -p $$pkg --test $$bin"; \
	    fi; \
	  done; \
	done; \
	echo "test-seeds: $$fails of $$runs test-binary runs failed under 10 other seeds (log: $$log)"; \
	test $$fails -eq 0

include pipelines/sweep.mk

# --- fuzzing (optional, never part of `make test`) ---------------------------
# `make fuzz FUZZ_SECONDS=60` runs every fuzz target of fuzz/ for FUZZ_SECONDS
# seconds, one after the other, single process. Needs the nightly toolchain
# and cargo-fuzz (`cargo install cargo-fuzz`); see fuzz/README.md. New inputs
# land in fuzz/corpus/<target>/, crashes in fuzz/artifacts/<target>/.
# `make fuzz FUZZ_RUNS=1000000` runs each target for that many executions
# instead (no time limit); FUZZ_TARGETS="tally ply" picks targets;
# FUZZ_TIMEOUT is libFuzzer's per-input limit in seconds.
FUZZ_SECONDS ?= 60
FUZZ_RUNS    ?=
FUZZ_TIMEOUT ?= 10
FUZZ_TARGETS ?= scene spectrum_csv eem_csv ply spectra_file tally report_metrics
FUZZ_LIMIT    = $(if $(FUZZ_RUNS),-runs=$(FUZZ_RUNS),-max_total_time=$(FUZZ_SECONDS))

.PHONY: fuzz
fuzz:
	cd fuzz && for t in $(FUZZ_TARGETS); do \
	  $(CARGO) +nightly fuzz run --sanitizer none --debug-assertions $$t corpus/$$t $$(test -d regressions/$$t && echo regressions/$$t) -- \
	    $(FUZZ_LIMIT) -timeout=$(FUZZ_TIMEOUT) -print_final_stats=1 || exit 1; \
	done

# The warm-white study (README, "Warm white from datasheet phosphors"): the two
# volume fractions that put each two-phosphor package at 3000 K on the Planckian
# locus (data/phosphors/warm-white.toml: yellow Ce:YAG + red CaAlSiN3:Eu;
# warm-white-luag.toml: green Ce:LuAG + the same red), and the garnet alone on
# the locus for comparison. About 2 minutes on 2 cores at the default photons.
WW_OUT     ?= out/warm-white
WW_PHOTONS ?= 200000
WW_THREADS ?= 2
.PHONY: warm-white
warm-white: build
	$(STOKES) optimize data/phosphors/warm-white.toml \
	  --param cap.components.0.volume_fraction --range 0.04..0.24 \
	  --param cap.components.1.volume_fraction --range 0.0..0.01 \
	  --target-cct 3000 --target-duv 0 --max-evals 30 \
	  --photons $(WW_PHOTONS) --threads $(WW_THREADS) -o $(WW_OUT)/yag-casn
	$(STOKES) optimize data/phosphors/warm-white-luag.toml \
	  --param cap.components.0.volume_fraction --range 0.04..0.24 \
	  --param cap.components.1.volume_fraction --range 0.0..0.06 \
	  --target-cct 3000 --target-duv 0 --max-evals 30 \
	  --photons $(WW_PHOTONS) --threads $(WW_THREADS) -o $(WW_OUT)/luag-casn
	$(STOKES) optimize data/phosphors/yag.toml \
	  --param concentration --range 0.02..0.30 --target-duv 0 \
	  --photons $(WW_PHOTONS) --threads $(WW_THREADS) -o $(WW_OUT)/garnet-only

# The whole concentration curve of SCENE from one reweighted trace per
# anchor (`make curve SCENE=… CURVE_DIR=…`; README, "One run, … four runs
# for 0–20 %"): for each volume fraction of CURVE_ANCHORS one mono trace
# (CURVE_PHOTONS photons, seeds CURVE_SEED, CURVE_SEED + 1, …: the runs
# must be independent), `--reweight-anchors` of all of them and reweighted
# to the same CURVE_POINTS volume fractions 0 … CURVE_MAX, with the sweep's
# FARFIELD; then `stokes curve` of them (summed per photon, the balance
# heuristic) into CURVE_DIR/curve: curve.csv, curve_optimum.json,
# curve.svg/png and, with a far-field, curve_angle.csv/svg/png. With
# CURVE_SWEEP (a `make sweep` report directory) its runs are drawn beside
# the curve and a table of curve − sweep (z of R, G, B, d) is printed.
# CURVE_INTO writes the curve files there instead of CURVE_DIR/curve.
# Prints the traces' wall time.
CURVE_ANCHORS ?= 0.01 0.05 0.11 0.19
CURVE_MAX     ?= 0.2
CURVE_POINTS  ?= 41
CURVE_SEED    ?= 101
CURVE_PHOTONS ?= 1000000
CURVE_DIR     ?= out/curve
CURVE_SWEEP   ?=
CURVE_INTO    ?= $(CURVE_DIR)/curve
.PHONY: curve
curve: build
	@rm -rf $(CURVE_DIR); mkdir -p $(CURVE_DIR); \
	$(STOKES) spectra $(SCENE) -o $(CURVE_DIR)/scene.spectra > /dev/null || exit 1; \
	$(STOKES) mesh $(SCENE) -o $(CURVE_DIR)/scene.ply > /dev/null || exit 1; \
	anchors=$$(echo $(CURVE_ANCHORS) | tr ' ' ','); \
	t0=$$(date +%s.%N); seed=$(CURVE_SEED); tallies=; \
	for c in $(CURVE_ANCHORS); do \
	  hi=$$(awk -v m=$(CURVE_MAX) -v c=$$c 'BEGIN { printf "%.17g", m / c }'); t=$(CURVE_DIR)/c$$c.tally; \
	  $(STOKES) trace $(SCENE) --mode mono --spectra $(CURVE_DIR)/scene.spectra --mesh $(CURVE_DIR)/scene.ply \
	    --concentration $$c --reweight 0..$$hi:$(CURVE_POINTS) --reweight-anchors $$anchors \
	    --seed $$seed --photons $(CURVE_PHOTONS) $(FARFIELD) -q -o $$t || exit 1; \
	  tallies="$$tallies $$t"; seed=$$((seed + 1)); \
	done; \
	t1=$$(date +%s.%N); \
	$(STOKES) curve $$tallies $(if $(CURVE_SWEEP),--sweep $(CURVE_SWEEP)) -o $(CURVE_INTO) || exit 1; \
	awk -v a=$$t0 -v b=$$t1 -v n="$(CURVE_ANCHORS)" 'BEGIN { printf "%d reweighted traces: %.1f s\n", split(n, x, " "), b - a }'

# The README figure "the whole 0–20 % from four runs beside the direct
# sweep": `make curve` of the reference scene with CS_PHOTONS per anchor
# and the direct sweep of CS_SWEEP (`make sweep`'s report: its sweep.csv
# and optimum.json) drawn beside it, the curve files written into
# CS_SWEEP. CS_TIME_SWEEP=1 then also runs `make sweep MODE=mono` into
# $(CS_OUT)/sweep (the same CS_PHOTONS per run) and prints both wall
# times and their ratio (the sweep itself is not redrawn: the figure uses
# CS_SWEEP). CS_SEED is the first run's seed.
CS_PHOTONS    ?= 1000000
CS_OUT        ?= out/curve-study
CS_SWEEP      ?= docs/study
CS_SEED       ?= 101
CS_TIME_SWEEP ?=
.PHONY: curve-study
curve-study: build
	@t0=$$(date +%s.%N); \
	$(MAKE) --no-print-directory curve CURVE_DIR=$(CS_OUT) CURVE_PHOTONS=$(CS_PHOTONS) \
	  CURVE_SEED=$(CS_SEED) CURVE_SWEEP=$(CS_SWEEP) CURVE_INTO=$(CS_SWEEP) || exit 1; \
	t1=$$(date +%s.%N); \
	if [ -n "$(CS_TIME_SWEEP)" ]; then \
	  t2=$$(date +%s.%N); \
	  $(MAKE) --no-print-directory sweep OUT=$(CS_OUT)/sweep MODE=mono PHOTONS=$(CS_PHOTONS) > $(CS_OUT)/sweep.log || exit 1; \
	  t3=$$(date +%s.%N); \
	  awk -v a=$$t0 -v b=$$t1 -v c=$$t2 -v d=$$t3 'BEGIN { printf "make sweep (11 traces): %.1f s\nratio (curve, spectra and mesh included): %.3f\n", d - c, (b - a) / (d - c) }'; \
	fi; \
	uptime
