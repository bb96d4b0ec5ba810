# The reference sweep (physics §3): spectra → mesh → trace → analyze → report
# over concentrations, with make's dependency tracking. Included by ../Makefile
# (which defines STOKES, PY and build).
#
#   make sweep                                   the reference study
#   make sweep CONCENTRATIONS="0 10 20" PHOTONS=200000 OUT=out/quick
#   make sweep MESHER=trimesh                    mesh with pipelines/mesh_trimesh.py
#   make -j2 sweep                               two traces at once, one thread each
#   make sweep PARAMS="concentration=0.08,0.10,0.12 cap.height_mm=0.2,0.25,0.3"
#                                                a design study: one run per grid point
#
# Files (all real targets, so an interrupted sweep resumes and a stored tally
# is re-analysed without tracing):
#   $(OUT)/scene.spectra, $(OUT)/scene.ply       once per sweep: trace applies each
#                                                run's volume fraction to the one .spectra
#   $(OUT)/c<P>/scene.tally  (+ trace.stamp)     P = concentration in percent
#   $(OUT)/c<P>/metrics.json …                   stokes analyze
#   $(OUT)/report/sweep.csv, optimum.json, plots stokes report
#   $(OUT)/c<P>/shards/<I>of<N>.tally (+ .shard) one shard of a run: only pipelines/slurm/sweep.sh
#                                                (the sweep on Slurm) makes these, then merges them
#
# Design study (PARAMS not empty; CONCENTRATIONS is then ignored): PARAMS is
# KEY=V1,V2,… words, `concentration` (a volume fraction, as trace's
# --concentration) or any scene key (`--set KEY=V`). The runs are the grid's
# points, the first key varying slowest, each in its own directory named
# KEY-V_KEY-V (e.g. $(OUT)/concentration-0.1_cap.height_mm-0.25/), with its
# own scene.spectra and scene.ply made with the point's values (a key of
# either stage, e.g. cap.height_mm for the mesh, then always matches), then
# scene.tally, metrics.json and shards/ as above. The report is over every key
# (`stokes report --param …`; `concentration` is the volume fraction).
#
# - Interrupted trace (Ctrl-C, kill): scene.tally holds the last checkpoint and
#   trace.stamp is missing, so the next `make sweep` re-runs `stokes trace`,
#   which continues that tally. Tallies are .PRECIOUS (make never deletes them).
# - Changed scene (or MODE, or the mesher): .spectra/.ply are rebuilt, and each
#   run whose stamp is older starts a fresh tally (the old one is removed, since
#   trace refuses a tally of another scene).
# - Larger PHOTONS: the tallies are continued to the new count (not restarted).
# - Stored tallies (stamp present): deleting metrics.json (or `make analyze`)
#   re-runs only analyze and report.
# - Threads: THREADS=N is passed to every trace; by default each trace uses all
#   cores (--threads 0), or one thread when make runs with -j > 1, so -j2 does
#   not oversubscribe two cores.

SCENE          ?= data/scenes/white-led.toml
CONCENTRATIONS ?= 0 2 4 6 8 10 12 14 16 18 20
# Photons per run: the study of the README (d to about ±0.003 near the
# minimum, mono mode). The whole 11-run sweep takes a few minutes on 2 cores
# (see the README for the measured time).
PHOTONS        ?= 2000000
# Transport mode (poly | mono); empty = the scene's run.mode / trace's default.
MODE           ?=
# stokes | trimesh
MESHER         ?= stokes
OUT            ?= out/sweep
THREADS        ?=
# Extra flags for every trace (e.g. SEED, --geometry analytic).
TRACE_FLAGS    ?=
# The far-field of every run (farfield.csv, .ies, .ldt, colour over angle;
# docs/reference.md `[farfield]`); empty = none.
FARFIELD       ?= --set farfield.theta_step_deg=5 --set farfield.phi_bins=24
# Blocks of batches for the spot figures' and angular.csv's standard errors
# (`--spot-blocks`, docs/reference.md `tally.spot_blocks`); empty = none.
SPOT_BLOCKS    ?= 16
SWEEP_SPOT_FLAGS = $(if $(strip $(SPOT_BLOCKS)),--spot-blocks $(SPOT_BLOCKS))
# A design study over several parameters (see above); empty = the concentration sweep.
PARAMS         ?=

