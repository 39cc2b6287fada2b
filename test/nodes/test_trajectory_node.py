"""The trajectory node with real rclpy nodes and messages (one process, plus one run as
its own process).

The references are independent of the node's output: the paper's profile formula, the
library's trajectories planned here from the same inputs, the limits, and the model's
workspace check.
"""

import math
import re

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock

from trajectory_harness import (
    FAST, NAMES, NAMESPACE, NS, P1, P2, PARAMS, Q_SINGULAR, STANDALONE, ZERO, Harness,
    paper_profile, trajectory_starter)
from isoglide_ros.errors import ParameterError
from isoglide_ros.model.kinematics import passive_angles
from isoglide_ros.nodes.convert import time_msg
from isoglide_ros.nodes.trajectory_node import TrajectoryNode
from isoglide_ros.planning.trajectory import plan_ruckig


@pytest.fixture
def start(ros_context, executor):
    """start(**parameters) -> (Harness, TrajectoryNode) on the shared parameter file."""
    return trajectory_starter(ros_context, executor)


def assert_in_workspace(q):
    passive_angles(PARAMS, q)  # raises at the first state out of reach or singular


# ---------------------------------------------------------------------------- the stream

@pytest.mark.parametrize('generator', ['quintic', 'ruckig'])
def test_stream_is_the_planned_trajectory_at_the_rate(start, generator):
    rate = 200.0
    h, _ = start(generator=generator, rate=rate, **FAST)
    moving = h.wait_status('moving', after=0)
    h.wait_status('arrived', after=0)
    h.spin(0.3)  # and holds
    start_ns = int({v.key: v.value for v in moving.values}['start_time'])
    stamps, q, qd = h.stream()

    # at the rate, on the planned grid, strictly increasing
    period = NS / rate
    steps = np.diff(stamps)
    assert np.all(steps > 0)
    assert np.all(np.abs(steps - np.round(steps / period) * period) <= 1)
    # Lenient on the count: on 2 shared cores under load, this process (node, subscriber and
    # test) is sometimes descheduled for more than a period, and the node then skips the
    # periods it missed (it never sends late stamps in a burst). bench/ measures the rate.
    assert len(stamps) >= 0.5 * ((stamps[-1] - stamps[0]) / period + 1)
    arrivals = np.array(h.arrivals)
    achieved = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])
    assert 0.5 * rate < achieved < 1.1 * rate
    assert (start_ns - stamps[0]) % round(period) == 0  # the move starts on a setpoint

    # the setpoints are the trajectory at their stamps
    t = (stamps - start_ns) / NS
    if generator == 'quintic':
        expected = paper_profile(t, FAST['duration'])
        duration = FAST['duration']
    else:
        move = plan_ruckig(P1, ZERO, ZERO, P2, FAST['max_velocity'],
                           FAST['max_acceleration'], FAST['max_jerk'])
        expected = move.at(t)
        duration = move.duration
    np.testing.assert_allclose(q, expected[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, expected[1], rtol=0, atol=1e-12)
    full_stamps, full_q, full_qd, full_qdd = h.full_stream()
    common, mine, theirs = np.intersect1d(stamps, full_stamps, return_indices=True)
    assert len(common) > 0.9 * len(stamps)
    np.testing.assert_array_equal(full_q[theirs], q[mine])
    np.testing.assert_array_equal(full_qd[theirs], qd[mine])
    np.testing.assert_allclose(full_qdd[theirs], expected[2][mine], rtol=0, atol=1e-9)
    # before the start it held P1; after the end it holds P2 at rest, still streaming
    assert np.array_equal(q[t <= 0], np.broadcast_to(P1, q[t <= 0].shape))
    after = t >= duration
    assert after.sum() > 0.1 * rate
    assert np.array_equal(q[after], np.broadcast_to(P2, q[after].shape))
    assert not qd[after].any() and not full_qdd[theirs][after[mine]].any()


# ---------------------------------------------------------------------------- goals

def test_joint_and_cartesian_goals_are_executed(start):
    h, _ = start(goals=[], rate=100.0, **FAST)
    assert h.status() == 'holding'
    goal = np.array([0.8, 0.9, 0.8])
    order = [2, 0, 1]                            # matched by name, in any order
    count = len(h.statuses)
    h.send_joint_goal([NAMES[i] for i in order], goal[order])
    h.wait_status('moving', count)
    h.wait_status('arrived', count)
    h.spin(0.05)
    _, q, qd = h.stream()
    assert np.array_equal(q[-1], goal) and not qd[-1].any()

    point = np.array([0.55, 0.75, 0.6])           # E; q = E + l4
    count = len(h.statuses)
    h.send_cartesian_goal(point)
    h.wait_status('arrived', count)
    h.spin(0.05)
    _, q, qd = h.stream()
    np.testing.assert_allclose(q[-1], point + np.array(PARAMS.platform.offsets), atol=1e-15)
    assert not qd[-1].any()
    assert_in_workspace(q)


@pytest.mark.parametrize('send, reason', [
    (lambda h: h.send_cartesian_goal([2.0, 0.6, 0.7]), 'cartesian_goal .* out of reach'),
    (lambda h: h.send_joint_goal(NAMES, Q_SINGULAR), 'path at t=.* arm a: too close to a '
     'singularity'),
    (lambda h: h.send_joint_goal(NAMES, [math.nan, 0.8, 0.9]), "position of 'q_a' is nan"),
    (lambda h: h.send_joint_goal(NAMES + ['q_x'], [0.7, 0.8, 0.9, 0.1]), "unknown joint 'q_x'"),
    (lambda h: h.send_joint_goal(NAMES, [0.7, 0.8]), 'position: 2 values for 3 joint names'),
    (lambda h: h.send_joint_goal(NAMES[:2], [0.7, 0.8]), "joint 'q_c' missing"),
])
def test_bad_goals_are_refused_and_the_node_holds(start, send, reason):
    h, _ = start(goals=[], rate=100.0, **{**FAST, 'duration': 0.0})  # shortest quintic
    count = len(h.statuses)
    send(h)
    refused = h.wait_status('refused', count)
    assert refused.level == DiagnosticStatus.WARN
    assert re.search(reason, {v.key: v.value for v in refused.values}['reason'])
    received = len(h.states)
    h.spin(0.2)
    assert len(h.states) > received + 5          # still streaming
    _, q, qd = h.stream()
    assert np.array_equal(q, np.broadcast_to(P1, q.shape)) and not qd.any()


def test_an_unreachable_goal_is_named_so_not_by_the_limit_its_plan_breaks(start):
    """At the default 10 s and 0.2 m/s, a quintic to (3, 3, 3) m breaks the velocity limit
    before any path is checked: the refusal names the goal's reach."""
    h, _ = start(goals=[], rate=100.0)
    count = len(h.statuses)
    h.send_joint_goal(NAMES, [3.0, 3.0, 3.0])
    reason = {v.key: v.value for v in h.wait_status('refused', count).values}['reason']
    assert re.search(r'joint_goal q=\[3, 3, 3\]: the goal is outside the workspace: arm a: '
                     'out of reach at q=.*links 2 and 3 cannot span', reason), reason


def test_a_goal_refused_mid_move_leaves_the_move_running(start):
    h, _ = start(generator='ruckig', rate=100.0, **FAST)
    h.wait_status('moving', after=0)
    count = len(h.statuses)
    h.send_joint_goal(NAMES, Q_SINGULAR)
    refused = h.wait_status('refused', count)
    values = {v.key: v.value for v in refused.values}
    assert values['motion'] == 'moving'
    failing_q = np.array([float(v) for v in values['failing_q'].strip('[]').split(',')])
    assert float(values['failing_time']) > 0
    with pytest.raises(Exception, match='singularity'):
        passive_angles(PARAMS, failing_q + [0, 0, 1e-6])   # the point is at the margin
    h.wait_status('at rest', count, key='motion')
    h.spin(0.05)
    _, q, _ = h.stream()
    assert np.array_equal(q[-1], P2)                 # the start-up move went on
    assert h.status() == 'refused'
    assert_in_workspace(q)


def test_replan_mid_move_is_continuous(start):
    limits = dict(max_velocity=[0.5, 0.5, 0.5], max_acceleration=[2.0, 2.0, 2.0],
                  max_jerk=[20.0, 20.0, 20.0])
    h, _ = start(generator='ruckig', rate=200.0, **limits)
    first = h.wait_status('moving', after=0)
    h.wait(lambda: len(h.states) > 60, 'the move under way')  # some 0.3 s in
    goal = np.array([0.8, 0.7, 0.95])
    count = len(h.statuses)
    h.send_joint_goal(NAMES, goal)
    second = h.wait_status('moving', count)
    h.wait_status('arrived', count)
    h.spin(0.05)
    start1, start2 = (int({v.key: v.value for v in s.values}['start_time'])
                      for s in (first, second))
    assert start2 > start1

    stamps, q, qd, qdd = h.full_stream()
    dt = np.diff(stamps)[:, None] / NS
    vmax, amax, jmax = (np.array(limits[k]) for k in ('max_velocity', 'max_acceleration',
                                                       'max_jerk'))
    assert np.all(dt > 0)
    assert np.all(np.abs(np.diff(q, axis=0)) <= vmax * dt + 1e-9)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= amax * dt + 1e-9)
    assert np.all(np.abs(np.diff(qdd, axis=0)) <= jmax * dt + 1e-9)
    assert np.array_equal(q[-1], goal)
    # the library's independent plans: P1 -> P2, then from its state at the replan
    move1 = plan_ruckig(P1, ZERO, ZERO, P2, vmax, amax, jmax)
    move2 = plan_ruckig(*move1.at((start2 - start1) / NS), goal, vmax, amax, jmax)
    assert (start2 - start1) / NS < move1.duration
    on1, on2 = (stamps >= start1) & (stamps <= start2), stamps > start2
    for got, want in zip((q, qd, qdd), move1.at((stamps[on1] - start1) / NS)):
        np.testing.assert_allclose(got[on1], want, rtol=0, atol=1e-12)
    for got, want in zip((q, qd, qdd), move2.at((stamps[on2] - start2) / NS)):
        np.testing.assert_allclose(got[on2], want, rtol=0, atol=1e-12)
    assert on2.sum() > 20


