"""Ctrl-C stops a node promptly and cleanly, also with the other nodes talking to it.

The three nodes run as processes in a namespace of their own, exchange setpoints, forces
and states, and get SIGINT all at once (as the demo and `ros2 launch` stop them). A node
whose teardown hangs (seen with rclpy's EventsExecutor when a node still on it is
destroyed) is caught here, three rounds at a time, rather than in a user's robot stack.
"""

import os
import signal
import subprocess
import time

import pytest

from node_helpers import NodeProcess, module_node

NODES = ('trajectory_node', 'dynamics_node', 'simulator_node')
STOP_WITHIN = 5.0  # s


@pytest.mark.parametrize('round_', range(3))
def test_sigint_stops_every_node_of_a_running_pipeline(round_):
    namespace = f'/shutdown_{os.getpid()}_{round_}'
    processes = [NodeProcess(module_node(f'isoglide_ros.nodes.{name}', '-r',
                                         f'__ns:={namespace}', '-p', 'duration:=2.0'))
                 for name in NODES]
    for process in processes:
        process.__enter__()
    try:
        time.sleep(3.0 + 0.4 * round_)   # start-up, then the move under way
        for process in processes:
            assert process.process.poll() is None, process.stop()[1]
        started = time.monotonic()
        for process in processes:
            os.killpg(process.process.pid, signal.SIGINT)
        for name, process in zip(NODES, processes):   # one SIGINT each, then wait
            left = max(0.1, started + STOP_WITHIN - time.monotonic())
            try:
                code, output = process.wait(timeout=left)
            except subprocess.TimeoutExpired:
                pytest.fail(f'{name} still running {STOP_WITHIN} s after SIGINT')
            assert code == 0, f'{name} exited {code}:\n{output[-2000:]}'
    finally:
        for process in processes:
            process.__exit__()
