"""msg_examples/: YAML messages as `ros2 topic pub` takes them, loaded into their message
types and fed to the nodes."""

import importlib
import itertools
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from node_helpers import CONFIG, REPO, spin_until
from isoglide_ros.model.dynamics import drive_forces, gravity_forces, inverse_dynamics
from isoglide_ros.planning.jtc import JointTrajectorySpline, joint_permutation
from isoglide_ros.nodes.convert import duration_ns, fill_message, stamp_ns
from isoglide_ros.nodes.dynamics_node import DynamicsNode
from isoglide_ros.model.paper import P1, P2, paper_move
from isoglide_ros.model.params import RobotParams

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'model'))
from jtc_stand_in import JtcStandIn  # noqa: E402  (JTC's interpolation, from its docs)

EXAMPLES = Path(REPO) / 'msg_examples'
PARAMS = RobotParams.from_yaml(CONFIG)
EXPECTED = {'setpoint_p1.yaml', 'setpoint_p2.yaml', 'setpoint_full_mid_move.yaml',
            'goal_p2.yaml', 'trajectory_paper_move.yaml',
            'trajectory_paper_move_no_accelerations.yaml', 'joint_trajectory_p2_to_p1.yaml'}
_RUNS = itertools.count()


def load_example(path):
    """(topic, message) of an example: its `# topic:` and `# type:` header, its YAML body."""
    text = Path(path).read_text(encoding='utf-8')
    header = dict(re.findall(r'^# (topic|type): (\S+)$', text, flags=re.MULTILINE))
    package, kind, name = header['type'].split('/')
    cls = getattr(importlib.import_module(f'{package}.{kind}'), name)
    return header['topic'], fill_message(cls(), yaml.safe_load(text))


def test_the_examples_are_there_and_say_how_to_publish_them():
    assert {p.name for p in EXAMPLES.glob('*.yaml')} == EXPECTED
    for path in EXAMPLES.glob('*.yaml'):
        text = path.read_text(encoding='utf-8')
        topic, msg = load_example(path)
        kind = re.search(r'^# type: (\S+)$', text, flags=re.MULTILINE).group(1)
        line = (f'# ros2 topic pub --once {topic} {kind} '
                f'"$(cat msg_examples/{path.name})"')
        assert line in text.splitlines(), f'{path.name}: no `{line}`'


@pytest.mark.parametrize('name, topic, kind, fields', [
    ('setpoint_p1.yaml', '/joint_setpoints', JointState,
     {'name': ['q_a', 'q_b', 'q_c'], 'position': list(P1), 'velocity': [0.0] * 3}),
    ('setpoint_p2.yaml', '/joint_setpoints', JointState,
     {'name': ['q_c', 'q_a', 'q_b'], 'position': [P2[2], P2[0], P2[1]],
      'velocity': [0.0] * 3}),
    ('goal_p2.yaml', '/joint_goal', JointState,
     {'name': ['q_a', 'q_b', 'q_c'], 'position': list(P2), 'velocity': []}),
])
def test_joint_state_examples_load(name, topic, kind, fields):
    got_topic, msg = load_example(EXAMPLES / name)
    assert got_topic == topic and isinstance(msg, kind)
    for field, value in fields.items():
        assert list(getattr(msg, field)) == value, field
    assert stamp_ns(msg.header.stamp) == 0


