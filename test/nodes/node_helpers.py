"""Helpers for tests that start real ROS 2 nodes (imported as `node_helpers`); node
processes run on isoglide_ros.tools.process_graph (the `node_graph` fixture of conftest.py).

DDS traffic stays on this machine and on a domain of this test process, so parallel runs
(and other developers' nodes) do not hear each other: each test process (each pytest-xdist
worker) claims a domain in 20-59 that no other process here holds (claim_domain, a file
lock); the packaging tests take theirs in 60-99 (test/package).
"""

import os
import time

from isoglide_ros.tools.process_graph import claim_domain, use_local_domain


# Always a claimed domain, even with ROS_DOMAIN_ID set: xdist workers must not share one.
use_local_domain(claim_domain(20, 59))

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
