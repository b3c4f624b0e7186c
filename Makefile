# Every workflow of the project is a target here. `make book` and `make test` work on a fresh
# machine that has Python 3.11 and make: they create .venv and install what they need.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Notebooks use IPython's inline Matplotlib backend; MPLBACKEND must not override it, or the
# figures are never displayed (and never reach the book).
unexport MPLBACKEND

.PHONY: help venv install book lab test test-unit test-notebooks test-book bench lint clean

help:
	@echo "make book            execute every notebook and build the HTML book into _build/html"
	@echo "make test            unit tests, then the notebook tests (nbval)"
	@echo "make test-unit       unit tests only"
	@echo "make test-notebooks  notebook tests only (over NBVAL_WORKERS processes, default 2)"
	@echo "make test-book       load every built page in headless Chromium, offline, and check it"
	@echo "make lab             open the notebooks in JupyterLab with the project's kernel"
	@echo "make bench           run the benchmarks under benchmarks/"
	@echo "make lint            ruff over src, tests, benchmarks and notebooks; mypy over src"
	@echo "make clean           remove the build, caches and .venv"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

venv: $(BIN)/python

$(STAMP): environment.txt pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps --editable .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

install: $(STAMP)

book: $(STAMP)
	$(BIN)/jupyter-book build . --builder html -W -n --keep-going
	@echo "Book built: open _build/html/index.html"

test: test-unit test-notebooks

test-unit: $(STAMP)
	$(BIN)/python -m pytest tests --ignore=tests/test_rendered_book.py

# Each notebook runs in one worker (--dist loadfile keeps its cells together, in order).
NBVAL_WORKERS ?= 2

test-notebooks: $(STAMP)
	$(BIN)/python -m pytest --nbval-lax --nbval-cell-timeout=900 -n $(NBVAL_WORKERS) \
	  --dist loadfile notebooks

# Needs the built book (make book) and Chromium with its driver (Debian: chromium and
# chromium-driver; .ci/run installs them when missing).
test-book: $(STAMP)
	THESIS_BOOK_REQUIRED=1 $(BIN)/python -m pytest tests/test_rendered_book.py

# LAB_OPTIONS passes options to JupyterLab (for example --no-browser --port=8890); as root
# (containers) it must be told --allow-root.
LAB_OPTIONS ?=
lab: $(STAMP)
	$(BIN)/jupyter lab --notebook-dir=notebooks $(if $(filter 0,$(shell id -u)),--allow-root) \
	  $(LAB_OPTIONS)

bench: $(STAMP)
	@for script in benchmarks/bench_*.py; do \
	  echo "== $$script"; $(BIN)/python $$script || exit 1; \
	done

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks notebooks
	$(BIN)/ruff format --check notebooks
	$(BIN)/mypy

clean:
	rm -rf _build .pytest_cache .hypothesis $(VENV)
