"""launch/description.launch.py without launch installed, as test_launch_file.py checks
isoglide.launch.py: it compiles, uses only the Jazzy launch API of that test's table, and
run against its stand-ins it hands robot_state_publisher the URDF of the parameter file,
remaps full_joint_states to it, and brings up ros2_control with the package's controllers."""

import ast
import py_compile
import types
import xml.etree.ElementTree as ET

import pytest
import yaml

from pkgtest import PACKAGE, REPO
from test_launch_file import API, entry_points, of_type, run_with_stand_ins

from isoglide_ros.description import Hardware, describe, urdf_text
from isoglide_ros.model.params import RobotParams

LAUNCH_FILE = REPO / 'launch' / 'description.launch.py'
CONFIG = REPO / 'config' / 'isoglide_t3.yaml'
CONTROLLERS = REPO / 'config' / 'ros2_controllers.yaml'
DEFAULTS = {'params_file': str(CONFIG), 'namespace': '', 'use_robot_state_publisher': 'true',
            'use_rviz': 'false', 'use_ros2_control': 'false',
            'hardware_plugin': 'mock_components/GenericSystem',
            'controllers_file': str(CONTROLLERS)}


@pytest.fixture
def launch(monkeypatch):
    """(generate_launch_description(), the file's namespace), built from the stand-ins."""
    namespace = run_with_stand_ins(monkeypatch, LAUNCH_FILE)
    return namespace['generate_launch_description'](), namespace


def nodes_for(launch, **settings):
    """The nodes the file's OpaqueFunction makes for these launch arguments."""
    description, _ = launch
    (function,) = of_type(description, 'OpaqueFunction')
    context = types.SimpleNamespace(launch_configurations={**DEFAULTS, **settings})
    return {n['executable']: n for n in function['function'](context)}


def test_compiles(tmp_path):
    py_compile.compile(str(LAUNCH_FILE), cfile=str(tmp_path / 'launch.pyc'), doraise=True)


def test_imports_only_jazzy_launch_api():
    for node in ast.walk(ast.parse(LAUNCH_FILE.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module.startswith('launch'):
            for alias in node.names:
                assert alias.name in API.get(node.module, {}), (
                    f'from {node.module} import {alias.name}: not in the checked API')


def test_arguments_are_declared_and_described(launch):
    description, _ = launch
    declared = {a['name']: a for a in of_type(description, 'DeclareLaunchArgument')}
    assert set(declared) == set(DEFAULTS)
    for argument in declared.values():
        assert argument['description'], argument['name']
    for name in ('params_file', 'controllers_file'):
        share, *rest = declared[name]['default_value']['substitutions']
        assert share['package'] == PACKAGE and REPO.joinpath(*rest).is_file(), rest


def test_robot_state_publisher_gets_the_files_urdf_and_full_joint_states(launch):
    nodes = nodes_for(launch)
    assert set(nodes) == {'robot_state_node', 'robot_state_publisher'}
    publisher = nodes['robot_state_publisher']
    assert publisher['package'] == 'robot_state_publisher'
    (parameters,) = publisher['parameters']
    expected = urdf_text(describe(RobotParams.from_yaml(CONFIG)), Hardware(), str(CONFIG))
    assert parameters['robot_description'] == expected
    assert publisher['remappings'] == [('joint_states', 'full_joint_states')]
    node = nodes['robot_state_node']
    assert node['package'] == PACKAGE and 'robot_state_node' in entry_points()
    assert node['parameters'] == [str(CONFIG), {'publish_tf': False,
                                                'publish_robot_description': False}]


def test_without_robot_state_publisher_the_node_publishes_tf(launch):
    nodes = nodes_for(launch, use_robot_state_publisher='false', namespace='arm1')
    assert set(nodes) == {'robot_state_node'}
    assert nodes['robot_state_node']['parameters'][1] == {'publish_tf': True,
                                                          'publish_robot_description': True}
    assert nodes['robot_state_node']['namespace'] == 'arm1'


def test_ros2_control_bring_up_spawns_the_packages_controllers(launch):
    nodes = nodes_for(launch, use_ros2_control='true', hardware_plugin=(
        'joint_state_topic_hardware_interface/JointStateTopicSystem'))
    manager, spawner = nodes['ros2_control_node'], nodes['spawner']
    assert manager['package'] == spawner['package'] == 'controller_manager'
    assert manager['parameters'] == [str(CONTROLLERS)]
    controllers = yaml.safe_load(CONTROLLERS.read_text())['controller_manager']['ros__parameters']
    *names, option, path = spawner['arguments']
    assert option == '--param-file' and path == str(CONTROLLERS)
    assert names and all(name in controllers for name in names)
    urdf = nodes['robot_state_publisher']['parameters'][0]['robot_description']
    plugin = ET.fromstring(urdf.split('?>', 1)[1]).findtext('ros2_control/hardware/plugin')
    assert plugin == 'joint_state_topic_hardware_interface/JointStateTopicSystem'


def test_a_bad_params_file_stops_the_launch_in_one_line(launch, tmp_path):
    with pytest.raises(RuntimeError, match=r'params_file:=\S+missing\.yaml: no such'):
        nodes_for(launch, params_file=str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    platform: {mass: -1.0}\n')
    with pytest.raises(RuntimeError, match=r'bad\.yaml: platform\.mass'):
        nodes_for(launch, params_file=str(bad))


def test_rviz_is_optional_with_the_packages_config(launch):
    description, _ = launch
    (rviz,) = [n for n in of_type(description, 'Node') if n['executable'] == 'rviz2']
    assert rviz['condition']['predicate_expression']['variable_name'] == 'use_rviz'
    share, *rest = rviz['arguments'][1]['substitutions']
    assert rviz['arguments'][0] == '-d' and REPO.joinpath(*rest).is_file()
