"""`make demo` / `ros2 run isoglide_ros demo`: the whole chain on a simulated robot.

Starts trajectory_node, dynamics_node and simulator_node as three processes (the installed
executables, with the package's config/isoglide_t3.yaml), sends the paper's move P1 -> P2
as a joint_goal, records joint_setpoints_full, joint_feedforward and joint_states, stops the
nodes with SIGINT, and does it twice: with the feedforward, and with the PD alone
(simulator parameter feedforward:=false). Then it prints the peak forces beside the paper's
levels and the tracking errors, and writes PNG plots and a CSV.

Where the executables come from (--nodes):
  installed  the package found by ament_index (a sourced colcon install, `ros2 run`);
  build      `colcon build` of this source tree into --build-dir (a few seconds), then its
             installed executables;
  source     `python -m isoglide_ros.nodes.<node>` from this source tree;
  auto       (default) installed if found, else build if run from a source tree with
             colcon, else source.
The nodes run on a ROS domain of their own (--domain-id) and on this machine only.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from isoglide_ros.paper import DURATION, P1, P2, PAPER_LEVELS, force_levels

PACKAGE = 'isoglide_ros'
NODES = ('simulator_node', 'dynamics_node', 'trajectory_node')
SOURCE_TREE = Path(__file__).resolve().parents[2]
AXES = ('a', 'b', 'c')
NS = 1_000_000_000
SHORT_DURATION = 3.0     # s: the shortest quintic P1 -> P2 within the trajectory node's limits
SIMULATOR_DELAY = 0.25   # s: the simulated time lags the clock so, to absorb CPU starvation


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog='demo', description='The paper\'s move through trajectory_node -> dynamics_node '
        '-> simulator_node (three processes), with and without feedforward: peak forces, '
        'tracking errors, PNG plots and a CSV.',
        epilog=__doc__.split('\n\n', 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--params-file', help='ROS 2 params file (default: the package\'s '
                        'config/isoglide_t3.yaml)')
    parser.add_argument('--output', default='out', help='folder of the plots, CSV and node '
                        'logs (default: out)')
    parser.add_argument('--duration', type=float, default=DURATION,
                        help=f'duration of the move [s] (default: the paper\'s {DURATION:g})')
    parser.add_argument('--short', action='store_const', dest='duration',
                        const=SHORT_DURATION, help=f'a {SHORT_DURATION:g} s move (for tests)')
    parser.add_argument('--hold', type=float, default=1.0,
                        help='time at P1 before the goal, to settle [s] (default 1)')
    parser.add_argument('--settle', type=float, default=0.5,
                        help='time recorded after the move [s] (default 0.5)')
    parser.add_argument('--nodes', choices=('auto', 'installed', 'build', 'source'),
                        default='auto', help='where the node executables come from '
                        '(default auto, see below)')
    parser.add_argument('--build-dir', default=str(SOURCE_TREE / 'build' / 'demo_ws'),
                        help='colcon workspace of --nodes build (default: build/demo_ws of '
                        'the source tree)')
    parser.add_argument('--domain-id', type=int, default=1 + os.getpid() % 100,
                        help='ROS_DOMAIN_ID of the demo (default: from the process id)')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='longest wait for the nodes to start or stop [s] (default 30)')
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.hold >= 0 and args.settle >= 0):
        parser.error('--duration must be > 0, --hold and --settle >= 0')
    return args


class DemoError(RuntimeError):
    """The demo cannot go on; the message says why."""


# --- the node executables ------------------------------------------------------------------


class Executables:
    """How to start each node: argv prefixes, the params file, the environment."""

    def __init__(self, how, commands, params_file, env):
        self.how, self.commands, self.params_file, self.env = how, commands, params_file, env


def find_executables(args, progress):
    mode = args.nodes
    if mode in ('auto', 'installed'):
        prefix = _installed_prefix()
        if prefix is not None:
            return _installed(prefix, os.environ.copy(), f'installed executables in {prefix}')
        if mode == 'installed':
            raise DemoError(f'{PACKAGE} is not installed where ament_index looks '
                            '(source a colcon install, or use --nodes build or source)')
    in_source = (SOURCE_TREE / 'package.xml').is_file() and (SOURCE_TREE / 'setup.py').is_file()
    if mode == 'build' or (mode == 'auto' and in_source and _has_colcon()):
        if not in_source:
            raise DemoError(f'--nodes build: no source tree at {SOURCE_TREE}')
        return _build(Path(args.build_dir).resolve(), progress)
    if not in_source:
        raise DemoError(f'--nodes source: no source tree at {SOURCE_TREE}')
    env = os.environ.copy()
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(SOURCE_TREE), env.get('PYTHONPATH')]))
    commands = {n: [sys.executable, '-m', f'{PACKAGE}.nodes.{n}'] for n in NODES}
    return Executables(f'python -m from {SOURCE_TREE}', commands,
                       str(SOURCE_TREE / 'config' / 'isoglide_t3.yaml'), env)


def _installed_prefix():
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return Path(get_package_prefix(PACKAGE))
    except (PackageNotFoundError, ValueError, OSError):   # OSError: no AMENT_PREFIX_PATH
        return None


def _installed(prefix, env, how):
    commands = {n: [str(prefix / 'lib' / PACKAGE / n)] for n in NODES}
    missing = [c[0] for c in commands.values() if not os.access(c[0], os.X_OK)]
    if missing:
        raise DemoError(f'not installed: {", ".join(missing)}')
    params = prefix / 'share' / PACKAGE / 'config' / 'isoglide_t3.yaml'
    return Executables(how, commands, str(params), env)


def _has_colcon():
    import importlib.util
    return importlib.util.find_spec('colcon_core') is not None


def _build(root, progress):
    """colcon build of the source tree into `root`; its install's executables."""
    progress(f'building {PACKAGE} with colcon into {root} ...')
    root.mkdir(parents=True, exist_ok=True)
    (root / 'COLCON_IGNORE').touch()   # never a package to the source tree's colcon
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('COLCON_', 'AMENT_')) and k not in ('PYTHONPATH',
                                                                    'CMAKE_PREFIX_PATH')}
    env['COLCON_HOME'] = str(root / 'colcon_home')
    cmd = [sys.executable, '-m', 'colcon', '--log-base', str(root / 'log'), 'build',
           '--base-paths', str(SOURCE_TREE), '--build-base', str(root / 'build'),
           '--install-base', str(root / 'install')]
    result = subprocess.run(cmd, cwd=root, env=env, text=True, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=300)
    (root / 'colcon_output.txt').write_text(result.stdout)
    if result.returncode != 0:
        raise DemoError(f'colcon build failed ({result.returncode}):\n{result.stdout[-3000:]}')
    prefix = root / 'install' / PACKAGE
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(filter(None, [
        str(prefix), os.environ.get('AMENT_PREFIX_PATH')]))
    env['PYTHONPATH'] = str(prefix / 'lib' / version / 'site-packages')
    env.pop('COLCON_HOME')
    return _installed(prefix, env, f'installed executables of a colcon build in {prefix}')


