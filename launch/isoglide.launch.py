"""The Isoglide T3 pipeline: trajectory, dynamics and (by default) simulator nodes.

    ros2 launch isoglide_ros isoglide.launch.py [params_file:=<yaml>] [namespace:=<ns>]
        [use_simulator:=false] [publish_feedforward:=true]

Goals go to joint_goal / cartesian_goal; joint_setpoints -> dynamics_node ->
joint_feedforward -> simulator_node -> joint_states. With publish_feedforward:=true the
trajectory node publishes joint_feedforward itself (exact planned accelerations, one process
less) and the dynamics node is not started. Without the simulator, a drive subscribes
joint_feedforward instead.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'isoglide_ros'


def check_params_file(context):
    """Stop the launch in one line if the parameter file cannot be read: every node would
    otherwise warn and run the default robot (launch logs the exception and exits 1)."""
    path = context.launch_configurations['params_file']
    if not os.path.isfile(path) or not os.access(path, os.R_OK):
        raise RuntimeError(f'params_file:={path}: no such readable file (give the path of '
                           'a ROS 2 parameter file, e.g. config/isoglide_t3.yaml)')
    return []


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')
    fused = LaunchConfiguration('publish_feedforward')

    def node(executable, parameters=(), **kwargs):
        return Node(package=PACKAGE, executable=executable, name=executable,
                    namespace=namespace, parameters=[params_file, *parameters],
                    output='screen', emulate_tty=True, **kwargs)

    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare(PACKAGE), 'config', 'isoglide_t3.yaml']),
            description='ROS 2 params file of the robot and the nodes'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the three nodes and their topics'),
        DeclareLaunchArgument('use_simulator', default_value='true', choices=['true', 'false'],
                              description='start simulator_node (false: a real drive)'),
        DeclareLaunchArgument(
            'publish_feedforward', default_value='false', choices=['true', 'false'],
            description='the trajectory node publishes joint_feedforward itself (exact, one '
            'process less) instead of the dynamics node'),
        OpaqueFunction(function=check_params_file),
        node('trajectory_node', parameters=[
            {'publish_feedforward': ParameterValue(fused, value_type=bool)}]),
        node('dynamics_node', condition=UnlessCondition(fused)),
        node('simulator_node', condition=IfCondition(LaunchConfiguration('use_simulator'))),
    ])
