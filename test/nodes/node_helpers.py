"""Helpers for tests that start real ROS 2 nodes (imported as `node_helpers`).

DDS traffic stays on this machine and on a domain of this test run, so parallel runs
(and other developers' nodes) do not hear each other.
"""

import os
import signal
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(20 + os.getpid() % 80))
os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy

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


class NodeProcess:
    """A node started as its own process (new session), stopped with SIGINT to its group.

    Its output goes to a temporary file, not a pipe: a chatty node never blocks on a full
    pipe while nobody reads it.
    """

    def __init__(self, argv, env=None):
        self.argv = argv
        self.env = dict(os.environ, **(env or {}))
        self.env['PYTHONPATH'] = os.pathsep.join(filter(None, [REPO, self.env.get('PYTHONPATH')]))
        self.process = None
        self._log = None

    def __enter__(self):
        self._log = tempfile.TemporaryFile(mode='w+')
        self.process = subprocess.Popen(
            self.argv, env=self.env, start_new_session=True,
            stdout=self._log, stderr=subprocess.STDOUT, text=True)
        return self

    def output(self):
        """What the node has printed so far."""
        self._log.seek(0)
        return self._log.read()

    def wait(self, timeout):
        """Wait for the process to end by itself; return (returncode, output) or raise
        subprocess.TimeoutExpired."""
        self.process.wait(timeout=timeout)
        return self.process.returncode, self.output()

    def stop(self, timeout=10.0):
        """SIGINT the process group (once); return (returncode, output)."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
        try:
            self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        return self.process.returncode, self.output()

    def __exit__(self, *exc):
        self.stop()
        self._log.close()


def module_node(module, *args):
    """argv that runs a node module of the source tree with the default parameter file."""
    return [sys.executable, '-m', module, '--ros-args', '--params-file', CONFIG, *args]