SWEEP_THREADS = $(if $(THREADS),$(THREADS),$(if $(filter-out -j1,$(filter -j%,$(MAKEFLAGS))),1,0))
sweep_comma := ,
# KEY=V1,V2 → KEY=V1 KEY=V2
sweep_param_values = $(foreach v,$(subst $(sweep_comma), ,$(word 2,$(subst =, ,$(1)))),$(firstword $(subst =, ,$(1)))=$(v))
# The grid's points, KEY=V@KEY=V… (first key slowest): $(call sweep_product,SPECS,POINTS-SO-FAR)
sweep_product = $(if $(1),$(call sweep_product,$(wordlist 2,$(words $(1)),$(1)),$(if $(2),$(foreach p,$(2),$(foreach a,$(call sweep_param_values,$(firstword $(1))),$(p)@$(a))),$(call sweep_param_values,$(firstword $(1))))),$(2))
sweep_point_dir = $(subst @,_,$(subst =,-,$(1)))
sweep_point_flags = $(foreach kv,$(subst @, ,$(1)),$(if $(filter concentration,$(firstword $(subst =, ,$(kv)))),--concentration $(word 2,$(subst =, ,$(kv))),--set $(kv)))
SWEEP_KEYS    := $(foreach spec,$(PARAMS),$(firstword $(subst =, ,$(spec))))
SWEEP_POINTS  := $(if $(strip $(PARAMS)),$(call sweep_product,$(PARAMS),))
ifneq ($(strip $(PARAMS)),)
SWEEP_RUNS    := $(foreach p,$(SWEEP_POINTS),$(OUT)/$(call sweep_point_dir,$(p)))
SWEEP_REPORT_FLAGS := $(foreach k,$(SWEEP_KEYS),--param $(if $(filter concentration,$(k)),volume_fraction,$(k)))
else
SWEEP_RUNS    := $(foreach c,$(CONCENTRATIONS),$(OUT)/c$(c))
SWEEP_REPORT_FLAGS :=
endif
SWEEP_METRICS := $(addsuffix /metrics.json,$(SWEEP_RUNS))
SWEEP_STAMPS  := $(addsuffix /trace.stamp,$(SWEEP_RUNS))
# Files the scene refers to (EEM, spectra CSVs) sit next to it.
SCENE_INPUTS  := $(SCENE) $(wildcard $(dir $(SCENE))*.csv)

.PHONY: sweep sweep-trace analyze clean-sweep FORCE
.PRECIOUS: $(OUT)/%/scene.tally $(OUT)/%/trace.stamp $(OUT)/%.shard $(OUT)/scene.spectra $(OUT)/scene.ply \
  $(OUT)/%/scene.spectra $(OUT)/%/scene.ply
.DELETE_ON_ERROR:

sweep: build $(OUT)/report/sweep.csv
	@cat $(OUT)/report/table.txt

sweep-trace: build $(SWEEP_STAMPS)

analyze: build
	rm -f $(SWEEP_METRICS)
	$(MAKE) --no-print-directory sweep

# Value files: rewritten only when the value changes, so they can be prerequisites.
# (pipelines/slurm/sweep.sh updates them, then asks `make -q SWEEP_VALUES_FORCE=`
# what is out of date: with FORCE, -q would find everything out of date.)
SWEEP_VALUES_FORCE ?= FORCE
$(OUT)/photons.txt: $(SWEEP_VALUES_FORCE)
	@mkdir -p $(@D)
	@echo '$(PHOTONS)' | cmp -s - $@ || echo '$(PHOTONS)' > $@
SWEEP_RUNS_TEXT = $(if $(strip $(PARAMS)),$(PARAMS),$(CONCENTRATIONS))
$(OUT)/runs.txt: $(SWEEP_VALUES_FORCE)
	@mkdir -p $(@D)
	@echo '$(SWEEP_RUNS_TEXT)' | cmp -s - $@ || echo '$(SWEEP_RUNS_TEXT)' > $@
$(OUT)/config.txt: $(SWEEP_VALUES_FORCE)
	@mkdir -p $(@D)
	@echo 'mode=$(MODE) mesher=$(MESHER) flags=$(FARFIELD) $(SWEEP_SPOT_FLAGS) $(TRACE_FLAGS)' | cmp -s - $@ || echo 'mode=$(MODE) mesher=$(MESHER) flags=$(FARFIELD) $(SWEEP_SPOT_FLAGS) $(TRACE_FLAGS)' > $@

$(OUT)/scene.spectra: $(SCENE_INPUTS)
	@mkdir -p $(@D)
	$(STOKES) spectra $(SCENE) -o $@

# The mesh of the scene with flags $(1) (a design study's point) into $(2).
ifeq ($(MESHER),trimesh)
sweep_mesh = $(PY) pipelines/mesh_trimesh.py $(SCENE)$(if $(1), $(1)) -o $(2)
else
sweep_mesh = $(STOKES) mesh $(SCENE)$(if $(1), $(1)) -o $(2)
endif
$(OUT)/scene.ply: $(SCENE_INPUTS) $(OUT)/config.txt
	@mkdir -p $(@D)
	$(call sweep_mesh,,$@)

# The trace with run flags $(1) into tally $(2), from $(3)/scene.spectra and $(3)/scene.ply.
sweep_trace_with = $(STOKES) trace $(SCENE) $(1) \
  --spectra $(3)/scene.spectra --mesh $(3)/scene.ply -o $(2) \
  --photons $(PHOTONS) --threads $(SWEEP_THREADS) $(if $(MODE),--mode $(MODE)) $(FARFIELD) $(SWEEP_SPOT_FLAGS) $(TRACE_FLAGS)