# --- the three processes -------------------------------------------------------------------


class Pipeline:
    """The three nodes as processes in sessions of their own, output to log files."""

    def __init__(self, executables, args, run_name, feedforward, env):
        self.processes = {}
        self.logs = {}
        common = ['--ros-args', '--params-file', executables.params_file]
        extra = {'simulator_node': ['-p', f'feedforward:={str(feedforward).lower()}',
                                    '-p', f'delay:={SIMULATOR_DELAY}'],
                 'dynamics_node': [],
                 'trajectory_node': ['-p', 'goals:=[]', '-p', f'duration:={args.duration}']}
        logs = Path(args.output) / 'logs'
        logs.mkdir(parents=True, exist_ok=True)
        for name in NODES:
            path = logs / f'{run_name}_{name}.log'
            self.logs[name] = path
            with open(path, 'w', encoding='utf-8') as log:
                self.processes[name] = subprocess.Popen(
                    executables.commands[name] + common + extra[name], env=env,
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                    start_new_session=True)

    def dead(self):
        """Names of nodes that have exited."""
        return [n for n, p in self.processes.items() if p.poll() is not None]

    def stop(self, timeout):
        """SIGINT each process group, SIGKILL what is left after `timeout`; {name: code}."""
        for process in self.processes.values():
            if process.poll() is None:
                _signal(process, signal.SIGINT)
        deadline = time.monotonic() + timeout
        codes = {}
        for name, process in self.processes.items():
            try:
                codes[name] = process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal(process, signal.SIGKILL)
                codes[name] = f'killed (no exit within {timeout:g} s of SIGINT)'
                process.wait()
        return codes

    def tail(self, name, lines=15):
        text = self.logs[name].read_text(errors='replace').splitlines()
        return '\n'.join(text[-lines:])


