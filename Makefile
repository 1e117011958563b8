# mocap-refinery: `make setup`, `make test`, `make demo`; `make help` lists everything.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
# Applied to every install: bpy 5.0.1 needs numpy<2 (see constraints.txt).
CONSTRAINTS := constraints.txt
# Pinned so a CPU-only machine takes the local CPU wheel; on a CUDA machine PyPI's
# torch==2.13.0 is the CUDA build.
TORCH_VERSION ?= 2.13.0
EXTRAS ?= all
PYTEST_ARGS ?=
# make test runs the suite in this many pytest-xdist workers, a test file each (--dist loadfile:
# a module's fixtures are made once); 0 runs it in one process
PYTEST_WORKERS ?= 2
# torch's and BLAS's threads per test worker: the cores shared out among the workers, so that two
# workers' thread pools do not spin against each other (torch trained 2.6x slower so on 2 cores)
TEST_THREADS ?= $(shell w=$(PYTEST_WORKERS); n=$$(nproc); if [ "$$w" -gt 1 ] 2>/dev/null; then t=$$((n / w)); else t=$$n; fi; [ "$$t" -ge 1 ] || t=1; echo $$t)
DEMO_DIR ?= build/demo
# make demo LIB=../shared/motions/cmu imports a BVH folder into the demo's library too.
LIB ?=
# make refine VIDEO=clip.mp4 CKPT=runs/x: your own footage through the estimator and a refiner.
VIDEO ?=
CKPT ?=
REFINE_DIR ?= build/refine
STAMP := $(VENV)/.installed-$(EXTRAS)

