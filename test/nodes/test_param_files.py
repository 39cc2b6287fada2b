"""A node's own section of a parameter file beats the shared /** section, in either order;
-p beats both (rclpy alone lets the later section win: shown first)."""

import pytest
from rclpy.node import Node

from isoglide_ros.nodes.param_files import section_matches, own_sections_first
from isoglide_ros.nodes.parameters import robot_params_of
from isoglide_ros.nodes.simulator_node import SimulatorNode

SHARED = '/**:\n  ros__parameters:\n    platform: {mass: 5.0}\n    arm_a: {slider_mass: 2.0}\n'
OWN = ('simulator_node:\n  ros__parameters:\n    platform: {mass: 9.0}\n'
       '    effort_noise: 0.5\n')


@pytest.fixture
def files(tmp_path):
    node_first, shared_first = tmp_path / 'node_first.yaml', tmp_path / 'shared_first.yaml'
    node_first.write_text(OWN + SHARED)
    shared_first.write_text(SHARED + OWN)
    return {'node section first': node_first, 'shared section first': shared_first}


def test_rclpy_alone_lets_the_later_section_win(ros_context, files):
    """The premise of param_files: without it, the order in the file decides."""
    values = {}
    for order, path in files.items():
        node = Node('simulator_node', context=ros_context,
                    cli_args=['--ros-args', '--params-file', str(path)])
        values[order] = node._parameter_overrides['platform.mass'].value
        node.destroy_node()
    assert values == {'node section first': 5.0, 'shared section first': 9.0}


@pytest.mark.parametrize('order', ['node section first', 'shared section first'])
def test_the_simulator_plays_its_own_robot(ros_context, files, order):
    args = ['--ros-args', '--params-file', str(files[order])]
    node = SimulatorNode(context=ros_context, cli_args=args)
    try:
        robot = robot_params_of(node)
        assert robot.platform.mass == 9.0            # its own section
        assert robot.arm_a.slider_mass == 2.0        # the shared one where it says nothing
        assert node.get_parameter('effort_noise').value == 0.5
    finally:
        node.destroy_node()
    node = SimulatorNode(context=ros_context, cli_args=args + ['-p', 'platform.mass:=7.5'])
    try:
        assert robot_params_of(node).platform.mass == 7.5   # the command line beats files
    finally:
        node.destroy_node()


def test_wildcards_and_namespaces(ros_context, tmp_path):
    """The exact section of a namespaced node beats '/**/name' and '/**', whatever the
    order; wildcard sections merge in file order."""
    path = tmp_path / 'p.yaml'
    path.write_text('/robot1/simulator_node:\n  ros__parameters: {platform: {mass: 9.0}}\n'
                    '/**/simulator_node:\n  ros__parameters: {platform: {mass: 6.0},'
                    ' gravity: [0.0, 0.0, -9.8]}\n'
                    '/**:\n  ros__parameters: {platform: {mass: 5.0}}\n'
                    'other_node:\n  ros__parameters: {platform: {mass: 1.0}}\n')
    args = ['--ros-args', '--params-file', str(path)]
    node = Node('simulator_node', namespace='robot1', context=ros_context, cli_args=args)
    try:
        overrides = node._parameter_overrides
        assert overrides['platform.mass'].value == 5.0          # rclpy: the last one
        assert own_sections_first(node, cli_args=args, args=[]) == ['platform.mass']
        assert overrides['platform.mass'].value == 9.0
        assert list(overrides['gravity'].value) == [0.0, 0.0, -9.8]
    finally:
        node.destroy_node()
    matches = section_matches
    assert matches('/**', '/a/b') and matches('/**/b', '/a/b') and matches('/*/b', '/a/b')
    assert not matches('/*/b', '/b') and matches('/**/b', '/b') and not matches('/a/*', '/b/c')


def test_the_tuning_demo_file(ros_context):
    """config/tuning_demo.yaml: the simulator plays its own robot, the others the nominal."""
    import os
    from isoglide_ros.model.params import RobotParams
    path = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'tuning_demo.yaml')
    nominal = RobotParams.from_yaml(path)
    real = RobotParams.from_yaml(path, 'simulator_node')
    assert nominal == RobotParams.from_yaml(os.path.join(os.path.dirname(path),
                                                         'isoglide_t3.yaml'))
    assert real.platform.mass == 8.16 and real.arm_b.friction.coulomb == 4.0
    node = SimulatorNode(context=ros_context, cli_args=['--ros-args', '--params-file', path])
    try:
        assert robot_params_of(node) == real
        assert node.get_parameter('effort_noise').value == 1.0
    finally:
        node.destroy_node()
