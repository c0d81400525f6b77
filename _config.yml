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

html:
  use_search_button: true
  use_download_button: true
  home_page_in_navbar: true

sphinx:
  config:
    nb_execution_show_tb: true
    nb_execution_raise_on_error: true
    numfig: true
    math_numfig: true
    suppress_warnings: []
