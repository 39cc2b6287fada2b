"""The Isoglide T3 pipeline: trajectory, dynamics and (by default) simulator nodes.

    ros2 launch isoglide_ros isoglide.launch.py [params_file:=<yaml>] [namespace:=<ns>]
        [use_simulator:=false]

Goals go to joint_goal / cartesian_goal; joint_setpoints -> dynamics_node ->
joint_feedforward -> simulator_node -> joint_states. Without the simulator, a drive
subscribes joint_feedforward instead.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'isoglide_ros'


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')

    def node(executable, **kwargs):
        return Node(package=PACKAGE, executable=executable, name=executable,
                    namespace=namespace, parameters=[params_file], output='screen',
                    emulate_tty=True, **kwargs)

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
        node(executable='trajectory_node'),
        node(executable='dynamics_node'),
        node(executable='simulator_node',
             condition=IfCondition(LaunchConfiguration('use_simulator'))),
    ])
