"""`make demo` / `ros2 run isoglide_ros demo`: feedforward forces of the paper's test move.

Computes the active forces along the paper's quintic P1 -> P2 on the default robot (or a
parameter file), prints them as a table beside the paper's levels, and writes a PNG plot.
"""

import argparse
import os
import sys

import numpy as np

from isoglide_ros.dynamics import inverse_dynamics
from isoglide_ros.errors import IsoglideError
from isoglide_ros.paper import DURATION, PAPER_LEVELS, force_levels, paper_move
from isoglide_ros.params import RobotParams
from isoglide_ros.plots import plot_profiles


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.split('\n')[0])
    parser.add_argument('--params-file', help='ROS 2 params file (default: the default robot)')
    parser.add_argument('--output', default='out', help='folder for the PNG (default: out)')
    parser.add_argument('--samples', type=int, default=1001, help='time samples (default 1001)')
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        params = RobotParams.from_yaml(args.params_file) if args.params_file else RobotParams()
        t = np.linspace(0.0, DURATION, args.samples)
        q, qd, qdd = paper_move(t)
        forces = inverse_dynamics(params, q, qd, qdd)
    except IsoglideError as error:
        print(f'demo: {error}', file=sys.stderr)
        return 1
    print('Isoglide T3, paper test move P1 -> P2 in 10 s (quintic), default robot\n')
    print(f'{"t [s]":>6} {"q_a [m]":>8} {"q_b [m]":>8} {"q_c [m]":>8} '
          f'{"F_Aa [N]":>9} {"F_Ab [N]":>9} {"F_Ac [N]":>9}')
    for i in np.linspace(0, len(t) - 1, 11).astype(int):
        print(f'{t[i]:6.1f} {q[i, 0]:8.4f} {q[i, 1]:8.4f} {q[i, 2]:8.4f} '
              f'{forces[i, 0]:9.3f} {forces[i, 1]:9.3f} {forces[i, 2]:9.3f}')
    print(f'\n{"level":<12} {"model [N]":>10} {"paper [N]":>10} {"diff":>7}')
    for name, value in force_levels(forces).items():
        paper = PAPER_LEVELS[name]
        print(f'{name:<12} {value:10.2f} {paper:10.1f} {100 * (value - paper) / paper:6.1f}%')
    os.makedirs(args.output, exist_ok=True)
    path = os.path.join(args.output, 'paper_move_forces.png')
    plot_profiles(path, t, q, qd, qdd, forces, 'Isoglide T3: paper test move, default robot',
                  reference=PAPER_LEVELS)
    print(f'\nplot: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
