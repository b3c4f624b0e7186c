# Jupyter Book 1 configuration. The book root is the repository root.
title: "Nonholonomic vehicles and formations: the executable thesis"
author: "thesislib contributors, after A. C. D. Caldeira Matos (Porto, 2011)"
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - .venv/*
  - _build/*
  - "**/.ipynb_checkpoints/*"
  - README.md
  - tests/*
  - benchmarks/*
  - .pytest_cache/*
  - .hypothesis/*
  - .ruff_cache/*
  - src/*

execute:
  # Every notebook is executed on a fresh build; unchanged notebooks are reused from the
  # cache in _build/.jupyter_cache on rebuilds.
  execute_notebooks: cache
  cache: _build/.jupyter_cache
  timeout: 900
  allow_errors: false

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - dollarmath
    - deflist
    - substitution

bibtex_bibfiles:
  - book/references.bib

# The PDF (make pdf: jupyter-book build . --builder pdflatex). XeLaTeX, not pdfLaTeX: the prose
# and the outputs use Greek letters and mathematical symbols in Unicode, which pdfLaTeX
# cannot typeset without a declaration for each one; XeLaTeX takes them from GNU FreeFont
# (Sphinx's default fonts for XeLaTeX; Debian's fonts-freefont-otf).
latex:
  latex_engine: xelatex
  use_jupyterbook_latex: true
  latex_documents:
    targetname: book.tex

html:
  use_issues_button: false
  use_repository_button: false
  home_page_in_navbar: true

sphinx:
  local_extensions:
    thesis_bibstyle: book/_ext
    thesis_numbering: book/_ext
    offline_pages: book/_ext
    latex_book: book/_ext
  extra_extensions:
    - sphinx_proof
    - sphinx.ext.autodoc
    - numpydoc
    # MathJax 3 served from the book's own _static: the pages render their math offline
    - sphinx-mathjax-offline
  config:
    # The API reference (book/api.md): numpydoc renders the docstrings' sections; types stay
    # plain text (the docstrings say "array_like, shape (n,)", which is no Python class).
    autodoc_typehints: none
    autodoc_preserve_defaults: true
    autodoc_member_order: bysource
    numpydoc_show_class_members: false
    numpydoc_xref_param_type: false
    bibtex_default_style: thesis
    bibtex_reference_style: label
    numfig: true
    numfig_secnum_depth: 1
    nb_execution_raise_on_error: true
    nb_merge_streams: true
    # Markdown outputs (the ledger tables, for the PDF, which cannot use their HTML) are
    # parsed as GitHub-flavoured Markdown, which has tables (CommonMark has none).
    nb_render_markdown_format: gfm
    # the theme's light/dark switch starts from a mode (else it logs an error on every page)
    html_context:
      default_mode: light
    mathjax3_config:
      tex:
        tags: ams
    # The PDF: makeindex instead of xindy (not in TeX Live's Debian packages the build
    # installs); A4 like the thesis; no blank page before each chapter; long code lines wrap.
    latex_use_xindy: false
    latex_additional_files:
      - book/_ext/bbm.sty
    latex_show_urls: footnote
    latex_elements:
      papersize: a4paper
      pointsize: 10pt
      extraclassoptions: openany,oneside
      sphinxsetup: "verbatimwrapslines=true, verbatimforcewraps=true"
      # The ledger tables have seven columns of prose: a smaller type keeps them legible.
      # unicode-math's set minus (U+29F5) is not in Latin Modern Math: the small one is (the
      # superscript T that FreeMono lacks is replaced in code by book/_ext/latex_book.py).
      preamble: |
        \usepackage{etoolbox}
        \AtBeginEnvironment{tabulary}{\footnotesize}
        \AtBeginEnvironment{longtable}{\footnotesize}
        \AtBeginDocument{\renewcommand{\setminus}{\smallsetminus}}
