"""The q-double-dot reconstruction of isoglide_ros.planning.acceleration_estimator on
analytic streams."""

import math

import numpy as np
import pytest

from isoglide_ros.planning.acceleration_estimator import (
    START_ASSUMED, START_TWO_POINT, THREE_POINT, AccelerationEstimator, differentiate,
    three_point_weights)
from isoglide_ros.errors import StateError

P1 = np.array([0.7, 0.8, 0.9])     # m, the paper's move
P2 = np.array([0.95, 1.05, 0.65])  # m
T = 10.0                           # s


def quintic(t):
    """The paper's rest-to-rest move: (qd [m/s], qdd [m/s^2], q'''' [m/s^4]) at times t."""
    s = np.asarray(t, dtype=float)[:, None] / T
    dq = P2 - P1
    qd = dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    qdd = dq * (60 * s - 180 * s**2 + 120 * s**3) / T**2
    snap = dq * (-360 + 720 * s) / T**4
    return qd, qdd, snap


# A rest-to-rest profile of constant-jerk phases (s, m/s^3), one column per joint.
PHASES = [(0.2, (1.0, -2.0, 0.5)), (0.3, (0.0, 0.0, 0.0)), (0.2, (-1.0, 2.0, -0.5)),
          (0.25, (-1.5, 0.7, 0.0)), (0.25, (1.5, -0.7, 0.0))]


def constant_jerk(t):
    """(qd [m/s], qdd [m/s^2]) of PHASES at times t [s], and the switch times [s]."""
    t = np.asarray(t, dtype=float)
    qd = np.zeros((len(t), 3))
    qdd = np.zeros((len(t), 3))
    start, v, a = 0.0, np.zeros(3), np.zeros(3)
    switches = []
    for duration, jerk in PHASES:
        jerk = np.array(jerk)
        inside = (t >= start) & (t < start + duration)
        dt = (t[inside] - start)[:, None]
        qd[inside] = v + a * dt + jerk * dt**2 / 2
        qdd[inside] = a + jerk * dt
        v, a = v + a * duration + jerk * duration**2 / 2, a + jerk * duration
        start += duration
        switches.append(start)
    qd[t >= start], qdd[t >= start] = v, a
    return qd, qdd, switches[:-1]


def jumps():
    """|jerk change| [m/s^3] at each switch of PHASES, the largest over the joints."""
    jerks = np.array([j for _, j in PHASES])
    return np.abs(np.diff(jerks, axis=0)).max(axis=1)


def uneven_stamps(rng, start, stop, low, high):
    """Integer-nanosecond stamps with spacings drawn from [low, high] s."""
    steps = rng.uniform(low, high, int((stop - start) / low) + 2)
    t = start + np.concatenate([[0.0], np.cumsum(steps)])
    return np.round(t[t < stop] * 1e9).astype(np.int64)


def test_weights_differentiate_a_parabola_exactly():
    h1, h2 = 0.3e-3, 0.7e-3  # s
    w = three_point_weights(h1, h2)
    t = np.array([-h1 - h2, -h2, 0.0])
    for c, expected in ((np.ones(3), 0.0), (t, 1.0), (t**2, 0.0), ((t + 1)**2, 2.0)):
        assert np.dot(w, c) == pytest.approx(expected, abs=1e-9)


def test_constant_jerk_is_exact_outside_switches_on_uneven_stamps():
    rng = np.random.default_rng(1)
    stamps = uneven_stamps(rng, 0.0, 1.2, 0.2e-3, 1.5e-3)
    t = stamps * 1e-9
    qd, qdd, switches = constant_jerk(t)
    est, orders = differentiate(stamps, qd)
    # a sample is clean when no switch lies inside the window of its difference
    window_start = t[np.maximum(np.arange(len(t)) - 2, 0)]
    dirty = np.zeros(len(t), dtype=bool)
    for ts in switches:
        dirty |= (window_start < ts) & (t > ts)
    assert orders[0] == START_ASSUMED and orders[1] == START_TWO_POINT
    assert (orders[2:] == THREE_POINT).all()
    # the stream starts at rest in a constant-jerk phase: samples 1 and 2 are exact too
    np.testing.assert_allclose(est[~dirty], qdd[~dirty], rtol=0, atol=1e-9)
    assert dirty.sum() <= 2 * len(switches)


def test_jerk_switch_error_is_bounded():
    """At most |jerk change| h / 3 for uniform spacing h, below h2 / 2 for uneven."""
    for h in (0.5e-3, 1e-3, 2e-3):  # s
        stamps = np.arange(0, round(1.2 / h)) * round(h * 1e9)
        qd, qdd, _ = constant_jerk(stamps * 1e-9)
        err = np.abs(differentiate(stamps, qd)[0] - qdd).max()
        assert err <= jumps().max() * h / 3 + 1e-9, (h, err)
        assert err > jumps().max() * h / 5  # the bound is not loose
    rng = np.random.default_rng(2)
    stamps = uneven_stamps(rng, 0.0, 1.2, 0.2e-3, 2e-3)
    qd, qdd, _ = constant_jerk(stamps * 1e-9)
    h2 = np.diff(stamps, prepend=stamps[0]) * 1e-9
    err = np.abs(differentiate(stamps, qd)[0] - qdd).max(axis=1)
    assert (err <= jumps().max() * h2 / 2 + 1e-9).all()