# ---------------------------------------------------------------------------- parameters

def test_bad_parameter_changes_are_refused(start):
    h, node = start(goals=[], rate=100.0)
    client = AsyncParameterClient(h.node, f'{NAMESPACE}/trajectory_node')
    assert client.wait_for_services(timeout_sec=5.0)
    before = {p: node.get_parameter(p).value for p in (
        'rate', 'generator', 'max_velocity', 'max_jerk', 'duration', 'initial_position')}
    bad = [Parameter('rate', value=-5.0), Parameter('rate', value=0.0),
           Parameter('generator', value='linear'), Parameter('max_velocity', value=[1.0, 1.0]),
           Parameter('max_jerk', value=[1.0, 0.0, 1.0]), Parameter('duration', value=-1.0),
           Parameter('initial_position', value=[0.8, 0.8, 0.8]),
           Parameter('rate', value='fast')]
    future = client.set_parameters(bad)
    h.wait(future.done, 'set_parameters')
    results = future.result().results
    assert [r.successful for r in results] == [False] * len(bad)
    assert all(r.reason for r in results)
    for name, value in before.items():
        assert np.array_equal(node.get_parameter(name).value, value), name
    count = len(h.states)
    h.spin(0.3)
    stamps, _, _ = h.stream(count)
    assert np.all(np.diff(stamps) % (NS // 100) == 0)   # still at 100 Hz

    future = client.set_parameters([Parameter('rate', value=50.0),
                                    Parameter('generator', value='ruckig')])
    h.wait(future.done, 'set_parameters')
    assert all(r.successful for r in future.result().results)
    h.spin(0.1)
    count = len(h.states)
    h.spin(0.3)
    stamps, _, _ = h.stream(count)
    assert np.all(np.diff(stamps) % (NS // 50) == 0) and len(stamps) >= 5
    count = len(h.statuses)
    h.send_joint_goal(NAMES, [0.72, 0.82, 0.88])
    moving = h.wait_status('moving', count)
    assert {v.key: v.value for v in moving.values}['generator'] == 'ruckig'


@pytest.mark.parametrize('name, value, match', [
    ('initial_position', [0.7, 0.8, 2.5], 'initial_position: .*out of reach'),
    ('goals', [0.9, 0.9, 0.9, 0.9], 'goals: expected a multiple of 3'),
    ('generator', 'spline', 'generator: must be one of quintic, ruckig'),
    ('max_acceleration', [1.0, -1.0, 1.0], 'max_acceleration: every value must be > 0'),
])
def test_bad_start_up_parameters_refuse_to_start(ros_context, name, value, match):
    with pytest.raises(ParameterError, match=match):
        TrajectoryNode(context=ros_context, namespace=NAMESPACE,
                       parameter_overrides=[Parameter(name, value=value)])


def test_a_refused_start_up_goal_drops_the_rest(start):
    h, _ = start(goals=[*Q_SINGULAR, *P2], rate=100.0, **FAST)
    refused = h.wait_status('refused', after=0)
    assert 'start-up q=[0.4, 0.5, 1.4227]' in {v.key: v.value for v in refused.values}['reason']
    h.spin(0.3)
    _, q, _ = h.stream()
    assert np.array_equal(q, np.broadcast_to(P1, q.shape))


# ---------------------------------------------------------------------------- time

def test_stamps_follow_the_simulated_clock(ros_context, executor):
    rate = 100.0
    h = Harness(ros_context, executor)
    clock = h.node.create_publisher(Clock, 'clock', 10)   # remapped: this run's clock only
    node = TrajectoryNode(context=ros_context, namespace=NAMESPACE,
                          cli_args=['--ros-args', '-r', f'/clock:={NAMESPACE}/clock'],
                          parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('rate', value=rate),
        Parameter('goals', value=[]), Parameter('start_from', value='initial_position'),
        Parameter('state_timeout', value=0.0)])
    executor.add_node(node)
    h.wait(lambda: clock.get_subscription_count() > 0, 'the /clock subscription')
    h.spin(0.2)
    assert not h.states                   # no setpoint before the simulated clock runs
    t0, step = 1000 * NS, NS // 200       # 5 ms of simulated time per clock message
    for i in range(60):
        clock.publish(Clock(clock=time_msg(t0 + i * step)))
        h.spin(0.01)
    h.spin(0.1)
    stamps, q, _ = h.stream()
    assert len(stamps) > 10
    assert t0 <= stamps[0] and stamps[-1] <= t0 + 59 * step
    assert np.all(np.diff(stamps) > 0) and np.all(np.diff(stamps) % (NS // 100) == 0)
    assert np.array_equal(q, np.broadcast_to(P1, q.shape))
    # a simulation restarted: the stamps start again from the new time
    count = len(h.states)
    for i in range(30):
        clock.publish(Clock(clock=time_msg(t0 // 2 + i * step)))
        h.spin(0.01)
    h.spin(0.1)
    later, q, _ = h.stream(count)
    assert len(later) > 5 and t0 // 2 <= later.min() and later.max() <= t0 // 2 + 29 * step
    assert np.all(np.diff(later[1:]) > 0)


# ---------------------------------------------------------------------------- process

def test_runs_as_its_own_process(ros_context, executor, node_graph):
    h = Harness(ros_context, executor)
    process = node_graph.start('trajectory_node', namespace=NAMESPACE, overrides={
        **STANDALONE, 'rate': 100.0, 'duration': 0.5, 'max_velocity': [1.0, 1.0, 1.0],
        'max_acceleration': [10.0, 10.0, 10.0]})
    h.wait(lambda: h.status() == 'arrived' and len(h.states) > 10
           and list(h.states[-1].position) == list(P2), 'the paper move', timeout=30.0)
    code = node_graph.stop()['trajectory_node']
    output = process.output()
    assert code == 0, output
    _, q, _ = h.stream()
    assert np.array_equal(q[-1], P2)
    assert 'start-up q=[0.95, 1.05, 0.65] accepted: quintic, 0.5 s' in output


def test_a_bad_parameter_file_value_exits_with_status_1(node_graph):
    process = node_graph.start('trajectory_node', overrides={'generator': 'spline'})
    code = process.wait(timeout=30.0)
    output = process.output()
    assert code == 1 and 'generator: must be one of quintic, ruckig' in output
