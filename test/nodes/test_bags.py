"""Bags written by the record path: nothing lost (count, stamps, values), sqlite3 reads the
same as MCAP, the metadata of ROS 2 Jazzy; identify's answers to bad input."""

import json
import os
import struct
import sys

import numpy as np
import pytest
import yaml
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from isoglide_ros.cli import identify as identify_cli
from isoglide_ros.errors import IdentificationError
from isoglide_ros.nodes.convert import joint_state
from isoglide_ros.nodes.record_node import write_messages
from isoglide_ros.io.bags import JOINT_STATE, BagWriter, bag_messages, message_definition
from isoglide_ros.io.run_files import read_run

NAMES = ('q_a', 'q_b', 'q_c')
START = 1_750_000_000_123_456_789   # ns
CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'isoglide_t3.yaml')


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def random_states(rng, count, names=NAMES):
    """(receive time, JointState) pairs with random values, stamps 2 ms apart."""
    out = []
    for k in range(count):
        stamp = START + 2_000_000 * k + int(rng.integers(0, 1000))
        msg = joint_state(names, stamp, rng.normal(size=len(names)),
                          rng.normal(size=len(names)), rng.normal(size=len(names)))
        out.append((stamp + 50_000, msg))
    return out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_loses_nothing(tmp_path, rng, storage):
    messages = random_states(rng, 1000)
    path = tmp_path / 'bag'
    assert write_messages(path, '/joint_states', messages, storage) == 1000
    read = list(bag_messages(path))
    assert len(read) == 1000
    for (timestamp, msg), (topic, msgtype, stamp, raw) in zip(messages, read):
        assert (topic, msgtype, stamp) == ('/joint_states', 'sensor_msgs/msg/JointState',
                                           timestamp)
        again = deserialize_message(raw, JointState)
        assert again.header.stamp == msg.header.stamp
        assert list(again.name) == list(msg.name)
        for field in ('position', 'velocity', 'effort'):
            assert list(getattr(again, field)) == list(getattr(msg, field))   # bit for bit
    run = read_run(path, NAMES)
    stamps = np.array([m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                       for _, m in messages])
    np.testing.assert_array_equal(run.t, (stamps - stamps[0]) * 1e-9)
    np.testing.assert_array_equal(run.effort, [list(m.effort) for _, m in messages])


def test_sqlite3_reads_the_same_as_mcap(tmp_path, rng):
    messages = random_states(rng, 300)
    runs = []
    for storage in ('mcap', 'sqlite3'):
        write_messages(tmp_path / storage, '/joint_states', messages, storage)
        runs.append(read_run(tmp_path / storage, NAMES))
    for a, b in zip(runs[0][:4], runs[1][:4]):
        np.testing.assert_array_equal(a, b)
    assert os.path.isfile(tmp_path / 'sqlite3' / 'sqlite3.db3')
    assert os.path.isfile(tmp_path / 'mcap' / 'mcap.mcap')


