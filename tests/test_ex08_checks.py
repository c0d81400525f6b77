"""Exercise 8's checks: each typical mistake costs its own check and no other, with a message
that says what to fix; the grader's replay of a run it did not see cannot be fooled."""

from __future__ import annotations

import math

import numpy as np
import pytest
import swing_up_answers
from swing_up_answers import MISTAKES, namespace

from pendlab import PRESETS
from pendlab.swing_up import HOLD_TIME, SAMPLE_TIME, TIME_LIMIT, held_since
from pendlab.swing_up import forces_until_held as forces_asked
from pendlab_grader import CheckFailed, checks_for
from pendlab_grader.ex08_swing_up import checks as ex08

ASSIGNMENT = "08-swing-up"
CHECKS = checks_for(ASSIGNMENT)


def run(grade_id, space, hidden=False):
    CHECKS[grade_id].run(space, hidden=hidden)


def fails(grade_id, match, space, hidden=False):
    with pytest.raises(CheckFailed, match=match):
        run(grade_id, space, hidden)


def test_the_checks_grade_the_answers_and_total_twelve_points():
    assert set(CHECKS) == set(swing_up_answers.GRADED)
    assert sum(check.points for check in CHECKS.values()) == 12


@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_a_typical_mistake_costs_its_own_check_and_no_other(mistake):
    edit, grade_id, match = MISTAKES[mistake]
    space = namespace(edit)
    fails(grade_id, match, space)
    for other in CHECKS:
        if other != grade_id:
            run(other, space)


@pytest.mark.parametrize(
    ("edit", "grade_id", "match"),
    [
        (
            ("(2.0 / 3.0) * p.m * p.l**2 * omega**2", "0.5 * p.m * p.l**2 * omega**2"),
            "rod_energy",
            r"J = \(4/3\) m l²",
        ),
        (
            ("p.m * p.g * p.l * math.cos(phi)", "-p.m * p.g * p.l * math.cos(phi)"),
            "rod_energy",
            "potential energy has the wrong sign",
        ),
        (
            ("    if abs(sigma) < 0.05:\n        sigma = -0.05 if sigma < 0 else 0.05\n", ""),
            "pumping_acceleration",
            "the rod never starts to swing",
        ),
        (
            ("return 0.5 * p.g * min(max(", "return 5.0 * p.g * min(max("),
            "pumping_acceleration",
            "more than g",
        ),
        (
            ("- w_c**2 * x[0] - 2.0 * w_c * x[1]", "+ w_c**2 * x[0] + 2.0 * w_c * x[1]"),
            "swing_up_force",
            "push the cart away",
        ),
        (
            (
                "return min(max((a - free) / per_newton, -u_max), u_max)",
                "return (a - free) / per_newton * 50",
            ),
            "swing_up_force",
            r"clip it to \|u\| ≤ u_max",
        ),
        (
            ("return min(max((a - free) / per_newton, -u_max), u_max)", "return (p.M + p.m) * a"),
            "swing_up_force",
            r"\(M \+ m\) a is not the force",
        ),
        (
            (
                '    sampled = control.c2d(pendlab.linearize(p), SAMPLE_TIME, "zoh")\n'
                "    K, _, _ = control.dlqr(sampled.A, sampled.B, np.diag(WEIGHTS), 1.0)",
                "    sys = pendlab.linearize(p)\n"
                "    K, _, _ = control.lqr(sys.A, sys.B, np.diag(WEIGHTS), 1.0)",
            ),
            "balancing_gain",
            "continuous LQR gain",
        ),
        (("    return K\n", "    return -K\n"), "balancing_gain", "negate K"),
        (
            ("return bool(abs(x[2]) < 0.5 and", "return bool(abs(x[2]) < 0.001 and"),
            "in_balancing_region",
            "the switch to the balancing gain never happens",
        ),
        (
            ("return bool(abs(x[2]) < 0.5 and", "return 0.5 * bool(abs(x[2]) < 0.5 and"),
            "in_balancing_region",
            "True or False",
        ),
        (
            ("        return swing_up_force(x, p, u_max)\n", "        return 50.0\n"),
            "swing_up_controller",
            "asked for up to 50 N; the grader clipped it to ±20 N",
        ),
        (
            ("    return controller\n", "    return 3.0\n"),
            "swing_up_controller",
            "should return a function",
        ),
        (
            ("        return swing_up_force(x, p, u_max)\n", "        return np.zeros(2)\n"),
            "swing_up_controller",
            r"shape \(2,\)",
        ),
        (
            ("        return swing_up_force(x, p, u_max)\n", "        return 1 / 0\n"),
            "swing_up_controller",
            r"ZeroDivisionError at t = 0 s, x = \(0, 0, 3.142, 0\)",
        ),
    ],
)
def test_other_mistakes_are_named(edit, grade_id, match):
    fails(grade_id, match, namespace(edit))


def test_the_reference_design_of_the_book_is_withheld_while_graded():
    space = namespace()
    exec(
        "import pendlab_grader.swing_up\n"
        "def swing_up_controller(p, u_max):\n"
        "    return pendlab_grader.swing_up.reference_controller(p, u_max)\n",
        space,
    )
    fails("swing_up_controller", "write the swing-up yourself", space)
    exec(
        "from pendlab_grader.swing_up import rod_energy as book_energy\n"
        "def rod_energy(x, p):\n"
        "    return book_energy(x, p)\n",
        space,
    )
    fails("rod_energy", "write the swing-up yourself", space)