def test_full_example_is_the_paper_move_at_2_s():
    topic, msg = load_example(EXAMPLES / 'setpoint_full_mid_move.yaml')
    assert topic == '/joint_setpoints_full' and isinstance(msg, JointTrajectory)
    (point,) = msg.points
    q, qd, qdd = (a[0] for a in paper_move([2.0]))
    np.testing.assert_allclose(point.positions, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(point.velocities, qd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(point.accelerations, qdd, rtol=0, atol=1e-12)


def _point_arrays(msg, fields):
    """(times [s], arrays in robot order) of a JointTrajectory's points."""
    perm = joint_permutation(msg.joint_names, PARAMS.joint_names)
    times = np.array([duration_ns(p.time_from_start) for p in msg.points]) / 1e9
    return times, [np.array([list(getattr(p, f)) for p in msg.points])[:, perm]
                   for f in fields]


@pytest.mark.parametrize('name, fields', [
    ('trajectory_paper_move.yaml', ('positions', 'velocities', 'accelerations')),
    ('trajectory_paper_move_no_accelerations.yaml', ('positions', 'velocities')),
])
def test_trajectory_examples_are_the_paper_move_at_their_points(name, fields):
    topic, msg = load_example(EXAMPLES / name)
    assert topic == '/trajectory_in' and isinstance(msg, JointTrajectory)
    assert stamp_ns(msg.header.stamp) == 0 and len(msg.points) == 5
    for point in msg.points:
        for field in ('positions', 'velocities', 'accelerations'):
            assert len(getattr(point, field)) == (3 if field in fields else 0), field
        assert list(point.effort) == []
    times, arrays = _point_arrays(msg, fields)
    np.testing.assert_array_equal(times, [0.0, 2.5, 5.0, 7.5, 10.0])
    for got, want in zip(arrays, paper_move(times)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(arrays[1][-1], 0.0)     # JTC's end-velocity check


def test_the_quintic_example_is_the_paper_move_as_jtc_runs_it():
    _, msg = load_example(EXAMPLES / 'trajectory_paper_move.yaml')
    times, arrays = _point_arrays(msg, ('positions', 'velocities', 'accelerations'))
    spline = JointTrajectorySpline(times, *arrays)
    t = np.linspace(0.0, 10.0, 1001)
    np.testing.assert_allclose(spline.at(t)[0], paper_move(t)[0], rtol=0, atol=1e-12)


def test_the_joint_trajectory_example_is_the_paper_move_back_after_1_s():
    topic, msg = load_example(EXAMPLES / 'joint_trajectory_p2_to_p1.yaml')
    assert topic == '/joint_trajectory' and stamp_ns(msg.header.stamp) == 0
    times, arrays = _point_arrays(msg, ('positions', 'velocities', 'accelerations'))
    np.testing.assert_array_equal(times, [1.0, 3.5, 6.0, 8.5, 11.0])
    q, qd, qdd = paper_move(11.0 - times)                 # the paper's move, time reversed
    for got, want in zip(arrays, (q, -qd, qdd)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_fill_message_refuses_what_ros2_topic_pub_would():
    with pytest.raises(ValueError, match="JointState has no field 'positions'"):
        fill_message(JointState(), {'positions': [1.0]})
    with pytest.raises(ValueError, match='JointTrajectory.points: expected a list'):
        fill_message(JointTrajectory(), {'points': {'positions': [1.0]}})
    msg = fill_message(JointState(), {'header': {'stamp': {'sec': 3}}, 'position': [1, 2]})
    assert msg.header.stamp.sec == 3 and list(msg.position) == [1.0, 2.0]


def _rig(ros_context, executor, ns, **dynamics_parameters):
    """A dynamics node in namespace `ns` and a recorder of its feedforward."""
    node = DynamicsNode(context=ros_context, namespace=ns,
                        cli_args=['--ros-args', '--params-file', CONFIG],
                        parameter_overrides=[Parameter(k, value=v)
                                             for k, v in dynamics_parameters.items()])
    rig = Node('examples_test', namespace=ns, context=ros_context)
    out = []
    rig.create_subscription(JointState, 'joint_feedforward', out.append, 100)
    executor.add_node(node)
    executor.add_node(rig)
    return rig, out


def _publisher(rig, executor, topic, msg):
    pub = rig.create_publisher(type(msg), topic.lstrip('/'), 10)  # in the test's namespace
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                      and rig.count_publishers('joint_feedforward') > 0), f'nobody on {topic}'
    spin_until(executor, lambda: False, timeout=0.2)
    return pub


def _ns():
    return f'/examples_{os.getpid()}_{next(_RUNS)}'


def test_setpoint_examples_give_the_holding_forces(ros_context, executor):
    rig, out = _rig(ros_context, executor, _ns())
    for name, q in (('setpoint_p1.yaml', P1), ('setpoint_p2.yaml', P2)):
        topic, msg = load_example(EXAMPLES / name)
        pub = _publisher(rig, executor, topic, msg)
        count = len(out)
        pub.publish(msg)
        assert spin_until(executor, lambda: len(out) > count), name
        got = out[-1]
        assert list(got.name) == list(PARAMS.joint_names)
        assert got.position.tolist() == list(q)
        assert stamp_ns(got.header.stamp) > 0  # the receive time stood in for 0
        np.testing.assert_allclose(got.effort, gravity_forces(PARAMS, np.array(q)), rtol=0,
                                   atol=1e-9)


def test_full_example_gives_the_exact_forces(ros_context, executor):
    rig, out = _rig(ros_context, executor, _ns(), acceleration_source='trajectory')
    topic, msg = load_example(EXAMPLES / 'setpoint_full_mid_move.yaml')
    pub = _publisher(rig, executor, topic, msg)
    pub.publish(msg)
    assert spin_until(executor, lambda: out)
    q, qd, qdd = (a[0] for a in paper_move([2.0]))
    np.testing.assert_allclose(out[-1].effort, inverse_dynamics(PARAMS, q, qd, qdd), rtol=0,
                               atol=1e-9)


def test_goal_example_moves_the_trajectory_node_and_the_forces_follow(ros_context, executor):
    """goal_p2 -> trajectory node -> joint_setpoints -> dynamics node -> forces at P2."""
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode
    ns = _ns()
    rig, out = _rig(ros_context, executor, ns)
    statuses = []
    rig.create_subscription(DiagnosticStatus, ns + '/trajectory_node/status', statuses.append,
                            QoSProfile(depth=20, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor.add_node(TrajectoryNode(
        context=ros_context, namespace=ns, cli_args=['--ros-args', '--params-file', CONFIG],
        parameter_overrides=[Parameter('goals', value=[]), Parameter('rate', value=100.0),
                             Parameter('start_from', value='initial_position'),
                             Parameter('state_timeout', value=0.0),
                             Parameter('max_velocity', value=[1.0] * 3),
                             Parameter('max_acceleration', value=[10.0] * 3),
                             Parameter('duration', value=0.5)]))
    topic, msg = load_example(EXAMPLES / 'goal_p2.yaml')
    pub = _publisher(rig, executor, topic, msg)
    assert spin_until(executor, lambda: out and out[-1].position.tolist() == list(P1))
    pub.publish(msg)
    assert spin_until(executor, lambda: statuses and statuses[-1].message == 'arrived', 10.0)
    count = len(out)
    assert spin_until(executor, lambda: len(out) > count + 3)  # at rest at P2 a while
    assert out[-1].position.tolist() == pytest.approx(list(P2), abs=1e-12)
    np.testing.assert_allclose(out[-1].effort, gravity_forces(PARAMS, np.array(P2)), rtol=0,
                               atol=1e-6)


def _trajectory_rig(ros_context, executor, ns, topic, **dynamics_parameters):
    """A dynamics node in `ns` and a recorder of its trajectory_out."""
    rig, _ = _rig(ros_context, executor, ns, **dynamics_parameters)
    out = []
    rig.create_subscription(JointTrajectory, 'trajectory_out', out.append, 10)
    pub = rig.create_publisher(JointTrajectory, topic.lstrip('/'), 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                      and rig.count_publishers('trajectory_out') > 0)
    spin_until(executor, lambda: False, timeout=0.2)
    return pub, out


@pytest.mark.parametrize('name, fields', [
    ('trajectory_paper_move.yaml', ('positions', 'velocities', 'accelerations')),
    ('trajectory_paper_move_no_accelerations.yaml', ('positions', 'velocities')),
])
def test_trajectory_examples_come_back_with_the_forces_at_their_points(ros_context, executor,
                                                                       name, fields):
    """As `ros2 topic pub` sends them (reliable, volatile), to trajectory_in: the points as
    given, in the message's joint order, effort = the drive forces of the state JTC commands
    there (the cubic example's accelerations are those of its cubic segments)."""
    topic, msg = load_example(EXAMPLES / name)
    pub, out = _trajectory_rig(ros_context, executor, _ns(), topic)
    pub.publish(msg)
    assert spin_until(executor, lambda: out)
    got = out[-1]
    assert list(got.joint_names) == list(msg.joint_names) and len(got.points) == 5
    times, arrays = _point_arrays(msg, fields)
    perm = joint_permutation(msg.joint_names, PARAMS.joint_names)
    efforts = np.array([list(p.effort) for p in got.points])[:, perm]
    if len(fields) == 3:
        q, qd, qdd = paper_move(times)
    else:
        q, qd, qdd, _ = JtcStandIn(times, *arrays).sample_many(times)
    np.testing.assert_allclose(efforts, drive_forces(PARAMS, q, qd, qdd), rtol=0, atol=1e-7)


@pytest.mark.parametrize('name, initial, start', [
    ('trajectory_paper_move.yaml', P1, 0.0),
    ('joint_trajectory_p2_to_p1.yaml', P2, 1.0),
])
def test_trajectory_examples_are_played_by_the_trajectory_node(ros_context, executor, name,
                                                               initial, start):
    """On joint_trajectory, a trajectory node holding `initial` plays the example's move
    (the paper's, forth or back, `start` s after reception): its first 0.4 s checked against
    the paper's formula."""
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode
    ns = _ns()
    rig = Node('examples_test', namespace=ns, context=ros_context)
    statuses, states = [], []
    rig.create_subscription(DiagnosticStatus, ns + '/trajectory_node/status', statuses.append,
                            QoSProfile(depth=20, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    rig.create_subscription(JointState, 'joint_setpoints', states.append, 100)
    executor.add_node(rig)
    executor.add_node(TrajectoryNode(
        context=ros_context, namespace=ns, cli_args=['--ros-args', '--params-file', CONFIG],
        parameter_overrides=[Parameter('goals', value=[]), Parameter('rate', value=100.0),
                             Parameter('start_from', value='initial_position'),
                             Parameter('state_timeout', value=0.0),
                             Parameter('initial_position', value=list(initial))]))
    _, msg = load_example(EXAMPLES / name)
    pub = rig.create_publisher(JointTrajectory, 'joint_trajectory', 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and states)
    pub.publish(msg)
    assert spin_until(executor, lambda: statuses and statuses[-1].message == 'moving')
    values = {v.key: v.value for v in statuses[-1].values}
    assert values['generator'] == 'joint_trajectory'
    assert float(values['duration']) == pytest.approx(10.0 + start, abs=1e-9)
    move_start = int(values['start_time'])
    spin_until(executor, lambda: False, timeout=0.4)
    stamps = np.array([stamp_ns(m.header.stamp) for m in states])
    after = stamps > move_start
    t = (stamps[after] - move_start) / 1e9 - start
    q = np.array([m.position for m in states])[after]
    assert len(t) > 20
    expected = np.where((t < 0)[:, None], initial,
                        paper_move(np.clip(t, 0.0, None))[0] if start == 0.0
                        else paper_move(10.0 - np.clip(t, 0.0, None))[0])
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-9)
