"""The trajectory node's whole trajectories: joint_trajectory goals played as JTC plays them,
and planned_trajectory (each accepted move as one JointTrajectory a JTC can run alone).

The reference is the stand-in for JTC's interpolation (test/model/jtc_stand_in.py, written
from ros2_controllers' documented behaviour, boundary conditions solved by np.linalg.solve),
joined from the node's own state where JTC would join; the moves are the planners' own.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'model'))
from jtc_stand_in import JtcStandIn  # noqa: E402

from trajectory_harness import (  # noqa: E402
    FAST, NAMES, NS, P1, P2, PARAMS, ZERO, trajectory_starter)
from isoglide_ros.nodes.convert import duration_ns, stamp_ns, time_msg  # noqa: E402
from isoglide_ros.planning.trajectory import plan_quintic, plan_ruckig  # noqa: E402

FIELDS = ('positions', 'velocities', 'accelerations')
ORDER = [1, 2, 0]                    # the messages list q_b, q_c, q_a
MOVE = plan_quintic(P1, ZERO, ZERO, P2, duration=0.6)   # the paper's stroke in 0.6 s
OFFSET = np.array([0.004, -0.003, 0.005])                # m: a first point off P1


def points(count, fields=3, shift=0.0, offset=ZERO):
    """`count` points of MOVE (times + shift [s], positions + offset) with `fields` fields."""
    t = np.linspace(0.0, MOVE.duration, count)
    q, qd, qdd = MOVE.at(t)
    return (t + shift, q + offset, qd, qdd)[:fields + 1]


def trajectory(times, *arrays, stamp=0, order=ORDER):
    msg = JointTrajectory(joint_names=[NAMES[i] for i in order])
    msg.header.stamp = time_msg(stamp)
    for k, t in enumerate(times):
        point = JointTrajectoryPoint()
        for name, values in zip(FIELDS, arrays):
            setattr(point, name, [float(values[k][i]) for i in order])
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(round(t * 1e9),
                                                                           10**9)
        msg.points.append(point)
    return msg


class Goals:
    """joint_trajectory publisher and planned_trajectory recorder on a harness's node."""

    def __init__(self, h, planned=False):
        self.h = h
        self.planned = []
        self.pub = h.node.create_publisher(JointTrajectory, 'joint_trajectory', 10)
        h.node.create_subscription(JointTrajectory, 'planned_trajectory', self.planned.append,
                                   10)
        h.wait(lambda: self.pub.get_subscription_count() and (
            not planned or h.node.count_publishers('planned_trajectory')), 'the node')

    def play(self, msg, until='arrived'):
        """Publish `msg`, wait for `until`; return the status that accepted or refused it."""
        count = len(self.h.statuses)
        self.pub.publish(msg)
        if until == 'refused':
            return self.h.wait_status('refused', count)
        accepted = self.h.wait_status('moving', count)
        self.h.wait_status(until, count)
        return accepted


@pytest.fixture
def start(ros_context, executor):
    make = trajectory_starter(ros_context, executor)

    def rig(planned=False, **parameters):
        parameters.setdefault('goals', [])
        parameters.setdefault('rate', 200.0)
        parameters['publish_planned_trajectory'] = planned
        h, node = make(**parameters)
        return h, Goals(h, planned), node
    return rig


def fields_of(status):
    return {v.key: v.value for v in status.values}


def stream_after(h, move_start):
    """(t [s] after move_start, q, qd) of the setpoints after move_start (the one at
    move_start was published before the move was accepted)."""
    stamps, q, qd = h.stream()
    after = stamps > move_start
    return (stamps[after] - move_start) / NS, q[after], qd[after]


def assert_stream_is(h, move_start, jtc, end):
    h.spin(0.1)                              # a while at rest after the end
    t, q, qd = stream_after(h, move_start)
    assert t.size > 10 and t[-1] > end       # the move and the hold after it
    q_ref, qd_ref, _, _ = jtc.sample_many(t)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd, qd_ref, rtol=0, atol=1e-8)


@pytest.mark.parametrize('case', ['quintic joined', 'cubic joined', 'linear joined',
                                  'first point on the current setpoint', 'future stamp'])
