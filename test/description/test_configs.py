"""config/'s controller, RViz and Foxglove files against the URDF and the nodes' topics.

The controllers cannot run here (no ros2_control): the file is checked against what
ros2_controllers' Jazzy sources say (read with the search tool's fetch, branch jazzy,
joint_trajectory_controller 4.42.1): the parameter names of
joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml and
joint_state_broadcaster/src/joint_state_broadcaster_parameters.yaml, the interface rules
of joint_trajectory_controller/include/joint_trajectory_controller/
validate_jtc_parameters.hpp, and that the joints and interfaces exist in the URDF's
<ros2_control> block (the controller manager refuses to claim others)."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

from isoglide_ros.description import describe, urdf_text
from isoglide_ros.description.urdf import JTC_STATE_INTERFACES
from isoglide_ros.model.params import RobotParams
from isoglide_ros.nodes import robot_state_node

CONFIG = Path(__file__).resolve().parents[2] / 'config'
# joint_trajectory_controller_parameters.yaml (jazzy): top-level names, gains.<joint>.*,
# constraints.* and constraints.<joint>.*
JTC_PARAMETERS = {
    'joints', 'command_joints', 'command_interfaces', 'state_interfaces', 'speed_scaling',
    'allow_partial_joints_goal', 'open_loop_control', 'interpolate_from_desired_state',
    'allow_integration_in_goal_trajectories',
    'set_last_command_interface_value_as_state_on_activation', 'action_monitor_rate',
    'interpolation_method', 'allow_nonzero_velocity_at_trajectory_end', 'cmd_timeout',
    'gains', 'constraints'}
JTC_CONSTRAINTS = {'stopped_velocity_tolerance', 'goal_time', 'decelerate_on_cancel'}
JTC_COMMAND = {'position', 'velocity', 'acceleration', 'effort'}   # subset_of
JTC_STATE = {'position', 'velocity', 'acceleration'}
JSB_PARAMETERS = {'use_local_topics', 'joints', 'extra_joints', 'interfaces',
                  'map_interface_to_joint_state', 'use_urdf_to_filter', 'frame_id',
                  'publish_dynamic_joint_states'}


def command_combination_problem(interfaces):
    """validate_jtc_parameters.hpp, command_interface_type_combinations, as written there."""
    if 'velocity' in interfaces and len(interfaces) > 1 and 'position' not in interfaces:
        return "'velocity' command interface alone or with 'position'"
    if 'acceleration' in interfaces and not ('velocity' in interfaces
                                             or 'position' in interfaces):
        return "'acceleration' needs 'velocity' and 'position'"
    if 'effort' in interfaces and not (len(interfaces) == 1 or (
            len(interfaces) == 2 and 'position' in interfaces)):
        return "'effort' alone or with a 'position' interface"
    return None


def state_combination_problem(interfaces):
    """validate_jtc_parameters.hpp, state_interface_type_combinations."""
    if 'velocity' in interfaces and 'position' not in interfaces:
        return "'velocity' needs 'position'"
    if 'acceleration' in interfaces and not {'position', 'velocity'} <= set(interfaces):
        return "'acceleration' needs 'position' and 'velocity'"
    return None


def urdf_interfaces():
    """{joint: (command interfaces, state interfaces)} of the default URDF's ros2_control."""
    root = ET.fromstring(urdf_text(describe(RobotParams())).split('?>', 1)[1])
    return {j.get('name'): ([c.get('name') for c in j.findall('command_interface')],
                            [s.get('name') for s in j.findall('state_interface')])
            for j in root.find('ros2_control').findall('joint')}


def test_the_rule_ports_refuse_what_jtc_refuses():
    assert command_combination_problem(['position', 'effort']) is None
    assert command_combination_problem(['effort']) is None
    assert command_combination_problem(['position', 'velocity', 'effort'])
    assert command_combination_problem(['velocity', 'effort'])
    assert state_combination_problem(['velocity'])
    assert state_combination_problem(['position', 'velocity']) is None


def test_controllers_match_the_urdf_and_jtcs_rules():
    document = yaml.safe_load((CONFIG / 'ros2_controllers.yaml').read_text())
    manager = document['controller_manager']['ros__parameters']
    assert manager['joint_trajectory_controller']['type'] == \
        'joint_trajectory_controller/JointTrajectoryController'
    assert manager['joint_state_broadcaster']['type'] == \
        'joint_state_broadcaster/JointStateBroadcaster'
    joints = urdf_interfaces()
    assert list(joints) == list(RobotParams().joint_names)
    jtc = document['joint_trajectory_controller']['ros__parameters']
    assert set(jtc) <= JTC_PARAMETERS, set(jtc) - JTC_PARAMETERS
    assert set(jtc.get('constraints', {})) <= JTC_CONSTRAINTS | set(jtc['joints'])
    assert jtc['joints'] == list(joints)
    assert jtc['command_interfaces'] == ['position', 'effort']
    assert set(jtc['command_interfaces']) <= JTC_COMMAND
    assert set(jtc['state_interfaces']) <= JTC_STATE
    assert tuple(jtc['state_interfaces']) == JTC_STATE_INTERFACES
    assert command_combination_problem(jtc['command_interfaces']) is None
    assert state_combination_problem(jtc['state_interfaces']) is None
    for name in jtc['joints']:
        commands, states = joints[name]
        assert set(jtc['command_interfaces']) <= set(commands), name
        assert set(jtc['state_interfaces']) <= set(states), name
    jsb = document['joint_state_broadcaster']['ros__parameters']
    assert set(jsb) <= JSB_PARAMETERS
    assert jsb['joints'] == list(joints)
    for name in jsb['joints']:
        assert set(jsb['interfaces']) <= set(joints[name][1]), name


def test_rviz_shows_the_description_and_the_arrows():
    config = yaml.safe_load((CONFIG / 'isoglide_t3.rviz').read_text())
    manager = config['Visualization Manager']
    displays = {d['Class'].split('/')[-1]: d for d in manager['Displays']}
    robot = displays['RobotModel']
    assert robot['Description Source'] == 'Topic'
    assert robot['Description Topic']['Value'] == '/' + robot_state_node.DESCRIPTION_TOPIC
    assert robot['Description Topic']['Durability Policy'] == 'Transient Local'
    assert displays['MarkerArray']['Topic']['Value'] == '/' + robot_state_node.MARKER_TOPIC
    assert manager['Global Options']['Fixed Frame'] == 'base_link'


def test_foxglove_layout_shows_the_robot_and_plots_the_packages_topics():
    layout = json.loads((CONFIG / 'isoglide_t3.foxglove.json').read_text())
    panels = layout['configById']

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node['first']) + leaves(node['second'])

    assert sorted(leaves(layout['layout'])) == sorted(panels)
    urdf = panels['3D!robot']['layers']['robot']
    assert urdf['topic'] == '/' + robot_state_node.DESCRIPTION_TOPIC
    assert urdf['jointStatesTopic'] == '/' + robot_state_node.FULL_TOPIC
    assert panels['3D!robot']['topics'] == {'/' + robot_state_node.MARKER_TOPIC: {
        'visible': True}}
    topics = set()
    for name, panel in panels.items():
        for path in panel.get('paths', []):
            topic, _, field = path['value'].partition('.')
            topics.add(topic)
            assert field.split('[')[0] in ('position', 'velocity', 'effort'), path
            assert int(field.split('[')[1].rstrip(']')) < 3, path
    assert topics == {'/joint_setpoints', '/joint_states', '/joint_feedforward'}
