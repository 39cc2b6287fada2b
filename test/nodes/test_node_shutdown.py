"""Ctrl-C stops a node promptly and cleanly, also with the other nodes talking to it.

The three nodes run as processes in a namespace of their own, exchange setpoints, forces
and states, and get SIGINT all at once (as the demo and `ros2 launch` stop them). A node
whose teardown hangs (seen with rclpy's EventsExecutor when a node still on it is
destroyed) is caught here, three rounds at a time, rather than in a user's robot stack.
"""

import os
import time

import pytest

NODES = ('trajectory_node', 'dynamics_node', 'simulator_node')
STOP_WITHIN = 5.0  # s


@pytest.mark.parametrize('round_', range(3))
def test_sigint_stops_every_node_of_a_running_pipeline(node_graph, round_):
    namespace = f'/shutdown_{os.getpid()}_{round_}'
    for name in NODES:
        node_graph.start(name, namespace=namespace, overrides={'duration': 2.0})
    time.sleep(3.0 + 0.4 * round_)   # start-up, then the move under way
    node_graph.check('starting up')
    codes = node_graph.stop(timeout=STOP_WITHIN)   # one SIGINT each, then wait
    for name in NODES:
        process = node_graph[name]
        assert not process.killed, f'{name} still running {STOP_WITHIN} s after SIGINT'
        assert codes[name] == 0, f'{name} exited {codes[name]}:\n{process.output()[-2000:]}'
