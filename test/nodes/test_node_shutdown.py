"""Ctrl-C stops a node promptly and cleanly, also with the other nodes talking to it.

The three nodes run as processes in a namespace of their own, exchange setpoints, forces
and states, and get SIGINT all at once (as the demo and `ros2 launch` stop them). A node
whose teardown hangs (seen with rclpy's EventsExecutor when a node still on it is
destroyed) is caught here, three rounds at a time, rather than in a user's robot stack.
"""

import os
import re
import signal
import time

import pytest

NODES = ('trajectory_node', 'dynamics_node', 'simulator_node')
STOP_WITHIN = 5.0  # s


@pytest.mark.parametrize('round_', range(3))
def test_sigint_stops_every_node_of_a_running_pipeline(node_graph, round_):
    namespace = f'/shutdown_{os.getpid()}_{round_}'
    for name in NODES:
        overrides = {'duration': 2.0, 'goals': [0.95, 1.05, 0.65]} \
            if name == 'trajectory_node' else {}
        node_graph.start(name, namespace=namespace, overrides=overrides)
    time.sleep(3.0 + 0.4 * round_)   # start-up, then the move under way
    node_graph.check('starting up')
    codes = node_graph.stop(timeout=STOP_WITHIN)   # one SIGINT each, then wait
    for name in NODES:
        process = node_graph[name]
        assert not process.killed, f'{name} still running {STOP_WITHIN} s after SIGINT'
        assert codes[name] == 0, f'{name} exited {codes[name]}:\n{process.output()[-2000:]}'


@pytest.mark.parametrize('name', NODES)
def test_many_sigints_stop_a_node_with_status_0_and_no_error(node_graph, name):
    """Ctrl-C at `ros2 launch` reaches the process group, and launch sends its own SIGINT
    on top (then SIGTERM after its timeout): a node gets several at once. launch itself is
    not installable here, so the node's own handling is tested: three SIGINTs 10 ms apart
    and a SIGTERM, the exit status 0 and nothing logged at ERROR or above."""
    process = node_graph.start(name, namespace=f'/sigints_{os.getpid()}')
    node_graph.wait_for_output(name, 'INFO', timeout=20.0)
    time.sleep(0.5)
    for sig in (signal.SIGINT, signal.SIGINT, signal.SIGINT, signal.SIGTERM):
        os.killpg(process.pgid, sig)
        time.sleep(0.01)
    code = process.wait(timeout=STOP_WITHIN)
    output = process.output()
    assert code == 0, output[-2000:]
    assert not re.search(r'\[(ERROR|FATAL)\]|Traceback', output), output[-2000:]


@pytest.mark.parametrize('name', NODES)
def test_a_stopped_node_leaves_the_graph_at_once(node_graph, ros_context, name):
    """A node destroys its DDS participant before its process leaves (nodes/run.py skips
    the interpreter's finalization): the others see its publishers go within a second, not
    after Fast DDS's 20 s lease, as with a bare os._exit."""
    from rclpy.node import Node

    namespace = f'/leave_{os.getpid()}'
    topic = {'trajectory_node': 'joint_setpoints', 'dynamics_node': 'joint_feedforward',
             'simulator_node': 'joint_states'}[name]
    watcher = Node('watcher', namespace=namespace, context=ros_context)
    try:
        node_graph.start(name, namespace=namespace)
        node_graph.wait(lambda: watcher.count_publishers(topic), 20.0, f'{name} on {topic}')
        assert node_graph.stop([name], timeout=STOP_WITHIN)[name] == 0
        stopped = time.monotonic()
        while watcher.count_publishers(topic) and time.monotonic() - stopped < 10.0:
            time.sleep(0.02)
        gone = time.monotonic() - stopped
        assert watcher.count_publishers(topic) == 0 and gone < 1.0, f'{gone:.2f} s'
    finally:
        watcher.destroy_node()


@pytest.mark.parametrize('name', NODES)
@pytest.mark.parametrize('content, message', [
    (None, r'--params-file \S+missing\.yaml: No such file or directory'),
    ('/**:\n  ros__parameters:\n    platform: {mass: 8.0\n', r'not YAML \(line 4\)'),
    ('/**:\n  ros__parameters:\n    platfrom: {mass: 8.0}\n',
     r'platfrom\.mass: unknown parameter \(did you mean platform\.mass\?\)'),
])
def test_a_bad_parameter_file_stops_the_node_in_one_line(node_graph, tmp_path, name, content,
                                                         message):
    path = tmp_path / 'missing.yaml'
    if content is not None:
        path.write_text(content)
    process = node_graph.start(name, params_file=path)
    code = process.wait(timeout=30)
    lines = [line for line in process.output().splitlines() if line.strip()]
    assert code == 1, lines
    assert len(lines) == 1 and re.search(message, lines[0]), lines
