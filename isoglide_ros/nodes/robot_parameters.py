"""The robot's ROS parameters, declared from the one schema in isoglide_ros.params.

Every node of the package declares the same robot parameters (dotted names such as
``arm_a.link2.mass``, read from the ``/**`` section of config/isoglide_t3.yaml) and
validates a change as a whole set before it applies, so a model is never built from a
partly valid set.
"""

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.params import RobotParams, parameter_specs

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


def declare_robot_parameters(node):
    """Declare every robot parameter on `node` and return the RobotParams they make.

    The values given to the node (parameter file, `-p`) are first checked against the
    schema as a whole: ROS would silently ignore a misspelt name (`arm_a.slider_mas`), and
    its range check names no rule.

    Raises:
        ParameterError: a value given to the node is unknown inside a robot section, has
            the wrong type or is invalid; the message names it.
    """
    given = getattr(node, '_parameter_overrides', {})  # rclpy keeps no public accessor
    RobotParams.from_flat({name: p.value for name, p in given.items()})
    for spec in SPECS:
        try:
            node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except InvalidParameterTypeException as error:
            raise ParameterError(f'{spec.name}: wrong type ({error}); '
                                 f'the default is {spec.default!r}') from None
        except InvalidParameterValueException as error:
            raise ParameterError(f'{spec.name}: {error}') from None
    return robot_params_of(node)


def robot_params_of(node, changes=()):
    """RobotParams from the node's current robot parameters overlaid with `changes`
    (rclpy Parameters); raises ParameterError naming the first invalid one."""
    values = {name: node.get_parameter(name).value for name in NAMES}
    values.update({p.name: p.value for p in changes if p.name in NAMES})
    return RobotParams.from_flat(values)


class RobotParameterGuard:
    """Validate robot parameter changes as a whole set, then swap the model in.

    `on_set` (an on-set-parameters callback) refuses an invalid set with the reason;
    `post_set` builds the new RobotParams and hands it to `apply` in one assignment, so
    a message sees either the old model or the new one.
    """

    def __init__(self, node, apply):
        self._node = node
        self._apply = apply
        node.add_on_set_parameters_callback(self.on_set)
        node.add_post_set_parameters_callback(self.post_set)

    def on_set(self, parameters):
        if not any(p.name in NAMES for p in parameters):
            return SetParametersResult(successful=True)
        try:
            robot_params_of(self._node, parameters)
        except IsoglideError as error:
            self._node.get_logger().warn(f'refused parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def post_set(self, parameters):
        if any(p.name in NAMES for p in parameters):
            self._apply(robot_params_of(self._node))
