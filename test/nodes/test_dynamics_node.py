"""The dynamics node with real rclpy nodes exchanging real messages (one process)."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from node_helpers import CONFIG, spin_until
from dynamics_harness import NAMES, PARAMS, full_setpoint, namespace, setpoint
from isoglide_ros.model.dynamics import gravity_forces, inverse_dynamics, mass_matrix
from isoglide_ros.nodes.convert import joint_state, stamp_ns, time_msg
from isoglide_ros.nodes.dynamics_node import DIAGNOSTIC_NAME, INPUT_TOPICS, DynamicsNode
from isoglide_ros.model.paper import DURATION, P1, P2, paper_move
from isoglide_ros.model.params import RobotParams
from isoglide_ros.reasons import Reason

EPOCH = 1_700_000_000 * 10**9  # ns: stamps like ROS time, to exercise their precision
Q_SINGULAR = [0.4, 0.5, 1.4227]  # m: arm a stretched, |sin phi2| = 0.081 < 0.1
Q_OUT = [0.4, 0.5, 1.43]         # m: arm a cannot reach
# A rest-to-rest profile of constant-jerk phases from P1 (s, m/s^3 per joint).
PHASES = [(0.2, (1.0, -2.0, 0.5)), (0.3, (0.0, 0.0, 0.0)), (0.2, (-1.0, 2.0, -0.5)),
          (0.25, (-1.5, 0.7, 0.0)), (0.25, (1.5, -0.7, 0.0))]


def constant_jerk(t):
    """(q, qd, qdd) of PHASES from P1 at times t [s] (at rest after the last phase), and
    the jerk switch times [s]."""
    q, qd, qdd = (np.zeros((len(t), 3)) for _ in range(3))
    start, p, v, a, switches = 0.0, np.array(P1), np.zeros(3), np.zeros(3), []
    for duration, jerk in PHASES:
        jerk = np.array(jerk)
        inside = (t >= start) & (t < start + duration)
        dt = (t[inside] - start)[:, None]
        q[inside] = p + v * dt + a * dt**2 / 2 + jerk * dt**3 / 6
        qd[inside] = v + a * dt + jerk * dt**2 / 2
        qdd[inside] = a + jerk * dt
        d = duration
        p, v, a = p + v * d + a * d**2 / 2 + jerk * d**3 / 6, v + a * d + jerk * d**2 / 2, \
            a + jerk * d
        start += d
        switches.append(start)
    q[t >= start], qd[t >= start], qdd[t >= start] = p, v, a  # at rest again
    return q, qd, qdd, switches


def stream(harness, publisher, make, stamps, *states):
    """Send one message per stamp; return the effort arrays (N, 3) and the output stamps."""
    forces, out_stamps = [], []
    for i, stamp in enumerate(stamps):
        out = harness.send(publisher, make(int(stamp), *(s[i] for s in states)))
        assert list(out.name) == NAMES
        forces.append(out.effort)
        out_stamps.append(stamp_ns(out.header.stamp))
    return np.array(forces), np.array(out_stamps)


def test_full_setpoints_give_exact_forces(start):
    """joint_setpoints_full: forces = inverse_dynamics at the planned (q, qd, qdd)."""
    h = start(acceleration_source='trajectory')
    t = np.linspace(0.0, DURATION, 201)
    q, qd, qdd = paper_move(t)
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    forces, out_stamps = stream(h, h.full, full_setpoint, stamps, q, qd, qdd)
    np.testing.assert_array_equal(out_stamps, stamps)
    np.testing.assert_allclose(forces, inverse_dynamics(PARAMS, q, qd, qdd), rtol=0, atol=1e-6)
    assert h.out[-1].position.tolist() == pytest.approx(list(P2), abs=1e-12)
    assert h.out[-1].velocity.tolist() == pytest.approx([0.0] * 3, abs=1e-12)


def test_full_setpoint_planned_time_includes_time_from_start(start):
    h = start(acceleration_source='trajectory')
    q, qd, qdd = paper_move([3.0])
    out = h.send(h.full, full_setpoint(EPOCH, q[0], qd[0], qdd[0], offset=250_000))
    assert stamp_ns(out.header.stamp) == EPOCH + 250_000


def test_reconstructed_acceleration_within_bound_on_the_paper_move(start):
    """joint_setpoints: |dF| <= |M(q)| |q''''| h^2 / 3 from the third sample on (README)."""
    h = start()
    rate = 100.0  # Hz
    t = np.arange(0, int(DURATION * rate) + 1) / rate
    q, qd, qdd = paper_move(t)
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    forces, out_stamps = stream(h, h.setpoints, setpoint, stamps, q, qd)
    np.testing.assert_array_equal(out_stamps, stamps)
    exact = inverse_dynamics(PARAMS, q, qd, qdd)
    error = np.linalg.norm(forces - exact, axis=1)
    snap = np.linalg.norm(np.subtract(P2, P1)) * 360 / DURATION**4  # max |q''''| [m/s^4]
    m_norm = np.linalg.norm(mass_matrix(PARAMS, q), 2, axis=(1, 2))
    bound = m_norm * snap / rate**2 / 3 + 1e-9
    # the move starts at rest: the start samples keep the bound too
    assert (error <= bound).all(), (error / bound).max()
    assert error[0] < 1e-9
    assert bound.max() < 3e-5          # the README's figure at 100 Hz
    inertial = np.abs(exact - inverse_dynamics(PARAMS, q, 0 * qd, 0 * qdd)).max()
    assert inertial < 1.0              # what the bound is small against (MODEL.md)


