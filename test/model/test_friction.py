"""Friction in the model: friction_forces and drive_forces (numpy and pytest; the references:
the independent model of test/model/reference.py and friction written out)."""

import dataclasses
import math

import numpy as np
import pytest

import reference as ref_model

from isoglide_ros.model.dynamics import drive_forces, friction_forces, inverse_dynamics
from isoglide_ros.errors import StateError
from isoglide_ros.model.paper import DURATION, paper_move
from isoglide_ros.model.params import FrictionParams, RobotParams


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


def test_drive_forces_are_the_rigid_body_plus_the_written_out_friction():
    """Against references independent of the library: drive_forces minus the reference
    model's rigid-body forces (body placements, whole-chain virtual power) is, per axis,
    the friction written out here at these numbers (axis a inside its 1 mm/s band, b beyond
    its 2 mm/s one, c viscous only)."""
    q = np.array([0.7, 0.8, 0.9])
    qd = np.array([0.0005, -0.003, 0.2])
    qdd = np.array([0.3, -0.2, 0.1])
    # 4.6462, -4.5257 and 16 N
    friction = [10.0 * math.tanh(0.5) + 50.0 * 0.0005, 5.0 * math.tanh(-1.5), 80.0 * 0.2]
    rigid = ref_model.inverse_dynamics(ref_model.from_params(ROBOT), q, qd, qdd)
    np.testing.assert_allclose(drive_forces(ROBOT, q, qd, qdd) - rigid, friction,
                               rtol=0, atol=1e-11)


def test_drive_power_is_the_energy_rate_plus_the_friction_dissipation():
    """Along the paper's move, with friction: the drives' power F . qd equals the rate of
    the robot's energy (the reference: kinetic and potential energy of every body, written
    as a series in t) plus the power friction dissipates, sum of (coulomb tanh(qd / band)
    + viscous qd) qd over the axes."""
    q, qd, qdd = paper_move(np.linspace(0, DURATION, 41))
    power = np.sum(drive_forces(ROBOT, q, qd, qdd) * qd, axis=1)
    coulomb, viscous, band = (np.array([10.0, 5.0, 0.0]), np.array([50.0, 0.0, 80.0]),
                              np.array([1e-3, 2e-3, 1e-3]))
    dissipated = np.sum((coulomb * np.tanh(qd / band) + viscous * qd) * qd, axis=1)
    rate = ref_model.energy_rate(ref_model.from_params(ROBOT), q, qd, qdd)
    assert np.max(dissipated) > 0.1                     # friction is not negligible here
    np.testing.assert_allclose(power, rate + dissipated, rtol=0, atol=1e-12)
    # without friction they are the rigid-body forces
    np.testing.assert_array_equal(drive_forces(RobotParams(), q, qd, qdd),
                                  inverse_dynamics(RobotParams(), q, qd, qdd))


def test_bad_velocities_are_refused():
    with pytest.raises(StateError, match='qd'):
        friction_forces(ROBOT, [0.0, np.nan, 0.0])
    with pytest.raises(StateError, match='qd'):
        friction_forces(ROBOT, [0.0, 0.0])
