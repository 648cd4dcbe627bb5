# Two commands for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_OUT ?= outputs/demo

.PHONY: install system demo test test-fast docs clean

install: $(STAMP) system

# Debian packages outside the venv (chromium, Mesa's EGL): installed as root, else named.
system:
	bash tools/system-packages.sh

# torch first, from the CPU wheel on local disk: asked for later by a dependency,
# pip would fetch a multi-GB CUDA build instead.
$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[all,test,docs]'
	touch $(STAMP)

demo: $(STAMP) system
	$(VENV)/bin/blanketgen demo --out $(DEMO_OUT)

# Lint, type check and the docs build first (seconds), then the suite; pytest's exit 5 (no tests) fails too.
test: $(STAMP) system
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check --quiet src tests benchmarks
	$(VENV)/bin/mypy
	$(MAKE) docs
	$(PY) -m pytest -q

# The documentation site (docs/, mkdocs.yml); a broken link or a missing page fails it.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet --site-dir outputs/site

# The unit tier: no Blender, anny build, browser or BlazePose (docs/development.md).
UNIT_TIER := not slow and not blender and not anny and not browser and not mediapipe

# Lint, then the unit tier: a couple of minutes.
test-fast: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check --quiet src tests benchmarks
	$(PY) -m pytest -q -m "$(UNIT_TIER)"

clean:
	rm -rf $(VENV) outputs
