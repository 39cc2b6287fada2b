"""time_optimal beside TOPP-RA and the quintic, on the same straight paths and drive limits.

For each path (the paper's P1 -> P2, a move mostly along Z, a diagonal) and force limit
(300, 450, 600 N on every axis; velocity limit 2 m/s), from rest to rest:

- time_optimal: isoglide_ros.planning.time_optimal.plan_time_optimal.
- TOPP-RA (toppra 0.6.10, 1000 grid segments, the drive forces as a second-order linear
  constraint from the same model, Interpolation discretization; see
  test/model/toppra_reference.py), with its default output parametrizer (a cubic spline
  through the grid states) and with ParametrizeConstAccel (s_ddot constant per segment).
- quintic: the paper's rest-to-rest polynomial at the shortest duration that keeps the drive
  forces and velocities within the limits (bisection on the duration with
  feedforward.check_move, to 1e-4 relative).

Columns: duration [s]; the worst force over the limit, max |F_j| / force_limit_j - 1 [%],
with F the model's drive forces at the sampled (q, qd, qdd), sampled at 1 kHz and 10 kHz
(time_optimal also at 100 kHz: between the 10 kHz samples); the largest force step between
two 1 kHz samples [N]; planning time p50/p99 [ms]. Then time_optimal with friction (TOPP-RA
models neither tanh nor viscous friction), replanning from a state mid-move (a new goal:
braking then the move; the same goal: carrying on), the planning time of 80 random moves
with friction (half from a moving start), and the cost of one setpoint, at(t) on a Python
float, beside the quintic's. The targets are asserted before anything is timed:
time_optimal within 1 % of TOPP-RA's duration or shorter, within every limit to 0.1 % at
every sample (here: within the limit to 1e-9, what feedforward.check_move allows).

    make bench    # or: PYTHONPATH=. .venv/bin/python bench/bench_time_optimal.py [--quick]
"""

import argparse
import os
import sys
import timeit

import numpy as np

from timing import percentiles_ms  # bench/ is the script's folder
from isoglide_ros.planning.feedforward import check_move, model_forces, shortest_quintic
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import plan_quintic

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test',
                                'model'))
from toppra_reference import ToppraMove  # noqa: E402

PATHS = {
    'P1 -> P2': (P1, P2),
    'along Z': ((0.8, 0.9, 1.0), (0.82, 0.88, 0.5)),
    'diagonal': ((0.6, 0.7, 0.6), (1.0, 1.1, 1.0)),
}
FORCE_LIMITS = (300.0, 450.0, 600.0)   # N, every axis
VELOCITY_LIMIT = 2.0                   # m/s, every axis
ZERO = np.zeros(3)


def robot(force_limit, velocity_limit=VELOCITY_LIMIT, **friction):
    """The default robot with these drive ratings (and friction) on every arm."""
    return with_arms(RobotParams(), drive={'force_limit': force_limit,
                                           'velocity_limit': velocity_limit},
                     friction=friction)


def excess(params, move, rate):
    """(worst force over the limit [%], worst velocity over it [%], largest force step [N])
    of `move` sampled at `rate` [Hz], ends included."""
    t = np.append(np.arange(0.0, move.duration, 1.0 / rate), move.duration)
    q, qd, qdd = move.at(t)
    forces = model_forces(params, 'full', q, qd, qdd)
    force = float(np.max(np.abs(forces) / np.array(params.force_limits))) - 1
    speed = float(np.max(np.abs(qd) / np.array(params.velocity_limits))) - 1
    return 100 * force, 100 * speed, float(np.max(np.abs(np.diff(forces, axis=0))))


def planning_ms(plan, repeat):
    """p50 and p99 of the planning time [ms] over `repeat` calls."""
    return percentiles_ms(plan, repeat, (50, 99))


def friction_rows(repeat):
    """time_optimal with friction (20 N Coulomb, 30 N s/m viscous on every axis, 300 N)."""
    rows = []
    params = robot(300.0, coulomb=20.0, viscous=30.0)
    for name, (start, goal) in PATHS.items():
        move = plan_time_optimal(params, start, ZERO, ZERO, goal)
        worst = max(max(excess(params, move, rate)[:2]) for rate in (1e3, 1e4, 1e5))
        assert worst <= 1e-7, (name, worst)        # [%]: within the limit to 1e-9
        check_move(params, move)
        quintic = shortest_quintic(params, start, goal)
        timing = planning_ms(lambda: plan_time_optimal(params, start, ZERO, ZERO, goal),
                             repeat)
        rows.append((name, move.duration, worst, excess(params, move, 1e3)[2],
                     quintic.duration, timing))
    return rows


