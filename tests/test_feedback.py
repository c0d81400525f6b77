"""as_gain normalises every form of a gain, closed_loop_poles and saturate do what they say."""

import control
import numpy as np
import pytest

import pendlab
from pendlab.feedback import WholeLqrResultError, as_gain, closed_loop_poles, saturate

EXPECTED = np.array([[1.0, -2.0, 3.5, 4.0]])


@pytest.mark.parametrize(
    "K",
    [
        [1, -2, 3.5, 4],
        (1, -2, 3.5, 4),
        [[1, -2, 3.5, 4]],
        [[1], [-2], [3.5], [4]],
        np.array([1, -2, 3.5, 4]),
        np.array([[1, -2, 3.5, 4]]),
        np.array([[1], [-2], [3.5], [4]]),
        np.asmatrix([1, -2, 3.5, 4]),
        np.asmatrix([[1], [-2], [3.5], [4]]),
    ],
    ids=lambda K: f"{type(K).__name__}{np.shape(K)}",
)
def test_as_gain_accepts_the_listed_forms(K):
    gain = as_gain(K)
    assert type(gain) is np.ndarray
    assert gain.dtype == np.float64
    np.testing.assert_array_equal(gain, EXPECTED)


def test_as_gain_converts_integers_to_floats():
    gain = as_gain(np.array([1, -2, 3, 4], dtype=np.int64))
    assert gain.dtype == np.float64
    np.testing.assert_array_equal(gain, [[1.0, -2.0, 3.0, 4.0]])


def test_as_gain_returns_a_new_array():
    K = np.array([[1.0, 2.0, 3.0, 4.0]])
    gain = as_gain(K)
    gain[0, 0] = 99.0
    assert K[0, 0] == 1.0


def test_as_gain_accepts_what_place_and_lqr_return():
    sys = pendlab.linearize("A")
    for K in (
        control.place(sys.A, sys.B, [-1, -2, -3, -4]),
        control.lqr(sys.A, sys.B, np.eye(4), 1)[0],
    ):
        assert as_gain(K).shape == (1, 4)


def test_as_gain_with_another_number_of_states():
    assert as_gain([1, 2], n_states=2).shape == (1, 2)


@pytest.mark.parametrize(
    ("K", "match"),
    [
        ([1, 2, 3], r"shape \(4,\), \(1, 4\) or \(4, 1\).*got shape \(3,\)"),
        (np.ones((2, 4)), r"got shape \(2, 4\)"),
        (np.ones((2, 2)), r"got shape \(2, 2\)"),
        (np.ones((1, 1, 4)), r"got shape \(1, 1, 4\)"),
        (3.0, r"got shape \(\)"),
        ([1, 2, np.nan, 4], "finite"),
        ([1, np.inf, 3, 4], "finite"),
    ],
)
def test_as_gain_rejects_wrong_shapes_and_non_finite_values(K, match):
    with pytest.raises(ValueError, match=match):
        as_gain(K)


@pytest.mark.parametrize("K", [None, "1 2 3 4", ["a", "b", "c", "d"], [1, 2, 3, object()]])
def test_as_gain_rejects_non_numbers_with_a_type_error(K):
    with pytest.raises(TypeError, match="numeric"):
        as_gain(K)


def test_as_gain_names_the_lqr_tuple_mistake():
    sys = pendlab.linearize("A")
    with pytest.raises(TypeError, match=r"whole result \(K, S, E\) of control.lqr"):
        as_gain(control.lqr(sys.A, sys.B, np.eye(4), 1))


def test_as_gain_names_the_lqr_triple_also_as_lists_but_not_three_numbers():
    sys = pendlab.linearize("A")
    plain = [np.asarray(part).tolist() for part in control.lqr(sys.A, sys.B, np.eye(4), 1)]
    with pytest.raises(WholeLqrResultError, match=r"pass its first element"):
        as_gain(plain)
    with pytest.raises(ValueError, match="shape"):
        as_gain((1.0, 2.0, 3.0))


def test_as_gain_rejects_complex_gains():
    with pytest.raises(TypeError, match="numeric"):
        as_gain(np.array([1, 2, 3, 4]) + 1j)


@pytest.mark.parametrize("preset", ["A", "B", "C"])
def test_closed_loop_poles_are_the_placed_poles(preset):
    sys = pendlab.linearize(preset)
    K = control.place(sys.A, sys.B, [-1, -2, -3, -4])
    np.testing.assert_allclose(closed_loop_poles(sys.A, sys.B, K), [-4, -3, -2, -1], atol=1e-8)
    # Any accepted form of K gives the same poles.
    np.testing.assert_allclose(
        closed_loop_poles(sys.A, sys.B, np.ravel(K).tolist()), [-4, -3, -2, -1], atol=1e-8
    )


def test_closed_loop_poles_of_a_complex_pair():
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    poles = closed_loop_poles(A, B, as_gain([2.0, 2.0], n_states=2))  # s² + 2s + 2
    np.testing.assert_allclose(poles, [-1 - 1j, -1 + 1j])


def test_closed_loop_poles_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="square"):
        closed_loop_poles(np.ones((4, 3)), np.ones((4, 1)), np.ones(4))
    with pytest.raises(ValueError, match=r"B must have shape \(4, 1\)"):
        closed_loop_poles(np.eye(4), np.ones((4, 2)), np.ones(4))


def test_saturate_clips_both_sides_and_keeps_the_rest():
    np.testing.assert_array_equal(saturate([-5.0, -1.0, 0.5, 3.0], 2.0), [-2.0, -1.0, 0.5, 2.0])
    assert saturate(7.0, 2.5) == 2.5
    assert isinstance(saturate(7.0, 2.5), float)
    assert saturate(-7.0, None) == -7.0


@pytest.mark.parametrize("u_max", [0.0, -1.0, np.nan, np.inf, "3", [1.0, 2.0], True])
def test_saturate_rejects_bad_limits(u_max):
    with pytest.raises(ValueError, match="u_max must be"):
        saturate(1.0, u_max)