def test_reconstructed_acceleration_exact_on_constant_jerk_on_uneven_stamps(start):
    """Exact (1e-6 N) outside the two samples after each jerk switch; there within
    |M| |jerk change| h / 2 (uneven spacing h)."""
    h = start()
    rng = np.random.default_rng(4)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(2e-3, 8e-3, 400))])
    t = t[t < 1.3]
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    t = (stamps - EPOCH) * 1e-9
    q, qd, qdd, switches = constant_jerk(t)
    forces, _ = stream(h, h.setpoints, setpoint, stamps, q, qd)
    exact = inverse_dynamics(PARAMS, q, qd, qdd)
    window_start = t[np.maximum(np.arange(len(t)) - 2, 0)]
    dirty = np.zeros(len(t), dtype=bool)
    for ts in switches:
        dirty |= (window_start < ts) & (t > ts)
    error = np.linalg.norm(forces - exact, axis=1)
    assert error[~dirty].max() < 1e-6
    jumps = np.abs(np.diff([j for _, j in PHASES] + [(0.0,) * 3], axis=0)).max()
    spacing = np.diff(t, prepend=0.0)
    m_norm = np.linalg.norm(mass_matrix(PARAMS, q), 2, axis=(1, 2))
    assert (error[dirty] <= (m_norm * math.sqrt(3) * jumps * spacing / 2)[dirty]).all()
    assert error[dirty].max() > 1e-3   # the switch samples are the inexact ones


@pytest.mark.parametrize('order', [(2, 0, 1), (1, 2, 0), (2, 1, 0)])
def test_joint_order_does_not_matter(start, order):
    h = start()
    t = np.linspace(1.0, 1.1, 6)
    q, qd, qdd = paper_move(t)
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    in_order, _ = stream(h, h.setpoints, setpoint, stamps, q, qd)
    shuffled, _ = stream(h, h.setpoints, lambda s, *x: setpoint(s, *x, order=order),
                         stamps + 10**9, q, qd)
    np.testing.assert_array_equal(in_order, shuffled)
    assert list(h.out[-1].name) == NAMES
    assert h.out[-1].position.tolist() == q[-1].tolist()
    assert h.out[-1].velocity.tolist() == qd[-1].tolist()
    full = start(acceleration_source='trajectory')
    f_full, _ = stream(full, full.full, lambda s, *x: full_setpoint(s, *x, order=order),
                       stamps, q, qd, qdd)
    np.testing.assert_allclose(f_full, inverse_dynamics(PARAMS, q, qd, qdd), atol=1e-9)


def test_gravity_only_equals_model_at_rest(start):
    h = start(model_terms='gravity_only')
    t = np.linspace(2.0, 8.0, 7)
    q, qd, qdd = paper_move(t)
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    forces, _ = stream(h, h.setpoints, setpoint, stamps, q, qd)
    zero = np.zeros_like(q)
    np.testing.assert_allclose(forces, inverse_dynamics(PARAMS, q, zero, zero), rtol=0,
                               atol=1e-9)
    assert h.out[-1].velocity.tolist() == qd[-1].tolist()  # the command is still complete
    assert not np.allclose(forces, inverse_dynamics(PARAMS, q, qd, qdd), rtol=0, atol=1e-6)


