"""Robot parameters: one schema for the YAML file, the ROS parameters and validation.

The dataclasses below are the schema. Each field carries its unit, description and the
rule it must satisfy in its metadata; :func:`parameter_specs` flattens them into the
dotted names that ROS 2 uses for nested YAML (``arm_a.link2.mass``), and the nodes
declare their parameters from that list. Constructing a dataclass validates it, so a
``RobotParams`` is never partly valid.
"""

import dataclasses
import functools
import math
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
    from isoglide_ros.model.transmission import Transmission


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


VELOCITY_UNITS = ('rpm', 'rad/s', 'increments/s')   # CiA 402 velocity offset (0x60B1)


@dataclass(frozen=True)
class DriveParams:
    """The ratings of one slider's drive (README: where the defaults come from); with a
    transmission, the motor's too (doc/drives.md)."""

    force_limit: float = _spec(600.0, 'N', 'peak force of the drive along its slider: no '
                               'effort beyond it is published or planned for, the simulator '
                               'saturates at it', 'positive', limits=(0.0, 1e6))
    velocity_limit: float = _spec(2.0, 'm/s', 'top speed of the slider: no setpoint beyond '
                                  'it is planned or given a force; with a transmission at '
                                  'most max_speed / k', 'positive', limits=(0.0, 100.0))
    peak_torque: float = _spec(0.0, 'N*m', 'the motor\'s peak torque (with a transmission): '
                               'no motor torque beyond it is published or planned for, the '
                               'simulator saturates at it; 0 without a transmission',
                               'nonnegative', limits=(0.0, 1e5))
    rated_torque: float = _spec(0.0, 'N*m', 'the motor\'s rated (continuous) torque, the '
                                'base of the CiA 402 torque offset (per mille, as 0x6076 '
                                'holds it); 0 without a transmission', 'nonnegative',
                                limits=(0.0, 1e5))
    max_speed: float = _spec(0.0, 'rad/s', 'the motor\'s top speed (with a transmission): '
                             'velocity_limit must not exceed max_speed / k; 0 without a '
                             'transmission', 'nonnegative', limits=(0.0, 1e5))
    velocity_unit: str = _spec('rpm', '-', 'the unit of the drive\'s CiA 402 velocity '
                               'offset (0x60B1): rpm, rad/s or increments/s (of '
                               'encoder_resolution)', 'choice', choices=VELOCITY_UNITS)
    encoder_resolution: int = _spec(0, '-', 'encoder increments per motor revolution (for '
                                    'velocity_unit increments/s; 0: not given)', 'integer',
                                    limits=(0, 2 ** 31 - 1))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class TransmissionParams:
    """What stands between a slider and its motor: a screw (lead) behind a gear
    (gear_ratio), with its efficiencies and the rotor's inertia (doc/drives.md). lead 0: no
    transmission, a direct drive (a linear motor): the effort is the slider force."""

    lead: float = _spec(0.0, 'm', 'slider travel per screw revolution; 0: no transmission '
                        '(a direct drive)', 'range', limits=(0.0, 1.0), zero_or_at_least=1e-5)
    gear_ratio: float = _spec(1.0, '-', 'motor revolutions per screw revolution: the motor '
                              'angle is k q, k = 2 pi gear_ratio / lead [rad/m]', 'range',
                              limits=(1e-3, 1e3))
    efficiency: float = _spec(1.0, '-', 'while the motor drives the load (F qd > 0): motor '
                              'torque F / (k efficiency)', 'range', limits=(0.01, 1.0))
    back_efficiency: float = _spec(1.0, '-', 'while the load drives the motor (F qd < 0): '
                                   'motor torque F back_efficiency / k', 'range',
                                   limits=(0.01, 1.0))
    rotor_inertia: float = _spec(0.0, 'kg*m^2', 'inertia at the motor shaft (rotor, coupling, '
                                 'screw as seen by the motor): torque rotor_inertia k qdd',
                                 'nonnegative', limits=(0.0, 10.0))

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
    transmission: TransmissionParams = field(default_factory=TransmissionParams)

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
        check_drives(self)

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
    def transmissions(self) -> 'tuple[Transmission, Transmission, Transmission] | None':
        """The transmission constants of axes a, b, c, or None for direct drives."""
        from isoglide_ros.model.transmission import transmissions
        return transmissions(self)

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


_MOTOR_RATINGS = ('peak_torque', 'rated_torque', 'max_speed')


def check_drives(params: RobotParams) -> None:
    """Refuse a transmission without the motor's ratings, ratings or transmission fields
    without a transmission (they would do nothing), a transmission on some axes only, a
    rated torque above the peak and a velocity_limit the motor cannot reach.

    Raises:
        ParameterError: naming the arm's parameter, its value and the rule.
    """
    default = TransmissionParams()
    given = [arm.transmission.lead > 0 for arm in params.arms]
    if any(given) and not all(given):
        missing = ', '.join(f'arm_{a}' for a, g in zip('abc', given) if not g)
        raise ParameterError(f'{missing}.transmission.lead: a transmission on every axis or '
                             f'on none (doc/drives.md), got lead 0 there')
    for name, arm in zip(('arm_a', 'arm_b', 'arm_c'), params.arms):
        drive, screw = arm.drive, arm.transmission
        if screw.lead == 0:
            for key in _MOTOR_RATINGS:
                if getattr(drive, key):
                    raise ParameterError(f'{name}.drive.{key}: a motor rating needs a '
                                         f'transmission ({name}.transmission.lead > 0), '
                                         f'got {getattr(drive, key)!r}')
            for f in dataclasses.fields(TransmissionParams):
                value = getattr(screw, f.name)
                if value != getattr(default, f.name):
                    raise ParameterError(f'{name}.transmission.{f.name}: no effect without a '
                                         f'lead (lead 0: a direct drive), got {value!r}')
            continue
        for key in _MOTOR_RATINGS:
            if not getattr(drive, key) > 0:
                raise ParameterError(f'{name}.drive.{key}: a transmission needs the motor\'s '
                                     f'{key.replace("_", " ")} (> 0), got '
                                     f'{getattr(drive, key)!r}')
        if drive.rated_torque > drive.peak_torque:
            raise ParameterError(f'{name}.drive.rated_torque: must be <= peak_torque = '
                                 f'{drive.peak_torque:g} N*m, got {drive.rated_torque:g}')
        k = 2 * math.pi * screw.gear_ratio / screw.lead
        top = drive.max_speed / k
        if drive.velocity_limit > top * (1 + 1e-9):
            raise ParameterError(f'{name}.drive.velocity_limit: must be <= max_speed / k = '
                                 f'{drive.max_speed:g} / {k:.6g} = {top:.6g} m/s (the motor\'s '
                                 f'top speed), got {drive.velocity_limit:g}')
        if drive.velocity_unit == 'increments/s' and not drive.encoder_resolution:
            raise ParameterError(f'{name}.drive.encoder_resolution: velocity_unit '
                                 f'increments/s needs it (> 0), got 0')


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
           'PlatformParams', 'RobotParams', 'TransmissionParams', 'VELOCITY_UNITS',
           'check_drives', 'deep_merge', 'parameter_specs', 'with_arms']
