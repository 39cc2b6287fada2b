"""One rclpy node that records what a node graph publishes, light enough for 1-2 kHz streams.

Stamped topics are taken raw: the stamp is read from the CDR header (no deserialization
while recording), the serialized message kept when asked and decoded afterwards. The node
spins rclpy's EventsExecutor and takes every queued message in one wake-up, as the
package's nodes do, so the recorder is never the heaviest process of a run.

    recorder = Recorder('demo_recorder', domain_id=61)
    states = recorder.record('joint_states', JointState)
    recorder.spin_once(0.05)
    ...
    recorder.close()
    states.stamps, states.arrivals, states.messages()

rclpy is imported when a Recorder is made.
"""

import time
from collections.abc import Callable
from typing import Any

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.io.cdr import read_stamp   # no ROS import

DEPTH = 1000   # queue of a recorded topic: seconds of a 1 kHz stream on a starved machine


def stamp_of(raw: bytes) -> int:
    """header.stamp [ns] of a serialized message that starts with a std_msgs/Header
    (JointState, JointTrajectory, ...)."""
    sec, nanosec = read_stamp(raw)
    return sec * NS_PER_S + nanosec


class Track:
    """What a recorded topic brought, in arrival order.

    Attributes:
        msg_type: the message class.
        stamps: header stamps [ns].
        arrivals: arrival times [ns, CLOCK_REALTIME, the clock of the nodes' stamps].
        raw: the serialized messages, or None if not kept.
    """

    def __init__(self, msg_type: Any, keep_raw: bool) -> None:
        self.msg_type = msg_type
        self.stamps: list[int] = []
        self.arrivals: list[int] = []
        self.raw: list[bytes] | None = [] if keep_raw else None

    def __len__(self) -> int:
        return len(self.stamps)

    def messages(self) -> list[Any]:
        """The kept messages, deserialized."""
        from rclpy.serialization import deserialize_message
        if self.raw is None:
            raise ValueError('this track kept no messages (keep_raw=False)')
        return [deserialize_message(raw, self.msg_type) for raw in self.raw]


class Recorder:
    """A node of its own rclpy context on ROS domain `domain_id` (default: the
    environment's), spun by the caller with spin_once().

    Args:
        name: the node's name.
        domain_id: its ROS domain; None: ROS_DOMAIN_ID of this process.
    """

    def __init__(self, name: str, domain_id: int | None = None) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = Node(name, context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.tracks: dict[str, Track] = {}

    def record(self, topic: str, msg_type: Any, keep_raw: bool = True,
               depth: int = DEPTH) -> Track:
        """Record `topic` (a message with a header first) from now on; its Track."""
        from isoglide_ros.nodes.draining import Drain

        track = self.tracks[topic] = Track(msg_type, keep_raw)
        stamps, arrivals, raws, now = track.stamps, track.arrivals, track.raw, time.time_ns
        draining = Drain()

        def take(raw: bytes) -> None:
            arrivals.append(now())
            stamps.append(stamp_of(raw))
            if raws is not None:
                raws.append(raw)

        # then what queued meanwhile: one event may stand for several messages
        def callback(raw: bytes) -> None:
            take(raw)
            for more in draining.take(depth):
                take(more)

        draining.subscription = self.node.create_subscription(msg_type, topic, callback,
                                                              depth, raw=True)
        return track

    def subscribe(self, topic: str, msg_type: Any, callback: Callable[[Any], None],
                  depth: int = 10, latched: bool = False) -> Any:
        """A typed subscription (status, diagnostics: a few messages a second); `latched`:
        transient local, so the last message published before is received too."""
        from rclpy.qos import DurabilityPolicy, QoSProfile
        qos = QoSProfile(depth=depth, durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if latched else DurabilityPolicy.VOLATILE)
        return self.node.create_subscription(msg_type, topic, callback, qos)

    def publisher(self, topic: str, msg_type: Any, depth: int = 10) -> Any:
        """A publisher of the recorder's node (goals, parameters of a test)."""
        return self.node.create_publisher(msg_type, topic, depth)

    def spin_once(self, timeout_sec: float = 0.05) -> None:
        """Run what came in (waiting at most `timeout_sec` for it)."""
        self.executor.spin_once(timeout_sec=timeout_sec)

    def close(self) -> None:
        """Off the executor and shut down. The node itself is left to the process exit:
        destroying a node the EventsExecutor held spins forever (isoglide_ros.nodes.run)."""
        import rclpy
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)