def _bad_setpoints():
    q, qd = [0.7, 0.8, 0.9], [0.01, 0.0, -0.01]
    nan = [0.7, math.nan, 0.9]
    return [
        ('missing_joint', "joint 'q_c' missing",
         joint_state(NAMES[:2], 0, q[:2], qd[:2])),
        ('unknown_joint', "unknown joint 'gripper'",
         joint_state(NAMES + ['gripper'], 0, q + [0.0], qd + [0.0])),
        ('duplicate_joint', "joint 'q_a' appears twice",
         joint_state(['q_a', 'q_a', 'q_b'], 0, q, qd)),
        ('length_mismatch', 'velocity: 2 values for 3 joint names',
         joint_state(NAMES, 0, q, qd[:2])),
        ('length_mismatch', 'velocity: 0 values for 3 joint names',
         joint_state(NAMES, 0, q)),
        ('not_finite', "position of 'q_b' is nan", joint_state(NAMES, 0, nan, qd)),
        ('not_finite', "velocity of 'q_c' is inf",
         joint_state(NAMES, 0, q, [0.0, 0.0, math.inf])),
    ]


@pytest.mark.parametrize('reason, why, bad', _bad_setpoints(),
                         ids=[f'{r}-{i}' for i, (r, _, _) in enumerate(_bad_setpoints())])
def test_bad_setpoint_is_dropped_and_the_node_goes_on(start, reason, why, bad, capfd):
    h = start()
    good = setpoint(EPOCH, P1, [0.0] * 3)
    h.send(h.setpoints, good)
    bad.header.stamp = time_msg(EPOCH + 1_000_000)
    h.send(h.setpoints, bad, expect=False)
    assert h.send(h.setpoints, setpoint(EPOCH + 2_000_000, P1, [0.0] * 3)) is not None
    status = h.status()
    values = {v.key: v.value for v in status.values}
    assert values[f'dropped {reason}'] == '1'
    assert values['dropped'] == '1'
    assert values['published'] == '2'
    assert why in values['last error']
    assert h.diagnostics and any(s.level == DiagnosticStatus.WARN for s in h.diagnostics)
    assert why in capfd.readouterr().err  # the warning says why


def test_bad_full_setpoints_are_dropped(start):
    h = start(acceleration_source='trajectory')
    q, qd, qdd = ([0.7, 0.8, 0.9], [0.0] * 3, [0.0] * 3)
    none = full_setpoint(EPOCH, q, qd, qdd)
    none.points = []
    two = full_setpoint(EPOCH, q, qd, qdd)
    two.points = two.points * 2
    no_acc = full_setpoint(EPOCH, q, qd, qdd)
    no_acc.points[0].accelerations = []
    for msg in (none, two, no_acc, full_setpoint(EPOCH, [0.7, math.inf, 0.9], qd, qdd)):
        h.send(h.full, msg, expect=False)
    h.send(h.full, full_setpoint(EPOCH, q, qd, qdd))
    h.send(h.full, full_setpoint(EPOCH, q, qd, qdd), expect=False)            # repeated
    h.send(h.full, full_setpoint(EPOCH - 1, q, qd, qdd), expect=False)        # backwards
    h.send(h.full, full_setpoint(EPOCH - 2, q, qd, qdd))                      # new stream
    values = {v.key: v.value for v in h.status().values}
    assert (values['dropped point_count'], values['dropped length_mismatch'],
            values['dropped not_finite'], values['dropped stamp_repeated'],
            values['dropped stamp_backwards'], values['published']) == (
                '2', '1', '1', '1', '1', '2')
    assert 'older than the last' in values['last error']


def test_stamp_order_zero_backwards_repeated(start):
    h = start()
    q, rest = list(P1), [0.0] * 3
    h.send(h.setpoints, setpoint(EPOCH + 5_000_000, q, rest))
    h.send(h.setpoints, setpoint(EPOCH + 5_000_000, q, rest), expect=False)   # repeated
    h.send(h.setpoints, setpoint(EPOCH + 4_000_000, q, rest), expect=False)   # backwards
    # after the backwards stamp the history restarted: an older stamp starts a new stream
    out = h.send(h.setpoints, setpoint(EPOCH + 1_000_000, q, rest))
    assert stamp_ns(out.header.stamp) == EPOCH + 1_000_000
    before = h.dynamics.get_clock().now().nanoseconds
    out = h.send(h.setpoints, setpoint(0, q, rest))                          # zero stamp
    after = h.dynamics.get_clock().now().nanoseconds
    assert before <= stamp_ns(out.header.stamp) <= after
    np.testing.assert_allclose(out.effort, gravity_forces(PARAMS, np.array(q)), atol=1e-9)
    values = {v.key: v.value for v in h.status().values}
    assert values['dropped stamp_repeated'] == '1'
    assert values['dropped stamp_backwards'] == '1'
    assert values['stamped with receive time'] == '1'
    assert 'older than the last' in values['last error']


