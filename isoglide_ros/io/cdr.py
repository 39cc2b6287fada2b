"""sensor_msgs/JointState as DDS carries it (CDR), read and written without a Python message.

rclpy turns each JointState into a Python object and back (deserialize 14 us, serialize
6 us here: more than the model's 8 us), on top of its executor. The nodes' hot topics take
the serialized bytes (``raw=True`` subscriptions, ``publish(bytes)``) and use this module.

The layout is XCDR1, little endian (encapsulation 0x0001, what rmw_fastrtps writes): after
the 4-byte encapsulation header, primitives are aligned to their size relative to the start
of the payload, a string is a uint32 length (with its NUL) and its bytes, a sequence a uint32
count and its elements. JointState: header (stamp: int32 sec, uint32 nanosec; frame_id
string), name (sequence<string>), position, velocity, effort (sequence<double>). Both byte
orders of XCDR1 are read (encapsulation 0x0000 is big endian); any other encapsulation
(XCDR2, which no Jazzy RMW writes for these types) is refused as malformed. No ROS needed:
this is the package's one JointState decoder, for the nodes' hot topics and the bags that
identification reads (:mod:`isoglide_ros.io.bags`).
"""

import struct
from collections.abc import Sequence

from isoglide_ros.errors import MessageError

_LITTLE_ENDIAN_CDR = b'\x00\x01'
_BIG_ENDIAN_CDR = b'\x00\x00'
_UINT = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
# byte order of each XCDR1 encapsulation: (uint32, stamp, struct prefix)
_ORDERS = {_LITTLE_ENDIAN_CDR: (_UINT, _STAMP, '<'),
           _BIG_ENDIAN_CDR: (struct.Struct('>I'), struct.Struct('>iI'), '>')}

# (sec, nanosec, names, position, velocity, effort) of a JointState
JointStateFields = tuple[int, int, tuple[str, ...], tuple[float, ...], tuple[float, ...],
                         tuple[float, ...]]


def _align(offset: int, size: int) -> int:
    return offset + (-offset % size)


def read_stamp(raw: bytes) -> tuple[int, int]:
    """(sec, nanosec) of the header that a serialized message starts with; (0, 0) if the
    bytes are not XCDR1 or too short."""
    order = _ORDERS.get(bytes(raw[:2]))
    if order is None or len(raw) < 12:
        return 0, 0
    return order[1].unpack_from(raw, 4)


def _names_block(names: Sequence[str]) -> bytes:
    """The bytes of a name sequence as they follow an aligned count (zero padding)."""
    block = bytearray(_UINT.pack(len(names)))
    for name in names:
        block += bytes(-len(block) % 4)
        text = name.encode() + b'\x00'
        block += _UINT.pack(len(text)) + text
    return bytes(block)


class JointStateReader:
    """Reads serialized JointStates; a stream whose names are `expected` (the usual case:
    a node publishes the robot's joint_names, in order) skips decoding them.

    Args:
        expected: the names most messages will carry, in order (or ()).
    """

    def __init__(self, expected: Sequence[str] = ()) -> None:
        self._expected = tuple(expected)
        self._block = _names_block(self._expected) if self._expected else None

    def read(self, raw: bytes) -> JointStateFields:
        """The fields of a serialized JointState (XCDR1, either byte order).

        Args:
            raw: the message's bytes, as a raw subscription hands them over.

        Returns:
            (sec, nanosec, names, position, velocity, effort): the stamp's two fields, the
            names as a tuple of str, the three arrays as tuples of floats.

        Raises:
            MessageError('malformed'): another encapsulation, the bytes end early or a
                length does not fit.
        """
        order = _ORDERS.get(bytes(raw[:2]))
        if order is None:
            raise MessageError('malformed', f'JointState: encapsulation 0x{bytes(raw[:2]).hex()}'
                               ' is not XCDR1 (0x0000 or 0x0001)')
        uint, stamp, prefix = order
        try:
            sec, nanosec = stamp.unpack_from(raw, 4)
            o = 12                                    # frame_id: length, chars
            o += 4 + uint.unpack_from(raw, o)[0]
            o = _align(o - 4, 4) + 4
            if (self._block is not None and prefix == '<'
                    and raw.startswith(self._block, o)):
                names = self._expected
                o += len(self._block)
            else:
                names, o = _read_names(raw, o, uint)
            arrays = []
            for _ in range(3):
                o = _align(o - 4, 4) + 4
                count = uint.unpack_from(raw, o)[0]
                o += 4
                if count:
                    o = _align(o - 4, 8) + 4
                    if o + 8 * count > len(raw):
                        raise MessageError('malformed', 'JointState: an array runs past the end')
                    arrays.append(struct.unpack_from(f'{prefix}{count}d', raw, o))
                    o += 8 * count
                else:
                    arrays.append(())
        except (struct.error, UnicodeDecodeError) as error:
            raise MessageError('malformed',
                               f'JointState: cannot read its bytes ({error})') from None
        return (sec, nanosec, names) + tuple(arrays)

    fields = read   # the name the nodes use


