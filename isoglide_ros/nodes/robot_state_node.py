"""The robot_state node: the active joints in; every joint of the description, its TF, the
description itself and the feedforward forces as arrows out (``ros2 run isoglide_ros
robot_state_node``; doc/description.md).

- ``joint_states`` (sensor_msgs/JointState, the sliders by name, other joints ignored) ->
  ``full_joint_states``: every movable joint of the URDF by its URDF name, the passive ones
  from this package's kinematics, with the input's stamp; remap it to robot_state_publisher's
  ``joint_states``. A state no arm can take gives nothing (counted, warned).
- with ``publish_tf``: the tree's transforms on ``/tf`` (the movable joints, at most once
  per ``publish_period``) and ``/tf_static`` (the platform's fixed joint), as
  robot_state_publisher publishes them, for a graph without one.
- with ``publish_robot_description``: the URDF made from the node's robot parameters (what
  ``describe`` writes) on ``robot_description`` (std_msgs/String, transient local).
- ``joint_feedforward`` (JointState: positions and efforts) -> ``feedforward_markers``
  (visualization_msgs/MarkerArray in base_link): an arrow per slider along its axis, scaled
  and coloured against the drive's force_limit, and its value as text.
"""

from typing import Any

from geometry_msgs.msg import Point, TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.description.robot_state import RobotState, Transform
from isoglide_ros.description.tree import BASE
from isoglide_ros.errors import MessageError, OutOfReachError, StateError, WorkspaceError
from isoglide_ros.nodes.diagnostics import Counters
from isoglide_ros.nodes.parameters import (
    declare_node_parameters, guard_robot, guard_settings, qos_overrides, qos_parameters)
from isoglide_ros.nodes.run import run
from isoglide_ros.reasons import MESSAGE_REASONS, Reason
from isoglide_ros.settings import RobotStateNodeSettings

try:   # tf2_msgs is in every ROS install, but has no PyPI wheel
    from tf2_msgs.msg import TFMessage
except ImportError:   # pragma: no cover (depends on the install)
    TFMessage = None

NAME = 'robot_state_node'
STATE_TOPIC, FULL_TOPIC = 'joint_states', 'full_joint_states'
FEEDFORWARD_TOPIC, MARKER_TOPIC = 'joint_feedforward', 'feedforward_markers'
DESCRIPTION_TOPIC = 'robot_description'
DEPTH = 10
SHAFT, HEAD, HEAD_LENGTH, TEXT = 0.02, 0.045, 0.06, 0.05   # m: arrow and text sizes


