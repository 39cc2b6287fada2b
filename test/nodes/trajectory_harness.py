"""The trajectory node's test harness: a test node that sends goals and records the
setpoint streams and the status of a TrajectoryNode (one process, real messages)."""

import os
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from node_helpers import CONFIG, spin_until
from isoglide_ros.nodes.convert import stamp_ns
from isoglide_ros.nodes.trajectory_node import TrajectoryNode
from isoglide_ros.model.params import RobotParams

PARAMS = RobotParams.from_yaml(CONFIG)
NAMES = list(PARAMS.joint_names)
P1, P2 = np.array([0.7, 0.8, 0.9]), np.array([0.95, 1.05, 0.65])
ZERO = np.zeros(3)
NS = 1_000_000_000
# Every node of these tests lives in a namespace of this process as well as on its claimed
# domain (node_helpers): a node left by an earlier test of this process is not heard.
NAMESPACE = f'/trajectory_test_{os.getpid()}'
STATUS = f'{NAMESPACE}/trajectory_node/status'
# Limits that let the paper's stroke run in about half a second (short tests).
FAST = dict(max_velocity=[1.0, 1.0, 1.0], max_acceleration=[10.0, 10.0, 10.0],
            max_jerk=[100.0, 100.0, 100.0], duration=0.5)
Q_SINGULAR = [0.4, 0.5, 1.4227]   # m: arm a stretched, |sin phi2| = 0.081 < 0.1


class Harness:
    """A test node: sends goals, records the setpoint streams and the status."""

    def __init__(self, context, executor):
        self.node = Node('trajectory_test', namespace=NAMESPACE, context=context)
        self.executor = executor
        self.states, self.arrivals, self.fulls, self.statuses = [], [], [], []
        self.node.create_subscription(JointState, 'joint_setpoints', self._on_state, 100)
        self.node.create_subscription(JointTrajectory, 'joint_setpoints_full',
                                      self.fulls.append, 100)
        self.node.create_subscription(
            DiagnosticStatus, STATUS, self.statuses.append,
            QoSProfile(depth=20, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.joint_goal = self.node.create_publisher(JointState, 'joint_goal', 10)
        self.cartesian_goal = self.node.create_publisher(PointStamped, 'cartesian_goal', 10)
        executor.add_node(self.node)

    def _on_state(self, msg):
        self.states.append(msg)
        self.arrivals.append(time.monotonic())

    def spin(self, seconds):
        spin_until(self.executor, lambda: False, timeout=seconds)

    def wait(self, predicate, what, timeout=10.0):
        assert spin_until(self.executor, predicate, timeout), f'timed out waiting for {what}'

    def status(self, key='state'):
        if not self.statuses:
            return None
        if key == 'state':
            return self.statuses[-1].message
        return {v.key: v.value for v in self.statuses[-1].values}[key]

    def wait_status(self, state, after=None, key='state', timeout=10.0):
        """Wait for a status with `key` == `state` published after status number `after`."""
        after = len(self.statuses) if after is None else after
        self.wait(lambda: any({v.key: v.value for v in s.values}[key] == state
                              for s in self.statuses[after:]), f'{key} {state!r}', timeout)
        return next(s for s in self.statuses[after:]
                    if {v.key: v.value for v in s.values}[key] == state)

    def connect(self):
        self.wait(lambda: len(self.states) > 2 and self.joint_goal.get_subscription_count()
                  and self.cartesian_goal.get_subscription_count(), 'the trajectory node')

    def send_joint_goal(self, names, positions):
        self.joint_goal.publish(JointState(name=list(names), position=list(positions)))

    def send_cartesian_goal(self, point):
        msg = PointStamped()
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in point)
        self.cartesian_goal.publish(msg)

    def stream(self, since=0):
        """Stamps [ns] (N,), q, qd (N, 3) of joint_setpoints from message number `since`."""
        msgs = self.states[since:]
        for m in msgs:
            assert list(m.name) == NAMES
        return (np.array([stamp_ns(m.header.stamp) for m in msgs]),
                np.array([m.position for m in msgs]), np.array([m.velocity for m in msgs]))

    def full_stream(self):
        """Stamps [ns], q, qd, qdd of joint_setpoints_full."""
        for m in self.fulls:
            assert list(m.joint_names) == NAMES and len(m.points) == 1
            assert m.points[0].time_from_start.sec == m.points[0].time_from_start.nanosec == 0
        return (np.array([stamp_ns(m.header.stamp) for m in self.fulls]),
                *(np.array([getattr(m.points[0], f) for m in self.fulls])
                  for f in ('positions', 'velocities', 'accelerations')))


# a trajectory node alone, no robot: it starts at initial_position (P1) and, as before the
# measured start, runs the paper's move once (P2) unless a test gives other goals
STANDALONE = {'start_from': 'initial_position', 'state_timeout': 0.0, 'goals': list(P2)}


def trajectory_starter(ros_context, executor):
    """start(**parameters) -> (Harness, TrajectoryNode) on the shared parameter file,
    standalone (STANDALONE, overridden by `parameters`)."""
    def make(**parameters):
        parameters = {**STANDALONE, **parameters}
        harness = Harness(ros_context, executor)
        node = TrajectoryNode(
            context=ros_context, namespace=NAMESPACE,
            cli_args=['--ros-args', '--params-file', CONFIG],
            parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
        executor.add_node(node)
        harness.connect()
        return harness, node
    return make


def paper_profile(t, duration):
    """q, qd, qdd of q1 + dq (10 s^3 - 15 s^4 + 6 s^5), s = t / T, at times t (N,)."""
    s = np.clip(t / duration, 0.0, 1.0)[:, None]
    dq = P2 - P1
    return (P1 + dq * (10 * s**3 - 15 * s**4 + 6 * s**5),
            dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
            dq * (60 * s - 180 * s**2 + 120 * s**3) / duration**2)
