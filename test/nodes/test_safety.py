"""Safe on a real robot (issue 16), over real topics and services: the trajectory node starts
where the simulated robot stands, supervises it, stops on request and on a violation,
brakes before a deactivation, and publishes nothing before it is activated.

The nodes run as processes (simulator, trajectory node with its own feedforward) in a
namespace of the test; a test node watches joint_setpoints_full, joint_feedforward,
joint_states and ~/status, and pushes, stops and drives the lifecycle.
"""

import itertools
import os
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from node_helpers import CONFIG, spin_until
from isoglide_ros.constants import NS_PER_S
from isoglide_ros.model.params import RobotParams
from isoglide_ros.nodes.convert import stamp_ns

PARAMS = RobotParams.from_yaml(CONFIG)
NAMES = list(PARAMS.joint_names)
Q0 = (0.78, 0.86, 0.83)            # where the simulated robot stands: not P1
P1, P2 = (0.7, 0.8, 0.9), (0.95, 1.05, 0.65)
RESOLUTION = 1e-6                  # m, the simulated encoders'
FAST = {'max_velocity': [2.0] * 3, 'max_acceleration': [50.0] * 3}
RUNS = itertools.count()


class Rig:
    """The processes and a test node on one executor."""

    def __init__(self, graph, executor, context, trajectory=None, simulator=None):
        self.ns = f'/safety_{os.getpid()}_{next(RUNS)}'
        self.graph, self.executor = graph, executor
        self.node = Node('safety_test', namespace=self.ns, context=context)
        self.full, self.forces, self.states, self.status = [], [], [], []
        self.node.create_subscription(JointTrajectory, 'joint_setpoints_full', self.full.append,
                                      10000)
        self.node.create_subscription(JointState, 'joint_feedforward', self.forces.append, 10000)
        self.node.create_subscription(JointState, 'joint_states', self.states.append, 10000)
        self.node.create_subscription(
            DiagnosticStatus, 'trajectory_node/status', self.status.append,
            QoSProfile(depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.goal = self.node.create_publisher(JointState, 'joint_goal', 10)
        self.push = self.node.create_publisher(JointState, 'external_force', 10)
        executor.add_node(self.node)
        self.simulator = graph.start('simulator_node', namespace=self.ns, overrides={
            'initial_position': list(Q0), 'position_resolution': RESOLUTION,
            **(simulator or {})})
        self.trajectory = graph.start('trajectory_node', namespace=self.ns, overrides={
            'publish_feedforward': True, **(trajectory or {})})

    def spin(self, seconds):
        """Spin until the simulator's joint_states stamped `seconds` from now have come in:
        what was published meanwhile has then been taken too, however late a loaded
        machine delivers it (a wall-clock spin once ended 0.9 s of 3 s behind the stream)."""
        until = time.time_ns() + round(seconds * NS_PER_S)   # the nodes' clock: system time
        self.wait(lambda: self.states and stamp_ns(self.states[-1].header.stamp) >= until,
                  f'the joint_states of the next {seconds:g} s', timeout=seconds + 20.0)

    def wait(self, predicate, what, timeout=20.0):
        self.graph.wait(predicate, timeout, what, step=lambda: self.executor.spin_once(0.01))

    def state(self):
        return self.status[-1].message if self.status else ''

    def values(self):
        return {v.key: v.value for v in self.status[-1].values}

    def wait_state(self, state, timeout=20.0):
        self.wait(lambda: self.state() == state, lambda: f'~/status {state!r} (now '
                  f'{self.state()!r}); trajectory_node: {self.trajectory.tail()}', timeout)

    def send_goal(self, q):
        self.wait(lambda: self.goal.get_subscription_count(), 'the goal subscription')
        self.goal.publish(JointState(name=NAMES, position=list(q)))

    def call(self, srv_type, name, request):
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=20.0), name
        future = client.call_async(request)
        assert spin_until(self.executor, future.done, 20.0), name
        return future.result()

    def setpoints(self, since=0):
        """Stamps [ns] (N,), q, qd, qdd (N, 3) of joint_setpoints_full."""
        msgs = self.full[since:]
        return (np.array([stamp_ns(m.header.stamp) for m in msgs]),
                *(np.array([getattr(m.points[0], f) for m in msgs])
                  for f in ('positions', 'velocities', 'accelerations')))


@pytest.fixture
def rig(node_graph, executor, ros_context):
    def make(**kwargs):
        return Rig(node_graph, executor, ros_context, **kwargs)
    return make


def assert_continuous(stamps, q, qd, qdd):
    """No jump in q or q-dot: between two setpoints q moves by at most the larger speed and
    q-dot by at most the largest sampled |qdd| of the window, times the period, with 50 %
    for how much the planned qdd may exceed its samples between them (a time-optimal
    braking's varies with the pose). A jump to rest from even 0.06 m/s in one 2 ms period
    breaks this (30 m/s^2 against the drives' ~15); qdd may step, as at any switch of a
    bang-bang profile."""
    dt = np.diff(stamps)[:, None] / NS_PER_S
    speed = np.maximum(np.abs(qd[1:]), np.abs(qd[:-1]))
    assert (np.abs(np.diff(q, axis=0)) <= speed * dt * 1.05 + 1e-12).all()
    bound = np.abs(qdd).max(axis=0) * dt * 1.5 + 1e-12
    jumps = np.argwhere(np.abs(np.diff(qd, axis=0)) > bound)
    assert not len(jumps), [(stamps[k], qd[k], qd[k + 1]) for k, _ in jumps[:3]]


def assert_within_ratings(forces):
    effort = np.array([m.effort for m in forces])
    assert (np.abs(effort) <= np.array(PARAMS.force_limits)).all()


def test_starts_where_the_robot_stands_and_moves_only_on_a_goal(rig):
    r = rig()
    r.wait(lambda: r.full, 'the first setpoint')
    first = np.array(r.full[0].points[0].positions)
    assert np.abs(first - Q0).max() <= RESOLUTION / 2   # the measured q: the encoders' grid
    assert np.abs(first - P1).max() > 0.05
    r.wait(lambda: stamp_ns(r.full[-1].header.stamp) - stamp_ns(r.full[0].header.stamp)
           >= 3 * NS_PER_S, 'three seconds of setpoints')   # nothing moves without a goal
    stamps, q, qd, _ = r.setpoints()
    assert (q == first).all() and not qd.any()
    assert r.state() == 'holding'
    since = len(r.full)
    r.send_goal(P1)
    r.wait_state('moving')
    _, q, _, _ = r.setpoints(since)
    assert np.abs(q[0] - first).max() < 1e-6            # from where it stood, no jump


def test_stop_brakes_a_time_optimal_move_within_the_ratings(rig):
    r = rig(trajectory={'generator': 'time_optimal', 'max_velocity': [0.5] * 3,
                        'max_acceleration': [50.0] * 3},
            simulator={'initial_position': list(P1)})
    r.wait_state('holding')
    r.send_goal(P2)
    r.wait_state('moving')
    r.spin(0.3)                                          # well into the move (1 s)
    since = len(r.full)
    answer = r.call(Trigger, 'trajectory_node/stop', Trigger.Request())
    assert answer.success and answer.message.startswith('at rest in'), answer.message
    r.wait_state('stopped')
    r.spin(0.3)
    stamps, q, qd, qdd = r.setpoints(since - 50)
    assert_continuous(stamps, q, qd, qdd)
    assert not qd[-1].any() and np.abs(q[-1] - P2).max() > 0.05   # stopped short of P2
    assert_within_ratings(r.forces)


def test_a_push_the_drives_cannot_hold_aborts_names_the_axis_and_brakes(rig):
    r = rig(simulator={'initial_position': list(P1)}, trajectory={'duration': 4.0})
    r.wait_state('holding')
    r.send_goal(P2)
    r.wait_state('moving')
    r.wait(lambda: r.push.get_subscription_count(), 'the simulator\'s external_force')
    r.spin(0.5)
    r.push.publish(JointState(name=NAMES, effort=[0.0, 0.0, 2000.0]))   # drives: 600 N
    r.wait_state('aborted', timeout=10.0)
    values = r.values()
    assert values['failing_axis'] == 'c' and 'path_tolerance' in values['reason']
    assert float(values['failing_value'].split()[0]) > 0.02           # beyond 20 mm
    r.wait(lambda: r.values()['motion'] == 'at rest', 'the stop after the abort')
    r.spin(0.3)                  # ~/status may overtake the stop's last setpoints
    stamps, q, qd, qdd = r.setpoints()
    assert_continuous(stamps, q, qd, qdd)
    assert not qd[-1].any()
    assert_within_ratings(r.forces)


def test_joint_states_that_stop_mid_move_abort_after_the_state_timeout(rig):
    r = rig(simulator={'initial_position': list(P1)}, trajectory={'duration': 4.0})
    r.wait_state('holding')
    r.send_goal(P2)
    r.wait_state('moving')
    os.kill(r.simulator.pid, signal.SIGSTOP)   # the robot's state stops coming
    try:
        stopped = time.monotonic()
        r.wait_state('aborted', timeout=5.0)
        assert time.monotonic() - stopped >= 0.2            # state_timeout
        assert 'state_timeout' in r.values()['reason']
    finally:
        os.kill(r.simulator.pid, signal.SIGCONT)


def test_lifecycle_through_its_services_and_a_deactivation_brakes_first(rig):
    r = rig(simulator={'initial_position': list(P1)},
            trajectory={'autostart': False, 'duration': 3.0})
    change, get = 'trajectory_node/change_state', 'trajectory_node/get_state'
    assert r.call(GetState, get, GetState.Request()).current_state.label == 'unconfigured'
    assert r.call(ChangeState, change, ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_CONFIGURE))).success
    r.spin(1.0)
    assert not r.full and not r.forces                  # configured: nothing published
    assert r.call(ChangeState, change, ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_ACTIVATE))).success
    r.wait_state('holding')
    r.send_goal(P2)
    r.wait_state('moving')
    r.spin(0.6)
    since = len(r.full)
    assert r.call(ChangeState, change, ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_DEACTIVATE))).success
    assert r.call(GetState, get, GetState.Request()).current_state.label == 'inactive'
    r.spin(0.3)
    stamps, q, qd, qdd = r.setpoints(since - 20)
    assert_continuous(stamps, q, qd, qdd)               # braked to rest, then silent
    assert not qd[-1].any()
    count = len(r.full)
    r.spin(0.5)
    assert len(r.full) == count
    assert_within_ratings(r.forces)
