"""Run a submission's code in a confined child interpreter and call it from a clean parent.

The grader never runs student code in its own process. A
:class:`~pendlab_grader.sandbox.parent.Sandbox` starts a child
``python -I`` confined by bubblewrap (:mod:`pendlab_grader.sandbox.confine`): namespaces of its
own (network included), a read-only root file system holding only the operating system's
``/usr``, the Python installation, the environment, the grader's own pendlab and, of the grader,
this package alone, a fresh ``/proc`` and ``/dev``, a private ``/tmp``, no capabilities, an
ordinary user, a new session, and resource limits including a process limit. The course
directory — ``solutions/``, the gradebook, other students' submissions — is not in that file
system at all, and neither is any check, answer or secret of the grader's.

The child (:mod:`pendlab_grader.sandbox.child`) runs the answer cells in a real IPython shell,
as the student's Jupyter does. A check then receives
:meth:`~pendlab_grader.sandbox.parent.Sandbox.namespace`: its entries are
stand-ins, and calling one sends the arguments as JSON to the child, which calls the student's
function and sends back plain data (numbers, strings, arrays, lists, tuples and dicts of those),
validated strictly by the parent. Where a check binds the grader's version of another function
for the call, the child binds a stand-in that asks the parent to run it, and the parent does so
while it waits for the call (:mod:`pendlab_grader.sandbox.callbacks`). A child that crashes,
hangs, exhausts its limits or garbles the protocol costs the call in progress;
:meth:`~pendlab_grader.sandbox.parent.Sandbox.restart` brings a fresh child with the
same answer cells for the next check.

At start-up the child reports which of the course's paths it can see, which pendlab it imported
and what its ``pendlab_grader`` holds; if it sees any, imported another pendlab than the
grader's, could import more of the grader than this package, or if the confinement cannot be
set up, :class:`~pendlab_grader.sandbox.errors.SandboxUnavailable` is raised with the cause and
the fix: the grader does not fall back to running student code unconfined. ``confine=False``
(or the environment variable ``PENDLAB_SANDBOX=unconfined``) is an explicit opt-out for a
developer's laptop; it keeps the separate process, the limits (but the process limit), the
empty working directory and the grader's versions run by the parent, not the file-system
isolation.

The modules, one idea each:

- :mod:`~pendlab_grader.sandbox.codec`: the wire format, encoded and decoded strictly;
- :mod:`~pendlab_grader.sandbox.callbacks`: the grader's versions of functions, asked for by the
  child and run by the parent;
- :mod:`~pendlab_grader.sandbox.limits`: what the child is held to, how long the parent waits;
- :mod:`~pendlab_grader.sandbox.hooks`: what the child runs around a call, as the grading code
  names it (the sandbox imports no course's rules of its own);
- :mod:`~pendlab_grader.sandbox.confine`: the bubblewrap command line, and why it may fail;
- :mod:`~pendlab_grader.sandbox.seccomp`: the system calls the child may not make (IPC, keyring,
  xattrs, namespaces, mounts), as a filter bubblewrap loads;
- :mod:`~pendlab_grader.sandbox.cgroup`: a memory cgroup for all the child holds, where one can
  be had;
- :mod:`~pendlab_grader.sandbox.process`: one child process, started, spoken to and stopped;
- :mod:`~pendlab_grader.sandbox.child`: the child's own loop, an IPython shell;
- :mod:`~pendlab_grader.sandbox.outputs`: what the parent keeps of a cell's outputs;
- :mod:`~pendlab_grader.sandbox.parent`: the sandbox, its restarts and the calls of a check;
- :mod:`~pendlab_grader.sandbox.spares`: children started ahead of time;
- :mod:`~pendlab_grader.sandbox.forkserver`: children forked from a template that has imported
  the course, one at a time;
- :mod:`~pendlab_grader.sandbox.errors`: what can go wrong.
"""

from .codec import decode, encode
from .confine import OPT_OUT_VARIABLE, confinement_requested
from .errors import ProtocolError, SandboxUnavailable, StudentError
from .limits import ResourceLimits, Timeouts
from .outputs import CellResult
from .parent import Sandbox, StudentFunction
from .spares import Spares

__all__ = [
    "OPT_OUT_VARIABLE",
    "CellResult",
    "ProtocolError",
    "ResourceLimits",
    "Sandbox",
    "SandboxUnavailable",
    "Spares",
    "StudentError",
    "StudentFunction",
    "Timeouts",
    "confinement_requested",
    "decode",
    "encode",
]
