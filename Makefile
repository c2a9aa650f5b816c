# gouge-melt: every stage is a file target; `make help` lists the front door.
# The rules of a scene's stages are written by `validate` from the table of stages
# (coupling/pipeline.py) into results/<scene>/scene.mk, which this Makefile includes.
SHELL       := /bin/bash
.SHELLFLAGS := -o pipefail -c
PY          := .venv/bin/python
SCENE       ?= demo
R            = results/$(SCENE)
# the launcher of every MPI run (LIGGGHTS stages, benches, tests): mpirun, or srun inside SLURM
LAUNCHER    ?= mpirun
export GOUGE_LAUNCHER := $(LAUNCHER)
DRY_SCENES  := dry_H9 dry_H22 dry_H45 dry_H90
REFERENCE_SCENES := $(DRY_SCENES) kc_calibration thermal_H45 thermal_rock

.PHONY: help setup demo test test-fast scene dry flash flash-minerals campaign campaign-graph report paraview test-cluster bench-scale inrun-check inrun-check-fine inrun-check-step bench-inrun reference-tables check-reference save-reference verify-rock dry-profiles \
        numerics numerics-dem numerics-melt extreme calibrate-clumps dry-clumps proxy-comparison proxy-scatter proxy-gather flash-gather bench-dem bench-thermal bench-rock bench-melt calibrate-angularity calibrate-melt melt melt-convergence clean-scene
.DELETE_ON_ERROR:
.PRECIOUS: results/%/packing.h5 results/%/shear/manifest.json results/%/store.h5 results/%/analysis.h5

help:
	@echo "make demo                  run the small default scene (installs what is missing first)"
	@echo "make test                  run the whole test suite (make test-fast: without the slow tests)"
	@echo "make scene SCENE=<name>    run workflow/scenes/<name>.toml -> results/<name>/summary.json"
	@echo "make dry                   the four reference dry scenes ($(DRY_SCENES)); make -j 2 dry runs two at once"
	@echo "make scene SCENE=kc_calibration / thermal_H45 / thermal_rock   calibration and second passes (need dry_H45)"
	@echo "make check-reference SCENE=<name>   compare results/<name>/summary.json with reference/<name>/"
	@echo "make save-reference SCENE=<name>    adopt results/<name>/summary.json as reference/<name>/"
	@echo "make reference-tables      README's result tables from reference/*/summary.json"
	@echo "make verify-rock           the rock operators of thermal_rock against the erf half-space (rates in h, dt)"
	@echo "make dry-profiles          velocity profiles and accommodation zones of the four dry scenes"
	@echo "make calibrate-angularity  rolling-resistance sweep on the dry_H45 packing"
	@echo "make calibrate-clumps      the clumps' shape for mu_steady 0.46 on dryc_H45 (a packing per value)"
	@echo "make dry-clumps            the four dry scenes with clumped grains (dryc_H9 .. dryc_H90); make -j 2 runs two at once"
	@echo "make proxy-comparison      round grains + rolling resistance against clumps, output by output -> results/proxy_comparison"
	@echo "make proxy-gather          the same from the runs here, the others by their saved summaries (reference/<run>/)"
	@echo "make calibrate-melt        bond damping of the melt clusters for 10 Pa s (SPEC 6)"
	@echo "make -j 2 melt             the melt campaign, phi_m = 0..100 % (SPEC 6), results/melt/"
	@echo "make melt-convergence      melt cluster resolution (3 levels) and the density scaling halved"
	@echo "make numerics              error against run time of the thermal pass's and the FEM rock's knobs, results/numerics/"
	@echo "make numerics-dem          the DEM time step alone: 100 um runs of dry_H45 at 0.25 .. 1 x its bound, and past it"
	@echo "make numerics-melt         the melt clusters alone: resolution and bond stiffness at phi_m = 100 and 30 %"
	@echo "make extreme               the stiff and extreme cases of the thermal pass and the refusals, results/extreme/"
	@echo "make campaign [CORES=2]    every reference scene and study in one Make graph (resumes), results/campaign/"
	@echo "make report                results/report/index.html (self-contained) and report.md from what results/ holds"
	@echo "make paraview SCENE=<name> results/<name>/paraview/grains.pvd: the grains as a ParaView time series"
	@echo "make test-cluster          a one-node SLURM here: the demo scenes through sbatch equal the local runs"
	@echo "make bench-dem             shear-stage speed: pipeline vs bare LIGGGHTS, 1 and 2 ranks"
	@echo "make bench-thermal         second thermal pass over dry_H45 vs plain sparse solves"
	@echo "make bench-melt            phi_m = 100 % step rate against the dry gouge on the same packing"
	@echo "make inrun-check           heat conducted inside the DEM run against the second pass (dry_H45, 100 um, 10/1/0.1 m/s)"
	@echo "make inrun-check-fine      the same over dry_H45's first 10 um sampled every 0.01 um (the pass converged)"
	@echo "make inrun-check-step      the same at 0.1 m/s over dry_H45's first 2 um stored at every DEM step"
	@echo "make flash                 melting on the fly: dry_H45 at 1, 3, 10 m/s up to 1 mm (V1, V3 about 1 h each on one core; V10 97 min on its 2 ranks) -> results/flash_H45"
	@echo "make flash-minerals        melting on the fly at 10 m/s: quartz only against a granite's four minerals -> results/flash_minerals"
	@echo "make bench-inrun           cost of the in-run conduction against the heat fix alone (dry_H45 packing)"
	@echo "make bench-scale           weak scaling: L = 100, 200, 400 um on 1 and 2 ranks, DEM and thermal pass, and a 1 mm projection"
	@echo "make bench-rock            coupled grains + rock step vs the bare rock solve, 1 and 2 ranks"

