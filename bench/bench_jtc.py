"""Whole trajectories for JTC (isoglide_ros.jtc): annotation throughput [points/s] beside a
per-point loop doing the same work in the same run, and the points effort_tolerance adds.

- batch: annotate_trajectory on a 1000-point trajectory (the paper's move, quintic), with
  effort_tolerance: the whole-path check, the forces at the points and the 17 check samples
  of each interval, each in one model call.
- per-point loop: the same states (points, path check samples, interval samples), one model
  call per state, and the same tolerance check in Python.
Both are checked against each other before anything is timed.

    make bench            # or: PYTHONPATH=. .venv/bin/python bench/bench_jtc.py
"""

import argparse
import time

import numpy as np

from isoglide_ros.feedforward import model_forces
from isoglide_ros.jtc import (
    CURVATURE_SAFETY, SAMPLES, JointTrajectorySpline, annotate_trajectory, check_trajectory,
    move_trajectory)
from isoglide_ros.paper import DURATION, P1, P2, paper_move
from isoglide_ros.params import RobotParams
from isoglide_ros.trajectory import plan_quintic, plan_ruckig

TOLERANCE = 1e-3   # N


def paper_spline(n):
    t = np.linspace(0.0, DURATION, n)
    return JointTrajectorySpline(t, *paper_move(t))


def ruckig_move():
    return plan_ruckig(P1, np.zeros(3), np.zeros(3), P2, [0.2] * 3, [0.5] * 3, [5.0] * 3)


def ruckig_spline(rate):
    move = ruckig_move()
    t = np.append(np.arange(0.0, move.duration, 1.0 / rate), move.duration)
    return JointTrajectorySpline(t, *move.at(t))


def per_point(params, spline, tolerance):
    """The annotation of a trajectory that needs no inserted point, one state at a time:
    (efforts (N, 3), bound)."""
    for t in check_grid(params, spline):        # the whole-path check's states
        model_forces(params, 'full', *spline.at(float(t)))
    efforts = np.array([model_forces(params, 'full', *spline.at(float(t)))
                        for t in spline.times])
    worst = 0.0
    for k in range(len(spline.times) - 1):
        a, b = spline.times[k], spline.times[k + 1]
        h = (b - a) / SAMPLES
        errors = []
        seg = int(spline.segment_of(np.array([a]))[0])
        for j in range(SAMPLES + 1):
            state = spline.evaluate(np.array([seg]), np.array([j * h]))
            force = model_forces(params, 'full', *(s[0] for s in state))
            errors.append(force - (efforts[k] + (efforts[k + 1] - efforts[k]) * j / SAMPLES))
        errors = np.array(errors)
        second = np.abs(errors[:-2] - 2 * errors[1:-1] + errors[2:]).max(axis=0) / h ** 2
        bound = (np.abs(errors).max(axis=0) + h ** 2 / 8 * CURVATURE_SAFETY * second).max()
        worst = max(worst, bound)
    assert worst <= tolerance
    return efforts, worst


def check_grid(params, spline):
    """The sample times of the whole-path check (computing them is not timed apart)."""
    return check_trajectory(params, spline)[0]


def median_time(function, repeats):
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        runs.append(time.perf_counter() - start)
    return float(np.median(runs))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--points', type=int, default=1000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    params = RobotParams()
    spline = paper_spline(args.points)

    batch = annotate_trajectory(params, spline, effort_tolerance=TOLERANCE)
    loop_efforts, loop_bound = per_point(params, spline, TOLERANCE)
    assert batch.added == 0
    np.testing.assert_allclose(batch.efforts, loop_efforts, rtol=1e-13, atol=1e-9)
    assert abs(batch.bound - loop_bound) <= 1e-9 * max(loop_bound, 1e-12)

    t_batch = median_time(lambda: annotate_trajectory(params, spline,
                                                      effort_tolerance=TOLERANCE), args.repeats)
    t_loop = median_time(lambda: per_point(params, spline, TOLERANCE), max(1, args.repeats // 2))
    n = args.points
    print(f'annotate_trajectory, {n} points, paper move ({DURATION:g} s, quintic), '
          f'effort_tolerance {TOLERANCE:g} N, median of repeats')
    print(f'{"case":<22}{"time":>12}{"points/s":>14}{"share of the duration":>24}')
    for name, value in (('batch (isoglide_ros)', t_batch), ('per-point loop', t_loop)):
        print(f'{name:<22}{value * 1e3:>9.1f} ms{n / value:>14.3g}{value / DURATION:>23.2e}')
    print(f'batch / loop speed-up: {t_loop / t_batch:.1f}x; bound {batch.bound:.3g} N')

    print('\npoints added for effort_tolerance (bound guaranteed, largest sampled error) [N]')
    cases = [('paper move, 11 points', paper_spline(11)),
             ('paper move, 101 points', paper_spline(101)),
             ('ruckig move at 10 Hz', ruckig_spline(10.0)),
             ('ruckig move at 100 Hz', ruckig_spline(100.0))]
    print(f'{"trajectory":<26}{"points":>7}' + ''.join(f'{f"tol {t:g}":>24}'
                                                      for t in (0.1, 0.01, 0.001)))
    for name, case in cases:
        row = f'{name:<26}{len(case.times):>7}'
        for tolerance in (0.1, 0.01, 0.001):
            a = annotate_trajectory(params, case, effort_tolerance=tolerance)
            row += f'{f"+{a.added} ({a.bound:.2g}, {a.sampled_error:.2g})":>24}'
        print(row)
    print('\nmove_trajectory (planned_trajectory): points for a JTC to run the move alone')
    moves = [('paper quintic', plan_quintic(P1, np.zeros(3), np.zeros(3), P2,
                                             duration=DURATION)),
             ('ruckig', ruckig_move())]
    for name, move in moves:
        row = f'{name:<26}'
        for tolerance in (0.1, 0.01, 0.001):
            a = move_trajectory(params, move, effort_tolerance=tolerance)
            row += f'{f"{len(a.times)} points":>24}'
        print(row + f'   (duration {move.duration:.3g} s)')


if __name__ == '__main__':
    main()
