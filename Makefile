# Two entry points do all the set-up on a fresh machine:
#   make run    create .venv, install, then run the app
#   make test   create .venv, install the test extras and Chromium, lint, then pytest
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
PYTEST_ARGS ?= -n 2

.PHONY: run test lint venv test-deps browser postgres clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Reinstall whenever the project's metadata changes.
# The compiled rollout is compiled once here and cached on disk (numba's cache, beside
# its module): no server start or test pays for it.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e .
	$(PY) -c 'from prefpolicy.core.sim.compiled import main; main()'
	touch $@

$(TEST_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test,dask,gym]'
	$(PY) -c 'from prefpolicy.core.sim.compiled import main; main()'
	touch $(STAMP) $@

venv: $(STAMP)

# openapi-python-client, for the test that generates a client from the schema: in a
# virtualenv of its own, since it pins httpx and typer older than the project's.
GENERATOR := $(VENV)/generator/bin/openapi-python-client
$(GENERATOR): | $(PY)
	$(PYTHON) -m venv $(VENV)/generator
	$(VENV)/generator/bin/pip install --quiet openapi-python-client==0.29.1

test-deps: $(TEST_STAMP) browser postgres $(GENERATOR)

# Browser tests drive Debian's Chromium; a test tool cannot download a browser here.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the browser tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# The PostgreSQL tests start a throwaway server from Debian's binaries
# (/usr/lib/postgresql/<version>/bin; the package also creates the unprivileged
# postgres user that runs it when the tests run as root).
postgres:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || { \
	  echo "installing Debian's postgresql for the PostgreSQL tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null; }

run: $(STAMP)
	$(VENV)/bin/prefpolicy serve

# Lint (ruff: pyflakes' rules) and types (mypy, the modules pyproject.toml lists).
lint: $(TEST_STAMP)
	$(VENV)/bin/ruff check backend tests
	$(VENV)/bin/mypy

test: test-deps lint
	OPENAPI_PYTHON_CLIENT=$(GENERATOR) $(PY) -m pytest $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) .pytest_cache simulation.html