def latched() -> QoSProfile:
    """Reliable, transient local, keep last 1: robot_state_publisher's robot_description
    and tf2's /tf_static."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def transform_message(transform: Transform, stamp: Any) -> TransformStamped:
    """A geometry_msgs/TransformStamped of a (parent, child, xyz, xyzw) transform."""
    parent, child, (x, y, z), (qx, qy, qz, qw) = transform
    msg = TransformStamped()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, parent, child
    msg.transform.translation.x, msg.transform.translation.y = x, y
    msg.transform.translation.z = z
    rotation = msg.transform.rotation
    rotation.x, rotation.y, rotation.z, rotation.w = qx, qy, qz, qw
    return msg


class RobotStateNode(Node):
    """Full joint states, TF, the description and force arrows; `kwargs` go to Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        params, self.settings = declare_node_parameters(self, RobotStateNodeSettings,
                                                        kwargs.get('cli_args'))
        s = self.settings
        self.counters = Counters(self.get_logger(), MESSAGE_REASONS + (
            Reason.OUT_OF_REACH, Reason.SINGULARITY, 'received', 'published', 'arrows'))
        self.state = self._robot_state(params)
        with qos_parameters(self, FULL_TOPIC):
            self._full = self.create_publisher(JointState, FULL_TOPIC, DEPTH,
                                               qos_overriding_options=qos_overrides())
        self._markers = self.create_publisher(MarkerArray, MARKER_TOPIC, DEPTH)
        self._description = (self.create_publisher(String, DESCRIPTION_TOPIC, latched())
                             if s.publish_robot_description else None)
        self._tf = self._tf_static = None
        if s.publish_tf and TFMessage is None:
            self.get_logger().warn('tf2_msgs is not installed: no /tf from this node; run '
                                   f'robot_state_publisher on {FULL_TOPIC} instead')
        elif s.publish_tf:
            self._tf = self.create_publisher(TFMessage, '/tf', 100)
            self._tf_static = self.create_publisher(TFMessage, '/tf_static', latched())
        sensor = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
        with qos_parameters(self, STATE_TOPIC):   # best effort: any publisher matches
            self.create_subscription(JointState, STATE_TOPIC, self._on_state, sensor,
                                     qos_overriding_options=qos_overrides())
        self.create_subscription(JointState, FEEDFORWARD_TOPIC, self._on_feedforward, sensor)
        guard_robot(self, self._apply_robot)
        guard_settings(self, RobotStateNodeSettings, self._apply_settings)
        self._publish_latched()
        self.get_logger().info(
            f'{STATE_TOPIC} -> {FULL_TOPIC} ({len(self.state.names)} joints), '
            f'{FEEDFORWARD_TOPIC} -> {MARKER_TOPIC}; /tf {"on" if self._tf else "off"}, '
            f'{DESCRIPTION_TOPIC} {"on" if self._description else "off"}')

    def _robot_state(self, params: Any) -> RobotState:
        return RobotState(params, self.settings.arrow_length,
                          round(self.settings.publish_period * NS_PER_S))

    def _apply_robot(self, params: Any) -> None:
        self.state = self._robot_state(params)
        self._publish_latched()

    def _apply_settings(self, settings: RobotStateNodeSettings) -> None:
        self.settings = settings
        self.state.arrow_length = settings.arrow_length
        self.state.period_ns = round(settings.publish_period * NS_PER_S)

    def _publish_latched(self) -> None:
        """The description and the fixed joints' transforms (again after a robot change)."""
        if self._description is not None:
            self._description.publish(String(data=self.state.urdf))
        if self._tf_static is not None:
            stamp = self.get_clock().now().to_msg()
            self._tf_static.publish(TFMessage(transforms=[
                transform_message(t, stamp) for t in self.state.static_transforms()]))

    def _stamp(self, msg: JointState) -> tuple[Any, int]:
        """The message's stamp (the receive time for a zero stamp), and in ns."""
        stamp = msg.header.stamp
        if stamp.sec == 0 and stamp.nanosec == 0:
            stamp = self.get_clock().now().to_msg()
        return stamp, stamp.sec * NS_PER_S + stamp.nanosec

    def _on_state(self, msg: JointState) -> None:
        self.counters.count('received')
        try:
            full = self.state.full_state(msg.name, msg.position, msg.velocity)
        except MessageError as error:
            return self.counters.problem(error.reason, f'joint state dropped: {error}')
        except WorkspaceError as error:
            reason = Reason.OUT_OF_REACH if isinstance(error, OutOfReachError) else \
                Reason.SINGULARITY
            return self.counters.problem(reason, f'no full joint state: {error}')
        except StateError as error:
            return self.counters.problem(Reason.NOT_FINITE, f'joint state dropped: {error}')
        stamp, ns = self._stamp(msg)
        out = JointState(name=list(full.names), position=full.positions,
                         velocity=full.velocities)
        out.header.stamp, out.header.frame_id = stamp, msg.header.frame_id
        self._full.publish(out)
        self.counters.count('published')
        if self._tf is not None and self.state.due('tf', ns):
            self._tf.publish(TFMessage(transforms=[
                transform_message(t, stamp) for t in self.state.transforms(full)]))

    def _on_feedforward(self, msg: JointState) -> None:
        stamp, ns = self._stamp(msg)
        try:
            arrows = self.state.arrows(msg.name, msg.position, msg.effort)
        except (MessageError, StateError) as error:
            reason = getattr(error, 'reason', Reason.NOT_FINITE)
            return self.counters.problem(reason, f'no force arrows: {error}')
        if not self.state.due('markers', ns):
            return
        markers = MarkerArray()
        for k, arrow in enumerate(arrows):
            for kind in (Marker.ARROW, Marker.TEXT_VIEW_FACING):
                marker = Marker(ns='feedforward', type=kind, action=Marker.ADD)
                marker.header.stamp, marker.header.frame_id = stamp, BASE
                marker.color.r, marker.color.g, marker.color.b, marker.color.a = arrow.rgba
                if kind == Marker.ARROW:
                    marker.id = k
                    marker.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                                     for p in (arrow.start, arrow.end)]
                    marker.scale.x, marker.scale.y, marker.scale.z = SHAFT, HEAD, HEAD_LENGTH
                else:
                    marker.id = len(arrows) + k
                    marker.text, marker.scale.z = arrow.label, TEXT
                    x, y, z = (float(v) for v in arrow.end)
                    marker.pose.position = Point(x=x, y=y, z=z + TEXT)
                    marker.pose.orientation.w = 1.0
                markers.markers.append(marker)
        self._markers.publish(markers)
        self.counters.count('arrows')


def main() -> None:
    run(RobotStateNode)


if __name__ == '__main__':
    main()