@pytest.mark.parametrize('q, reason, why', [
    (Q_OUT, 'out_of_reach', 'arm a: out of reach'),
    (Q_SINGULAR, 'singularity', 'arm a: too close to a singularity'),
    ([5.0, 5.0, 5.0], 'out_of_reach', 'out of reach'),
])
def test_unreachable_setpoint_gets_no_force(start, q, reason, why, capfd):
    h = start()
    h.send(h.setpoints, setpoint(EPOCH, q, [0.0] * 3), expect=False)
    h.send(h.setpoints, setpoint(EPOCH + 1_000_000, P1, [0.0] * 3))
    status = h.status()
    values = {v.key: v.value for v in status.values}
    assert values[f'refused {reason}'] == '1'
    assert values['published'] == '1'
    assert why in values['last error']
    assert any(s.level == DiagnosticStatus.ERROR for s in h.diagnostics)
    assert why in capfd.readouterr().err


def test_diagnostics(start):
    h = start()
    t = np.linspace(1.0, 1.05, 11)
    q, qd, _ = paper_move(t)
    stream(h, h.setpoints, setpoint, EPOCH + np.round(t * 1e9).astype(np.int64), q, qd)
    status = h.status()
    values = {v.key: v.value for v in status.values}
    assert status.name == DIAGNOSTIC_NAME
    for key in ('input rate [Hz]', 'processing latency p50 [us]',
                'processing latency p99 [us]', 'processing latency max [us]', 'dropped',
                'last error', 'model', 'model terms', 'model revision', 'qos',
                'acceleration source', 'acceleration start samples', 'published'):
        assert key in values, key
    assert values['model terms'] == 'full'
    assert values['acceleration start samples'] == '2'
    assert values['qos'] == 'reliable, keep last 1000, volatile'
    assert 'joints q_a, q_b, q_c' in values['model']
    # a later status covers a quiet window: OK, rate 0
    status = h.status()
    assert status.level == DiagnosticStatus.OK
    assert float({v.key: v.value for v in status.values}['input rate [Hz]']) == 0.0


def _force(h, stamp, q=P1):
    return h.send(h.setpoints, setpoint(stamp, q, [0.0] * 3)).effort


def test_parameter_change_applies_between_messages(start):
    h = start()
    before = _force(h, EPOCH)
    np.testing.assert_allclose(before, gravity_forces(PARAMS, np.array(P1)), atol=1e-9)
    results = h.set_parameters([Parameter('platform.mass', value=10.0)])
    assert results[0].successful
    heavier = RobotParams.from_flat({**PARAMS.to_flat(), 'platform.mass': 10.0})
    after = _force(h, EPOCH + 1_000_000)
    np.testing.assert_allclose(after, gravity_forces(heavier, np.array(P1)), atol=1e-9)
    # a whole set that is only valid together (com must stay on its link)
    result = h.set_parameters([Parameter('arm_a.link2.length', value=0.3),
                               Parameter('arm_a.link2.com', value=0.15)], atomically=True)
    assert result.successful, result.reason
    assert h.dynamics.get_parameter('arm_a.link2.com').value == 0.15
    values = {v.key: v.value for v in h.status().values}
    assert values['model revision'] == '2'


def test_renamed_joints_at_runtime_are_matched_by_their_new_names(start):
    """joint_names set at runtime: setpoints with the new names get the forces, in the
    new names' order, and the old names are refused (the new ones missing)."""
    h = start()
    names = ['x', 'y', 'z']
    assert h.set_parameters([Parameter('joint_names', value=names)])[0].successful
    out = h.send(h.setpoints, setpoint(EPOCH, P1, [0.0] * 3, names=names, order=(2, 0, 1)))
    assert list(out.name) == names
    np.testing.assert_allclose(out.effort, gravity_forces(PARAMS, np.array(P1)), atol=1e-9)
    h.setpoints.publish(setpoint(EPOCH + 1_000_000, P1, [0.0] * 3))
    assert spin_until(h.executor, lambda: "joint 'x' missing" in
                      {v.key: v.value for v in h.status().values}['last error'])


