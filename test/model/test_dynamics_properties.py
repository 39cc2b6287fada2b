"""Structural properties of the model: M symmetric positive definite, the direct dynamics
inverting the inverse dynamics, single states equal batches, and bad states refused."""

import numpy as np
import pytest

from isoglide_ros.model import dynamics, kinematics
from isoglide_ros.errors import StateError
from isoglide_ros.model.params import RobotParams

P1 = np.array([0.7, 0.8, 0.9])


def test_mass_matrix_is_symmetric_positive_definite(robot_cases):
    for c in robot_cases:
        M = dynamics.mass_matrix(c.params, c.q)
        np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0,
                                   atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        # no smaller than the bodies that move with one slider only: the platform and slider
        lower = c.ref.m4 + np.array([a.m1 for a in c.ref.arms])
        assert np.all(np.diagonal(M, axis1=-2, axis2=-1) >= lower - 1e-9)


def test_forward_dynamics_inverts_inverse_dynamics(robot_cases):
    worst = 0.0
    for c in robot_cases:
        F = dynamics.inverse_dynamics(c.params, c.q, c.qd, c.qdd)
        qdd = dynamics.forward_dynamics(c.params, c.q, c.qd, F)
        worst = max(worst, np.max(np.abs(qdd - c.qdd)) / np.max(np.abs(c.qdd)))
    assert worst < 1e-10


def test_mass_matrix_and_bias_compose_the_inverse_dynamics(robot_cases):
    for c in robot_cases:
        M = dynamics.mass_matrix(c.params, c.q)
        h = dynamics.bias_forces(c.params, c.q, c.qd)
        F = dynamics.inverse_dynamics(c.params, c.q, c.qd, c.qdd)
        np.testing.assert_allclose(np.einsum('nij,nj->ni', M, c.qdd) + h, F,
                                   rtol=0, atol=1e-9 * np.abs(F).max())


def test_one_state_equals_the_batch(robot_cases):
    for c in robot_cases[:10]:
        batch = dynamics.inverse_dynamics(c.params, c.q, c.qd, c.qdd)
        single = [dynamics.inverse_dynamics(c.params, q, qd, qdd)
                  for q, qd, qdd in zip(c.q, c.qd, c.qdd)]
        np.testing.assert_allclose(single, batch, rtol=1e-13, atol=1e-12)
        # lists and int arrays are states too
        lists = dynamics.inverse_dynamics(c.params, c.q[0].tolist(), c.qd[0].tolist(),
                                          c.qdd[0].tolist())
        np.testing.assert_allclose(lists, batch[0], rtol=1e-13, atol=1e-12)


def test_batches_longer_than_a_chunk(robot_cases):
    c = robot_cases[1]
    reps = dynamics.CHUNK // len(c.q) + 2
    q, qd, qdd = (np.tile(a, (reps, 1)) for a in (c.q, c.qd, c.qdd))
    F = dynamics.inverse_dynamics(c.params, q, qd, qdd)
    np.testing.assert_array_equal(F, np.tile(F[:len(c.q)], (reps, 1)))
    bad = q.copy()
    bad[dynamics.CHUNK + 3] = 100.0
    with pytest.raises(ValueError, match=f'state {dynamics.CHUNK + 3}'):
        dynamics.inverse_dynamics(c.params, bad, qd, qdd)


def test_gravity_forces_are_the_static_holding_forces():
    p = RobotParams()
    zero = np.zeros(3)
    np.testing.assert_array_equal(dynamics.gravity_forces(p, P1),
                                  dynamics.inverse_dynamics(p, P1, zero, zero))
    # in zero gravity nothing is needed to hold still
    free = RobotParams(gravity=(0.0, 0.0, 0.0))
    np.testing.assert_allclose(dynamics.gravity_forces(free, P1), zero, atol=1e-15)


@pytest.mark.parametrize('q,qd,match', [
    ([np.nan, 0.8, 0.9], [0, 0, 0], r'q\[0\]: must be finite'),
    ([0.7, 0.8, 0.9], [0, np.inf, 0], r'qd\[1\]: must be finite'),
    ([0.7, 0.8], [0, 0], r'q: expected shape \(3,\) or \(N, 3\)'),
    ([[[0.7, 0.8, 0.9]]], [[[0, 0, 0]]], r'q: expected shape'),
    ([0.7, 0.8, 0.9], [[0, 0, 0]], 'shapes differ'),
    (['x', 0.8, 0.9], [0, 0, 0], 'q: expected numbers'),
    ([0.7, 0.8, 0.9], [1e200, 1e200, 1e200], 'non-finite force'),
])
def test_bad_states_are_refused(q, qd, match):
    p = RobotParams()
    with pytest.raises(StateError, match=match):
        dynamics.inverse_dynamics(p, q, qd, np.zeros(np.shape(qd)))


def test_no_numpy_warning_on_refused_batches():
    p = RobotParams()
    q = np.array([P1, [0.7, 0.2, 0.2], [5.0, 5.0, 5.0]])  # folded arm a, out of reach
    with np.errstate(all='raise'):
        for call in (lambda: dynamics.inverse_dynamics(p, q, 0 * q, 0 * q),
                     lambda: kinematics.passive_angles(p, q)):
            with pytest.raises(ValueError, match='state 1'):
                call()
