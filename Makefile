# gouge-melt: every stage is a file target; `make help` lists the front door.
SHELL       := /bin/bash
.SHELLFLAGS := -o pipefail -c
PY          := .venv/bin/python
SCENE       ?= demo
R            = results/$(SCENE)
DRY_SCENES  := dry_H9 dry_H22 dry_H45 dry_H90

.PHONY: help setup demo test scene dry bench-dem bench-thermal bench-rock calibrate-angularity clean-scene
.DELETE_ON_ERROR:
.PRECIOUS: results/%/packing.h5 results/%/shear/manifest.json results/%/store.h5 results/%/analysis.h5

help:
	@echo "make demo                  run the small default scene (installs what is missing first)"
	@echo "make test                  run the test suite"
	@echo "make scene SCENE=<name>    run workflow/scenes/<name>.toml -> results/<name>/summary.json"
	@echo "make dry                   the four reference dry scenes ($(DRY_SCENES))"
	@echo "make calibrate-angularity  rolling-resistance sweep on the dry_H45 packing"
	@echo "make bench-dem             shear-stage speed: pipeline vs bare LIGGGHTS, 1 and 2 ranks"
	@echo "make bench-thermal         second thermal pass over dry_H45 vs plain sparse solves"
	@echo "make bench-rock            coupled grains + rock step vs the bare dolfinx rock solve, 1 and 2 ranks"
	@echo "make scene SCENE=kc_calibration / thermal_H45 / thermal_rock   calibration and second passes (need dry_H45)"

setup: .venv/.setup-done build/gouge-liggghts
.venv/.setup-done: workflow/setup.sh requirements.txt
	bash workflow/setup.sh
	touch $@

# LIGGGHTS with the project's fix styles (liggghts_ext/), linked to Debian's libliggghts
build/gouge-liggghts: $(wildcard liggghts_ext/*.cpp liggghts_ext/*.h) liggghts_ext/Makefile | .venv/.setup-done
	$(MAKE) -C liggghts_ext

demo: setup
	$(MAKE) scene SCENE=demo
	@echo "demo: results/demo/summary.json and results/demo/figures/"

test: setup
	$(PY) -m pytest -q tests

scene: setup
	$(MAKE) $(R)/summary.json SCENE=$(SCENE)

dry: setup
	for s in $(DRY_SCENES); do $(MAKE) scene SCENE=$$s || exit 1; done

# --- the stages of one scene ------------------------------------------------------------
# validate first: scene.mk lists the files this scene's stages need (SUMMARY_DEPS)
# dem.json: the scene's DEM sections alone, what pack, shear and store depend on
results/%/scene.json results/%/scene.mk results/%/dem.json: workflow/scenes/%.toml coupling/scene.py | .venv/.setup-done
	$(PY) -m workflow.stages.validate $< --outdir results/$*

ifneq ($(findstring results/,$(MAKECMDGOALS)),)
-include results/$(SCENE)/scene.mk
endif

results/%/packing.h5: results/%/dem.json liggghts_inputs/pack.in liggghts_inputs/common.in
	@mkdir -p results/$*/logs
	$(PY) -m workflow.stages.pack --scene $< --out $@ 2>&1 | tee results/$*/logs/pack.txt

results/%/shear/manifest.json: results/%/dem.json results/%/packing.h5 liggghts_inputs/shear.in liggghts_inputs/common.in build/gouge-liggghts
	$(PY) -m workflow.stages.shear --scene $< --packing results/$*/packing.h5 --out results/$*/shear 2>&1 | tee results/$*/logs/shear.txt

results/%/store.h5: results/%/dem.json results/%/shear/manifest.json
	$(PY) -m workflow.stages.store --scene $< --shear results/$*/shear --out $@ 2>&1 | tee results/$*/logs/store.txt

results/%/analysis.h5: results/%/scene.json results/%/store.h5
	$(PY) -m workflow.stages.analyse --scene $< --store results/$*/store.h5 --out $@ 2>&1 | tee results/$*/logs/analyse.txt

results/%/figures/index.json: results/%/scene.json results/%/store.h5 results/%/analysis.h5
	$(PY) -m workflow.stages.render --scene $< --store results/$*/store.h5 --analysis results/$*/analysis.h5 --out $@ 2>&1 | tee results/$*/logs/render.txt

# network stages read the store of another scene (SOURCE_<scene>, from scene.mk)
results/%/kc_calibration.json: results/%/scene.json
	$(PY) -m workflow.stages.kc_calibration --scene $< --store results/$(SOURCE_$*)/store.h5 --out $@ 2>&1 | tee results/$*/logs/kc_calibration.txt

results/%/thermal.h5: results/%/scene.json
	$(PY) -m workflow.stages.thermal --scene $< --store results/$(SOURCE_$*)/store.h5 --kc $(or $(KC_$*),results/kc_calibration/kc_calibration.json) --out $@ 2>&1 | tee results/$*/logs/thermal.txt

results/%/thermal_rock.h5: results/%/scene.json
	$(PY) -m workflow.stages.thermal_rock --scene $< --store results/$(SOURCE_$*)/store.h5 --kc $(or $(KC_$*),results/kc_calibration/kc_calibration.json) --out $@ 2>&1 | tee results/$*/logs/thermal_rock.txt

results/$(SCENE)/summary.json: results/$(SCENE)/scene.json $(SUMMARY_DEPS)
	$(PY) -m workflow.stages.summary --scene $< --out $@

# --- heavier, named targets ---------------------------------------------------------------
calibrate-angularity: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(PY) -m workflow.calibrate_angularity --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/angularity_calibration

bench-dem: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(PY) -m workflow.bench_dem --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/bench_dem --samples $(or $(BENCH_SAMPLES),1)

bench-thermal: setup
	$(MAKE) scene SCENE=thermal_H45
	$(PY) -m workflow.bench_thermal --scene results/thermal_H45/scene.json --store results/dry_H45/store.h5 --kc results/kc_calibration/kc_calibration.json --out results/bench_thermal

bench-rock: setup
	$(MAKE) scene SCENE=kc_calibration
	$(MAKE) results/thermal_rock/scene.json SCENE=thermal_rock
	$(PY) -m workflow.bench_rock --scene results/thermal_rock/scene.json --store results/dry_H45/store.h5 --kc results/kc_calibration/kc_calibration.json --out results/bench_rock

clean-scene:
	rm -rf results/$(SCENE)