def test_a_joint_trajectory_is_played_as_jtc_would(start, case):
    h, goals, _ = start()
    now = h.node.get_clock().now().nanoseconds
    stamp, jtc_shift = 0, 0.0
    if case == 'quintic joined':
        given = points(6, shift=0.3, offset=OFFSET)
    elif case == 'cubic joined':
        given = points(6, fields=2, shift=0.2, offset=OFFSET)
    elif case == 'linear joined':
        given = points(4, fields=1, shift=0.2, offset=OFFSET)
    elif case == 'first point on the current setpoint':
        given = points(5)
    else:    # JTC joins from now to stamp + t_0
        stamp = now + 400_000_000
        given = points(5, offset=OFFSET)
    accepted = goals.play(trajectory(*given, stamp=stamp))
    h.spin(0.1)
    status = fields_of(accepted)
    move_start = int(status['start_time'])
    assert status['generator'] == 'joint_trajectory'
    np.testing.assert_allclose(json.loads(status['goal']), given[1][-1], rtol=0, atol=1e-9)
    if stamp:
        jtc_shift = (stamp - move_start) / NS
        assert 0.2 < jtc_shift < 0.45        # the stamp, after the current setpoint
    joined = case != 'first point on the current setpoint'
    jtc = JtcStandIn(given[0] + jtc_shift, *given[1:],
                     start=(P1, ZERO, ZERO) if joined else None)
    assert_stream_is(h, move_start, jtc, given[0][-1] + jtc_shift)
    _, q, qd = h.stream()
    assert np.array_equal(q[-1], given[1][-1]) and not qd[-1].any()   # holds the end


def test_a_trajectory_during_a_move_is_joined_from_its_state(start):
    h, goals, _ = start(**FAST)
    count = len(h.statuses)
    h.send_joint_goal(NAMES, P2)
    first = fields_of(h.wait_status('moving', count))
    h.spin(0.2)
    back = plan_quintic(P2, ZERO, ZERO, P1, duration=0.6)     # to P2 in 0.4 s, then back
    t = np.linspace(0.0, 0.6, 5)
    given = (t + 0.4,) + back.at(t)
    accepted = fields_of(goals.play(trajectory(*given)))
    h.spin(0.1)
    quintic_start, move_start = int(first['start_time']), int(accepted['start_time'])
    state = plan_quintic(P1, ZERO, ZERO, P2, duration=0.5).at(
        np.array([(move_start - quintic_start) / NS]))
    assert np.abs(state[1]).max() > 0.1                  # it was moving
    jtc = JtcStandIn(given[0], *given[1:], start=tuple(s[0] for s in state))
    assert_stream_is(h, move_start, jtc, given[0][-1])


def test_a_first_point_within_start_tolerance_is_jumped_to_as_jtc_does(start):
    h, goals, _ = start(start_tolerance=1e-4)
    given = points(5, offset=[5e-5, 0.0, -5e-5])
    move_start = int(fields_of(goals.play(trajectory(*given)))['start_time'])
    assert_stream_is(h, move_start, JtcStandIn(*given), given[0][-1])


def _refused(kind, now):
    t, q, qd, qdd = points(5)
    q, qd = q.copy(), qd.copy()
    if kind == 'ends in the past':
        return trajectory(t, q, qd, qdd, stamp=now - 5 * NS)
    if kind == 'jump at t=0':
        return trajectory(t, q + [0.001, 0.0, 0.0], qd, qdd)
    if kind == 'starts in the past':   # JTC would jump to where it is now
        return trajectory(t, q, qd, qdd, stamp=now - 200_000_000)
    if kind == 'last velocity':
        qd[-1, 1] = 0.01
        return trajectory(t, q, qd, qdd)
    if kind == 'out of reach':
        q[3] = [1.6, 1.6, 1.6]
        return trajectory(t, q, qd, qdd)
    if kind == 'velocity limit':        # P1 to P2 in 0.1 s: 2.5 m/s, the drives' limit 2 m/s
        return trajectory([0.0, 0.1], np.array([P1, P2]))
    if kind == 'mixed fields':
        msg = trajectory(t, q, qd, qdd)
        msg.points[2].velocities = []
        return msg
    if kind == 'times':
        return trajectory([0.0, 0.2, 0.2, 0.4, 0.6], q, qd, qdd)
    msg = trajectory(t, q, qd, qdd)       # 'missing joint'
    msg.joint_names[0] = 'q_x'
    return msg