def test_metadata_as_jazzy_writes_it(tmp_path, rng):
    """rosbag2 version 9, and the type hash of the installed message (the ROS build's own
    share/sensor_msgs/msg/JointState.json, not computed here) with its definition."""
    from rosbags.rosbag2 import Reader
    write_messages(tmp_path / 'bag', '/joint_states', random_states(rng, 10))
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 10
    topic = info['topics_with_message_count'][0]
    assert topic['message_count'] == 10
    assert topic['topic_metadata']['name'] == '/joint_states'
    assert topic['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert topic['topic_metadata']['serialization_format'] == 'cdr'
    description = os.path.join(sys.prefix, 'share', 'sensor_msgs', 'msg', 'JointState.json')
    with open(description, encoding='utf-8') as stream:
        hashes = json.load(stream)['type_hashes']
    expected = next(h['hash_string'] for h in hashes
                    if h['type_name'] == 'sensor_msgs/msg/JointState')
    assert topic['topic_metadata']['type_description_hash'] == expected
    with Reader(tmp_path / 'bag') as reader:
        (connection,) = reader.connections
        assert connection.msgdef.data.startswith('std_msgs/Header header\nstring[] name')
        assert 'MSG: builtin_interfaces/Time' in connection.msgdef.data


def write_run(path, rng, names=NAMES, count=400, fields=('position', 'velocity', 'effort')):
    messages = []
    for k, (timestamp, msg) in enumerate(random_states(rng, count, names)):
        for field in {'position', 'velocity', 'effort'} - set(fields):
            setattr(msg, field, [])
        messages.append((timestamp, msg))
    write_messages(path, '/joint_states', messages)


def identify(tmp_path, *args):
    output = tmp_path / 'identified.yaml'
    status = identify_cli.main([*args, '--params-file', CONFIG, '--output', str(output)])
    return status, output


def test_bad_input_clear_error_and_no_file(tmp_path, rng, capsys):
    cases = {}
    write_messages(tmp_path / 'other', '/other', random_states(rng, 300))
    cases['no topic'] = (['--bag', str(tmp_path / 'other')], 3, 'no topic /joint_states')
    write_run(tmp_path / 'missing', rng, names=('q_a', 'q_b', 'x'))
    cases['joint missing'] = (['--bag', str(tmp_path / 'missing')], 4, "joint 'q_c' missing")
    write_run(tmp_path / 'no_effort', rng, fields=('position', 'velocity'))
    cases['no effort'] = (['--bag', str(tmp_path / 'no_effort')], 4, 'effort absent')
    write_run(tmp_path / 'few', rng, count=50)
    cases['few samples'] = (['--bag', str(tmp_path / 'few')], 5, '50 samples')
    cases['not a bag'] = (['--bag', str(tmp_path / 'nothing')], 3, 'no such bag')
    for name, (args, status, message) in cases.items():
        got, output = identify(tmp_path, *args)
        err = capsys.readouterr().err
        assert (got, message in err) == (status, True), (name, err)
        assert not output.exists(), name
    # an unclosed recording (no metadata.yaml)
    os.makedirs(tmp_path / 'open')
    (tmp_path / 'open' / 'open.mcap').write_bytes(b'\x89MCAP0\r\n')
    got, output = identify(tmp_path, '--bag', str(tmp_path / 'open'))
    assert got == 3 and 'not closed' in capsys.readouterr().err and not output.exists()


def test_unwritable_outputs_are_refused_first_and_leave_nothing(tmp_path, rng, capsys):
    """Named with the path given, before any work; no parameter file without its plot."""
    write_run(tmp_path / 'run', rng)
    (tmp_path / 'folder').mkdir()
    output = tmp_path / 'identified.yaml'
    for option, path, message in (('--output', tmp_path / 'folder', 'is a folder'),
                                  ('--plot', '/proc/forces.png', 'cannot write there')):
        args = ['--bag', str(tmp_path / 'run'), '--params', CONFIG]   # still takes --params
        args += (['--output', str(path)] if option == '--output' else
                 ['--output', str(output), '--plot', str(path)])
        status = identify_cli.main(args)
        err = capsys.readouterr().err
        assert status == 1 and f'{option} {path}: {message}' in err, err
        assert sorted(p.name for p in tmp_path.iterdir()) == ['folder', 'run']   # no temp


def test_standing_still_is_too_little_excitation(tmp_path, capsys):
    messages = []
    for k in range(1000):
        stamp = START + 2_000_000 * k
        messages.append((stamp, joint_state(NAMES, stamp, (0.7, 0.8, 0.9), (0.0, 0.0, 0.0),
                                            (11.9, 2.5, 248.6))))
    write_messages(tmp_path / 'still', '/joint_states', messages)
    status, output = identify(tmp_path, '--bag', str(tmp_path / 'still'))
    assert status == IdentificationError.EXIT_STATUS['excitation'] == 6
    assert 'does not move' in capsys.readouterr().err
    assert not output.exists()


def big_endian_joint_state(sec, nanosec, frame_id, names, arrays):
    """A JointState in big-endian CDR (encapsulation 0x0000), written out from the CDR rules:
    each primitive aligned to its size from the start of the payload."""
    out = bytearray(b'\x00\x00\x00\x00')

    def put(fmt, *values):
        out.extend(bytes(-(len(out) - 4) % struct.calcsize('>' + fmt[-1])))
        out.extend(struct.pack('>' + fmt, *values))

    def string(text):
        data = text.encode() + b'\0'
        put('I', len(data))
        out.extend(data)

    put('iI', sec, nanosec)
    string(frame_id)
    put('I', len(names))
    for name in names:
        string(name)
    for values in arrays:
        put('I', len(values))
        if len(values):
            put(f'{len(values)}d', *values)
    return bytes(out)


def test_a_bag_reads_every_shape_of_joint_state(tmp_path, rng):
    """Fast DDS pads a message to 8 bytes (rosbags 0.11 refuses such JointStates): other
    joints, names and frame ids of any length, joints in any order, and big-endian messages
    (read by rclpy) all give the recorded values of the robot's joints."""
    expected = []
    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/joint_states', JOINT_STATE)
        for k in range(300):
            extra = [''.join(rng.choice(list('abcdefgh_'), int(rng.integers(1, 12))))
                     for _ in range(int(rng.integers(0, 3)))]
            names = list(rng.permutation(list(NAMES) + extra))
            arrays = [rng.normal(size=len(names)) for _ in range(3)]
            stamp = START + 2_000_000 * k
            frame_id = 'base' * int(rng.integers(0, 3))
            if k % 3:
                msg = joint_state(names, stamp, *arrays)
                msg.header.frame_id = frame_id
                raw = serialize_message(msg)
            else:
                raw = big_endian_joint_state(*divmod(stamp, 10 ** 9), frame_id, names,
                                             [a.tolist() for a in arrays])
            bag.write('/joint_states', stamp, raw)
            expected.append([[a[names.index(j)] for j in NAMES] for a in arrays])
    run = read_run(tmp_path / 'bag', NAMES)
    expected = np.array(expected)
    np.testing.assert_allclose(run.t, np.arange(300) * 2e-3, rtol=0, atol=1e-12)   # < 1 ns
    for got, want in zip((run.q, run.qd, run.effort), np.moveaxis(expected, 1, 0)):
        np.testing.assert_array_equal(got, want)


# --- a recording cut short ---------------------------------------------------------------------

WRITER = '''
import sys, time
from isoglide_ros.io.bags import JOINT_STATE, BagWriter
from isoglide_ros.io.cdr import JointStateWriter
path, storage = sys.argv[1], sys.argv[2]
cdr = JointStateWriter(('q_a', 'q_b', 'q_c'))
with BagWriter(path, storage) as bag:
    bag.add_topic('/joint_states', JOINT_STATE)
    for k in range(1300):
        stamp = 1_750_000_000_000_000_000 + 2_000_000 * k
        bag.write('/joint_states', stamp, cdr.write(*divmod(stamp, 10 ** 9), (k, k, k),
                                                   (0.0, 0.0, 0.0), (1.0, 2.0, 3.0)))
        if k + 1 in (250, 500, 750, 1000):
            bag.flush()
    print('flushed 1000, 300 more written', flush=True)
    time.sleep(600)                  # (the 300 after the last flush: lost by the kill)
'''


def killed_recording(tmp_path, storage):
    """A bag whose writer was killed by SIGKILL after 1000 flushed messages and 300 more
    written: (the bag, the messages flushed when it died)."""
    import signal
    import subprocess
    path = tmp_path / 'bag'
    process = subprocess.Popen([sys.executable, '-c', WRITER, str(path), storage],
                               stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        line = process.stdout.readline()         # the kill waits for the last flush
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert line.startswith('flushed 1000') and process.returncode == -signal.SIGKILL
    assert not (path / 'metadata.yaml').exists()
    return path, 1000


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_killed_recording_is_read_to_its_last_flush_and_recovered(tmp_path, storage):
    """BagWriter.flush, then SIGKILL: identify's reader gets every message up to the last
    flush (a warning says the bag was not closed), `record --recover` rewrites a complete
    bag that rosbags' reader opens, message for message, and keeps the cut original."""
    from rosbags.rosbag2 import Reader

    from isoglide_ros.io.recovery import recover_bag
    path, flushed = killed_recording(tmp_path, storage)
    run = read_run(path, NAMES)
    assert len(run.t) == flushed and (run.q[:, 0] == np.arange(flushed)).all()
    (warning,) = run.warnings
    assert 'not closed' in warning and f'{flushed} messages' in warning
    assert 'record --recover' in warning
    text = recover_bag(path)
    assert f'recovered {flushed} messages' in text
    with Reader(path) as reader:
        (connection,) = reader.connections
        assert connection.msgtype == JOINT_STATE and reader.message_count == flushed
        assert connection.digest == message_definition(JOINT_STATE)[1]
        raws = [bytes(raw) for _, _, raw in reader.messages()]
    again = read_run(path, NAMES)
    assert again.warnings == ()
    for a, b in zip(run[:4], again[:4]):
        np.testing.assert_array_equal(a, b)
    assert len(raws) == flushed
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    assert (path / f'bag{suffix}.cut').exists()
    with pytest.raises(IdentificationError, match='the bag is complete'):
        recover_bag(path)


def test_a_cut_mcap_keeps_its_complete_chunks(tmp_path, rng):
    """An MCAP file cut inside its last chunk (a crash while writing it): the chunks before
    it are read, the bytes after them counted as lost; a file cut before any chunk, or
    empty, holds nothing to read: an 'input' error that says so."""
    import shutil
    with BagWriter(tmp_path / 'whole') as bag:
        bag.add_topic('/joint_states', JOINT_STATE)
        for k, (stamp, msg) in enumerate(random_states(rng, 600)):
            bag.write('/joint_states', stamp, serialize_message(msg))
            if k in (199, 399):
                bag.flush()
        whole = (tmp_path / 'whole' / 'whole.mcap').read_bytes()
        bag.flush()
        flushed = (tmp_path / 'whole' / 'whole.mcap').read_bytes()
    inside = len(whole) + (len(flushed) - len(whole)) // 2     # in the last chunk's record
    for name, data, count in (('cut', flushed[:inside], 400), ('before', whole[:200], 0),
                              ('empty', b'', 0)):
        (tmp_path / name).mkdir()
        (tmp_path / name / f'{name}.mcap').write_bytes(data)
        if count:
            run = read_run(tmp_path / name, NAMES)
            assert len(run.t) == count
            assert 'bytes at its end hold no complete record (lost)' in run.warnings[0]
        else:
            with pytest.raises(IdentificationError) as error:
                read_run(tmp_path / name, NAMES)
            assert error.value.kind == 'input'
            assert 'empty' in str(error.value) or 'no complete message' in str(error.value)
    shutil.rmtree(tmp_path / 'whole')
