"""ROS parameters from the schemas: the robot's (isoglide_ros.model.params) and each node's
own (isoglide_ros.settings).

A node calls :func:`declare_node_parameters` once: the names it was given (parameter
files, ``-p``) are checked first, so a misspelt name anywhere (``platfrom.mass``,
``arm_a.slider_mas``, ``generatr``) stops the node with its name and the closest known one,
where ROS alone would ignore it; then every parameter is declared with its descriptor
(unit, range, rule), and the robot and the settings are built and validated. A
:class:`ParameterGuard` validates a runtime change as a whole set before it applies, so
a model is never built from a partly valid set.
"""

import contextlib
from typing import Any
from collections.abc import Callable, Iterable, Iterator

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import InvalidQosOverridesError, QoSOverridingOptions

from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.model.params import RobotParams
from isoglide_ros.nodes.param_files import given_sections, own_sections_first
from isoglide_ros.schema import ParameterSpec, from_flat, unknown_name
from isoglide_ros.schema import parameter_specs as schema_specs
from isoglide_ros.settings import NODE_SETTINGS

ROBOT_SPECS = schema_specs(RobotParams)
ROBOT_NAMES = frozenset(spec.name for spec in ROBOT_SPECS)
# names a shared (wildcard) section may hold for nodes of other packages
SHARED_NAMES = frozenset({'use_sim_time', 'robot_description'})
QOS_PREFIX = 'qos_overrides.'   # rclpy's QoS overrides (QoSOverridingOptions)
PACKAGE_NAMES = ROBOT_NAMES | SHARED_NAMES | frozenset(
    spec.name for cls in NODE_SETTINGS.values() for spec in schema_specs(cls))
