"""isoglide_ros.planning.jtc against a stand-in of JTC's interpolation (jtc_stand_in.py,
written from ros2_controllers' documented behaviour): the spline JTC runs, the efforts it
interpolates between the points of an annotated trajectory, and the refusals."""

import dataclasses

import numpy as np
import pytest

from jtc_stand_in import JtcStandIn
from isoglide_ros.errors import (
    DriveLimitError, MessageError, OutOfReachError, StateError, TrajectoryError, WorkspaceError)
from isoglide_ros.planning.feedforward import check_move, model_forces
from isoglide_ros.planning.jtc import (
    JointTrajectorySpline, annotate_trajectory, check_trajectory, joint_permutation,
    move_trajectory)
from isoglide_ros.model.paper import DURATION, P1, P2, paper_move
from isoglide_ros.model.params import DriveParams, FrictionParams, RobotParams
from isoglide_ros.planning.trajectory import check_path, plan_quintic, plan_ruckig

PARAMS = RobotParams()
FIELDS = {'quintic': 3, 'cubic': 2, 'linear': 1}


def friction_robot(coulomb=5.0, viscous=20.0):
    arms = {name: dataclasses.replace(arm, friction=FrictionParams(coulomb, viscous, 0.01))
            for name, arm in zip(('arm_a', 'arm_b', 'arm_c'), PARAMS.arms)}
    return dataclasses.replace(PARAMS, **arms)


def paper_points(n, kind='quintic'):
    """The paper's move as n points with the fields of `kind`."""
    t = np.linspace(0.0, DURATION, n)
    return (t,) + paper_move(t)[:FIELDS[kind]]


def ruckig_points(rate=10.0):
    move = plan_ruckig(P1, np.zeros(3), np.zeros(3), P2, [0.2] * 3, [0.5] * 3, [5.0] * 3)
    t = np.append(np.arange(0.0, move.duration, 1.0 / rate), move.duration)
    return (t,) + move.at(t)


def dense(t_end, count=4001, seed=7):
    """Random times in [0, t_end] (not aligned with any sample grid), ends included."""
    rng = np.random.default_rng(seed)
    return np.sort(np.concatenate([[0.0, t_end], rng.uniform(0.0, t_end, count)]))


def stand_in_of(points):
    """The stand-in through the points of an AnnotatedTrajectory, efforts included."""
    return JtcStandIn(points.times, points.positions, points.velocities, points.accelerations,
                      points.efforts)


# --- the spline is JTC's -------------------------------------------------------------------

@pytest.mark.parametrize('kind', ['quintic', 'cubic', 'linear'])
def test_the_spline_is_the_stand_in(kind):
    t, *fields = paper_points(7, kind)
    spline = JointTrajectorySpline(t, *fields)
    assert spline.kind == kind
    reference = JtcStandIn(t, *fields)
    times = dense(DURATION + 1.0, 3000)
    ours = spline.at(times)
    theirs = reference.sample_many(times)[:3]
    for got, want, scale in zip(ours, theirs, (1e-12, 1e-11, 1e-10)):
        np.testing.assert_allclose(got, want, rtol=0, atol=scale)


def test_a_quintic_through_the_paper_move_is_the_move():
    t, q, qd, qdd = paper_points(2)
    times = dense(DURATION)
    for got, want in zip(JointTrajectorySpline(t, q, qd, qdd).at(times), paper_move(times)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_the_join_from_a_start_state_is_jtcs():
    t, q, qd, qdd = paper_points(5)
    t = t + 0.5                                  # the first point 0.5 s after reception
    start = (np.array(P1) - 0.01, np.array([0.01, 0.0, -0.02]), np.array([0.1, 0.0, 0.0]))
    spline = JointTrajectorySpline(t, q, qd, qdd, start=start)
    assert spline.joined and spline.start_jump == 0.0
    reference = JtcStandIn(t, q, qd, qdd, start=start)
    times = dense(t[-1])
    for got, want in zip(spline.at(times), reference.sample_many(times)[:3]):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)
    for got, want in zip(spline.start, start):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_a_first_point_at_zero_is_not_joined_but_jumped_to():
    t, q, qd, qdd = paper_points(3)
    start = (np.array(P1) + [0.002, 0.0, -0.001], np.zeros(3), np.zeros(3))
    spline = JointTrajectorySpline(t, q, qd, qdd, start=start)
    assert not spline.joined
    assert spline.start_jump == pytest.approx(0.002, abs=1e-15)
    np.testing.assert_array_equal(spline.at(0.0)[0], q[0])