def _signal(process, sig):
    try:
        os.killpg(process.pid, sig)
    except ProcessLookupError:
        pass


# --- recording -----------------------------------------------------------------------------


class Recording:
    """What one run heard: stamped arrays per topic and the trajectory node's status."""

    def __init__(self):
        self.setpoints = []      # (stamp ns, q, qd, qdd)
        self.feedforward = []    # (stamp ns, effort)
        self.states = []         # (stamp ns, q, qd, effort)
        self.status = []         # DiagnosticStatus of trajectory_node

    def arrays(self, topic):
        rows = getattr(self, topic)
        if not rows:
            return np.zeros(0), ()
        t = np.array([r[0] for r in rows], dtype=np.int64)
        return t, tuple(np.array([r[k] for r in rows]) for k in range(1, len(rows[0])))


def make_recorder(context, recording, names):
    """An rclpy node filling `recording`, and its joint_goal publisher."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from isoglide_ros.nodes.convert import duration_ns, stamp_ns

    node = Node('demo_recorder', context=context)
    deep = QoSProfile(depth=1000)
    names = list(names)

    def same_names(topic, got):   # the package's nodes publish in joint_names order
        if list(got) != names:
            raise DemoError(f'{topic}: joints {list(got)}, expected {names}')

    # the callbacks only store: 1500 messages a second on a loaded machine
    def on_setpoint(msg):
        if not recording.setpoints:
            same_names('joint_setpoints_full', msg.joint_names)
        p = msg.points[0]
        recording.setpoints.append((stamp_ns(msg.header.stamp) + duration_ns(p.time_from_start),
                                    tuple(p.positions), tuple(p.velocities),
                                    tuple(p.accelerations)))

    def on_feedforward(msg):
        if not recording.feedforward:
            same_names('joint_feedforward', msg.name)
        recording.feedforward.append((stamp_ns(msg.header.stamp), tuple(msg.effort)))

    def on_state(msg):
        if not recording.states:
            same_names('joint_states', msg.name)
        recording.states.append((stamp_ns(msg.header.stamp), tuple(msg.position),
                                 tuple(msg.velocity), tuple(msg.effort)))

    node.create_subscription(JointTrajectory, 'joint_setpoints_full', on_setpoint, deep)
    node.create_subscription(JointState, 'joint_feedforward', on_feedforward, deep)
    node.create_subscription(JointState, 'joint_states', on_state, deep)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DiagnosticStatus, 'trajectory_node/status',
                             recording.status.append, latched)
    goal = node.create_publisher(JointState, 'joint_goal', 10)
    return node, goal


def status_value(status, key):
    return next((kv.value for kv in status.values if kv.key == key), '')


def run_once(executables, args, index, feedforward, progress):
    """One run of the move; returns (Recording, move start ns, move end ns)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from isoglide_ros.nodes.convert import joint_state
    from isoglide_ros.params import RobotParams

    label = f'run {index}/2 (feedforward {"on" if feedforward else "off"})'
    names = RobotParams.from_yaml(executables.params_file).joint_names
    recording = Recording()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    node, goal_pub = make_recorder(context, recording, names)
    executor.add_node(node)
    pipeline = Pipeline(executables, args, f'run{index}_{"ff" if feedforward else "pd"}',
                        feedforward, executables.env)
    last_report = [0.0]

    def spin_until(predicate, timeout, doing):
        """Spin until predicate(); `doing` is a text, or a function giving one."""
        deadline = time.monotonic() + timeout
        while not predicate():
            what = doing() if callable(doing) else doing
            dead = pipeline.dead()
            if dead:
                raise DemoError(f'{label}: {dead[0]} exited while {what}:\n'
                                f'{pipeline.tail(dead[0])}')
            if time.monotonic() > deadline:
                raise DemoError(f'{label}: timed out after {timeout:g} s {what}')
            executor.spin_once(timeout_sec=0.02)
            if time.monotonic() - last_report[0] >= 1.0:
                last_report[0] = time.monotonic()
                progress(f'{label}: {what} ({len(recording.setpoints)} setpoints, '
                         f'{len(recording.feedforward)} forces, '
                         f'{len(recording.states)} joint_states)')

    try:
        spin_until(lambda: (len(recording.feedforward) >= 10 and len(recording.states) >= 10
                            and recording.status and goal_pub.get_subscription_count() > 0),
                   args.timeout, 'waiting for the nodes')
        hold_until = time.monotonic() + args.hold
        spin_until(lambda: time.monotonic() >= hold_until, args.hold + 5, 'holding P1')
        goal_pub.publish(joint_state(names, 0, position=P2))
        spin_until(lambda: recording.status[-1].message in ('moving', 'refused'), 10.0,
                   'sending the goal')
        status = recording.status[-1]
        if status.message == 'refused':
            raise DemoError(f'{label}: trajectory_node refused the goal: '
                            f'{status_value(status, "reason")}')
        start = int(status_value(status, 'start_time'))
        end = start + int(round(float(status_value(status, 'duration')) * NS))
        until = end + int(args.settle * NS)

        def recorded(t_ns):
            return recording.states and recording.states[-1][0] >= t_ns

        def moving():
            done = (recording.states[-1][0] - start) / NS if recording.states else 0.0
            return f'moving, t = {min(max(done, 0.0), args.duration):4.1f} / {args.duration:g} s'

        spin_until(lambda: recorded(until), args.duration + args.settle + args.timeout, moving)
    finally:
        codes = pipeline.stop(args.timeout)
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    bad = {n: c for n, c in codes.items() if c != 0}
    if bad:
        name = next(iter(bad))
        raise DemoError(f'{label}: {name} did not stop cleanly ({bad[name]}):\n'
                        f'{pipeline.tail(name)}')
    progress(f'{label}: done, nodes stopped cleanly')
    return recording, start, end