@pytest.mark.parametrize('changes, name', [
    ([Parameter('arm_a.link2.com', value=5.0)], 'arm_a.link2.com'),
    ([Parameter('platform.mass', value=10.0), Parameter('arm_b.link3.mass', value=-1.0)],
     'arm_b.link3.mass'),
    ([Parameter('arm_a.link2.length', value=0.3)], 'arm_a.link2.com'),
    ([Parameter('joint_names', value=['q_a', 'q_a', 'q_c'])], 'joint_names'),
    ([Parameter('model_terms', value='inertia_only')], 'model_terms'),
])
def test_refused_parameter_change_keeps_the_old_model(start, changes, name):
    h = start()
    before = _force(h, EPOCH)
    result = h.set_parameters(changes, atomically=True)
    assert not result.successful
    assert name in result.reason
    for p in changes:
        value = h.dynamics.get_parameter(p.name).value
        assert (list(value) if p.name == 'joint_names' else value) == \
            PARAMS.to_flat().get(p.name, 'full')
    np.testing.assert_array_equal(_force(h, EPOCH + 1_000_000), before)
    values = {v.key: v.value for v in h.status().values}
    assert values['model revision'] == '0'


def test_read_only_parameters_are_refused(start):
    h = start()
    depth = f'qos_overrides.{h.dynamics.resolve_topic_name("joint_setpoints")}' \
        '.subscription.depth'
    for p in (Parameter(depth, value=3), Parameter('acceleration_source', value='trajectory'),
              Parameter('diagnostics_period', value=0.5)):
        assert not h.set_parameters([p])[0].successful


def test_stream_switches_model_atomically(start):
    """Every force is the old model's or the new one's, never a mix; the switch is final."""
    h = start()
    t = np.linspace(1.0, 1.4, 41)
    q, qd, qdd = paper_move(t)
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    lighter = RobotParams.from_flat({**PARAMS.to_flat(), 'platform.mass': 2.0,
                                     'arm_c.slider_mass': 0.5})
    client = AsyncParameterClient(h.node, 'dynamics_node')
    assert client.wait_for_services(timeout_sec=5.0)
    future = None
    forces = []
    for i, stamp in enumerate(stamps):
        h.setpoints.publish(setpoint(int(stamp), q[i], qd[i]))
        if i == 20:
            future = client.set_parameters_atomically([
                Parameter('platform.mass', value=2.0),
                Parameter('arm_c.slider_mass', value=0.5)])
        count = len(h.out)
        assert spin_until(h.executor, lambda: len(h.out) > count, 2.0)
        forces.append(h.out[-1].effort)
    assert spin_until(h.executor, future.done, 5.0) and future.result().result.successful
    forces = np.array(forces)
    # from sample 3 on the reconstructed qdd is within 1e-4 N (the stream starts moving)
    is_old = np.all(np.abs(forces - inverse_dynamics(PARAMS, q, qd, qdd)) < 1e-3, axis=1)
    is_new = np.all(np.abs(forces - inverse_dynamics(lighter, q, qd, qdd)) < 1e-3, axis=1)
    assert (is_old ^ is_new)[2:].all()
    switch = np.argmax(is_new)
    assert switch > 0 and is_new[switch:].all() and is_old[2:switch].all()


def test_best_effort(start):
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    h = start(qos=qos, node_qos={'reliability': 'best_effort', 'depth': 5})
    out = h.send(h.setpoints, setpoint(EPOCH, P1, [0.0] * 3))
    np.testing.assert_allclose(out.effort, gravity_forces(PARAMS, np.array(P1)), atol=1e-9)
    assert {v.key: v.value for v in h.status().values}['qos'] == \
        'best_effort, keep last 5, volatile'


@pytest.mark.parametrize('name, value, why', [
    ('model_terms', 'everything', 'model_terms: must be one of full, rigid_body, gravity_only'),
    ('acceleration_source', 'guess', 'acceleration_source: must be one of'),
    ('qos_overrides./joint_setpoints.subscription.depth', 10.5,
     r'qos_overrides\./joint_setpoints: .*depth'),
    ('qos_overrides./joint_setpoints.subscription.depth', 0,
     r'qos_overrides\./joint_setpoints: depth must be >= 1'),
    ('qos_overrides./joint_setpoints.subscription.reliability', 'sometimes',
     r'qos_overrides\./joint_setpoints: .*reliability'),
    ('qos_depth', 100, r'qos_depth: unknown parameter'),
    ('stale_afterr', 0.1, r'stale_afterr: unknown parameter \(did you mean stale_after\?\)'),
    ('stamp_gap_timeout', -1.0, 'stamp_gap_timeout: '),
])
def test_bad_own_parameter_at_start_is_refused(ros_context, name, value, why):
    from isoglide_ros.errors import ParameterError
    with pytest.raises(ParameterError, match=why):
        DynamicsNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])



