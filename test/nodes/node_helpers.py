"""Helpers for tests that start real ROS 2 nodes (imported as `node_helpers`); node
processes run on isoglide_ros.tools.process_graph (the `node_graph` fixture of conftest.py).

DDS traffic stays on this machine and on a domain of this test run, so parallel runs
(and other developers' nodes) do not hear each other.
"""

import os
import time

from isoglide_ros.tools.process_graph import use_local_domain

use_local_domain(os.environ.get('ROS_DOMAIN_ID') or 20 + os.getpid() % 80)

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
