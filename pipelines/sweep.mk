# The reference sweep (SPEC §3): spectra → mesh → trace → analyze → report
# over concentrations, with make's dependency tracking. Included by ../Makefile.
# (Filled in by the analyze/report work; until then it runs the stages that exist.)

SCENE          ?= data/scenes/white-led.toml
OUT            ?= out/sweep

.PHONY: sweep
sweep: build
	mkdir -p $(OUT)
	$(STOKES) spectra $(SCENE) -o $(OUT)/scene.spectra
