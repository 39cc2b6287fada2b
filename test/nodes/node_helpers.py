"""Helpers for tests that start real ROS 2 nodes (imported as `node_helpers`); node
processes run on isoglide_ros.tools.process_graph (the `node_graph` fixture of conftest.py).

DDS traffic stays on this machine and on a domain of this test run, so parallel runs
(and other developers' nodes) do not hear each other. With pytest-xdist, each worker of a
run gets a domain of its own (20-59); the packaging tests use 60-99 (test/package).
"""

import os
import time

from isoglide_ros.tools.process_graph import use_local_domain



def run_domain():
    """A domain of this run and xdist worker: the workers of one run (children of one
    pytest process) differ by their number."""
    worker = os.environ.get('PYTEST_XDIST_WORKER')   # 'gw0', 'gw1', ...
    if worker is None:
        return 20 + os.getpid() % 40
    return 20 + (os.getppid() * 8 + int(worker[2:])) % 40


use_local_domain(os.environ.get('ROS_DOMAIN_ID') or run_domain())

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(REPO, 'config', 'isoglide_t3.yaml')


def spin_until(executor, predicate, timeout=10.0):
    """Spin until predicate() is true; return whether it became true in time."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.01)
    return predicate()
