"""`excitation` / ``ros2 run isoglide_ros excitation``: write an excitation trajectory.

    excitation --params-file nominal.yaml --output excitation.yaml [--start Q Q Q]
               [--period 15] [--periods 4] [--harmonics 5] [--max-velocity V]
               [--max-acceleration A] [--max-excursion E] [--clearance C] [--spacing 0.1]

A finite Fourier series per axis from rest at --start back to rest there, its coefficients
optimized for the condition number of the base regressor
(isoglide_ros.identification.excitation), within the workspace (singularity margin plus
--clearance), the drives' force and velocity limits and the kinematic limits given. Written
as a trajectory_msgs/JointTrajectory YAML (positions, velocities, accelerations every
--spacing s), as ``ros2 topic pub`` takes it:

    ros2 topic pub --once /joint_trajectory trajectory_msgs/msg/JointTrajectory \\
        "$(cat excitation.yaml)"

Record the run (``record``) while the robot plays it, then ``identify``. Exit status: 0
done, 1 no excitation within the limits or a bad parameter file, 2 usage.
"""

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
import yaml

from isoglide_ros.identification import excitation as ex
from isoglide_ros.constants import AXES
from isoglide_ros.errors import IsoglideError
from isoglide_ros.identification.fit import WARN_CONDITION
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

ARGUMENT_LIMIT = 131072   # bytes: the longest single argument Linux passes (MAX_ARG_STRLEN)
MIN_POINTS_PER_CYCLE = 10  # of the top harmonic: the quintic spline through them follows it


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='excitation', description='Write an excitation trajectory (Fourier series per '
        'axis, optimized for identification) as a JointTrajectory YAML.',
        epilog='Limits take one value for every axis or three (a, b, c).')
    parser.add_argument('--params-file', metavar='NOMINAL_YAML',
                        help='nominal parameter file (default: the default robot)')
    parser.add_argument('--node', help='node section of the parameter file to overlay on /**')
    parser.add_argument('--output', required=True, help='JointTrajectory YAML to write')
    parser.add_argument('--start', type=float, nargs=3, default=list(P1), metavar='Q',
                        help='start and end position at rest [m] (default %(default)s)')
    parser.add_argument('--period', type=float, default=ex.PERIOD,
                        help=f'base period [s] (default {ex.PERIOD:g})')
    parser.add_argument('--periods', type=int, default=ex.PERIODS,
                        help=f'number of periods (default {ex.PERIODS})')
    parser.add_argument('--harmonics', type=int, default=ex.HARMONICS,
                        help=f'harmonics per axis (default {ex.HARMONICS})')
    for name, default, unit in (('max-velocity', ex.MAX_VELOCITY, 'm/s'),
                                ('max-acceleration', ex.MAX_ACCELERATION, 'm/s^2'),
                                ('max-excursion', ex.MAX_EXCURSION, 'm')):
        parser.add_argument(f'--{name}', type=float, nargs='+', default=[default],
                            metavar='X', help=f'[{unit}] (default {default:g})')
    parser.add_argument('--clearance', type=float, default=ex.CLEARANCE,
                        help=f'added to the singularity margin on |sin phi2| (default '
                             f'{ex.CLEARANCE:g})')
    parser.add_argument('--iterations', type=int, default=ex.ITERATIONS,
                        help=f'optimizer iterations at most (default {ex.ITERATIONS})')
    parser.add_argument('--seed', type=int, default=0, help='seed of the random start')
    parser.add_argument('--spacing', type=float, default=ex.SPACING,
                        help=f'time between trajectory points [s] (default {ex.SPACING:g})')
    parser.add_argument('--coefficients', help='also write the Fourier coefficients (YAML)')
    args = parser.parse_args(argv)
    for option in ('max_velocity', 'max_acceleration', 'max_excursion'):
        value = getattr(args, option)
        if len(value) not in (1, 3):
            parser.error(f'--{option.replace("_", "-")}: give 1 or 3 values, got {len(value)}')
        setattr(args, option, value[0] if len(value) == 1 else value)
    if not args.spacing > 0 or not args.period > 0 or args.periods < 1 or args.harmonics < 1:
        parser.error('--spacing and --period must be > 0, --periods and --harmonics >= 1')
    cycle = args.period / args.harmonics       # the top harmonic's period [s]
    if args.spacing * MIN_POINTS_PER_CYCLE > cycle:
        parser.error(f'--spacing {args.spacing:g} s: JTC\'s spline through the points follows '
                     f'the top harmonic (a {cycle:g} s cycle) only with at least '
                     f'{MIN_POINTS_PER_CYCLE} points per cycle: at most '
                     f'{cycle / MIN_POINTS_PER_CYCLE:g} s')
    return args


