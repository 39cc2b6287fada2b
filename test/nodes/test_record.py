"""The record executable on a live graph: it records what a node publishes and closes the bag
on SIGINT (or at the end of --duration); what it wrote reads back, message for message; killed
by SIGKILL, it leaves what it flushed, which identify reads and record --recover rewrites."""

import os
import sys

import numpy as np
import yaml
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from isoglide_ros.io.bags import bag_messages
from isoglide_ros.io.run_files import read_run

NAMES = ('q_a', 'q_b', 'q_c')
CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'isoglide_t3.yaml')


def record_command(*args):
    return [sys.executable, '-m', 'isoglide_ros.nodes.record_node', *args]


def wait_for(process, text, timeout):
    import time
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if text in process.output():
            return True
        time.sleep(0.05)
    return False


def check_bag(path, storage, least=100):
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == storage and info['version'] == 9
    (topic,) = info['topics_with_message_count']
    messages = list(bag_messages(path))
    assert len(messages) == topic['message_count'] == info['message_count'] > least
    received = np.array([m[2] for m in messages])
    assert (np.diff(received) >= 0).all()
    states = [deserialize_message(m[3], JointState) for m in messages]
    stamps = np.array([s.header.stamp.sec * 10 ** 9 + s.header.stamp.nanosec for s in states])
    assert (np.diff(stamps) > 0).all()       # the simulator's stream, nothing repeated
    assert all(list(s.name) == list(NAMES) for s in states)
    run = read_run(path, NAMES)
    np.testing.assert_array_equal(run.q, [list(s.position) for s in states])
    return len(messages)


def recording(node_graph, bag, seconds):
    """The simulator's joint_states (500 Hz) recorded into `bag` for `seconds` once record
    subscribed: the record process, still running."""
    simulator = node_graph.start('simulator_node')
    assert wait_for(simulator, 'braked until', 20), simulator.output()
    recorder = node_graph.start_command('record', record_command('-o', str(bag)))
    assert wait_for(recorder, 'subscribed to /joint_states', 20), recorder.output()
    wait_for(recorder, 'never printed', seconds)
    return recorder


def test_records_the_simulator_and_closes_on_sigint(tmp_path, node_graph):
    bag = tmp_path / 'bag'
    recorder = recording(node_graph, bag, 1.5)      # ~750 messages at 500 Hz
    status = node_graph.stop(['record'])['record']
    output = recorder.output()
    assert status == 0, output
    count = check_bag(bag, 'mcap')
    assert f'record: {count} messages in {bag}' in output


def test_sqlite3_with_a_type_and_a_duration(tmp_path, node_graph):
    bag = tmp_path / 'bag'
    simulator = node_graph.start('simulator_node')
    assert wait_for(simulator, 'braked until', 20), simulator.output()
    recorder = node_graph.start_command('record', record_command(
        '/joint_states:sensor_msgs/msg/JointState', '-o', str(bag), '--storage', 'sqlite3',
        '--duration', '4'))
    status = recorder.wait(timeout=30)
    output = recorder.output()
    assert status == 0, output
    assert 'duration reached' in output
    check_bag(bag, 'sqlite3', least=50)   # discovery takes part of the 4 s on a busy machine


def test_an_existing_bag_is_refused(tmp_path, node_graph):
    (tmp_path / 'bag').mkdir()
    recorder = node_graph.start_command('record', record_command('-o', str(tmp_path / 'bag')))
    status = recorder.wait(timeout=30)
    output = recorder.output()
    assert status == 1 and 'exists already' in output, output


def test_a_bad_topic_or_type_is_a_usage_error_and_leaves_no_folder(tmp_path):
    """Checked before the bag is created: a retry with the same -o then works."""
    import subprocess
    for args, reason in ((['/joint_states:sensor_msgs/msg/JointStat'], 'is not installed'),
                         (['/bad topic'], 'Invalid topic name'),
                         (['/a', '/a'], "'/a' given twice")):
        result = subprocess.run(record_command('-o', str(tmp_path / 'bag'), *args),
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and reason in result.stderr, result.stderr
        assert not (tmp_path / 'bag').exists()


def test_a_killed_record_loses_at_most_its_last_flush(tmp_path, node_graph, capsys):
    """SIGKILL to record's process group mid-run (a power loss, the OOM killer): no
    metadata.yaml, but its chunks were flushed every FLUSH_PERIOD: identify reads them with
    a warning, and `record --recover` rewrites a complete bag that rosbags opens, holding
    every message of them. The last one was received within 2 s of the kill (FLUSH_PERIOD,
    0.5 s, plus what a busy machine delays the recorder's timer by)."""
    import subprocess
    import time

    from rosbags.rosbag2 import Reader

    from isoglide_ros.cli import identify as identify_cli
    from isoglide_ros.io.recovery import Message, scan_bag
    from isoglide_ros.nodes.record_node import FLUSH_PERIOD
    assert FLUSH_PERIOD <= 1.0
    bag = tmp_path / 'bag'
    recorder = recording(node_graph, bag, 3.0)      # ~1500 messages at 500 Hz
    recorder.kill()                                  # SIGKILL to its process group
    killed_at = time.time_ns()
    assert recorder.returncode == -9 and not (bag / 'metadata.yaml').exists()
    run = read_run(bag, NAMES)
    assert len(run.t) > 250 and 'not closed' in run.warnings[0], run.warnings
    last = max(item.timestamp for scan in scan_bag(bag) for item in scan
               if isinstance(item, Message))
    with capsys.disabled():
        print(f'\nkilled record: {len(run.t)} messages read back, the last received '
              f'{(killed_at - last) * 1e-9:.2f} s before the kill')
    assert killed_at - last < 2e9, (killed_at - last) * 1e-9
    status = identify_cli.main(['--bag', str(bag), '--params-file', CONFIG,
                                '--output', str(tmp_path / 'identified.yaml')])
    err = capsys.readouterr().err
    assert 'identify: warning:' in err and 'not closed' in err
    # read, and refused for what it holds: the simulator stood braked (no command), every
    # effort 0
    assert status == 5 and 'drives off or braked' in err, err
    result = subprocess.run(record_command('--recover', str(bag)), capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert f'recovered {len(run.t)} messages' in result.stderr
    with Reader(bag) as reader:
        assert reader.message_count == len(run.t)
    assert check_bag(bag, 'mcap', least=250) == len(run.t)
