"""Soak run of the three-node pipeline at 1 kHz (not in CI): lost messages, memory, latency.

trajectory_node (setpoints at --rate) -> dynamics_node -> simulator_node (joint_states at
--rate, RK4 at 2 kHz), three processes, moving back and forth between the paper's P1 and P2
(quintic, 3 s a move) for --minutes. A recorder node in this process takes
joint_setpoints, joint_feedforward and joint_states as raw bytes (the stamp is read from the
CDR header: no deserialization, so the recorder stays light) and /diagnostics.

A bare relay (bench/baseline_nodes.py) takes joint_setpoints beside the dynamics node and
republishes them to the recorder, the baseline of the CPU table (--no-relay: without it).

Reports, per minute: messages, the latency percentiles of joint_feedforward (its stamp is
the setpoint's planned time: trajectory node lateness + dynamics node + two hops) and the
age of joint_states on arrival (includes the simulator's `delay`), and each node's resident
memory. At the end: lost messages (target 0) on each hop, counted at rest after the
trajectory node has stopped, each node's memory growth after the first minute
(target < 5 MB), and each node's process CPU time over the run (after start-up) per message
it handled (setpoints for the trajectory and dynamics nodes and the relay, forces for the
simulator, as the recorder counted them), as a % of one core, and its ratio to the relay's
CPU per message.

    python bench/soak_pipeline.py                    # 10 minutes at 1 kHz
    python bench/soak_pipeline.py --minutes 2 --nodes source
"""

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cpu_table import CpuCount, print_cpu_table  # noqa: E402  (bench/: the script's folder)
from isoglide_ros.tools.executables import (  # noqa: E402
    DEFAULT_BUILD_DIR, MODES, NODES, find_executables)
from isoglide_ros.tools.process_graph import GraphError, NodeGraph, use_local_domain  # noqa: E402
from isoglide_ros.model.paper import P1, P2  # noqa: E402

MOVE_DURATION = 3.0   # s: the quintic P1 <-> P2 within the trajectory node's default limits
PERCENTILES = (50, 90, 99, 99.9)
BASELINES = Path(__file__).resolve().parent / 'baseline_nodes.py'
RELAY_TOPIC = '/soak_relay/joint_feedforward'
TOPICS = ('joint_setpoints', 'joint_feedforward', 'joint_states')
HANDLED = {'trajectory_node': 'joint_setpoints', 'dynamics_node': 'joint_setpoints',
           'simulator_node': 'joint_feedforward', 'relay': RELAY_TOPIC}   # what each handles


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='setpoint and joint_states rate [Hz] (default 1000)')
    parser.add_argument('--nodes', choices=MODES, default='auto',
                        help='as for the demo (default auto)')
    parser.add_argument('--build-dir', default=str(DEFAULT_BUILD_DIR))
    parser.add_argument('--domain-id', type=int,  # 1-100: safe on Linux
                        default=1 + os.getpid() % 100)
    parser.add_argument('--no-relay', dest='relay', action='store_false',
                        help='without the relay (no baseline in the CPU table)')
    parser.add_argument('--fused', action='store_true',
                        help='the trajectory node publishes joint_feedforward itself '
                        '(publish_feedforward), no dynamics node: two processes')
    args = parser.parse_args()
    args.nodes_run = tuple(n for n in NODES if not (args.fused and n == 'dynamics_node'))
    return args


def start_graph(graph, args):
    overrides = {'trajectory_node': {'goals': [], 'rate': args.rate,
                                     'duration': MOVE_DURATION,
                                     'publish_feedforward': args.fused},
                 'dynamics_node': {},
                 'simulator_node': {'publish_rate': args.rate}}
    for name in args.nodes_run:
        graph.start(name, overrides=overrides[name])
    if args.relay:
        graph.start_command('relay', [sys.executable, BASELINES, 'relay', '--input',
                                      '/joint_setpoints', '--output', RELAY_TOPIC,
                                      '--namespace', '/soak_relay'])