setup: .venv/.setup-done build/gouge-liggghts build/libgouge_sparse.so
.venv/.setup-done: workflow/setup.sh requirements.txt
	bash workflow/setup.sh
	touch $@

# the sparse Cholesky of the network passes (coupling/native/), loaded by coupling.native
build/libgouge_sparse.so: coupling/native/sparse_cholesky.c | .venv/.setup-done
	@mkdir -p build
	gcc -O3 -std=c99 -Wall -Wextra -fPIC -shared -pthread $< -o $@.tmp -lm && mv -f $@.tmp $@

# LIGGGHTS with the project's fix styles (liggghts_ext/), linked to Debian's libliggghts;
# profile-guided, trained on the behaviour stamps' canonical runs (liggghts_ext/Makefile)
build/gouge-liggghts: $(wildcard liggghts_ext/*.cpp liggghts_ext/*.h liggghts_ext/styles/*.h) liggghts_ext/Makefile | .venv/.setup-done
	$(MAKE) -C liggghts_ext TRAIN="cd $(CURDIR) && $(CURDIR)/$(PY) -m workflow.stamp --train --binary"

# its behaviour stamps (workflow/stamp.py): rewritten only when a canonical run of the feature
# (dry, melt, inrun, flash, clumps) gives other digits, so a rebuild or a deck edit that changes
# nothing reruns nothing (the packings depend on them too, not on the decks' times)
# (the .checked marker says when the binary was last checked; the stamp keeps its time if equal)
.PRECIOUS: build/stamps/%.sha build/stamps/%.checked
build/stamps/%.sha: build/stamps/%.checked ;
build/stamps/%.checked: build/gouge-liggghts liggghts_inputs/shear.in liggghts_inputs/common.in liggghts_inputs/pack.in workflow/stages/shear.py workflow/stages/pack.py workflow/stamp.py | .venv/.setup-done
	$(PY) -m workflow.stamp --feature $* --binary build/gouge-liggghts --out build/stamps/$*.sha
	@touch $@

demo: setup
	$(MAKE) scene SCENE=demo
	@echo "demo: results/demo/summary.json and results/demo/figures/"

# the whole suite, then a check that it left the working tree as it found it
test: setup
	$(PY) -m pytest -q tests
	@if git rev-parse --git-dir >/dev/null 2>&1 && [ -n "$$(git status --porcelain --untracked-files=all -- . ':!results' ':!.venv' ':!build')" ]; then \
	  echo "make test left files in the working tree:"; git status --porcelain --untracked-files=all -- . ':!results' ':!.venv' ':!build'; exit 1; fi

test-fast: setup
	$(PY) -m pytest -q -m "not slow" tests

scene: setup
	$(MAKE) $(R)/summary.json SCENE=$(SCENE)

# each scene in its own make (its own scene.mk); -j 2 runs two scenes side by side, the
# longest first (dry_H90 on one core while H45, H22 and H9 follow each other on the other)
DRY_LONGEST_FIRST := dry_H90 dry_H45 dry_H22 dry_H9
dry: setup
	$(MAKE) $(addprefix dry-scene-,$(DRY_LONGEST_FIRST))
dry-scene-%:
	$(MAKE) scene SCENE=$*

# --- the stages of one scene ------------------------------------------------------------
# validate first: it writes the scene's rules (scene.mk) and the DEM sections (dem.json).
# scene.json and dem.json are rewritten only when their content changes, so a stage reruns
# only when what it reads changed; `make -n` cannot know that and lists every stage after a
# validate it would run.
results/%/scene.json results/%/scene.mk results/%/dem.json: workflow/scenes/%.toml coupling/scene.py coupling/pipeline.py workflow/stages/validate.py | .venv/.setup-done
	$(PY) -m workflow.stages.validate $< --outdir results/$*

# the rules of SCENE (and of every scene in SCENES, for goals of several scenes at once)
ifneq ($(findstring results/,$(MAKECMDGOALS)),)
-include $(foreach s,$(SCENE) $(SCENES),results/$(s)/scene.mk)
endif

# --- reference results --------------------------------------------------------------------
check-reference:
	$(PY) -m workflow.reference check --scene $(SCENE)

# adopt a fresh run as the reference (then make reference-tables, and commit reference/)
save-reference:
	$(PY) -m workflow.reference save --scene $(SCENE)

reference-tables:
	$(PY) -m workflow.reference tables --readme README.md

verify-rock: setup
	@mkdir -p results/verify_rock
	$(PY) -m fem.verify --out results/verify_rock/verify.json

dry-profiles: setup
	$(MAKE) dry
	$(PY) -m workflow.dry_profiles --analyses $(foreach s,$(DRY_SCENES),results/$(s)/analysis.h5) --out results/dry_profiles/velocity_profiles.png

# --- heavier, named targets ---------------------------------------------------------------
calibrate-angularity: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(PY) -m workflow.calibrate_angularity --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/angularity_calibration

# clumped grains (issue 14): the clumps' shape for mu_steady 0.46 on dryc_H45 (a packing per value)
calibrate-clumps: setup
	$(MAKE) results/dryc_H45/dem.json SCENE=dryc_H45
	$(PY) -m workflow.calibrate_clumps --scene results/dryc_H45/dem.json --out results/clump_calibration $(if $(VALUES),--values $(VALUES)) $(if $(RATIO),--sphere-ratio $(RATIO)) $(if $(SPHERES),--spheres $(SPHERES)) $(if $(ASPECT),--aspect $(ASPECT)) $(if $(LAYOUT),--layout $(LAYOUT)) $(if $(BEND),--bend $(BEND))

# the clumped reference scenes (issue 14) and the comparison with the round grains' proxy
CLUMP_SCENES := dryc_H9 dryc_H22 dryc_H45 dryc_H90
dry-clumps: setup
	$(MAKE) $(addprefix dry-scene-,dryc_H90 dryc_H45 dryc_H22 dryc_H9)
PROXY_ROUND  := results/dry_H45 results/dry_H90 results/kc_calibration results/thermal_H45
PROXY_CLUMPS := results/dryc_H45 results/dryc_H90 results/thermalc_H45
# the round grains' trajectory scatter: thermal_H45's protocol over dry_H45 of seeds 2 and 3
PROXY_SCATTER := results/thermal_H45_seed2 results/thermal_H45_seed3
proxy-comparison: setup
	$(MAKE) $(addsuffix /summary.json,$(PROXY_ROUND) $(PROXY_CLUMPS)) SCENE=dry_H45 SCENES="dry_H45 dry_H90 kc_calibration thermal_H45 dryc_H45 dryc_H90 thermalc_H45"
	$(PY) -m workflow.proxy_comparison --round $(PROXY_ROUND) --clumps $(PROXY_CLUMPS) --out results/proxy_comparison \
	  $(if $(wildcard $(addsuffix /summary.json,$(PROXY_SCATTER))),--scatter $(PROXY_SCATTER),)
# the scatter's runs (dry_H45_seed2/3 and their thermal passes: about 35 min each on a free core)
proxy-scatter: setup
	$(MAKE) $(addsuffix /summary.json,$(PROXY_SCATTER) results/dry_H45_seed2 results/dry_H45_seed3) SCENE=thermal_H45_seed2 SCENES="dry_H45_seed2 dry_H45_seed3 thermal_H45_seed2 thermal_H45_seed3"
# the same from what results/ holds, a run not here counting by its saved summary (reference/<run>/)
proxy-gather: setup
	$(PY) -m workflow.proxy_comparison --round $(PROXY_ROUND) --clumps $(PROXY_CLUMPS) --out results/proxy_comparison --saved --partial \
	  --scatter $(PROXY_SCATTER)

# SPEC 6 melt campaign: phi_m = 0..100 % of the central 8 um of dry_H45, 300 um each
# (make -j 2 melt runs two scenes side by side; each resumes from its restart files)
MELT_SCENES := melt_phi00 melt_phi05 melt_phi10 melt_phi20 melt_phi30 melt_phi40 melt_phi50 \
               melt_phi60 melt_phi70 melt_phi80 melt_phi90 melt_phi100
melt: setup
	$(MAKE) $(addprefix melt-scene-,$(MELT_SCENES))
	$(MELT_CMD)
melt-scene-%:
	$(MAKE) scene SCENE=$*

# SPEC 6: the bond damping that gives the fully molten layer 10 Pa s (runs resume; ~1 h on 2 cores)
calibrate-melt: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(MAKE) results/melt_calibration/scene.json SCENE=melt_calibration
	$(PY) -m workflow.calibrate_melt --scene results/melt_calibration/scene.json --packing results/dry_H45/packing.h5 --out results/melt_calibration_fit --summary results/melt_calibration/calibration.json $(if $(VALUES),--values $(VALUES)) $(if $(SET),--set $(SET))

# SPEC 6 checks: cluster resolution (3 levels at phi_m = 100 and 30 %) and the density
# scaling or the step halved, 60 um runs of melt_calibration (runs resume; about 3 h on 2 cores at 2.5e-11 s)
melt-convergence: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(MAKE) results/melt_calibration/scene.json SCENE=melt_calibration
	$(PY) -m workflow.melt_convergence --scene results/melt_calibration/scene.json --packing results/dry_H45/packing.h5 --out results/melt_convergence $(if $(LEVELS),--levels $(LEVELS))

bench-melt: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(MAKE) results/melt_calibration/scene.json SCENE=melt_calibration
	$(PY) -m workflow.bench_melt --scene results/melt_calibration/scene.json --packing results/dry_H45/packing.h5 --out results/bench_melt

bench-dem: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(MAKE) results/dryc_H45/packing.h5 SCENE=dryc_H45
	$(PY) -m workflow.bench_dem --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/bench_dem --samples $(or $(BENCH_SAMPLES),1) --instructions $(or $(BENCH_INSTRUCTIONS),200) \
	  --clumps-scene results/dryc_H45/dem.json --clumps-packing results/dryc_H45/packing.h5

bench-thermal: setup
	$(MAKE) scene SCENE=thermal_H45
	$(PY) -m workflow.bench_thermal --scene results/thermal_H45/scene.json --store results/dry_H45/store.h5 --kc results/kc_calibration/kc_calibration.json --out results/bench_thermal

# heat conducted in the run (issue 13) against the second pass over the same run: dry_H45's
# first 100 um at 10, 1 and 0.1 m/s, stored every 0.25 um (about 25 min on 2 cores)
INRUN_SCENES := inrun_H45_V10 inrun_H45_V1 inrun_H45_V01
inrun-check: setup
	$(MAKE) $(foreach s,$(INRUN_SCENES),results/$(s)/store.h5) SCENE=$(firstword $(INRUN_SCENES)) SCENES="$(INRUN_SCENES)"
	$(INRUN_CMD)
INRUN_CMD = $(PY) -m workflow.inrun_check --stores $(foreach s,$(INRUN_SCENES),results/$(s)/store.h5) --out results/inrun_check
# the same check converged in the sampling: dry_H45's first 10 um stored every 0.01 um (20 DEM
# steps), the pass over every 1st, 5th and 25th sample, 4 implicit steps per 0.01 um (about 20 min
# on one core, 8 GB of dumps)
INRUN_FINE_SCENES := inrun_fine_H45_V10 inrun_fine_H45_V1 inrun_fine_H45_V01
inrun-check-fine: setup
	$(MAKE) results/inrun_check_fine/summary.json SCENE=$(firstword $(INRUN_FINE_SCENES)) SCENES="$(INRUN_FINE_SCENES)"
INRUN_FINE_CMD = $(PY) -m workflow.inrun_check --stores $(foreach s,$(INRUN_FINE_SCENES),results/$(s)/store.h5) --strides 1,5,25 --substeps 100 --out results/inrun_check_fine
results/inrun_check_fine/summary.json: $(foreach s,$(INRUN_FINE_SCENES),results/$(s)/store.h5)
	$(INRUN_FINE_CMD)
# the same at 0.1 m/s, where a contact that opens and closes between samples matters: dry_H45's
# first 2 um stored at every DEM step (0.0005 um), the pass over every 1st, 4th and 20th sample,
# one implicit step per DEM step (about 15 min on one core, 13 GB of dumps)
INRUN_STEP_SCENES := inrun_step_H45_V01
inrun-check-step: setup
	$(MAKE) results/inrun_check_step/summary.json SCENE=$(firstword $(INRUN_STEP_SCENES)) SCENES="$(INRUN_STEP_SCENES)"
INRUN_STEP_CMD = $(PY) -m workflow.inrun_check --stores $(foreach s,$(INRUN_STEP_SCENES),results/$(s)/store.h5) --strides 1,4,20 --substeps 500 --out results/inrun_check_step
results/inrun_check_step/summary.json: $(foreach s,$(INRUN_STEP_SCENES),results/$(s)/store.h5)
	$(INRUN_STEP_CMD)

# melting on the fly (issue 13, SPEC 7): dry_H45 at 1, 3 and 10 m/s up to 1 mm, heat conducted
# in the run into the rock chain, grains turned into melt clusters as they melt (a run that does
# not melt about 1 h on one core at the step before melt; V10 about 3 h, its melt cascade slowing it
# from 500 to 80 steps/s, 190 on 2 ranks at 900 um; they resume from their restart files), gathered
# with the melting-off check
FLASH_SCENES := flash_H45_V10 flash_H45_V3 flash_H45_V1
flash: setup
	$(MAKE) $(foreach s,$(FLASH_SCENES),results/$(s)/summary.json) results/inrun_check_fine/summary.json results/inrun_check_step/summary.json SCENE=$(firstword $(FLASH_SCENES)) SCENES="$(FLASH_SCENES) $(INRUN_FINE_SCENES) $(INRUN_STEP_SCENES)"
	$(FLASH_CMD)
FLASH_CMD = $(PY) -m workflow.flash_study --runs $(foreach s,$(FLASH_SCENES),results/$(s)) --inrun-check results/inrun_check_fine/summary.json results/inrun_check_step/summary.json --out results/flash_H45
# the same from the runs that are here and the saved summaries (make save-reference SCENE=<run>) of
# those that are not: a campaign over several sessions on machines that keep no results/
flash-gather: setup
	$(FLASH_CMD) --saved
	$(FLASH_MINERALS_CMD) --saved
# quartz only against a granite's four minerals, at 10 m/s (the same runs' length and loading)
FLASH_MINERAL_SCENES := flash_minerals_quartz flash_minerals_granite
flash-minerals: setup
	$(MAKE) $(foreach s,$(FLASH_MINERAL_SCENES),results/$(s)/summary.json) SCENE=$(firstword $(FLASH_MINERAL_SCENES)) SCENES="$(FLASH_MINERAL_SCENES)"
	$(FLASH_MINERALS_CMD)
FLASH_MINERALS_CMD = $(PY) -m workflow.flash_study --runs $(foreach s,$(FLASH_MINERAL_SCENES),results/$(s)) --out results/flash_minerals
results/inrun_check/summary.json: $(foreach s,$(INRUN_SCENES),results/$(s)/store.h5)
	$(INRUN_CMD)

# the in-run conduction's cost against fix heat/friction alone, same packing and steps
bench-inrun: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(PY) -m workflow.bench_inrun --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/bench_inrun

# weak scaling: dry_H45's packing tiled to L = 100, 200, 400 um, shear and second pass on 1 and 2 ranks
bench-scale: setup
	$(MAKE) scene SCENE=kc_calibration
	$(MAKE) results/thermal_H45/scene.json SCENE=thermal_H45
	$(PY) -m workflow.bench_scale --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --thermal-scene results/thermal_H45/scene.json --kc $(KC) --out results/bench_scale

bench-rock: setup
	$(MAKE) scene SCENE=kc_calibration
	$(MAKE) results/thermal_rock/scene.json SCENE=thermal_rock
	$(PY) -m workflow.bench_rock --scene results/thermal_rock/scene.json --store results/dry_H45/store.h5 --kc results/kc_calibration/kc_calibration.json --out results/bench_rock

# the commands of the studies, shared by their own targets and by the campaign's rules
KC            := results/kc_calibration/kc_calibration.json
NUMERICS_THERMAL_CMD  = $(PY) -m workflow.numerics thermal --scene results/thermal_H45/scene.json --store results/dry_H45/store.h5 --kc $(KC) --substeps 1,2,4,8,16,32 --strides 1,2,5,10,25,50 --interval-substeps 4 --out results/numerics
NUMERICS_ROCK_CMD     = $(PY) -m workflow.numerics rock --scene results/thermal_rock/scene.json --store results/dry_H45/store.h5 --kc $(KC) --out results/numerics
NUMERICS_INTERVAL_CMD = $(PY) -m workflow.numerics interval --scene results/thermal_H45/scene.json --store results/numerics_H45_fine/store.h5 --kc $(KC) --out results/numerics
NUMERICS_DEM_CMD      = $(PY) -m workflow.numerics_dem --scene results/dry_H45/scene.json --packing results/dry_H45/packing.h5 --out results/numerics
NUMERICS_MELT_CMD     = $(PY) -m workflow.numerics_melt --scene results/extreme_phi100/scene.json --packing results/extreme_phi100/packing.h5 --out results/numerics
EXTREME_CMD           = $(PY) -m workflow.extreme --scene results/thermal_H45/scene.json --store results/dry_H45/store.h5 --kc $(KC) --out results/extreme
MELT_CMD              = $(PY) -m workflow.melt_campaign --summaries $(foreach s,$(MELT_SCENES),results/$(s)/summary.json) --out results/melt

numerics: setup
	$(MAKE) scene SCENE=thermal_H45
	$(MAKE) results/thermal_rock/scene.json SCENE=thermal_rock
	$(NUMERICS_THERMAL_CMD)
	$(NUMERICS_ROCK_CMD)
	$(MAKE) results/numerics_H45_fine/store.h5 SCENE=numerics_H45_fine
	$(NUMERICS_INTERVAL_CMD)
	$(MAKE) numerics-dem
	$(MAKE) numerics-melt

# the melt clusters' resolution and bond stiffness: 30 um runs of the demo gouge's molten centre
# (extreme_phi100) at phi_m = 100 and 30 % (runs resume; about 1 h on 2 cores)
numerics-melt: setup
	$(MAKE) scene SCENE=extreme_phi100
	$(NUMERICS_MELT_CMD)

# the DEM step: 100 um runs of dry_H45 at 0.25 .. 1 x its bound and past it (runs resume; about 1 h on 2 cores)
numerics-dem: setup
	$(MAKE) results/dry_H45/packing.h5 SCENE=dry_H45
	$(NUMERICS_DEM_CMD)

extreme: setup
	$(MAKE) scene SCENE=thermal_H45
	$(MAKE) scene SCENE=extreme_sigma1GPa
	$(MAKE) scene SCENE=demo
	$(MAKE) scene SCENE=extreme_seed2
	$(MAKE) scene SCENE=extreme_seed3
	$(MAKE) scene SCENE=extreme_phi100
	$(EXTREME_CMD)

clean-scene:
	rm -rf results/$(SCENE)

# the report of whatever results/ holds (numbers from reference/ for scenes not run here)
report: setup
	$(PY) -m workflow.report --results results --out results/report

# one scene's grains as a ParaView time series (VTU per sample + PVD), written with meshio
paraview: setup
	$(MAKE) results/$(SCENE)/paraview/grains.pvd SCENE=$(SCENE)
results/%/paraview/grains.pvd: results/%/store.h5 workflow/export.py
	$(PY) -m workflow.export --store $< $(if $(wildcard results/$*/analysis.h5),--analysis results/$*/analysis.h5) --out $@

