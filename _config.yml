# Jupyter Book 1.x configuration of the pendlab course book.
# Built by `make book` with book/ as the source folder and book/_toc.yml as the table of contents.
title: "pendlab: controlling the inverted pendulum"
author: The pendlab course team
copyright: "2026"
logo: ""
only_build_toc_files: true

execute:
  execute_notebooks: cache
  timeout: 300
  allow_errors: false
  exclude_patterns: []

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

# The repository the launch buttons and "edit"/"source" links point at. Change `url` (and
# `branch`) to the course's own public repository; see the preface.
repository:
  url: https://github.com/pendlab/pendlab
  path_to_book: book
  branch: main

# Launch buttons on every chapter. `jupyterhub_url` is the course's JupyterHub; leave it empty to
# hide that button. No Colab button: Colab cannot open the chapters' MyST sources (the exercise
# pages link the .ipynb notebooks on Colab themselves).
launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: https://mybinder.org
  jupyterhub_url: https://jupyterhub.example.org

# `make pdf`: the same pages through LaTeX (xelatex handles the Unicode of the prose).
latex:
  latex_engine: xelatex
  use_jupyterbook_latex: false
  latex_documents:
    targetname: pendlab.tex

html:
  # The address the book is published at. pendlab's wheel is served with the book, and every
  # install line (preface, exercise pages, the notebooks' set-up cell, Binder) points at it:
  # change it to your course's own and run `make release` and `make book`.
  baseurl: https://pendlab.github.io/pendlab/
  use_search_button: true
  use_download_button: true
  use_repository_button: true
  home_page_in_navbar: true

sphinx:
  extra_extensions:
    - sphinx_exercise
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
  local_extensions:
    pendlab_autodoc: book/_ext
    pendlab_wheel: book/_ext
  config:
    nb_execution_show_tb: true
    nb_execution_raise_on_error: true
    nb_render_markdown_format: myst
    numfig: true
    math_numfig: true
    suppress_warnings: []
    # MathJax is shipped with the book (book/_static/mathjax) so that the mathematics renders
    # offline; the path is relative to the built book's _static folder.
    mathjax_path: mathjax/tex-chtml-full.js
    # The PDF's index is made by makeindex, which every TeX installation has; xindy is optional.
    latex_use_xindy: false
    # Sphinx's fonts for xelatex (GNU FreeFont), but DejaVu Sans Mono for code: FreeMono has no
    # modifier letters, and the docstrings write the transpose as xᵀ.
    latex_elements:
      fontpkg: |
        \setmainfont{FreeSerif}[Extension=.otf, UprightFont=*, ItalicFont=*Italic,
          BoldFont=*Bold, BoldItalicFont=*BoldItalic]
        \setsansfont{FreeSans}[Extension=.otf, UprightFont=*, ItalicFont=*Oblique,
          BoldFont=*Bold, BoldItalicFont=*BoldOblique]
        \setmonofont{DejaVu Sans Mono}[Scale=MatchLowercase]
    autodoc_member_order: bysource
    autodoc_typehints: none
    napoleon_google_docstring: false
    napoleon_numpy_docstring: true
    # numpydoc's free-text types ("array_like, shape (4,)") stay text rather than cross-references.
    napoleon_use_param: false
    napoleon_use_rtype: false
    # No intersphinx offline: the third-party classes the docstrings name cannot be resolved.
    nitpick_ignore_regex:
      - [py:class, "(numpy|np|sympy|sp|control|scipy|matplotlib)\\..*"]
