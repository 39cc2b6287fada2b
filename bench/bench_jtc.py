"""Whole trajectories for JTC (isoglide_ros.planning.jtc): annotation throughput [points/s]
beside a per-point loop doing the same work in the same run, and the points effort_tolerance
adds.

- batch: annotate_trajectory on a 1000-point trajectory (the paper's move, quintic), with
  effort_tolerance: the whole-path check, the forces at the points and the 17 check samples
  of each interval, each in one model call.
- per-point loop: the same states (points, path check samples, interval samples), one model
  call per state, and the same tolerance check in Python.
Both are checked against each other before anything is timed.

The dynamics node's path (``--node``, on by default): the same 1000 points as a
JointTrajectory message through what the node does with it (trajectory_arrays, the spline,
annotate_trajectory, annotated_message) beside the library call alone, and the DDS
(de)serialization of the two messages; then the node as a process with a 1 kHz setpoint
stream, alone and with a 1000-point trajectory every 0.5 s beside it (phases alternate):
the stream's latency send -> feedforward and the setpoints that got no force.

    make bench            # or: PYTHONPATH=. .venv/bin/python bench/bench_jtc.py [--no-node]
"""

import argparse
import os
import time

import numpy as np

from timing import median_time  # bench/ is the script's folder
from isoglide_ros.constants import NS_PER_S
from isoglide_ros.planning.feedforward import model_forces
from isoglide_ros.planning.jtc import (
    CURVATURE_SAFETY, SAMPLES, JointTrajectorySpline, annotate_trajectory, check_trajectory,
    move_trajectory)
from isoglide_ros.model.paper import DURATION, P1, P2, paper_move
from isoglide_ros.model.params import RobotParams
from isoglide_ros.planning.trajectory import plan_quintic, plan_ruckig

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


