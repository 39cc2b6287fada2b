"""Robot parameters: one schema for the YAML file, the ROS parameters and validation.

The dataclasses below are the schema. Each field carries its unit, description and the
rule it must satisfy in its metadata; :func:`parameter_specs` flattens them into the
dotted names that ROS 2 uses for nested YAML (``arm_a.link2.mass``), and the nodes
declare their parameters from that list. Constructing a dataclass validates it, so a
``RobotParams`` is never partly valid.
"""

import dataclasses
import functools
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import yaml

from isoglide_ros import schema
from isoglide_ros.errors import ParameterError
from isoglide_ros.schema import ParameterSpec, validate
from isoglide_ros.schema import merge as deep_merge
from isoglide_ros.schema import setting as _spec

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    from isoglide_ros.model.arm import ArmConstants


@dataclass(frozen=True)
class LinkParams:
    """A passive link (links 2 and 3 of an arm)."""

    length: float = _spec(0.63, 'm', 'distance between the joint axes', 'positive',
                          limits=(0.0, 10.0))
    mass: float = _spec(6.17, 'kg', 'mass', 'positive', limits=(0.0, 1000.0))
    com: float = _spec(0.315, 'm', 'centre of mass from the proximal joint, along the link',
                       'com', limits=(0.0, 10.0))
    inertia: float = _spec(0.204, 'kg*m^2', 'moment of inertia about the joint axis direction '
                           'through the centre of mass', 'nonnegative', limits=(0.0, 1000.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class PlatformParams:
    """The end-effector platform 4 (pure translation)."""

    mass: float = _spec(5.66, 'kg', 'platform mass', 'positive', limits=(0.0, 1000.0))
    offsets: tuple[float, float, float] = _spec(
        (0.2, 0.2, 0.2), 'm', 'l4 = (l4a, l4b, l4c): E = q - l4 (eq. 1)', 'finite', size=3)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class DriveParams:
    """The ratings of one slider's drive (README: where the defaults come from)."""

    force_limit: float = _spec(600.0, 'N', 'peak force of the drive along its slider: no '
                               'effort beyond it is published or planned for, the simulator '
                               'saturates at it', 'positive', limits=(0.0, 1e6))
    velocity_limit: float = _spec(2.0, 'm/s', 'top speed of the slider: no setpoint beyond '
                                  'it is planned or given a force', 'positive',
                                  limits=(0.0, 100.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class FrictionParams:
    """Friction of one slider: coulomb tanh(qd / velocity_band) + viscous qd, against the
    motion (the drive delivers it on top of the rigid-body force)."""

    coulomb: float = _spec(0.0, 'N', 'Coulomb (dry) friction force', 'nonnegative',
                           limits=(0.0, 1e5))
    viscous: float = _spec(0.0, 'N*s/m', 'viscous friction coefficient', 'nonnegative',
                           limits=(0.0, 1e6))
    velocity_band: float = _spec(0.001, 'm/s', 'speed over which the Coulomb term rises '
                                 '(tanh smoothing: 76 % of coulomb at this speed)', 'positive',
                                 limits=(0.0, 10.0))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ArmParams:
    """One P-R-R arm: slider (link 1), link 2 and link 3, and the slider's drive."""

    slider_mass: float = _spec(0.98, 'kg', 'slider (link 1) mass', 'positive',
                               limits=(0.0, 1000.0))
    link2: LinkParams = field(default_factory=LinkParams)
    link3: LinkParams = field(default_factory=LinkParams)
    rail_offset: tuple[float, float] = _spec((0.0, 0.0), 'm', 'joint B_j in the arm plane (u, w)',
                                             'finite', size=2)
    joint_offset: tuple[float, float] = _spec((0.0, 0.0), 'm',
                                              'joint D_j minus E in the arm plane (u, w)',
                                              'finite', size=2)
    elbow: int = _spec(1, '-', 'elbow branch: sign of phi2 (-1 or 1)', 'elbow',
                       limits=(-1, 1))
    drive: DriveParams = field(default_factory=DriveParams)
    friction: FrictionParams = field(default_factory=FrictionParams)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class RobotParams:
    """The whole robot. ``RobotParams()`` is the default robot of MODEL.md."""

    gravity: tuple[float, float, float] = _spec((0.0, 0.0, -9.81), 'm/s^2',
                                                'gravity vector in the base frame', 'finite',
                                                size=3)
    joint_names: tuple[str, str, str] = _spec(('q_a', 'q_b', 'q_c'), '-',
                                              'names of the active joints along X0, Y0, Z0',
                                              'names', size=3)
    platform: PlatformParams = field(default_factory=PlatformParams)
    arm_a: ArmParams = field(default_factory=lambda: ArmParams(elbow=-1))
    arm_b: ArmParams = field(default_factory=lambda: ArmParams(elbow=1))
    arm_c: ArmParams = field(default_factory=lambda: ArmParams(elbow=1))
    singularity_margin: float = _spec(
        0.1, '-', 'smallest |sin phi2| accepted; closer to a stretched or folded arm a state '
        'is refused', 'fraction', limits=(0.0, 1.0))

    def __post_init__(self) -> None:
        validate(self)

    @property
    def arms(self) -> tuple[ArmParams, ArmParams, ArmParams]:
        """The arms in the order a, b, c."""
        return (self.arm_a, self.arm_b, self.arm_c)

    @functools.cached_property
    def force_limits(self) -> tuple[float, ...]:
        """Drive force limits of axes a, b, c [N]."""
        return tuple(arm.drive.force_limit for arm in self.arms)

    @functools.cached_property
    def velocity_limits(self) -> tuple[float, ...]:
        """Drive velocity limits of axes a, b, c [m/s]."""
        return tuple(arm.drive.velocity_limit for arm in self.arms)

    @functools.cached_property
    def friction_constants(self) -> tuple[tuple[float, ...], tuple[float, ...],
                                          tuple[float, ...]]:
        """(coulomb, viscous, velocity_band) of axes a, b, c, each a tuple of 3."""
        frictions = [arm.friction for arm in self.arms]
        return (tuple(f.coulomb for f in frictions), tuple(f.viscous for f in frictions),
                tuple(f.velocity_band for f in frictions))

    @functools.cached_property
    def arm_constants(self) -> tuple['ArmConstants', ...]:
        """Per-arm constants of the closed-form model, derived once (the params are frozen)."""
        from isoglide_ros.model.arm import arm_constants
        return arm_constants(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any], prefix: str = '') -> 'RobotParams':
        """Build from a nested dict shaped like the YAML's ``ros__parameters``.

        Keys outside the schema at the top level are ignored (they are other nodes'
        parameters); unknown keys inside ``platform``, ``arm_*`` or a link are refused.
        """
        return schema.build(cls, values, prefix, strict=False)

    @classmethod
    def from_flat(cls, values: Mapping[str, Any]) -> 'RobotParams':
        """Build from dotted names (``{'arm_a.link2.mass': 6.17, ...}``), as ROS stores them;
        names missing from `values` keep their defaults."""
        nested: dict[str, Any] = {}
        for name, value in values.items():
            node = nested
            *path, leaf = name.split('.')
            for key in path:
                node = node.setdefault(key, {})
            node[leaf] = value
        return cls.from_dict(nested)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike[str], node: str | None = None) -> 'RobotParams':
        """Read a ROS 2 params file: the ``/**`` section, overlaid by `node`'s section.

        Args:
            path: the YAML file.
            node: a node name ('dynamics_node' or '/ns/dynamics_node'), or None.
        """
        try:
            with open(path, encoding='utf-8') as stream:
                document = yaml.safe_load(stream) or {}
        except (OSError, yaml.YAMLError) as error:
            raise ParameterError(f'{path}: cannot read the parameter file: {error}') from None
        if not isinstance(document, dict):
            raise ParameterError(f'{path}: expected a mapping of node names')
        sections = ['/**']
        if node:
            sections += [node.lstrip('/'), '/' + node.lstrip('/')]
        values: dict[str, Any] = {}
        for section in sections:
            if section in document:
                body = document[section]
                if not isinstance(body, dict) or 'ros__parameters' not in body:
                    raise ParameterError(f'{path}: section {section!r} has no ros__parameters')
                values = deep_merge(values, body['ros__parameters'] or {})
        return cls.from_dict(values)

    def to_flat(self) -> dict[str, Any]:
        """The dotted-name dict, the inverse of :meth:`from_flat`."""
        return {spec.name: spec.get(self) for spec in parameter_specs()}


def with_arms(params: RobotParams,
              **sections: Mapping[str, Any] | Sequence[Mapping[str, Any]]) -> RobotParams:
    """`params` with sections of its arms replaced, e.g. with_arms(p, drive={'force_limit':
    300.0}) on every arm, or friction=[{...}, {...}, {...}] per arm (a, b, c). Each value is
    a dict of the section's fields; the rest of each arm is kept. Validated as any
    RobotParams (ParameterError)."""
    arms = {}
    for k, name in enumerate(('arm_a', 'arm_b', 'arm_c')):
        arm = getattr(params, name)
        for section, values in sections.items():
            fields = values if isinstance(values, Mapping) else values[k]
            arm = dataclasses.replace(arm, **{section: dataclasses.replace(
                getattr(arm, section), **fields)})
        arms[name] = arm
    return dataclasses.replace(params, **arms)


def parameter_specs(cls: 'type[DataclassInstance]' = RobotParams, prefix: str = '',
                    instance: 'DataclassInstance | None' = None) -> list[ParameterSpec]:
    """Every leaf parameter of the schema, with its default in the default robot."""
    return schema.parameter_specs(cls, prefix, instance)


__all__ = ['ArmParams', 'DriveParams', 'FrictionParams', 'LinkParams', 'ParameterSpec',
           'PlatformParams', 'RobotParams', 'deep_merge', 'parameter_specs', 'with_arms']
