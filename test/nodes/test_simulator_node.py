"""The simulator node with real messages: braked start, commands in, joint_states out,
refusal of bad states and bad commands, parameters, the node's clock, a real process."""

import itertools
import math
import os
import re

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from node_helpers import spin_until
from isoglide_ros.model.dynamics import gravity_forces
from isoglide_ros.errors import ParameterError
from isoglide_ros.model.kinematics import passive_angles
from isoglide_ros.nodes.convert import joint_state, stamp_ns
from isoglide_ros.nodes.simulator_node import SimulatorNode
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

NAMES = ('q_a', 'q_b', 'q_c')
RUNS = itertools.count()
PARAMS = RobotParams()


class Rig:
    """The simulator, a command publisher and a joint_states recorder on one executor."""

    def __init__(self, ros_context, executor, **overrides):
        # a namespace of its own: a node of an earlier test, or of another run, on the same
        # topics would count as a second publisher (queue drops are counted with one only)
        namespace = f'/sim_test_{os.getpid()}_{next(RUNS)}'
        self.sim = SimulatorNode(context=ros_context, namespace=namespace,
                                 parameter_overrides=[
                                     Parameter(k, value=v) for k, v in overrides.items()])
        self.io = Node('rig', namespace=namespace, context=ros_context)
        self.pub = self.io.create_publisher(JointState, 'joint_feedforward', 10)
        self.states = []
        self.io.create_subscription(JointState, 'joint_states', self.states.append, 10)
        self.executor = executor
        executor.add_node(self.sim)
        executor.add_node(self.io)
        assert self.wait(lambda: self.states), 'no joint_states'

    def wait(self, predicate, timeout=5.0):
        return spin_until(self.executor, predicate, timeout)

    def command(self, position, velocity=(0.0, 0.0, 0.0), effort=(0.0, 0.0, 0.0),
                names=NAMES):
        stamp = self.io.get_clock().now().nanoseconds
        self.pub.publish(joint_state(names, stamp, position, velocity, effort))

    def settle(self, seconds):
        """Spin for `seconds`, then return the last joint_states as (q, qd, effort)."""
        count = len(self.states)
        self.wait(lambda: False, timeout=seconds)
        assert len(self.states) > count, 'joint_states stopped'
        last = self.states[-1]
        assert list(last.name) == list(NAMES)
        return np.array(last.position), np.array(last.velocity), np.array(last.effort)


@pytest.fixture
def rig(ros_context, executor):
    return Rig(ros_context, executor)


def test_braked_until_the_first_command(rig):
    q, qd, effort = rig.settle(0.3)
    np.testing.assert_array_equal(q, P1)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(effort, 0.0)


def test_command_moves_the_robot(rig):
    hold = gravity_forces(PARAMS, np.array(P1))
    goal = np.add(P1, (0.01, -0.01, 0.0))
    rig.command(goal, effort=hold)
    q, qd, effort = rig.settle(1.5)   # Kp 2000, Kd 200 on ~20 kg: settles in ~0.5 s
    np.testing.assert_allclose(q[:2], goal[:2], atol=1e-3)
    assert abs(q[2] - P1[2]) < 1e-3   # the feedforward holds it against gravity
    # effort is the applied drive force: the PD plus the feedforward, near `hold` at rest
    np.testing.assert_allclose(effort, hold, atol=3.0)
    stamps = [stamp_ns(m.header.stamp) for m in rig.states[-50:]]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'stamps must increase'


def test_feedforward_off_leaves_gravity_to_the_pd(ros_context, executor):
    rig = Rig(ros_context, executor, feedforward=False)
    rig.command(P1, effort=gravity_forces(PARAMS, np.array(P1)))
    q, _, effort = rig.settle(1.5)
    sag = P1[2] - q[2]
    assert 0.08 < sag < 0.16, f'sag {sag} m'   # about F_Ac / Kp = 250 / 2000 m
    assert effort[2] == pytest.approx(2000.0 * sag, rel=0.05)


def test_force_limit_saturates(ros_context, executor):
    rig = Rig(ros_context, executor, **{'arm_c.drive.force_limit': 200.0})   # the robot's
    rig.command(P1, effort=gravity_forces(PARAMS, np.array(P1)))   # F_Ac ~ 250 N wanted
    q, _, effort = rig.settle(0.5)
    assert effort[2] == pytest.approx(200.0)
    assert q[2] < P1[2] - 0.01


