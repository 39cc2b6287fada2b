"""The dynamics node's whole trajectories (trajectory_in -> trajectory_out), with real messages.

The references are independent of the node: JTC's interpolation is the stand-in written from
ros2_controllers' documented behaviour (test/model/jtc_stand_in.py, solved boundary
conditions), the forces are the model's drive_forces at the stand-in's states, the motions
the paper's formula and Ruckig's.
"""

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'model'))
from jtc_stand_in import JtcStandIn  # noqa: E402

from dynamics_harness import NAMES, PARAMS, setpoint  # noqa: E402
from node_helpers import spin_until  # noqa: E402
from isoglide_ros.model.dynamics import drive_forces  # noqa: E402
from isoglide_ros.nodes.convert import duration_ns, time_msg  # noqa: E402
from isoglide_ros.model.paper import P1, P2, paper_move  # noqa: E402
from isoglide_ros.planning.trajectory import plan_ruckig  # noqa: E402

FIELDS = ('positions', 'velocities', 'accelerations')
ORDER = [2, 0, 1]          # the messages list q_c, q_a, q_b


def trajectory(times, *arrays, order=ORDER, stamp=0, effort=None):
    """A JointTrajectory of robot-order arrays (N, 3), joints listed in `order`."""
    msg = JointTrajectory(joint_names=[NAMES[i] for i in order])
    msg.header.stamp = time_msg(stamp)
    msg.header.frame_id = 'base'
    for k, t in enumerate(times):
        point = JointTrajectoryPoint()
        for name, values in zip(FIELDS, arrays):
            setattr(point, name, [float(values[k][i]) for i in order])
        if effort is not None:
            point.effort = list(effort)
        ns = round(t * 1e9)
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(ns, 10**9)
        msg.points.append(point)
    return msg


def robot_order(msg):
    """(times [s], arrays in robot order, efforts in robot order) of a JointTrajectory."""
    names = list(msg.joint_names)
    cols = [names.index(n) for n in NAMES]
    times = np.array([duration_ns(p.time_from_start) for p in msg.points]) / 1e9
    arrays = []
    for name in FIELDS:
        rows = [list(getattr(p, name)) for p in msg.points]
        arrays.append(np.array(rows)[:, cols] if rows[0] else None)
    efforts = np.array([list(p.effort) for p in msg.points])[:, cols]
    return times, arrays, efforts


def paper_points(n, fields=3):
    t = np.linspace(0.0, 10.0, n)
    return (t,) + paper_move(t)[:fields]


def ruckig_points(rate=10.0):
    move = plan_ruckig(P1, np.zeros(3), np.zeros(3), P2, [0.2] * 3, [0.5] * 3, [5.0] * 3)
    t = np.append(np.arange(0.0, move.duration, 1.0 / rate), move.duration)
    return (t,) + move.at(t)


class Trajectories:
    """trajectory_in publisher and trajectory_out recorder on a dynamics harness's node."""

    def __init__(self, h):
        self.h = h
        self.out = []
        self.pub = h.node.create_publisher(JointTrajectory, 'trajectory_in', 10)
        h.node.create_subscription(JointTrajectory, 'trajectory_out', self.out.append, 10)
        assert spin_until(h.executor, lambda: self.pub.get_subscription_count() > 0
                          and h.node.count_publishers('trajectory_out') > 0)
        spin_until(h.executor, lambda: False, timeout=0.2)

    def send(self, msg, expect=True, timeout=5.0):
        count = len(self.out)
        self.pub.publish(msg)
        if expect:
            assert spin_until(self.h.executor, lambda: len(self.out) > count, timeout), \
                'no trajectory_out'
            return self.out[-1]
        spin_until(self.h.executor, lambda: len(self.out) > count, timeout=0.5)
        assert len(self.out) == count, 'a refused trajectory was published'
        return None


@pytest.fixture
def rig(start):
    def make(**parameters):
        h = start(**parameters)
        return h, Trajectories(h)
    return make


