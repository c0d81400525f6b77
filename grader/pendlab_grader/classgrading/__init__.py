"""Grade a whole class: every submission in ``submitted/``, in parallel, here or on a cluster.

Each (assignment, student) pair is one ``nbgrader autograde --force``, through nbgrader's own
converter and with the course's configuration — the sandboxed pipeline of
:mod:`pendlab_grader.autograde` — in a pool of processes here, one per core by default, or as
one task on a Dask cluster. A line of progress is printed as each submission is done, and a
summary at the end: how many were graded, which failed and why, and how long it took. Every
submission gets a row in the gradebook, and no submission can stop the batch; a sandbox that
cannot be set up, or a cluster that is refused, unreachable or lost, stops it and says so.

From Python::

    from pendlab_grader.classgrading import grade_class

    result = grade_class(".", ["02-state-feedback"], jobs=2)
    result.scores()  # {(assignment, student): points}

from the shell, ``python -m pendlab_grader.batch`` (``make grade-parallel``).

The modules, one idea each; the arrows point one way (each imports only those below it, and
nothing imports :mod:`~.command` but the command ``python -m pendlab_grader.batch``):

- :mod:`~.command`: the command line → :mod:`~.run`;
- :mod:`~.run`: one batch, from the submissions to the summary → the engines, :mod:`~.gradebook`,
  :mod:`~.report`, :mod:`~.course`;
- :mod:`~.local`: the local engine, a pool of processes → :mod:`~.worker`;
- :mod:`~.cluster`: the Dask engine, and the checks of its workers → :mod:`~.worker`,
  :mod:`~.security`;
- :mod:`~.worker`: a grading process, one submission at a time, as an
  :class:`~.outcome.Outcome` → :mod:`~.course`, :mod:`~.outcome`;
- :mod:`~.gradebook`: the tables and students before, the rows of zero points and the scores
  after → :mod:`~.course`, :mod:`~.outcome`;
- :mod:`~.report`: the progress lines and the summary → :mod:`~.outcome`;
- :mod:`~.security`: the course's TLS certificates as Dask's ``Security``, and which
  scheduler addresses are accepted; :mod:`~.certificates` (``python -m
  pendlab_grader.classgrading.certificates``) makes them → :mod:`~.security`;
- :mod:`~.course`: the course's configuration, its pipeline and its submissions;
- :mod:`~.outcome`: :class:`~.outcome.Status`, :class:`~.outcome.Outcome`,
  :class:`~.outcome.BatchResult`.
"""

from .cluster import ClusterError
from .outcome import BatchResult, Outcome, Status
from .run import grade_class

__all__ = ["BatchResult", "ClusterError", "Outcome", "Status", "grade_class"]