def test_stops_before_a_bad_state_and_restarts(ros_context, executor):
    rig = Rig(ros_context, executor, kp=[0.0] * 3, kd=[0.0] * 3)
    rig.command(P1)   # no force at all: it falls out of the workspace
    assert rig.wait(lambda: rig.sim.simulation.fault, timeout=5.0), 'no fault'
    assert 'refused the step' in rig.sim.simulation.fault
    q, qd, effort = rig.settle(0.2)
    passive_angles(PARAMS, q)   # the last published pose is a good one
    assert np.linalg.norm(q - P1) > 0.05
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(effort, 0.0)
    frozen = q
    q, _, _ = rig.settle(0.2)
    np.testing.assert_array_equal(q, frozen)   # stopped: no more steps
    # setting initial_position resets: braked at the new position until the next command
    start = [0.75, 0.85, 0.85]
    result = rig.sim.set_parameters([Parameter('initial_position', value=start)])
    assert result[0].successful, result[0].reason
    assert not rig.sim.simulation.fault
    q, _, _ = rig.settle(0.2)
    np.testing.assert_array_equal(q, start)


@pytest.mark.parametrize('names, position, effort', [
    (NAMES, (0.72, math.nan, 0.9), (0.0, 0.0, 0.0)),
    (NAMES, (0.72, 0.8, 0.9), (0.0, math.inf, 0.0)),
    (('x', 'q_b', 'q_c'), (0.72, 0.8, 0.9), (0.0, 0.0, 0.0)),
    (NAMES, (0.72, 0.8), (0.0, 0.0, 0.0)),
    (NAMES, (0.72, 0.8, 0.9), ()),
])
def test_bad_commands_are_dropped(rig, names, position, effort):
    rig.command(position, effort=effort, names=names)
    assert rig.wait(lambda: rig.sim.counts['dropped'] == 1)
    q, _, _ = rig.settle(0.2)
    np.testing.assert_array_equal(q, P1)   # still braked
    assert rig.sim.simulation.command_in_force is None


@pytest.mark.parametrize('name, value, reason', [
    ('kp', [1.0, -1.0, 1.0], 'kp: every value must be >= 0'),
    ('arm_b.drive.force_limit', 0.0, r'arm_b\.drive\.force_limit: must be > 0'),
    ('kd', [1.0, 1.0], 'kd: expected an array of 3 numbers'),
    ('initial_position', [3.0, 3.0, 3.0], 'initial_position: .*out of reach'),
])
def test_bad_parameters_are_refused(rig, name, value, reason):
    before = rig.sim.get_parameter(name).value
    result = rig.sim.set_parameters([Parameter(name, value=value)])
    assert not result[0].successful
    assert re.search(reason, result[0].reason), result[0].reason
    assert np.array_equal(rig.sim.get_parameter(name).value, before)


def test_gains_change_at_runtime(rig):
    result = rig.sim.set_parameters([Parameter('kp', value=[100.0, 200.0, 300.0]),
                                     Parameter('feedforward', value=False)])
    assert result[0].successful, result[0].reason
    assert rig.sim.simulation.simulator.drive.kp == (100.0, 200.0, 300.0)
    assert rig.sim.simulation.simulator.drive.feedforward is False


@pytest.mark.parametrize('overrides, match', [
    ({'publish_rate': 3000.0}, 'publish_rate: must be <= rate'),
    ({'initial_position': [3.0, 3.0, 3.0]}, 'initial_position'),
    ({'kp': [1.0, 2.0]}, 'kp'),
])
def test_refuses_to_start_with_bad_parameters(ros_context, overrides, match):
    with pytest.raises(ParameterError, match=match):
        SimulatorNode(context=ros_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])


def test_stamps_follow_the_node_clock(ros_context, executor):
    """With use_sim_time, joint_states is stamped on /clock's time."""
    rig_clock = Node('clock_source', context=ros_context)
    clock_pub = rig_clock.create_publisher(Clock, '/clock', 10)
    executor.add_node(rig_clock)
    base = 1_000 * 1_000_000_000   # ns: t = 1000 s, far from the wall clock
    ticks = [0]

    def tick():
        ticks[0] += 1
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(base + ticks[0] * 1_000_000, 1_000_000_000)
        clock_pub.publish(msg)
    rig_clock.create_timer(0.001, tick)
    rig = Rig(ros_context, executor, use_sim_time=True)
    rig.command(P1, effort=gravity_forces(PARAMS, np.array(P1)))
    rig.settle(0.5)
    stamp = stamp_ns(rig.states[-1].header.stamp)
    assert base <= stamp < base + 10 * 1_000_000_000


def test_runs_as_a_process_and_stops_on_sigint(ros_context, executor, node_graph):
    listener = Node('listener', context=ros_context)
    states = []
    listener.create_subscription(JointState, 'joint_states', states.append, 10)
    executor.add_node(listener)
    node = node_graph.start('simulator_node')
    assert spin_until(executor, lambda: len(states) > 10, timeout=15.0), node.output()
    code = node_graph.stop()['simulator_node']
    output = node.output()
    assert code == 0, output
    assert 'braked until the first joint_feedforward' in output
    np.testing.assert_array_equal(states[-1].position, P1)