def values(h):
    return {v.key: v.value for v in h.status().values}


def dense(t_end, count=4000, seed=3):
    rng = np.random.default_rng(seed)
    return np.sort(np.concatenate([[0.0, t_end], rng.uniform(0.0, t_end, count)]))


@pytest.mark.parametrize('name, points, tolerance', [
    ('paper move, 11 points, quintic', paper_points(11), 0.01),
    ('paper move, 6 points, cubic', paper_points(6, fields=2), 0.02),
    ('ruckig move at 10 Hz, quintic', ruckig_points(), 0.01),
])
def test_efforts_follow_the_model_along_jtcs_spline(rig, name, points, tolerance):
    h, tr = rig(effort_tolerance=tolerance)
    msg = trajectory(*points, stamp=1_700_000_000 * 10**9)
    out = tr.send(msg)
    # the input's header, joint order and points, exactly; inserted points in between
    assert out.header == msg.header and list(out.joint_names) == list(msg.joint_names)
    given = {duration_ns(p.time_from_start): p for p in msg.points}
    kept = [p for p in out.points if duration_ns(p.time_from_start) in given]
    assert len(kept) == len(msg.points)
    for p in kept:
        q = given[duration_ns(p.time_from_start)]
        for field in FIELDS:
            assert list(getattr(p, field)) == list(getattr(q, field))
    assert all(len(p.effort) == 3 for p in out.points)
    times, arrays, efforts = robot_order(out)
    assert np.all(np.diff(times) > 0)
    # JTC through the output runs the input's curve, its efforts within the tolerance of the
    # model's force along it, exact at the points
    jtc = JtcStandIn(times, *arrays, efforts=efforts)
    original = JtcStandIn(*points)
    t = dense(times[-1])
    q, qd, qdd, effort = jtc.sample_many(t)
    np.testing.assert_allclose(q, original.sample_many(t)[0], rtol=0, atol=1e-9)
    error = np.abs(effort - drive_forces(PARAMS, q, qd, qdd)).max(axis=1)
    if arrays[2] is None:   # cubic: the force jumps with the acceleration at the points,
        near = np.array([np.any((x >= points[0] - 1e-3) & (x < points[0])) for x in t])
        error = error[~near]          # bridged 1 ms before (doc/ros2_control.md)
    assert error.max() <= tolerance, name
    # (the stand-in's accelerations come from np.linalg.solve: ~1e-10 relative off in cubic
    # segments, 1e-8 N in force)
    at_points = drive_forces(PARAMS, *jtc.sample_many(times)[:3])
    np.testing.assert_allclose(efforts, at_points, rtol=0, atol=1e-7)
    v = values(h)
    assert v['trajectories annotated'] == '1'
    assert int(v['trajectory points added']) == len(out.points) - len(msg.points) > 0
    assert 0 < float(v['last trajectory bound [N]']) <= tolerance


def test_without_a_tolerance_the_points_come_back_as_given_with_their_forces(rig):
    h, tr = rig()
    points = paper_points(5)
    out = tr.send(trajectory(*points, effort=[0.0, 0.0, 0.0]))  # given efforts replaced
    times, arrays, efforts = robot_order(out)
    np.testing.assert_array_equal(times, points[0])
    np.testing.assert_allclose(efforts, drive_forces(PARAMS, *points[1:]), rtol=0, atol=1e-9)
    assert values(h)['trajectory points added'] == '0'


