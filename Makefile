# Two commands do all set-up on a fresh machine:
#   make demo   - the paper's scenario end to end
#   make test   - the whole test suite, notebooks included
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= runs/paper
# The exact versions CI tested (requirements/py3.X.txt, `make lock` writes it); LOCK= installs the ranges alone.
PYVER  := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')
LOCK   ?= $(wildcard requirements/py$(PYVER).txt)

.PHONY: demo test test-fast test-browser lab venv lock clean

$(STAMP): pyproject.toml $(LOCK)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(if $(LOCK),--constraint $(LOCK)) -e '.[test]'
	$(VENV)/bin/python -m mmtrack.model.arms --prepare
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/mmtrack check data/paper.yaml
	$(VENV)/bin/mmtrack run data/paper.yaml --out $(OUT) --force

test: $(STAMP)
	$(VENV)/bin/ruff check .
	MMTRACK_SHORT=1 $(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --ignore=tests/browser tests
	MMTRACK_SHORT=1 $(VENV)/bin/python -m pytest -q --nbval-lax --nbval-current-env -p no:randomly notebooks

# Inner loop: everything but the slow tests.
test-fast: $(STAMP)
	$(VENV)/bin/ruff check .
	MMTRACK_SHORT=1 $(VENV)/bin/python -m pytest -q -n 2 -m "not slow" --ignore=tests/browser tests

# The notebooks in a real browser (JupyterLab + Debian's chromium via Playwright) and a Meshcat recording.
test-browser: $(STAMP)
	VENV=$(VENV) bash .ci/browser-setup.sh
	MMTRACK_SHORT=1 $(VENV)/bin/python -m pytest -q tests/browser

# Re-resolve the lock of this Python from pyproject.toml's ranges (pip-tools); commit the result.
lock: $(STAMP)
	$(PY) -m pip install --quiet "pip-tools>=7.4"
	$(VENV)/bin/pip-compile --quiet --extra test --strip-extras --no-emit-index-url --no-emit-find-links \
		--output-file requirements/py$(PYVER).txt pyproject.toml

lab: $(STAMP)
	$(VENV)/bin/jupyter lab --no-browser --ip=127.0.0.1 --notebook-dir=notebooks

clean:
	rm -rf $(VENV) runs
