# One-command entry points. Each target first creates or refreshes .venv (idempotent).
SHELL := /bin/bash
ENV := scripts/setup_venv.sh && source scripts/env.sh &&

.PHONY: setup test demo bench layout

setup:
	@scripts/setup_venv.sh

## Run the whole test suite (what CI runs).
test:
	@$(ENV) python -m pytest tests

## Run the main job: everything of the robot stack that exists so far (the shipped policy in
## the sim at the end; DEMO_ARGS=--retrain trains one in the demo instead).
demo:
	@$(ENV) python scripts/demo.py $(DEMO_ARGS)

## Run every benchmark and print its table (benchmark-only references: requirements-bench.txt).
bench:
	@$(ENV) pip install --quiet -r requirements-bench.txt -c requirements.txt && \
		for b in bench/[a-z]*.py; do python "$$b" || exit 1; done

## Draw the taxel layout of both hands to out/taxel_layout.png.
layout:
	@$(ENV) star-draw-taxel-layout --output out/taxel_layout.png
