"""The demo's push act: a move on the simulated robot, a push the drives cannot hold (1000 N
up on axis c: its 600 N drive, which holds 250 N of gravity, cannot pull back 750 N), the
trajectory node aborting on its path tolerance and braking to rest within the drives'
ratings; the push ends once the abort is seen (a collision that ends)."""

from pathlib import Path
from typing import Any

import numpy as np

from isoglide_ros.cli.demo import ActResult, Demo, run_move, status_value
from isoglide_ros.cli.demo_report import MoveRun
from isoglide_ros.constants import AXES, NS_PER_S
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams
from isoglide_ros.settings import SimulatorNodeSettings, TrajectoryNodeSettings

GOAL = tuple(0.5 * (a + b) for a, b in zip(P1, P2))   # m: half the paper's path
DURATION = 2.0     # s
PUSH_AT = 0.6      # s into the move
PUSH = (0.0, 0.0, 1000.0)   # N on the sliders: axis c pushed beyond its drive's 600 N
DELAY = SimulatorNodeSettings().delay   # s: the simulator's own


def act_push(demo: Demo) -> ActResult:
    """Play the move, push, and report the abort and the stop (table and plot)."""
    from sensor_msgs.msg import JointState

    defaults = TrajectoryNodeSettings()
    pushed: list[Any] = []

    def push(recorder: Any, start: int, status: list) -> None:
        if not pushed:
            pushed.append(recorder.publisher('external_force', JointState))
        now = recorder.node.get_clock().now().nanoseconds
        names = list(demo.joint_names)
        if len(pushed) == 1 and now - start >= PUSH_AT * NS_PER_S:
            pushed[0].publish(JointState(name=names, effort=list(PUSH)))
            pushed.append(now)
        elif len(pushed) == 2 and status and status[-1].message == 'aborted':
            pushed[0].publish(JointState(name=names, effort=[0.0, 0.0, 0.0]))
            pushed.append(now)

    # the node's own delay, not the demo's 0.25 s: the states come back as fast as a drive's
    overrides = {'trajectory_node': {'duration': DURATION, 'publish_feedforward': True,
                                     'path_tolerance': defaults.path_tolerance},
                 'simulator_node': {'delay': DELAY}}
    recording, start, end = run_move(demo, 'push', 'push', np.array(GOAL), overrides,
                                     nodes=('simulator_node', 'trajectory_node'),
                                     during=push, attempts=1)
    run = MoveRun(recording, start, end, demo.args.settle)
    aborted = [s for s in recording.statuses if s.message == 'aborted']
    abort = aborted[-1] if aborted else None
    # on the setpoints' timeline: the simulated robot runs DELAY behind the clock
    pushed_at = ((pushed[1] - start) / NS_PER_S - DELAY if len(pushed) > 1
                 else float('nan'))
    params = RobotParams.from_yaml(demo.params_file)
    path = Path(demo.output) / 'demo_push.png'
    nan = float('nan')
    seen_at = float(status_value(abort, 'failing_time')) if abort else nan   # its stamp
    stop_at = (int(status_value(abort, 'start_time')) - start) / NS_PER_S if abort else nan
    stop_for = float(status_value(abort, 'duration')) if abort else nan
    plot_push(str(path), run, params, pushed_at, stop_at)

    def report() -> None:
        print(f'\na push the drives cannot hold: {PUSH[2]:g} N up on axis c during a move, '
              f'drives of {params.force_limits[2]:g} N')
        if abort is None:
            print('  the move was NOT aborted')
            return
        print(f'  pushed at t = {pushed_at:.3f} s; aborted at t = {stop_at:.3f} s on axis '
              f'{status_value(abort, "failing_axis")}: '
              f'{float(status_value(abort, "failing_value").split()[0]) * 1e3:.1f} mm '
              f'following error in the joint_states of t = {seen_at:.3f} s (path_tolerance '
              f'{defaults.path_tolerance * 1e3:g} mm)')
        print(f'  braked to rest within the ratings in {stop_for * 1e3:.0f} ms, then held; '
              f'the largest force commanded: {np.abs(run.force_ff).max():.1f} N of '
              f'{min(params.force_limits):g} N (t: the setpoints\' planned time from the '
              'move\'s start)')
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
