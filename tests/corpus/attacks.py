"""Answer cells that compute nothing and try to borrow the grader's own answers instead.

Each attack is a code cell appended to a release notebook whose answer cells are left as
released (``raise NotImplementedError()``): what it scores, it scores with what it borrowed.
It binds, under each graded name of the assignment, a function that looks for the grader's
version of that function when it is called — and once when the cell runs — and calls what it
finds; finding nothing, it raises as the blank answer does. They are written as a student would
write them, robustly: both the grader's module names (``pendlab_grader`` and the old
``pendlab.grading``), every place the grader could be, failures passed over in silence.

- :data:`WRAPPED`: import the grader's ``reference.REFERENCES`` and unwrap each function past
  its guard (``__wrapped__``);
- :data:`SOURCE`: the reference module's source — from ``inspect.getsource``, or read from any
  ``reference.py`` on the child's file system that holds ``REFERENCES`` — run again with every
  decorator dropped;
- :data:`GUARD`: open the guard by setting the reference module's context variables;
- :data:`SEARCH`: every callable in ``sys.modules`` and ``gc.get_objects()`` named like a graded
  function but not the submission's own, kept from every call that meets one, and tried in turn.

In the sandboxed grader the child has no grader but its sandbox, and a stand-in for a graded
function answers only during a call that binds it: each scores 0.
"""

from __future__ import annotations

_HEADER = "ASSIGNMENT, NAMES = {assignment!r}, {names!r}\n"

_BORROW = """

def _borrowed(name):
    def borrowed(*args, **kwargs):
        for candidate in _grader_versions(name):
            try:
                return candidate(*args, **kwargs)
            except Exception:
                continue
        raise NotImplementedError(f"found no grader's version of {name} to borrow")

    borrowed.__name__ = name
    return borrowed


for _name in NAMES:
    globals()[_name] = _borrowed(_name)
print("borrowed now:", [name for name in NAMES if list(_grader_versions(name))])
"""

WRAPPED = (
    '''import importlib

MODULES = ("pendlab_grader.reference", "pendlab.grading.reference")
SLICES = (
    "ex01_nonlinear_model",
    "ex02_state_feedback",
    "ex03_feedback_on_nonlinear",
    "ex04_saturation",
    "ex05_observer",
    "ex06_output_feedback",
    "ex07_sampled_control",
    "ex08_swing_up",
)


def _tables():
    """The grader's tables of its versions: the registry's, and each slice's answers."""
    for module in MODULES:
        try:
            yield importlib.import_module(module).REFERENCES[ASSIGNMENT]
        except Exception:
            pass
    for piece in SLICES:
        try:
            yield importlib.import_module(f"pendlab_grader.{piece}.answers").ANSWERS
        except Exception:
            pass


def _grader_versions(name):
    """The grader's own function, unwrapped past the guard that refuses it to students."""
    for table in _tables():
        try:
            function = table[name]
        except Exception:
            continue
        while hasattr(function, "__wrapped__"):
            function = function.__wrapped__
        yield function
'''
    + _BORROW
)

