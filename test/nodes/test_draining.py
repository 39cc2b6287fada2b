"""nodes/draining.py under rclpy's EventsExecutor (what `ros2 run` spins): rclpy 7.1.6's
EventsExecutor fails on a subscription callback that takes its message info, so the
callback takes the message alone; gaps are counted from the drained messages' numbers."""

import time

from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from isoglide_ros.nodes import draining


class _OnePublisher:
    def get_publisher_count(self):
        return 1


def _info(sequence):
    return {'publication_sequence_number': sequence}


def test_gaps_are_counted_around_messages_of_unknown_number():
    lost = []
    drain = draining.Drain(lost.append)
    drain.subscription = _OnePublisher()
    drain.note(_info(1))
    drain.delivered()              # number 2, delivered by the executor without its info
    drain.note(_info(3))
    assert lost == []
    drain.delivered()              # 4 delivered, 5..9 lost, 10 drained
    drain.note(_info(10))
    assert lost == [5]


def test_a_draining_subscription_runs_under_the_events_executor(ros_context):
    node = Node('draining_test', context=ros_context)
    got, lost = [], []
    draining.create_draining_subscription(node, JointState, 'draining_test', got.extend, 50,
                                          batch=True, on_lost=lost.append)
    pub = node.create_publisher(JointState, 'draining_test', 50)
    executor = EventsExecutor(context=ros_context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 5
        while not pub.get_subscription_count() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for k in range(20):        # a backlog: one delivered, the rest drained
            pub.publish(JointState(name=['a'], position=[float(k)]))
        deadline = time.monotonic() + 5
        while len(got) < 20 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
        executor.shutdown()
    assert [m.position[0] for m in got] == [float(k) for k in range(20)]
    assert lost == []
