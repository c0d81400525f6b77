"""The one meaning of "caught" (pendlab.criteria) and the noise sequences (pendlab.noise)."""

import control
import numpy as np
import pytest

import pendlab
from pendlab import criteria
from pendlab.noise import noise_sequences


def _run(final=(0.0, 0.0, 0.0, 0.0), peak_phi=0.0, peak_r=0.0, T=21):
    x = np.zeros((4, T))
    x[:, -1] = final
    x[2, T // 2] = peak_phi
    x[0, T // 2] = peak_r
    return x


@pytest.mark.parametrize(
    ("x", "track", "outcome"),
    [
        (_run(), None, "caught"),
        (_run(final=(3.0, 0.09, 0.005, -0.04)), None, "caught"),  # the cart may still creep
        (_run(final=(0.0, 0.0, 0.011, 0.0)), None, "unsettled"),
        (_run(final=(0.0, 0.0, 0.0, 0.051)), None, "unsettled"),
        (_run(peak_phi=-np.pi / 2), None, "fell"),
        (_run(peak_r=1.2), 2.0, "off the track"),
        (_run(peak_r=1.2), 3.0, "caught"),
        (_run(peak_r=1.2, peak_phi=2.0), 2.0, "fell"),
    ],
)
def test_catch_outcome_of_one_run(x, track, outcome):
    assert pendlab.catch_outcome(x, track=track) == outcome
    assert pendlab.caught(x, track=track) is (outcome == "caught")


def test_a_run_that_stopped_early_is_diverged():
    x = _run()
    x[:, 15:] = np.nan
    assert criteria.catch_outcome(x) == "diverged"


def test_batches_have_one_outcome_per_run():
    batch = np.stack([_run(), _run(peak_phi=2.0), _run(final=(0, 0, 0.5, 0))], axis=1)
    np.testing.assert_array_equal(criteria.catch_outcome(batch), ["caught", "fell", "unsettled"])
    np.testing.assert_array_equal(criteria.caught(batch), [True, False, False])


def test_lqr_slow_cart_mode_is_caught_within_the_horizon():
    # LQR with Q = I, R = 1 on preset B leaves a cart mode near −0.1 1/s: the rod is up long
    # before the cart is home, and that is a catch.
    from pendlab import simulate

    lin = pendlab.linearize("B")
    K, _, E = control.lqr(lin.A, lin.B, np.eye(4), 1.0)
    assert np.max(E.real) > -0.15
    run = simulate("B", [0.0, 0.0, 0.5, 0.0], criteria.CATCH_HORIZON, K=K)
    assert abs(run.x[1, -1]) > 0.01
    assert pendlab.caught(run.x)


@pytest.mark.parametrize(
    ("x", "error", "match"),
    [
        (np.zeros(4), ValueError, r"shape \(4, T\)"),
        (np.zeros((3, 10)), ValueError, r"got shape \(3, 10\)"),
        ("a", TypeError, "array of states"),
    ],
)
def test_bad_trajectories_are_refused(x, error, match):
    with pytest.raises(error, match=match):
        pendlab.caught(x)


@pytest.mark.parametrize(
    ("track", "error"),
    [(0.0, ValueError), (-1.0, ValueError), (np.inf, ValueError), ("1", TypeError)],
)
def test_bad_track_lengths_are_refused(track, error):
    with pytest.raises(error, match="track"):
        pendlab.caught(_run(), track=track)


def test_noise_sequences_are_repeatable_and_have_their_deviations():
    t = np.linspace(0.0, 100.0, 20001)
    a = noise_sequences(t, actuator=0.1, sensor=(0.01, 0.002), seed=3)
    b = noise_sequences(t, actuator=0.1, sensor=(0.01, 0.002), seed=3)
    np.testing.assert_array_equal(a.w, b.w)
    np.testing.assert_array_equal(a.eta, b.eta)
    assert a.w.shape == (t.size,)
    assert a.eta.shape == (2, t.size)
    np.testing.assert_allclose([a.w.std(), *a.eta.std(axis=1)], [0.1, 0.01, 0.002], rtol=0.03)
    w, eta = a.at(0.5 * (t[10] + t[11]))
    assert w == pytest.approx(0.5 * (a.w[10] + a.w[11]))
    np.testing.assert_allclose(eta, 0.5 * (a.eta[:, 10] + a.eta[:, 11]))


def test_noise_intensity_is_the_low_frequency_spectrum_of_the_interpolated_sequence():
    # The variance of the integral of the interpolated noise over [0, T] is, for T ≫ Δt,
    # σ² Δt · T: the intensity Q_N of white noise with the same effect on a slow system.
    t = np.linspace(0.0, 20.0, 2001)
    integrals = []
    for seed in range(400):
        noise = noise_sequences(t, actuator=0.5, seed=seed)
        integrals.append(np.trapezoid(noise.w, t))
    QN, RN = noise_sequences(t, actuator=0.5, sensor=(0.1, 0.2)).intensities()
    assert np.var(integrals) == pytest.approx(QN[0, 0] * t[-1], rel=0.15)
    np.testing.assert_allclose(RN, np.diag([0.1**2, 0.2**2]) * 0.01)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"t": [0.0]}, ValueError, "at least two"),
        ({"t": [0.0, 0.1, 0.3]}, ValueError, "uniform"),
        ({"t": [0.0, 0.1], "actuator": -1.0}, ValueError, "actuator"),
        ({"t": [0.0, 0.1], "sensor": 0.1}, ValueError, "two standard deviations"),
        ({"t": [0.0, 0.1], "sensor": (0.1, np.nan)}, ValueError, r"sensor\[1\]"),
        ({"t": [0.0, 0.1], "actuator": "big"}, TypeError, "actuator"),
    ],
)
def test_bad_noise_requests_are_refused(kwargs, error, match):
    with pytest.raises(error, match=match):
        noise_sequences(**kwargs)
