# mtrc: every target bootstraps .venv/ from the locked versions in constraints.txt.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
PIP_VERSION := 26.3

.PHONY: install run test test-docker lint format clean system-deps

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check "pip==$(PIP_VERSION)"
	$(BIN)/python -m pip install -q --disable-pip-version-check -c constraints.txt -e '.[dev,bench,bridges]'
	@touch $(STAMP)

run: install
	$(BIN)/mtrc serve

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy mtrc

system-deps:
	bash tools/system-deps.sh

test: lint system-deps
	$(BIN)/python -m pytest

# The image built with docker/compose.yaml and started on a docker engine (started here as
# root when none runs); the base comes from Debian packages where no image registry answers.
test-docker: install
	bash tests/docker/run.sh

format: install
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache .hypothesis
