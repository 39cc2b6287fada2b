"""`force_profile` / `ros2 run isoglide_ros force_profile`: offline force profile of a move.

A parameter file and a move in (start, goal, generator, duration or limits); a CSV and a PNG
of q, qd, qdd and the driving forces F_Aa, F_Ab, F_Ac (the full model: rigid body and
friction), the peak forces and the drives' limits, out. No ROS graph is needed. Every move
is checked first as the trajectory node checks it (feedforward.check_move): a move that
leaves the workspace (out of reach or inside the singularity margin) or breaks a drive's
force_limit or velocity_limit is refused with its first failing point. With a transmission
(doc/drives.md) the motor torques come too (CSV columns T_a, T_b, T_c, a third row of
panels with the peak and rated torque, their peaks and RMS in the table), and a move beyond
the motor's peak torque is refused the same way.

Examples:
  force_profile                                   # the paper's move, P1 -> P2 in 10 s
  force_profile --goal 0.8 0.9 0.7 --duration 2
  force_profile --generator ruckig --goal 0.8 0.9 0.7 --max-velocity 0.2 \\
      --max-acceleration 1 --max-jerk 10 --params-file config/isoglide_t3.yaml
  force_profile --generator time_optimal --dt 0.001   # the fastest move within the drives
"""

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import DriveLimitError, IsoglideError, WorkspaceError
from isoglide_ros.planning.feedforward import check_move, model_forces
from isoglide_ros.model.paper import DURATION, P1, P2
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.transmission import motor_torques
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import plan_quintic, plan_ruckig

COLUMNS = (['t'] + [f'q_{j}' for j in AXES] + [f'qd_{j}' for j in AXES]
           + [f'qdd_{j}' for j in AXES] + [f'F_A{j}' for j in AXES])
UNITS = ['s'] + ['m'] * 3 + ['m/s'] * 3 + ['m/s^2'] * 3 + ['N'] * 3


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='force_profile',
        description='Offline force profile of a move: CSV, PNG and the peak forces.',
        epilog='Limits take one value for every axis or three (a, b, c).',
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params-file', help='ROS 2 params file (default: the default robot)')
    parser.add_argument('--node', default='force_profile',
                        help='node section of the params file to overlay on /** '
                             '(default: force_profile)')
    parser.add_argument('--start', type=float, nargs=3, default=list(P1), metavar='Q',
                        help='start q at rest [m] (default: the paper\'s P1 = %(default)s)')
    parser.add_argument('--goal', type=float, nargs=3, default=list(P2), metavar='Q',
                        help='goal q [m] (default: the paper\'s P2 = %(default)s)')
    parser.add_argument('--generator', choices=('quintic', 'ruckig', 'time_optimal'),
                        default='quintic',
                        help='quintic (rest to rest, the paper\'s), ruckig (time-optimal, '
                             'jerk-limited) or time_optimal (the shortest timing of the '
                             'straight path within the drives\' force and velocity limits, '
                             'and the kinematic ones if given); default quintic')
    parser.add_argument('--duration', type=float,
                        help='quintic duration [s] (default: the shortest within the limits '
                             f'if given, else {DURATION:g} s)')
    parser.add_argument('--max-velocity', type=float, nargs='+', metavar='V', help='[m/s]')
    parser.add_argument('--max-acceleration', type=float, nargs='+', metavar='A',
                        help='[m/s^2]')
    parser.add_argument('--max-jerk', type=float, nargs='+', metavar='J',
                        help='[m/s^3] (ruckig only)')
    parser.add_argument('--dt', type=float, default=0.01,
                        help='sample step of the CSV and plot [s] (default 0.01)')
    parser.add_argument('--output', default='out', help='folder of the files (default: out)')
    parser.add_argument('--name', default='force_profile',
                        help='file name stem: <name>.csv, <name>.png (default: force_profile)')
    args = parser.parse_args(argv)
    for option in ('max_velocity', 'max_acceleration', 'max_jerk'):
        value = getattr(args, option)
        if value is not None and len(value) not in (1, 3):
            parser.error(f'--{option.replace("_", "-")}: give 1 or 3 values, got {len(value)}')
        if value is not None:
            setattr(args, option, value[0] if len(value) == 1 else value)
    if not args.dt > 0:
        parser.error(f'--dt must be > 0, got {args.dt}')
    if args.generator == 'ruckig':
        if None in (args.max_velocity, args.max_acceleration, args.max_jerk):
            parser.error('ruckig needs --max-velocity, --max-acceleration and --max-jerk')
    elif args.max_jerk is not None:
        parser.error('--max-jerk is for --generator ruckig')
    if args.generator != 'quintic' and args.duration is not None:
        parser.error(f'{args.generator} finds its own duration: give limits, not --duration')
    return args


def plan(args: argparse.Namespace, params: RobotParams) -> Any:
    """The trajectory the arguments describe (from rest at --start)."""
    zero = np.zeros(3)
    if args.generator == 'ruckig':
        return plan_ruckig(args.start, zero, zero, args.goal, args.max_velocity,
                           args.max_acceleration, args.max_jerk)
    if args.generator == 'time_optimal':
        return plan_time_optimal(params, args.start, zero, zero, args.goal,
                                 args.max_velocity, args.max_acceleration)
    limited = args.max_velocity is not None or args.max_acceleration is not None
    duration = args.duration if args.duration is not None or limited else DURATION
    return plan_quintic(args.start, zero, zero, args.goal, duration,
                        args.max_velocity, args.max_acceleration)


