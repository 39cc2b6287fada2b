"""Pytest hooks and fixtures of the packaging tests (helpers live in pkgtest.py)."""

import pytest

from isoglide_ros.tools.process_graph import claim_domain
from pkgtest import EXECUTABLES


def pytest_generate_tests(metafunc):
    """Parametrize ``executable`` over all executables, ``runnable`` over those with a check."""
    if 'executable' in metafunc.fixturenames:
        metafunc.parametrize('executable', sorted(EXECUTABLES))
    if 'runnable' in metafunc.fixturenames:
        names = sorted(n for n, (_, check) in EXECUTABLES.items() if check)
        metafunc.parametrize('runnable', names)


@pytest.fixture
def ros_env():
    """Env vars that keep DDS traffic on this machine, in a domain this test process holds
    alone among the processes here (60-99: apart from the node tests' 20-59, which may run
    beside them under pytest-xdist; parallel test runs claim different ones)."""
    domain = claim_domain(60, 99)
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(domain)}