def test_scalar_and_array_sampling_agree_and_hold_after_the_end():
    t, q, qd = paper_points(6, 'cubic')
    spline = JointTrajectorySpline(t, q, qd)
    for time in (-1.0, 0.0, 1.234, 4.0, 9.999, 10.0, 12.0):
        for scalar, array in zip(spline.at(time), spline.at(np.array([time]))):
            np.testing.assert_allclose(scalar, array[0], rtol=0, atol=1e-15)
    q_end, qd_end, qdd_end = spline.at(11.0)
    np.testing.assert_array_equal(q_end, q[-1])
    np.testing.assert_array_equal(qd_end, qd[-1])
    np.testing.assert_array_equal(qdd_end, 0.0)      # a cubic point has no acceleration


def test_speed_bound_is_an_upper_bound_and_plugs_into_check_path_and_check_move():
    for points in (paper_points(2), paper_points(11, 'cubic'), ruckig_points()):
        spline = JointTrajectorySpline(*points)
        speeds = np.linalg.norm(spline.at(dense(spline.duration))[1], axis=1)
        assert speeds.max() <= spline.speed_bound
        assert spline.speed_bound <= 3 * speeds.max()
        times = check_path(PARAMS, spline)
        check_move(PARAMS, spline)
        assert times[0] == 0.0 and times[-1] == spline.duration


# --- efforts -------------------------------------------------------------------------------