@pytest.mark.parametrize('h', [1e-3, 4e-3, 10e-3])
def test_quintic_error_is_second_order(h):
    """Error below max|q''''| h2 (h1 + h2) / 6 = max|q''''| h^2 / 3 [m/s^2]."""
    stamps = np.arange(0, round(T / h) + 1) * round(h * 1e9)
    qd, qdd, snap = quintic(stamps * 1e-9)
    est, _ = differentiate(stamps, qd)
    err = np.abs(est - qdd)
    bound = np.abs(snap).max(axis=0) * h**2 / 3
    assert (err[2:] <= bound * (1 + 1e-6) + 1e-15).all()
    assert err[2:].max() > 0.3 * bound.max()   # second order indeed, not better
    # start samples: qdd(0) = 0 holds for the quintic; sample 2 is then first order in h^2
    assert err[:2].max() <= np.abs(snap).max() * h**2


def test_restart_on_gap_and_on_stamp_backwards():
    est = AccelerationEstimator(gap_timeout=0.01)
    assert est.update(0, [0.0, 0.0, 0.0])[1] == START_ASSUMED
    assert est.update(1_000_000, [0.001, 0.0, 0.0]) == ([2.0, 0.0, 0.0], START_TWO_POINT)
    assert est.update(2_000_000, [0.002, 0.0, 0.0])[1] == THREE_POINT
    qdd, order = est.update(2_000_000 + 10_000_001, [0.5, 0.5, 0.5])  # gap > 10 ms
    assert (qdd, order) == ([0.0, 0.0, 0.0], START_ASSUMED)
    assert est.restarts == 1
    assert est.update(12_000_001 + 10_000_000, [0.5, 0.5, 0.5])[1] == START_TWO_POINT
    assert est.update(1_000, [0.1, 0.1, 0.1]) == ([0.0, 0.0, 0.0], START_ASSUMED)  # back
    assert est.restarts == 2
    assert est.last_stamp == 1_000


def test_refuses_repeated_stamp_and_bad_velocity_keeping_history():
    est = AccelerationEstimator(gap_timeout=1.0)
    est.update(5, [0.0, 0.0, 0.0])
    with pytest.raises(StateError, match='repeats the last one'):
        est.update(5, [1.0, 0.0, 0.0])
    with pytest.raises(StateError, match='finite'):
        est.update(6, [math.nan, 0.0, 0.0])
    with pytest.raises(StateError, match='expected 3'):
        est.update(6, [0.0, 0.0])
    assert est.last_stamp == 5
    assert est.update(1_000_005, [0.001, 0.0, 0.0])[1] == START_TWO_POINT


@pytest.mark.parametrize('timeout', [0.0, -1.0, math.nan, 'x', True])
def test_refuses_bad_gap_timeout(timeout):
    with pytest.raises(StateError, match='gap_timeout'):
        AccelerationEstimator(timeout)


def test_nanosecond_stamps_keep_precision_at_ros_epoch():
    """A stream stamped at ~1.7e9 s differentiates as well as one stamped at 0."""
    stamps = np.arange(0, 1000) * 1_000_000
    qd, _, _ = constant_jerk(stamps * 1e-9)
    near_zero, _ = differentiate(stamps, qd)
    at_epoch, _ = differentiate(stamps + 1_700_000_000_123_456_789, qd)
    np.testing.assert_array_equal(near_zero, at_epoch)


def test_undo_takes_back_a_sample_as_if_it_never_came():
    """A glitch sample (1 us after the last, another velocity) is taken back: the next good
    sample gets the same acceleration as in a stream that never had the glitch."""
    t = np.array([0.0, 0.002, 0.004, 0.006]) * 1e9   # ns
    v = np.array([[0.0, 0.0, 0.0], [0.004, 0.0, 0.0], [0.016, 0.0, 0.0], [0.036, 0.0, 0.0]])
    clean = AccelerationEstimator(1.0)
    glitched = AccelerationEstimator(1.0)
    for i in range(3):
        clean.update(int(t[i]), v[i])
        glitched.update(int(t[i]), v[i])
    qdd, _ = glitched.update(int(t[2]) + 1000, [0.5, 0.0, 0.0])
    assert abs(qdd[0]) > 1e4            # what the glitch reads as
    glitched.undo()
    assert glitched.last_stamp == int(t[2])
    assert glitched.update(int(t[3]), v[3]) == clean.update(int(t[3]), v[3])