def make_excitation(params: RobotParams, output: str, start: Sequence[float] = P1,
                    spacing: float = ex.SPACING, coefficients: str | None = None,
                    **options: Any) -> tuple[ex.FourierExcitation, float, int]:
    """Design the excitation for `params` and write its JointTrajectory YAML to `output`.

    Args:
        params: RobotParams; start: q0 [m]; spacing: between points [s].
        coefficients: also write the Fourier coefficients there (YAML), or None.
        options: of excitation.design_excitation (period, periods, harmonics, limits...).

    Returns:
        (FourierExcitation, condition number, size of the YAML [bytes]).
    """
    excitation, condition = ex.design_excitation(params, start, **options)
    peak_v = np.abs(excitation.at(np.linspace(0, excitation.period, 4001))[1]).max(0)
    comment = (
        f'Excitation trajectory for identification (isoglide_ros excitation): Fourier series, '
        f'{excitation.harmonics} harmonics\n'
        f'of a {excitation.period:g} s period, {excitation.periods} periods = '
        f'{excitation.duration:g} s, from rest at q = {np.round(start, 6).tolist()} m back to '
        'it.\n'
        f'Condition number of the base regressor over a period: {condition:.1f}; peak |qd| '
        f'{np.round(peak_v, 3).tolist()} m/s.\n'
        f'type: trajectory_msgs/msg/JointTrajectory; send it with\n'
        f'ros2 topic pub --once <topic> trajectory_msgs/msg/JointTrajectory "$(cat '
        f'{os.path.basename(output)})"')
    size = ex.write_joint_trajectory(output, excitation, params.joint_names, spacing, comment)
    if coefficients:
        with open(coefficients, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(excitation.to_dict(), stream, default_flow_style=None)
    return excitation, condition, size


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        params = (RobotParams.from_yaml(args.params_file, args.node) if args.params_file
                  else RobotParams())
        excitation, condition, size = make_excitation(
            params, args.output, args.start, args.spacing, args.coefficients,
            period=args.period, periods=args.periods, harmonics=args.harmonics,
            max_velocity=args.max_velocity, max_acceleration=args.max_acceleration,
            max_excursion=args.max_excursion, clearance=args.clearance,
            iterations=args.iterations, seed=args.seed)
    except IsoglideError as error:
        print(f'excitation: {error}', file=sys.stderr)
        return 1
    t = np.linspace(0.0, excitation.duration, 20001)
    q, qd, qdd = excitation.at(t)
    print(f'excitation: {excitation.duration:g} s ({excitation.periods} x {excitation.period:g} '
          f's, {excitation.harmonics} harmonics), condition number {condition:.1f}')
    for k, axis in enumerate(AXES):
        print(f'  axis {axis}: q in [{q[:, k].min():.4f}, {q[:, k].max():.4f}] m, '
              f'|qd| <= {np.abs(qd[:, k]).max():.3f} m/s, |qdd| <= {np.abs(qdd[:, k]).max():.3f} '
              f'm/s^2')
    print(f'wrote {args.output} ({size} bytes, a point every {args.spacing:g} s)')
    if condition > WARN_CONDITION:
        print(f'excitation: warning: condition number {condition:.1f} > {WARN_CONDITION:g}: '
              'identify will warn of poor excitation (more --iterations, harmonics or '
              'larger limits)', file=sys.stderr)
    if size > ARGUMENT_LIMIT:
        print(f'excitation: warning: {size} bytes is more than one command-line argument may '
              f'hold ({ARGUMENT_LIMIT}): use a larger --spacing for ros2 topic pub "$(cat ...)"',
              file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
