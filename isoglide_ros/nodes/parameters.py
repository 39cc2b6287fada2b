"""The robot's ROS parameters, declared from the one schema in isoglide_ros.model.params.

Every node of the package declares the same robot parameters (dotted names such as
``arm_a.link2.mass``, read from the ``/**`` section of config/isoglide_t3.yaml) and
validates a change as a whole set before it applies, so a model is never built from a
partly valid set.
"""

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.nodes.param_files import own_sections_first
from isoglide_ros.model.params import RobotParams, parameter_specs

SPECS = parameter_specs()
NAMES = frozenset(spec.name for spec in SPECS)
_TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER}


def descriptor(spec):
    """The ParameterDescriptor of one schema leaf: description with unit, type, range."""
    if isinstance(spec.default, list):
        kind = (ParameterType.PARAMETER_STRING_ARRAY if isinstance(spec.default[0], str)
                else ParameterType.PARAMETER_DOUBLE_ARRAY)
        extra = f'array of {spec.size}'
    else:
        kind = _TYPES[type(spec.default)]
        extra = ''
    desc = ParameterDescriptor(
        name=spec.name, type=kind,
        description=f'{spec.description} [{spec.unit}]',
        additional_constraints=', '.join(filter(None, [extra, _RULES[spec.rule]])))
    if spec.limits is not None and kind == ParameterType.PARAMETER_DOUBLE:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.limits[0]), to_value=float(spec.limits[1]))]
    if spec.limits is not None and kind == ParameterType.PARAMETER_INTEGER:
        desc.integer_range = [IntegerRange(from_value=spec.limits[0], to_value=spec.limits[1],
                                           step=2)]
    return desc


_RULES = {'positive': '> 0', 'nonnegative': '>= 0', 'finite': 'finite',
          'com': 'within [0, length] of its link', 'elbow': '-1 or 1',
          'names': 'distinct, non-empty', 'fraction': 'in (0, 1)'}


def _as_double(value, array):
    """An integer (array) as a double (array); anything else unchanged (refused later)."""
    if array:
        if (isinstance(value, (list, tuple)) or hasattr(value, 'tolist')) and all(
                isinstance(v, int) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
        return value
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


_DOUBLES = {ParameterType.PARAMETER_DOUBLE: False, ParameterType.PARAMETER_DOUBLE_ARRAY: True}
_INTEGERS = (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY)


def accept_integers(node):
    """Let an integer stand for a declared double, as users write them: `mass: 6` in the file,
    `-p mass:=6`, `ros2 param set /node platform.mass 6` (lists too). ROS 2 types a
    parameter by its default and would refuse the integer; here it becomes that double.

    Call before declaring: it rewrites the file and `-p` values of double parameters as they
    are declared (declare_parameter below), and converts runtime requests in a pre-set
    callback (rclpy runs those before its type check). Strings and booleans stay refused.
    """
    def convert(parameters):
        out = []
        for p in parameters:
            kind = node.describe_parameter(p.name).type if node.has_parameter(p.name) else None
            if kind in _DOUBLES and p.type_ in _INTEGERS:
                p = Parameter(p.name, value=_as_double(p.value, _DOUBLES[kind]))
            out.append(p)
        return out

    node.add_pre_set_parameters_callback(convert)


def declare_parameter(node, name, default, desc):
    """node.declare_parameter, with an integer given for a double taken as that double, and
    a wrongly typed or refused value raised as a ParameterError naming it. Returns the
    value."""
    given = getattr(node, '_parameter_overrides', {})   # rclpy keeps no public accessor
    if name in given and isinstance(default, (float, list)):
        array = isinstance(default, list)
        if not array or (default and isinstance(default[0], float)):
            value = _as_double(given[name].value, array)
            given[name] = Parameter(name, value=value)
    try:
        return node.declare_parameter(name, default, desc).value
    except InvalidParameterTypeException as error:
        raise ParameterError(f'{name}: wrong type ({error}); '
                             f'the default is {default!r}') from None
    except InvalidParameterValueException as error:
        raise ParameterError(f'{name}: {error}') from None


def declare_robot_parameters(node, cli_args=None):
    """Declare every robot parameter on `node` and return the RobotParams they make; from
    now on an integer given for any double parameter of the node is taken as that double.

    First the node's own sections of its parameter files are given precedence over the
    shared `/**` section whatever their order in the file (param_files.own_sections_first:
    rclpy alone lets the later section win); `cli_args` are the node's own arguments.

    The values given to the node (parameter file, `-p`) are first checked against the
    schema as a whole: ROS would silently ignore a misspelt name (`arm_a.slider_mas`), and
    its range check names no rule.

    Raises:
        ParameterError: a value given to the node is unknown inside a robot section, has
            the wrong type or is invalid; the message names it.
    """
    own_sections_first(node, cli_args)
    given = getattr(node, '_parameter_overrides', {})  # rclpy keeps no public accessor
    RobotParams.from_flat({name: p.value for name, p in given.items()})
    accept_integers(node)
    for spec in SPECS:
        declare_parameter(node, spec.name, spec.default, descriptor(spec))
    return robot_params_of(node)


def robot_params_of(node, changes=()):
    """RobotParams from the node's current robot parameters overlaid with `changes`
    (rclpy Parameters); raises ParameterError naming the first invalid one."""
    values = {name: node.get_parameter(name).value for name in NAMES}
    values.update({p.name: p.value for p in changes if p.name in NAMES})
    return RobotParams.from_flat(values)


class RobotParameterGuard:
    """Validate robot parameter changes as a whole set, then swap the model in.

    `on_set` (an on-set-parameters callback) refuses an invalid set with the reason, and a
    valid one that `check(params)` refuses (it raises an IsoglideError: e.g. the node's
    current state would be out of reach under the new robot); `post_set` builds the new
    RobotParams and hands it to `apply` in one assignment, so a message sees either the old
    model or the new one.
    """

    def __init__(self, node, apply, check=None):
        self._node = node
        self._apply = apply
        self._check = check
        node.add_on_set_parameters_callback(self.on_set)
        node.add_post_set_parameters_callback(self.post_set)

    def on_set(self, parameters):
        if not any(p.name in NAMES for p in parameters):
            return SetParametersResult(successful=True)
        try:
            params = robot_params_of(self._node, parameters)
            if self._check is not None:
                self._check(params)
        except IsoglideError as error:
            self._node.get_logger().warn(f'refused parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def post_set(self, parameters):
        if any(p.name in NAMES for p in parameters):
            self._apply(robot_params_of(self._node))
