"""The Isoglide T3 pipeline: simulator (by default), dynamics and trajectory nodes, the two
managed nodes brought up through their lifecycle transitions.

    ros2 launch isoglide_ros isoglide.launch.py [params_file:=<yaml>] [namespace:=<ns>]
        [use_simulator:=false] [publish_feedforward:=true]

The simulator starts first; the dynamics node and the trajectory node start unconfigured
(autostart false), and launch configures each, then activates it once it is inactive: the
trajectory node then holds where the robot stands (joint_states). Goals go to joint_goal /
cartesian_goal; joint_setpoints -> dynamics_node -> joint_feedforward -> simulator_node ->
joint_states. With publish_feedforward:=true the trajectory node publishes joint_feedforward
itself (exact planned accelerations, one process less) and the dynamics node is not
started. Without the simulator, a drive subscribes joint_feedforward instead.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.conditions import IfCondition, UnlessCondition
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition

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

    def managed(executable, parameters=(), condition=None):
        """The node, unconfigured; configure it, then activate it once it is inactive."""
        lifecycle = LifecycleNode(package=PACKAGE, executable=executable, name=executable,
                                  namespace=namespace,
                                  parameters=[params_file, *parameters, {'autostart': False}],
                                  output='screen', emulate_tty=True, condition=condition)

        def transition(transition_id, **kwargs):
            return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(lifecycle),
                                               transition_id=transition_id), **kwargs)

        activate = RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=lifecycle, start_state='configuring', goal_state='inactive',
            entities=[transition(Transition.TRANSITION_ACTIVATE)]), condition=condition)
        return [lifecycle, activate,
                transition(Transition.TRANSITION_CONFIGURE, condition=condition)]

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
        node('simulator_node', condition=IfCondition(LaunchConfiguration('use_simulator'))),
        *managed('dynamics_node', condition=UnlessCondition(fused)),
        *managed('trajectory_node', parameters=[
            {'publish_feedforward': ParameterValue(fused, value_type=bool)}]),
    ])