@pytest.mark.parametrize('name, points, tolerance', [
    ('paper, 11 points', paper_points(11), 0.01),
    ('paper, 2 points', paper_points(2), 0.001),
    ('ruckig at 10 Hz', ruckig_points(10.0), 0.01),
])
def test_interpolated_efforts_follow_the_model_along_jtcs_spline(name, points, tolerance):
    spline = JointTrajectorySpline(*points)
    annotated = annotate_trajectory(PARAMS, spline, effort_tolerance=tolerance)
    assert annotated.bound <= tolerance and annotated.sampled_error <= annotated.bound
    reference = stand_in_of(annotated)
    times = dense(spline.duration, 8000)
    q, qd, qdd, effort = reference.sample_many(times)
    # the points inserted leave the curve JTC runs unchanged
    original = JtcStandIn(*points).sample_many(times)
    np.testing.assert_allclose(q, original[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd, original[2], rtol=0, atol=1e-6)
    error = np.abs(effort - model_forces(PARAMS, 'full', q, qd, qdd)).max()
    assert error <= tolerance, name
    # at the points exactly
    at_points = model_forces(PARAMS, 'full', *reference.sample_many(annotated.times)[:3])
    np.testing.assert_allclose(annotated.efforts, at_points, rtol=1e-14, atol=1e-12)


def test_the_check_sees_what_the_points_alone_miss():
    """Without the inserted points, the same check along the stand-in fails."""
    spline = JointTrajectorySpline(*paper_points(2))
    bare = annotate_trajectory(PARAMS, spline)
    q, qd, qdd, effort = stand_in_of(bare).sample_many(dense(DURATION, 2000))
    assert np.abs(effort - model_forces(PARAMS, 'full', q, qd, qdd)).max() > 1.0


def test_without_a_tolerance_the_points_get_their_forces_and_nothing_is_added():
    t, q, qd, qdd = paper_points(11)
    annotated = annotate_trajectory(PARAMS, JointTrajectorySpline(t, q, qd, qdd))
    assert annotated.added == 0 and annotated.bound is None
    np.testing.assert_array_equal(annotated.times, t)
    np.testing.assert_allclose(annotated.efforts, model_forces(PARAMS, 'full', q, qd, qdd),
                               rtol=1e-15, atol=1e-12)
    gravity = annotate_trajectory(PARAMS, JointTrajectorySpline(t, q, qd, qdd), 'gravity_only')
    np.testing.assert_allclose(gravity.efforts, model_forces(PARAMS, 'gravity_only', q, qd, qdd))


def test_friction_near_rest_is_followed_too():
    params = friction_robot()
    spline = JointTrajectorySpline(*paper_points(11))
    annotated = annotate_trajectory(params, spline, effort_tolerance=0.05)
    q, qd, qdd, effort = stand_in_of(annotated).sample_many(dense(DURATION, 8000))
    assert np.abs(effort - model_forces(params, 'full', q, qd, qdd)).max() <= 0.05
    # the Coulomb rise at the start needs the points the tolerance asks for there
    assert (annotated.times[annotated.inserted] < 1.0).sum() > 3


@pytest.mark.parametrize('kind', ['cubic', 'linear'])
def test_jumps_of_cubic_and_linear_splines_are_bridged_and_reported(kind):
    params = friction_robot()
    points = paper_points(6, kind)
    tolerance = 0.05
    annotated = annotate_trajectory(params, JointTrajectorySpline(*points),
                                    effort_tolerance=tolerance)
    assert annotated.kind == kind and annotated.jumps
    windows = [(t - 1e-3, t) for _, t, _ in annotated.jumps]
    times = dense(DURATION, 8000)
    outside = np.array([not any(a <= x < b for a, b in windows) for x in times])
    q, qd, qdd, effort = stand_in_of(annotated).sample_many(times[outside])
    assert np.abs(effort - model_forces(params, 'full', q, qd, qdd)).max() <= tolerance
    np.testing.assert_allclose(q, JtcStandIn(*points).sample_many(times[outside])[0], rtol=0,
                               atol=1e-9)


def test_a_1000_point_trajectory_is_annotated_within_tolerance():
    t, q, qd, qdd = paper_points(1000)
    annotated = annotate_trajectory(PARAMS, JointTrajectorySpline(t, q, qd, qdd),
                                    effort_tolerance=1e-3)
    assert annotated.added == 0 and annotated.bound <= 1e-3
    np.testing.assert_allclose(annotated.efforts, model_forces(PARAMS, 'full', q, qd, qdd),
                               rtol=1e-15, atol=1e-12)


def test_joints_in_another_order_come_back_in_theirs():
    names = ['q_c', 'q_a', 'q_b']
    perm = joint_permutation(names, PARAMS.joint_names)
    t, q, qd, qdd = paper_points(4)
    message_order = [a[:, [2, 0, 1]] for a in (q, qd, qdd)]        # as a planner sent them
    spline = JointTrajectorySpline(t, *(a[:, perm] for a in message_order))
    annotated = annotate_trajectory(PARAMS, spline)
    back = np.argsort(perm)
    np.testing.assert_allclose(annotated.efforts[:, back][:, 0],
                               model_forces(PARAMS, 'full', q, qd, qdd)[:, 2])
    with pytest.raises(MessageError, match="missing") as error:
        joint_permutation(['q_a', 'q_b'], PARAMS.joint_names)
    assert error.value.reason == 'missing_joint'
    for names, reason in ((['q_a', 'q_b', 'q_x'], 'missing_joint'),
                          (['q_a', 'q_b', 'q_c', 'q_d'], 'unknown_joint'),
                          (['q_a', 'q_a', 'q_b', 'q_c'], 'duplicate_joint')):
        with pytest.raises(MessageError) as error:
            joint_permutation(names, PARAMS.joint_names)
        assert error.value.reason == reason


# --- a planned move as a trajectory --------------------------------------------------------

@pytest.mark.parametrize('move', [
    plan_quintic(P1, np.zeros(3), np.zeros(3), P2, duration=DURATION),
    plan_ruckig(P1, np.zeros(3), np.zeros(3), P2, [0.2] * 3, [0.5] * 3, [5.0] * 3),
    plan_ruckig(P1, [0.05, -0.02, 0.0], [0.3, 0.0, -0.2], P2, [0.2, 0.15, 0.25], [0.5] * 3,
                [5.0, 3.0, 4.0]),
], ids=['quintic', 'ruckig', 'ruckig from a moving start'])
def test_a_move_becomes_points_jtc_runs_as_the_move(move):
    points = move_trajectory(PARAMS, move, effort_tolerance=0.01, position_tolerance=1e-7)
    assert points.kind == 'quintic' and points.times[0] == 0.0
    assert points.times[-1] == move.duration
    np.testing.assert_array_equal(points.velocities[-1], 0.0)    # JTC's default end check
    reference = stand_in_of(points)
    times = dense(move.duration, 6000)
    q, qd, qdd, effort = reference.sample_many(times)
    assert np.abs(q - move.at(times)[0]).max() <= 1e-7
    assert np.abs(effort - model_forces(PARAMS, 'full', q, qd, qdd)).max() <= 0.01


# --- refusals ------------------------------------------------------------------------------

def test_a_point_out_of_reach_refuses_the_trajectory_naming_it():
    t = np.array([0.5, 1.0, 2.0])
    q = np.array([[2.5, 2.5, 2.5], P1, P2])
    with pytest.raises(OutOfReachError, match=r'at point 0 \(t=0\.[0-9]+ s\)') as error:
        annotate_trajectory(PARAMS, JointTrajectorySpline(t, q))
    assert error.value.point == 0
    # a point beyond reach is met on the way there first: the segment is named
    q = np.array([P1, P2, [1.6, 1.6, 1.6]])
    with pytest.raises(WorkspaceError, match='between points 1 and 2') as error:
        annotate_trajectory(PARAMS, JointTrajectorySpline(t, q))
    assert error.value.point == 1 and 1.0 < error.value.time < 2.0


def test_a_path_leaving_the_workspace_between_points_names_the_segment():
    t = np.array([0.0, 1.0])
    q = np.array([P1, P1])
    qd = np.array([[3.0, 3.0, 3.0], [0.0, 0.0, 0.0]])       # overshoots by ~0.4 m
    with pytest.raises(WorkspaceError, match='between points 0 and 1') as error:
        annotate_trajectory(PARAMS, JointTrajectorySpline(t, q, qd))
    assert error.value.point == 0 and 0.0 < error.value.time < 1.0


def test_a_force_beyond_a_drive_limit_refuses_the_trajectory():
    arm_c = dataclasses.replace(PARAMS.arm_c, drive=DriveParams(200.0, 2.0))
    params = dataclasses.replace(PARAMS, arm_c=arm_c)       # F_Ac ~ 250 N
    with pytest.raises(DriveLimitError, match='point 0') as error:
        annotate_trajectory(params, JointTrajectorySpline(*paper_points(5)))
    assert (error.value.kind, error.value.axis, error.value.point) == ('force', 2, 0)


@pytest.mark.parametrize('times, kwargs, error, match', [
    ([0.0, 1.0, 1.0], {}, TrajectoryError, 'increase strictly: point 1'),
    ([0.0, 2.0, 1.0], {}, TrajectoryError, 'increase strictly'),
    ([-0.5, 1.0, 2.0], {}, TrajectoryError, 'point 0 is -0.5 s'),
    ([0.0, np.nan, 2.0], {}, StateError, 'times'),
    ([0.0, 1.0, 2.0], {'nan_position': True}, StateError, 'positions of point 1 is nan'),
    ([0.0, 1.0, 2.0], {'accelerations_only': True}, TrajectoryError,
     'accelerations without velocities'),
    ([0.0, 1.0, 2.0], {'short_velocities': True}, StateError, r'velocities: expected shape'),
])
def test_malformed_trajectories_are_refused_with_the_reason(times, kwargs, error, match):
    q = np.array([P1, P1, P2])
    velocities = accelerations = None
    if kwargs.get('nan_position'):
        q[1, 2] = np.nan
    if kwargs.get('accelerations_only'):
        accelerations = np.zeros((3, 3))
    if kwargs.get('short_velocities'):
        velocities = np.zeros((2, 3))
    with pytest.raises(error, match=match):
        JointTrajectorySpline(times, q, velocities, accelerations)


def test_a_bad_tolerance_is_refused():
    spline = JointTrajectorySpline(*paper_points(3))
    for bad in (0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(TrajectoryError, match='effort_tolerance'):
            annotate_trajectory(PARAMS, spline, effort_tolerance=bad)


def test_check_trajectory_samples_points_and_path():
    spline = JointTrajectorySpline(*paper_points(11))
    times, forces = check_trajectory(PARAMS, spline)
    assert np.isin(spline.times, times).all() and len(times) > 100
    np.testing.assert_allclose(forces, model_forces(PARAMS, 'full', *spline.at(times)))


@pytest.mark.parametrize('kind', ['quintic', 'cubic', 'linear'])
def test_a_joined_spline_as_a_move_keeps_its_kind_and_curve(kind):
    """move_trajectory of a trajectory joined from a start state: its own points, the start
    first, that a JTC runs from t = 0 as the same curve (the stand-in, not the spline)."""
    t, *fields = paper_points(5, kind)
    start = (np.array(P1) - 0.01, np.array([0.01, 0.0, -0.02]), np.array([0.1, 0.0, 0.0]))
    spline = JointTrajectorySpline(t + 0.5, *fields, start=start)
    points = move_trajectory(PARAMS, spline, effort_tolerance=0.01)
    assert points.kind == kind and points.times[0] == 0.0
    assert np.isin(t + 0.5, points.times).all()
    times = dense(spline.duration, 4000)
    joined = JtcStandIn(t + 0.5, *fields, start=start).sample_many(times)
    alone = stand_in_of(points).sample_many(times)
    np.testing.assert_allclose(alone[0], joined[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(alone[1], joined[1], rtol=0, atol=1e-8)
