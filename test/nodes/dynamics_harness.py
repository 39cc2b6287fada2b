"""The dynamics node's test harness: a test node that publishes setpoints to a fresh
DynamicsNode and collects its feedforward and diagnostics (one process, real messages)."""

import itertools
import os

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from node_helpers import CONFIG, spin_until
from isoglide_ros.nodes.convert import joint_state, time_msg
from isoglide_ros.nodes.dynamics_node import DIAGNOSTIC_NAME, DynamicsNode
from isoglide_ros.model.params import RobotParams

PARAMS = RobotParams.from_yaml(CONFIG)
NAMES = list(PARAMS.joint_names)

_RUNS = itertools.count()


def namespace():
    """A namespace of this test run: other runs may share the ROS domain."""
    return f'/dyn_test_{os.getpid()}_{next(_RUNS)}'


class Harness:
    """A test node: publishes setpoints, collects feedforward and diagnostics."""

    def __init__(self, context, executor, ns, qos=10):
        self.node = Node('dynamics_test', namespace=ns, context=context)
        self.hardware_id = ns + '/dynamics_node'
        self.executor = executor
        self.setpoints = self.node.create_publisher(JointState, 'joint_setpoints', qos)
        self.full = self.node.create_publisher(JointTrajectory, 'joint_setpoints_full', qos)
        self.out = []
        self.diagnostics = []
        self.node.create_subscription(JointState, 'joint_feedforward', self.out.append, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        executor.add_node(self.node)

    def _on_diag(self, msg):
        self.diagnostics += [s for s in msg.status if s.name == DIAGNOSTIC_NAME
                             and s.hardware_id == self.hardware_id]

    def connect(self, publisher):
        assert spin_until(self.executor, lambda: publisher.get_subscription_count() > 0
                          and self.node.count_publishers('joint_feedforward') > 0), \
            'the dynamics node did not connect'
        spin_until(self.executor, lambda: False, timeout=0.2)  # let both sides match

    def send(self, publisher, msg, expect=True, timeout=2.0):
        """Publish one message; return its feedforward, or None if none (as `expect`)."""
        count = len(self.out)
        publisher.publish(msg)
        if expect:
            assert spin_until(self.executor, lambda: len(self.out) > count, timeout), \
                f'no feedforward for {msg}'
            return self.out[-1]
        spin_until(self.executor, lambda: len(self.out) > count, timeout=0.2)
        assert len(self.out) == count, f'unexpected feedforward {self.out[-1]}'
        return None

    def status(self):
        """The next diagnostics status published after now."""
        count = len(self.diagnostics)
        assert spin_until(self.executor, lambda: len(self.diagnostics) > count, 3.0)
        return self.diagnostics[-1]

    def set_parameters(self, parameters, atomically=False):
        client = AsyncParameterClient(self.node, 'dynamics_node')
        assert client.wait_for_services(timeout_sec=5.0)
        call = client.set_parameters_atomically if atomically else client.set_parameters
        future = call(parameters)
        assert spin_until(self.executor, future.done, 5.0)
        return future.result().result if atomically else future.result().results


def qos_parameters(ns, topic, **policies):
    """rclpy's QoS overrides of the dynamics node's `topic` subscription and of its
    joint_feedforward publisher in namespace `ns` (depth=..., reliability=...)."""
    return {f'qos_overrides.{ns}/{name}.{kind}.{policy}': value
            for name, kind in ((topic, 'subscription'), ('joint_feedforward', 'publisher'))
            for policy, value in policies.items()}


def starter(ros_context, executor):
    """start(**parameters) -> Harness connected to a fresh DynamicsNode with those
    parameters over the shipped parameter file (the `start` fixture of conftest.py); `qos`
    is the test's side, `node_qos` ({'depth': 10, ...}) the node's QoS overrides."""
    def make(qos=10, node_qos=None, **parameters):
        parameters.setdefault('diagnostics_period', 0.2)
        ns = namespace()
        source = parameters.get('acceleration_source', 'differentiate')
        topic = 'joint_setpoints' if source == 'differentiate' else 'joint_setpoints_full'
        parameters.update(qos_parameters(ns, topic, **(node_qos or {})))
        node = DynamicsNode(context=ros_context, namespace=ns,
                            cli_args=['--ros-args', '--params-file', CONFIG],
                            parameter_overrides=[Parameter(k, value=v)
                                                 for k, v in parameters.items()])
        executor.add_node(node)
        harness = Harness(ros_context, executor, ns, qos)
        harness.connect(harness.setpoints if source == 'differentiate' else harness.full)
        harness.dynamics = node
        return harness
    return make


def setpoint(stamp, q, qd, names=NAMES, order=(0, 1, 2)):
    """A JointState with joints listed in `order` (indices into a, b, c)."""
    return joint_state([names[i] for i in order], stamp, [q[i] for i in order],
                       [qd[i] for i in order])


def full_setpoint(stamp, q, qd, qdd, names=NAMES, order=(0, 1, 2), offset=0):
    msg = JointTrajectory()
    msg.header.stamp = time_msg(stamp)
    msg.joint_names = [names[i] for i in order]
    point = JointTrajectoryPoint(positions=[float(q[i]) for i in order],
                                 velocities=[float(qd[i]) for i in order],
                                 accelerations=[float(qdd[i]) for i in order])
    point.time_from_start.nanosec = offset
    msg.points = [point]
    return msg