def test_warnings_and_errors_mix_and_the_node_goes_on(start):
    """Every kind of trouble in one stream, each logged at its severity, twice (the
    throttled logger must not trip over a severity change), then a good setpoint."""
    h = start()
    stamp = h.dynamics.get_clock().now().nanoseconds + 10**12  # after the receive times
    for _ in range(2):
        for msg in (joint_state(NAMES[:2], 0, [0.7, 0.8], [0.0] * 2),
                    setpoint(stamp + 10**6, Q_OUT, [0.0] * 3),
                    setpoint(stamp + 2 * 10**6, Q_SINGULAR, [0.0] * 3),
                    setpoint(stamp + 10**6, P1, [0.0] * 3)):
            h.send(h.setpoints, msg, expect=False)
        h.send(h.setpoints, setpoint(0, P1, [0.0] * 3))
        stamp += 10**9
    values = {v.key: v.value for v in h.status().values}
    assert (values['dropped missing_joint'], values['refused out_of_reach'],
            values['refused singularity'], values['dropped stamp_backwards'],
            values['stamped with receive time'], values['refused internal_error']) == (
                '2', '2', '2', '2', '2', '0')


def test_planned_time_out_of_range_is_dropped(start):
    h = start(acceleration_source='trajectory')
    q, zero = list(P1), [0.0] * 3
    late = full_setpoint(0, q, zero, zero)
    late.header.stamp.sec = 2**31 - 1
    late.points[0].time_from_start.sec = 1
    early = full_setpoint(EPOCH, q, zero, zero)
    early.points[0].time_from_start.sec = -2**31
    for msg in (late, early):
        h.send(h.full, msg, expect=False)
    h.send(h.full, full_setpoint(EPOCH, q, zero, zero))
    values = {v.key: v.value for v in h.status().values}
    assert values['dropped stamp_out_of_range'] == '2'
    assert 'is not in (0, 2^31 s)' in values['last error']


def test_a_bug_met_by_one_setpoint_does_not_stop_the_stream(start, monkeypatch):
    from isoglide_ros.nodes import feedforward_output
    h = start()
    real = feedforward_output.state_command
    calls = []

    def flaky(*args):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError('simulated bug')
        return real(*args)

    monkeypatch.setattr(feedforward_output, 'state_command', flaky)
    h.send(h.setpoints, setpoint(EPOCH, P1, [0.0] * 3), expect=False)
    h.send(h.setpoints, setpoint(EPOCH + 10**6, P1, [0.0] * 3))
    status = h.status()
    values = {v.key: v.value for v in status.values}
    assert values['refused internal_error'] == '1'
    assert 'RuntimeError: simulated bug' in values['last error']


# ------------------------------------------------------- a stream from the trajectory node

TRAJECTORY_LIMITS = dict(max_velocity=[0.5] * 3, max_acceleration=[2.0] * 3,
                         max_jerk=[20.0] * 3, duration=1.0)


