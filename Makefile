# pendlab: every target sets itself up from a fresh clone.
#   make check  the quick loop (under a minute): lint, the generated kernel, the fast tests
#   make test   lint, then the whole test suite (pytest)
#   make test-ordinary-user   as root: the sandbox's tests again as an ordinary user (CI runs it)
#   make book   the HTML book, strictly, into _build/html
#   make pdf    the book as one PDF (needs xelatex and latexmk), into _build/latex/pendlab.pdf
# .venv is (re)built when it is missing or older than pyproject.toml or grader/pyproject.toml.
# It holds the course package and the grader (grader/, its own distribution, never served).

PYTHON ?= python3
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
STAMP := $(VENV)/.installed
# nbgrader starts alembic and the kernel from PATH, so the environment's bin comes first.
export PATH := $(BIN):$(PATH)
export PYDEVD_DISABLE_FILE_VALIDATION := 1

.PHONY: check test test-ordinary-user book pdf lint bench bench-full clean help grade release grade-parallel export feedback \
	roster cluster-certificates

help:
	@echo "make check   the quick loop: lint, the generated kernel and the fast tests"
	@echo "make test    lint and run the test suite"
	@echo "make test-ordinary-user   the sandbox's tests again, the grader an ordinary user (as root)"
	@echo "make book    build the HTML book into _build/html"
	@echo "make pdf     build the book as a PDF into _build/latex/pendlab.pdf (xelatex)"
	@echo "make bench   run the benchmarks in bench/ (quick sizes; make bench-full: all)"
	@echo "make release regenerate exercises/ from solutions/ (nbgrader generate_assignment)"
	@echo "make grade SUBMISSIONS=path   autograde a folder or LMS zip of submissions"
	@echo "make grade-parallel [ASSIGNMENTS=...] [JOBS=n]   autograde submitted/ over all cores"
	@echo "make grade-parallel SCHEDULER=tls://host:8786 [TLS=dir]   ... or on a Dask cluster, over TLS"
	@echo "make cluster-certificates [TLS=dir]   the Dask cluster's CA and certificates (.pendlab-cluster-tls)"
	@echo "make roster ROSTER=file.csv   the class list exported from Canvas or Moodle, into the gradebook"
	@echo "make feedback [ASSIGNMENTS=...]   make the feedback pages again (after grading by hand)"
	@echo "make export [LMS=course|canvas|moodle] [ASSIGNMENTS=...]   grades.csv, or a file per assignment for Canvas or Moodle"

$(STAMP): pyproject.toml grader/pyproject.toml
	@if [ ! -x $(BIN)/python ]; then echo "creating $(VENV)"; $(PYTHON) -m venv $(VENV); fi
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[book,test]' -e ./grader
	@# jsonschema imports rfc3987-syntax (its optional IRI format checker) eagerly, which builds
	@# some 35 Earley parsers: 2.5-3.8 s in every process that imports nbformat, i.e. every
	@# nbgrader command. No notebook schema uses the IRI formats; jsonschema runs without it.
	$(BIN)/python -m pip uninstall --quiet --disable-pip-version-check -y rfc3987-syntax
	@touch $@

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The quick loop: lint and the tests marked neither slow nor process (pyproject.toml), among
# them the check that pendlab/kernel.py is what `python -m pendlab.codegen` makes now. What it
# leaves out (the book, nbgrader, notebooks, sandboxed children, commands) runs in `make test`.
check: $(STAMP) lint
	$(BIN)/python -m pytest -n auto --dist loadfile -m "not slow and not process"

# One worker per core; a test file stays on one worker, so its module fixtures (the book build,
# the graded course) are made once.
test: lint
	$(BIN)/python -m pytest -n auto --dist loadfile

# As root, the sandbox's tests again with the grader an ordinary user (bwrap's user namespace
# rather than setpriv); CI runs it after `make test`. As an ordinary user, `make test` did.
test-ordinary-user: $(STAMP)
	$(BIN)/python tests/ordinary_user.py

# The execution cache and Sphinx's incremental build look only at each page's own source, but
# the pages compute with pendlab and read exercises/: when those change, the next build starts
# from an empty cache and re-reads every page, rather than publishing stale results.
BOOK_INPUTS := $(shell find pendlab grader/pendlab_grader -name '*.py') $(wildcard book/exercises/*.py exercises/*/*.ipynb)
BOOK_INPUTS_STAMP := _build/.book-inputs

$(BOOK_INPUTS_STAMP): $(BOOK_INPUTS)
	@if [ -e $@ ]; then \
		echo "pendlab or exercises/ changed since the last build: executing every page again"; \
		rm -rf _build/.jupyter_cache _build/.doctrees _build/jupyter_execute; fi
	@mkdir -p _build && touch $@

book: $(STAMP) $(BOOK_INPUTS_STAMP)
	$(BIN)/jupyter-book build book --config _config.yml --path-output . \
		--warningiserror --nitpick --keep-going

# The same pages and execution cache as `make book`, typeset by xelatex.
pdf: $(STAMP) $(BOOK_INPUTS_STAMP)
	$(BIN)/jupyter-book build book --config _config.yml --path-output . --builder pdflatex \
		--warningiserror --nitpick --keep-going

