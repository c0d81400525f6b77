"""nbgrader integration: authoritative scores from the sandbox, recorded by plain ``nbgrader``.

``nbgrader autograde`` normally runs the whole submission — the test cells included — in a
kernel the student's own code has prepared, which the student can tamper with. The course's
``nbgrader_config.py`` calls :func:`configure`, which changes two steps of nbgrader's pipeline:

- :class:`RepairSubmission` joins the *sanitize* step, right after nbgrader's ``DeduplicateIds``.
  It rebuilds every cell's nbgrader metadata from the instructor's source notebook — never from
  the submission — restores test cells whose metadata another front end dropped, puts back test
  cells the student deleted, and drops metadata that does not belong (a copied or duplicated
  answer cell, a made-up grade_id), so that no submission stops the batch.
- :class:`SandboxedGrade` takes the place of nbgrader's ``Execute`` in the *autograde* step. There
  is no in-kernel execution: the answer cells run in a :class:`~pendlab_grader.sandbox.Sandbox`,
  their outputs are written back into the notebook, and each autograded test cell gets the
  verdict of its registered check (``pendlab_grader``), computed in this process, which no
  student code runs in. The checks' unseen cases are drawn from the course secret for this
  assignment and student (:mod:`pendlab_grader.secret`). A passed check leaves a stream
  output, a failed one an error output with the check's message; nbgrader's ``SaveAutoGrades``
  then records exactly these.

Formgrader, manual grading, feedback and export are nbgrader's own and unchanged.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from typing import Any

import nbformat
from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.coursedir import CourseDirectory
from nbgrader.preprocessors import (
    ClearHiddenTests,
    DeduplicateIds,
    Execute,
    GetGrades,
    NbGraderPreprocessor,
)
from sqlalchemy.exc import SAWarning
from traitlets import Bool, Float, Integer

from .base import ASSIGNMENTS, CheckFailed, checks_for
from .feedback_pages import FeedbackExporter, FeedbackGrades, FeedbackHiddenTests
from .sandbox import ResourceLimits, Sandbox, StudentError, Timeouts
from .sandbox.forkserver import Forkserver
from .secret import course_secret, grading_draws

__all__ = ["FeedbackHiddenTests", "RepairSubmission", "SandboxedGrade", "configure"]


def _without_hidden_tests(cell: NotebookNode, hidden: ClearHiddenTests) -> str:
    """A test cell's source as ``generate_assignment`` releases it: without its hidden tests.

    `hidden` is nbgrader's own preprocessor made with the course's configuration, so the regions
    are those between its ``ClearHiddenTests.begin_test_delimeter`` and ``end_test_delimeter``
    (nbgrader's spelling), nbgrader's defaults unless the course sets them.
    """
    released = nbformat.v4.new_code_cell(cell.source, metadata=cell.metadata)
    hidden.preprocess_cell(released, ResourcesDict(), 0)
    return released.source


def configure(c: Any) -> None:
    """Install the sandboxed pipeline into an nbgrader config object ``c``.

    Call it from ``nbgrader_config.py``::

        from pendlab_grader.autograde import configure
        configure(c)
    """
    from nbgrader.converters import Autograde, GenerateFeedback

    sanitize = list(Autograde.sanitize_preprocessors.default())
    sanitize.insert(sanitize.index(DeduplicateIds) + 1, RepairSubmission)
    autograde = list(Autograde.autograde_preprocessors.default())
    autograde[autograde.index(Execute)] = SandboxedGrade
    c.Autograde.sanitize_preprocessors = sanitize
    c.Autograde.autograde_preprocessors = autograde
    # The feedback pages: no hidden tests, and a cell not graded by hand yet says so.
    feedback = list(GenerateFeedback.preprocessors.default())
    feedback[feedback.index(GetGrades)] = FeedbackGrades
    feedback.insert(1, FeedbackHiddenTests)
    c.GenerateFeedback.preprocessors = feedback
    c.GenerateFeedback.exporter_class = FeedbackExporter
    # A missing submission is "missing" in grades.csv, not a zero (pendlab_grader.export).
    c.ExportApp.plugin_class = "pendlab_grader.export.CourseCsvExport"
    # nbgrader's gradebook adds a new student's first submission in a way SQLAlchemy 2 reports
    # as "Object of type <SubmittedAssignment> not in session" while it autoflushes: the rows
    # are written all the same (the round trip reads them back), so the warning is only noise.
    warnings.filterwarnings(
        "ignore", message=r"Object of type <Submitted\w+> not in session", category=SAWarning
    )
    if sys.argv[1:2] == ["autograde"]:
        # Start the first child interpreter while nbgrader sets itself up.
        SPARES.prelaunch()


#: Where this grading process's children come from: forks of a confined template that has
#: imported the course (:mod:`pendlab_grader.sandbox.forkserver`), started by
#: :class:`RepairSubmission` in the sanitize step while nbgrader goes on. nbgrader makes the
#: preprocessors itself, a new one for each notebook and step, so the template reaches
#: :class:`SandboxedGrade`'s sandbox in the autograde step through this one instance, and serves
#: every later notebook this process grades (``nbgrader autograde`` of a whole class, or a
#: batch worker); it dies with the process.
SPARES = Forkserver()


def _is_test(meta: dict, cell_type: str) -> bool:
    return cell_type == "code" and bool(meta.get("grade")) and not meta.get("solution")


def _normalise(source: str) -> str:
    return "\n".join(line.rstrip() for line in source.strip().splitlines())


class _Source:
    """The instructor's source notebook of one submission: the authority on nbgrader cells."""

    def __init__(self, config: Any, resources: ResourcesDict):
        info = resources["nbgrader"]
        self.assignment = info["assignment"]
        self.notebook = info["notebook"]
        coursedir = CourseDirectory(config=config)
        folder = coursedir.format_path(coursedir.source_directory, ".", self.assignment)
        path = os.path.join(folder, self.notebook + ".ipynb")
        self.nb = nbformat.read(path, as_version=4)
        self.cells: dict[str, NotebookNode] = {}
        self.by_cell_id: dict[str, str] = {}
        self.by_source: dict[str, str] = {}
        self.order: list[str] = []
        hidden = ClearHiddenTests(config=config)
        for cell in self.nb.cells:
            meta = cell.metadata.get("nbgrader", {})
            grade_id = meta.get("grade_id")
            if not grade_id:
                continue
            self.cells[grade_id] = cell
            self.order.append(grade_id)
            if cell.get("id"):
                self.by_cell_id[cell["id"]] = grade_id
            if _is_test(meta, cell.cell_type):
                # A release notebook shows the test without its hidden region.
                self.by_source[_normalise(_without_hidden_tests(cell, hidden))] = grade_id
                self.by_source[_normalise(cell.source)] = grade_id

    def is_test(self, grade_id: str) -> bool:
        cell = self.cells[grade_id]
        return _is_test(cell.metadata["nbgrader"], cell.cell_type)

    def metadata(self, grade_id: str) -> dict:
        return dict(self.cells[grade_id].metadata["nbgrader"])


class RepairSubmission(NbGraderPreprocessor):
    """Rebuild a submission's nbgrader metadata from the source notebook (sanitize step)."""

    def preprocess(
        self, nb: NotebookNode, resources: ResourcesDict
    ) -> tuple[NotebookNode, ResourcesDict]:
        # The autograde step comes next: its child interpreter can start now, in parallel.
        grader = SandboxedGrade(config=self.config)
        SPARES.prelaunch(grader.resource_limits(), grader.confine)
        source = _Source(self.config, resources)
        seen: dict[str, int] = {}
        for index, cell in enumerate(nb.cells):
            meta = cell.get("metadata", {}).get("nbgrader")
            claimed = meta.get("grade_id") if isinstance(meta, dict) else None
            grade_id = None
            if claimed in source.cells and claimed not in seen:
                grade_id = claimed
            elif cell.get("id") in source.by_cell_id:
                grade_id = source.by_cell_id[cell["id"]]
            elif cell.cell_type == "code" and _normalise(cell.source) in source.by_source:
                grade_id = source.by_source[_normalise(cell.source)]
            if grade_id is not None and grade_id in seen:
                grade_id = None
            if grade_id is None:
                if "nbgrader" in cell.get("metadata", {}):
                    if claimed:
                        self.log.warning(
                            "Dropping nbgrader metadata of a cell claiming %r", claimed
                        )
                    del cell.metadata["nbgrader"]
                continue
            if claimed != grade_id:
                self.log.warning("Restoring the nbgrader metadata of cell %r", grade_id)
            cell.metadata["nbgrader"] = NotebookNode(source.metadata(grade_id))
            seen[grade_id] = index
        self._restore_missing(nb, source, seen)
        return nb, resources

    def _restore_missing(self, nb: NotebookNode, source: _Source, seen: dict[str, int]) -> None:
        """Put back deleted test cells (and empty manually graded cells) after their neighbours."""
        for position, grade_id in enumerate(source.order):
            if grade_id in seen:
                continue
            original = source.cells[grade_id]
            meta = source.metadata(grade_id)
            if source.is_test(grade_id):
                cell = nbformat.v4.new_code_cell(original.source)
            elif meta.get("grade") or meta.get("task"):
                # Never the instructor's version of an answer: an empty one to grade by hand.
                maker = nbformat.v4.new_code_cell
                if original.cell_type == "markdown":
                    maker = nbformat.v4.new_markdown_cell
                cell = maker("")
            else:
                continue
            cell.metadata["nbgrader"] = NotebookNode(meta)
            self.log.warning("Cell %r is missing from the submission; putting it back", grade_id)
            before = [seen[g] for g in source.order[:position] if g in seen]
            at = max(before) + 1 if before else 0
            nb.cells.insert(at, cell)
            for other, index in seen.items():
                if index >= at:
                    seen[other] = index + 1
            seen[grade_id] = at


def _stream(text: str, name: str = "stdout") -> NotebookNode:
    return nbformat.v4.new_output("stream", name=name, text=text)


def _error(ename: str, evalue: str) -> NotebookNode:
    return nbformat.v4.new_output(
        "error", ename=ename, evalue=evalue, traceback=[f"{ename}: {evalue}"]
    )


class SandboxedGrade(NbGraderPreprocessor):
    """Run the answer cells in the sandbox and the checks here (autograde step, replaces Execute).

    No student code runs in this process or in a Jupyter kernel: the answer cells' outputs are
    the sandbox's, and every autograded test cell's output is the verdict of its registered
    check in ``pendlab_grader``.
    """

    cell_timeout = Float(60.0, help="Seconds an answer cell may run.").tag(config=True)
    call_timeout = Float(30.0, help="Seconds one call of a student's function may take.").tag(
        config=True
    )
    check_timeout = Float(
        120.0, help="Seconds all calls of one check together may take in the child."
    ).tag(config=True)
    memory_limit = Integer(3 * 1024**3, help="Bytes of address space of the child.").tag(
        config=True
    )
    confine = Bool(
        None,
        allow_none=True,
        help="Isolate the child's file system (default: yes unless PENDLAB_SANDBOX=unconfined).",
    ).tag(config=True)

    def resource_limits(self) -> ResourceLimits:
        """What the child is held to, as configured."""
        return ResourceLimits(memory_bytes=self.memory_limit)

    def timeouts(self) -> Timeouts:
        """How long the grader waits for the child, as configured."""
        return Timeouts(
            cell_timeout=self.cell_timeout,
            call_timeout=self.call_timeout,
            check_timeout=self.check_timeout,
        )

    def _hidden_paths(self, resources: ResourcesDict) -> list[str]:
        coursedir = CourseDirectory(config=self.config)
        paths = [coursedir.root]
        for directory in (
            coursedir.source_directory,
            coursedir.submitted_directory,
            coursedir.autograded_directory,
            coursedir.feedback_directory,
        ):
            paths.append(os.path.join(coursedir.root, directory))
        db_url = resources["nbgrader"].get("db_url", "")
        if db_url.startswith("sqlite:///"):
            paths.append(db_url[len("sqlite:///") :])
        elif db_url.startswith("postgresql"):
            # A server on this machine, reached through its socket's directory (the child has
            # no network at all).
            from sqlalchemy.engine import make_url

            url = make_url(db_url)
            for host in (url.host, url.query.get("host")):
                if isinstance(host, str) and host.startswith("/"):
                    paths.append(host)
        return [os.path.abspath(p) for p in paths]

    def preprocess(
        self, nb: NotebookNode, resources: ResourcesDict
    ) -> tuple[NotebookNode, ResourcesDict]:
        assignment = resources["nbgrader"]["assignment"]
        started = time.monotonic()
        answers = [
            cell
            for cell in nb.cells
            if cell.cell_type == "code"
            and not _is_test(cell.metadata.get("nbgrader", {}), cell.cell_type)
        ]
        tests = [
            cell for cell in nb.cells if _is_test(cell.metadata.get("nbgrader", {}), cell.cell_type)
        ]
        checks = checks_for(assignment) if assignment in ASSIGNMENTS else {}
        # Numbered as the notebook shows them, In [1], In [2], … over all code cells in order,
        # so that a traceback's "In [n]" and the feedback's label agree.
        labels = {
            id(cell): n
            for n, cell in enumerate((c for c in nb.cells if c.cell_type == "code"), start=1)
        }
        box = Sandbox(
            [cell.source for cell in answers],
            counts=[labels[id(cell)] for cell in answers],
            limits=self.resource_limits(),
            timeouts=self.timeouts(),
            confine=self.confine,
            hidden_paths=self._hidden_paths(resources),
            spares=SPARES,
        )
        coursedir = CourseDirectory(config=self.config)
        # Read (or made) before any student code runs; it stays in this process.
        secret = course_secret(coursedir.root)
        student = str(resources["nbgrader"].get("student", ""))
        try:
            box.start()
            for cell, result in zip(answers, box.cell_results, strict=True):
                count = labels[id(cell)]
                cell.execution_count = count
                cell.outputs = [self._output(o, count) for o in result.outputs]
                if result.error is not None:
                    cell.outputs.append(nbformat.v4.new_output("error", **result.error))
            with grading_draws(secret, assignment, student):
                for cell in tests:
                    cell.execution_count = labels[id(cell)]
                    cell.outputs = [self._verdict(box, checks, assignment, cell)]
        finally:
            box.close()
            SPARES.done()  # the template stays for the next notebook; a plain spare would not
        self.log.info(
            "Graded %s/%s in the sandbox in %.1f s (%d answer cells, %d checks, %d restarts)",
            assignment,
            resources["nbgrader"]["notebook"],
            time.monotonic() - started,
            len(answers),
            len(tests),
            box.restarts,
        )
        return nb, resources

    @staticmethod
    def _output(output: dict, count: int) -> NotebookNode:
        if output["output_type"] == "execute_result":
            return nbformat.v4.new_output(
                "execute_result", data=output["data"], execution_count=count
            )
        if output["output_type"] == "display_data":
            return nbformat.v4.new_output("display_data", data=output["data"])
        return _stream(output["text"], output["name"])

    def _verdict(
        self, box: Sandbox, checks: dict, assignment: str, cell: NotebookNode
    ) -> NotebookNode:
        grade_id = cell.metadata["nbgrader"]["grade_id"]
        check = checks.get(grade_id)
        if check is None:
            self.log.error(
                "%s: no graded check is registered for test cell %r", assignment, grade_id
            )
            return _error("GradingError", "this test has no registered check; ask your instructor")
        box.ensure_alive()
        try:
            check.run(box.namespace(), hidden=True)
        except CheckFailed as failed:
            return _error("CheckFailed", str(failed))
        except StudentError as error:
            return _error(type(error).__name__, f"your code failed during this check: {error}")
        except Exception:
            self.log.exception("%s: check %r could not judge the answer", assignment, grade_id)
            return _error(
                "CheckFailed",
                "the grader could not use your answer here (its type or shape is not what this "
                "question asks for)",
            )
        return _stream(f"✓ {check.description}\n")
