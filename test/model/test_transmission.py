"""Drives in their own units (model.transmission, doc/drives.md): the motor torque, the
holding torque, the CiA 402 offsets, the clip at the motor's rating, time_optimal within
the peak torque and the simulator driven through the screw, each against a formula written
out here (the lead, the gear ratio and the efficiencies; not the library's constants).

Tolerances: 1e-12 relative where a formula and the library do the same arithmetic in
another order (a few roundings of 1e-16 on sums of terms up to 1e3 N*m); the blend's
tanh at 40 velocity bands differs from 1 by 2e-35 (below any rounding)."""

import math
import os

import numpy as np
import pytest

from isoglide_ros.errors import DriveLimitError, ImplausibleStateError, ParameterError
from isoglide_ros.model.dynamics import drive_forces, gravity_forces
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.model.transmission import (
    cia402_offsets, motor_torques, state_forces_of_torques, state_torques)
from isoglide_ros.planning.feedforward import (
    Feedforward, check_move, model_efforts, model_forces, state_command)
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import plan_quintic
from isoglide_ros.sim.simulator import Drive, track

CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config')
BALLSCREW = RobotParams.from_yaml(os.path.join(CONFIG, 'isoglide_t3_ballscrew.yaml'))
LEAD, RATIO, ETA, ETA_BACK, ROTOR = 0.01, 1.0, 0.9, 0.8, 1.0e-4   # the file's, written out
PEAK, RATED = 3.8, 1.27                                          # N*m
K = 2 * math.pi * RATIO / LEAD                                   # rad/m
ZERO = np.zeros(3)


def reference_torque(force, qd, qdd):
    """The issue's formula, away from qd = 0: T = J k qdd + F lead / (2 pi ratio eta) while
    the motor drives (F qd > 0), F lead eta_b / (2 pi ratio) while the load drives."""
    screw = np.where(force * qd > 0, force * LEAD / (2 * math.pi * RATIO * ETA),
                     force * LEAD * ETA_BACK / (2 * math.pi * RATIO))
    return ROTOR * (2 * math.pi * RATIO / LEAD) * qdd + screw


def blended_torque(force, qd, qdd, band=1e-3):
    """Any speed: e blended across rest as doc/drives.md chooses it, (1 / eta + eta_b) / 2
    at rest, + (1 / eta - eta_b) / 2 sign(F) tanh(qd / band) around it."""
    e = ((1 / ETA + ETA_BACK) / 2
         + (1 / ETA - ETA_BACK) / 2 * np.sign(force) * np.tanh(qd / band))
    return ROTOR * K * qdd + force * e / K


def random_states(rng, n):
    """States around the paper's path, each axis at least 40 velocity bands (0.04 m/s)
    from rest, in either direction."""
    q = np.array(P1) + rng.uniform(-0.05, 0.3, (n, 3)) * np.array([1, 1, -1])
    speed = rng.uniform(0.04, 1.0, (n, 3)) * rng.choice([-1.0, 1.0], (n, 3))
    return q, speed, rng.uniform(-30.0, 30.0, (n, 3))


def test_motor_torque_in_both_power_directions(rng):
    """200 random states: the library's batch, its single-state path and the drive command
    (effort / k, within the ratings) give the formula's torque; both power directions occur
    on every axis."""
    q, qd, qdd = random_states(rng, 200)
    force = drive_forces(BALLSCREW, q, qd, qdd)
    expected = reference_torque(force, qd, qdd)
    np.testing.assert_allclose(motor_torques(BALLSCREW, qd, qdd, force), expected,
                               rtol=1e-12, atol=1e-12)
    drives = BALLSCREW.transmissions
    feedforward = Feedforward.of(BALLSCREW, 'full')
    for i in range(len(q)):
        args = [v.tolist() for v in (qd[i], qdd[i], force[i])]
        np.testing.assert_allclose(state_torques(drives, *args), expected[i], rtol=1e-12,
                                   atol=1e-12)
        if np.all(np.abs(expected[i]) <= PEAK):
            effort, saturated = state_command(feedforward, q[i].tolist(), qd[i].tolist(),
                                              qdd[i].tolist())
            np.testing.assert_allclose(np.array(effort) / K, expected[i], rtol=1e-12,
                                       atol=1e-12)
            assert saturated == ()
    motoring = force * qd > 0
    assert motoring.sum(axis=0).min() > 20 and (~motoring).sum(axis=0).min() > 20
    # and the inverse: the forces that these torques give at these states
    for i in range(20):
        np.testing.assert_allclose(
            state_forces_of_torques(drives, qd[i].tolist(), qdd[i].tolist(),
                                    expected[i].tolist()), force[i], rtol=1e-11)


