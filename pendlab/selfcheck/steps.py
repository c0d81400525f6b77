"""The generic comparisons of the self-checks: a case's answer read, then judged step by step.

A recorded case (:mod:`pendlab.selfcheck.records`) calls one of the student's functions, reads
what comes back (``"read"``: a gain, a trajectory, a pair of arrays …) and judges it by its
``"steps"``, in order:

``{"accept": [conditions]}``
    if every condition holds, the case passes;
``{"reject": [conditions], "message": …}``
    if every condition holds, the case fails with the message — a typical mistake recognised;
``{"require": [conditions], "message": …}``
    unless every condition holds, the case fails with the message;
``{"fail": …}``
    the case fails with the message.

A case that reaches the end of its steps passes. The conditions (:data:`CONDITIONS`) compare
with recorded values (``close``: allclose with the case's tolerances), or test properties that
need no answer (``poles_of``: the poles of A − BK or A − LC, with A, B, C from
:func:`pendlab.linearize`; ``stable``; ``faster``; ``outcome``: the rod caught on the nonlinear
model by :func:`pendlab.simulation.reference_run`; ``falls``; ``noisy_loop``: the loop with an
observer and noise run by :func:`pendlab.simulate` …). A message may name what the failing
condition found, as ``{t:.2f}`` (where a trajectory departs), ``{parts}`` (which entries
differ), ``{value}`` (a number the student returned) or ``{answer}`` (their poles).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import criteria
from ..model import energy, linearize
from ..params import Params
from . import reading
from .errors import CheckFailed
from .poles import closed_loop_poles, observer_is_faster, poles_match
from .records import decode

__all__ = ["CONDITIONS", "Judged", "judge", "read"]


# --- reading the answer --------------------------------------------------------------------


def _reader(spec: Mapping[str, Any], parts: Mapping[str, Any]) -> Callable[[Any], Any]:
    what = spec.get("what", "your answer")
    kind = spec["as"]
    if kind == "array":
        shape = tuple(spec["shape"]) if "shape" in spec else None
        return lambda value: reading.as_array(value, what, shape=shape)
    if kind == "vector":
        shape = tuple(spec["shape"]) if "shape" in spec else None
        return lambda value: reading.as_vector(
            value, what, spec["size"], spec["message"], shape=shape
        )
    if kind == "number":
        return lambda value: reading.as_number(value, what, message=spec.get("message"))
    if kind == "gain":
        return lambda value: reading.gain_answer(value, what)
    if kind == "observer_gain":
        return lambda value: reading.as_observer_gain(value, what)
    if kind == "matrix":
        shape = tuple(spec["shape"])
        return lambda value: reading.as_matrix(value, what, shape, spec["meaning"])
    if kind == "trajectory":
        return lambda value: reading.as_trajectory(value, what, spec["times"])
    if kind == "samples":
        return lambda value: reading.as_samples(value, what, spec["samples"])
    if kind == "forces":
        if "per_interval_of" in spec:
            # One force per interval between the samples read so far (or one more, unused).
            intervals = parts[spec["per_interval_of"]].shape[1] - 1
            message = spec["message"].replace("{intervals}", str(intervals))
            return lambda value: reading.as_forces(
                value, what, (intervals, intervals + 1), message
            )[:intervals]
        if "per_column_of" in spec:
            # One force per column of the states read so far (a run may stop early at a fall).
            columns = parts[spec["per_column_of"]].shape[1]
            message = spec["message"].replace("{columns}", str(columns))
            return lambda value: reading.as_forces(value, what, (columns,), message)
        return lambda value: reading.as_forces(value, what, tuple(spec["sizes"]), spec["message"])
    if kind == "poles":
        return lambda value: reading.as_poles(value, what, spec.get("count", 4))
    if kind == "truth":
        return lambda value: reading.as_truth(value, what, spec["message"])
    raise ValueError(f"unknown reader {kind!r}")


def read(value: Any, spec: Mapping[str, Any]) -> dict[str, Any]:
    """The student's return value read by `spec`: its parts by name (``"answer"`` if whole)."""
    if spec["as"] != "parts":
        return {"answer": _reader(spec, {})(value)}
    wanted = spec["parts"]
    fields = spec.get("object_with")
    if fields and not isinstance(value, tuple | list) and all(hasattr(value, f) for f in fields):
        raise CheckFailed(spec["object_message"].format(type=type(value).__name__))
    if not isinstance(value, tuple | list) or len(value) != len(wanted):
        raise CheckFailed(spec["message"].format())
    parts: dict[str, Any] = {}
    for part, item in zip(wanted, value, strict=True):
        parts[part["name"]] = _reader(part, parts)(item)
    return parts