@pytest.mark.parametrize('generator', ['ruckig', 'quintic'])
def test_stream_from_the_trajectory_node(ros_context, executor, generator):
    """The trajectory node's stream P1 -> P2 feeds two dynamics nodes, one per input.

    joint_setpoints_full: forces = inverse_dynamics at the planned (q, qd, qdd) within 1e-6 N.
    joint_setpoints (qdd reconstructed): within 1e-6 N wherever the jerk is constant over
    the difference's window (Ruckig's phases, holding); within |M| |q''''| h^2 / 3 elsewhere
    on the quintic; at the two samples after a jerk switch within |M| |jerk change| h / 3.
    """
    from diagnostic_msgs.msg import DiagnosticStatus as Status
    from rclpy.qos import DurabilityPolicy
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode
    rate = 100.0  # Hz
    dynamics = {}
    ns = namespace()
    for source in ('differentiate', 'trajectory'):
        dynamics[source] = DynamicsNode(
            context=ros_context, namespace=ns,
            cli_args=['--ros-args', '--params-file', CONFIG, '-r', f'__node:=dyn_{source}',
                      '-r', f'joint_feedforward:=feedforward_{source}'],
            parameter_overrides=[Parameter('acceleration_source', value=source),
                                 Parameter(f'qos_overrides.{ns}/{INPUT_TOPICS[source]}'
                                           '.subscription.depth', value=200)])
        executor.add_node(dynamics[source])
    rig = Node('stream_test', namespace=ns, context=ros_context)
    planned, out, statuses = {}, {s: [] for s in dynamics}, []

    def on_full(msg):
        p = msg.points[0]
        planned[stamp_ns(msg.header.stamp)] = (np.array(p.positions), np.array(p.velocities),
                                               np.array(p.accelerations))

    rig.create_subscription(JointTrajectory, 'joint_setpoints_full', on_full, 1000)
    for source in dynamics:
        rig.create_subscription(JointState, f'feedforward_{source}', out[source].append, 1000)
    rig.create_subscription(Status, ns + '/trajectory_node/status', statuses.append,
                            QoSProfile(depth=20, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    goal = rig.create_publisher(JointState, 'joint_goal', 10)
    executor.add_node(rig)
    trajectory = TrajectoryNode(
        context=ros_context, namespace=ns, cli_args=['--ros-args', '--params-file', CONFIG],
        parameter_overrides=[Parameter('goals', value=[]), Parameter('rate', value=rate),
                             Parameter('generator', value=generator),
                             Parameter('start_from', value='initial_position'),
                             Parameter('state_timeout', value=0.0)]
        + [Parameter(k, value=v) for k, v in TRAJECTORY_LIMITS.items()])
    executor.add_node(trajectory)
    assert spin_until(executor, lambda: goal.get_subscription_count() and all(
        len(o) > 5 for o in out.values()), 20.0), 'the nodes did not connect'
    goal.publish(JointState(name=NAMES, position=list(P2)))
    assert spin_until(executor, lambda: statuses and statuses[-1].message == 'arrived', 20.0)
    spin_until(executor, lambda: False, timeout=0.2)   # a few samples at rest at P2
    move = {v.key: v.value for v in next(s for s in statuses if s.message == 'moving').values}
    move_start, duration = int(move['start_time']), float(move['duration'])

    # joint_setpoints_full: exact
    full = [m for m in out['trajectory'] if stamp_ns(m.header.stamp) in planned]
    assert len(full) >= 0.95 * len(planned)
    moving = sum(move_start < stamp_ns(m.header.stamp) < move_start + duration * 1e9
                 for m in full)
    assert moving > 0.3 * duration * rate  # (a loaded machine makes the node skip periods)
    for m in full:
        q, qd, qdd = planned[stamp_ns(m.header.stamp)]
        assert m.position.tolist() == q.tolist() and m.velocity.tolist() == qd.tolist()
        np.testing.assert_allclose(m.effort, inverse_dynamics(PARAMS, q, qd, qdd), rtol=0,
                                   atol=1e-6)

    # joint_setpoints: reconstructed qdd
    stream = out['differentiate']
    stamps = np.array([stamp_ns(m.header.stamp) for m in stream])
    assert (np.diff(stamps) > 0).all()
    # a gap > stamp_gap_timeout (a stalled machine) starts a new stream: its first two
    # samples follow the start rule
    starts = {0} | set((np.flatnonzero(np.diff(stamps) > 0.1e9) + 1).tolist())
    keep = [k for k in range(2, len(stream)) if not starts & {k - 1, k}
            and all(s in planned for s in stamps[k - 2:k + 1])]
    assert len(keep) > 0.5 * len(stream)
    snap = 360 * np.linalg.norm(np.subtract(P2, P1)) / duration**4  # quintic's max |q''''|
    move_end = move_start + round(duration * 1e9)
    clean = switch = 0
    for k in keep:
        q, qd, qdd = planned[stamps[k]]
        a1, a0 = planned[stamps[k - 1]][2], planned[stamps[k - 2]][2]
        h1, h2 = (stamps[k - 1] - stamps[k - 2]) * 1e-9, (stamps[k] - stamps[k - 1]) * 1e-9
        error = np.linalg.norm(stream[k].effort - inverse_dynamics(PARAMS, q, qd, qdd))
        m_norm = np.linalg.norm(mass_matrix(PARAMS, q), 2)
        jerk_change = np.abs((qdd - a1) / h2 - (a1 - a0) / h1).max()
        at_switch = (stamps[k - 2] < move_start < stamps[k] or stamps[k - 2] < move_end
                     < stamps[k]) if generator == 'quintic' else jerk_change > 1e-6
        if at_switch:
            switch += 1
            assert error <= m_norm * math.sqrt(3) * (jerk_change * max(h1, h2) + 1e-6), k
        elif generator == 'ruckig' or stamps[k] <= move_start or stamps[k - 2] >= move_end:
            clean += 1
            assert error < 1e-6, (k, error)  # constant jerk over the window: exact
        else:
            clean += 1
            assert error <= m_norm * snap * h2 * (h1 + h2) / 6 + 1e-9, (k, error)
    # Ruckig: at most 7 phases, 8 switches with the start and the end; quintic: 2
    assert 2 <= switch <= (16 if generator == 'ruckig' else 4) and clean > 10


# ------------------------------------------------------------------ convert (no nodes)

def test_convert_matches_joints_by_name():
    from isoglide_ros.nodes.convert import MessageError, joint_state_arrays
    msg = joint_state(['q_c', 'q_a', 'q_b'], 5, [3.0, 1.0, 2.0], [0.3, 0.1, 0.2], [30, 10, 20])
    q, qd, f = joint_state_arrays(msg, NAMES, fields=('position', 'velocity', 'effort'))
    assert (q.tolist(), qd.tolist(), f.tolist()) == ([1, 2, 3], [0.1, 0.2, 0.3], [10, 20, 30])
    extra = joint_state(NAMES + ['gripper'], 5, [1.0, 2.0, 3.0, 9.0])
    (q,) = joint_state_arrays(extra, NAMES, fields=('position',), extra_joints=True)
    assert q.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(MessageError, match="unknown joint 'gripper'") as error:
        joint_state_arrays(extra, NAMES, fields=('position',))
    assert error.value.reason == 'unknown_joint'
    nan = joint_state(NAMES + ['gripper'], 5, [1.0, 2.0, 3.0, math.nan])
    assert joint_state_arrays(nan, NAMES, ('position',), extra_joints=True)[0].tolist() == [
        1.0, 2.0, 3.0]  # a joint not asked for may be anything


def test_convert_trajectory_point_and_times():
    from isoglide_ros.nodes.convert import trajectory_point_arrays
    msg = full_setpoint(EPOCH, [1.0, 2.0, 3.0], [0.1, 0.2, 0.3], [0.01, 0.02, 0.03],
                        order=(1, 2, 0), offset=7)
    offset, q, qd, qdd = trajectory_point_arrays(msg, NAMES)
    assert (offset, q.tolist(), qdd.tolist()) == (7, [1.0, 2.0, 3.0], [0.01, 0.02, 0.03])
    assert stamp_ns(time_msg(EPOCH + 123)) == EPOCH + 123
    out = joint_state(NAMES, EPOCH + 5, np.array([1.0, 2.0, 3.0]), effort=[1, 2, 3])
    assert (list(out.name), out.effort.tolist(), list(out.velocity)) == (NAMES, [1, 2, 3], [])


def test_process_with_a_bad_parameter_exits_1_naming_it(node_graph):
    node = node_graph.start('dynamics_node', overrides={
        'qos_overrides./joint_setpoints.subscription.depth': 0})
    code = node.wait(timeout=30)
    output = node.output()
    assert code == 1, output
    assert 'qos_overrides./joint_setpoints: depth must be >= 1' in output, output
    assert 'Traceback' not in output, output


def test_a_truncated_message_is_a_counted_malformed_drop(start):
    """The bytes of a JointState cut short (a broken bridge, a bad DDS gateway): dropped and
    counted under its reason, 'malformed', not an internal error; the next setpoint gets its
    force."""
    from rclpy.serialization import serialize_message
    h = start()
    whole = serialize_message(setpoint(EPOCH, P1, [0.0] * 3))
    h.send(h.setpoints, whole[:len(whole) - 12], expect=False)   # position cut in half
    values = {v.key: v.value for v in h.status().values}
    assert values['dropped malformed'] == '1'
    assert values[f'refused {Reason.INTERNAL_ERROR}'] == '0'
    assert 'malformed' in values['last error']
    out = h.send(h.setpoints, setpoint(EPOCH + 1_000_000, P1, [0.0] * 3))
    np.testing.assert_allclose(out.effort, gravity_forces(PARAMS, np.array(P1)), atol=1e-9)
