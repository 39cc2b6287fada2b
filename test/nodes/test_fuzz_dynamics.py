"""Fuzz the dynamics node, a real process, with thousands of random setpoint messages.

Random joint names and field lengths, NaN, inf, huge values, unreachable and near-singular
poses, zero, repeated and backward stamps, on both inputs (JointState with the
`differentiate` source, JointTrajectory with the `trajectory` source). The node must never
crash (alive and answering at the end, exit 0 on SIGINT, no traceback), never publish NaN
or inf, and never publish a force for a pose that is out of reach or within the singularity
margin (every published pose is checked with the model). Bounded: a few seconds per input.
"""

import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from node_helpers import CONFIG, spin_until
from isoglide_ros.errors import WorkspaceError
from isoglide_ros.model.kinematics import passive_angles
from isoglide_ros.nodes.convert import joint_state, time_msg
from isoglide_ros.nodes.dynamics_node import DIAGNOSTIC_NAME
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

PARAMS = RobotParams.from_yaml(CONFIG)
NAMES = list(PARAMS.joint_names)
MESSAGES = 2500            # per input
BURST = 25                 # messages between two spins of the recorder
RATE = 1500.0              # messages per second
SEED = 515
EPOCH = 1_700_000_000 * 10**9   # ns
INT32_MAX = 2**31 - 1
SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e154, 1e-308, 0.0, -0.0)
Q_SINGULAR = (0.4, 0.5, 1.4227)   # m: arm a stretched, |sin phi2| = 0.081 < 0.1
Q_OUT = (0.4, 0.5, 1.43)          # m: arm a cannot reach


class Fuzzer:
    """Random setpoints: about a third well-formed and reachable, the rest anything."""

    def __init__(self, rng):
        self.rng = rng
        self.stamp = EPOCH

    def names(self):
        r = self.rng.random()
        if r < 0.6:
            return list(NAMES)
        if r < 0.75:
            return list(self.rng.permutation(NAMES))
        pool = NAMES + ['x', '', 'q_a ', 'Q_A', 'q_d', 'ä' * 40]
        return [str(n) for n in self.rng.choice(pool, size=self.rng.integers(0, 6))]

    def value(self, kind):
        r = self.rng.random()
        if r < 0.1:
            return float(self.rng.choice(SPECIAL))
        if r < 0.15:
            return float(self.rng.uniform(-1e6, 1e6))
        if kind == 'position':
            return float(self.rng.uniform(0.2, 1.5))
        return float(self.rng.normal(0.0, 0.3))

    def field(self, kind, count, good):
        if good:
            return [float(v) for v in self.rng.normal(0.0, 0.05, count)] \
                if kind != 'position' else self.pose()
        length = count if self.rng.random() < 0.7 else int(self.rng.integers(0, 6))
        return [self.value(kind) for _ in range(length)]

    def pose(self):
        r = self.rng.random()
        if r < 0.1:
            return list(Q_SINGULAR)
        if r < 0.2:
            return list(Q_OUT)
        return [float(v) for v in np.add(P1, self.rng.uniform(-0.3, 0.3, 3))]

    def next_stamp(self):
        r = self.rng.random()
        if r < 0.05:
            return 0                                   # zero: the receive time stands in
        if r < 0.10:
            return self.stamp                          # repeated
        if r < 0.15:
            self.stamp -= int(self.rng.integers(1, 10**9))   # backward
            return max(self.stamp, 1)
        if r < 0.17:
            return INT32_MAX * 10**9                   # the largest sec
        self.stamp += int(self.rng.integers(1, 5 * 10**6))
        return self.stamp

    def joint_state(self):
        good = self.rng.random() < 0.35
        names = list(NAMES) if good else self.names()
        msg = JointState()
        msg.header.stamp = time_msg(self.next_stamp())
        msg.name = names
        msg.position = self.field('position', len(names), good)
        msg.velocity = self.field('velocity', len(names), good)
        msg.effort = self.field('effort', len(names), False) if self.rng.random() < 0.3 else []
        return msg

    def trajectory(self):
        good = self.rng.random() < 0.35
        names = list(NAMES) if good else self.names()
        msg = JointTrajectory()
        msg.header.stamp = time_msg(self.next_stamp())
        msg.joint_names = names
        count = 1 if good or self.rng.random() < 0.7 else int(self.rng.integers(0, 4))
        for _ in range(count):
            point = JointTrajectoryPoint()
            point.positions = self.field('position', len(names), good)
            point.velocities = self.field('velocity', len(names), good)
            point.accelerations = self.field('acceleration', len(names), good)
            r = self.rng.random()
            point.time_from_start = Duration(
                sec=int(self.rng.choice([0, 0, 1, -1, INT32_MAX, -INT32_MAX - 1]))
                if r < 0.3 else 0, nanosec=int(self.rng.integers(0, 10**9)))
            msg.points.append(point)
        return msg