# Regeneration at any scale (`make all` = assets datagen estimate calibrate simulate train eval).
WORK ?= build/work
# the render job; `make datagen` writes it with `datagen render init` when missing
JOB ?= $(WORK)/job.toml
JOB_PRESET ?= demo
# more `datagen render init` flags for a new JOB (--clips N --frames N --library DIR ...)
JOB_ARGS ?=
# more `datagen render run` flags (--executor ray --address auto, --workers N)
RUN_ARGS ?=
SHARDS ?= $(WORK)/shards
NOISE ?= $(WORK)/noise.json
# simulated pairs from SIM_LIB with the calibrated noise (0: none)
SIM_CLIPS ?= 0
SIM_LIB ?= procedural
SIM_FRAMES ?= 120
SIM ?= $(WORK)/sim
PRESET ?= tiny
CONFIG ?=
STEPS ?=
MINUTES ?=
RUN ?= $(WORK)/run
# SIM joins when simulate made shards there (none when the simulator is faithful in no category)
TRAIN_SHARDS ?= $(SHARDS) $(if $(filter-out 0,$(SIM_CLIPS)),$(if $(wildcard $(SIM)/*.h5),$(SIM)))
EVAL_SHARDS ?= $(TRAIN_SHARDS)
SPLIT ?= test
SMOOTHNET_STEPS ?=
REPORT ?= $(WORK)/report

# make demo: the closed loop at a small scale (DEMO_* size it; the test suite runs a smaller one).
DEMO_CLIPS ?= 4
DEMO_FRAMES ?= 40
DEMO_HELDOUT_CLIPS ?= 2
DEMO_SIM ?= 120
DEMO_STEPS ?= 600
# the demo's training is sized by time too: at most DEMO_STEPS steps, as many as fit DEMO_MINUTES
DEMO_MINUTES ?= 6
DEMO_CONFIG ?= configs/cpu-tiny.toml

# make corpus: the training corpus (configs/corpus/*.toml), rendered and estimated at once.
CORPUS ?= build/corpus
CORPUS_JOBS ?= configs/corpus
# empty: every task of each job; N: each job's first N tasks (a prefix a later run grows)
CORPUS_TASKS ?=
CORPUS_PROCEDURAL ?= 160
# the CMU clips (empty: procedural motion only); subject 2 is the held-out set's
CMU ?= $(wildcard ../shared/motions/cmu)
# The corpus's CMU clips: every subject but the held-out set's (make's patterns take one %).
HELDOUT_CMU_SUBJECT ?= 02
CORPUS_CMU = $(filter-out $(CMU)/$(HELDOUT_CMU_SUBJECT)_%.bvh,$(wildcard $(CMU)/*.bvh))
ESTIMATE_WORKERS ?= 1
CORPUS_JOB_FILES = $(sort $(wildcard $(CORPUS_JOBS)/*.toml))
# a job file's [motion] library
job_library = $(PY) -c "import sys, tomllib; print(tomllib.load(open(sys.argv[1], 'rb'))['motion']['library'])"
# make heldout: the fixed evaluation set, its shards committed in data/heldout/.
HELDOUT ?= data/heldout
HELDOUT_JOB ?= configs/heldout/heldout.toml
HELDOUT_WORK ?= build/heldout
# make heldout-eval: a refiner on the held-out set (the shipped one's baselines beside it need no corpus;
# another checkpoint's filters and SmoothNet-style baseline come from MODEL_SHARDS, its training shards).
MODEL ?= trainer/shipped_model/refiner.pt
# the refiner this checkout ships (none until make model has shipped one)
SHIPPED_MODEL := $(wildcard trainer/shipped_model/refiner.pt)
MODEL_SHARDS ?=
# a shipped model's baselines: in MODEL when it is the model's folder, else beside its refiner.pt
MODEL_BASELINES = $(wildcard $(if $(wildcard $(MODEL:/=)/.),$(MODEL:/=)/,$(dir $(MODEL)))baselines.pt)
HELDOUT_EVAL ?= build/heldout-eval
# make model: the shipped refiner's recipe, retrained from make corpus (a prefix of MODEL_CORPUS_TASKS
# tasks of each job: the corpus it was trained on): one run per MODEL_CONFIGS entry (in
# MODEL_RUN-<config name>), their best.pt averaged by trainer ensemble when there are several, its
# detail gain tuned on validation (MODEL_RUN/detail-tuned.pt), then its heading correction fitted on the
# training split and chosen on validation (MODEL_RUN/tuned.pt), evaluated on the held-out set and shipped.
MODEL_CONFIGS ?= configs/model-transplant.toml configs/model-transplant-long.toml configs/model-mid.toml configs/model-transplant-long-seed2.toml
MODEL_CORPUS_TASKS ?= 100
MODEL_RUN ?= build/model/run
model_member = $(MODEL_RUN)-$(basename $(notdir $(1)))
MODEL_MEMBERS = $(foreach c,$(MODEL_CONFIGS),$(call model_member,$(c))/checkpoints/best.pt)
MODEL_CHOSEN = $(if $(word 2,$(MODEL_CONFIGS)),$(MODEL_RUN)/ensemble.pt,$(MODEL_MEMBERS))
define fit_model_member
	$(PY) -m trainer fit --shards $(CORPUS)/shards --out $(call model_member,$(1)) \
		$(if $(wildcard $(call model_member,$(1))/checkpoints/latest),--resume,--config $(1))

endef
# A step of make model after the fits: kept when its output ($(1)) is newer than its inputs ($(2)) and was
# made by the same command ($(3), recorded in MODEL_RUN/.NAME.command), so a rerun after a failure goes on
# where it stopped (and does not ship again, which would change the shipped file's SHA-256).
define model_step
	@cmd='$(strip $(3))'; record=$(MODEL_RUN)/.$(notdir $(1)).command; \
	if [ -f $(1) ] && newer=$$(find $(2) -newer $(1)) && [ -z "$$newer" ] && [ "$$(cat $$record 2>/dev/null)" = "$$cmd" ]; then \
		echo "make model: $(1) kept (newer than its inputs, made by the same command)"; \
	else echo "$$cmd"; $(3) && echo "$$cmd" > $$record; fi

endef
MODEL_REPORT ?= build/model/heldout-report
MODEL_NOTES ?= configs/model_card_notes.json
SHIP_TO ?= trainer/shipped_model
HELDOUT_CMU := 02_01 02_02 02_04 02_05 02_06 02_07 02_10

# The folders and files each target writes under, refused empty before any prerequisite runs:
# `REFINE_DIR=` would otherwise put `/clip.h5` at the filesystem root.
paths_refine := REFINE_DIR
paths_demo := DEMO_DIR
paths_corpus := CORPUS
paths_heldout := HELDOUT HELDOUT_WORK
paths_heldout-eval := HELDOUT HELDOUT_EVAL MODEL
paths_model := CORPUS HELDOUT MODEL_RUN MODEL_REPORT SHIP_TO
paths_datagen := WORK JOB
paths_estimate := JOB SHARDS
paths_calibrate := SHARDS NOISE
paths_simulate := WORK SHARDS NOISE SIM
paths_train := RUN
paths_eval := RUN REPORT
paths_all := $(sort $(foreach t,datagen estimate calibrate simulate train eval,$(paths_$(t))))
$(foreach g,$(MAKECMDGOALS),$(foreach v,$(paths_$(g)),$(if $(strip $($(v))),,\
	$(error make $(g): $(v) is empty: give it a path, or leave it out for its default))))

.DEFAULT_GOAL := help
.PHONY: help setup lint test test-fast demo bench clean distclean assets refine datagen estimate calibrate simulate train eval all \
	corpus heldout heldout-eval model
.NOTPARALLEL:

help:  ## list the targets and their variables
	@echo "mocap-refinery targets:"
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z-]+):.*## /  make \1\t/' | expand -t 20
	@echo
	@echo "variables: PYTHON=$(PYTHON) VENV=$(VENV) EXTRAS=$(EXTRAS) (datagen|train|test|all)"
	@echo "           TORCH_VERSION=$(TORCH_VERSION) PYTEST_ARGS='$(PYTEST_ARGS)' PYTEST_WORKERS=$(PYTEST_WORKERS) TEST_THREADS=$(TEST_THREADS) DEMO_DIR=$(DEMO_DIR) LIB=$(LIB)"
	@echo "           VIDEO=$(VIDEO) CKPT=$(CKPT) REFINE_DIR=$(REFINE_DIR) (make refine)"
	@echo "           DEMO_CLIPS=$(DEMO_CLIPS) DEMO_FRAMES=$(DEMO_FRAMES) DEMO_HELDOUT_CLIPS=$(DEMO_HELDOUT_CLIPS) DEMO_SIM=$(DEMO_SIM)"
	@echo "           DEMO_STEPS=$(DEMO_STEPS) DEMO_MINUTES=$(DEMO_MINUTES) DEMO_CONFIG=$(DEMO_CONFIG) (make demo)"
	@echo "  regeneration (make all and its stages), each stage keeping what is already done:"
	@echo "           WORK=$(WORK) JOB=$(JOB) JOB_PRESET=$(JOB_PRESET) JOB_ARGS='$(JOB_ARGS)' RUN_ARGS='$(RUN_ARGS)'"
	@echo "           SHARDS=$(SHARDS) NOISE=$(NOISE) SIM_CLIPS=$(SIM_CLIPS) SIM_LIB=$(SIM_LIB) SIM_FRAMES=$(SIM_FRAMES) SIM=$(SIM)"
	@echo "           PRESET=$(PRESET) CONFIG=$(CONFIG) STEPS=$(STEPS) MINUTES=$(MINUTES) RUN=$(RUN) TRAIN_SHARDS='$(TRAIN_SHARDS)'"
	@echo "           EVAL_SHARDS='$(EVAL_SHARDS)' SPLIT=$(SPLIT) SMOOTHNET_STEPS=$(SMOOTHNET_STEPS) REPORT=$(REPORT)"
	@echo "  corpus and held-out set: CORPUS=$(CORPUS) CORPUS_JOBS=$(CORPUS_JOBS) CORPUS_TASKS=$(CORPUS_TASKS) (empty: all)"
	@echo "           CORPUS_PROCEDURAL=$(CORPUS_PROCEDURAL) CMU=$(CMU) HELDOUT_CMU_SUBJECT=$(HELDOUT_CMU_SUBJECT) (not in the corpus) ESTIMATE_WORKERS=$(ESTIMATE_WORKERS)"
	@echo "           HELDOUT=$(HELDOUT) HELDOUT_JOB=$(HELDOUT_JOB) HELDOUT_WORK=$(HELDOUT_WORK)"
	@echo "  the shipped refiner (make model, make heldout-eval): MODEL_CONFIGS="$(MODEL_CONFIGS)" MODEL_CORPUS_TASKS=$(MODEL_CORPUS_TASKS)"
	@echo "           MODEL_RUN=$(MODEL_RUN) MODEL_REPORT=$(MODEL_REPORT) MODEL_NOTES=$(MODEL_NOTES) SHIP_TO=$(SHIP_TO)"
	@echo "           MODEL=$(MODEL) MODEL_SHARDS=$(MODEL_SHARDS) HELDOUT_EVAL=$(HELDOUT_EVAL)"

$(STAMP): pyproject.toml $(CONSTRAINTS)
	@test -n "$(PYTHON)" || { echo "make setup: no python3.11 or python3 on PATH" >&2; exit 1; }
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || \
		{ echo "make setup: $(PYTHON) is not Python 3.11 (bpy 5.0.1 ships for 3.11 only); pass PYTHON=..." >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install -c $(CONSTRAINTS) torch==$(TORCH_VERSION)
	$(PIP) install -c $(CONSTRAINTS) -e '.[$(EXTRAS)]'
	@touch $@

setup: $(STAMP)  ## create .venv and install the package with every extra (EXTRAS=all)

lint: $(STAMP)  ## ruff check, ruff format --check and the import-linter layering contracts (pyproject.toml)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports --no-logo

test: $(STAMP) lint assets  ## lint, then every test tier: unit, integration, e2e, PYTEST_WORKERS at a time (sets up first when needed)
	@OMP_NUM_THREADS=$(TEST_THREADS) $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadfile $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): that is a failure" >&2; fi; \
	exit $$rc

test-fast: $(STAMP)  ## the unit tier without tests marked slow: the edit loop (under 3 minutes)
	@$(PY) -m pytest tests/unit -m "not slow" $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test-fast: pytest collected no tests (exit 5): that is a failure" >&2; fi; \
	exit $$rc

demo: $(STAMP) assets  ## the closed loop, small: library, render, estimate, calibrate, simulate, train, eval on held-out subjects, refine to BVH + USD (LIB=BVH folder)
	@echo "== skeleton: smpl24, canonical body"
	@$(PY) -m datagen skeleton
	@echo
	@echo "== motion library: $(if $(LIB),the BVH clips of $(LIB),8 procedural clips)"
	$(if $(LIB),$(PY) -m datagen motions import $(LIB) --out $(DEMO_DIR)/library,$(PY) -m datagen motions generate --out $(DEMO_DIR)/library --count 8 --seed 0)
	$(PY) -m datagen motions list $(DEMO_DIR)/library
	@clip=$$($(PY) -c "import json; print(sorted(json.load(open('$(DEMO_DIR)/library/library.json'))['clips'])[0])"); \
	$(PY) -m datagen motions export $(DEMO_DIR)/library $$clip --out $(DEMO_DIR)/exports/$$clip.bvh
	@echo
	@echo "== scene: one Cycles still of a sampled subject mid-walk under a bank HDRI"
	$(PY) -m datagen preview --subject 42 --hdri 7 --out $(DEMO_DIR)/preview.png
	@echo
	@echo "== render farm: $(DEMO_CLIPS) clips x $(DEMO_FRAMES) frames of the library at 256 px on the local executor, a body each"
	@$(MAKE) --no-print-directory datagen WORK=$(DEMO_DIR) JOB_PRESET=tiny \
		JOB_ARGS="--library $(DEMO_DIR)/library --clips $(DEMO_CLIPS) --subjects $(DEMO_CLIPS) --frames $(DEMO_FRAMES) --resolution 256 256"
	@echo
	@echo "== estimate: MediaPipe on the renders, fitted and paired; the raw estimator's error"
	@$(MAKE) --no-print-directory estimate WORK=$(DEMO_DIR)
	$(PY) -m datagen shards report $(DEMO_DIR)/shards
	@echo
	@echo "== calibrate + simulate: the estimator's noise model, checked per category on the rendered clips, then up to $(DEMO_SIM) simulated pairs from the library in the categories where it is faithful"
	@$(MAKE) --no-print-directory simulate WORK=$(DEMO_DIR) SIM_CLIPS=$(DEMO_SIM) SIM_LIB=$(DEMO_DIR)/library SIM_FRAMES=64
	@echo
	@echo "== held-out: $(DEMO_HELDOUT_CLIPS) clips of other subjects and performers, rendered and estimated"
	@$(MAKE) --no-print-directory datagen estimate WORK=$(DEMO_DIR) JOB=$(DEMO_DIR)/heldout.toml SHARDS=$(DEMO_DIR)/heldout-shards \
		JOB_PRESET=tiny JOB_ARGS="--name heldout --out $(DEMO_DIR)/heldout-renders --clips $(DEMO_HELDOUT_CLIPS) --frames $(DEMO_FRAMES) \
		--resolution 256 256 --first-subject 900 --motion-seed 900"
	@echo
	@echo "== train: the tiny refiner ($(DEMO_CONFIG)) for $(DEMO_STEPS) steps or as many as fit $(DEMO_MINUTES) min, on rendered + simulated pairs"
	@$(MAKE) --no-print-directory train WORK=$(DEMO_DIR) SIM_CLIPS=$(DEMO_SIM) CONFIG=$(DEMO_CONFIG) STEPS=$(DEMO_STEPS) MINUTES=$(DEMO_MINUTES)
	@echo
	@echo "== eval: the refiner against raw, filters and a SmoothNet-style baseline on the held-out clips"
	@$(MAKE) --no-print-directory eval WORK=$(DEMO_DIR) SIM_CLIPS=$(DEMO_SIM) SPLIT=heldout \
		EVAL_SHARDS="$(DEMO_DIR)/shards $$(ls $(DEMO_DIR)/sim/*.h5 > /dev/null 2>&1 && echo $(DEMO_DIR)/sim) $(DEMO_DIR)/heldout-shards"
	@echo
	@echo "== refine: one held-out clip -> BVH and USD"
	@clip=$$($(PY) -c "import json; print(json.load(open('$(DEMO_DIR)/report/metrics.json'))['clips'][0])"); \
	shard=$$(ls $(DEMO_DIR)/heldout-shards/*.h5 | head -1); \
	$(PY) -m trainer refine $(DEMO_DIR)/run $$shard --clip $$clip --out $(DEMO_DIR)/refined/$$clip.bvh && \
	$(PY) -m trainer refine $(DEMO_DIR)/run $$shard --clip $$clip --out $(DEMO_DIR)/refined/$$clip.usda
	@echo
	$(if $(SHIPPED_MODEL),@echo "== the shipped refiner on the same held-out clips (its filters and SmoothNet-style baseline as shipped)")
	$(if $(SHIPPED_MODEL),@if [ $(DEMO_DIR)/report-shipped/metrics.json -nt $(SHIPPED_MODEL) ] && \
		[ $(DEMO_DIR)/report-shipped/metrics.json -nt $(DEMO_DIR)/heldout-shards/manifest.json ]; then \
		echo "make demo: $(DEMO_DIR)/report-shipped is newer than the shipped refiner and the held-out shards: kept"; \
	else $(PY) -m trainer eval $(SHIPPED_MODEL) --shards $(DEMO_DIR)/heldout-shards --split heldout \
		--baselines $(dir $(SHIPPED_MODEL))baselines.pt --out $(DEMO_DIR)/report-shipped > /dev/null; fi)
	@echo
	@echo "== the demo's refiner ($(DEMO_DIR)/run, trained above) on the pairs of the $(DEMO_HELDOUT_CLIPS) held-out renders"
	@$(PY) -m trainer headline $(DEMO_DIR)/report
	$(if $(SHIPPED_MODEL),@echo; echo "== the shipped refiner ($(SHIPPED_MODEL)) on the same clips"; \
		$(PY) -m trainer headline $(DEMO_DIR)/report-shipped)
	@echo
	@echo "report: $(DEMO_DIR)/report/report.html   refined BVH + USD: $(DEMO_DIR)/refined/"
	@echo "motion library: $(DEMO_DIR)/library   BVH export: $(DEMO_DIR)/exports/   still: $(DEMO_DIR)/preview.png"
	@echo "renders + contact sheets: $(DEMO_DIR)/renders/   shards: $(DEMO_DIR)/shards/   run: $(DEMO_DIR)/run/"
	@echo "HDRI bank: hdri_bank/ (contact_sheet.png)   rig: blender_assets/"

assets: hdri_bank/manifest.json blender_assets/assets.json  ## build the HDRI bank and the Blender rig template, compiling Anny's kernels once per machine (skips what is current)

# Rebuilt when the code that makes them changes (an old mannequin template, a bank without
# the photographic maps); the bank keeps every map that is already there and valid.
ASSET_SOURCES := $(wildcard datagen/render/assets.py datagen/render/rig.py datagen/scene/body/*.py datagen/scene/hdri/*.py)
hdri_bank/manifest.json blender_assets/assets.json &: $(ASSET_SOURCES) | $(STAMP)
	$(PY) -m datagen assets --out .
	@touch hdri_bank/manifest.json blender_assets/assets.json

corpus: $(STAMP) assets  ## the training corpus: every job of CORPUS_JOBS rendered and estimated into CORPUS/shards, K pairs per render, resumable (CORPUS_TASKS=N: a prefix)
	@test -n "$(CORPUS_JOB_FILES)" || { echo "make corpus: no job files (*.toml) in CORPUS_JOBS=$(CORPUS_JOBS)" >&2; exit 2; }
# a job reading the libraries made here from another folder would render that folder's clips
	@for job in $(CORPUS_JOB_FILES); do lib=$$($(job_library) $$job); case "$$lib" in */procedural-library|*/cmu-library) \
		[ "$$(realpath -m "$$(dirname "$$lib")")" = "$$(realpath -m $(CORPUS))" ] || { echo "make corpus: $$job reads $$lib, \
	not the library made in CORPUS=$(CORPUS); give CORPUS_JOBS jobs whose [motion] library (and output_root) are under it" >&2; exit 2; };; \
		esac; done
	$(PY) -m datagen motions generate --out $(CORPUS)/procedural-library --count $(CORPUS_PROCEDURAL) --seed 1400
	$(if $(CMU),$(PY) -m datagen motions import $(CORPUS_CMU) --out $(CORPUS)/cmu-library,@echo "make corpus: no CMU clips (CMU= empty or ../shared/motions/cmu absent): procedural motion only")
	@set -e; for job in $(CORPUS_JOB_FILES); do \
		lib=$$($(job_library) $$job); \
		if [ -z "$(CMU)" ] && [ "$$(realpath -m "$$lib")" = "$$(realpath -m $(CORPUS)/cmu-library)" ]; then \
			echo "== $$job: skipped (CMU= empty: its library is the CMU clips, even if an earlier run imported them)"; continue; fi; \
		if [ "$$lib" != procedural ] && [ ! -f "$$lib/library.json" ]; then echo "== $$job: skipped (no motion library $$lib)"; continue; fi; \
		echo "== $$job"; \
		$(PY) -m datagen render run $$job --estimate $(CORPUS)/shards --estimate-workers $(ESTIMATE_WORKERS) \
			$(if $(CORPUS_TASKS),--max-tasks $(CORPUS_TASKS)) $(RUN_ARGS); \
	done
	$(PY) -m datagen shards report $(CORPUS)/shards

heldout: $(STAMP) assets  ## the fixed held-out set (HELDOUT_JOB): library, render, K pairs per render, shards into HELDOUT with its job file and code version
	@test -n "$(CMU)" || { echo "make heldout: needs the CMU clips (CMU=../shared/motions/cmu, subject 2): the committed $(HELDOUT)/ was made with them; evaluate on it as it is" >&2; exit 2; }
	@lib=$$($(job_library) $(HELDOUT_JOB)) && [ "$$(realpath -m "$$lib")" = "$$(realpath -m $(HELDOUT_WORK)/library)" ] || \
		{ echo "make heldout: $(HELDOUT_JOB) reads $$lib, not $(HELDOUT_WORK)/library, the one made here (HELDOUT_WORK=$(HELDOUT_WORK)); \
	give HELDOUT_JOB a job whose [motion] library (and output_root) are under it" >&2; exit 2; }
	$(PY) -m datagen motions import $(foreach c,$(HELDOUT_CMU),$(CMU)/$(c).bvh) --out $(HELDOUT_WORK)/library
	$(PY) -m datagen motions generate --out $(HELDOUT_WORK)/library --category idle --count 5 --seed 9001
	$(PY) -m datagen motions generate --out $(HELDOUT_WORK)/library --category locomotion --count 4 --seed 9002
	$(PY) -m datagen motions generate --out $(HELDOUT_WORK)/library --category dynamic --count 3 --seed 9003
	$(PY) -m datagen motions generate --out $(HELDOUT_WORK)/library --category edge-case --count 5 --seed 9004
	$(PY) -m datagen render run $(HELDOUT_JOB) --estimate $(HELDOUT_WORK)/shards --estimate-workers $(ESTIMATE_WORKERS) $(RUN_ARGS)
# staged beside HELDOUT and swapped in whole: an interrupted copy never leaves a held-out set missing shards
	rm -rf $(HELDOUT).new $(HELDOUT).old && mkdir -p $(HELDOUT).new
	cp $(HELDOUT_WORK)/shards/shard-*.h5 $(HELDOUT_WORK)/shards/manifest.json $(HELDOUT).new/
	cp $(HELDOUT_JOB) $(HELDOUT).new/job.toml
	$(PY) -c "from datagen.version import code_version; print(code_version())" > $(HELDOUT).new/code_version.txt
	$(PY) -m datagen shards report $(HELDOUT).new > $(HELDOUT).new/report.txt
	if [ -e $(HELDOUT) ]; then mv $(HELDOUT) $(HELDOUT).old; fi
	mv $(HELDOUT).new $(HELDOUT) && rm -rf $(HELDOUT).old
	@cat $(HELDOUT)/report.txt

model: $(STAMP)  ## retrain the shipped refiner's recipe (a run per MODEL_CONFIGS, averaged by trainer ensemble) on make corpus's first MODEL_CORPUS_TASKS tasks a job, tune its detail gain and heading correction on validation, score on the held-out set, ship into SHIP_TO
	@$(MAKE) --no-print-directory corpus CORPUS_TASKS=$(MODEL_CORPUS_TASKS)
	@test -f $(HELDOUT)/manifest.json || $(MAKE) --no-print-directory heldout
	$(foreach c,$(MODEL_CONFIGS),$(call fit_model_member,$(c)))
	$(if $(word 2,$(MODEL_CONFIGS)),$(call model_step,$(MODEL_RUN)/ensemble.pt,$(MODEL_MEMBERS),\
		$(PY) -m trainer ensemble $(MODEL_MEMBERS) --out $(MODEL_RUN)/ensemble.pt))
	$(call model_step,$(MODEL_RUN)/detail-tuned.pt,$(MODEL_CHOSEN),$(PY) -m trainer tune-detail $(MODEL_CHOSEN) \
		--shards $(CORPUS)/shards --out $(MODEL_RUN)/detail-tuned.pt --min-speed-ratio 0.8 --speed-category locomotion)
	$(call model_step,$(MODEL_RUN)/tuned.pt,$(MODEL_RUN)/detail-tuned.pt,\
		$(PY) -m trainer tune-heading $(MODEL_RUN)/detail-tuned.pt --shards $(CORPUS)/shards --out $(MODEL_RUN)/tuned.pt)
	$(call model_step,$(MODEL_REPORT)/metrics.json,$(MODEL_RUN)/tuned.pt,\
		$(PY) -m trainer eval $(MODEL_RUN)/tuned.pt --shards $(CORPUS)/shards $(HELDOUT) --split heldout --out $(MODEL_REPORT))
	$(call model_step,$(SHIP_TO)/refiner.pt,$(MODEL_RUN)/tuned.pt $(MODEL_REPORT)/metrics.json,\
		$(PY) -m trainer ship $(MODEL_RUN)/tuned.pt --corpus $(CORPUS)/shards \
		--corpus-recipe "make corpus CORPUS_TASKS=$(MODEL_CORPUS_TASKS) (configs/corpus/*.toml, the first $(MODEL_CORPUS_TASKS) tasks of each job)" \
		--heldout-report $(MODEL_REPORT) --heldout-command "make model (trainer eval MODEL_RUN/tuned.pt --shards CORPUS $(HELDOUT) --split heldout)" \
		--notes $(MODEL_NOTES) --out $(SHIP_TO))
	$(PY) -m trainer headline $(MODEL_REPORT)

heldout-eval: $(STAMP)  ## MODEL (default: the shipped refiner) on the held-out set (data/heldout, made by make heldout when missing) -> HELDOUT_EVAL
	@test -f $(HELDOUT)/manifest.json || $(MAKE) --no-print-directory heldout
	$(PY) -m trainer eval $(MODEL) --shards $(HELDOUT) $(MODEL_SHARDS) --split heldout --out $(HELDOUT_EVAL) \
		$(if $(MODEL_BASELINES),--baselines $(MODEL_BASELINES))
	$(PY) -m trainer headline $(HELDOUT_EVAL)

# make refine's files, named after the video (or the frames folder); .NAME.video: the video its stream came from
REFINE_NAME = $(notdir $(basename $(VIDEO:/=)))
REFINE_OUT = $(REFINE_DIR)/$(REFINE_NAME)
refine: $(STAMP)  ## your footage -> MediaPipe -> the shipped refiner (or CKPT=run) -> BVH + USD (VIDEO=clip.mp4|frames/); the estimate is kept while the video is unchanged
	@test -n "$(VIDEO)" || \
		{ echo "make refine: give VIDEO=clip.mp4 (or a folder of frames); CKPT=a run folder or checkpoint replaces the shipped refiner" >&2; exit 2; }
	@test "$(words $(VIDEO))" = 1 || \
		{ echo "make refine: VIDEO='$(VIDEO)': make cannot pass a path with spaces; link or copy it to one without" >&2; exit 2; }
	@$(PY) -c "import sys; from pathlib import Path; from trainer.refine import motion_input as m; \
		sys.exit(Path(sys.argv[1]).suffix.lower() in m.SHARD_SUFFIXES + m.BVH_SUFFIXES + m.MAPPING_SUFFIXES)" $(VIDEO) || \
		{ echo "make refine: VIDEO=$(VIDEO) is motion already, not footage (a video or a folder of frames):" \
		"$(PY) -m trainer refine $(CKPT) $(VIDEO) --out $(REFINE_OUT).bvh refines it" >&2; exit 2; }
	@test -z "$(CKPT)" || test -e "$(CKPT)" || \
		{ echo "make refine: CKPT=$(CKPT): no such checkpoint file or run folder (leave CKPT out for the shipped refiner)" >&2; exit 2; }
# MediaPipe is the slow part: its stream is kept while it is newer than the video it was made from
	@video=$$(realpath -m $(VIDEO)); \
	if [ -e $(VIDEO) ] && [ $(REFINE_OUT).h5 -nt $(VIDEO) ] && [ "$$(cat $(REFINE_DIR)/.$(REFINE_NAME).video 2>/dev/null)" = "$$video" ]; then \
		echo "make refine: $(REFINE_OUT).h5 is newer than $(VIDEO) and estimated from it: kept"; \
	else \
		echo "$(PY) -m datagen estimate --video $(VIDEO) --out $(REFINE_OUT).h5"; \
		$(PY) -m datagen estimate --video $(VIDEO) --out $(REFINE_OUT).h5 && echo "$$video" > $(REFINE_DIR)/.$(REFINE_NAME).video; \
	fi
	$(PY) -m trainer refine $(CKPT) $(REFINE_OUT).h5 --out $(REFINE_OUT).bvh
	$(PY) -m trainer refine $(CKPT) $(REFINE_OUT).h5 --out $(REFINE_OUT).usda
	@echo "refined: $(REFINE_OUT).bvh and .usda"

datagen: $(STAMP) assets  ## render JOB (written from JOB_PRESET + JOB_ARGS when missing); finished tasks are kept
	@if [ -f $(JOB) ]; then $(if $(JOB_ARGS),echo "make datagen: $(JOB) exists: it is the job (JOB_ARGS shape a new one only; edit the file to change it)";,) :; \
	else $(PY) -m datagen render init --preset $(JOB_PRESET) --out $(WORK)/renders $(JOB_ARGS) $(JOB); fi
	$(PY) -m datagen render run $(JOB) $(RUN_ARGS)
	$(PY) -m datagen render status $(JOB)

estimate: $(STAMP)  ## MediaPipe on JOB's finished renders -> paired shards in SHARDS (tasks already estimated are kept)
	@test -f $(JOB) || { echo "make estimate: no job file $(JOB): make datagen JOB=$(JOB) first" >&2; exit 2; }
	@folder=$$($(PY) -m datagen render status $(JOB) --json | $(PY) -c "import json, sys; print(json.load(sys.stdin)['job_folder'])") && \
	echo "$(PY) -m datagen estimate $$folder --out $(SHARDS)" && $(PY) -m datagen estimate "$$folder" --out $(SHARDS)

calibrate: $(NOISE)  ## fit the estimator's noise model from SHARDS into NOISE (again when SHARDS change)

$(NOISE): $(SHARDS)/manifest.json
	$(PY) -m datagen calibrate $(SHARDS) --out $(NOISE)

$(SHARDS)/manifest.json:
	@echo "make: no shards in $(SHARDS) (no manifest.json): make estimate SHARDS=$(SHARDS) first" >&2; exit 2

# The simulator is used only for the categories where it is faithful: SHARDS' own clips are simulated
# (WORK/sim-like), `shards report` compares the two per category (WORK/simulator_check.json), and
# the SIM_CLIPS pairs are drawn from SIM_LIB's clips of the faithful categories (none: no pairs).
simulate: $(if $(filter-out 0,$(SIM_CLIPS)),calibrate)  ## SIM_CLIPS pairs from SIM_LIB with NOISE into SIM, of the categories where simulating SHARDS' clips matches them within 10% (shards already made are kept)
	$(if $(filter-out 0,$(SIM_CLIPS)),$(PY) -m datagen simulate --like $(SHARDS) --noise $(NOISE) --out $(WORK)/sim-like)
	$(if $(filter-out 0,$(SIM_CLIPS)),set -o pipefail; $(PY) -m datagen shards report $(SHARDS) $(WORK)/sim-like \
		--out $(WORK)/simulator_check.json | grep -E '^    |per category .faithful:')
	$(if $(filter-out 0,$(SIM_CLIPS)),$(PY) -m datagen simulate $(SIM_LIB) --noise $(NOISE) --out $(SIM) \
		--clips $(SIM_CLIPS) --frames $(SIM_FRAMES) --faithful-only $(WORK)/simulator_check.json,@echo "make simulate: SIM_CLIPS=0: no simulated pairs")

train: $(STAMP)  ## train a PRESET refiner (CONFIG=file.toml STEPS=N MINUTES=M) on TRAIN_SHARDS into RUN; a stopped run resumes
	$(if $(wildcard $(RUN)/checkpoints/latest),@echo "make train: $(RUN) holds a run: resuming it with its own config (PRESET, CONFIG, STEPS and MINUTES apply to a new RUN)")
	$(PY) -m trainer fit --shards $(TRAIN_SHARDS) --out $(RUN) $(if $(wildcard $(RUN)/checkpoints/latest),--resume,\
		--preset $(PRESET) $(if $(CONFIG),--config $(CONFIG)) $(if $(STEPS),--max-steps $(STEPS)) $(if $(MINUTES),--max-minutes $(MINUTES)))

eval: $(STAMP)  ## RUN on SPLIT against raw, filters and SmoothNet -> REPORT (redone only when RUN has a newer checkpoint)
	@args="$(RUN) --shards $(EVAL_SHARDS) --split $(SPLIT) --out $(REPORT) $(if $(SMOOTHNET_STEPS),--smoothnet-steps $(SMOOTHNET_STEPS))"; \
	if [ -f $(RUN)/checkpoints/latest ] && [ -f $(REPORT)/metrics.json ] && [ $(REPORT)/metrics.json -nt $(RUN)/checkpoints/latest ] \
		&& [ "$$(cat $(REPORT)/.eval-args 2>/dev/null)" = "$$args" ]; then \
		echo "make eval: $(REPORT) is newer than $(RUN)'s latest checkpoint and made with these arguments: kept"; \
	else \
		echo "$(PY) -m trainer eval $$args"; \
		$(PY) -m trainer eval $$args && echo "$$args" > $(REPORT)/.eval-args; \
	fi

all: assets datagen estimate calibrate simulate train eval  ## regenerate everything at the scale the variables set

bench: $(STAMP)  ## run every benchmark in benchmarks/ and write benchmarks/results.json
	$(PY) benchmarks/run_all.py --out benchmarks/results.json

# the corpus's and the held-out set's renders take hours to remake: clean keeps them, distclean does not
KEPT_BY_CLEAN = $(realpath $(CORPUS) $(HELDOUT_WORK))
TOOL_CACHES = .pytest_cache .hypothesis .ruff_cache .import_linter_cache .grimp_cache
clean:  ## remove build outputs but CORPUS and HELDOUT_WORK, folders of build/ (their renders take hours; make distclean removes them too); keeps .venv
	@for path in build/* build/.[!.]*; do \
		[ -e "$$path" ] || continue; \
		case " $(KEPT_BY_CLEAN) " in *" $$(realpath "$$path") "*) echo "make clean: kept $$path (make distclean removes it)";; \
		*) rm -rf "$$path";; esac; \
	done
	rm -rf $(TOOL_CACHES)

distclean:  ## make clean, and the renders it keeps (CORPUS, HELDOUT_WORK): all of build/; keeps .venv
	rm -rf build $(TOOL_CACHES)