# make bench: the quick sizes (a class of 2 students, the process-per-submission baseline on one
# of them); make bench-full: the class of 48 notebooks graded every way.
bench: $(STAMP)
	@for script in bench/*.py; do echo "== $$script"; $(BIN)/python $$script || exit 1; done

bench-full: $(STAMP)
	@for script in bench/*.py; do echo "== $$script"; \
		$(BIN)/python $$script $$(grep -q -- '--full' $$script && echo --full) || exit 1; done

# The exercises: exercises/ is generated from solutions/; grading goes through one script.
# The course secret the hidden cases are drawn from (.pendlab-grading-secret, mode 600,
# git-ignored) is made here if missing; PENDLAB_GRADING_SECRET takes its place when set.
# The registered checks define the test cells' grade_ids and points: pendlab_grader.release
# writes them into solutions/ first (and refuses a test cell or a check without the other).
release: $(STAMP)
	$(BIN)/python -m pendlab_grader.release
	@for id in $(notdir $(wildcard solutions/0*)); do \
		nbgrader generate_assignment --force $$id || exit 1; done
	@$(BIN)/python -c "from pendlab_grader.secret import course_secret; course_secret('.')"

grade: $(STAMP)
	@test -n "$(SUBMISSIONS)" || { echo "usage: make grade SUBMISSIONS=<folder or zip> [ASSIGNMENTS=...]"; exit 2; }
	scripts/grade-class.sh $(SUBMISSIONS) $(if $(ASSIGNMENTS),-- $(ASSIGNMENTS))

# Autograde what is in submitted/ with a worker per core, a progress line per submission and a
# summary; the same sandboxed pipeline as `nbgrader autograde`. SCHEDULER=tls://host:8786 grades
# on a Dask cluster, authenticated with the certificates in TLS (default .pendlab-cluster-tls);
# a plain tcp:// scheduler is refused (python -m pendlab_grader.batch --insecure-plain-tcp).
grade-parallel: $(STAMP)
	$(BIN)/python -m pendlab_grader.batch $(ASSIGNMENTS) $(if $(JOBS),--jobs $(JOBS)) \
		$(if $(SCHEDULER),--scheduler $(SCHEDULER)) $(if $(TLS),--tls $(TLS))

# The Dask cluster's course CA and a certificate and key for the scheduler, the workers and the
# batch, mode 600, in TLS (default .pendlab-cluster-tls, which ignores itself in git). The CA's
# key is not kept; REPLACE=yes makes a new set in place of one already there.
cluster-certificates: $(STAMP)
	$(BIN)/python -m pendlab_grader.classgrading.certificates $(TLS) \
		$(if $(filter yes,$(REPLACE)),--replace)

# The class roster: the class list exported from Canvas (the gradebook export) or Moodle (the
# participants), saved as roster.csv (git-ignored) and added to the gradebook's students; the
# collection of LMS downloads and the LMS exports identify students through it.
roster: $(STAMP)
	@test -n "$(ROSTER)" || { echo "usage: make roster ROSTER=<file exported from Canvas or Moodle> [ID_FROM=login|lms_user_id|sis_user_id|email]"; exit 2; }
	$(BIN)/python -m pendlab_grader.roster import "$(ROSTER)" $(if $(ID_FROM),--id-from $(ID_FROM))

# The feedback pages, made again from the gradebook: after grading by hand, the cells that said
# "to be graded by hand" show their points. --force replaces the pages made before. Without
# ASSIGNMENTS, every assignment with an autograded submission (the others have nothing to show).
feedback: $(STAMP)
	@for id in $(or $(ASSIGNMENTS),$(notdir $(wildcard solutions/0*))); do \
		if [ -z "$(ASSIGNMENTS)" ] && ! ls -d autograded/*/$$id >/dev/null 2>&1; then \
			echo "$$id: nothing autograded yet"; continue; fi; \
		nbgrader generate_feedback --force $$id || exit 1; done

# The gradebook's scores: the course's grades.csv (pendlab_grader.export), or a file per
# assignment that Canvas's or Moodle's gradebook imports as it is (pendlab_grader.lms_export,
# grades-canvas-<id>.csv, grades-moodle-<id>.csv), made with the roster's identities. Without
# ASSIGNMENTS, the assignments that have submissions. MISSING=zero sends 0 for a missing
# submission; MOODLE_ID=email|username|idnumber|id is the column Moodle identifies users by.
LMS ?= course
EXPORTER_course := pendlab_grader.export.CourseCsvExport
EXPORTER_canvas := pendlab_grader.lms_export.CanvasExport
EXPORTER_moodle := pendlab_grader.lms_export.MoodleExport
GRADES_course := grades.csv
GRADES_canvas := grades-canvas.csv
GRADES_moodle := grades-moodle.csv

export: $(STAMP)
	@test -n "$(EXPORTER_$(LMS))" || { echo "usage: make export [LMS=course|canvas|moodle] [ASSIGNMENTS=...] [MISSING=zero] [MOODLE_ID=...]"; exit 2; }
	nbgrader export --exporter $(EXPORTER_$(LMS)) --to $(GRADES_$(LMS)) \
		$(foreach id,$(ASSIGNMENTS),--assignment=$(id)) \
		$(if $(filter zero,$(MISSING)),--LmsExport.missing_as_zero=True) \
		$(if $(MOODLE_ID),--MoodleExport.identifier=$(MOODLE_ID))

clean:
	rm -rf _build
