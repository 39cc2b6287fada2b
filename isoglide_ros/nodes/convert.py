"""Messages to arrays and back, joints matched by name (shared by the package's nodes).

A JointState or a JointTrajectory names its joints; the model wants arrays in the order
of the robot's ``joint_names``. The readers here match by name, in any order, and raise
:class:`MessageError` with a short `reason` (for counting) and a message that says what
was wrong; :func:`trajectory_arrays` reads a whole JointTrajectory and
:func:`annotated_message` writes it back with efforts; :func:`fill_message` turns a nested
dict (YAML as ``ros2 topic pub`` takes it) into a message.
"""

import importlib
import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rosidl_parser.definition import AbstractSequence, Array, BasicType, NamespacedType
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import IsoglideError, MessageError, TrajectoryError
from isoglide_ros.model.kinematics import inverse_geometry
from isoglide_ros.io.cdr import read_stamp
from isoglide_ros.model.joints import joint_indices, joint_permutation
from isoglide_ros.planning.jtc import KINDS
from isoglide_ros.planning.supervisor import MeasuredState
from isoglide_ros.planning.takeover import TrajectoryArrays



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
    picked = pick_joints(tuple(msg.name), [(f, getattr(msg, f)) for f in fields], joint_names,
                         extra_joints)
    return picked if lists else tuple(np.array(p) for p in picked)


def pick_joints(names, fields, joint_names, extra_joints=False):
    """Values of a message's arrays in the order of `joint_names`, matched by name.

    Args:
        names: the message's joint names (a tuple).
        fields: (field name, values) pairs, each one value per name.
        joint_names, extra_joints: as joint_state_arrays.

    Returns:
        One list of floats per field, as a tuple.

    Raises:
        MessageError: as joint_state_arrays.
    """
    index = joint_indices(names, tuple(joint_names), extra_joints)
    return tuple(_pick(values, field, names, index) for field, values in fields)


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
    order = joint_indices(names, tuple(joint_names), False)
    arrays = tuple(_pick(getattr(point, f), f, names, order) for f in fields)
    if not lists:
        arrays = tuple(np.array(a) for a in arrays)
    return (duration_ns(point.time_from_start),) + arrays


_POINT_FIELDS = ('positions', 'velocities', 'accelerations', 'effort')


def trajectory_arrays(msg, joint_names):
    """A trajectory_msgs/JointTrajectory with any number of points, as arrays.

    Every point must carry the same fields, one finite value per joint: positions, and
    optionally velocities, velocities and accelerations (JTC's segment kind follows from
    the fields both ends of a segment carry: a mixture would make JTC run a mix of kinds,
    and accelerations without velocities zero commands). ``effort`` may be empty or one
    value per joint (JTC does not check its length). Times are not checked here
    (isoglide_ros.planning.jtc.JointTrajectorySpline refuses times that do not increase).

    Args:
        msg: the JointTrajectory; its joints matched by name, in any order.
        joint_names: the robot's joint names (a, b, c).

    Returns:
        TrajectoryArrays.

    Raises:
        MessageError: 'point_count' (no point), 'missing_joint', 'unknown_joint',
            'duplicate_joint', 'length_mismatch' (a field with a number of values other
            than 0 or one per joint, or positions missing), 'mixed_fields' (a field given
            at some points and not at others, or accelerations without velocities),
            'not_finite'; the message names the point, the field and the joint.
    """
    points = msg.points
    if not len(points):
        raise MessageError('point_count', 'trajectory has no points')
    names = list(msg.joint_names)
    permutation = joint_permutation(names, joint_names)
    count = len(names)
    given = {}
    for field in _POINT_FIELDS:
        lengths = [len(getattr(p, field)) for p in points]
        bad = next((k for k, n in enumerate(lengths)
                    if n != count and (n or field == 'positions')), None)
        if bad is not None:
            raise MessageError('length_mismatch', f'{field} of point {bad}: {lengths[bad]} '
                               f'values for {count} joint names')
        given[field] = bool(lengths[0])
        if any(bool(n) != given[field] for n in lengths):
            k = next(k for k, n in enumerate(lengths) if bool(n) != given[field])
            have, lack = (0, k) if given[field] else (k, 0)
            raise MessageError('mixed_fields', f'{field} given at point {have} but not at '
                               f'point {lack}: every point must carry the same fields (JTC '
                               'would run a mix of segment kinds)')
    if given['accelerations'] and not given['velocities']:
        raise MessageError('mixed_fields', 'accelerations without velocities: JTC has no '
                           'segment for them and would command zeros; give velocities too')
    arrays = {}
    for field in _POINT_FIELDS:
        if not given[field]:
            continue
        values = np.frombuffer(b''.join(_buffer(getattr(p, field)) for p in points),
                               dtype=np.float64).reshape(len(points), count)
        finite = np.isfinite(values)
        if not finite.all():
            k, j = np.argwhere(~finite)[0]
            raise MessageError('not_finite', f'{field} of point {k}, joint {names[j]!r} is '
                               f'{values[k, j]}')
        arrays[field] = values[:, permutation]
    times = np.array([duration_ns(p.time_from_start) for p in points], dtype=np.int64)
    kind = KINDS[given['velocities'] + given['accelerations']]
    return TrajectoryArrays(times, kind, arrays['positions'], arrays.get('velocities'),
                            arrays.get('accelerations'), permutation)