def checked(msg):
    """Why a published feedforward is wrong, or None."""
    values = list(msg.position) + list(msg.velocity) + list(msg.effort)
    if list(msg.name) != NAMES or not len(msg.position) == len(msg.velocity) == len(
            msg.effort) == 3:
        return f'malformed: names {list(msg.name)}, lengths {len(msg.position)}, ' \
               f'{len(msg.velocity)}, {len(msg.effort)}'
    if not all(map(math.isfinite, values)):
        return f'not finite: {values}'
    try:
        passive_angles(PARAMS, np.array(msg.position))
    except WorkspaceError as error:
        return f'force for a refused pose: {error}'
    if any(abs(f) > limit for f, limit in zip(msg.effort, PARAMS.force_limits)):
        return f'effort {list(msg.effort)} beyond the drives\' force_limit'
    if any(abs(v) > limit for v, limit in zip(msg.velocity, PARAMS.velocity_limits)):
        return f'force for a velocity {list(msg.velocity)} beyond the drives\' velocity_limit'
    return None


@pytest.mark.parametrize('source', ['differentiate', 'trajectory'])
def test_random_setpoints_never_break_the_node(ros_context, executor, node_graph, source):
    rng = np.random.default_rng(SEED)
    fuzzer = Fuzzer(rng)
    rig = Node('fuzzer', context=ros_context)
    if source == 'differentiate':
        pub = rig.create_publisher(JointState, 'joint_setpoints', QoSProfile(depth=1000))
        make = fuzzer.joint_state
    else:
        pub = rig.create_publisher(JointTrajectory, 'joint_setpoints_full',
                                   QoSProfile(depth=1000))
        make = fuzzer.trajectory
    out = []
    rig.create_subscription(JointState, 'joint_feedforward', out.append, QoSProfile(depth=1000))
    status = []
    rig.create_subscription(DiagnosticArray, '/diagnostics', lambda m: status.extend(
        s for s in m.status if s.name == DIAGNOSTIC_NAME), 10)
    executor.add_node(rig)
    node = node_graph.start('dynamics_node', overrides={'acceleration_source': source})
    node_graph.wait_for_publishers(['joint_feedforward'], timeout=20.0, node=rig)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 20.0), node.output()
    spin_until(executor, lambda: False, timeout=0.3)
    start = time.monotonic()
    for i in range(MESSAGES):
        pub.publish(make())
        if i % BURST == BURST - 1:   # paced: a reader that falls behind would drop some
            spin_until(executor, lambda: time.monotonic() >= start + i / RATE, 1.0)
    # it is alive and still answers: a well-formed stream gets its forces
    done = len(out)
    for k in range(5):
        stamp = EPOCH + 10**12 * 10 + k * 10**6
        if source == 'differentiate':
            pub.publish(joint_state(NAMES, stamp, P1, (0.0, 0.0, 0.0)))
        else:
            msg = JointTrajectory(joint_names=NAMES)
            msg.header.stamp = time_msg(stamp)
            msg.points = [JointTrajectoryPoint(positions=list(P1), velocities=[0.0] * 3,
                                               accelerations=[0.0] * 3)]
            pub.publish(msg)
        executor.spin_once(timeout_sec=0.002)
    answered = spin_until(executor, lambda: any(
        list(m.position) == list(P1) for m in out[done:]), 10.0)
    spin_until(executor, lambda: status and int(_value(status[-1], 'received'))
               >= MESSAGES + 5, 5.0)
    alive = node.alive()
    code = node_graph.stop()['dynamics_node']
    output = node.output()
    assert alive, f'the dynamics node died:\n{output[-3000:]}'
    assert answered, f'no force for a good setpoint after the fuzz:\n{output[-3000:]}'
    assert code == 0, output[-3000:]
    assert 'Traceback' not in output, output[-3000:]
    wrong = [(m, why) for m in out if (why := checked(m))]
    assert not wrong, f'{len(wrong)} bad feedforward messages, first: {wrong[0]}'
    received = int(_value(status[-1], 'received'))
    assert received >= 0.9 * MESSAGES, f'the node saw only {received} of {MESSAGES}'
    # which well-formed setpoints get a force depends on how the bursts meet the node (a
    # burst's newest stamp makes those stale_after older stale): here 96-325 forces and
    # 290-460 stale of 2500; together they show the fuzz is not too hostile
    stale = int(_value(status[-1], 'stale (no force, the node behind)'))
    assert len(out) + stale > 300 and len(out) > 30, \
        f'only {len(out)} forces published and {stale} stale: the fuzz is too hostile'
    refused = sum(int(_value(status[-1], f'refused {r}'))
                  for r in ('out_of_reach', 'singularity', 'model_error'))
    assert refused > 50, 'the fuzz hardly reached the model'


def _value(status, key):
    return next(kv.value for kv in status.values if kv.key == key)