def replan_rows(repeat):
    """Planning from the state 0.2 s into the paper's move: a goal off the line (braking,
    then the move) and the same goal again (carrying on), without and with friction."""
    rows = []
    for label, friction in (('no friction', {}), ('friction', {'coulomb': 20.0,
                                                               'viscous': 30.0})):
        params = robot(300.0, **friction)
        move = plan_time_optimal(params, P1, ZERO, ZERO, P2)
        state = move.at(0.2)
        for goal_name, goal in (('new goal', np.array([0.8, 0.9, 0.75])), ('same goal', P2)):
            new = plan_time_optimal(params, *state, goal)
            q, qd, _ = new.at(0.0)
            assert np.array_equal(q, state[0]) and np.array_equal(qd, state[1])
            worst = max(max(excess(params, new, rate)[:2]) for rate in (1e3, 1e4, 1e5))
            assert worst <= 1e-7, (label, goal_name, worst)
            check_move(params, new)
            timing = planning_ms(lambda: plan_time_optimal(params, *state, goal), repeat)
            rows.append((label, goal_name, new.braking, new.duration,
                         move.duration - 0.2, timing))
    return rows


def random_friction_plans(count, repeat=3, seed=3):
    """Planning time [ms] of `count` random moves with friction (20 N Coulomb, 30 N s/m
    viscous; 300 and 600 N drives), start and goal in the 0.4-1.2 m cube, half from a
    moving start (|qd_j| < 0.3 m/s: a braking, then the move); each the best of `repeat`
    calls. Returns the sorted times and how many of the slowest three start moving."""
    rng = np.random.default_rng(seed)
    cases = []
    for limit in (300.0, 600.0):
        params = robot(limit, coulomb=20.0, viscous=30.0)
        planned = 0
        while planned < count // 2:
            start, goal = rng.uniform(0.4, 1.2, 3), rng.uniform(0.4, 1.2, 3)
            qd0 = ZERO if rng.random() < 0.5 else rng.uniform(-0.3, 0.3, 3)
            try:
                plan_time_optimal(params, start, qd0, ZERO, goal)
            except ValueError:              # out of the workspace, beyond the drives
                continue
            cases.append((params, start, qd0, goal))
            planned += 1
    times = []
    for params, start, qd0, goal in cases:
        best = min(timeit.repeat(lambda: plan_time_optimal(params, start, qd0, ZERO, goal),
                                 number=1, repeat=repeat))
        times.append((1e3 * best, bool(qd0.any())))
    times.sort()
    return [t for t, _ in times], sum(moving for _, moving in times[-3:])


