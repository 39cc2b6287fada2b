"""Helpers of the packaging tests: the executables, a clean env, a process runner."""

import os
import signal
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGE = 'isoglide_ros'

# The one list of the package's executables (setup.py console_scripts), each with its
# module and the check that proves it starts once installed:
#   'help'   `<exe> --help` exits 0.
#   'spin'   `<exe> --ros-args --params-file <installed config>` keeps running for a few
#            seconds and exits 0 on SIGINT (for nodes).
#   'import' its module imports from the install space and has a callable main().
#   None     the module is not written yet: only the installed wrapper is checked.
# Give an executable a check as soon as its module exists (test_run_check_listed fails
# until you do); a check on a module that does not exist fails.
EXECUTABLES = {
    'demo': ('isoglide_ros.cli.demo', 'help'),
    'force_profile': ('isoglide_ros.cli.force_profile', 'help'),
    'trajectory_node': ('isoglide_ros.nodes.trajectory_node', 'spin'),
    'dynamics_node': ('isoglide_ros.nodes.dynamics_node', 'spin'),
    'simulator_node': ('isoglide_ros.nodes.simulator_node', 'spin'),
    'record': ('isoglide_ros.nodes.record', 'help'),
    'identify': ('isoglide_ros.cli.identify', 'help'),
    'excitation': ('isoglide_ros.cli.excitation', 'help'),
}

CHECKS = ('help', 'spin', 'import')
SPIN_SECONDS = 3.0
STOP_TIMEOUT = 20.0


def module_in_source(module):
    """Whether ``module`` exists as a file in the source tree (without importing it)."""
    rel = Path(*module.split('.'))
    return (REPO / rel.with_suffix('.py')).is_file() or (REPO / rel / '__init__.py').is_file()


class Env(dict):
    """An environment whose repr (as in pytest tracebacks) shows only the variables we set."""

    SHOWN = ('AMENT_PREFIX_PATH', 'PYTHONPATH', 'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')

    def __repr__(self):
        shown = {k: self[k] for k in self.SHOWN if k in self}
        return f'Env({shown!r} + {len(self) - len(shown)} inherited)'


def clean_env(**extra):
    """This process's environment without ROS/colcon workspace variables, plus ``extra``.

    The interpreter's own bootstrap (LD_LIBRARY_PATH set by ros_wheels_bootstrapper when
    the venv's python started) is kept: installed executables run on the same venv.
    """
    env = Env((k, v) for k, v in os.environ.items()
              if not k.startswith(('COLCON_', 'AMENT_', 'ROS_', 'RMW_'))
              and k not in ('PYTHONPATH', 'CMAKE_PREFIX_PATH', 'PYTEST_ADDOPTS'))
    env.update(extra)
    return env


def stop(proc, timeout=STOP_TIMEOUT):
    """SIGINT the process group of ``proc``, SIGKILL it if it does not stop; return output."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        out += '\n[killed: no exit within %.0f s of SIGINT]' % timeout
    return out


def start(cmd, env, cwd):
    """Start ``cmd`` in a new session (own process group), output merged into one pipe."""
    return subprocess.Popen([str(c) for c in cmd], env=env, cwd=cwd, text=True,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)


def run(cmd, env, cwd, timeout=120):
    """Run ``cmd`` to completion like :func:`start`; returns (returncode, output)."""
    proc = start(cmd, env, cwd)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        out = stop(proc) + '\n[timed out after %s s]' % timeout
        return None, out
    return proc.returncode, out


def check_runs(name, exe, python, env, cwd, params_file):
    """Run the check EXECUTABLES lists for ``name``; ``exe`` is the installed executable."""
    module, check = EXECUTABLES[name]
    assert check in CHECKS, f'{name}: unknown check {check!r}, expected one of {CHECKS}'
    if check == 'help':
        rc, out = run([exe, '--help'], env, cwd, timeout=60)
        assert rc == 0, f'{exe} --help exited {rc}, expected 0:\n{out}'
    elif check == 'import':
        code = (f'import {module} as m, sys; assert callable(m.main), "no main()"; '
                f'print(m.__file__)')
        rc, out = run([python, '-c', code], env, cwd, timeout=60)
        assert rc == 0, f'import {module} failed:\n{out}'
    else:
        proc = start([exe, '--ros-args', '--params-file', params_file], env, cwd)
        try:
            proc.wait(timeout=SPIN_SECONDS)
        except subprocess.TimeoutExpired:
            pass
        early = proc.poll()
        out = stop(proc)
        assert early is None, f'{exe} exited {early} within {SPIN_SECONDS} s:\n{out}'
        assert proc.returncode == 0, f'{exe} exited {proc.returncode} on SIGINT:\n{out}'