# a one-node SLURM on this machine (Debian's slurm-wlm and munge, config in workflow/cluster/),
# the demo scenes submitted through sbatch from a copy of the checkout, compared with local runs
test-cluster: setup
	bash workflow/cluster/local_slurm.sh install
	bash workflow/cluster/local_slurm.sh start
	SLURM_CONF=$(CURDIR)/build/slurm/slurm.conf $(PY) -m workflow.cluster check --out results/test_cluster; \
	  rc=$$?; bash workflow/cluster/local_slurm.sh stop; exit $$rc

# --- the campaign ---------------------------------------------------------------------------
# make campaign [CORES=N] [SCHEDULER=slurm]: every reference scene and study in one Make graph
# (every scene's scene.mk included together), make -j J with J x the widest scene's LIGGGHTS
# ranks <= CORES (CORES: default make's own -j, else the machine's cores); a second call does
# only what is missing or out of date; the wall-clock of every stage in results/campaign/.
CORES     ?=
SCHEDULER ?= local
EXTREME_SCENES   := demo extreme_sigma1GPa extreme_seed2 extreme_seed3 extreme_phi100
# longest and most needed first: Make starts the chains in this order
CAMPAIGN_SCENES  ?= dry_H45 $(FLASH_SCENES) $(FLASH_MINERAL_SCENES) dry_H90 kc_calibration thermal_H45 thermal_rock dry_H22 dry_H9 numerics_H45_fine \
                    $(INRUN_SCENES) $(INRUN_FINE_SCENES) $(INRUN_STEP_SCENES) $(EXTREME_SCENES) $(MELT_SCENES)
