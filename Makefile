# Every workflow of the project is a target here. `make book` and `make test` work on a fresh
# machine that has Python 3.11 and make: they create .venv and install what they need.

SHELL  := bash
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Notebooks use IPython's inline Matplotlib backend; MPLBACKEND must not override it, or the
# figures are never displayed (and never reach the book).
unexport MPLBACKEND

.PHONY: help venv install book pdf tex test test-unit test-notebooks test-book test-pdf \
	install-check lab bench lint import-graph clean

help:
	@echo "make book            build the HTML book into _build/html, executing the notebooks"
	@echo "                     that are not in the execution cache (make test-notebooks fills it)"
	@echo "make pdf             the whole book as one PDF (LaTeX), _build/latex/book.pdf, reusing"
	@echo "                     the notebooks make book executed; installs TeX Live when missing"
	@echo "make test            unit tests, then the notebook tests (nbval)"
	@echo "make test-unit       unit tests only (over UNIT_WORKERS processes, default 2)"
	@echo "make test-notebooks  notebook tests only (over NBVAL_WORKERS processes, default 2)"
	@echo "make test-book       load every built page in headless Chromium, offline, and check it"
	@echo "make test-pdf        check the built PDF: pages, every thesis figure, no ?? and no error"
	@echo "make install-check   build the wheel, install it into an empty venv, import, run README"
	@echo "make lab             open the notebooks in JupyterLab with the project's kernel"
	@echo "make bench           run the benchmarks under benchmarks/"
	@echo "make lint            ruff over src, tests, benchmarks and notebooks; mypy over src"
	@echo "make import-graph    print the imports of src/thesislib and draw them,"
	@echo "                     _build/import_graph.svg (tests/test_import_graph.py checks them)"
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

# The execution cache (_config.yml, execute.cache) is emptied first when the library's sources
# changed since it was filled (tests/nbval_cache.py): jupyter-cache matches a notebook by its own
# code only. The build log is kept: .ci/run counts the notebooks each build executed from it.
CACHE := _build/.jupyter_cache
GUARD := $(BIN)/python tests/nbval_cache.py guard $(CACHE)

book: $(STAMP)
	@$(GUARD)
	@mkdir -p _build
	set -o pipefail; $(BIN)/jupyter-book build . --builder html -W -n --keep-going 2>&1 \
	  | tee _build/book-html.log
	@echo "Book built: open _build/html/index.html"

# The PDF: Jupyter Book 1's LaTeX builder with XeLaTeX (_config.yml, latex:). The notebooks
# are not executed again: the build reads them from the execution cache (_build/.jupyter_cache)
# that `make test-notebooks` or `make book` filled, and executes only those that changed since. The PDF is copied beside
# the HTML pages (when they are built), where the landing page links it.
LATEXOPTS ?= -interaction=nonstopmode -halt-on-error
pdf: $(STAMP) tex
	@$(GUARD)
	@mkdir -p _build
	set -o pipefail; LATEXOPTS="$(LATEXOPTS)" $(BIN)/jupyter-book build . --builder pdflatex \
	  -W -n --keep-going 2>&1 | tee _build/book-pdf.log
	@if [ -d _build/html ]; then cp _build/latex/book.pdf _build/html/book.pdf; fi
	@echo "PDF built: _build/latex/book.pdf"

# TeX Live from Debian's packages, when any of them is missing (as root, or through sudo).
TEX_PACKAGES := latexmk texlive-latex-recommended texlive-latex-extra texlive-fonts-recommended \
  texlive-xetex fonts-freefont-otf poppler-utils
tex:
	@if ! command -v xelatex >/dev/null || ! command -v latexmk >/dev/null \
	    || ! command -v pdftotext >/dev/null || ! kpsewhich fncychap.sty >/dev/null \
	    || ! fc-list | grep -q FreeSerif; then \
	  sudo=""; [ "$$(id -u)" -eq 0 ] || sudo="sudo"; \
	  echo "installing TeX Live from Debian's packages: $(TEX_PACKAGES)"; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq \
	    --no-install-recommends $(TEX_PACKAGES) >/dev/null; \
	fi

test-pdf: $(STAMP)
	THESIS_PDF_REQUIRED=1 $(BIN)/python -m pytest tests/test_pdf.py

# The wheel in an empty virtual environment with only its declared dependencies.
install-check: $(STAMP)
	bash tests/install_check.sh

test: test-unit test-notebooks

# The unit tests over UNIT_WORKERS processes, each test file in one of them (its module-scoped
# fixtures, such as a built controller, are then built once).
UNIT_WORKERS ?= 2

test-unit: $(STAMP)
	$(BIN)/python -m pytest -n $(UNIT_WORKERS) --dist loadfile tests \
	  --ignore=tests/test_rendered_book.py --ignore=tests/test_pdf.py

# Each notebook runs in one worker (--dist loadfile keeps its cells together, in order). The
# notebooks nbval executes without failure go into the book's execution cache
# (tests/nbval_cache.py), so that `make book` afterwards reads them instead of executing them
# again; NBVAL_FILL_CACHE= (empty) turns that off.
NBVAL_WORKERS ?= 2
NBVAL_FILL_CACHE ?= $(CACHE)

test-notebooks: $(STAMP)
	@$(GUARD)
	PYTHONPATH=tests $(BIN)/python -m pytest -p nbval_cache \
	  $(if $(NBVAL_FILL_CACHE),--nbval-fill-cache=$(NBVAL_FILL_CACHE)) \
	  --nbval-lax --nbval-cell-timeout=900 -n $(NBVAL_WORKERS) --dist loadfile notebooks

# Needs the built book (make book, and make pdf for the landing page's link to the PDF) and
# Chromium with its driver (Debian: chromium and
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

import-graph: $(STAMP)
	$(BIN)/python tests/import_graph.py --svg _build/import_graph.svg

clean:
	rm -rf _build .pytest_cache .hypothesis $(VENV)