# The trace of run c$(1) (percent → volume fraction with awk) into tally $(2).
sweep_trace = $(call sweep_trace_with,--concentration $$(awk 'BEGIN { print $(1) / 100 }'),$(2),$(OUT))

# One trace per concentration.
$(OUT)/c%/trace.stamp: $(OUT)/scene.spectra $(OUT)/scene.ply $(OUT)/config.txt $(SCENE_INPUTS) $(OUT)/photons.txt
	@mkdir -p $(@D)
	@if [ -f $@ ] && [ -n "$(filter-out $(OUT)/photons.txt,$?)" ]; then \
	  echo "inputs changed ($(filter-out $(OUT)/photons.txt,$?)): starting $(@D)/scene.tally afresh"; rm -f $(@D)/scene.tally; fi
	$(call sweep_trace,$*,$(@D)/scene.tally)
	@touch $@

# One shard of one run, for pipelines/slurm/sweep.sh (a Slurm array task):
#   make $(OUT)/c10/shards/1of3.shard   traces shard 1/3 of c10 into c10/shards/1of3.tally
#                                       (continuing it if present), then stamps it
# `stokes merge` of the N shard tallies gives the bytes of c10/scene.tally above.
$(OUT)/c%.shard: $(OUT)/scene.spectra $(OUT)/scene.ply $(OUT)/config.txt $(SCENE_INPUTS) $(OUT)/photons.txt
	@mkdir -p $(@D)
	$(call sweep_trace,$(firstword $(subst /, ,$*)),$(basename $@).tally) --shard $(subst of,/,$(notdir $*))
	@touch $@

$(OUT)/c%/metrics.json: $(OUT)/c%/trace.stamp
	$(STOKES) analyze -q $(@D)/scene.tally -o $(@D)

# A design study's point $(1) (its directory under $(OUT)) with run flags $(2):
# the rules above, with its own .spectra and .ply made with the same flags.
define sweep_point_rules
$(OUT)/$(1)/scene.spectra: $(SCENE_INPUTS)
	@mkdir -p $$(@D)
	$(STOKES) spectra $(SCENE) $(2) -o $$@
$(OUT)/$(1)/scene.ply: $(SCENE_INPUTS) $(OUT)/config.txt
	@mkdir -p $$(@D)
	$$(call sweep_mesh,$(2),$$@)
$(OUT)/$(1)/trace.stamp: $(OUT)/$(1)/scene.spectra $(OUT)/$(1)/scene.ply $(OUT)/config.txt $(SCENE_INPUTS) $(OUT)/photons.txt
	@mkdir -p $$(@D)
	@if [ -f $$@ ] && [ -n "$$(filter-out $(OUT)/photons.txt,$$?)" ]; then \
	  echo "inputs changed ($$(filter-out $(OUT)/photons.txt,$$?)): starting $$(@D)/scene.tally afresh"; rm -f $$(@D)/scene.tally; fi
	$$(call sweep_trace_with,$(2),$$(@D)/scene.tally,$(OUT)/$(1))
	@touch $$@
$(OUT)/$(1)/shards/%.shard: $(OUT)/$(1)/scene.spectra $(OUT)/$(1)/scene.ply $(OUT)/config.txt $(SCENE_INPUTS) $(OUT)/photons.txt
	@mkdir -p $$(@D)
	$$(call sweep_trace_with,$(2),$$(basename $$@).tally,$(OUT)/$(1)) --shard $$(subst of,/,$$*)
	@touch $$@
$(OUT)/$(1)/metrics.json: $(OUT)/$(1)/trace.stamp
	$(STOKES) analyze -q $$(@D)/scene.tally -o $$(@D)
endef
$(foreach p,$(SWEEP_POINTS),$(eval $(call sweep_point_rules,$(call sweep_point_dir,$(p)),$(call sweep_point_flags,$(p)))))

$(OUT)/report/sweep.csv: $(SWEEP_METRICS) $(OUT)/runs.txt
	@mkdir -p $(@D)
	$(STOKES) report $(SWEEP_RUNS)$(if $(SWEEP_REPORT_FLAGS), $(SWEEP_REPORT_FLAGS)) -o $(@D) > $(@D)/table.txt.tmp && mv $(@D)/table.txt.tmp $(@D)/table.txt

clean-sweep:
	rm -rf $(OUT)

# The sweep's resolved variables, one NAME=value a line, for pipelines/slurm/sweep.sh.
.PHONY: sweep-vars
sweep-vars:
	@printf '%s=%s\n' SCENE '$(SCENE)' CONCENTRATIONS '$(CONCENTRATIONS)' PHOTONS '$(PHOTONS)' OUT '$(OUT)' \
	  SCENE_INPUTS '$(SCENE_INPUTS)' PARAMS '$(PARAMS)' RUNS '$(notdir $(SWEEP_RUNS))'