CAMPAIGN_STUDIES ?= numerics_thermal numerics_rock numerics_interval numerics_dem numerics_melt extreme inrun_check inrun_check_fine inrun_check_step melt flash \
                    flash_minerals
STUDY             = results/campaign/studies
campaign: setup
	+$(PY) -m workflow.campaign run --cores "$(CORES)" --scheduler $(SCHEDULER) --scenes $(CAMPAIGN_SCENES) --studies $(CAMPAIGN_STUDIES)

# the campaign's graph: every campaign scene's rules (CAMPAIGN=1: a SLURM job of one stage)
ifneq ($(filter campaign-graph,$(MAKECMDGOALS))$(CAMPAIGN),)
-include $(foreach s,$(CAMPAIGN_SCENES),results/$(s)/scene.mk)
endif
campaign-graph: $(foreach s,$(CAMPAIGN_SCENES),results/$(s)/summary.json) $(foreach s,$(CAMPAIGN_STUDIES),$(STUDY)/$(s).json)

# a study is one file target: its record is written when it succeeds (the study resumes its runs);
# the numerics studies merge into one summary under a lock, so they may run side by side
$(STUDY)/numerics_thermal.json: results/thermal_H45/summary.json
	+$(PY) -m workflow.campaign study --name numerics_thermal --out $@ -- $(NUMERICS_THERMAL_CMD)