def _buffer(values):
    """The bytes of a float64 sequence field (array.array from rclpy; a list if a user set
    one)."""
    if hasattr(values, 'tobytes') and getattr(values, 'typecode', 'd') == 'd':
        return values.tobytes()
    return np.asarray(values, dtype=np.float64).tobytes()


def annotated_message(msg, arrays, annotated):
    """The trajectory `msg` again, with the efforts of `annotated` and its inserted points.

    The header and the joint order of `msg` are kept, and its own points keep their fields
    and time_from_start exactly (effort filled); inserted points get the spline's state
    with the same fields, at times on the nanosecond grid.

    Args:
        msg: the JointTrajectory `arrays` was read from (trajectory_arrays).
        arrays: its TrajectoryArrays.
        annotated: isoglide_ros.planning.jtc.AnnotatedTrajectory of the spline through `arrays`
            (its original points are those of `arrays`, in order).

    Returns:
        A new trajectory_msgs/JointTrajectory.

    Raises:
        TrajectoryError: two points would share a nanosecond (an annotation finer than
            time_from_start can say).
    """
    back = np.argsort(arrays.permutation)
    efforts = annotated.efforts[:, back].tolist()
    inserted = annotated.inserted.tolist()
    times_ns = [round(t * NS_PER_S) for t in annotated.times.tolist()]
    fields = [('positions', annotated.positions), ('velocities', annotated.velocities),
              ('accelerations', annotated.accelerations)]
    fields = [(name, values[:, back].tolist()) for name, values in fields
              if values is not None]
    originals = iter(msg.points)
    points, last = [], None
    for i, is_new in enumerate(inserted):
        if is_new:
            point = JointTrajectoryPoint()
            for name, values in fields:
                setattr(point, name, values[i])
            sec, nanosec = divmod(times_ns[i], NS_PER_S)
            point.time_from_start = Duration(sec=sec, nanosec=nanosec)
        else:
            given = next(originals)
            point = JointTrajectoryPoint(positions=given.positions,
                                         velocities=given.velocities,
                                         accelerations=given.accelerations,
                                         time_from_start=given.time_from_start)
            times_ns[i] = duration_ns(given.time_from_start)
        if last is not None and times_ns[i] <= last:
            raise TrajectoryError(f'points {i - 1} and {i} of the annotated trajectory fall '
                                  'on the same nanosecond: raise effort_tolerance')
        last = times_ns[i]
        point.effort = efforts[i]
        points.append(point)
    return JointTrajectory(header=msg.header, joint_names=msg.joint_names, points=points)