@pytest.mark.parametrize('kind, reason', [
    ('ends in the past', 'JTC refuses a trajectory that ends in the past'),
    ('jump at t=0', 'its first point (time 0) is 1 mm and 0 mm/s from the current setpoint'),
    ('starts in the past', 'where it is 0.'),
    ('last velocity', "the last point's velocity is [0, 0.01, 0], not 0"),
    ('out of reach', 'between points 2 and 3'),
    ('velocity limit', 'at point 0 (t=0.000000 s): velocity limit'),
    ('mixed fields', 'velocities given at point 0 but not at point 2'),
    ('times', 'times must increase strictly: point 1'),
    ('missing joint', "joint 'q_b' missing"),
])
def test_a_refused_trajectory_leaves_the_node_holding(start, kind, reason):
    h, goals, _ = start()
    status = fields_of(goals.play(_refused(kind, h.node.get_clock().now().nanoseconds),
                                  until='refused'))
    assert reason in status['reason'], status['reason']
    h.spin(0.1)
    _, q, qd = h.stream()
    assert np.array_equal(q[-1], P1) and not qd[-1].any()


# ---------------------------------------------------------------------------- planned

@pytest.mark.parametrize('generator, coulomb, viscous', [
    ('quintic', 0.0, 0.0), ('ruckig', 0.0, 0.0), ('quintic', 10.0, 50.0)])
def test_each_move_is_published_for_a_jtc_to_run_alone(start, generator, coulomb, viscous):
    import reference as ref_model
    tolerance = 0.01
    friction = {f'arm_{a}.friction.{key}': value for a in 'abc'
                for key, value in (('coulomb', coulomb), ('viscous', viscous))}
    h, goals, _ = start(planned=True, generator=generator, effort_tolerance=tolerance,
                        **FAST, **friction)
    count = len(h.statuses)
    h.send_joint_goal(NAMES, P2)
    move_start = int(fields_of(h.wait_status('moving', count))['start_time'])
    h.wait_status('arrived', count)
    h.wait(lambda: goals.planned, 'planned_trajectory')
    (msg,) = goals.planned
    assert stamp_ns(msg.header.stamp) == move_start and list(msg.joint_names) == NAMES
    times = np.array([duration_ns(p.time_from_start) for p in msg.points]) / NS
    arrays = [np.array([list(getattr(p, f)) for p in msg.points]) for f in FIELDS]
    efforts = np.array([list(p.effort) for p in msg.points])
    assert times[0] == 0.0 and not arrays[1][-1].any()       # from 0, ends at rest
    jtc = JtcStandIn(times, *arrays, efforts=efforts)
    # JTC's run of it is the node's own stream, within move_trajectory's 1e-7 m
    t, q, _ = stream_after(h, move_start)
    assert np.abs(jtc.sample_many(t)[0] - q).max() <= 1e-7
    move = (plan_quintic(P1, ZERO, ZERO, P2, duration=FAST['duration'])
            if generator == 'quintic' else
            plan_ruckig(P1, ZERO, ZERO, P2, FAST['max_velocity'], FAST['max_acceleration'],
                        FAST['max_jerk']))
    dense = np.linspace(0.0, times[-1], 5001)
    assert np.abs(jtc.sample_many(dense)[0] - move.at(dense)[0]).max() <= 1e-7
    # its efforts within the tolerance of the model's forces along it: the independent
    # reference (whole-chain virtual power) plus the friction law written out
    q, qd, qdd, effort = jtc.sample_many(dense)
    expected = (ref_model.inverse_dynamics(ref_model.from_params(PARAMS), q, qd, qdd)
                + coulomb * np.tanh(qd / 0.001) + viscous * qd)
    assert np.abs(effort - expected).max() <= tolerance


def test_a_joint_trajectory_goal_is_published_with_its_join(start):
    h, goals, _ = start(planned=True, effort_tolerance=0.01)
    given = points(5, fields=2, shift=0.3, offset=OFFSET)     # cubic, joined from P1
    move_start = int(fields_of(goals.play(trajectory(*given)))['start_time'])
    h.wait(lambda: goals.planned, 'planned_trajectory')
    msg = goals.planned[-1]
    assert stamp_ns(msg.header.stamp) == move_start
    assert all(len(p.accelerations) == 0 for p in msg.points)   # cubic, as given
    times = np.array([duration_ns(p.time_from_start) for p in msg.points]) / NS
    arrays = [np.array([list(getattr(p, f)) for p in msg.points]) for f in FIELDS[:2]]
    alone = JtcStandIn(times, *arrays)
    t, q, _ = stream_after(h, move_start)
    np.testing.assert_allclose(alone.sample_many(t)[0], q, rtol=0, atol=1e-9)


def test_planned_trajectory_is_off_by_default(start):
    h, goals, node = start(goals=list(P2), **FAST)
    h.wait_status('arrived', 0)
    h.spin(0.1)
    assert h.node.count_publishers('planned_trajectory') == 0 and not goals.planned