# --- the case being judged -----------------------------------------------------------------


@dataclass
class Judged:
    """One case while it is judged: its arguments and data, the answer read, what was found."""

    case: Mapping[str, Any]
    args: list[Any]
    parts: dict[str, Any]
    found: dict[str, Any] = field(default_factory=dict)

    @property
    def params(self) -> Params:
        """The parameters of the case's model (its A, B, C; its nonlinear runs)."""
        return decode(self.case["params"])

    def value(self, target: Any) -> Any:
        """A recorded value, an argument of the call (``{"arg": i}``) or a law's force."""
        if isinstance(target, dict) and set(target) == {"arg"}:
            return self.args[target["arg"]]
        if isinstance(target, dict) and set(target) == {"law"}:
            return self._law(target["law"])
        return decode(target)

    def answer(self, selection: Any = "answer") -> Any:
        """A part of the answer (``"X"``, or ``{"part": "X", "column": 0}``)."""
        if isinstance(selection, str):
            return self.parts[selection]
        array = self.parts[selection["part"]]
        return array[:, selection["column"]] if "column" in selection else array

    def matrices(self) -> dict[str, NDArray]:
        """A, B, C of the upright linearisation, Φ and Γ if recorded, the student's K and L."""
        if "matrices" not in self.found:
            sys = linearize(self.params)
            found = {"A": np.asarray(sys.A), "B": np.asarray(sys.B), "C": np.asarray(sys.C)}
            found.update({name: decode(m) for name, m in self.case.get("model", {}).items()})
            for name in ("K", "L"):
                found[name] = self.parts.get(name, self.parts.get("answer"))
            self.found["matrices"] = found
        return self.found["matrices"]

    def _law(self, law: Mapping[str, Any]) -> NDArray:
        """The force u = −K x (clipped at u_max, applied `delay` samples late) along the
        states of the answer; for a sampled run, at the samples that begin an interval."""
        K = np.asarray(self.value(law["gain"]), dtype=float).reshape(1, 4)
        states = self.answer(law["states"])
        if law.get("per_interval"):
            states = states[:, :-1]
        forces = -(K @ states)[0]
        if "u_max" in law:
            limit = float(self.value(law["u_max"]))
            forces = np.clip(forces, -limit, limit)
        if law.get("delay"):
            forces = np.r_[0.0, forces[:-1]]
        return forces


# --- the conditions ------------------------------------------------------------------------


def _close(judged: Judged, c: Mapping[str, Any]) -> bool:
    actual = np.asarray(judged.answer(c["close"]))
    expected = np.asarray(judged.value(c["to"]))
    if c.get("columns") == "of_answer" and expected.ndim == 2:
        expected = expected[:, : actual.shape[-1]]
    elif c.get("columns") == "common" and expected.ndim == 2 and actual.ndim == 2:
        # A run that stopped at a fall, against the recorded one up to its fall.
        common = min(actual.shape[-1], expected.shape[-1])
        actual, expected = actual[:, :common], expected[:, :common]
    if actual.shape != expected.shape:
        return False
    tolerance = c["tolerance"]
    if "norm" in tolerance:
        return bool(np.linalg.norm(actual - expected) <= tolerance["norm"])
    near = np.isclose(actual, expected, rtol=tolerance.get("rtol", 0.0), atol=tolerance["atol"])
    if np.all(near):
        return True
    if "names" in c:
        wrong = ~near.reshape(-1)
        judged.found["parts"] = ", ".join(
            n for n, bad in zip(c["names"], wrong, strict=True) if bad
        )
    if "times" in c:
        column = int(np.argmax(~np.all(near, axis=0)))
        judged.found["t"] = float(np.asarray(judged.value(c["times"]))[column])
    return False


def _poles_of(judged: Judged, c: Mapping[str, Any]) -> bool:
    poles = closed_loop_poles(c["poles_of"], judged.matrices())
    return poles_match(poles, judged.value(c["are"]), c.get("rtol", 1e-3))