def test_the_rotor_torque_does_not_pass_through_the_screw(rng):
    """Without gravity and links' masses changing anything: the torque of one acceleration
    minus that of the same state at rest-acceleration is J k qdd plus the screw's share of
    the inertial force only (the rotor's term has no 1/eta)."""
    q, qd, _ = random_states(rng, 1)
    qdd = np.array([[5.0, 0.0, 0.0]])
    f1 = drive_forces(BALLSCREW, q, qd, qdd)
    lossless = with_arms(BALLSCREW, transmission={'efficiency': 1.0, 'back_efficiency': 1.0})
    torque = motor_torques(lossless, qd, qdd, f1)
    np.testing.assert_allclose(torque, ROTOR * K * qdd + f1 / K, rtol=1e-12)


def test_holding_torque_at_rest(rng):
    """At rest the motor holds the load with F (1 / eta + eta_b) / 2 / k: the middle of the
    band of torques that hold it (F eta_b / k back-drives it, F / (k eta) drives it)."""
    q = np.array(P1) + rng.uniform(-0.05, 0.3, (50, 3)) * np.array([1, 1, -1])
    force = gravity_forces(BALLSCREW, q)
    holding = force * LEAD / (2 * math.pi * RATIO) * (1 / ETA + ETA_BACK) / 2
    torque = motor_torques(BALLSCREW, np.zeros_like(q), np.zeros_like(q), force)
    np.testing.assert_allclose(torque, holding, rtol=1e-12)
    low, high = np.sort([force * LEAD * ETA_BACK / (2 * math.pi),
                         force * LEAD / (2 * math.pi * ETA)], axis=0)
    assert np.all((low < torque) & (torque < high))
    for terms in ('gravity_only', 'full'):    # the command at rest is the holding torque
        effort, _ = state_command(Feedforward.of(BALLSCREW, terms), q[0].tolist(),
                                  [0.0] * 3, [0.0] * 3)
        np.testing.assert_allclose(np.array(effort) / K, holding[0], rtol=1e-12)


def test_the_blend_is_smooth_across_rest():
    """Through qd = 0 the torque of a constant force moves from F eta_b / k to F / (k eta)
    without a step: continuous, increasing with qd, 76 % of the way at one band."""
    band = BALLSCREW.arm_a.friction.velocity_band
    qd = np.linspace(-5 * band, 5 * band, 1001)[:, None] * np.ones(3)
    force = np.full_like(qd, 100.0)
    torque = motor_torques(BALLSCREW, qd, np.zeros_like(qd), force)[:, 0]
    assert np.all(np.diff(torque) > 0)
    assert np.max(np.abs(np.diff(torque))) < 100.0 / K * 0.01   # no step
    low, high = 100.0 * ETA_BACK / K, 100.0 / (K * ETA)
    mid = 0.5 * (low + high)
    one_band = motor_torques(BALLSCREW, np.full(3, band), ZERO, np.full(3, 100.0))[0]
    assert one_band == pytest.approx(mid + math.tanh(1.0) * (high - mid), rel=1e-12)


def test_cia402_offsets_and_their_clamp():
    """0x60B2 = round(1000 T / rated), clamped at the peak's per mille and at INTEGER16;
    0x60B1 = the speed in the unit, clamped at INTEGER32; halves round away from zero."""
    assert cia402_offsets(0.635, 0.0, RATED, PEAK) == (500, 0)
    assert cia402_offsets(-0.635, 0.0, RATED, PEAK) == (-500, 0)
    assert cia402_offsets(0.0025, 0.0, 1.0, 2.0) == (3, 0)         # 2.5 per mille
    assert cia402_offsets(-0.0025, 0.0, 1.0, 2.0) == (-3, 0)
    top = math.floor(1000 * PEAK / RATED)                            # 2992
    assert cia402_offsets(5.0, 0.0, RATED, PEAK)[0] == top
    assert cia402_offsets(-50.0, 0.0, RATED, PEAK)[0] == -top
    assert cia402_offsets(1e9, 0.0, 0.001, 100.0)[0] == 32767       # INTEGER16
    assert cia402_offsets(-1e9, 0.0, 0.001, 100.0)[0] == -32767     # (symmetric at the peak)
    omega = 100 * math.pi                                            # rad/s: 3000 rpm
    assert cia402_offsets(0.0, omega, RATED, PEAK, 'rpm') == (0, 3000)
    assert cia402_offsets(0.0, -omega, RATED, PEAK, 'rad/s') == (0, -314)
    assert cia402_offsets(0.0, omega, RATED, PEAK, 'increments/s', 2 ** 20) == (
        0, 50 * 2 ** 20)                                             # 50 rev/s
    assert cia402_offsets(0.0, 1e12, RATED, PEAK, 'increments/s', 2 ** 23)[1] == 2 ** 31 - 1
    assert cia402_offsets(0.0, -1e12, RATED, PEAK, 'rpm')[1] == -2 ** 31
    with pytest.raises(ParameterError, match='increments/s needs encoder_resolution'):
        cia402_offsets(0.0, 1.0, RATED, PEAK, 'increments/s')
    with pytest.raises(ParameterError, match='velocity_unit must be one of'):
        cia402_offsets(0.0, 1.0, RATED, PEAK, 'deg/s')