_SCALAR_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
                 bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING}


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one schema leaf: description with unit, type, range."""
    if isinstance(spec.default, list):
        kind = (ParameterType.PARAMETER_STRING_ARRAY if spec.default
                and isinstance(spec.default[0], str) else ParameterType.PARAMETER_DOUBLE_ARRAY)
    else:
        kind = _SCALAR_TYPES[type(spec.default)]
    desc = ParameterDescriptor(
        name=spec.name, type=kind, description=f'{spec.description} [{spec.unit}]',
        additional_constraints=spec.constraint, read_only=spec.read_only,
        dynamic_typing=spec.rule == 'triples')   # an empty list has no type of its own
    if spec.limits is not None and kind == ParameterType.PARAMETER_DOUBLE:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.limits[0]), to_value=float(spec.limits[1]))]
    if spec.limits is not None and kind == ParameterType.PARAMETER_INTEGER:
        step = 2 if spec.rule == 'elbow' else 1
        desc.integer_range = [IntegerRange(from_value=int(spec.limits[0]),
                                           to_value=int(spec.limits[1]), step=step)]
    return desc


def _as_double(value: Any, array: bool) -> Any:
    """An integer (array) as a double (array); anything else unchanged (refused later)."""
    if array:
        if (isinstance(value, (list, tuple)) or hasattr(value, 'tolist')) and all(
                isinstance(v, int) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
        return value
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


_DOUBLES = {ParameterType.PARAMETER_DOUBLE: False, ParameterType.PARAMETER_DOUBLE_ARRAY: True}
_INTEGERS = (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY)


def accept_integers(node: Node) -> None:
    """Let an integer stand for a declared double, as users write them: `mass: 6` in the file,
    `-p mass:=6`, `ros2 param set /node platform.mass 6` (lists too). ROS 2 types a
    parameter by its default and would refuse the integer; here it becomes that double.

    Call before declaring: declare_parameter below rewrites the file and `-p` values of
    double parameters, and a pre-set callback converts runtime requests (rclpy runs those
    before its type check). Strings and booleans stay refused.
    """
    def convert(parameters: list) -> list:
        out = []
        for p in parameters:
            kind = node.describe_parameter(p.name).type if node.has_parameter(p.name) else None
            if kind in _DOUBLES and p.type_ in _INTEGERS:
                p = Parameter(p.name, value=_as_double(p.value, _DOUBLES[kind]))
            out.append(p)
        return out

    node.add_pre_set_parameters_callback(convert)


def declare_parameter(node: Node, spec: ParameterSpec) -> Any:
    """node.declare_parameter of one schema leaf, an integer given for a double taken as that
    double, a wrongly typed or refused value raised as a ParameterError naming it."""
    given = getattr(node, '_parameter_overrides', {})   # rclpy keeps no public accessor
    default = spec.default
    doubles = isinstance(default, float) or (isinstance(default, list) and (
        not default or isinstance(default[0], float)))
    if spec.name in given and doubles:
        given[spec.name] = Parameter(spec.name, value=_as_double(
            given[spec.name].value, isinstance(default, list)))
    try:
        return node.declare_parameter(spec.name, default, descriptor(spec)).value
    except InvalidParameterTypeException as error:
        raise ParameterError(f'{spec.name}: wrong type ({error}); '
                             f'the default is {default!r}') from None
    except InvalidParameterValueException as error:
        raise ParameterError(f'{spec.name}: {error}') from None


def check_given_names(node: Node, own: Iterable[str], cli_args: list | None = None) -> None:
    """Refuse a name given to the node that nothing declares: in its own sections and -p,
    one that is neither a robot nor one of `own` parameters (nor rclpy's: use_sim_time,
    qos_overrides.*); in a shared section (``/**``), one that no node of the package
    takes. ROS would ignore it, and the node would run on the default.

    Raises:
        ParameterError: the name, the closest known one, and where it was given.
    """
    known = ROBOT_NAMES | frozenset(own)
    sections: tuple = given_sections(node, cli_args) or ({}, {}, {}, {})
    wildcard, own_sections, cli, _ = sections
    given = getattr(node, '_parameter_overrides', {})   # rclpy keeps no public accessor
    for name in sorted(given):
        if name in known or name.startswith(QOS_PREFIX) or node.has_parameter(name):
            continue
        if name in wildcard and name not in own_sections and name not in cli:
            if name in PACKAGE_NAMES:
                continue         # another node's parameter, in the section all nodes read
            where = 'in a shared section (/**) that every node reads'
            choices = sorted(PACKAGE_NAMES)
        else:
            where = f'given to {node.get_name()}'
            choices = sorted(known)
        raise ParameterError(f'{unknown_name(name, choices)}, {where}: check its spelling, '
                             'or give it to the node it is for')


def declare_robot_parameters(node: Node, cli_args: list | None = None) -> RobotParams:
    """Declare every robot parameter on `node` and return the RobotParams they make; from
    now on an integer given for any double parameter of the node is taken as that double.

    First the node's own sections of its parameter files are given precedence over the
    shared `/**` section whatever their order in the file (param_files.own_sections_first:
    rclpy alone lets the later section win); `cli_args` are the node's own arguments. The
    robot values given to the node are checked against the schema as a whole.

    Raises:
        ParameterError: a value given to the node is unknown inside a robot section, has
            the wrong type or is invalid; the message names it.
    """
    own_sections_first(node, cli_args)
    given = getattr(node, '_parameter_overrides', {})  # rclpy keeps no public accessor
    RobotParams.from_flat({name: p.value for name, p in given.items()})
    accept_integers(node)
    for spec in ROBOT_SPECS:
        declare_parameter(node, spec)
    return robot_params_of(node)


def declare_node_parameters(node: Node, settings_class: type,
                            cli_args: list | None = None) -> tuple:
    """The robot's and the node's own parameters, declared and validated.

    Returns:
        (RobotParams, an instance of `settings_class`).

    Raises:
        ParameterError: a name nothing declares (check_given_names), or a value the
            schemas refuse, named.
    """
    specs = schema_specs(settings_class)
    own_sections_first(node, cli_args)
    check_given_names(node, [spec.name for spec in specs], cli_args)
    robot = declare_robot_parameters(node, cli_args)
    for spec in specs:
        declare_parameter(node, spec)
    return robot, settings_of(node, settings_class)


def robot_params_of(node: Node, changes: Iterable[Parameter] = ()) -> RobotParams:
    """RobotParams from the node's robot parameters overlaid with `changes` (rclpy
    Parameters); raises ParameterError naming the first invalid one."""
    values = {name: node.get_parameter(name).value for name in ROBOT_NAMES}
    values.update({p.name: p.value for p in changes if p.name in ROBOT_NAMES})
    return RobotParams.from_flat(values)


def settings_of(node: Node, settings_class: type, changes: Iterable[Parameter] = ()) -> Any:
    """The node's settings from its parameters overlaid with `changes`; ParameterError names
    the first invalid one."""
    names = [spec.name for spec in schema_specs(settings_class)]
    values = {name: node.get_parameter(name).value for name in names}
    values.update({p.name: p.value for p in changes if p.name in values})
    values = {name: [] if value is None else value for name, value in values.items()}
    return from_flat(settings_class, values)


class ParameterGuard:
    """Validate a change of some parameters as a whole set, then swap the result in.

    `build(changes)` makes the new object (a RobotParams, a settings instance) from the
    node's parameters overlaid with the changes, or raises an IsoglideError naming the bad
    one; `check(new)` may refuse it too (e.g. the node's current state would be out of reach
    under the new robot). On success `apply(new)` gets it in one assignment after the set,
    so a message sees either the old object or the new one.
    """

    def __init__(self, node: Node, names: Iterable[str], build: Callable[..., Any],
                 apply: Callable[[Any], None],
                 check: Callable[[Any], None] | None = None) -> None:
        self._node, self._names = node, frozenset(names)
        self._build, self._apply, self._check = build, apply, check
        node.add_on_set_parameters_callback(self.on_set)
        node.add_post_set_parameters_callback(self.post_set)

    def on_set(self, parameters: list) -> SetParametersResult:
        if not any(p.name in self._names for p in parameters):
            return SetParametersResult(successful=True)
        try:
            new = self._build(parameters)
            if self._check is not None:
                self._check(new)
        except IsoglideError as error:
            self._node.get_logger().warn(f'refused parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def post_set(self, parameters: list) -> None:
        if any(p.name in self._names for p in parameters):
            self._apply(self._build(()))


def guard_robot(node: Node, apply: Callable[[RobotParams], None],
                check: Callable[[RobotParams], None] | None = None) -> ParameterGuard:
    """A ParameterGuard of the robot parameters."""
    return ParameterGuard(node, ROBOT_NAMES, lambda changes: robot_params_of(node, changes),
                          apply, check)


def guard_settings(node: Node, settings_class: type, apply: Callable[[Any], None],
                   check: Callable[[Any], None] | None = None) -> ParameterGuard:
    """A ParameterGuard of the node's own parameters."""
    names = [spec.name for spec in schema_specs(settings_class)]
    return ParameterGuard(node, names,
                          lambda changes: settings_of(node, settings_class, changes),
                          apply, check)

def stream_qos(depth: int) -> QoSProfile:
    """A setpoint stream's QoS: reliable, keep last `depth`, volatile (its overrides may
    change it)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_overrides() -> QoSOverridingOptions:
    """rclpy's QoS overrides of history, depth and reliability for a topic: parameters
    ``qos_overrides.<topic>.<publisher|subscription>.<policy>`` (read-only), checked."""
    return QoSOverridingOptions.with_default_policies(callback=_valid_qos)


def _valid_qos(qos: QoSProfile) -> SetParametersResult:
    if qos.history == HistoryPolicy.KEEP_LAST and qos.depth < 1:
        return SetParametersResult(successful=False,
                                   reason=f'depth must be >= 1 with keep_last, got {qos.depth}')
    return SetParametersResult(successful=True)


@contextlib.contextmanager
def qos_parameters(node: Node, topic: str) -> Iterator[None]:
    """Turn what rclpy raises for a bad QoS override of `topic` (a callback's refusal, an
    unknown policy name, a wrong type) into a ParameterError naming the override."""
    name = f'{QOS_PREFIX}{node.resolve_topic_name(topic)}'
    try:
        yield
    except InvalidQosOverridesError as error:
        raise ParameterError(f'{name}: {str(error).rpartition("are not valid: ")[2]}') \
            from None
    except (InvalidParameterTypeException, InvalidParameterValueException,
            RuntimeError) as error:
        raise ParameterError(f'{name}: {error}') from None


__all__ = ['ParameterGuard', 'accept_integers', 'check_given_names', 'declare_node_parameters',
           'declare_robot_parameters', 'descriptor', 'guard_robot', 'guard_settings',
           'qos_overrides', 'qos_parameters', 'robot_params_of', 'settings_of', 'stream_qos']
