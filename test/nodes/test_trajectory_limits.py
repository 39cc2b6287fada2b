"""The trajectory node and the drives' ratings (issue 8): goals that need more force or
speed than the drives have are refused at their first failing point; retunes that would
leave the held position or the running move unsafe are refused over the parameter service."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from node_helpers import spin_until
from trajectory_harness import NAMES, NAMESPACE, P1, P2, PARAMS, paper_profile, trajectory_starter
from isoglide_ros.model.dynamics import gravity_forces, inverse_dynamics


@pytest.fixture
def start(ros_context, executor):
    return trajectory_starter(ros_context, executor)


def status_values(status):
    return {v.key: v.value for v in status.values}


def test_a_goal_beyond_the_force_limit_is_refused_at_its_first_failing_point(start):
    """P1 -> P2 in 0.5 s with F_c limited to 260 N: the move down first unloads axis c, then
    brakes it and needs more than 260 N. The node refuses it with the first failing time,
    axis and force, which agree with the model evaluated here on a fine grid."""
    limit = 260.0
    h, _ = start(goals=[], duration=0.5, max_velocity=[2.0] * 3,
                 max_acceleration=[20.0] * 3, **{'arm_c.drive.force_limit': limit})
    h.send_joint_goal(NAMES, P2)
    refused = status_values(h.wait_status('refused'))
    assert 'force limit' in refused['reason'] and 'axis c' in refused['reason']
    assert refused['failing_axis'] == 'c'
    value = float(refused['failing_value'].split()[0])
    assert value > limit and refused['failing_value'].endswith(' N')
    t = np.linspace(0.0, 0.5, 50001)
    forces = inverse_dynamics(PARAMS, *paper_profile(t, 0.5))[:, 2]
    first = t[np.argmax(np.abs(forces) > limit)]
    failing = float(refused['failing_time'])
    assert first - 1e-5 <= failing <= first + 0.79e-3 / 0.94   # within one path step
    # the robot holds where it was
    h.spin(0.2)
    assert np.array_equal(h.stream()[1][-1], P1)


def test_a_goal_beyond_the_velocity_limit_is_refused(start):
    """Axis b rated 0.05 m/s: the paper's move in 10 s peaks at 0.047 m/s (accepted), in 5 s
    at 0.094 m/s (refused, velocity)."""
    h, node = start(goals=[], duration=5.0, **{'arm_b.drive.velocity_limit': 0.05})
    h.send_joint_goal(NAMES, P2)
    refused = status_values(h.wait_status('refused'))
    assert refused['failing_axis'] == 'b' and refused['failing_value'].endswith(' m/s')
    assert 'velocity limit' in refused['reason']
    assert 0.05 < float(refused['failing_value'].split()[0]) <= 0.094
    node.set_parameters([Parameter('duration', value=10.0)])
    h.send_joint_goal(NAMES, P2)
    h.wait_status('moving')


def set_over_service(h, parameters):
    client = AsyncParameterClient(h.node, f'{NAMESPACE}/trajectory_node')
    assert client.wait_for_services(timeout_sec=5.0)
    future = client.set_parameters(parameters)
    assert spin_until(h.executor, future.done, 5.0)
    return future.result().results


def test_retunes_that_would_leave_the_robot_unsafe_are_refused(start):
    """The issue's case: rail_offset [-1.5, -1.5] on arm a while the robot holds: refused,
    naming the held position. During a move, a force limit below what the rest of the move
    needs: refused. A harmless change is taken."""
    h, node = start(goals=[], duration=3.0)   # peak 0.16 m/s: within max_velocity
    (result,) = set_over_service(h, [Parameter('arm_a.rail_offset', value=[-1.5, -1.5])])
    assert not result.successful
    assert 'the held position' in result.reason and 'out of reach' in result.reason
    assert list(node.get_parameter('arm_a.rail_offset').value) == [0.0, 0.0]
    h.send_joint_goal(NAMES, P2)
    h.wait_status('moving')
    holding = gravity_forces(PARAMS, P2)[2]      # 255 N at P2; the move needs at least that
    (result,) = set_over_service(h, [Parameter('arm_c.drive.force_limit', value=200.0)])
    assert not result.successful
    assert 'the rest of the current move' in result.reason and 'force limit' in result.reason
    assert holding > 200.0
    (result,) = set_over_service(h, [Parameter('platform.mass', value=6.0)])
    assert result.successful, result.reason
    h.wait_status('arrived')
    assert np.allclose(h.stream()[1][-1], P2)


def test_a_robot_file_change_that_is_safe_applies(start):
    h, node = start(goals=[])
    (result,) = set_over_service(h, [Parameter('arm_b.drive.force_limit', value=450.0)])
    assert result.successful, result.reason
    assert node._robot.force_limits == (600.0, 450.0, 600.0)


TIME_OPTIMAL = dict(generator='time_optimal', goals=[], rate=1000.0,
                    max_velocity=[5.0] * 3, max_acceleration=[100.0] * 3,
                    **{f'arm_{a}.drive.force_limit': 300.0 for a in 'abc'})


def test_time_optimal_streams_the_fastest_move_within_the_drives(start):
    """|F| <= 300 N, |q-dot| <= 2 m/s: P1 -> P2 in 0.574 s (TOPP-RA: 0.574 s). Every
    setpoint is the planned move at its stamp, and its drive forces, by the model at the
    setpoint's q, q-dot, q-ddot, are within the limit to 0.1 %."""
    from isoglide_ros.model.dynamics import drive_forces
    from isoglide_ros.planning.time_optimal import plan_time_optimal
    h, node = start(**TIME_OPTIMAL)
    h.send_joint_goal(NAMES, P2)
    moving = status_values(h.wait_status('moving'))
    h.wait_status('arrived')
    assert moving['generator'] == 'time_optimal'
    duration = float(moving['duration'])
    assert abs(duration - 0.574) < 0.0015
    stamps, q, qd_, qdd = h.full_stream()
    start_ns = int(moving['start_time'])
    # from the first setpoint after the start (at the start the stream gives the state it
    # started from, q-ddot 0; the profile's acceleration steps there)
    inside = (stamps > start_ns) & (stamps <= start_ns + duration * 1e9)
    assert inside.sum() > 0.4 * duration * 1000
    move = plan_time_optimal(node._robot, P1, np.zeros(3), np.zeros(3), P2, [5.0] * 3,
                             [100.0] * 3)
    expected = move.at((stamps[inside] - start_ns) / 1e9)
    for got, want in zip((q[inside], qd_[inside], qdd[inside]), expected):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    forces = drive_forces(node._robot, q[inside], qd_[inside], qdd[inside])
    assert np.abs(forces).max() <= 300.0 * (1 + 1e-3)
    assert np.abs(forces).max() > 299.0          # and it uses the drives


def test_a_goal_during_a_time_optimal_move_brakes_without_a_jump(start):
    from isoglide_ros.model.dynamics import drive_forces
    h, node = start(**TIME_OPTIMAL)
    h.send_joint_goal(NAMES, P2)
    h.wait_status('moving')
    h.spin(0.25)                                  # mid-move, at speed
    h.send_joint_goal(NAMES, P1)                  # back: brake along the line, then go
    h.wait_status('moving')
    h.wait_status('arrived')
    stamps, q, qd, qdd = h.full_stream()
    assert np.array_equal(q[-1], P1)
    steps = np.diff(stamps) / 1e9
    regular = steps < 1.5e-3                      # consecutive setpoints (none skipped)
    # q and q-dot continuous: the change over one step is bounded by speed and acceleration
    assert np.abs(np.diff(q, axis=0)[regular]).max() <= 2.0 * 1.5e-3
    assert np.abs(np.diff(qd, axis=0)[regular]).max() <= 100.0 * 1.5e-3
    forces = drive_forces(node._robot, q, qd, qdd)
    assert np.abs(forces).max() <= 300.0 * (1 + 1e-3)