def profile(params: RobotParams, trajectory: Any, dt: float) -> tuple[np.ndarray, ...]:
    """(t, q, qd, qdd, forces) sampled every dt [s], ends included, forces of the full
    model; the move is checked first (workspace and drive limits, check_move) and the
    samples against the drive limits too."""
    check_move(params, trajectory)
    count = max(2, int(np.ceil(trajectory.duration / dt - 1e-9)) + 1)
    t = np.linspace(0.0, trajectory.duration, count)
    q, qd, qdd = trajectory.at(t)
    return t, q, qd, qdd, model_forces(params, 'full', q, qd, qdd)


def write_csv(path: str, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
              forces: np.ndarray, torques: np.ndarray | None = None) -> None:
    """The profile as CSV: t, q, qd, qdd and F_A per axis (and the motor torques T if
    given), a header with the units."""
    columns, units, values = COLUMNS, UNITS, [t, q, qd, qdd, forces]
    if torques is not None:
        columns = columns + [f'T_{j}' for j in AXES]
        units = units + ['N*m'] * 3
        values.append(torques)
    header = ','.join(f'{c} [{u}]' for c, u in zip(columns, units))
    np.savetxt(path, np.column_stack(values), delimiter=',', header=header, comments='',
               fmt='%.9g')


def print_torques(params: RobotParams, t: np.ndarray, torques: np.ndarray) -> None:
    """The motor torques' table: peak |T| and when, against the peak torque, and the RMS
    over the move against the rated (continuous) torque."""
    drives = params.transmissions
    assert drives is not None
    print(f'\n{"torque":<6} {"peak |T| [N*m]":>14} {"at t [s]":>9} {"peak [N*m]":>10} '
          f'{"peak/peak":>9}   {"rms T [N*m]":>11} {"rated":>6} {"rms/rated":>9}')
    for k, joint in enumerate(AXES):
        i = int(np.argmax(np.abs(torques[:, k])))
        rms = float(np.sqrt(np.mean(torques[:, k] ** 2)))
        d = drives[k]
        print(f'T_{joint:<4} {abs(torques[i, k]):14.4f} {t[i]:9.3f} {d.peak:10g} '
              f'{abs(torques[i, k]) / d.peak:9.4f}   {rms:11.4f} {d.rated:6g} '
              f'{rms / d.rated:9.4f}')


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        params = (RobotParams.from_yaml(args.params_file, args.node) if args.params_file
                  else RobotParams())
        trajectory = plan(args, params)
        t, q, qd, qdd, forces = profile(params, trajectory, args.dt)
    except WorkspaceError as error:
        print(f'force_profile: move refused, it leaves the workspace: {error}', file=sys.stderr)
        return 1
    except DriveLimitError as error:
        print(f'force_profile: move refused, it needs more than the drives: {error}',
              file=sys.stderr)
        return 1
    except IsoglideError as error:
        print(f'force_profile: {error}', file=sys.stderr)
        return 1
    robot = args.params_file or 'the default robot'
    title = (f'{args.generator} {np.round(args.start, 4).tolist()} -> '
             f'{np.round(args.goal, 4).tolist()} m in {trajectory.duration:.3f} s, {robot}')
    print(f'force_profile: {title}\n')
    print(f'{"force":<6} {"min [N]":>10} {"max [N]":>10} {"peak |F| [N]":>13} {"at t [s]":>9} '
          f'{"limit [N]":>10} {"peak/limit":>10}   {"peak |qd| [m/s]":>15} {"limit":>6}')
    for k, joint in enumerate(AXES):
        peak = int(np.argmax(np.abs(forces[:, k])))
        limit, speed = params.force_limits[k], float(np.max(np.abs(qd[:, k])))
        print(f'F_A{joint:<3} {forces[:, k].min():10.3f} {forces[:, k].max():10.3f} '
              f'{abs(forces[peak, k]):13.3f} {t[peak]:9.3f} {limit:10g} '
              f'{abs(forces[peak, k]) / limit:10.4f}   {speed:15.4f} '
              f'{params.velocity_limits[k]:6g}')
    drives = params.transmissions
    torques = None if drives is None else motor_torques(params, qd, qdd, forces)
    if torques is not None:
        print_torques(params, t, torques)
    os.makedirs(args.output, exist_ok=True)
    csv_path = os.path.join(args.output, args.name + '.csv')
    png_path = os.path.join(args.output, args.name + '.png')
    write_csv(csv_path, t, q, qd, qdd, forces, torques)
    from isoglide_ros.cli.plots import plot_profiles   # matplotlib: not for --help
    plot_profiles(png_path, t, q, qd, qdd, forces, f'Isoglide T3: {title}',
                  force_limits=params.force_limits, velocity_limits=params.velocity_limits,
                  torques=torques, torque_ratings=None if drives is None else (
                      [d.peak for d in drives], [d.rated for d in drives]))
    print(f'\ncsv:  {csv_path} ({len(t)} samples every {t[1] - t[0]:.4g} s)\nplot: {png_path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
