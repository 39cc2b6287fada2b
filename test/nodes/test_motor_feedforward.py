"""motor_feedforward and cia402_offsets (issue 20): the dynamics node on the ball-screw
robot publishes, for each setpoint, the motor side of its command and the drive's CiA 402
integers, stamped as joint_feedforward (one state_command call: doc/drives.md)."""

import math
import os

import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from dynamics_harness import Harness, full_setpoint, namespace
from node_helpers import REPO, spin_until
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.params import RobotParams
from isoglide_ros.nodes.convert import stamp_ns
from isoglide_ros.nodes.dynamics_node import DynamicsNode

BALLSCREW = os.path.join(REPO, 'config', 'isoglide_t3_ballscrew.yaml')
K = 2 * math.pi / 0.01             # rad/m: 10 mm lead, 1:1
NS = 1_000_000_000


def test_motor_feedforward_and_cia402_offsets(ros_context, executor):
    ns = namespace()
    node = DynamicsNode(context=ros_context, namespace=ns,
                        cli_args=['--ros-args', '--params-file', BALLSCREW],
                        parameter_overrides=[Parameter('acceleration_source', value='trajectory'),
                                             Parameter('publish_cia402_offsets', value=True)])
    executor.add_node(node)
    h = Harness(ros_context, executor, ns)
    motor, offsets = [], []
    h.node.create_subscription(JointState, 'motor_feedforward', motor.append, 10)
    h.node.create_subscription(JointState, 'cia402_offsets', offsets.append, 10)
    h.connect(h.full)
    assert spin_until(executor, lambda: h.node.count_publishers('cia402_offsets') > 0)
    params = RobotParams.from_yaml(BALLSCREW)
    q, qd, qdd = np.array([0.7, 0.8, 0.9]), np.array([0.5, -0.3, 0.2]), np.array([5.0, 2, -3])
    ff = h.send(h.full, full_setpoint(3 * NS + 7, q, qd, qdd))
    assert spin_until(executor, lambda: motor and offsets, 2.0)
    force = drive_forces(params, q, qd, qdd)
    # the motor drives on every axis here (F qd > 0 or < 0 per axis, 500 bands from rest)
    e = np.where(force * qd > 0, 1 / 0.9, 0.8)
    torque = 1e-4 * K * qdd + force * e / K
    m = motor[-1]
    assert stamp_ns(m.header.stamp) == stamp_ns(ff.header.stamp) == 3 * NS + 7
    assert list(m.name) == list(ff.name)
    np.testing.assert_allclose(m.position, K * q, rtol=1e-15)
    np.testing.assert_allclose(m.velocity, K * qd, rtol=1e-15)
    np.testing.assert_allclose(m.effort, torque, rtol=1e-12)
    np.testing.assert_allclose(ff.effort, K * torque, rtol=1e-12)   # k T, SimpleTransmission
    o = offsets[-1]
    assert stamp_ns(o.header.stamp) == 3 * NS + 7 and list(o.position) == []
    assert list(o.effort) == [float(round(1000 * t / 1.27)) for t in torque]
    # increments/s of a 2^23 encoder: k qd / (2 pi) revolutions per second
    assert list(o.velocity) == [float(round(K * v / (2 * math.pi) * 2 ** 23)) for v in qd]