def _stable(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(np.max(closed_loop_poles(c["stable"], judged.matrices()).real) < 0)


def _faster(judged: Judged, c: Mapping[str, Any]) -> bool:
    matrices = judged.matrices()
    observer = closed_loop_poles(c["faster"], matrices)
    return observer_is_faster(observer, closed_loop_poles(c["than"], matrices))


def _outcome(judged: Judged, c: Mapping[str, Any]) -> bool:
    """How u = −K x (the student's K) ends on the nonlinear model from a start by a horizon:
    "caught", "fell", "diverged" or "unsettled" (:attr:`ReferenceRun.outcome`)."""
    from ..simulation import reference_run  # the simulation is the heaviest import

    start, horizon = c["outcome"]["from"], c["outcome"]["horizon"]
    key = ("outcome", tuple(start), horizon)
    if key not in judged.found:
        K = judged.matrices()["K"]
        run = reference_run(judged.params, start, np.array([0.0, horizon]), K=K)
        judged.found[key] = run.outcome
    return judged.found[key] == c["is"]


def _angles(judged: Judged, c: Mapping[str, Any], key: str) -> NDArray:
    return np.abs(np.asarray(judged.answer(c[key]))[2])


def _falls(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(np.max(_angles(judged, c, "falls")) >= criteria.FALL_ANGLE)


def _never_falls(judged: Judged, c: Mapping[str, Any]) -> bool:
    return not np.any(_angles(judged, c, "never_falls") >= criteria.FALL_ANGLE)


def _fall_time_off(judged: Judged, c: Mapping[str, Any]) -> bool:
    fallen = np.flatnonzero(_angles(judged, c, "fall_time_off") >= criteria.FALL_ANGLE)
    if not fallen.size:
        return False
    judged.found["fall"] = float(np.asarray(judged.value(c["times"]))[fallen[0]])
    return abs(judged.found["fall"] - c["at"]) > c["by"]


def _fewer_columns(judged: Judged, c: Mapping[str, Any]) -> bool:
    return judged.answer(c["fewer_columns"]).shape[-1] < c["than"]


def _exceeds(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(np.max(np.abs(judged.answer(c["exceeds"]))) > c["bound"])


def _above(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(np.all(np.asarray(judged.answer(c["above"])) > judged.value(c["value"])))


def _energy_drifts(judged: Judged, c: Mapping[str, Any]) -> bool:
    e = np.asarray(energy(judged.answer(c["energy_drifts"]), judged.params))
    return bool(np.max(np.abs(e - e[0])) > c["by"])


def _wrong_block(judged: Judged, c: Mapping[str, Any]) -> bool:
    """Whether the first wrong block of rows equals another block (``"misplaced"``) or none:
    found are its ``{rows}``, what it ``{should}`` be and, if misplaced, what it ``{are}``."""
    actual, expected = judged.answer(c["wrong_block"]), np.asarray(judged.value(c["to"]))
    size, names, tolerance = c["rows"], c["names"], c["tolerance"]

    def block(matrix, k):
        return matrix[size * k : size * (k + 1)]

    def same(a, b):
        return np.allclose(a, b, rtol=tolerance["rtol"], atol=tolerance["atol"])

    for k, name in enumerate(names):
        if same(block(actual, k), block(expected, k)):
            continue
        judged.found.update(rows=f"rows {size * k + 1}–{size * (k + 1)}", should=name)
        others = [j for j in range(len(names)) if j != k]
        equal = [j for j in others if same(block(actual, k), block(expected, j))]
        if equal:
            judged.found["are"] = names[equal[0]]
        return bool(equal) == c.get("misplaced", False)
    return False


def _poles_stable(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(np.max(np.asarray(judged.answer(c["poles_stable"])).real) < 0)


def _poles_left_of(judged: Judged, c: Mapping[str, Any]) -> bool:
    return observer_is_faster(judged.answer(), judged.value(c["poles_left_of"]))


def _poles_paired(judged: Judged, c: Mapping[str, Any]) -> bool:
    poles = np.asarray(judged.answer(c["poles_paired"]))
    return not np.any(np.abs(poles.imag) > 0) or poles_match(poles, np.conj(poles))


def _is_true(judged: Judged, c: Mapping[str, Any]) -> bool:
    return bool(judged.answer(c["is_true"]))


def _noisy_loop(judged: Judged, c: Mapping[str, Any]) -> bool:
    """How the loop u = −K x̂ with the student's K and observer L and noise ends
    (:func:`pendlab.simulate`): the rod ``"lost"``, the state ``"unsettled"`` over the last
    seconds, the ``"estimate"`` not converged, or ``"settled"``."""
    if "noisy_loop" not in judged.found:
        judged.found["noisy_loop"] = _run_noisy_loop(judged, c["noisy_loop"])
    return judged.found["noisy_loop"] == c["is"]


def _run_noisy_loop(judged: Judged, spec: Mapping[str, Any]) -> str:
    from ..simulation import simulate  # the simulation is the heaviest import

    matrices = judged.matrices()
    t = np.linspace(0.0, spec["t_final"], spec["points"])
    run = simulate(
        judged.params,
        spec["x0"],
        spec["t_final"],
        K=matrices["K"],
        observer=matrices["L"],
        sensor_noise=spec["sensor"],
        actuator_noise=spec["actuator"],
        noise_period=spec["noise_period"],
        seed=spec["seed"],
        t_eval=t,
    )
    if run.diverged or run.x.shape[1] != t.size or np.any(np.abs(run.x[2]) >= math.pi / 2):
        return "lost"
    late = t >= spec["late_from"]

    def beyond(values, bounds):
        peaks = np.max(np.abs(values[:, late]), axis=1)
        return any(b is not None and peak >= b for peak, b in zip(peaks, bounds, strict=True))

    if beyond(run.x, spec["settled"]):
        return "unsettled"
    if beyond(run.x - run.xhat, spec["estimated"]):
        return "estimate"
    return "settled"


#: The conditions a step may test, by the key that names each in the data.
CONDITIONS: dict[str, Callable[[Judged, Mapping[str, Any]], bool]] = {
    "close": _close,
    "poles_of": _poles_of,
    "stable": _stable,
    "faster": _faster,
    "outcome": _outcome,
    "falls": _falls,
    "never_falls": _never_falls,
    "fall_time_off": _fall_time_off,
    "fewer_columns": _fewer_columns,
    "exceeds": _exceeds,
    "above": _above,
    "energy_drifts": _energy_drifts,
    "wrong_block": _wrong_block,
    "poles_stable": _poles_stable,
    "poles_left_of": _poles_left_of,
    "poles_paired": _poles_paired,
    "is_true": _is_true,
    "noisy_loop": _noisy_loop,
}


def _holds(judged: Judged, condition: Mapping[str, Any]) -> bool:
    names = [key for key in condition if key in CONDITIONS]
    if len(names) != 1:
        raise ValueError(f"a condition names one of {list(CONDITIONS)}, got {dict(condition)}")
    holds = CONDITIONS[names[0]](judged, condition)
    return not holds if condition.get("not") else holds


def _message(judged: Judged, template: str) -> str:
    fields = dict(judged.found)
    answer = judged.parts.get("answer")
    if isinstance(answer, float):
        fields["value"] = answer
    elif isinstance(answer, np.ndarray) and np.iscomplexobj(answer):
        fields["answer"] = reading.show_poles(answer)
    try:
        return template.format_map(fields)
    except (KeyError, IndexError, ValueError) as error:  # a recorded message the case cannot fill
        raise ValueError(
            f"the message {template!r} asks for {error}, which was not found"
        ) from None


def judge(judged: Judged) -> None:
    """Run the steps of a case on its answer; raise :class:`CheckFailed` if one fails."""
    for step in judged.case["steps"]:
        if "accept" in step:
            if all(_holds(judged, c) for c in step["accept"]):
                return
        elif "reject" in step:
            if all(_holds(judged, c) for c in step["reject"]):
                raise CheckFailed(_message(judged, step["message"]))
        elif "require" in step:
            if not all(_holds(judged, c) for c in step["require"]):
                raise CheckFailed(_message(judged, step["message"]))
        elif "fail" in step:
            raise CheckFailed(_message(judged, step["fail"]))
        else:
            raise ValueError(f"a step accepts, rejects, requires or fails; got {dict(step)}")