def main():
    args = parse_args()
    use_local_domain(args.domain_id)

    def progress(text):
        print(text, file=sys.stderr, flush=True)

    executables = find_executables(args.nodes, args.build_dir, progress)
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState

    from isoglide_ros.nodes.convert import joint_state
    from isoglide_ros.tools.topic_recorder import Recorder

    # raw and draining, on the EventsExecutor, as the nodes: the recorder stays light
    recorder = Recorder('soak_recorder')
    tracks = {t: recorder.record(t, JointState, keep_raw=False) for t in TOPICS}
    if args.relay:
        tracks[RELAY_TOPIC] = recorder.record(RELAY_TOPIC, JointState, keep_raw=False)
    diagnostics = {}

    def on_diagnostics(msg):
        for status in msg.status:
            diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    recorder.subscribe('/diagnostics', DiagnosticArray, on_diagnostics, depth=50)
    status = []
    recorder.subscribe('trajectory_node/status', DiagnosticStatus, status.append, depth=1,
                       latched=True)
    goal = recorder.publisher('joint_goal', JointState)
    logs = Path('out') / 'soak'
    graph = NodeGraph(executables, log_dir=logs)

    def spin(seconds):
        end = time.monotonic() + seconds
        graph.wait(lambda: time.monotonic() >= end, seconds + 60, 'soaking',
                   lambda: recorder.spin_once(timeout_sec=0.1))   # what came in, then here

    try:
        with graph:
            start_graph(graph, args)
            print(f'soak: {args.minutes:g} min at {args.rate:g} Hz, '
                  f'{"fused (no dynamics_node), " if args.fused else ""}{executables.how}, '
                  f'ROS_DOMAIN_ID={args.domain_id}, logs in {logs}/', flush=True)
            graph.wait(lambda: (tracks['joint_states'] and tracks['joint_feedforward'] and status
                                and goal.get_subscription_count()), 60,
                       'waiting for the nodes', lambda: recorder.spin_once(timeout_sec=0.1))
            names = ('q_a', 'q_b', 'q_c')
            goals = [P2, P1]
            moves = 0
            start = time.monotonic()
            cpu_start = graph.cpu_seconds()
            seen_start = {t: len(track) for t, track in tracks.items()}
            minute_mark = {k: 0 for k in TOPICS}
            rss = {n: [] for n in args.nodes_run}
            short = {'trajectory_node': 'traj', 'dynamics_node': 'dyn', 'simulator_node': 'sim'}
            print(f'\n{"min":>4} {"setpoints":>9} {"forces":>7} {"states":>7} | '
                  f'{"feedforward latency [ms] p50/p90/p99/p99.9/max":>44} | '
                  f'{"joint_states age [ms] p50/p99/max":>33} | RSS [MB] '
                  + '/'.join(short[n] for n in args.nodes_run[::-1]), flush=True)
            minute = 0
            while minute < math.ceil(args.minutes):
                if status[-1].message == 'refused':
                    raise SystemExit(f'soak: goal refused: {status[-1].values}')
                if status[-1].message in ('holding', 'arrived') and moves == len(
                        [s for s in status if s.message == 'moving']):
                    goal.publish(joint_state(names, 0, position=goals[moves % 2]))
                    moves += 1
                spin(0.05)
                if time.monotonic() - start >= 60.0 * (minute + 1):
                    minute += 1
                    print_minute(minute, tracks, minute_mark, rss, graph)
            cpu = cpu_counts(graph, cpu_start, tracks, seen_start, time.monotonic() - start)
            # at rest: stop the setpoints, let the counters settle, read them
            last = dict(diagnostics)
            graph.stop(['trajectory_node'])
            diagnostics.clear()
            diagnostics['isoglide_ros: trajectory_node'] = last.get(
                'isoglide_ros: trajectory_node', {})
            spin(2.5)
            graph.stop()
    except GraphError as error:
        raise SystemExit(f'soak: {error}') from error
    finally:
        recorder.close()
    codes = {n: p.returncode for n, p in graph.processes.items()}
    report(tracks, diagnostics, rss, codes, moves, cpu, args.fused)


def print_minute(minute, tracks, minute_mark, rss, graph):
    """One row of the table: the last minute's counts, latencies and memory."""
    row = {}
    for topic in TOPICS:
        n = len(tracks[topic])
        st = np.array(tracks[topic].stamps[minute_mark[topic]:n])
        ar = np.array(tracks[topic].arrivals[minute_mark[topic]:n])
        row[topic] = (len(st), (ar - st) / 1e6)
        minute_mark[topic] = n
    for name in rss:
        rss[name].append(graph[name].rss_mb())
    ff = np.percentile(row['joint_feedforward'][1], PERCENTILES)
    age = np.percentile(row['joint_states'][1], (50, 99))
    print(f'{minute:4d} {row["joint_setpoints"][0]:9d} '
          f'{row["joint_feedforward"][0]:7d} {row["joint_states"][0]:7d} | '
          + '/'.join(f'{v:.2f}' for v in ff)
          + f'/{row["joint_feedforward"][1].max():.1f}'.rjust(8) + ' | '
          + '/'.join(f'{v:.2f}' for v in age)
          + f'/{row["joint_states"][1].max():.1f} | '
          + '/'.join(f'{rss[n][-1]:.1f}' for n in list(rss)[::-1]), flush=True)


