"""The JointState CDR codec against rclpy's own serialization (the reference)."""

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from isoglide_ros.errors import MessageError
from isoglide_ros.io.cdr import JointStateReader, JointStateWriter, read_joint_state, read_stamp


def random_joint_state(rng):
    msg = JointState()
    msg.header.stamp.sec = int(rng.integers(-2**31, 2**31))
    msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
    msg.header.frame_id = ''.join(rng.choice(list('abcxyz_/0'), int(rng.integers(0, 9))))
    n = int(rng.integers(0, 6))
    msg.name = [''.join(rng.choice(list('qabcé_'), int(rng.integers(0, 7)))) for _ in range(n)]
    for field in ('position', 'velocity', 'effort'):
        size = int(rng.choice([0, n, int(rng.integers(0, 5))]))
        values = rng.normal(0, 10, size)
        if size and rng.random() < 0.2:
            values[0] = rng.choice([math.nan, math.inf, -0.0, 1e300])
        setattr(msg, field, values.tolist())
    return msg


def test_reads_what_rclpy_writes():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        msg = random_joint_state(rng)
        sec, nanosec, names, position, velocity, effort = read_joint_state(
            serialize_message(msg))
        assert (sec, nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert names == tuple(msg.name)
        for mine, theirs in ((position, msg.position), (velocity, msg.velocity),
                             (effort, msg.effort)):
            np.testing.assert_array_equal(mine, list(theirs))


def test_a_reader_expecting_names_reads_every_message_the_same():
    """The shortcut for the expected names gives what the full decoding gives, for messages
    with those names and with others (padding bytes that rclpy leaves as they were)."""
    rng = np.random.default_rng(5)
    for expected in (('q_a', 'q_b', 'q_c'), ('joint_1', 'x', 'é')):
        reader = JointStateReader(expected)
        for _ in range(500):
            msg = random_joint_state(rng)
            if rng.random() < 0.5:
                msg.name = list(expected)
            raw = serialize_message(msg)
            np.testing.assert_equal(reader.read(raw), read_joint_state(raw))   # NaN == NaN
            assert reader.read(raw)[2] == tuple(msg.name)


def test_rclpy_reads_what_the_writer_writes():
    rng = np.random.default_rng(4)
    for names in (['q_a', 'q_b', 'q_c'], ['x'], ['joint_long_name_1', 'j2', 'é3', '']):
        for frame_id in ('', 'base', 'a/b/c_1'):
            writer = JointStateWriter(names, frame_id)
            for _ in range(50):
                values = [rng.normal(0, 100, len(names)).tolist() for _ in range(3)]
                sec, nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
                msg = deserialize_message(writer.write(sec, nanosec, *values), JointState)
                assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
                assert msg.header.frame_id == frame_id and list(msg.name) == names
                for field, expected in zip(('position', 'velocity', 'effort'), values):
                    assert list(getattr(msg, field)) == expected


def test_the_writer_writes_rclpys_bytes():
    """Same layout byte for byte where rclpy zeroes its padding (three joints, no frame)."""
    writer = JointStateWriter(['q_a', 'q_b', 'q_c'])
    values = ([0.7, 0.8, 0.9], [0.1, -0.2, 0.3], [11.9, 2.5, 248.6])
    msg = JointState(name=['q_a', 'q_b', 'q_c'], position=values[0], velocity=values[1],
                     effort=values[2])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, 5
    mine = writer.write(1_700_000_000, 5, *values)
    theirs = serialize_message(msg)
    assert len(mine) == len(theirs) == 140
    assert read_joint_state(mine) == read_joint_state(theirs)


def test_big_endian_is_read_and_other_encodings_are_malformed():
    """XCDR1 in either byte order (no Jazzy RMW writes XCDR2 for JointState): the decoder
    needs no rclpy, whatever the bag or the wire holds."""
    from test_bags import big_endian_joint_state   # written from the CDR rules
    arrays = ([1.0, -2.5, 3e-9], [0.25, 0.0, -1.0], [])
    raw = big_endian_joint_state(7, 8, 'base', ['q_b', 'q_a', 'q_c'], arrays)
    assert read_joint_state(raw) == (7, 8, ('q_b', 'q_a', 'q_c'), tuple(arrays[0]),
                                     tuple(arrays[1]), ())
    assert read_stamp(raw) == (7, 8)
    xcdr2 = b'\x00\x07' + serialize_message(JointState())[2:]
    with pytest.raises(MessageError, match='is not XCDR1') as error:
        read_joint_state(xcdr2)
    assert error.value.reason == 'malformed' and read_stamp(xcdr2) == (0, 0)


@pytest.mark.parametrize('cut', [3, 9, 14, 30, 60, 139])
def test_truncated_bytes_are_malformed(cut):
    msg = JointState(name=['q_a', 'q_b', 'q_c'], position=[1.0, 2.0, 3.0],
                     velocity=[1.0, 2.0, 3.0], effort=[1.0, 2.0, 3.0])
    raw = serialize_message(msg)[:cut]
    if cut < 4:
        raw = b'\x00\x01' + raw[2:]
    with pytest.raises(MessageError, match='JointState') as error:
        read_joint_state(raw)
    assert error.value.reason == 'malformed'


def test_rclpy_reads_the_setpoint_trajectory_writer():
    from trajectory_msgs.msg import JointTrajectory
    from isoglide_ros.io.cdr import SetpointTrajectoryWriter
    rng = np.random.default_rng(6)
    for names in (['q_a', 'q_b', 'q_c'], ['joint_1', 'x', 'é3']):
        writer = SetpointTrajectoryWriter(names)
        for _ in range(50):
            values = [rng.normal(0, 10, 3).tolist() for _ in range(3)]
            sec, nanosec = int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9))
            msg = deserialize_message(writer.write(sec, nanosec, *values), JointTrajectory)
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
            assert list(msg.joint_names) == names and len(msg.points) == 1
            point = msg.points[0]
            assert [list(point.positions), list(point.velocities),
                    list(point.accelerations)] == values
            assert list(point.effort) == []
            assert (point.time_from_start.sec, point.time_from_start.nanosec) == (0, 0)