# --- analysis and output -------------------------------------------------------------------


class Run:
    """One run cut to the move window [start, end + settle], times in s from the start."""

    def __init__(self, recording, start, end, settle):
        until = end + int(settle * NS)
        self.duration = (end - start) / NS

        def window(topic):
            t, values = recording.arrays(topic)
            keep = (t >= start) & (t <= until)
            return ((t[keep] - start) / NS,) + tuple(v[keep] for v in values)

        self.t_sp, self.q_sp, self.qd_sp, self.qdd_sp = window('setpoints')
        self.t_ff, self.force_ff = window('feedforward')
        self.t_js, self.q_js, self.qd_js, self.force_js = window('states')
        if len(self.t_sp) < 10 or len(self.t_js) < 10 or len(self.t_ff) < 10:
            raise DemoError(f'too few messages in the move: {len(self.t_sp)} setpoints, '
                            f'{len(self.t_ff)} forces, {len(self.t_js)} joint_states')
        # all setpoints (not only the window) to interpolate the planned q at each state
        t_all, (q_all, _, _) = recording.arrays('setpoints')
        planned = np.column_stack([np.interp(self.t_js, (t_all - start) / NS, q_all[:, k])
                                   for k in range(3)])
        self.error = self.q_js - planned                         # m
        steps = np.diff(self.t_sp)
        period = np.median(steps)
        self.missing_setpoints = int(np.sum(np.round(steps / period) - 1))

    def error_at(self, t):
        return np.column_stack([np.interp(t, self.t_js, self.error[:, k]) for k in range(3)])


def print_table(runs, executables, args, wall):
    ff, pd = runs
    print(f'\nIsoglide T3 closed loop: trajectory_node -> dynamics_node -> simulator_node, '
          f'three processes\n({executables.how}; params {executables.params_file})')
    print(f'move P1 {list(P1)} -> P2 {list(P2)} m, quintic {ff.duration:g} s; simulator: RK4 '
          'of the direct dynamics, PD + feedforward drive\n')
    levels = force_levels(ff.force_ff)
    paper_note = '' if abs(ff.duration - DURATION) < 1e-9 else \
        f' (the paper\'s are for {DURATION:g} s)'
    print(f'{"peak forces (joint_feedforward)":<32} {"pipeline [N]":>12} {"paper [N]":>10} '
          f'{"diff":>7}{paper_note}')
    for name, value in levels.items():
        paper = PAPER_LEVELS[name]
        print(f'{name:<32} {value:12.2f} {paper:10.1f} {100 * (value - paper) / paper:+6.1f}%')
    print(f'\n{"tracking error |q - q_setpoint| [mm]":<36} {"q_a":>9} {"q_b":>9} {"q_c":>9}')
    for label, run in (('feedforward + PD', ff), ('PD alone', pd)):
        for stat, values in (('max', np.max(np.abs(run.error), axis=0)),
                             ('rms', np.sqrt(np.mean(run.error ** 2, axis=0)))):
            name = label if stat == 'max' else ''
            print(f'{name:<26} {stat:>9} ' + ' '.join(f'{1e3 * v:9.4f}' for v in values))
    ratio = np.max(np.abs(pd.error)) / max(np.max(np.abs(ff.error)), 1e-300)
    print(f'\nthe feedforward cuts the largest error {ratio:,.0f} times')
    for label, run in (('feedforward', ff), ('PD alone', pd)):
        print(f'{label}: {len(run.t_sp)} setpoints ({run.missing_setpoints} missing), '
              f'{len(run.t_ff)} forces, {len(run.t_js)} joint_states in the move window')
    print(f'wall time {wall:.1f} s')