def cpu_counts(graph, cpu_start, tracks, seen_start, wall):
    """{node: CpuCount} from the start of the soak's table to now."""
    now = graph.cpu_seconds()
    counts = {}
    for name in cpu_start:
        counts[name] = CpuCount()
        topic = HANDLED[name]
        counts[name].add(now[name] - cpu_start[name], len(tracks[topic]) - seen_start[topic],
                         wall)
    return counts


def report(tracks, diagnostics, rss, codes, moves, cpu, fused=False):
    dyn = diagnostics.get('isoglide_ros: dynamics_node', {})
    sim = diagnostics.get('isoglide_ros: simulator_node', {})
    traj = diagnostics.get('isoglide_ros: trajectory_node', {})
    seen = {k: len(v) for k, v in tracks.items()}
    if not dyn and fused:   # the forces came from the trajectory node, stopped first: the
        # recorder, which took every message it published, stands witness of its count
        dyn = {'published': str(seen['joint_feedforward']), 'fused': True}
    sp, ff = set(tracks['joint_setpoints'].stamps), set(tracks['joint_feedforward'].stamps)
    print(f'\n{moves} moves; exit codes {codes}')
    print('lost messages (target 0):')
    if dyn and not dyn.get('fused'):
        lost = seen['joint_setpoints'] - int(dyn['received'])
        print(f'  joint_setpoints -> dynamics_node:   {lost}  (recorder saw '
              f'{seen["joint_setpoints"]}, dynamics_node received {dyn["received"]}, '
              f'dropped {dyn["dropped"]}, published {dyn["published"]})')
    if dyn and sim:
        commands = int(sim['commands']) + int(sim['dropped'])
        source = ('trajectory_node published (as the recorder saw)' if dyn.get('fused')
                  else 'dynamics_node published')
        if dyn.get('fused'):   # the trajectory node stopped first: the simulator's own count
            print(f'  joint_feedforward -> simulator_node: {sim.get("queue_drops", "?")}  (gaps '
                  f'in the trajectory node\'s sequence numbers at the simulator; it took '
                  f'{commands}, the recorder saw {dyn["published"]})')
        else:
            print(f'  joint_feedforward -> simulator_node: {int(dyn["published"]) - commands}'
                  f'  ({source} {dyn["published"]}, simulator_node took {commands}; its queue '
                  f'drops: {sim.get("queue_drops", "?")})')
        if not dyn.get('fused'):
            lost = int(dyn['published']) - seen['joint_feedforward']
            print(f'  joint_feedforward -> recorder:      {lost}')
    print(f'  setpoints seen without their feedforward (by stamp): {len(sp - ff)}')
    if sim:
        print(f'  simulator: {sim.get("slipped_steps", "?")} slipped steps, '
              f'{sim.get("late_commands", "?")} late and '
              f'{sim.get("superseded_commands", "?")} superseded commands, '
              f'{sim.get("published", "?")} joint_states published')
    if dyn and not dyn.get('fused'):
        print(f'  dynamics_node: {dyn.get("stale (no force, the node behind)", "?")} stale, '
              f'{dyn.get("queue drops", "?")} queue drops')
    if traj:
        print(f'  trajectory_node: {traj.get("skipped ticks", "?")} skipped ticks of '
              f'{traj.get("ticks", "?")}')
    print('memory (RSS) growth after the first minute (target < 5 MB):')
    for name, values in rss.items():
        if values:
            print(f'  {name:<16} {values[0]:7.1f} MB -> {values[-1]:7.1f} MB: '
                  f'{values[-1] - values[0]:+.2f} MB')
    print()
    relay = cpu.get('relay')
    print_cpu_table([(name, count, relay) for name, count in cpu.items()],
                    'CPU over the run after start-up, per message handled (setpoints; forces '
                    'for the simulator)\n(x baseline: vs the relay, which forwards the '
                    'setpoints)')
    package = sum(count.percent for name, count in cpu.items() if name != 'relay')
    print(f'the package\'s nodes together: {package:.1f} % of one core (target < 100 %)')


if __name__ == '__main__':
    main()
