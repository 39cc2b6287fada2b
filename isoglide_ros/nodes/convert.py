"""Messages to arrays and back, joints matched by name (shared by the package's nodes).

A JointState or a JointTrajectory names its joints; the model wants arrays in the order
of the robot's ``joint_names``. The readers here match by name, in any order, and raise
:class:`MessageError` with a short `reason` (for counting) and a message that says what
was wrong; :func:`fill_message` turns a nested dict (YAML as ``ros2 topic pub`` takes it)
into a message.
"""

import functools
import importlib
import math

import numpy as np
from builtin_interfaces.msg import Time
from rosidl_parser.definition import AbstractSequence, Array, BasicType, NamespacedType
from sensor_msgs.msg import JointState

from isoglide_ros.errors import MessageError

NS_PER_S = 1_000_000_000


def joint_state_arrays(msg, joint_names, fields=('position', 'velocity'), extra_joints=False,
                       lists=False):
    """Fields of a sensor_msgs/JointState as arrays in the order of `joint_names`.

    Args:
        msg: the JointState.
        joint_names: the joints wanted, in the order of the arrays.
        fields: 'position', 'velocity' and/or 'effort'; each must hold one finite value
            per name of the message.
        extra_joints: whether joints outside `joint_names` are ignored (else refused).
        lists: lists of Python floats instead of arrays (cheaper for three joints).

    Returns:
        One float array of shape (len(joint_names),) per field, as a tuple.

    Raises:
        MessageError: a wanted joint is missing, a joint is unknown or repeated, a field's
            length differs from the names', or a wanted value is NaN or inf.
    """
    index = _indices(tuple(msg.name), tuple(joint_names), extra_joints)
    picked = tuple(_pick(getattr(msg, f), f, msg.name, index) for f in fields)
    return picked if lists else tuple(np.array(p) for p in picked)


def trajectory_point_arrays(msg, joint_names, index=0,
                            fields=('positions', 'velocities', 'accelerations'), lists=False):
    """Fields of one point of a trajectory_msgs/JointTrajectory, in `joint_names` order.

    Args:
        msg: the JointTrajectory.
        joint_names: as for joint_state_arrays (no extra joints).
        index: which point.
        fields: of trajectory_msgs/JointTrajectoryPoint.
        lists: lists of Python floats instead of arrays.

    Returns:
        (time_from_start [ns], arrays...): the point's time after header.stamp and one
        float array per field.

    Raises:
        MessageError: as joint_state_arrays; 'point_count' if there is no such point.
    """
    if not -len(msg.points) <= index < len(msg.points):
        raise MessageError('point_count', f'trajectory has {len(msg.points)} points, '
                           f'point {index} wanted')
    point = msg.points[index]
    names = tuple(msg.joint_names)
    order = _indices(names, tuple(joint_names), False)
    arrays = tuple(_pick(getattr(point, f), f, names, order) for f in fields)
    if not lists:
        arrays = tuple(np.array(a) for a in arrays)
    return (duration_ns(point.time_from_start),) + arrays


def joint_state(joint_names, stamp, position=(), velocity=(), effort=(), frame_id=''):
    """A sensor_msgs/JointState; arrays [m, m/s, N] in the order of `joint_names`.

    Args:
        stamp: builtin_interfaces/Time, or integer nanoseconds.
    """
    msg = JointState()
    msg.header.stamp = stamp if isinstance(stamp, Time) else time_msg(stamp)
    msg.header.frame_id = frame_id
    msg.name = list(joint_names)
    msg.position = _floats(position)
    msg.velocity = _floats(velocity)
    msg.effort = _floats(effort)
    return msg


def stamp_ns(stamp):
    """builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def duration_ns(duration):
    """builtin_interfaces/Duration as integer nanoseconds."""
    return duration.sec * NS_PER_S + duration.nanosec


def time_msg(ns):
    """Integer nanoseconds as builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def fill_message(msg, values):
    """Set the fields of `msg` from a nested dict, as ``ros2 topic pub`` reads its YAML.

    Nested messages are dicts, sequences of messages lists of dicts; an int is accepted
    for a floating-point field. Returns `msg`.

    Raises:
        ValueError: a key is not a field of the message (the message names the field).
    """
    if not isinstance(values, dict):
        raise ValueError(f'{type(msg).__name__}: expected a mapping of fields, got {values!r}')
    fields = list(msg.get_fields_and_field_types())
    for key, value in values.items():
        if key not in fields:
            raise ValueError(f'{type(msg).__name__} has no field {key!r} '
                             f'(fields: {", ".join(fields)})')
        slot = msg.SLOT_TYPES[fields.index(key)]
        if isinstance(slot, NamespacedType):
            fill_message(getattr(msg, key), value)
            continue
        if isinstance(slot, (AbstractSequence, Array)):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f'{type(msg).__name__}.{key}: expected a list, got {value!r}')
            element = slot.value_type
            if isinstance(element, NamespacedType):
                cls = _message_class(element)
                value = [fill_message(cls(), v) for v in value]
            else:
                value = [_scalar(element, v) for v in value]
        else:
            value = _scalar(slot, value)
        setattr(msg, key, value)
    return msg


@functools.lru_cache(maxsize=64)
def _indices(names, joint_names, extra_joints):
    """Position in `names` of each of `joint_names` (cached: streams repeat their names)."""
    if names == joint_names:
        return None  # already in order
    seen = set()
    for name in names:
        if name in seen:
            raise MessageError('duplicate_joint', f'joint {name!r} appears twice in {list(names)}')
        seen.add(name)
    missing = [n for n in joint_names if n not in seen]
    if missing:
        raise MessageError('missing_joint', f'joint {missing[0]!r} missing from '
                           f'{list(names)} (expected {list(joint_names)})')
    if not extra_joints and len(names) != len(joint_names):
        unknown = [n for n in names if n not in joint_names]
        raise MessageError('unknown_joint', f'unknown joint {unknown[0]!r} in {list(names)} '
                           f'(expected {list(joint_names)})')
    return tuple(names.index(n) for n in joint_names)


def _pick(values, field, names, index):
    if len(values) != len(names):
        raise MessageError('length_mismatch', f'{field}: {len(values)} values for '
                           f'{len(names)} joint names')
    picked = list(values) if index is None else [values[i] for i in index]
    if not all(map(math.isfinite, picked)):
        k = next(i for i, v in enumerate(picked) if not math.isfinite(v))
        name = names[k if index is None else index[k]]
        raise MessageError('not_finite', f'{field} of {name!r} is {picked[k]}')
    return picked


def _floats(values):
    if isinstance(values, np.ndarray):
        return values.astype(float).tolist()
    return [float(v) for v in values]


def _scalar(slot, value):
    if (isinstance(slot, BasicType) and slot.typename in ('float', 'double')
            and isinstance(value, int) and not isinstance(value, bool)):
        return float(value)
    return value


def _message_class(namespaced):
    module = importlib.import_module('.'.join(namespaced.namespaces))
    return getattr(module, namespaced.name)
