"""The environment of the benchmarks' node processes (imported by the bench scripts)."""

import os

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ros_env():
    """This environment with the source tree importable and DDS on this machine only, on a
    domain of this run (0-101: the range that is safe on Linux)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [REPO, env.get('PYTHONPATH')]))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy
    return env