def test_the_clip_at_the_motor_rating():
    """A state whose torque is 1.5 peak gets k peak (the motor's peak, as a joint effort),
    flagged; 2.5 peak is refused as implausible; the slider force is not what binds."""
    feedforward = Feedforward.of(BALLSCREW, 'full')
    q, qd = list(P1), [0.5, 0.0, 0.0]

    def torque_at(a):
        qdd = np.array([a, 0.0, 0.0])
        return reference_torque(drive_forces(BALLSCREW, np.array(q), np.array(qd), qdd),
                                np.array(qd), qdd)[0]

    for factor in (1.5, -1.5):
        a = _solve(lambda a: torque_at(a) - factor * PEAK)
        effort, saturated = state_command(feedforward, q, qd, [a, 0.0, 0.0])
        assert saturated == (0,)
        assert effort[0] == pytest.approx(math.copysign(K * PEAK, factor), rel=1e-15)
        assert abs(drive_forces(BALLSCREW, np.array(q), np.array(qd),
                                np.array([a, 0, 0]))[0]) < BALLSCREW.force_limits[0]
    with pytest.raises(ImplausibleStateError, match=r'axis a needs .* N\*m, beyond the '
                       r'motor\'s peak_torque 3.8 N\*m, more than 2 times it'):
        state_command(feedforward, q, qd, [_solve(lambda a: torque_at(a) - 2.5 * PEAK),
                                           0.0, 0.0])


def _solve(f, low=-500.0, high=500.0):
    """The root of an increasing f on [low, high], by bisection to 1e-12."""
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if f(middle) < 0 else (low, middle)
    return 0.5 * (low + high)


@pytest.mark.parametrize('friction', [{}, {'coulomb': 20.0, 'viscous': 30.0}])
def test_time_optimal_within_peak_torque_at_every_sample(friction):
    """P1 -> P2 on the ball-screw robot: the formula's torque at 20001 instants and inside
    every segment never exceeds the peak (no tolerance: the limit holds by construction;
    the planner keeps 1e-7 of it for rounding), and the move is torque-bound (some axis
    within 1e-3 of its peak)."""
    robot = with_arms(BALLSCREW, friction=friction) if friction else BALLSCREW
    move = plan_time_optimal(robot, np.array(P1), ZERO, ZERO, np.array(P2))
    inner = np.concatenate([0.5 * (move.times[1:] + move.times[:-1]),
                            move.times[:-1] + 1e-9, move.times[1:] - 1e-9])
    q, qd, qdd = (np.vstack(v) for v in zip(move.at(np.linspace(0, move.duration, 20001)),
                                            move.at(inner)))
    moving = np.abs(qd) > 40 * robot.arm_a.friction.velocity_band
    force = drive_forces(robot, q, qd, qdd)
    torque = reference_torque(force, qd, qdd)
    assert np.all(np.abs(torque[moving]) <= PEAK)
    assert np.all(np.abs(blended_torque(force, qd, qdd)) <= PEAK)    # near rest too
    assert np.max(np.abs(torque)) > 0.999 * PEAK
    assert np.all(np.abs(qd) <= robot.velocity_limits[0] * (1 + 1e-9))
    check_move(robot, move)     # the move checks agree


def test_a_move_beyond_the_peak_is_refused_where_the_torque_is():
    """A 20 mm step as a 0.05 s quintic (46 m/s^2, 0.75 m/s) needs more than the peak:
    check_move names the torque (the force and the speed are within their limits)."""
    goal = np.array(P1) + np.array([0.02, 0.02, -0.02])
    with pytest.raises(DriveLimitError, match=r'torque limit at t=.* needs .* N\*m, beyond '
                       r'the motor\'s peak_torque 3.8 N\*m') as caught:
        check_move(BALLSCREW, plan_quintic(np.array(P1), ZERO, ZERO, goal, 0.05))
    assert caught.value.kind == 'torque'


