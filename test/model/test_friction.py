"""Friction in the model: friction_forces and drive_forces (numpy and pytest only)."""

import dataclasses

import numpy as np
import pytest

from isoglide_ros.dynamics import drive_forces, friction_forces, inverse_dynamics
from isoglide_ros.errors import StateError
from isoglide_ros.paper import DURATION, paper_move
from isoglide_ros.params import FrictionParams, RobotParams


def robot_with_friction(coulomb, viscous, band):
    arms = {name: dataclasses.replace(arm, friction=FrictionParams(c, v, b))
            for name, arm, c, v, b in zip(('arm_a', 'arm_b', 'arm_c'), RobotParams().arms,
                                          coulomb, viscous, band)}
    return dataclasses.replace(RobotParams(), **arms)


ROBOT = robot_with_friction((10.0, 5.0, 0.0), (50.0, 0.0, 80.0), (1e-3, 2e-3, 1e-3))


def test_friction_is_zero_by_default_and_at_rest():
    assert np.array_equal(friction_forces(RobotParams(), np.array([0.3, -0.2, 0.1])), [0, 0, 0])
    assert np.array_equal(friction_forces(ROBOT, np.zeros(3)), [0, 0, 0])


def test_friction_opposes_the_motion_and_saturates_to_coulomb_plus_viscous():
    """Far beyond the band the Coulomb term is the full coulomb (tanh -> 1); the drive pays
    it in the direction of motion, so the friction on the slider opposes the motion."""
    qd = np.array([0.2, -0.2, 0.2])
    np.testing.assert_allclose(friction_forces(ROBOT, qd), [10 + 50 * 0.2, -5.0, 80 * 0.2],
                               rtol=1e-12)
    np.testing.assert_allclose(friction_forces(ROBOT, -qd), -friction_forces(ROBOT, qd))
    # within the band: smooth, tanh(1) of coulomb at qd = velocity_band
    band = np.array([1e-3, 2e-3, 1e-3])
    np.testing.assert_allclose(friction_forces(ROBOT, band)[:2],
                               [10 * np.tanh(1) + 50e-3, 5 * np.tanh(1)], rtol=1e-12)


def test_the_issue_example_needs_20_newtons():
    """10 N Coulomb and 50 N*s/m viscous at 0.2 m/s: 20 N (issue 9)."""
    assert friction_forces(ROBOT, np.array([0.2, 0.0, 0.0]))[0] == pytest.approx(20.0, rel=1e-9)


def test_batch_equals_single_states(rng):
    qd = rng.uniform(-0.01, 0.01, (50, 3))
    batch = friction_forces(ROBOT, qd)
    assert batch.shape == (50, 3)
    for i in range(50):
        np.testing.assert_allclose(friction_forces(ROBOT, qd[i]), batch[i], rtol=1e-14)


def test_drive_forces_add_friction_to_the_rigid_body():
    q, qd, qdd = paper_move(np.linspace(0, DURATION, 41))
    np.testing.assert_allclose(drive_forces(ROBOT, q, qd, qdd),
                               inverse_dynamics(ROBOT, q, qd, qdd) + friction_forces(ROBOT, qd),
                               rtol=1e-13)
    np.testing.assert_allclose(drive_forces(ROBOT, q[20], qd[20], qdd[20]),
                               inverse_dynamics(ROBOT, q[20], qd[20], qdd[20])
                               + friction_forces(ROBOT, qd[20]), rtol=1e-13)
    # without friction they are the rigid-body forces
    np.testing.assert_array_equal(drive_forces(RobotParams(), q, qd, qdd),
                                  inverse_dynamics(RobotParams(), q, qd, qdd))


def test_bad_velocities_are_refused():
    with pytest.raises(StateError, match='qd'):
        friction_forces(ROBOT, [0.0, np.nan, 0.0])
    with pytest.raises(StateError, match='qd'):
        friction_forces(ROBOT, [0.0, 0.0])
