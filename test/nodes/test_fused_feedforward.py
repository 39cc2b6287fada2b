"""The trajectory node's own feedforward (publish_feedforward, issue 12): the forces of its
exact setpoints, through the dynamics node's code path, in the same tick."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from node_helpers import CONFIG, spin_until
from trajectory_harness import FAST, NAMES, NAMESPACE, P1, P2, PARAMS, ZERO, trajectory_starter
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.nodes.convert import stamp_ns
from isoglide_ros.nodes.dynamics_node import DynamicsNode
from isoglide_ros.planning.trajectory import plan_ruckig

NS = 1_000_000_000
FRICTION = {'arm_a.friction.coulomb': 8.0, 'arm_c.friction.viscous': 40.0}


@pytest.fixture
def start(ros_context, executor):
    return trajectory_starter(ros_context, executor)


def test_fused_feedforward_is_the_dynamics_nodes_forces_of_the_exact_setpoints(
        start, ros_context, executor):
    """A ruckig move P1 -> P2 with friction on two axes. Each joint_feedforward of the
    trajectory node carries its setpoint's stamp, q and q-dot, and the drive forces of the
    planned state; a dynamics node fed joint_setpoints_full publishes the very same efforts."""
    dynamics = DynamicsNode(
        context=ros_context, namespace=NAMESPACE,
        cli_args=['--ros-args', '--params-file', CONFIG, '-r',
                  'joint_feedforward:=feedforward_of_dynamics_node'],
        parameter_overrides=[Parameter('acceleration_source', value='trajectory')]
        + [Parameter(k, value=v) for k, v in FRICTION.items()])
    executor.add_node(dynamics)
    h, node = start(generator='ruckig', publish_feedforward=True, diagnostics_period=0.2,
                    **FAST, **FRICTION)
    fused, theirs, diagnostics = [], [], []
    h.node.create_subscription(JointState, 'joint_feedforward', fused.append, 1000)
    h.node.create_subscription(JointState, 'feedforward_of_dynamics_node', theirs.append, 1000)
    h.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    assert spin_until(executor, lambda: len(fused) > 5 and len(theirs) > 5, 10.0)
    moving = h.wait_status('moving', after=0)
    h.wait_status('arrived', after=0)
    h.spin(0.5)
    start_ns = int({v.key: v.value for v in moving.values}['start_time'])
    move = plan_ruckig(P1, ZERO, ZERO, P2, FAST['max_velocity'], FAST['max_acceleration'],
                       FAST['max_jerk'])
    params = robot_with(FRICTION)
    stamps = np.array([stamp_ns(m.header.stamp) for m in fused])
    inside = (stamps >= start_ns) & (stamps <= start_ns + move.duration * NS)
    # the whole move, sampled (a loaded machine skips ticks, so no count of the 500 Hz)
    assert inside.sum() >= 20
    assert np.ptp(stamps[inside]) >= 0.8 * move.duration * NS
    q, qd, qdd = move.at((stamps[inside] - start_ns) / NS)
    effort = np.array([m.effort for m in fused])[inside]
    np.testing.assert_allclose(effort, drive_forces(params, q, qd, qdd), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.array([m.position for m in fused])[inside], q)
    assert all(list(m.name) == NAMES for m in fused)
    # the same code path: where both published a stamp, the efforts are identical
    by_stamp = {stamp_ns(m.header.stamp): m.effort for m in theirs}
    common = [m for m in fused if stamp_ns(m.header.stamp) in by_stamp]
    assert len(common) > 0.5 * len(fused)
    for m in common:
        assert list(m.effort) == list(by_stamp[stamp_ns(m.header.stamp)])
    status = [s for d in diagnostics for s in d.status
              if s.name == 'isoglide_ros: trajectory_node'
              and s.hardware_id == f'{NAMESPACE}/trajectory_node']
    values = {v.key: v.value for v in status[-1].values}
    assert values['publish_feedforward'] == 'True'
    assert int(values['feedforward published']) > 100
    assert values['model terms'] == 'full'


def robot_with(overrides):
    """The shipped robot with dotted-name overrides."""
    return type(PARAMS).from_flat({**PARAMS.to_flat(), **overrides})