def test_direct_drives_are_todays_forces(rng):
    """Without a transmission (the default robot) the efforts are the forces."""
    q, qd, qdd = random_states(rng, 20)
    params = RobotParams()
    assert params.transmissions is None
    np.testing.assert_array_equal(model_efforts(params, 'full', q, qd, qdd),
                                  model_forces(params, 'full', q, qd, qdd))
    np.testing.assert_array_equal(motor_torques(params, qd, qdd, q), q)


def test_the_simulator_drives_through_the_screw():
    """The exact joint efforts k T of the file, no PD: the simulated ball-screw robot
    follows the move to RK4's error (below 1e-9 m on this 1 s move at 2 kHz), and reports
    k T of the formula as its efforts (SimpleTransmission's joint effort)."""
    move = plan_quintic(np.array(P1), ZERO, ZERO, np.array(P2), 1.0)
    t, q, qd, effort = track(BALLSCREW, BALLSCREW, move, Drive(kp=(0.0,) * 3, kd=(0.0,) * 3),
                             rate=1000.0, substeps=2)
    q_plan, qd_plan, qdd_plan = move.at(t)
    assert np.max(np.abs(q - q_plan)) < 1e-9
    force = drive_forces(BALLSCREW, q_plan, qd_plan, qdd_plan)
    moving = np.all(np.abs(qd_plan) > 40e-3, axis=1)
    np.testing.assert_allclose(effort[moving] / K,
                               reference_torque(force, qd_plan, qdd_plan)[moving],
                               rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize('section, values, match', [
    ('transmission', {'lead': 0.01}, r'arm_a.drive.peak_torque: a transmission needs'),
    ('drive', {'peak_torque': 3.0}, r'arm_a.drive.peak_torque: a motor rating needs a '
     r'transmission'),
    ('transmission', {'rotor_inertia': 1e-4}, r'arm_a.transmission.rotor_inertia: no '
     r'effect without a lead'),
])
def test_half_a_drive_is_refused(section, values, match):
    with pytest.raises(ParameterError, match=match):
        with_arms(RobotParams(), **{section: values})


def test_ratings_are_checked_against_each_other():
    with pytest.raises(ParameterError, match=r'arm_a.drive.velocity_limit: must be <= '
                       r'max_speed / k = 628.319 / 628.319 = 1 m/s'):
        with_arms(BALLSCREW, drive={'velocity_limit': 1.5})
    with pytest.raises(ParameterError, match=r'rated_torque: must be <= peak_torque'):
        with_arms(BALLSCREW, drive={'rated_torque': 4.0})
    with pytest.raises(ParameterError, match=r'arm_b, arm_c.transmission.lead: a '
                       r'transmission on every axis or on none'):
        with_arms(RobotParams(), transmission=[{'lead': 0.01}, {}, {}],
                  drive=[{'peak_torque': 3.0, 'rated_torque': 1.0, 'max_speed': 600.0,
                          'velocity_limit': 0.5}, {}, {}])


def test_planned_trajectories_carry_joint_side_efforts():
    """move_trajectory (planned_trajectory, trajectory_out) on the ball-screw robot: each
    point's effort is k T of the formula at its state, as joint_feedforward's; a trajectory
    beyond the peak torque is refused as check_move refuses it."""
    from isoglide_ros.planning.jtc import move_trajectory
    move = plan_quintic(np.array(P1), ZERO, ZERO, np.array(P2), 1.0)
    points = move_trajectory(BALLSCREW, move, effort_tolerance=None, max_spacing=0.05)
    q, qd, qdd = move.at(points.times)
    force = drive_forces(BALLSCREW, q, qd, qdd)
    moving = np.all(np.abs(qd) > 40e-3, axis=1)
    assert moving.sum() > 5
    np.testing.assert_allclose(points.efforts[moving] / K,
                               reference_torque(force, qd, qdd)[moving], rtol=1e-12)
    fast = plan_quintic(np.array(P1), ZERO, ZERO, np.array(P1) + [0.02, 0.02, -0.02], 0.05)
    with pytest.raises(DriveLimitError, match=r'peak_torque'):
        move_trajectory(BALLSCREW, fast, effort_tolerance=None)
