# Passage: `make demo` sets up and runs the main job; `make test` sets up and runs the checks.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export RERUN_ANALYTICS := off
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup demo test lint typecheck pytest bench mutate screenshots clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check --upgrade pip
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

demo: setup
	$(VENV)/bin/passage demo

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: setup
	$(VENV)/bin/mypy

pytest: setup
	SDL_VIDEODRIVER=dummy SDL_AUDIODRIVER=dummy $(VENV)/bin/pytest

test: lint typecheck pytest

bench: setup
	$(VENV)/bin/passage bench

# Mutation testing (slow, not part of `make test`): every module, or one with MODULE=planner/retraction.py
mutate: setup
	$(PY) tests/mutation.py $(MODULE)

# the README's pictures from real windows under Xvfb (not part of test; installs its tools as root)
screenshots: setup
	PY=$(PY) tools/screenshots.sh

clean:
	rm -rf $(VENV) runs build/mutation .pytest_cache .mypy_cache .ruff_cache
