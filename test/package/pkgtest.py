"""Helpers of the packaging tests: the executables, a clean env, their checks (processes on
isoglide_ros.tools.process_graph)."""

from pathlib import Path

from isoglide_ros.tools import executables
from isoglide_ros.tools.process_graph import GraphTimeout, NodeGraph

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
CHECK = {'demo': 'help', 'force_profile': 'help', 'trajectory_node': 'spin',
         'dynamics_node': 'spin', 'simulator_node': 'spin', 'record': 'help',
         'identify': 'help', 'excitation': 'help', 'describe': 'help',
         'robot_state_node': 'spin'}
EXECUTABLES = {name: (module, CHECK.get(name))
               for name, module in executables.ENTRY_POINTS.items()}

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
    """This process's environment without ROS/colcon workspace variables, plus ``extra``
    (isoglide_ros.tools.executables.clean_env: the venv's own bootstrap stays)."""
    return Env(executables.clean_env(**extra))


def run(graph, name, cmd, timeout=120):
    """Run ``cmd`` to its end as a process of ``graph``; returns (returncode, output), with
    None for a process stopped after ``timeout``."""
    process = graph.start_command(name, cmd)
    try:
        return process.wait(timeout), process.output()
    except GraphTimeout:
        graph.stop([name])
        return None, process.output() + f'\n[timed out after {timeout} s]'


def check_runs(name, exe, python, env, cwd, params_file):
    """Run the check EXECUTABLES lists for ``name``; ``exe`` is the installed executable."""
    module, check = EXECUTABLES[name]
    assert check in CHECKS, f'{name}: unknown check {check!r}, expected one of {CHECKS}'
    with NodeGraph(env=env, cwd=cwd, domain_id=env.get('ROS_DOMAIN_ID'),
                   stop_timeout=STOP_TIMEOUT) as graph:
        if check == 'help':
            rc, out = run(graph, name, [exe, '--help'], timeout=60)
            assert rc == 0, f'{exe} --help exited {rc}, expected 0:\n{out}'
        elif check == 'import':
            code = (f'import {module} as m, sys; assert callable(m.main), "no main()"; '
                    f'print(m.__file__)')
            rc, out = run(graph, name, [python, '-c', code], timeout=60)
            assert rc == 0, f'import {module} failed:\n{out}'
        else:
            process = graph.start_command(name, [exe, '--ros-args', '--params-file',
                                                 params_file])
            try:
                process.wait(SPIN_SECONDS)
            except GraphTimeout:
                pass
            early = process.returncode
            code = graph.stop()[name]
            out = process.output() + (f'\n[killed: no exit within {STOP_TIMEOUT:.0f} s of '
                                      'SIGINT]' if process.killed else '')
            assert early is None, f'{exe} exited {early} within {SPIN_SECONDS} s:\n{out}'
            assert code == 0, f'{exe} exited {code} on SIGINT:\n{out}'
