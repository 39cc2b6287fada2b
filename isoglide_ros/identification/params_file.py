"""The identified robot as a complete parameter file of the package's schema (no ROS)."""

import os
from typing import Any

import yaml

from isoglide_ros.model.params import RobotParams, deep_merge, parameter_specs


def write_params_file(path: str | os.PathLike[str], params: RobotParams, comment: str = '',
                      nominal_path: str | os.PathLike[str] | None = None) -> None:
    """Write `params` as a complete parameter file of the package's schema: the robot under
    ``/**: ros__parameters:``, every parameter spelt out, readable by RobotParams.from_yaml
    and by every node.

    With `nominal_path`, its other keys under ``/**`` and its other sections are copied. A
    section that sets robot parameters for its node (``simulator_node:`` playing another
    robot) is written with that node's whole robot spelt out, as the nominal file made it:
    the identified ``/**`` does not leak into it, the node keeps its robot.

    Raises:
        ParameterError: such a section breaks the schema.
    """
    document: dict[str, Any] = {'/**': {'ros__parameters': _robot_tree(params)}}
    if nominal_path:
        with open(nominal_path, encoding='utf-8') as stream:
            nominal = yaml.safe_load(stream) or {}
        shared = (nominal.get('/**') or {}).get('ros__parameters') or {}
        robot_keys = {spec.name.split('.')[0] for spec in parameter_specs()}
        document['/**']['ros__parameters'].update(
            {k: v for k, v in shared.items() if k not in robot_keys})
        for name, section in nominal.items():
            if name == '/**':
                continue
            values = (section or {}).get('ros__parameters') if isinstance(section, dict) \
                else None
            if isinstance(values, dict) and robot_keys & set(values):
                own = RobotParams.from_dict(deep_merge(shared, values))
                values = {**{k: v for k, v in values.items() if k not in robot_keys},
                          **_robot_tree(own)}
                section = {**section, 'ros__parameters': values}
            document[name] = section
    header = ''.join(f'# {line}'.rstrip() + '\n' for line in comment.splitlines())
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(header)
        yaml.safe_dump(document, stream, sort_keys=False, default_flow_style=None, width=99)


def _robot_tree(params: RobotParams) -> dict[str, Any]:
    """Every robot parameter of `params` as the nested mapping of a parameter file."""
    robot: dict[str, Any] = {}
    for spec in parameter_specs():
        node = robot
        *sections, leaf = spec.name.split('.')
        for key in sections:
            node = node.setdefault(key, {})
        node[leaf] = spec.get(params)
    return robot


__all__ = ['write_params_file']