def trajectory_message(joint_names, stamp, points):
    """A trajectory_msgs/JointTrajectory of annotated points (isoglide_ros.planning.jtc), in
    the order of `joint_names` (the robot's).

    Args:
        joint_names: the robot's joint names.
        stamp: header.stamp, builtin_interfaces/Time or integer nanoseconds.
        points: AnnotatedTrajectory; its times [s] become time_from_start on the
            nanosecond grid.
    """
    fields = [(name, values.tolist()) for name, values in (
        ('positions', points.positions), ('velocities', points.velocities),
        ('accelerations', points.accelerations), ('effort', points.efforts))
        if values is not None]
    out = []
    for i, t in enumerate(points.times.tolist()):
        point = JointTrajectoryPoint()
        for name, values in fields:
            setattr(point, name, values[i])
        sec, nanosec = divmod(round(t * NS_PER_S), NS_PER_S)
        point.time_from_start = Duration(sec=sec, nanosec=nanosec)
        out.append(point)
    msg = JointTrajectory(joint_names=list(joint_names), points=out)
    msg.header.stamp = stamp if isinstance(stamp, Time) else time_msg(stamp)
    return msg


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


def planned_stamp(msg):
    """A setpoint's planned time [ns]: its header stamp, plus its first point's
    time_from_start for a JointTrajectory; the serialized bytes of a JointState read
    directly. None for a zero stamp (a setpoint for now) or bytes not in little-endian
    CDR."""
    if isinstance(msg, bytes):
        sec, nanosec = read_stamp(msg)
        return sec * NS_PER_S + nanosec if sec or nanosec else None
    stamp = msg.header.stamp
    if not stamp.sec and not stamp.nanosec:
        return None
    points = getattr(msg, 'points', None)
    return stamp_ns(stamp) + (duration_ns(points[0].time_from_start) if points else 0)


def read_setpoint(msg, reader, joint_names):
    """A setpoint as (stamp [ns], time_from_start [ns], q, qd, qdd or None), lists of 3 in
    the order of `joint_names`: the serialized bytes of a JointState (read by `reader`;
    position and velocity, no qdd) or a one-point JointTrajectory (positions, velocities,
    accelerations).

    Raises:
        MessageError: joints, lengths, values, or a trajectory without exactly one point.
    """
    if reader is not None:   # the bytes DDS carries (raw subscription): no message built
        sec, nanosec, names, position, velocity, _ = reader.fields(msg)
        q, qd = pick_joints(names, (('position', position), ('velocity', velocity)),
                            joint_names)
        return sec * NS_PER_S + nanosec, 0, q, qd, None
    if len(msg.points) != 1:
        raise MessageError('point_count', f'{len(msg.points)} points, expected 1')
    offset, q, qd, qdd = trajectory_point_arrays(msg, joint_names, lists=True)
    return stamp_ns(msg.header.stamp), offset, q, qd, qdd


def read_goal(source, msg, params):
    """The goal a goal message gives (joints matched by name): q (3,) [m] of a joint_goal
    (JointState) or a cartesian_goal (PointStamped: the platform point E, q = E + l4), or
    (TrajectoryArrays, header stamp [ns]) of a joint_trajectory (JointTrajectory).

    Raises:
        IsoglideError: the message cannot be a goal; its text starts with what it was.
    """
    try:
        if source == 'joint_goal':
            return joint_state_arrays(msg, params.joint_names, fields=('position',))[0]
        if source == 'cartesian_goal':
            point = (msg.point.x, msg.point.y, msg.point.z)
            source = f'cartesian_goal E={list(point)}'
            return inverse_geometry(params, point)
        source = f'{source} of {len(msg.points)} points'
        return trajectory_arrays(msg, params.joint_names), stamp_ns(msg.header.stamp)
    except IsoglideError as error:
        error.args = (f'{source}: {error}',)   # the same error: its fields stay
        raise


def measured_state(reader, raw, joint_names, received):
    """A serialized sensor_msgs/JointState as a supervisor's MeasuredState: q and qd of
    `joint_names` (other joints ignored; no velocities: 0), stamped with its header stamp,
    or the receive time `received` [ns] if that is 0.

    Raises:
        MessageError: a joint missing, a field's length wrong, a value not finite.
    """
    sec, nanosec, names, position, velocity, _ = reader.fields(raw)
    fields = [('position', position)] + ([('velocity', velocity)] if len(velocity) else [])
    picked = pick_joints(names, fields, joint_names, extra_joints=True)
    q = np.array(picked[0])
    qd = np.array(picked[1]) if len(picked) > 1 else np.zeros(len(q))
    stamp = sec * NS_PER_S + nanosec
    return MeasuredState(stamp or received, received, q, qd)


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
