"""The drive command of a state (isoglide_ros.feedforward): ratings, saturation, the
plausibility bound, and the batch checks of a move (numpy and pytest only)."""

import dataclasses

import numpy as np
import pytest

from isoglide_ros.dynamics import drive_forces, forward_dynamics, gravity_forces, inverse_dynamics
from isoglide_ros.errors import DriveLimitError, ImplausibleStateError, ParameterError
from isoglide_ros.errors import OutOfReachError
from isoglide_ros.feedforward import (
    Feedforward, acceleration_bound, check_drive_limits, check_move, state_command)
from isoglide_ros.paper import P1, P2
from isoglide_ros.params import DriveParams, FrictionParams, RobotParams
from isoglide_ros.trajectory import plan_quintic

ZERO = [0.0, 0.0, 0.0]


def robot(force_limit=(600.0,) * 3, velocity_limit=(2.0,) * 3, coulomb=(0.0,) * 3):
    arms = {}
    for name, arm, f, v, c in zip(('arm_a', 'arm_b', 'arm_c'), RobotParams().arms,
                                  force_limit, velocity_limit, coulomb):
        arms[name] = dataclasses.replace(arm, drive=DriveParams(f, v),
                                         friction=FrictionParams(coulomb=c))
    return dataclasses.replace(RobotParams(), **arms)


def test_the_bound_holds_what_the_drives_and_gravity_can_do(make_robot, make_states,
                                                            to_params, rng):
    """At rest, the accelerations that forces within the limits produce (direct dynamics)
    stay within half the bound (the other half is the velocity terms' margin), on random
    robots and states, forces at the corners of the limit box."""
    for _ in range(10):
        ref = make_robot(rng)
        params = to_params(ref)
        q = make_states(rng, ref, 50)
        corners = rng.choice([-1.0, 1.0], (50, 3)) * np.array(params.force_limits)
        qdd = forward_dynamics(params, q, np.zeros_like(q), corners)
        assert np.abs(qdd).max() <= acceleration_bound(params) / 2


def test_the_default_bound():
    assert acceleration_bound(RobotParams()) == pytest.approx(139.93, abs=0.01)


def test_a_state_within_the_limits_gets_the_drive_forces():
    params = robot(coulomb=(5.0, 5.0, 5.0))
    q, qd, qdd = [0.8, 0.9, 0.8], [0.1, -0.1, 0.05], [0.5, 0.2, -1.0]
    for terms, expected in (('full', drive_forces(params, *map(np.array, (q, qd, qdd)))),
                            ('rigid_body', inverse_dynamics(params, *map(np.array, (q, qd, qdd)))),
                            ('gravity_only', gravity_forces(params, np.array(q)))):
        forces, saturated = state_command(Feedforward.of(params, terms), q, qd, qdd)
        np.testing.assert_allclose(forces, expected, rtol=1e-13)
        assert saturated == ()


def test_a_force_beyond_the_limit_is_clipped_to_it_and_named():
    params = robot(force_limit=(600.0, 600.0, 200.0))     # F_Ac ~ 250 N at rest
    forces, saturated = state_command(Feedforward.of(params, 'full'), list(P1), ZERO, ZERO)
    assert saturated == (2,)
    assert forces[2] == 200.0
    np.testing.assert_allclose(forces[:2], gravity_forces(params, np.array(P1))[:2])
    forces, saturated = state_command(Feedforward.of(params, 'full'), list(P1), ZERO,
                                      [0.0, 0.0, -100.0])   # falling faster than g: below -200
    assert forces[2] == -200.0 and saturated == (2,)


def test_a_velocity_beyond_the_rating_is_refused():
    params = robot(velocity_limit=(2.0, 0.5, 2.0))
    with pytest.raises(DriveLimitError, match='axis b: velocity -0.6 m/s') as error:
        state_command(Feedforward.of(params, 'full'), list(P1), [0.0, -0.6, 0.0], ZERO)
    assert (error.value.kind, error.value.axis, error.value.limit) == ('velocity', 1, 0.5)


def test_an_acceleration_beyond_the_bound_is_implausible():
    feedforward = Feedforward.of(RobotParams(), 'full')
    with pytest.raises(ImplausibleStateError, match='axis c: acceleration 1000'):
        state_command(feedforward, list(P1), ZERO, [0.0, 0.0, 1000.0])
    with pytest.raises(ImplausibleStateError):
        state_command(Feedforward.of(RobotParams(), 'full', max_acceleration=5.0), list(P1),
                      ZERO, [6.0, 0.0, 0.0])


def test_unknown_terms_are_refused():
    with pytest.raises(ParameterError, match='model_terms'):
        Feedforward.of(RobotParams(), 'everything')


def test_workspace_errors_pass_through():
    with pytest.raises(OutOfReachError, match='arm a'):
        state_command(Feedforward.of(RobotParams(), 'full'), [1.5, 1.5, 1.5], ZERO, ZERO)


def test_check_drive_limits_names_the_first_failing_sample():
    qd = np.zeros((5, 3))
    forces = np.full((5, 3), 100.0)
    forces[3, 1] = 700.0
    qd[4, 0] = 3.0
    with pytest.raises(DriveLimitError, match='force limit at t=0.3000 s') as error:
        check_drive_limits(RobotParams(), qd, forces, times=np.arange(5) * 0.1)
    assert (error.value.index, error.value.axis, error.value.value) == (3, 1, 700.0)
    qd[2, 2] = -2.5
    with pytest.raises(DriveLimitError, match='velocity limit at sample 2: axis c') as error:
        check_drive_limits(RobotParams(), qd, forces)
    check_drive_limits(RobotParams(), np.zeros((5, 3)), np.full((5, 3), 600.0))  # at the limit


def test_check_move_refuses_a_move_too_fast_for_the_drives():
    """The paper's path in 0.5 s needs about 1.4 m/s^2 of peak acceleration: fine for the
    default drives; with F_c limited to 260 N it is refused at its first failing time."""
    move = plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2), duration=0.5)
    times, forces = check_move(RobotParams(), move)
    assert np.abs(forces).max() < 600.0 and times[-1] == 0.5
    weak = robot(force_limit=(600.0, 600.0, 260.0))
    with pytest.raises(DriveLimitError, match='path of 0.5000 s: force limit at t=') as error:
        check_move(weak, move)
    failing = error.value
    assert failing.axis == 2 and failing.value > 260.0 and 0 < failing.time < 0.5
    # the forces before the first failing time are within the limit, the one at it is not
    before = times[times < failing.time]
    q, qd, qdd = move.at(before)
    assert np.abs(drive_forces(weak, q, qd, qdd)[:, 2]).max() <= 260.0
