"""The Isoglide T3 as ROS shows and controls robots: its description at launch time, the
passive joints and TF, optionally RViz and a ros2_control bring-up (doc/description.md).

    ros2 launch isoglide_ros description.launch.py [params_file:=<yaml>] [namespace:=<ns>]
        [use_robot_state_publisher:=false] [use_rviz:=true]
        [use_ros2_control:=true] [hardware_plugin:=<plugin>]

- robot_description: the URDF made from params_file (isoglide_ros.description, what the
  `describe` command writes), handed to robot_state_publisher as its parameter; it
  republishes it on robot_description (transient local), where the controller manager and
  RViz read it.
- robot_state_node: joint_states (the sliders) -> full_joint_states (every URDF joint) ->
  robot_state_publisher's joint_states -> /tf; feedforward arrows on feedforward_markers.
  With use_robot_state_publisher:=false the node publishes the description and the TF
  itself.
- use_rviz:=true: rviz2 with config/isoglide_t3.rviz.
- use_ros2_control:=true: the controller manager (ros2_control_node) with
  config/ros2_controllers.yaml, and spawners of joint_state_broadcaster (its joint_states
  feed robot_state_node) and joint_trajectory_controller (position + effort); the URDF's
  hardware is hardware_plugin (mock_components/GenericSystem by default).

Start it beside isoglide.launch.py (use_simulator:=false with ros2_control: JSB then
publishes joint_states).
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'isoglide_ros'
MOCK = 'mock_components/GenericSystem'


def config(name):
    return PathJoinSubstitution([FindPackageShare(PACKAGE), 'config', name])


def robot_urdf(path, plugin):
    """The URDF of the parameter file at `path`, or RuntimeError in one line (launch logs
    an exception raised by an OpaqueFunction as one line and exits 1)."""
    if not os.path.isfile(path) or not os.access(path, os.R_OK):
        raise RuntimeError(f'params_file:={path}: no such readable file (give the path of '
                           'a ROS 2 parameter file, e.g. config/isoglide_t3.yaml)')
    from isoglide_ros.description import Hardware, describe, urdf_text
    from isoglide_ros.errors import IsoglideError
    from isoglide_ros.model.params import RobotParams
    try:
        params = RobotParams.from_yaml(path, 'robot_state_node')
        return urdf_text(describe(params), Hardware(plugin=plugin), source=path)
    except IsoglideError as error:
        raise RuntimeError(f'params_file:={path}: {error}') from None


def description_nodes(context):
    """robot_state_publisher with the URDF, the robot_state node, and with ros2_control the
    controller manager: the nodes that need the URDF, made once the file is known."""
    settings = context.launch_configurations
    path, namespace = settings['params_file'], settings['namespace']
    urdf = robot_urdf(path, settings['hardware_plugin'])
    publisher = settings['use_robot_state_publisher'] == 'true'
    nodes = [Node(package=PACKAGE, executable='robot_state_node', name='robot_state_node',
                  namespace=namespace, parameters=[path, {
                      'publish_tf': not publisher, 'publish_robot_description': not publisher}],
                  output='screen', emulate_tty=True)]
    if publisher:
        nodes.append(Node(package='robot_state_publisher', executable='robot_state_publisher',
                          namespace=namespace, parameters=[{'robot_description': urdf}],
                          remappings=[('joint_states', 'full_joint_states')], output='screen'))
    if settings['use_ros2_control'] == 'true':
        nodes.append(Node(package='controller_manager', executable='ros2_control_node',
                          namespace=namespace, parameters=[settings['controllers_file']],
                          output='screen'))
        nodes.append(Node(package='controller_manager', executable='spawner',
                          namespace=namespace,
                          arguments=['joint_state_broadcaster', 'joint_trajectory_controller',
                                     '--param-file', settings['controllers_file']],
                          output='screen'))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=config('isoglide_t3.yaml'),
                              description='ROS 2 params file of the robot'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the nodes and their topics'),
        DeclareLaunchArgument(
            'use_robot_state_publisher', default_value='true', choices=['true', 'false'],
            description='robot_state_publisher turns full_joint_states into TF (false: '
            'robot_state_node publishes the description and the TF itself)'),
        DeclareLaunchArgument('use_rviz', default_value='false', choices=['true', 'false'],
                              description='start rviz2 with config/isoglide_t3.rviz'),
        DeclareLaunchArgument(
            'use_ros2_control', default_value='false', choices=['true', 'false'],
            description='start the controller manager and spawn joint_state_broadcaster '
            'and joint_trajectory_controller (position + effort)'),
        DeclareLaunchArgument('hardware_plugin', default_value=MOCK,
                              description='the ros2_control hardware of the URDF (or '
                              'joint_state_topic_hardware_interface/JointStateTopicSystem)'),
        DeclareLaunchArgument('controllers_file', default_value=config('ros2_controllers.yaml'),
                              description='the controller manager\'s parameter file'),
        OpaqueFunction(function=description_nodes),
        Node(package='rviz2', executable='rviz2', name='rviz2',
             arguments=['-d', config('isoglide_t3.rviz')],
             condition=IfCondition(LaunchConfiguration('use_rviz')), output='screen'),
    ])