def _read_names(raw: bytes, o: int, uint: struct.Struct = _UINT) -> tuple[tuple[str, ...], int]:
    """(names, offset after them) of the name sequence whose count is at `o`."""
    count = uint.unpack_from(raw, o)[0]
    o += 4
    names = []
    for _ in range(count):
        o = _align(o - 4, 4) + 4
        length = uint.unpack_from(raw, o)[0]
        if not 0 < length <= len(raw) - o - 4:
            raise MessageError('malformed', 'JointState: a joint name runs past the end')
        names.append(raw[o + 4:o + 3 + length].decode())
        o += 4 + length
    return tuple(names), o


read_joint_state = JointStateReader().read


class _Layout:
    """The bytes of a message that starts with a std_msgs/Header, built field by field:
    the encapsulation, the stamp (zero: written per message) and the frame_id first."""

    def __init__(self, frame_id: str) -> None:
        self.buffer = bytearray(b'\x00\x01\x00\x00') + bytes(8)
        frame = frame_id.encode() + b'\x00'
        self.put(_UINT.pack(len(frame)) + frame, 4)

    def put(self, data: bytes, alignment: int) -> int:
        """Append `data` aligned to `alignment` in the payload; its offset in the buffer."""
        self.buffer.extend(bytes(-(len(self.buffer) - 4) % alignment))
        start = len(self.buffer)
        self.buffer.extend(data)
        return start


class JointStateWriter:
    """Serializes JointStates with fixed names and `size` values per array into one reused
    buffer: the layout (and every byte but the stamp and the values) is fixed once, each
    message is four struct.pack_into.

    Args:
        names: the joint names (the message's `name`), in order.
        frame_id: the header's frame_id.
        size: values per array (position, velocity, effort); default one per name.
        effort: False leaves the effort array empty (a setpoint: position and velocity).
    """

    def __init__(self, names: Sequence[str], frame_id: str = '', size: int | None = None,
                 effort: bool = True) -> None:
        self.size = len(names) if size is None else size
        layout = _Layout(frame_id)
        layout.put(_names_block(names), 4)
        self._offsets = []
        for k in range(3):
            size = self.size if k < 2 or effort else 0
            layout.put(_UINT.pack(size), 4)
            if size:
                self._offsets.append(layout.put(bytes(8 * size), 8))
        self._values = struct.Struct(f'<{self.size}d')
        self._buffer = layout.buffer

    def write(self, sec: int, nanosec: int, position: Sequence[float],
              velocity: Sequence[float], effort: Sequence[float] = ()) -> bytes:
        """The bytes of a JointState with this stamp and these values (`size` floats
        each; ignored where the array is empty)."""
        buffer, pack = self._buffer, self._values.pack_into
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        for offset, values in zip(self._offsets, (position, velocity, effort)):
            pack(buffer, offset, *values)
        return bytes(buffer)


class SetpointTrajectoryWriter:
    """Serializes the one-point trajectory_msgs/JointTrajectory of a setpoint (fixed joint
    names; positions, velocities, accelerations of `size` values, no effort,
    time_from_start 0), into one reused buffer.

    JointTrajectory: header, joint_names (sequence<string>), points (sequence of
    JointTrajectoryPoint: positions, velocities, accelerations, effort (sequence<double>),
    time_from_start (int32 sec, uint32 nanosec)).
    """

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        self.size = len(names)
        layout = _Layout(frame_id)
        layout.put(_names_block(names), 4)
        layout.put(_UINT.pack(1), 4)                            # one point
        self._offsets = []
        for _ in range(3):                                      # positions, velocities, acc.
            layout.put(_UINT.pack(self.size), 4)
            self._offsets.append(layout.put(bytes(8 * self.size), 8))
        layout.put(_UINT.pack(0), 4)                            # effort: empty
        layout.put(bytes(8), 4)                                 # time_from_start: 0
        self._values = struct.Struct(f'<{self.size}d')
        self._buffer = layout.buffer

    def write(self, sec: int, nanosec: int, positions: Sequence[float],
              velocities: Sequence[float], accelerations: Sequence[float]) -> bytes:
        """The bytes of the setpoint's trajectory with this stamp and these values."""
        buffer, pack = self._buffer, self._values.pack_into
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        for offset, values in zip(self._offsets, (positions, velocities, accelerations)):
            pack(buffer, offset, *values)
        return bytes(buffer)


__all__ = ['JointStateFields', 'JointStateReader', 'JointStateWriter',
           'SetpointTrajectoryWriter', 'read_joint_state', 'read_stamp']