def write_outputs(runs, output):
    """The PNGs and the CSV; returns their paths."""
    from isoglide_ros.plots import plot_profiles

    ff, pd = runs
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    profiles = out / 'demo_profiles.png'
    force = np.column_stack([np.interp(ff.t_sp, ff.t_ff, ff.force_ff[:, k]) for k in range(3)])
    plot_profiles(str(profiles), ff.t_sp, ff.q_sp, ff.qd_sp, ff.qdd_sp, force,
                  'Isoglide T3 pipeline: setpoints (Fig. 4) and joint_feedforward forces '
                  '(Figs. 5-7)', reference=PAPER_LEVELS)
    tracking = out / 'demo_tracking.png'
    _plot_tracking(str(tracking), ff, pd)
    csv = out / 'demo.csv'
    columns = [ff.t_sp, ff.q_sp, ff.qd_sp, ff.qdd_sp, force,
               np.column_stack([np.interp(ff.t_sp, ff.t_js, ff.force_js[:, k])
                                for k in range(3)]),
               ff.error_at(ff.t_sp), pd.error_at(ff.t_sp)]
    header = (['t [s]'] + [f'q_{j} [m]' for j in AXES] + [f'qd_{j} [m/s]' for j in AXES]
              + [f'qdd_{j} [m/s^2]' for j in AXES] + [f'F_A{j} feedforward [N]' for j in AXES]
              + [f'F_A{j} applied [N]' for j in AXES]
              + [f'error_{j} with feedforward [m]' for j in AXES]
              + [f'error_{j} PD alone [m]' for j in AXES])
    np.savetxt(csv, np.column_stack(columns), delimiter=',', header=','.join(header),
               comments='', fmt='%.9g')
    return profiles, tracking, csv


def _plot_tracking(path, ff, pd):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for k, (ax, joint) in enumerate(zip(axes, AXES)):
        ax.semilogy(pd.t_js, np.abs(pd.error[:, k]) * 1e3, color='C3', label='PD alone')
        ax.semilogy(ff.t_js, np.abs(ff.error[:, k]) * 1e3, color='C0',
                    label='feedforward + PD')
        ax.set(xlabel='t [s]', ylabel=f'|q_{joint} - setpoint| [mm]',
               title=f'tracking error, axis {joint}')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend()
    fig.suptitle('Isoglide T3 pipeline: tracking error with and without feedforward')
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    began = time.monotonic()

    def progress(text):
        print(f'[demo {time.monotonic() - began:5.1f} s] {text}', file=sys.stderr, flush=True)

    os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    try:
        executables = find_executables(args, progress)
        if args.params_file:
            executables.params_file = str(Path(args.params_file).resolve())
        executables.env.update(ROS_DOMAIN_ID=str(args.domain_id),
                               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        executables.env.pop('ROS_LOCALHOST_ONLY', None)
        progress(f'nodes: {executables.how}; ROS_DOMAIN_ID={args.domain_id}')
        runs = []
        for index, feedforward in ((1, True), (2, False)):
            recording, start, end = run_once(executables, args, index, feedforward, progress)
            runs.append(Run(recording, start, end, args.settle))
        paths = write_outputs(runs, args.output)
    except (DemoError, ValueError) as error:
        print(f'demo: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
        return 130
    print_table(runs, executables, args, time.monotonic() - began)
    print('\nfiles:')
    for path, what in zip(paths, ('q, qd, qdd (Fig. 4); F_Aa, F_Ab, F_Ac (Figs. 5-7)',
                                  'tracking error with and without feedforward',
                                  'all of it, sampled at the setpoints')):
        print(f'  {path}  {what}')
    print(f'  {Path(args.output) / "logs"}/  the nodes\' output')
    return 0


if __name__ == '__main__':
    sys.exit(main())