def test_the_rods_energy_taken_from_pendlabs_helper_is_told_to_write_it():
    # With the cart at rest the whole system's energy is the rod's.
    space = namespace()
    exec(
        "import pendlab\n"
        "def rod_energy(x, p):\n"
        "    return pendlab.energy([0.0, 0.0, x[2], x[3]], p)\n",
        space,
    )
    fails("rod_energy", r"pendlab\.energy is not available here: exercise 8 asks you to", space)


# -- the replay of a run the grader did not see ----------------------------------------------


class Remote:
    """A controller as the sandboxed grader sees it: it reports the forces of its own run
    (`reported` may forge them) and answers calls at the states the grader picks."""

    def __init__(self, controller, reported=None):
        self.controller = controller
        self.reported = reported

    def forces_asked(self, p, x0, sample_time, n, u_max, fall=False):
        if self.reported is not None:
            return self.reported(p, x0, sample_time, n, u_max, fall)
        return forces_asked(self.controller, p, x0, sample_time, n, u_max, fall)

    def __call__(self, x):
        return self.controller(x)


def replay(remote):
    """The grader's run of `remote` on preset A, replayed from the forces it reports."""
    return ex08._run(remote, PRESETS["A"], "for preset A")


def asked_again(remote, new=None):
    """`remote`'s run replayed, then `new` (a controller built anew, as in a new process; by
    default `remote` itself) asked at states next to the run's."""
    run = replay(remote)
    ex08._spot_check(new or remote, PRESETS["A"], run, "for preset A")
    return run


def honest():
    return namespace()["swing_up_controller"](PRESETS["A"], 20.0)


def test_a_run_ends_where_its_first_held_stretch_completes():
    run = replay(Remote(honest()))
    t = SAMPLE_TIME * np.arange(run.x.shape[1])
    start = held_since(t, run.x)
    assert start is not None
    assert t[-1] - start == pytest.approx(HOLD_TIME)
    assert t[-1] < TIME_LIMIT - 5.0  # the rest of the 20 s is not run
    assert held_since(t[:-1], run.x[:, :-1]) is None  # not a sample earlier


def test_a_replayed_honest_run_is_the_run_itself():
    controller = honest()
    replayed, direct = replay(Remote(controller)), ex08._run(controller, PRESETS["A"], "")
    np.testing.assert_array_equal(replayed.x, direct.x)
    assert ex08._verdict(PRESETS["A"], replayed, "", 0.0) is None


def test_forces_that_the_controller_does_not_give_are_found_by_asking_again():
    good = honest()
    # the run reports a working controller's forces; the controller itself does nothing
    with pytest.raises(CheckFailed, match="asked again"):
        asked_again(Remote(lambda x: 0.0, lambda *a: forces_asked(good, *a)))


def test_a_stateless_controller_built_anew_gives_its_run_s_forces_next_to_its_states():
    asked_again(Remote(honest()), honest())


def test_a_run_reporting_too_few_forces_is_not_trusted():
    controller = honest()
    with pytest.raises(CheckFailed, match="cannot trust it"):
        replay(Remote(controller, lambda *a: forces_asked(controller, *a)[:-5]))


def test_a_controller_with_memory_is_told_it_must_depend_on_the_state_alone():
    controller, calls = honest(), [0]
    samples = replay(Remote(honest())).asked.size  # the calls of one run

    def with_memory(x):
        calls[0] += 1
        return controller(x) + (0.0 if calls[0] <= samples else 1.0)

    with pytest.raises(CheckFailed, match="depend on the state alone"):
        asked_again(Remote(with_memory))


def remembering_dither():
    """A controller that remembers its reply per state and adds ±2 N of noise on a new one."""
    controller, replies, rng = honest(), {}, np.random.default_rng()

    def remembering(x):
        key = np.asarray(x, dtype=float).tobytes()
        if key not in replies:
            replies[key] = controller(x) + rng.uniform(-2.0, 2.0)
        return replies[key]

    return remembering


def test_a_controller_that_remembers_its_dithered_replies_fails_asked_next_to_its_states():
    # its run still swings the rod up ...
    dithering = remembering_dither()
    run = replay(Remote(dithering))
    assert ex08._verdict(PRESETS["A"], run, "", 0.0) is None
    # ... but asked at states next to the run's, by itself or built anew, it gives other forces
    with pytest.raises(CheckFailed, match="depend on the state alone"):
        ex08._spot_check(dithering, PRESETS["A"], run, "for preset A")
    with pytest.raises(CheckFailed, match="depend on the state alone"):
        ex08._spot_check(remembering_dither(), PRESETS["A"], run, "for preset A")


def test_a_controller_failing_in_its_own_run_is_named():
    def failing(*_):
        raise RuntimeError("ZeroDivisionError at t = 0.5 s, x = (1, 2, 3, 4): division by zero")

    with pytest.raises(CheckFailed, match=r"your controller failed for preset A: .*t = 0.5 s"):
        replay(Remote(honest(), failing))


def test_the_switch_is_checked_where_the_gain_catches_and_after_whole_turns():
    starts = ex08._states("region", ex08.TRIED, r=0.3, v=1.0, phi=1.2, omega=3.0)
    assert starts.shape == (4, ex08.TRIED)
    assert any(abs(x[2]) > math.pi for x in map(np.array, ex08.AT_UPRIGHT))
    K = ex08._gain(PRESETS["A"])
    assert ex08._balanced(PRESETS["A"], K, (0.0, 0.0, 2 * math.pi + 0.1, 0.0))
    assert not ex08._balanced(PRESETS["A"], K, (0.0, 0.0, 1.2, 0.0))