def setpoint_us():
    """One setpoint, at(t) on a Python float [us]: time_optimal and the paper's quintic."""
    params = robot(300.0)
    moves = {'time_optimal': plan_time_optimal(params, P1, ZERO, ZERO, P2),
             'quintic': plan_quintic(P1, ZERO, ZERO, P2, 10.0)}
    out = {}
    for name, move in moves.items():
        times = (np.arange(1000) / 1000.0 * move.duration).tolist()
        def stream(move=move, times=times):
            for t in times:
                move.at(t)
        out[name] = min(timeit.repeat(stream, number=5, repeat=5)) / 5000 * 1e6
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats (a smoke run)')
    args = parser.parse_args(argv)
    repeat = {'time_optimal': 10, 'toppra': 3, 'quintic': 2} if args.quick else \
        {'time_optimal': 100, 'toppra': 20, 'quintic': 5}
    rows, timings, steps = [], {}, {}
    for name, (start, goal) in PATHS.items():
        for limit in FORCE_LIMITS:
            params = robot(limit)
            moves = {
                'time_optimal': plan_time_optimal(params, start, ZERO, ZERO, goal),
                'TOPP-RA spline': ToppraMove(params, start, goal, 1000, 'ParametrizeSpline'),
                'TOPP-RA const': ToppraMove(params, start, goal, 1000, 'ParametrizeConstAccel'),
                'quintic': shortest_quintic(params, start, goal),
            }
            over = {k: [excess(params, m, rate) for rate in (1e3, 1e4)]
                    for k, m in moves.items()}
            fine = excess(params, moves['time_optimal'], 1e5)
            ours, theirs = moves['time_optimal'].duration, moves['TOPP-RA const'].duration
            # the targets, before any timing
            assert ours <= 1.01 * theirs, (name, limit, ours, theirs)
            worst = max(fine[0], fine[1], *(v for r in over['time_optimal'] for v in r[:2]))
            assert worst <= 0.1, (name, limit, worst)
            check_move(params, moves['time_optimal'])
            rows.append((name, limit, moves, over, fine))
            for k, m in moves.items():
                steps.setdefault(k, []).append(over[k][0][2])
            if limit == FORCE_LIMITS[0]:
                timings[name] = {
                    'time_optimal': planning_ms(
                        lambda: plan_time_optimal(params, start, ZERO, ZERO, goal),
                        repeat['time_optimal']),
                    'TOPP-RA 1000': planning_ms(
                        lambda: ToppraMove(params, start, goal, 1000), repeat['toppra']),
                    'TOPP-RA 100': planning_ms(
                        lambda: ToppraMove(params, start, goal, 100), repeat['toppra']),
                    'quintic (bisection)': planning_ms(
                        lambda: shortest_quintic(params, start, goal), repeat['quintic']),
                }
    print('durations [s] and the worst force over the limit, max |F| / limit - 1 [%], '
          'sampled at 1 kHz / 10 kHz')
    print(f'{"path":<10} {"F_max":>5} | {"time_opt":>8} {"TOPP-RA":>8} {"ratio":>7} '
          f'{"quintic":>8} | {"time_optimal":>19} {"TOPP-RA spline":>17} '
          f'{"TOPP-RA const":>17} {"quintic":>17} | {"step [N]":>13}')
    for name, limit, moves, over, fine in rows:
        cells = ' '.join(f'{over[k][0][0]:+8.3f}/{over[k][1][0]:+8.3f}'
                         for k in ('TOPP-RA spline', 'TOPP-RA const', 'quintic'))
        print(f'{name:<10} {limit:5.0f} | {moves["time_optimal"].duration:8.4f} '
              f'{moves["TOPP-RA const"].duration:8.4f} '
              f'{moves["time_optimal"].duration / moves["TOPP-RA const"].duration:7.4f} '
              f'{moves["quintic"].duration:8.4f} | '
              f'{over["time_optimal"][0][0]:+9.5f}/{over["time_optimal"][1][0]:+9.5f} {cells} | '
              f'{over["time_optimal"][0][2]:6.1f}/{over["TOPP-RA const"][0][2]:6.1f}')
    worst = max(max(r[4][0], r[3]['time_optimal'][1][0]) for r in rows)
    speed = max(max(v[1] for v in r[3]['time_optimal']) for r in rows)
    print(f'\ntime_optimal at 100 kHz: worst force {worst:+.5f} % over the limit, worst '
          f'velocity {speed:+.5f} %')
    print('step: the largest force step between two 1 kHz samples [N], time_optimal / '
          'TOPP-RA const; over all rows: ' + ', '.join(f'{k} {max(v):.1f}'
                                                       for k, v in steps.items()))
    print(f'\nplanning time [ms] p50 / p99, force limit {FORCE_LIMITS[0]:g} N '
          f'({repeat["time_optimal"]} / {repeat["toppra"]} / {repeat["quintic"]} runs)')
    names = list(next(iter(timings.values())))
    print(f'{"path":<10} ' + ' '.join(f'{n:>21}' for n in names))
    for path, cells in timings.items():
        print(f'{path:<10} ' + ' '.join(f'{cells[n][0]:10.2f} /{cells[n][1]:8.2f}'
                                        for n in names))
    print('\nwith friction (Coulomb 20 N, band 1 mm/s, viscous 30 N s/m; 300 N, 2 m/s)')
    print(f'{"path":<10} {"time_opt [s]":>12} {"worst [%]":>10} {"step [N]":>9} '
          f'{"quintic [s]":>11} {"plan p50 / p99 [ms]":>20}')
    for name, duration, worst, step, quintic, timing in friction_rows(repeat['time_optimal']):
        print(f'{name:<10} {duration:12.4f} {worst:+10.5f} {step:9.1f} {quintic:11.4f} '
              f'{timing[0]:11.2f} /{timing[1]:7.2f}')
    print('\nreplanning 0.2 s into P1 -> P2 (300 N): braking [s], whole new move [s] (the old '
          'move had that left), planning [ms]')
    for label, goal, braking, duration, left, timing in replan_rows(repeat['time_optimal']):
        print(f'{label:<12} {goal:<10} braking {braking:7.4f}  move {duration:7.4f} '
              f'(old: {left:7.4f})  plan p50 / p99 {timing[0]:6.2f} /{timing[1]:7.2f}')
    count = 20 if args.quick else 80
    times, moving = random_friction_plans(count)
    print(f'\n{count} random moves with friction (20 N, 30 N s/m; 300 and 600 N drives; half '
          f'from a moving start), best of 3 each: planning median {np.median(times):.2f} ms, '
          f'slowest ' + ' / '.join(f'{v:.2f}' for v in times[-3:][::-1])
          + f' ms ({moving} of these 3 from a moving start)')
    cost = setpoint_us()
    print('\none setpoint, at(t) on a float [us]: ' + ', '.join(
        f'{name} {value:.2f}' for name, value in cost.items()))


if __name__ == '__main__':
    main()
