"""A node refuses a parameter file the schema refuses, naming the parameter; ROS alone
would ignore a misspelt name and start on the defaults."""

import pytest
from rclpy.node import Node

from isoglide_ros.errors import ParameterError
from isoglide_ros.nodes.robot_parameters import declare_robot_parameters
from isoglide_ros.params import RobotParams

from node_helpers import CONFIG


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
    ('{mass: 5.66,', '{mass: 6,', r'platform\.mass: wrong type'),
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
