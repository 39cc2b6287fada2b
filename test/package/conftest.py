"""Pytest hooks and fixtures of the packaging tests (helpers live in pkgtest.py)."""

import zlib

import pytest

from pkgtest import EXECUTABLES


def pytest_generate_tests(metafunc):
    """Parametrize ``executable`` over all executables, ``runnable`` over those with a check."""
    if 'executable' in metafunc.fixturenames:
        metafunc.parametrize('executable', sorted(EXECUTABLES))
    if 'runnable' in metafunc.fixturenames:
        names = sorted(n for n, (_, check) in EXECUTABLES.items() if check)
        metafunc.parametrize('runnable', names)


@pytest.fixture
def ros_env(request):
    """Env vars that keep DDS traffic on this machine, in a domain of this test's own (60-99:
    apart from the node tests' 20-59, which may run beside them under pytest-xdist)."""
    domain = 60 + zlib.crc32(request.node.nodeid.encode()) % 40
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(domain)}
