# flap — the two commands a newcomer needs are `make demo` and `make test`.
SHELL := /bin/bash
ENV := source tools/env.sh
PYTEST_ARGS ?=

.PHONY: setup build demo lint test test-faults bench clean help

help:
	@echo "make demo   simulated tunnel experiment end to end (bootstraps first)"
	@echo "make test   ruff, then the whole test suite (bootstraps first)"
	@echo "make lint   ruff only (ruff.toml)"
	@echo "make test-faults  kill -9 each node mid-sweep and check nothing is lost (a few minutes)"
	@echo "make setup  create/refresh .venv (if no ROS 2 Jazzy is sourced) and colcon build"
	@echo "make bench  run the benchmarks under bench/ and print their figures"

setup:
	@bash tools/setup.sh

build: setup

demo: setup
	@$(ENV) && flap-demo

lint: setup
	@$(ENV) && ruff check src test bench tools

test: setup
	@$(ENV) && ruff check src test bench tools && python -m pytest test --ignore=test/faults $(PYTEST_ARGS)

test-faults: setup
	@$(ENV) && python -m pytest test/faults $(PYTEST_ARGS)

bench: setup
	@$(ENV) && for b in bench/bench_*.py; do echo "== $$b"; python $$b || exit 1; done

clean:
	rm -rf build install log .venv-stamps
