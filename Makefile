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
DEMO_DIR ?= build/demo
# make demo LIB=../shared/motions/cmu imports a BVH folder into the demo's library too.
LIB ?=
# make refine VIDEO=clip.mp4 CKPT=runs/x: your own footage through the estimator and a refiner.
VIDEO ?=
CKPT ?=
REFINE_DIR ?= build/refine
STAMP := $(VENV)/.installed-$(EXTRAS)

.DEFAULT_GOAL := help
.PHONY: help setup test demo bench clean assets refine

help:  ## list the targets and their variables
	@echo "mocap-refinery targets:"
	@grep -E '^[a-z]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z]+):.*## /  make \1\t/' | expand -t 20
	@echo
	@echo "variables: PYTHON=$(PYTHON) VENV=$(VENV) EXTRAS=$(EXTRAS) (datagen|train|test|all)"
	@echo "           TORCH_VERSION=$(TORCH_VERSION) PYTEST_ARGS='$(PYTEST_ARGS)' DEMO_DIR=$(DEMO_DIR) LIB=$(LIB)"
	@echo "           VIDEO=$(VIDEO) CKPT=$(CKPT) REFINE_DIR=$(REFINE_DIR) (make refine)"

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

test: $(STAMP)  ## run the whole test suite (sets up first when needed)
	@$(PY) -m pytest $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5): that is a failure" >&2; fi; \
	exit $$rc

demo: $(STAMP) assets  ## the closed loop at a small scale: render, estimate, simulate, train, eval, refine to BVH + USD (LIB=BVH folder)
	@echo "== skeleton: smpl24, canonical body"
	@$(PY) -m datagen skeleton
	@echo
	@echo "== motion library: procedural clips$(if $(LIB), + BVH from $(LIB))"
	$(PY) -m datagen motions generate --out $(DEMO_DIR)/library --count 8 --seed 0
	$(if $(LIB),$(PY) -m datagen motions import $(LIB) --out $(DEMO_DIR)/library || true)
	$(PY) -m datagen motions list $(DEMO_DIR)/library
	@clip=$$($(PY) -c "import json; print(sorted(json.load(open('$(DEMO_DIR)/library/library.json'))['clips'])[0])"); \
	$(PY) -m datagen motions export $(DEMO_DIR)/library $$clip --out $(DEMO_DIR)/exports/$$clip.bvh
	@echo
	@echo "== scene: one Cycles still of a sampled subject mid-walk under a bank HDRI"
	$(PY) -m datagen preview --subject 42 --hdri 7 --out $(DEMO_DIR)/preview.png
	@echo
	@echo "== shards: write an analytic example shard, validate it, summarise it"
	$(PY) -m datagen shards example $(DEMO_DIR)/example.h5 --clips 8 --frames 240
	$(PY) -m datagen shards check $(DEMO_DIR)/example.h5
	$(PY) -m datagen shards info $(DEMO_DIR)/example.h5
	@echo
	@echo "== render farm: a tiny job (2 clips x 24 frames, 256 px) on the local executor"
	$(PY) -m datagen render init --preset tiny --clips 2 --frames 24 --resolution 256 256 --out $(DEMO_DIR)/renders --force $(DEMO_DIR)/job.toml
	$(PY) -m datagen render run $(DEMO_DIR)/job.toml
	$(PY) -m datagen render status $(DEMO_DIR)/job.toml
	@echo
	@echo "== estimate: MediaPipe on the renders, fitted and paired; the raw estimator's error"
	$(PY) -m datagen estimate $(DEMO_DIR)/renders --out $(DEMO_DIR)/shards
	$(PY) -m datagen shards report $(DEMO_DIR)/shards
	@echo
	@echo "== simulate: 16 pairs from the procedural library with the default noise model"
	$(PY) -m datagen simulate procedural --out $(DEMO_DIR)/sim --clips 16 --frames 48
	@echo
	@echo "== train: the tiny refiner for 40 steps"
	$(PY) -m trainer fit --shards $(DEMO_DIR)/shards $(DEMO_DIR)/sim --out $(DEMO_DIR)/run --preset tiny --max-steps 40 $(if $(wildcard $(DEMO_DIR)/run/checkpoints/latest),--resume,)
	@echo
	@echo "== eval: the refiner against raw, filters and a SmoothNet-style baseline on the run's test split"
	$(PY) -m trainer eval $(DEMO_DIR)/run --shards $(DEMO_DIR)/shards $(DEMO_DIR)/sim --out $(DEMO_DIR)/report
	@echo
	@echo "== refine: the rendered clips -> BVH and USD"
	$(PY) -m trainer refine $(DEMO_DIR)/run $$(ls $(DEMO_DIR)/shards/*.h5 | head -1) --out $(DEMO_DIR)/refined --format bvh
	$(PY) -m trainer refine $(DEMO_DIR)/run $$(ls $(DEMO_DIR)/shards/*.h5 | head -1) --out $(DEMO_DIR)/refined --format usd
	@echo
	@echo "report: $(DEMO_DIR)/report/report.html   refined BVH + USD: $(DEMO_DIR)/refined/"
	@echo "motion library: $(DEMO_DIR)/library   BVH export: $(DEMO_DIR)/exports/   still: $(DEMO_DIR)/preview.png"
	@echo "renders + contact sheets: $(DEMO_DIR)/renders/   shards: $(DEMO_DIR)/shards/   run: $(DEMO_DIR)/run/"
	@echo "HDRI bank: hdri_bank/ (contact_sheet.png)   rig: blender_assets/"

assets: hdri_bank/manifest.json blender_assets/assets.json  ## build the HDRI bank and the Blender rig template (skips what exists)

hdri_bank/manifest.json blender_assets/assets.json &: | $(STAMP)
	$(PY) -m datagen assets --out .

refine: $(STAMP)  ## your footage -> MediaPipe -> a refiner -> BVH + USD (VIDEO=clip.mp4|frames/ CKPT=run)
	@test -n "$(VIDEO)" -a -n "$(CKPT)" || \
		{ echo "make refine: give VIDEO=clip.mp4 (or a folder of frames) and CKPT=a run folder or checkpoint" >&2; exit 2; }
	$(PY) -m datagen estimate --video $(VIDEO) --out $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).h5
	$(PY) -m trainer refine $(CKPT) $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).h5 --out $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).bvh
	$(PY) -m trainer refine $(CKPT) $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).h5 --out $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).usda
	@echo "refined: $(REFINE_DIR)/$(notdir $(basename $(VIDEO:/=))).bvh and .usda"

bench: $(STAMP)  ## run every benchmark in benchmarks/ and write benchmarks/results.json
	$(PY) benchmarks/run_all.py --out benchmarks/results.json

clean:  ## remove build outputs (keeps .venv)
	rm -rf build .pytest_cache .hypothesis