$(STUDY)/numerics_rock.json: results/thermal_rock/summary.json
	+$(PY) -m workflow.campaign study --name numerics_rock --out $@ -- $(NUMERICS_ROCK_CMD)
$(STUDY)/numerics_interval.json: results/numerics_H45_fine/summary.json results/kc_calibration/summary.json
	+$(PY) -m workflow.campaign study --name numerics_interval --out $@ -- $(NUMERICS_INTERVAL_CMD)
$(STUDY)/numerics_dem.json: results/dry_H45/summary.json
	+$(PY) -m workflow.campaign study --name numerics_dem --out $@ -- $(NUMERICS_DEM_CMD)
$(STUDY)/numerics_melt.json: results/extreme_phi100/summary.json
	+$(PY) -m workflow.campaign study --name numerics_melt --out $@ -- $(NUMERICS_MELT_CMD)
$(STUDY)/extreme.json: results/thermal_H45/summary.json $(foreach s,$(EXTREME_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name extreme --out $@ -- $(EXTREME_CMD)
$(STUDY)/inrun_check.json: $(foreach s,$(INRUN_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name inrun_check --out $@ -- $(INRUN_CMD)
$(STUDY)/inrun_check_fine.json: $(foreach s,$(INRUN_FINE_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name inrun_check_fine --out $@ -- $(INRUN_FINE_CMD)
$(STUDY)/inrun_check_step.json: $(foreach s,$(INRUN_STEP_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name inrun_check_step --out $@ -- $(INRUN_STEP_CMD)
$(STUDY)/flash.json: $(foreach s,$(FLASH_SCENES),results/$(s)/summary.json) $(STUDY)/inrun_check_fine.json $(STUDY)/inrun_check_step.json
	+$(PY) -m workflow.campaign study --name flash --out $@ -- $(FLASH_CMD)
$(STUDY)/flash_minerals.json: $(foreach s,$(FLASH_MINERAL_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name flash_minerals --out $@ -- $(FLASH_MINERALS_CMD)
$(STUDY)/melt.json: $(foreach s,$(MELT_SCENES),results/$(s)/summary.json)
	+$(PY) -m workflow.campaign study --name melt --out $@ -- $(MELT_CMD)
