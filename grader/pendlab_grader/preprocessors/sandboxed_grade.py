"""The autograde step's grading: answer cells in the sandbox, test cells by their checks.

:class:`SandboxedGrade` takes the place of nbgrader's ``Execute``. There is no in-kernel
execution: the answer cells run in a :class:`~pendlab_grader.sandbox.Sandbox`, their outputs
(reduced to what only shows, :mod:`pendlab_grader.sandbox.outputs`) are written back into the
notebook, and each autograded test cell gets the verdict of its registered check
(``pendlab_grader``), computed in this process, which no student code runs in. The checks' unseen
cases are drawn from the course secret for this assignment and student
(:mod:`pendlab_grader.secret`). A passed check leaves a stream output, a failed one an error output
with the check's message; nbgrader's ``SaveAutoGrades`` then records exactly these.
"""

from __future__ import annotations

import os
import time

import nbformat
from nbconvert.exporters.exporter import ResourcesDict
from nbformat.notebooknode import NotebookNode
from nbgrader.coursedir import CourseDirectory
from nbgrader.preprocessors import NbGraderPreprocessor
from traitlets import Bool, Float, Integer

from ..base import ASSIGNMENTS, CheckFailed, checks_for
from ..sandbox import ResourceLimits, Sandbox, StudentError, Timeouts
from ..sandbox.forkserver import Forkserver
from ..secret import course_secret, grading_draws, submission_digest
from .source_notebook import _is_test

__all__ = ["SPARES", "SandboxedGrade"]

#: Where this grading process's children come from: forks of a confined template that has
#: imported the course (:mod:`pendlab_grader.sandbox.forkserver`), started by
#: :class:`~pendlab_grader.preprocessors.RepairSubmission` in the sanitize step while nbgrader
#: goes on. nbgrader makes the preprocessors itself, a new one for each notebook and step, so the
#: template reaches :class:`SandboxedGrade`'s sandbox in the autograde step through this one
#: instance, and serves every later notebook this process grades (``nbgrader autograde`` of a
#: whole class, or a batch worker); it dies with the process.
SPARES = Forkserver()


def _stream(text: str, name: str = "stdout") -> NotebookNode:
    return nbformat.v4.new_output("stream", name=name, text=text)


def _error(ename: str, evalue: str) -> NotebookNode:
    return nbformat.v4.new_output(
        "error", ename=ename, evalue=evalue, traceback=[f"{ename}: {evalue}"]
    )


def _could_not_use() -> NotebookNode:
    return _error(
        "CheckFailed",
        "the grader could not use your answer here (its type or shape is not what this question "
        "asks for)",
    )


def hidden_case_message(description: str, failed: Exception) -> str:
    """What a student reads when a check fails in a hidden case only: the check and the kind of
    failure, nothing of the case."""
    if isinstance(failed, StudentError):
        what = f"your code raised {type(failed).__name__} there"
    else:
        what = "the answer is not right there"
    hint = getattr(failed, "hint", "")
    return (
        f"a hidden case of this check failed: {what}"
        + (f" — {hint}" if hint else "")
        + f". The visible cases pass; the check is that {description}, on the other parameters "
        "and cases the exercise page lists."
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
    notebook_timeout = Float(
        300.0,
        help=(
            "Seconds all of one notebook's cells, their runs again after a crash and its checks' "
            "calls may take together."
        ),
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
            notebook_timeout=self.notebook_timeout,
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
        from .. import reference  # the course's answers and rules, only when grading

        box = Sandbox(
            [cell.source for cell in answers],
            counts=[labels[id(cell)] for cell in answers],
            limits=self.resource_limits(),
            timeouts=self.timeouts(),
            confine=self.confine,
            hidden_paths=self._hidden_paths(resources),
            spares=SPARES,
            hooks=reference.CHILD_HOOKS,
        )
        coursedir = CourseDirectory(config=self.config)
        # Read (or made) before any student code runs; it stays in this process.
        secret = course_secret(coursedir.root)
        student = str(resources["nbgrader"].get("student", ""))
        try:
            box.start()
            ran = time.monotonic() - started
            self.log.debug("%s: the answer cells ran in %.2f s", assignment, ran)
            for cell, result in zip(answers, box.cell_results, strict=True):
                count = labels[id(cell)]
                cell.execution_count = count
                cell.outputs = [self._output(o, count) for o in result.outputs]
                if result.error is not None:
                    cell.outputs.append(nbformat.v4.new_output("error", **result.error))
            submission = submission_digest(cell.source for cell in answers)
            with grading_draws(secret, assignment, student, submission):
                for cell in tests:
                    cell.execution_count = labels[id(cell)]
                    checked = time.monotonic()
                    cell.outputs = [self._verdict(box, checks, assignment, cell)]
                    self.log.debug(
                        "%s: %s checked in %.2f s",
                        assignment,
                        cell.metadata.get("nbgrader", {}).get("grade_id"),
                        time.monotonic() - checked,
                    )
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
        except (CheckFailed, StudentError) as failed:
            return self._failure(box, check, assignment, grade_id, failed)
        except Exception:
            self.log.exception("%s: check %r could not judge the answer", assignment, grade_id)
            return _could_not_use()
        return _stream(f"✓ {check.description}\n")

    def _failure(
        self, box: Sandbox, check, assignment: str, grade_id: str, failed: Exception
    ) -> NotebookNode:
        """The verdict of a failed check, in words that name no hidden case.

        The check runs again on its visible cases alone: if one of those fails, its full message
        is the verdict (those cases are the student's to see). If they all pass, the failure was
        in a hidden case, and the verdict names the check and the kind of failure only — never
        the case's parameters, what was expected, or the text of the student's exception, which
        would let a resubmission learn the cases (they change with every changed submission).
        """
        box.ensure_alive()
        try:
            check.run(box.namespace(), hidden=False)
        except CheckFailed as public:
            return _error("CheckFailed", str(public))
        except StudentError as error:
            return _error(type(error).__name__, f"your code failed during this check: {error}")
        except Exception:
            self.log.exception("%s: check %r could not judge the answer", assignment, grade_id)
            return _could_not_use()
        self.log.info("%s: check %r failed in a hidden case only", assignment, grade_id)
        return _error(
            type(failed).__name__ if isinstance(failed, StudentError) else "CheckFailed",
            hidden_case_message(check.description, failed),
        )
