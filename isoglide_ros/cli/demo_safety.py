"""The demo's push act: a move on the simulated robot, a push the drives cannot hold (2000 N
on axis c against 600 N drives, the simulator's external_force), the trajectory node
aborting on its path tolerance and braking to rest within the drives' ratings."""

from pathlib import Path
from typing import Any

import numpy as np

from isoglide_ros.cli.demo import (
    ActResult, Demo, run_move, status_value)
from isoglide_ros.cli.demo_report import MoveRun
from isoglide_ros.constants import AXES, NS_PER_S
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams
from isoglide_ros.settings import TrajectoryNodeSettings

GOAL = tuple(0.5 * (a + b) for a, b in zip(P1, P2))   # m: half the paper's path
DURATION = 2.0     # s
PUSH_AT = 0.6      # s into the move
PUSH = (0.0, 0.0, 2000.0)   # N on the sliders: axis c pushed beyond its drive's 600 N


def act_push(demo: Demo) -> ActResult:
    """Play the move, push, and report the abort and the stop (table and plot)."""
    from sensor_msgs.msg import JointState

    defaults = TrajectoryNodeSettings()
    pushed: list[Any] = []

    def push(recorder: Any, start: int) -> None:
        if not pushed:
            pushed.append(recorder.publisher('external_force', JointState))
        now = recorder.node.get_clock().now().nanoseconds
        if len(pushed) == 1 and now - start >= PUSH_AT * NS_PER_S:
            pushed[0].publish(JointState(name=list(demo.joint_names), effort=list(PUSH)))
            pushed.append(now)

    overrides = {'trajectory_node': {'duration': DURATION, 'publish_feedforward': True,
                                     'path_tolerance': defaults.path_tolerance}}
    recording, start, end = run_move(demo, 'push', 'push', np.array(GOAL), overrides,
                                     nodes=('simulator_node', 'trajectory_node'),
                                     during=push, attempts=1)
    run = MoveRun(recording, start, end, demo.args.settle)
    aborted = [s for s in recording.statuses if s.message == 'aborted']
    abort = aborted[-1] if aborted else None
    pushed_at = (pushed[1] - start) / NS_PER_S if len(pushed) > 1 else float('nan')
    params = RobotParams.from_yaml(demo.params_file)
    path = Path(demo.output) / 'demo_push.png'
    abort_at = float(status_value(abort, 'failing_time')) if abort else float('nan')
    plot_push(str(path), run, params, pushed_at, abort_at)

    def report() -> None:
        print('\na push the drives cannot hold: 2000 N on axis c during a move, drives of '
              f'{params.force_limits[2]:g} N')
        if abort is None:
            print('  the move was NOT aborted')
            return
        rest = np.flatnonzero(~np.any(run.qd_sp, axis=1) & (run.t_sp > abort_at))
        stop = run.t_sp[rest[0]] - abort_at if len(rest) else float('nan')
        print(f'  pushed at t = {pushed_at:.3f} s; aborted at t = {abort_at:.3f} s on axis '
              f'{status_value(abort, "failing_axis")}: '
              f'{float(status_value(abort, "failing_value").split()[0]) * 1e3:.1f} mm '
              f'following error (path_tolerance {defaults.path_tolerance * 1e3:g} mm)')
        print(f'  braked to rest within the ratings in {stop * 1e3:.0f} ms, then held; the '
              f'largest force commanded: {np.abs(run.force_ff).max():.1f} N of '
              f'{min(params.force_limits):g} N')
    return ActResult(report, [(path, 'the push: following error, forces, the abort')])


def plot_push(path: str, run: MoveRun, params: RobotParams, pushed_at: float,
              abort_at: float) -> None:
    """Following error and the commanded forces per axis, with the push and the abort."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (error, force) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True,
                                       constrained_layout=True)
    for k, axis in enumerate(AXES):
        error.plot(run.t_js, run.error[:, k] * 1e3, label=f'q_{axis}')
        force.plot(run.t_ff, run.force_ff[:, k], label=f'F_A{axis}')
    for ax in (error, force):
        ax.axvline(pushed_at, color='k', ls=':', label='push')
        ax.axvline(abort_at, color='C3', ls='--', label='abort')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper left', ncol=5)
    error.set(ylabel='q - setpoint [mm]', title='a push the drives cannot hold: abort, '
              'stop within the ratings, hold')
    for limit in params.force_limits[2:]:
        force.axhline(limit, color='C3', lw=0.8)
        force.axhline(-limit, color='C3', lw=0.8)
    force.set(xlabel='t [s] from the move\'s start', ylabel='joint_feedforward [N]')
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ['act_push']
