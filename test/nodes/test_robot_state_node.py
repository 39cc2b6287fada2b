"""The robot_state node with real messages: active joint states in, full_joint_states out
(every URDF joint, the passive ones the kinematics' and the reference's), the URDF on
robot_description (latched), force arrows scaled against the drive limits, bad states
refused, a robot change re-published, a real process."""

import itertools
import math
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from node_helpers import spin_until
from isoglide_ros.description import describe, link_poses, urdf_text
from isoglide_ros.description.robot_state import RobotState
from isoglide_ros.model.params import RobotParams
from isoglide_ros.nodes import robot_state_node
from isoglide_ros.nodes.convert import joint_state
from isoglide_ros.nodes.robot_state_node import RobotStateNode, transform_message

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'model'))
import reference  # noqa: E402

NAMES = ('q_a', 'q_b', 'q_c')
RUNS = itertools.count()


class Rig:
    """The node, a joint state and a feedforward publisher, and recorders, on one executor."""

    def __init__(self, ros_context, executor, **overrides):
        namespace = f'/robot_state_test_{os.getpid()}_{next(RUNS)}'
        self.node = RobotStateNode(context=ros_context, namespace=namespace,
                                   parameter_overrides=[
                                       Parameter(k, value=v) for k, v in overrides.items()])
        self.io = Node('rig', namespace=namespace, context=ros_context)
        self.states = self.io.create_publisher(JointState, 'joint_states', 10)
        self.feedforward = self.io.create_publisher(JointState, 'joint_feedforward', 10)
        self.full, self.markers, self.descriptions = [], [], []
        self.io.create_subscription(JointState, 'full_joint_states', self.full.append, 10)
        self.io.create_subscription(MarkerArray, 'feedforward_markers', self.markers.append, 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.io.create_subscription(String, 'robot_description', self.descriptions.append,
                                    latched)
        self.executor = executor
        executor.add_node(self.node)
        executor.add_node(self.io)

    def wait(self, predicate, timeout=5.0):
        return spin_until(self.executor, predicate, timeout)

    def send(self, position, velocity=(), names=NAMES, stamp=None):
        stamp = self.io.get_clock().now().nanoseconds if stamp is None else stamp
        count = len(self.full)
        self.states.publish(joint_state(names, stamp, position, velocity))
        return count

    def full_state(self, position, velocity=(), names=NAMES):
        count = self.send(position, velocity, names)
        assert self.wait(lambda: len(self.full) > count), 'no full_joint_states'
        return self.full[-1]

    def quiet(self, seconds=0.3):
        """Nothing new on full_joint_states for `seconds`."""
        count = len(self.full)
        self.wait(lambda: False, seconds)
        return len(self.full) == count


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor)


def test_full_joint_states_are_every_urdf_joint_from_the_kinematics(rig):
    """Names: the URDF's movable joints; positions: the reference geometry's angles
    (test/model/reference.py), phi3 = -(phi1 + phi2); velocities the reference's rates;
    the stamp and frame of the input."""
    params = RobotParams()
    q, qd = np.array([0.75, 0.85, 0.8]), np.array([0.1, -0.05, 0.2])    # m, m/s
    msg = rig.full_state(q, qd)
    movable = [j.name for j in describe(params).movable_joints]
    assert sorted(msg.name) == sorted(movable)
    position = dict(zip(msg.name, msg.position))
    velocity = dict(zip(msg.name, msg.velocity))
    ref = reference.default_robot()
    angles = reference.passive_angles(ref, q)
    rates = reference.passive_rates(ref, q, qd)
    for k, arm in enumerate('abc'):
        assert position[NAMES[k]] == q[k] and velocity[NAMES[k]] == qd[k]
        for role in (0, 1):
            difference = math.remainder(position[f'phi{role + 1}_{arm}'] - angles[k, role],
                                        2 * math.pi)
            assert abs(difference) < 1e-10
            assert velocity[f'phi{role + 1}_{arm}'] == pytest.approx(rates[k, role], abs=1e-9)
        closing = position[f'phi1_{arm}'] + position[f'phi2_{arm}'] + position[f'phi3_{arm}']
        assert abs(math.remainder(closing, 2 * math.pi)) < 1e-12
    # what robot_state_publisher makes of it: the loops close
    description = describe(params)
    poses = link_poses(description, position)
    for closure in description.closures:
        np.testing.assert_allclose(poses[closure.end][:3, 3], (
            poses[closure.platform] @ closure.offset.matrix)[:3, 3], rtol=0, atol=1e-9)


def test_joints_by_name_in_any_order_with_others_ignored(rig):
    msg = rig.full_state([0.9, 0.7, 0.8, 0.01], names=('q_c', 'q_a', 'q_b', 'gripper'))
    position = dict(zip(msg.name, msg.position))
    assert (position['q_a'], position['q_b'], position['q_c']) == (0.7, 0.8, 0.9)
    assert 'gripper' not in position and list(msg.velocity) == []


