"""The description as URDF, or as xacro with the hardware plugin as an argument (no ROS).

Besides the tree (links with inertials and visuals, joints with the workspace's and the
drives' limits) the file carries a ``<ros2_control>`` block for the three active joints
with what the joint trajectory controller's position + effort mode claims: command
interfaces ``position`` and ``effort``, state interfaces ``position`` (with an initial
value) and ``velocity``, and ``effort`` (the mock mirrors the effort command into it; a
real drive reports its own). The hardware is

- ``mock_components/GenericSystem`` (default), with ``calculate_dynamics`` on, so that the
  velocity state follows the position commands (ros2_control's generic_system.cpp: without
  it only positions are mirrored and the velocity state stays 0);
- ``joint_state_topic_hardware_interface/JointStateTopicSystem`` (or any other plugin
  name), with ``joint_commands_topic``, ``joint_states_topic`` and
  ``trigger_joint_command_threshold`` -1 (a command every cycle: doc/ros2_control.md).

:func:`xacro_text` writes the same document with ``xacro:arg`` for the plugin, the two
topics and the initial positions; `xacro` with its defaults gives :func:`urdf_text`.
"""

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from typing import Any
from dataclasses import dataclass

from isoglide_ros.description.tree import Description, Joint, Link, Origin, Shape
from isoglide_ros.model.paper import P1

MOCK = 'mock_components/GenericSystem'
TOPIC = 'joint_state_topic_hardware_interface/JointStateTopicSystem'
COMMAND_INTERFACES = ('position', 'effort')          # JTC: command_interfaces
STATE_INTERFACES = ('position', 'velocity', 'effort')
JTC_STATE_INTERFACES = ('position', 'velocity')      # what JTC's effort modes need
XACRO_NS = 'http://www.ros.org/wiki/xacro'


@dataclass(frozen=True)
class Hardware:
    """The ``<ros2_control>`` hardware: the plugin and, for a topic bridge, its topics."""

    plugin: str = MOCK
    joint_commands_topic: str = '/isoglide/joint_commands'
    joint_states_topic: str = '/isoglide/joint_states'
    initial_positions: tuple[float, float, float] = P1   # m: the state before any command


def number(value: Any) -> str:
    """A float as the shortest text that reads back exactly."""
    return repr(float(value)) if float(value) != 0.0 else '0.0'


def numbers(values: Iterable[Any]) -> str:
    """Numbers separated by spaces, each as `number` writes it."""
    return ' '.join(number(v) for v in values)


def _origin(parent: ET.Element, origin: Origin) -> None:
    ET.SubElement(parent, 'origin', xyz=numbers(origin.xyz), rpy=numbers(origin.rpy))


def _geometry(parent: ET.Element, shape: Shape) -> None:
    geometry = ET.SubElement(parent, 'geometry')
    if shape.kind == 'box':
        ET.SubElement(geometry, 'box', size=numbers(shape.size))
    elif shape.kind == 'cylinder':
        ET.SubElement(geometry, 'cylinder', radius=number(shape.size[0]),
                      length=number(shape.size[1]))
    else:
        ET.SubElement(geometry, 'sphere', radius=number(shape.size[0]))


def _link(robot: ET.Element, link: Link) -> None:
    element = ET.SubElement(robot, 'link', name=link.name)
    if link.inertial is not None:
        inertial = ET.SubElement(element, 'inertial')
        ET.SubElement(inertial, 'origin', xyz=numbers(link.inertial.com), rpy='0 0 0')
        ET.SubElement(inertial, 'mass', value=number(link.inertial.mass))
        ixx, iyy, izz = link.inertial.moments
        ET.SubElement(inertial, 'inertia', ixx=number(ixx), ixy='0', ixz='0', iyy=number(iyy),
                      iyz='0', izz=number(izz))
    for shape in link.visuals:
        visual = ET.SubElement(element, 'visual')
        _origin(visual, shape.origin)
        _geometry(visual, shape)
        ET.SubElement(visual, 'material', name=shape.material)


def _joint(robot: ET.Element, joint: Joint) -> None:
    element = ET.SubElement(robot, 'joint', name=joint.name, type=joint.kind)
    _origin(element, joint.origin)
    ET.SubElement(element, 'parent', link=joint.parent)
    ET.SubElement(element, 'child', link=joint.child)
    if joint.kind != 'fixed':
        ET.SubElement(element, 'axis', xyz=numbers(joint.axis))
    if joint.kind == 'prismatic':
        ET.SubElement(element, 'limit', lower=number(joint.lower), upper=number(joint.upper),
                      effort=number(joint.effort), velocity=number(joint.velocity))


