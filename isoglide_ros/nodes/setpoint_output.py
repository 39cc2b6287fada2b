"""The trajectory node's outputs of one setpoint: ``joint_setpoints`` (JointState: position,
velocity), ``joint_setpoints_full`` (a one-point JointTrajectory with accelerations), and
with ``publish_feedforward`` its forces on ``joint_feedforward``."""

from typing import Any
from collections.abc import Sequence

from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.io.cdr import JointStateWriter, SetpointTrajectoryWriter
from isoglide_ros.nodes.feedforward_output import FeedforwardOutput
from isoglide_ros.nodes.lifecycle import publisher
from isoglide_ros.nodes.parameters import qos_overrides, qos_parameters

DEPTH = 1000   # a reliable reader may stall 1 s at 1 kHz and lose nothing


class SetpointOutput:
    """Publishes each setpoint on the outputs that have a subscriber, written as the bytes
    DDS carries (io.cdr: rclpy's messages and serializer cost more); their QoS may be
    overridden by parameters (qos_overrides./joint_setpoints.publisher.depth, ...).

    Attributes:
        feedforward: the FeedforwardOutput, or None without publish_feedforward.
    """

    def __init__(self, node: Node, feedforward: FeedforwardOutput | None) -> None:
        with qos_parameters(node, 'joint_setpoints'):
            self._setpoints = publisher(node, JointState, 'joint_setpoints', DEPTH,
                                                    qos_overriding_options=qos_overrides())
        with qos_parameters(node, 'joint_setpoints_full'):
            self._full = publisher(node, JointTrajectory, 'joint_setpoints_full', DEPTH,
                                               qos_overriding_options=qos_overrides())
        self.feedforward = feedforward
        self._writers: Any = None   # (names, JointState writer, JointTrajectory writer)

    def send(self, names: Sequence[str], t: int, q: Any, qd: Any, qdd: Any) -> bool:
        """Publish the setpoint of planned time t [ns] ((3,) arrays in the order of
        `names`); whether its force was published (always False without feedforward)."""
        if self._writers is None or self._writers[0] is not names:
            self._writers = (names, JointStateWriter(names, effort=False),
                             SetpointTrajectoryWriter(names))
        _, setpoint, full = self._writers
        sec, nanosec = divmod(t, NS_PER_S)
        q, qd, qdd = q.tolist(), qd.tolist(), qdd.tolist()
        if self._setpoints.get_subscription_count():
            self._setpoints.publish(setpoint.write(sec, nanosec, q, qd))
        if self._full.get_subscription_count():
            self._full.publish(full.write(sec, nanosec, q, qd, qdd))
        return self.feedforward is not None and self.feedforward.send(t, q, qd, qdd)


__all__ = ['DEPTH', 'SetpointOutput']