@pytest.mark.parametrize('names, position, reason', [
    (NAMES, [3.0, 0.8, 0.9], 'out_of_reach'),            # arm c cannot reach
    (NAMES, [0.7, 0.2, 0.2], 'singularity'),             # arm a folded (rho = 0)
    (('q_a', 'q_b'), [0.7, 0.8], 'missing_joint'),
    (NAMES, [0.7, float('nan'), 0.9], 'not_finite'),
])
def test_a_state_the_robot_cannot_take_gives_nothing(rig, names, position, reason):
    rig.send(position, names=names)
    assert rig.quiet()
    assert rig.node.counters.total[reason] == 1
    assert rig.node.counters.total['published'] == 0


def test_the_urdf_is_latched_on_robot_description(rig):
    """A late subscriber (transient local) gets the node's URDF: what describe writes."""
    assert rig.wait(lambda: rig.descriptions)
    expected = urdf_text(describe(RobotParams()), source='the robot parameters of the node')
    assert rig.descriptions[-1].data == expected
    assert ET.fromstring(expected.split('?>', 1)[1]).get('name') == 'isoglide_t3'


def test_a_robot_change_republishes_the_description(rig):
    assert rig.wait(lambda: rig.descriptions)
    result = rig.node.set_parameters([Parameter('platform.mass', value=7.0)])
    assert result[0].successful
    assert rig.wait(lambda: len(rig.descriptions) >= 2)
    assert '<mass value="7.0" />' in rig.descriptions[-1].data


def test_force_arrows_are_scaled_and_coloured_against_the_limits(ros_context, executor):
    rig = Rig(ros_context, executor, publish_period=0.0, arrow_length=0.5)
    stamp = rig.io.get_clock().now().nanoseconds
    rig.feedforward.publish(joint_state(NAMES, stamp, (0.7, 0.8, 0.9), (0.0, 0.0, 0.0),
                                        (12.0, -300.0, 600.0)))
    assert rig.wait(lambda: rig.markers)
    markers = rig.markers[-1].markers
    arrows = [m for m in markers if m.type == Marker.ARROW]
    texts = [m for m in markers if m.type == Marker.TEXT_VIEW_FACING]
    assert len(arrows) == len(texts) == 3
    assert {m.header.frame_id for m in markers} == {'base_link'}
    lengths = [np.array([p.x, p.y, p.z]) for a in arrows for p in a.points]
    np.testing.assert_allclose(lengths[1] - lengths[0], [0.5 * 12.0 / 600.0, 0.0, 0.0])
    np.testing.assert_allclose(lengths[3] - lengths[2], [0.0, -0.25, 0.0])
    np.testing.assert_allclose(lengths[5] - lengths[4], [0.0, 0.0, 0.5])
    np.testing.assert_allclose(lengths[4][2], 0.9)                # at slider c's height
    assert (arrows[2].color.r, arrows[2].color.g) == (1.0, 0.0)   # at the rating: red
    assert texts[1].text == 'F_Ab -300.0 N'


def test_visual_updates_are_throttled_by_publish_period():
    """The policy (description.robot_state): at most one per period, a stamp that goes back
    starts over."""
    state = RobotState(RobotParams(), period_ns=50_000_000)
    assert state.due('tf', 1_000_000_000)
    assert not state.due('tf', 1_040_000_000)
    assert state.due('markers', 1_040_000_000)
    assert state.due('tf', 1_050_000_000)
    assert state.due('tf', 10_000_000)           # back in time: a replay


def test_transforms_are_robot_state_publishers(rig):
    """TransformStamped of each movable joint (parent -> child) at the state: composed they
    give the kernel's body poses (tested in test/description); here the message content."""
    state = rig.node.state
    full = state.full_state(NAMES, [0.7, 0.8, 0.9])
    transforms = state.transforms(full)
    assert len(transforms) == 12 and transforms[0][:2] == ('base_link', 'slider_a')
    msg = transform_message(transforms[1], rig.io.get_clock().now().to_msg())
    assert (msg.header.frame_id, msg.child_frame_id) == ('slider_a', 'link2_a')
    rotation = msg.transform.rotation
    assert rotation.x ** 2 + rotation.y ** 2 + rotation.z ** 2 + rotation.w ** 2 == \
        pytest.approx(1.0, abs=1e-12)
    assert [t[:2] for t in state.static_transforms()] == [('end_a', 'platform')]
    if robot_state_node.TFMessage is None:
        assert rig.node._tf is None       # tf2_msgs absent (this venv): no /tf, a warning


def test_runs_as_a_process_and_stops_on_sigint(node_graph):
    process = node_graph.start('robot_state_node')
    node_graph.wait_for_output('robot_state_node', 'joint_states -> full_joint_states',
                               timeout=30)
    assert node_graph.stop()['robot_state_node'] == 0, process.output()
