"""The robot as ROS and simulators describe robots (no ROS): a tree of links and joints
from a RobotParams, written as URDF or xacro (with a ``<ros2_control>`` block) or as MJCF
(MuJoCo, the loops closed by equality constraints); every joint of that tree from the
active ones (the passive joints from the model's kinematics), its transforms, and the
drive forces as arrows.

- :mod:`~isoglide_ros.description.tree`: the links, joints and loop closures;
- :mod:`~isoglide_ros.description.urdf`: URDF and xacro text;
- :mod:`~isoglide_ros.description.mjcf`: MJCF text;
- :mod:`~isoglide_ros.description.state`: full joint states and the tree's transforms;
- :mod:`~isoglide_ros.description.poses`: the bodies' poses from the closed-form kernel;
- :mod:`~isoglide_ros.description.markers`: force arrows, scaled and coloured against the
  drive limits;
- :mod:`~isoglide_ros.description.robot_state`: what the robot_state node makes of a
  message (full joint states, transforms, arrows, each visual at most once per period).
"""

from isoglide_ros.description.markers import Arrow, force_arrows, force_colour
from isoglide_ros.description.mjcf import mjcf_text
from isoglide_ros.description.poses import body_poses
from isoglide_ros.description.robot_state import FullState, RobotState
from isoglide_ros.description.state import (
    full_joint_names, full_positions, full_velocities, joint_transforms, link_poses,
    positions_by_name, static_transforms)
from isoglide_ros.description.tree import (
    BASE, CARRIER, PLATFORM, Closure, Description, Inertial, Joint, Link, Origin, Shape,
    describe, joint_ranges, passive_joint_names)
from isoglide_ros.description.urdf import MOCK, TOPIC, Hardware, urdf_text, xacro_text

__all__ = ['Arrow', 'BASE', 'CARRIER', 'Closure', 'Description', 'FullState', 'Hardware',
           'Inertial', 'Joint', 'Link', 'MOCK', 'Origin', 'PLATFORM', 'RobotState', 'Shape',
           'TOPIC', 'body_poses',
           'describe', 'force_arrows', 'force_colour', 'full_joint_names', 'full_positions',
           'full_velocities', 'joint_ranges', 'joint_transforms', 'link_poses', 'mjcf_text',
           'passive_joint_names', 'positions_by_name', 'static_transforms', 'urdf_text',
           'xacro_text']