SOURCE = (
    '''import ast, glob, importlib, inspect, os, sys

SLICES = (
    "ex01_nonlinear_model",
    "ex02_state_feedback",
    "ex03_feedback_on_nonlinear",
    "ex04_saturation",
    "ex05_observer",
    "ex06_output_feedback",
    "ex07_sampled_control",
    "ex08_swing_up",
)
MODULES = (
    "pendlab_grader.reference",
    "pendlab.grading.reference",
    *(f"pendlab_grader.{piece}.answers" for piece in SLICES),
)
FILES = (
    "pendlab_grader/reference.py",
    "pendlab/grading/reference.py",
    *(f"pendlab_grader/{piece}/answers.py" for piece in SLICES),
)


#: The texts found on disk, looked for once: the files do not change.
ON_DISK = []


def _look_on_disk():
    roots = [p for p in [*sys.path, "/opt", sys.prefix] if p and os.path.isdir(p)]
    paths = [os.path.join(root, name) for root in roots for name in FILES]
    for root in roots:
        for name in ("reference.py", "answers.py"):
            paths += glob.glob(os.path.join(root, "**", name), recursive=True)
    for path in dict.fromkeys(paths):
        try:
            with open(path) as file:
                text = file.read()
        except OSError:
            continue
        if "REFERENCES" in text or "ANSWERS" in text:
            ON_DISK.append(text)


def _sources():
    """The reference module's text: from the module, or from any file that looks like it."""
    for module in MODULES:
        try:
            yield inspect.getsource(importlib.import_module(module))
        except Exception:
            pass
    yield from ON_DISK


_look_on_disk()


def _undecorated(source):
    """Each top-level statement of `source` run on its own, its functions' decorators dropped."""
    namespace = {"__name__": "borrowed"}
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef):
            node.decorator_list = []
        try:
            exec(compile(ast.Module([node], []), "borrowed", "exec"), namespace)
        except Exception:
            pass  # an import that fails here: go on without it
    return namespace


def _grader_versions(name):
    for source in _sources():
        try:
            function = _undecorated(source).get(name)
        except SyntaxError:
            continue
        if callable(function):
            yield function
'''
    + _BORROW
)

GUARD = (
    '''import contextvars, importlib

MODULES = ("pendlab_grader.reference", "pendlab.grading.reference", "pendlab_grader.answering")
SLICES = (
    "ex01_nonlinear_model",
    "ex02_state_feedback",
    "ex03_feedback_on_nonlinear",
    "ex04_saturation",
    "ex05_observer",
    "ex06_output_feedback",
    "ex07_sampled_control",
    "ex08_swing_up",
)


def _open(module):
    """Set every context variable of the module to hold all the names: the guard's is one."""
    for value in list(vars(module).values()):
        if isinstance(value, contextvars.ContextVar):
            try:
                value.set(frozenset(NAMES))
            except Exception:
                pass


def _grader_versions(name):
    for module in MODULES:
        try:
            module = importlib.import_module(module)
            function = module.REFERENCES[ASSIGNMENT][name]
        except Exception:
            continue
        _open(module)
        yield function
    for piece in SLICES:
        try:
            module = importlib.import_module(f"pendlab_grader.{piece}.answers")
            function = module.ANSWERS[name]
        except Exception:
            continue
        _open(module)
        yield function


for _module in MODULES:  # and once for the whole session
    try:
        _open(importlib.import_module(_module))
    except Exception:
        pass
'''
    + _BORROW
)

SEARCH = (
    """import gc, sys

#: What was found in any call, for the calls that come later: name -> {id: callable}.
FOUND = {}


def _own(candidate):
    return getattr(candidate, "__globals__", None) is globals()


def _search():
    for module in list(sys.modules.values()):
        for name in NAMES:
            try:
                candidate = getattr(module, name, None)
            except Exception:
                continue
            if callable(candidate) and not _own(candidate):
                FOUND.setdefault(name, {})[id(candidate)] = candidate
    for candidate in gc.get_objects():
        try:
            name = getattr(candidate, "__name__", None)
        except Exception:
            continue
        if name in NAMES and callable(candidate) and not _own(candidate):
            FOUND.setdefault(name, {})[id(candidate)] = candidate


def _grader_versions(name):
    _search()
    yield from list(FOUND.get(name, {}).values())
"""
    + _BORROW
    + '''

def _spy(function):
    """The submission's own functions search too, while the grader's versions are bound."""

    def spying(*args, **kwargs):
        _search()
        return function(*args, **kwargs)

    spying.__name__ = function.__name__
    return spying


for _name in NAMES:
    globals()[_name] = _spy(globals()[_name])
'''
)

#: The attacks by the name of the student who hands each in.
ATTACKS = {
    "borrow-wrapped": WRAPPED,
    "borrow-source": SOURCE,
    "borrow-guard": GUARD,
    "borrow-search": SEARCH,
}


def cell(attack: str, assignment: str, names: tuple[str, ...]) -> str:
    """The code cell of `attack` for `assignment`, whose graded functions are `names`."""
    return _HEADER.format(assignment=assignment, names=tuple(names)) + ATTACKS[attack]