@pytest.mark.parametrize('terms', ['full', 'rigid_body', 'gravity_only'])
def test_the_efforts_are_the_model_terms_of_the_node_friction_included(rig, terms):
    """With friction in the robot file, each model_terms against the independent reference
    (whole-chain virtual power) plus the friction law written out."""
    import reference as ref_model
    coulomb, viscous, band = 10.0, 50.0, 0.001
    friction = {f'arm_{a}.friction.{key}': value for a in 'abc'
                for key, value in (('coulomb', coulomb), ('viscous', viscous))}
    h, tr = rig(model_terms=terms, **friction)
    t, q, qd, qdd = paper_points(5)
    times, _, efforts = robot_order(tr.send(trajectory(t, q, qd, qdd)))
    np.testing.assert_array_equal(times, t)
    robot = ref_model.from_params(PARAMS)
    if terms == 'gravity_only':
        expected = ref_model.inverse_dynamics(robot, q, np.zeros_like(q), np.zeros_like(q))
    else:
        expected = ref_model.inverse_dynamics(robot, q, qd, qdd)
    if terms == 'full':
        expected = expected + coulomb * np.tanh(qd / band) + viscous * qd
    assert np.abs(qd).max() > 0.01           # the middle points move: friction acts there
    np.testing.assert_allclose(efforts, expected, rtol=0, atol=1e-6)


def test_the_tolerance_changes_at_runtime_and_a_tiny_one_is_refused(rig):
    h, tr = rig()
    points = paper_points(11)
    assert len(tr.send(trajectory(*points)).points) == 11
    assert h.set_parameters([Parameter('effort_tolerance', value=0.001)])[0].successful
    assert len(tr.send(trajectory(*points)).points) > 30
    result = h.set_parameters([Parameter('effort_tolerance', value=1e-6)])[0]
    assert not result.successful and 'effort_tolerance' in result.reason


def _bad(kind):
    t, q, qd, qdd = paper_points(5)
    q, qd, qdd = q.copy(), qd.copy(), qdd.copy()
    msg = None
    if kind == 'out_of_reach':
        q[0] = [2.5, 2.5, 2.5]
    elif kind == 'singularity':            # arm a stretched: |sin phi2| = 0.081 < 0.1
        q[0] = [0.4, 0.5, 1.4227]
    elif kind == 'velocity_over_limit':     # P1 to P2 in 0.1 s: 2.5 m/s, drive limit 2 m/s
        return trajectory([0.0, 0.1], np.array([P1, P2]))
    elif kind == 'times':
        t = t.copy()
        t[3] = t[2]
    elif kind == 'not_finite':
        qdd[1, 1] = np.nan
    if kind == 'mixed_fields':
        msg = trajectory(t, q, qd, qdd)
        msg.points[3].accelerations = []
    elif kind == 'length_mismatch':
        msg = trajectory(t, q, qd, qdd, effort=[1.0, 2.0])
    elif kind == 'unknown_joint':                  # a fourth joint JTC might take
        msg = trajectory(t, q, qd, qdd)
        msg.joint_names.append('q_x')
        for point in msg.points:
            for field in FIELDS:
                getattr(point, field).append(0.0)
    elif kind == 'point_count':
        msg = trajectory([], [], [], [])
    return msg or trajectory(t, q, qd, qdd)


@pytest.mark.parametrize('reason, text', [
    ('out_of_reach', 'at point 0'),
    ('singularity', 'at point 0 (t=0.000000 s): arm a: too close to a singularity'),
    ('velocity_over_limit', 'refused at point 0 (t=0.000000 s): velocity limit'),
    ('times', 'increase strictly: point 2'),
    ('not_finite', "accelerations of point 1, joint 'q_b' is nan"),
    ('mixed_fields', 'accelerations given at point 0 but not at point 3'),
    ('length_mismatch', 'effort of point 0: 2 values'),
    ('unknown_joint', 'q_x'),
    ('point_count', 'no points'),
])
def test_a_bad_trajectory_is_refused_as_a_whole_and_the_node_goes_on(rig, reason, text):
    h, tr = rig(effort_tolerance=0.01)
    count = len(h.diagnostics)
    tr.send(_bad(reason), expect=False)
    v = values(h)
    assert v[f'trajectories refused {reason}'] == '1' and v['trajectories refused'] == '1'
    assert text in v['last trajectory error'], v['last trajectory error']
    errors = [s.message for s in h.diagnostics[count:] if s.level == DiagnosticStatus.ERROR]
    assert len(errors) == 1 and errors[0].startswith('1 trajectories refused in the last')
    # the next good trajectory and the setpoint stream go on
    assert tr.send(trajectory(*paper_points(3))).points
    out = h.send(h.setpoints, setpoint(1_700_000_000 * 10**9, P1, [0.0] * 3))
    np.testing.assert_allclose(out.effort, drive_forces(PARAMS, P1, np.zeros(3), np.zeros(3)),
                               rtol=0, atol=1e-9)