def test_a_command_takes_effect_at_its_stamp(rig):
    """Stamped 0.3 s ahead, a command waits for its time; the robot stays braked till then."""
    hold = gravity_forces(PARAMS, np.array(P1))
    now = rig.io.get_clock().now().nanoseconds
    rig.pub.publish(joint_state(NAMES, now + 300_000_000, np.add(P1, (0.01, 0.0, 0.0)),
                                (0.0, 0.0, 0.0), hold))
    q, _, _ = rig.settle(0.15)
    np.testing.assert_array_equal(q, P1)              # not yet
    assert rig.sim.simulation.start is None
    q, _, _ = rig.settle(0.6)
    assert q[0] > P1[0] + 0.003                        # moving to its position
    released = rig.sim.simulation.start - (now + 300_000_000)
    assert 0 <= released < 50_000_000   # at the stamp (or the first tick after), not on arrival


@pytest.mark.parametrize('stamp', ['zero', 'old', 'far ahead'])
def test_a_late_or_odd_stamp_acts_at_once(rig, stamp):
    hold = gravity_forces(PARAMS, np.array(P1))
    before = rig.io.get_clock().now().nanoseconds
    ns = {'zero': 0, 'old': 5 * 10**9, 'far ahead': before + 10 * 10**9}[stamp]
    rig.pub.publish(joint_state(NAMES, ns, P1, (0.0, 0.0, 0.0), hold))
    assert rig.wait(lambda: rig.sim.simulation.start is not None, timeout=1.0)
    # released at once: at the simulated time of arrival (20 ms behind the clock)
    assert before - 50_000_000 <= rig.sim.simulation.start <= before + 500_000_000


def test_measures_like_a_drive(ros_context, executor):
    """Effort and velocity noise of the configured sigma, positions on the resolution's
    grid; the effort is the applied drive force (the feedforward here, at rest). Braked,
    before the first command, the drives are off: efforts exactly 0, the encoders' noise on."""
    hold = gravity_forces(PARAMS, np.array(P1))
    rig = Rig(ros_context, executor, effort_noise=2.0, velocity_noise=0.01,
              position_resolution=0.003, noise_seed=5)
    rig.wait(lambda: len(rig.states) >= 20)
    braked = rig.states[:20]
    assert not np.any([s.effort for s in braked])
    assert np.std([s.velocity for s in braked]) > 0.005
    rig.command(P1, effort=hold)
    rig.settle(1.0)                       # settled on P1 (the feedforward holds it)
    count = len(rig.states)
    rig.wait(lambda: len(rig.states) >= count + 300, timeout=5.0)
    states = rig.states[count:]
    q = np.array([s.position for s in states])
    qd = np.array([s.velocity for s in states])
    effort = np.array([s.effort for s in states])
    np.testing.assert_allclose(q / 0.003, np.round(q / 0.003), atol=1e-9)
    assert np.abs(q - P1).max() <= 0.0015 + 1e-9
    np.testing.assert_allclose(effort.mean(0), hold, atol=0.5)
    np.testing.assert_allclose(effort.std(0), 2.0, rtol=0.25)
    np.testing.assert_allclose(qd.std(0), 0.01, rtol=0.25)
    result = rig.sim.set_parameters([Parameter('effort_noise', value=0.0)])
    assert result[0].successful, result[0].reason
    assert rig.sim.noise.effort == 0.0
    result = rig.sim.set_parameters([Parameter('velocity_noise', value=-1.0)])
    assert not result[0].successful


def test_late_and_superseded_commands_are_counted(rig):
    """Commands whose time has passed in the simulation act late (counted); several due
    within one step: only the newest acts, the others are counted as superseded."""
    hold = gravity_forces(PARAMS, np.array(P1))
    rig.command(P1, effort=hold)
    rig.settle(0.2)
    now = rig.io.get_clock().now().nanoseconds
    stale = joint_state(NAMES, now - 10**9, P1, (0.0,) * 3, hold)     # 1 s ago
    rig.pub.publish(stale)
    ahead = now + 100_000_000                                         # 0.1 s ahead
    for k in range(5):                                                # within 5 us
        rig.pub.publish(joint_state(NAMES, ahead + 1000 * k, P1, (0.0,) * 3, hold))
    rig.settle(0.4)
    assert rig.sim.simulation.counts['late_commands'] >= 1
    assert rig.sim.simulation.counts['superseded_commands'] >= 4


def test_commands_lost_in_the_queue_are_counted(rig):
    """A burst beyond the command queue (1000) while the simulator does not run: the gap in
    the publisher's sequence numbers is what was lost, exactly."""
    hold = gravity_forces(PARAMS, np.array(P1))
    for _ in range(3):                           # the first wake-up numbers the stream
        rig.command(P1, effort=hold)
    rig.settle(0.1)
    taken = rig.sim.counts['commands']
    for _ in range(1100):
        rig.command(P1, effort=hold)
    rig.settle(0.5)
    received = rig.sim.counts['commands'] - taken
    assert received < 1100
    assert rig.sim.counts['queue_drops'] == 1100 - received