def _param(parent: ET.Element, name: str, value: str) -> None:
    ET.SubElement(parent, 'param', name=name).text = value


def _ros2_control(robot: ET.Element, description: Description, hardware: Hardware,
                  xacro: bool) -> None:
    block = ET.SubElement(robot, 'ros2_control', name=description.name, type='system')
    element = ET.SubElement(block, 'hardware')
    if xacro:
        ET.SubElement(element, 'plugin').text = '$(arg hardware_plugin)'
        mock = ET.SubElement(element, f'{{{XACRO_NS}}}if',
                             value=f"${{'$(arg hardware_plugin)' == '{MOCK}'}}")
        topic = ET.SubElement(element, f'{{{XACRO_NS}}}unless',
                              value=f"${{'$(arg hardware_plugin)' == '{MOCK}'}}")
        commands, states = '$(arg joint_commands_topic)', '$(arg joint_states_topic)'
    else:
        ET.SubElement(element, 'plugin').text = hardware.plugin
        mock = topic = element
        commands, states = hardware.joint_commands_topic, hardware.joint_states_topic
    if xacro or hardware.plugin == MOCK:
        _param(mock, 'calculate_dynamics', 'true')
    if xacro or hardware.plugin != MOCK:
        _param(topic, 'joint_commands_topic', commands)
        _param(topic, 'joint_states_topic', states)
        _param(topic, 'trigger_joint_command_threshold', '-1')
    for joint, start in zip(description.active_joints, hardware.initial_positions):
        element = ET.SubElement(block, 'joint', name=joint.name)
        for name in COMMAND_INTERFACES:
            ET.SubElement(element, 'command_interface', name=name)
        for name in STATE_INTERFACES:
            state = ET.SubElement(element, 'state_interface', name=name)
            if name == 'position':
                _param(state, 'initial_value',
                       f'$(arg initial_{joint.name})' if xacro else number(start))


def _document(description: Description, hardware: Hardware, xacro: bool,
              source: str) -> str:
    ET.register_namespace('xacro', XACRO_NS)
    robot = ET.Element('robot', name=description.name)
    if xacro:
        for name, default in (('hardware_plugin', hardware.plugin),
                              ('joint_commands_topic', hardware.joint_commands_topic),
                              ('joint_states_topic', hardware.joint_states_topic)):
            ET.SubElement(robot, f'{{{XACRO_NS}}}arg', name=name, default=default)
        for joint, start in zip(description.active_joints, hardware.initial_positions):
            ET.SubElement(robot, f'{{{XACRO_NS}}}arg', name=f'initial_{joint.name}',
                          default=number(start))
    for name, rgba in description.materials.items():
        ET.SubElement(ET.SubElement(robot, 'material', name=name), 'color', rgba=numbers(rgba))
    for link in description.links:
        _link(robot, link)
    for joint in description.joints:
        _joint(robot, joint)
    _ros2_control(robot, description, hardware, xacro)
    ET.indent(robot)
    header = (f'<?xml version="1.0"?>\n<!-- {description.name}: generated by isoglide_ros '
              f'(describe) from {source}. Edit the parameter file, not this file. -->\n')
    return header + ET.tostring(robot, encoding='unicode') + '\n'


def urdf_text(description: Description, hardware: Hardware = Hardware(),
              source: str = 'the default robot') -> str:
    """The URDF of `description` with `hardware` in its ``<ros2_control>`` block."""
    return _document(description, hardware, False, source)


def xacro_text(description: Description, hardware: Hardware = Hardware(),
               source: str = 'the default robot') -> str:
    """The xacro of `description`: arguments hardware_plugin, joint_commands_topic,
    joint_states_topic and initial_<joint> (defaults from `hardware`)."""
    return _document(description, hardware, True, source)


__all__ = ['COMMAND_INTERFACES', 'Hardware', 'JTC_STATE_INTERFACES', 'MOCK',
           'STATE_INTERFACES', 'TOPIC', 'number', 'numbers', 'urdf_text', 'xacro_text']