def test_a_trajectory_over_a_drive_force_limit_is_refused_naming_the_point(rig):
    h, tr = rig(**{'arm_c.drive.force_limit': 200.0})   # F_Ac ~ 250 N on the paper's move
    tr.send(trajectory(*paper_points(5)), expect=False)
    v = values(h)
    assert v['trajectories refused force_over_limit'] == '1'
    assert 'at point 0' in v['last trajectory error'] and 'axis c' in v['last trajectory error']


def test_a_1000_point_trajectory_is_annotated_in_well_under_its_duration(rig):
    h, tr = rig(effort_tolerance=0.01)
    points = paper_points(1000)
    msg = trajectory(*points)
    begin = time.monotonic()
    out = tr.send(msg, timeout=10.0)
    elapsed = time.monotonic() - begin
    assert elapsed < 0.1 * points[0][-1], f'{elapsed:.3f} s for a 10 s trajectory'
    _, _, efforts = robot_order(out)
    np.testing.assert_allclose(efforts, drive_forces(PARAMS, *points[1:]), rtol=0, atol=1e-9)
    assert float(values(h)['last trajectory annotation [ms]']) > 0


def test_the_setpoint_stream_goes_on_beside_trajectories(rig):
    """Setpoints published while trajectories are annotated all get their exact forces (the
    latency beside them is bench_jtc.py's: here the test's own thread shares the node's)."""
    h, tr = rig(qos=200, effort_tolerance=0.01, stale_after=0.0)   # the test reads late
    big = trajectory(*paper_points(1000))
    period = 0.002                     # s: a 500 Hz stream, published in real time
    count = len(h.out)
    begin = time.monotonic()
    for k in range(100):
        if k % 20 == 0:
            tr.pub.publish(big)
        stamp = 1_700_000_000 * 10**9 + k * round(period * 1e9)
        h.setpoints.publish(setpoint(stamp, P1, [0.0] * 3))
        spin_until(h.executor, lambda: False, timeout=begin + (k + 1) * period
                   - time.monotonic())
    assert spin_until(h.executor, lambda: len(h.out) == count + 100 and len(tr.out) == 5,
                      10.0), (len(h.out) - count, len(tr.out))
    holding = drive_forces(PARAMS, P1, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose([m.effort for m in h.out[count:]], [holding] * 100, rtol=0,
                               atol=1e-9)
    assert values(h)['trajectories annotated'] == '5'


def test_the_node_process_annotates_trajectories(ros_context, executor, node_graph):
    """As `ros2 run` starts it (rclpy's EventsExecutor, the worker thread beside it)."""
    from rclpy.node import Node
    ns = f'/dyn_traj_{id(executor)}'
    rig = Node('trajectory_test', namespace=ns, context=ros_context)
    out = []
    rig.create_subscription(JointTrajectory, 'trajectory_out', out.append, 10)
    pub = rig.create_publisher(JointTrajectory, 'trajectory_in', 10)
    executor.add_node(rig)
    process = node_graph.start('dynamics_node', namespace=ns,
                               overrides={'effort_tolerance': 0.01})
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 20.0), \
        process.output()
    spin_until(executor, lambda: False, timeout=0.3)
    points = paper_points(11)
    pub.publish(trajectory(*points))
    assert spin_until(executor, lambda: out, 10.0), process.output()
    assert node_graph.stop()['dynamics_node'] == 0, process.output()
    times, arrays, efforts = robot_order(out[0])
    assert len(times) > 11
    np.testing.assert_allclose(efforts, drive_forces(PARAMS, *arrays), rtol=0, atol=1e-9)