def paper_message(n, order=(2, 0, 1)):
    """The paper's move as an n-point JointTrajectory, joints listed in `order`."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    t = np.linspace(0.0, DURATION, n)
    q, qd, qdd = (a[:, list(order)] for a in paper_move(t))
    msg = JointTrajectory(joint_names=[('q_a', 'q_b', 'q_c')[i] for i in order])
    for k in range(n):
        point = JointTrajectoryPoint(positions=q[k].tolist(), velocities=qd[k].tolist(),
                                     accelerations=qdd[k].tolist())
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            round(t[k] * NS_PER_S), NS_PER_S)
        msg.points.append(point)
    return msg


def node_path(params, msg, tolerance):
    """What the dynamics node does with a trajectory (nodes/trajectory_annotator.py)."""
    from isoglide_ros.nodes.convert import annotated_message, trajectory_arrays
    arrays = trajectory_arrays(msg, params.joint_names)
    spline = JointTrajectorySpline(arrays.times, arrays.positions, arrays.velocities,
                                   arrays.accelerations)
    return annotated_message(msg, arrays, annotate_trajectory(params, spline, 'full',
                                                              tolerance))


def node_figures(params, n, repeats, tolerance=0.01):
    from rclpy.serialization import deserialize_message, serialize_message
    from trajectory_msgs.msg import JointTrajectory
    msg = paper_message(n)
    out = node_path(params, msg, tolerance)
    spline = paper_spline(n)
    library = annotate_trajectory(params, spline, effort_tolerance=tolerance)
    reordered = np.array([list(p.effort) for p in out.points])[:, [1, 2, 0]]
    np.testing.assert_allclose(reordered, library.efforts, rtol=1e-13, atol=1e-9)
    data = serialize_message(msg)
    cases = [('node path', lambda: node_path(params, msg, tolerance)),
             ('library alone', lambda: annotate_trajectory(params, spline,
                                                           effort_tolerance=tolerance)),
             ('deserialize input', lambda: deserialize_message(data, JointTrajectory)),
             ('serialize output', lambda: serialize_message(out))]
    times = {name: median_time(f, repeats) for name, f in cases}
    print(f'\nthe dynamics node\'s path, {n} points, effort_tolerance {tolerance:g} N, one '
          'process, median of repeats')
    for name, value in times.items():
        print(f'{name:<22}{value * 1e3:>9.1f} ms{n / value:>14.3g} points/s')
    print(f'node path / library: {times["node path"] / times["library alone"]:.2f}x (the '
          'rest: message to arrays, the spline, arrays to message)')


def stream_figures(n, seconds, rounds):
    """The node as a process: a 1 kHz setpoint stream alone and beside trajectories."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    from isoglide_ros.tools.executables import Executables
    from isoglide_ros.tools.process_graph import NodeGraph, use_local_domain
    from isoglide_ros.nodes.convert import joint_state, stamp_ns

    use_local_domain()
    ns = f'/bench_jtc_{os.getpid()}'
    graph = NodeGraph(Executables.source())
    graph.start('dynamics_node', namespace=ns, overrides={'effort_tolerance': 0.01})
    rclpy.init()
    node = Node('bench_jtc_sender', namespace=ns)
    sent_at, latencies = {}, []
    node.create_subscription(JointState, 'joint_feedforward', lambda m: latencies.append(
        time.monotonic_ns() - sent_at[stamp_ns(m.header.stamp)]), 100)
    pub = node.create_publisher(JointState, 'joint_setpoints', 100)
    trajectories = node.create_publisher(JointTrajectory, 'trajectory_in', 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    big = paper_message(n)
    results = {'stream alone': [], f'beside {n}-point trajectories': []}
    stamp = 1_700_000_000 * NS_PER_S
    try:
        deadline = time.monotonic() + 30
        while not (pub.get_subscription_count() and trajectories.get_subscription_count()):
            if time.monotonic() > deadline:
                raise RuntimeError('the dynamics node did not subscribe')
            executor.spin_once(timeout_sec=0.05)
        time.sleep(1.0)
        for _ in range(rounds):
            for phase in results:
                latencies.clear()
                begin, count = time.monotonic(), int(seconds * 1000)
                for k in range(count):
                    target = begin + k * 1e-3
                    while time.monotonic() < target:
                        executor.spin_once(timeout_sec=max(0.0, target - time.monotonic()))
                    if phase != 'stream alone' and k % 500 == 250:
                        trajectories.publish(big)
                    stamp += 1_000_000
                    sent_at[stamp] = time.monotonic_ns()
                    pub.publish(joint_state(['q_a', 'q_b', 'q_c'], stamp, list(P1), [0.0] * 3))
                settle = time.monotonic() + 0.5
                while time.monotonic() < settle:
                    executor.spin_once(timeout_sec=0.01)
                results[phase].append((count, np.array(latencies) * 1e-6))
    finally:
        graph.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'\nthe dynamics node as a process: a 1 kHz setpoint stream, {rounds} x {seconds:g} s '
          'per phase; latency send -> joint_feedforward [ms]')
    print(f'{"phase":<34}{"sent":>7}{"no force":>9}{"p50":>8}{"p99":>8}{"max":>8}')
    for phase, runs in results.items():
        sent = sum(c for c, _ in runs)
        lat = np.concatenate([x for _, x in runs])
        print(f'{phase:<34}{sent:>7}{sent - lat.size:>9}{np.percentile(lat, 50):>8.2f}'
              f'{np.percentile(lat, 99):>8.2f}{lat.max():>8.2f}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--points', type=int, default=1000)
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--no-node', action='store_true', help='the library figures only')
    parser.add_argument('--seconds', type=float, default=3.0, help='per stream phase')
    parser.add_argument('--rounds', type=int, default=2)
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
    if not args.no_node:
        node_figures(params, args.points, args.repeats)
        stream_figures(args.points, args.seconds, args.rounds)


if __name__ == '__main__':
    main()
