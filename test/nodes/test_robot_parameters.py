"""A node refuses a parameter file the schema refuses, naming the parameter; ROS alone
would ignore a misspelt name and start on the defaults."""

import numpy as np
import pytest
from rclpy.node import Node

from isoglide_ros.errors import ParameterError
from isoglide_ros.nodes.parameters import declare_robot_parameters
from isoglide_ros.model.params import RobotParams

from node_helpers import CONFIG, spin_until


def robot_file(tmp_path, old, new):
    with open(CONFIG) as f:
        text = f.read()
    assert old in text
    path = tmp_path / 'robot.yaml'
    path.write_text(text.replace(old, new, 1))
    return str(path)


@pytest.mark.parametrize('old,new,match', [
    ('slider_mass: 0.98', 'slider_mas: 0.98', r'arm_a\.slider_mas: unknown parameter'),
    ('{length: 0.63, mass: 6.17', '{lenght: 0.63, mass: 6.17', r'arm_a\.link2\.lenght: unknown'),
    ('elbow: -1', 'elbow: 3', r'arm_a\.elbow: elbow must be -1 or 1'),
    ('{mass: 5.66,', '{mass: -5.66,', r'platform\.mass: must be > 0'),
    ("{mass: 5.66,", "{mass: true,", r"platform\.mass: expected a number"),
    ('gravity: [0.0, 0.0, -9.81]', 'gravity: [0.0, -9.81]', r'gravity: expected an array of 3'),
])
def test_bad_files_are_refused_naming_the_parameter(ros_context, tmp_path, old, new, match):
    path = robot_file(tmp_path, old, new)
    node = Node('robot_parameters_test', context=ros_context,
                cli_args=['--ros-args', '--params-file', path])
    try:
        with pytest.raises(ParameterError, match=match):
            declare_robot_parameters(node)
    finally:
        node.destroy_node()


def test_the_shipped_file_and_other_nodes_parameters_pass(ros_context):
    node = Node('robot_parameters_test', context=ros_context,
                cli_args=['--ros-args', '--params-file', CONFIG, '-p', 'rate:=250.0'])
    try:
        assert declare_robot_parameters(node) == RobotParams()
    finally:
        node.destroy_node()


# --- integers for doubles, as users write them (issue 8) ------------------------------------

def node_classes():
    from isoglide_ros.nodes.dynamics_node import DynamicsNode
    from isoglide_ros.nodes.simulator_node import SimulatorNode
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode
    # each with one of its own double parameters given as an integer, and its value
    return [(DynamicsNode, 'stamp_gap_timeout', 1), (TrajectoryNode, 'rate', 250),
            (SimulatorNode, 'kp', [2000, 1500, 1000])]


@pytest.fixture(params=[0, 1, 2], ids=['dynamics_node', 'trajectory_node', 'simulator_node'])
def integer_node(request, ros_context, tmp_path):
    """A node started on a file that writes `mass: 6` and `rail_offset: [0, 0]`, with one of
    its own doubles given as an integer with -p."""
    cls, own, value = node_classes()[request.param]
    path = robot_file(tmp_path, '{mass: 5.66,', '{mass: 6,')
    text = open(path).read().replace('rail_offset: [0.0, 0.0]', 'rail_offset: [0, 0]', 1)
    open(path, 'w').write(text)
    literal = str(value).replace(' ', '')
    node = cls(context=ros_context, cli_args=['--ros-args', '--params-file', path,
                                              '-p', f'{own}:={literal}'])
    yield node, own, value
    node.destroy_node()


def test_integers_in_the_file_and_with_p_are_doubles(integer_node):
    from rclpy.parameter import Parameter
    node, own, value = integer_node
    mass = node.get_parameter('platform.mass')
    assert mass.type_ == Parameter.Type.DOUBLE and mass.value == 6.0
    rail = node.get_parameter('arm_a.rail_offset')
    assert rail.type_ == Parameter.Type.DOUBLE_ARRAY and list(rail.value) == [0.0, 0.0]
    mine = node.get_parameter(own)
    assert mine.type_ in (Parameter.Type.DOUBLE, Parameter.Type.DOUBLE_ARRAY)
    assert list(np.atleast_1d(mine.value)) == [float(v) for v in np.atleast_1d(value)]


def set_over_service(ros_context, executor, node, parameters):
    """Set parameters through the node's real parameter service; the SetParametersResults."""
    from rclpy.parameter_client import AsyncParameterClient
    client_node = Node('parameter_client', context=ros_context)
    executor.add_node(node)
    executor.add_node(client_node)
    try:
        client = AsyncParameterClient(client_node, node.get_fully_qualified_name())
        assert spin_until(executor, client.services_are_ready, timeout=10.0)
        future = client.set_parameters(parameters)
        assert spin_until(executor, future.done, timeout=10.0)
        return future.result().results
    finally:
        executor.remove_node(node)
        executor.remove_node(client_node)
        client_node.destroy_node()


def test_integers_over_the_parameter_service(integer_node, ros_context, executor):
    from rclpy.parameter import Parameter
    node, _, _ = integer_node
    results = set_over_service(ros_context, executor, node, [
        Parameter('platform.mass', value=7), Parameter('arm_b.joint_offset', value=[0, 0]),
        Parameter('arm_c.drive.force_limit', value=650)])
    assert all(r.successful for r in results), [r.reason for r in results]
    assert node.get_parameter('platform.mass').value == 7.0
    assert node.get_parameter('platform.mass').type_ == Parameter.Type.DOUBLE
    assert node.get_parameter('arm_c.drive.force_limit').value == 650.0
    # strings, booleans and out-of-range values stay refused, with the reason
    for bad, why in ((Parameter('platform.mass', value='heavy'), 'type'),
                     (Parameter('platform.mass', value=True), 'type'),
                     (Parameter('platform.mass', value=-3), 'out of range'),
                     (Parameter('platform.mass', value=0), 'platform.mass: must be > 0')):
        (result,) = set_over_service(ros_context, executor, node, [bad])
        assert not result.successful and why in result.reason, result.reason
        assert node.get_parameter('platform.mass').value == 7.0
