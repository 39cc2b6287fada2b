"""The drive command of a state (isoglide_ros.planning.feedforward): ratings, saturation, the
plausibility bound, and the batch checks of a move (numpy and pytest only)."""


import numpy as np
import pytest

from isoglide_ros.model.dynamics import (
    drive_forces, forward_dynamics, gravity_forces, inverse_dynamics)
from isoglide_ros.errors import DriveLimitError, ImplausibleStateError, ParameterError
from isoglide_ros.errors import OutOfReachError
from isoglide_ros.planning.feedforward import (
    Feedforward, check_drive_limits, check_move, state_command)
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.planning.trajectory import plan_quintic

ZERO = [0.0, 0.0, 0.0]


def robot(force_limit=(600.0,) * 3, velocity_limit=(2.0,) * 3, coulomb=(0.0,) * 3):
    return with_arms(RobotParams(), drive=[{'force_limit': f, 'velocity_limit': v}
                                           for f, v in zip(force_limit, velocity_limit)],
                     friction=[{'coulomb': c} for c in coulomb])


def test_plausible_motions_at_speed_near_the_margin_are_not_refused(make_robot, make_states,
                                                                    to_params, rng):
    """Forces within the ratings at random states moving at up to the drives' top speed
    (near the singularity margin included) give accelerations, by the direct dynamics, that
    are never refused: whatever qdd such a motion has, it gets a force. (A bound on qdd
    alone, 2x the at-rest bound, refused 1-4 % of these states: the velocity terms.)"""
    refused = total = 0
    for _ in range(10):
        ref = make_robot(rng)
        params = to_params(ref)
        q = make_states(rng, ref, 40, clearance=0.0)
        qd = rng.uniform(-1.0, 1.0, q.shape) * np.array(params.velocity_limits)
        force = rng.uniform(-1.0, 1.0, q.shape) * np.array(params.force_limits)
        qdd = forward_dynamics(params, q, qd, force)
        feedforward = Feedforward.of(params, 'rigid_body')
        for i in range(len(q)):
            total += 1
            try:
                got, saturated = state_command(feedforward, q[i].tolist(), qd[i].tolist(),
                                               qdd[i].tolist())
            except ImplausibleStateError:
                refused += 1
                continue
            np.testing.assert_allclose(got, force[i], rtol=1e-7, atol=1e-6)
            assert saturated == ()
    assert total == 400 and refused == 0


def test_a_glitch_reads_as_a_force_no_drive_has():
    """Two setpoints 1 us apart whose velocities differ by 1 mm/s read as qdd = 1000 m/s^2:
    the model says that needs more than twice 600 N: implausible, no force."""
    feedforward = Feedforward.of(RobotParams(), 'full')
    with pytest.raises(ImplausibleStateError, match=r'axis [abc]: the state needs .* more '
                       r'than 2 times the drive\'s force_limit 600 N'):
        state_command(feedforward, list(P1), ZERO, [1000.0, 0.0, 0.0])
    assert feedforward.implausible_forces == (1200.0, 1200.0, 1200.0)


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
                                      [0.0, 0.0, -25.0])   # falling faster than g: -330 N
    assert forces[2] == -200.0 and saturated == (2,)


def test_a_velocity_beyond_the_rating_is_refused():
    params = robot(velocity_limit=(2.0, 0.5, 2.0))
    with pytest.raises(DriveLimitError, match='axis b: velocity -0.6 m/s') as error:
        state_command(Feedforward.of(params, 'full'), list(P1), [0.0, -0.6, 0.0], ZERO)
    assert (error.value.kind, error.value.axis, error.value.limit) == ('velocity', 1, 0.5)


def test_a_force_between_one_and_two_ratings_is_clipped_beyond_them_refused():
    params = robot(force_limit=(600.0, 600.0, 200.0))     # F_Ac ~ 250 N at rest: 1.24x
    forces, saturated = state_command(Feedforward.of(params, 'full'), list(P1), ZERO, ZERO)
    assert saturated == (2,) and forces[2] == 200.0
    with pytest.raises(ImplausibleStateError, match='axis c'):    # 2.5x
        state_command(Feedforward.of(robot(force_limit=(600.0, 600.0, 100.0)), 'full'),
                      list(P1), ZERO, ZERO)


def test_the_line_between_clipped_and_refused_is_twice_the_rating():
    """The holding force at P1 from the independent reference (whole-chain virtual power):
    a rating just above half of it clips to the rating, just below half refuses."""
    import reference as ref_model
    holding = ref_model.inverse_dynamics(ref_model.default_robot(), np.array(P1),
                                         np.zeros(3), np.zeros(3))[2]      # F_Ac ~ 250 N
    limit = holding / 1.99
    forces, saturated = state_command(
        Feedforward.of(robot(force_limit=(600.0, 600.0, limit)), 'full'), list(P1), ZERO, ZERO)
    assert saturated == (2,) and forces[2] == limit
    with pytest.raises(ImplausibleStateError, match='axis c') as error:
        state_command(Feedforward.of(robot(force_limit=(600.0, 600.0, holding / 2.01)),
                                     'full'), list(P1), ZERO, ZERO)
    assert 'holding the robot still here alone needs 24' in str(error.value)   # the cause


def test_friction_alone_can_take_a_force_over_the_rating():
    """At P1 moving up at 0.1 m/s on c with 80 N of Coulomb friction (tanh ~ 1 beyond the
    1 mm/s band), the drive needs the holding force + 80 N: a 300 N rating clips it; with
    model_terms rigid_body (no friction) the same state is within it."""
    import reference as ref_model
    qd = [0.0, 0.0, 0.1]
    rigid = ref_model.inverse_dynamics(ref_model.default_robot(), np.array(P1),
                                       np.array(qd), np.zeros(3))[2]
    assert 240.0 < rigid < 260.0 and rigid + 80.0 > 300.0
    params = robot(force_limit=(600.0, 600.0, 300.0), coulomb=(0.0, 0.0, 80.0))
    forces, saturated = state_command(Feedforward.of(params, 'full'), list(P1), qd, ZERO)
    assert saturated == (2,) and forces[2] == 300.0
    forces, saturated = state_command(Feedforward.of(params, 'rigid_body'), list(P1), qd, ZERO)
    assert saturated == () and forces[2] == pytest.approx(rigid, rel=1e-9)


def test_a_users_acceleration_cap_applies_before_the_model():
    capped = Feedforward.of(RobotParams(), 'full', max_acceleration=5.0)
    with pytest.raises(ImplausibleStateError, match='axis a: acceleration 6 m/s.2 beyond '
                       'max_acceleration 5'):
        state_command(capped, [1.5, 1.5, 1.5], ZERO, [6.0, 0.0, 0.0])   # out of reach too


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


def test_the_shortest_quintic_within_the_drives_touches_a_limit():
    """P1 -> P2 with 300 N drives: the issue's 0.908 s; 1 % faster breaks a limit."""
    from isoglide_ros.planning.feedforward import shortest_quintic
    params = robot(force_limit=(300.0,) * 3)
    move = shortest_quintic(params, np.array(P1), np.array(P2))
    assert move.duration == pytest.approx(0.908, abs=0.001)
    check_move(params, move)
    faster = plan_quintic(np.array(P1), np.zeros(3), np.zeros(3), np.array(P2),
                          0.99 * move.duration)
    with pytest.raises(DriveLimitError):
        check_move(params, faster)
