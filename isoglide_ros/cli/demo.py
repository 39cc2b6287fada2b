"""`make demo` / `ros2 run isoglide_ros demo`: the whole chain on a simulated robot.

trajectory_node, dynamics_node and simulator_node run as three processes (the installed
executables, with the package's config/isoglide_t3.yaml) for each move of the demo; a
recorder takes joint_setpoints_full, joint_feedforward and joint_states. The demo is a
sequence of acts (--acts):
  paper         the paper's move P1 -> P2 as a joint_goal, twice: with the feedforward, and
                with the PD alone (simulator parameter feedforward:=false); the peak forces
                beside the paper's levels, the tracking errors, PNG plots and a CSV.
  time_optimal  the same path on the ball-screw robot (config/isoglide_t3_ballscrew.yaml:
                400 W servos on 10 mm screws) as fast as its motors allow (generator
                time_optimal within the peak torque, the rotor inertia and the screws'
                efficiencies; the trajectory node publishing the feedforward itself, the
                simulator driven through the same screws), beside the shortest quintic
                within the same ratings; the slider forces and the motor torques plotted
                with the rated and the peak torque.
  tuning        the simulator plays a real robot off the nominal file (payload, friction);
                an excitation is played and recorded (record); the paper's path with the
                nominal file, recorded too, is the held-out run: identify writes
                identified.yaml from the excitation and validates it on that other move;
                then the paper's path with the identified file and the PD alone, tracking
                errors side by side.

Where the executables come from (--nodes):
  installed  the package found by ament_index (a sourced colcon install, `ros2 run`);
  build      `colcon build` of this source tree into --build-dir (a few seconds), then its
             installed executables;
  source     `python -m isoglide_ros.nodes.<node>` from this source tree;
  auto       (default) installed if found, else build if run from a source tree with
             colcon, else source; a pip install (no source tree) runs the modules of the
             installed package with the parameter file pip installed.
The nodes run on this machine only, on ROS domain --domain-id, else the ROS_DOMAIN_ID set
in the environment (so that `ros2 topic echo /joint_states` beside the demo sees them), else
one of their own; the first progress line names it.
"""

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from isoglide_ros.cli import demo_report
from isoglide_ros.constants import NS_PER_S
from isoglide_ros.tools.executables import (
    DEFAULT_BUILD_DIR, MODES, NODES, Executables, find_executables)
from isoglide_ros.tools.process_graph import (GraphError, NodeGraph, claim_domain,
                                              use_local_domain)
from isoglide_ros.model.paper import DURATION, P1, P2

SHORT_DURATION = 3.0     # s: the shortest quintic P1 -> P2 within the trajectory node's limits
SIMULATOR_DELAY = 0.25   # s: the simulated time lags the clock so, to absorb CPU starvation
# every move of the demo: the goal comes from the demo, the simulator absorbs starvation
# and reports its counts often enough to be read right after a move
# The trajectory node supervises with its defaults but for two: this 2-core machine stalls a
# process for up to 0.3 s now and then (a stalled move is played again), and the
# time-optimal act runs at the drives' peak, where the PD has no headroom (7-17 mm).
NODE_OVERRIDES: dict[str, dict[str, Any]] = {
    'simulator_node': {'delay': SIMULATOR_DELAY, 'diagnostics_period': 0.2},
    'dynamics_node': {},
    'trajectory_node': {'state_timeout': 1.0, 'path_tolerance': 0.05}}
# the PD alone sags under gravity by design: its runs are not supervised
UNSUPERVISED = {'path_tolerance': 0.0, 'goal_tolerance': 0.0}
START = (0.76, 0.86, 0.84)   # m: where the robot stands before act 1 (not P1)
APPROACH_TIME = 2.5          # s: from START to P1, a one-point joint_trajectory goal


MOVE_ATTEMPTS = 3   # a move the machine held up is played again
SIMULATOR_STATUS = 'isoglide_ros: simulator_node'   # its /diagnostics name
# the simulator's counts of a held-up pipeline: a command that came after its time, a
# simulation step taken late, a command lost in its queue
DISTURBANCES = ('late_commands', 'slipped_steps', 'queue_drops')
# s: a longer gap between two forces of a move (a stalled process: the trajectory node
# skipped ticks, the dynamics node served only the newest setpoints) held the simulator's
# command that long (the stream's period is 2 ms)
MAX_COMMAND_GAP = 0.02


class DemoError(RuntimeError):
    """The demo cannot go on; the message says why."""


class Demo:
    """What the acts share: the options, the executables, the ROS domain, the progress
    line, the robot's joint names."""

    def __init__(self, args: argparse.Namespace, executables: Executables,
                 progress: Callable[[str], None]) -> None:
        from isoglide_ros.model.params import RobotParams
        self.args, self.executables, self.progress = args, executables, progress
        self.params_file = (str(Path(args.params_file).resolve()) if args.params_file
                            else executables.params_file)
        self.output = Path(args.output)
        self.output.mkdir(parents=True, exist_ok=True)   # any act may write first
        self.domain_id = args.domain_id
        self.joint_names = RobotParams.from_yaml(self.params_file).joint_names


class ActResult:
    """What an act leaves: report() prints its tables; files are (path, what) pairs."""

    def __init__(self, report: Callable[[], None], files: list[tuple[Path, str]]) -> None:
        self.report, self.files = report, files


# --- one move on the three nodes -------------------------------------------------------------


def run_move(demo: Demo, label: str, log_name: str, goal: Any,
             overrides: Mapping[str, Mapping[str, Any]] | None = None,
             nodes: Sequence[str] = NODES, params_file: str | None = None,
             bag: Path | None = None, hold: float | None = None,
             attempts: int = MOVE_ATTEMPTS, approach: Any = None,
             during: Callable[[Any, int, list], None] | None = None
             ) -> tuple['Recording', int, int]:
    """One move on a fresh graph of the nodes: start them, hold `--hold` s, send `goal`,
    record until `--settle` s after the move's planned end, stop them.

    A move that the machine held up is played again, at most `attempts` times in all, and
    the progress says so: its tracking errors would be the stall's, not the feedforward's.
    Held up: the simulator counted a command late beyond its `delay`, a step slipped or a
    command lost, or two forces of the move are more than MAX_COMMAND_GAP apart (the
    simulator held one command over the gap). The logs of a replay are
    <log_name>_again<k>_*.

    Args:
        demo: the Demo.
        label: the run's name in the progress lines and the errors.
        log_name: start of its log files' names (in <output>/logs).
        goal: q [m], shape (3,), sent as a joint_goal; or a trajectory_msgs/JointTrajectory,
            sent as a joint_trajectory goal.
        overrides: {node: {parameter: value}} on top of NODE_OVERRIDES.
        nodes: which of the package's nodes run (without dynamics_node the trajectory node
            publishes the feedforward itself: publish_feedforward).
        params_file: the nodes' parameter file (default the demo's).
        bag: also run the package's `record` on /joint_states into this new bag folder,
            from before the goal to the end.
        hold: time at P1 before the goal [s] (default --hold).
        attempts: how many times a held-up move is played at most.
        approach: q [m] reached first from where the robot stands (the trajectory node
            starts from the measured state), in APPROACH_TIME (a joint_trajectory goal of
            one point, joined from the current state as JTC does); the move starts once it
            arrived there.
        during: during(recorder, move start [ns], the ~/status messages so far) is called at
            each step of the move (a disturbance to send).

    Returns:
        (Recording, move start [ns], move planned end [ns]).

    Raises:
        DemoError: a node died, refused the goal, did not stop cleanly, or a wait timed out.
    """
    for attempt in range(1, attempts + 1):
        if bag is not None and bag.exists():
            import shutil
            shutil.rmtree(bag)
        name = log_name if attempt == 1 else f'{log_name}_again{attempt - 1}'
        recording, start, end, disturbed = _play_move(demo, label, name, goal, overrides,
                                                      nodes, params_file, bag, hold,
                                                      approach, during)
        what = [f'{n} {k.replace("_", " ")} at the simulator' for k, n in disturbed.items()]
        t, _ = recording.arrays('feedforward')
        t = t[(t >= start) & (t <= end + int(demo.args.settle * NS_PER_S))]
        gap = np.max(np.diff(t)) / NS_PER_S if len(t) > 1 else math.inf
        if gap > MAX_COMMAND_GAP:
            what.append(f'{gap * 1e3:.0f} ms without a force')
        aborted = [s for s in recording.statuses if s.message == 'aborted']
        if aborted and during is None:   # starved, the robot did not follow
            what.append(f'aborted: {status_value(aborted[-1], "reason")}')
        if not what:
            break
        if attempt == attempts:
            demo.progress(f'{label}: held up ({", ".join(what)}); kept as it is')
        else:
            demo.progress(f'{label}: held up ({", ".join(what)}: a process stalled), '
                          'playing it again')
    return recording, start, end


def one_point_trajectory(names: Sequence[str], q: Any, seconds: float) -> Any:
    """A JointTrajectory to q at rest, `seconds` after the current setpoint (stamp 0)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    sec, nanosec = divmod(int(round(seconds * NS_PER_S)), NS_PER_S)
    zero = [0.0] * len(names)
    return JointTrajectory(joint_names=list(names), points=[JointTrajectoryPoint(
        positions=[float(v) for v in q], velocities=zero, accelerations=zero,
        time_from_start=Duration(sec=sec, nanosec=nanosec))])


def _play_move(demo: Demo, label: str, log_name: str, goal: Any,
               overrides: Mapping[str, Mapping[str, Any]] | None, nodes: Sequence[str],
               params_file: str | None, bag: Path | None, hold: float | None,
               approach: Any = None, during: Callable[[Any, int, list], None] | None = None
               ) -> tuple['Recording', int, int, dict[str, int]]:
    """run_move's one attempt; also {count: n} of DISTURBANCES that grew during the move."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from isoglide_ros.nodes.convert import joint_state, stamp_ns
    from isoglide_ros.tools.topic_recorder import Recorder

    args = demo.args
    recorder = Recorder('demo_recorder', demo.domain_id)
    tracks = {'setpoints': recorder.record('joint_setpoints_full', JointTrajectory),
              'feedforward': recorder.record('joint_feedforward', JointState),
              'states': recorder.record('joint_states', JointState)}
    status: list[Any] = []   # the trajectory node's ~/status messages
    recorder.subscribe('trajectory_node/status', DiagnosticStatus, status.append, depth=1,
                       latched=True)
    # the simulator's latest counts: (stamp [ns], {key: value})
    simulator: list[tuple[int, dict[str, str]]] = []

    def simulator_counts(array: Any) -> None:
        for item in array.status:
            if item.name == SIMULATOR_STATUS:
                simulator[:] = [(stamp_ns(array.header.stamp),
                                 {kv.key: kv.value for kv in item.values})]

    recorder.subscribe('/diagnostics', DiagnosticArray, simulator_counts)
    trajectory = not hasattr(goal, '__len__')
    goal_pub = (recorder.publisher('joint_trajectory', JointTrajectory) if trajectory
                else recorder.publisher('joint_goal', JointState))
    approach_pub = (None if approach is None else
                    recorder.publisher('joint_trajectory', JointTrajectory))
    last_report = [0.0]

    def spin_until(graph: NodeGraph, predicate: Callable[[], object], timeout: float,
                   doing: str | Callable[[], str]) -> None:
        def step() -> None:
            recorder.spin_once(timeout_sec=0.02)
            if time.monotonic() - last_report[0] >= 1.0:
                last_report[0] = time.monotonic()
                what = doing() if callable(doing) else doing
                demo.progress(f'{label}: {what} ({len(tracks["setpoints"])} setpoints, '
                              f'{len(tracks["feedforward"])} forces, '
                              f'{len(tracks["states"])} joint_states)')
        graph.wait(predicate, timeout, doing, step)

    def recorded(t_ns: int) -> bool:
        return bool(tracks['states']) and tracks['states'].stamps[-1] >= t_ns

    try:
        with NodeGraph(demo.executables, log_dir=demo.output / 'logs',
                       log_prefix=f'{log_name}_', domain_id=demo.domain_id,
                       params_file=params_file or demo.params_file,
                       stop_timeout=args.timeout) as graph:
            for name in nodes:
                graph.start(name, overrides={**NODE_OVERRIDES[name],
                                             **(overrides or {}).get(name, {})})
            if bag is not None:
                graph.start('record', args=['-o', str(bag), '/joint_states'],
                            params_file=False)
            try:
                spin_until(graph, lambda: (len(tracks['feedforward']) >= 10
                                           and len(tracks['states']) >= 10 and status
                                           and simulator
                                           and goal_pub.get_subscription_count() > 0
                                           and (approach_pub is None or
                                                approach_pub.get_subscription_count() > 0)),
                           args.timeout, 'waiting for the nodes')
                if bag is not None:
                    spin_until(graph, lambda: 'subscribed to /joint_states' in
                               graph['record'].output(), args.timeout, 'starting record')
                hold = args.hold if hold is None else hold
                if approach_pub is not None:   # from where it stands to the move's start
                    approach_pub.publish(one_point_trajectory(demo.joint_names, approach,
                                                              APPROACH_TIME))
                    spin_until(graph, lambda: status[-1].message == 'moving', 10.0,
                               'sending the approach goal')
                    spin_until(graph, lambda: status[-1].message == 'arrived', args.timeout,
                               'approaching P1 from where the robot stands')
                hold_until = time.monotonic() + hold
                spin_until(graph, lambda: time.monotonic() >= hold_until, hold + 5,
                           'holding P1')
                before = simulator[-1][1]
                goal_pub.publish(goal if trajectory else
                                 joint_state(demo.joint_names, 0, position=goal))
                spin_until(graph, lambda: status[-1].message in ('moving', 'refused'), 10.0,
                           'sending the goal')
                if status[-1].message == 'refused':
                    raise DemoError(f'{label}: trajectory_node refused the goal: '
                                    f'{status_value(status[-1], "reason")}')
                start = int(status_value(status[-1], 'start_time'))
                duration = float(status_value(status[-1], 'duration'))
                end = start + int(round(duration * NS_PER_S))

                def moving() -> str:
                    done = (tracks['states'].stamps[-1] - start) / NS_PER_S if tracks['states'] \
                        else 0.0
                    return f'moving, t = {min(max(done, 0.0), duration):4.1f} / {duration:g} s'

                def step_move() -> bool:
                    if during is not None:
                        during(recorder, start, status)
                    return recorded(end + int(args.settle * NS_PER_S))

                spin_until(graph, step_move, duration + args.settle + args.timeout, moving)
                recorded_at = time.time_ns()
                spin_until(graph, lambda: simulator[-1][0] >= recorded_at, args.timeout,
                           'reading the simulator\'s counts')
                after = simulator[-1][1]
            except GraphError as error:
                raise DemoError(f'{label}: {error}') from error
            codes = graph.stop()
            for name, code in codes.items():
                if code != 0:
                    raise DemoError(f'{label}: {name} did not stop cleanly '
                                    f'({graph[name].exit_text()}):\n{graph[name].tail()}')
    finally:
        recorder.close()
    demo.progress(f'{label}: done, nodes stopped cleanly')
    disturbed = {k: int(after[k]) - int(before[k]) for k in DISTURBANCES
                 if int(after[k]) > int(before[k])}
    recording = Recording(tracks, demo.joint_names)
    recording.statuses = list(status)   # the trajectory node's ~/status, in order
    return recording, start, end, disturbed


def status_value(status: Any, key: str) -> str:
    """The value of `key` in a diagnostic_msgs/DiagnosticStatus ('' if absent)."""
    return next((kv.value for kv in status.values if kv.key == key), '')


class Recording:
    """What one run heard, as arrays: per topic the stamps [ns] and the values."""

    def __init__(self, tracks: Mapping[str, Any], names: Sequence[str]) -> None:
        from isoglide_ros.nodes.convert import duration_ns, stamp_ns

        names = list(names)

        # the nodes publish in joint_names order
        def checked(topic: str, messages: list[Any],
                    joints: Callable[[Any], Sequence[str]]) -> list[Any]:
            for msg in messages:
                if list(joints(msg)) != names:
                    raise DemoError(f'{topic}: joints {list(joints(msg))}, expected {names}')
            return messages

        self.statuses: list[Any] = []
        self._rows: dict[str, list[tuple[Any, ...]]] = {'setpoints': [], 'feedforward': [],
                                                        'states': []}
        for msg in checked('joint_setpoints_full', tracks['setpoints'].messages(),
                           lambda m: m.joint_names):
            p = msg.points[0]
            self._rows['setpoints'].append((
                stamp_ns(msg.header.stamp) + duration_ns(p.time_from_start),
                tuple(p.positions), tuple(p.velocities), tuple(p.accelerations)))
        for msg in checked('joint_feedforward', tracks['feedforward'].messages(),
                           lambda m: m.name):
            self._rows['feedforward'].append((stamp_ns(msg.header.stamp), tuple(msg.effort)))
        for msg in checked('joint_states', tracks['states'].messages(), lambda m: m.name):
            self._rows['states'].append((stamp_ns(msg.header.stamp), tuple(msg.position),
                                         tuple(msg.velocity), tuple(msg.effort)))

    def arrays(self, topic: str) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """(stamps [ns] (N,), (values (N, 3), ...)) of 'setpoints' (q, qd, qdd),
        'feedforward' (F) or 'states' (q, qd, F)."""
        rows = self._rows[topic]
        if not rows:
            return np.zeros(0), ()
        t = np.array([r[0] for r in rows], dtype=np.int64)
        return t, tuple(np.array([r[k] for r in rows]) for k in range(1, len(rows[0])))


# --- the acts --------------------------------------------------------------------------------


def act_paper_move(demo: Demo) -> ActResult:
    """Act 1: the paper's move P1 -> P2, with the feedforward and with the PD alone."""
    runs = []
    for index, feedforward in ((1, True), (2, False)):
        label = f'run {index}/2 (feedforward {"on" if feedforward else "off"})'
        overrides: dict[str, dict[str, Any]] = {
            'simulator_node': {'feedforward': feedforward},
            'trajectory_node': {'duration': demo.args.duration}}
        if feedforward:   # the robot stands elsewhere: the stream starts there, goes to P1
            overrides['simulator_node']['initial_position'] = list(START)
        else:
            overrides['trajectory_node'].update(UNSUPERVISED)
        log_name = f'run{index}_{"ff" if feedforward else "pd"}'
        recording, start, end = run_move(demo, label, log_name, P2, overrides,
                                         approach=P1 if feedforward else None)
        runs.append(demo_report.MoveRun(recording, start, end, demo.args.settle))
    files = demo_report.write_paper_outputs(runs, demo.output)
    return ActResult(lambda: demo_report.print_paper_table(runs), files)


BALLSCREW_FILE = 'isoglide_t3_ballscrew.yaml'   # beside the demo's parameter file
FAST = {'max_velocity': [5.0] * 3, 'max_acceleration': [100.0] * 3}   # the drives decide
STIFF_PD = {'kp': [20000.0] * 3, 'kd': [2000.0] * 3}   # N/m, N*s/m joint-side: 10x the default


def ballscrew_file(demo: Demo) -> str:
    """Act 2's robot: --params-file if it has a transmission, else the ball-screw file
    shipped beside the demo's parameter file."""
    from isoglide_ros.model.params import RobotParams
    if RobotParams.from_yaml(demo.params_file).transmissions is not None:
        return demo.params_file
    return str(Path(demo.executables.params_file).parent / BALLSCREW_FILE)


def act_time_optimal(demo: Demo) -> ActResult:
    """Act 2: the paper's path on the ball-screw robot as fast as its motors allow
    (generator time_optimal: the peak torque, the rotor inertia and the efficiencies in its
    constraints), the trajectory node publishing the feedforward itself (exact q-ddot, no
    dynamics node), the simulator driven through the same transmission with STIFF_PD (a
    servo's position loop on a screw: the rotors add 39.5 kg per axis); beside the
    shortest quintic within the same ratings."""
    from isoglide_ros.planning.feedforward import shortest_quintic
    from isoglide_ros.model.params import RobotParams

    params_file = ballscrew_file(demo)
    overrides: dict[str, dict[str, Any]] = {
        'trajectory_node': {'generator': 'time_optimal', 'publish_feedforward': True, **FAST},
        'simulator_node': STIFF_PD}
    recording, start, end = run_move(demo, 'time-optimal move', 'time_optimal', P2, overrides,
                                     nodes=('simulator_node', 'trajectory_node'),
                                     params_file=params_file)
    run = demo_report.MoveRun(recording, start, end, demo.args.settle)
    params = RobotParams.from_yaml(params_file)
    quintic = shortest_quintic(params, np.array(P1), np.array(P2))
    files = demo_report.write_time_optimal_outputs(run, params, demo.output)
    return ActResult(lambda: demo_report.print_time_optimal_table(run, quintic, params,
                                                                  params_file), files)


TUNING_FILE = 'tuning_demo.yaml'   # the nominal robot, and a simulator_node section: the real
TUNING_MOVE = 2.5   # s: the paper's path, the tuning act's check move (0.19 of 0.2 m/s)
CHECK_HOLD = 0.5    # s at P1 before each check move (the demo's 90 s budget)
EXCITATION: dict[str, Any] = {'period': 10.0, 'periods': 1}   # s: 10 s identify it to 0.03 N here
SHORT_EXCITATION: dict[str, Any] = {'period': 6.0, 'periods': 1}   # --short (tests)


def act_tuning(demo: Demo) -> ActResult:
    """Act 3: tune the parameter file from the robot's own log. The simulator plays a real
    robot off the nominal file (payload, masses, friction, noisy drives); the trajectory node
    plays an excitation and `record` logs joint_states; the paper's path with the nominal
    file is recorded too, a second, different move: `identify` fits the excitation, writes
    identified.yaml and validates it on that held-out move; then the paper's path with the
    identified file, and the PD alone."""
    import yaml
    from trajectory_msgs.msg import JointTrajectory

    from isoglide_ros.cli.excitation import make_excitation
    from isoglide_ros.cli.identify import run_identification
    from isoglide_ros.nodes.convert import fill_message
    from isoglide_ros.model.params import RobotParams

    nominal_file = str(Path(demo.params_file).with_name(TUNING_FILE))
    out = demo.output
    excitation_file, bag = out / 'excitation.yaml', out / 'tuning_run'
    held_out = out / 'tuning_check'
    identified = out / 'identified.yaml'
    demo.progress('tuning: designing the excitation ...')
    short = demo.args.duration == SHORT_DURATION
    excitation, condition, _ = make_excitation(RobotParams.from_yaml(nominal_file),
                                               str(excitation_file), start=P1,
                                               **(SHORT_EXCITATION if short else EXCITATION))
    with open(excitation_file, encoding='utf-8') as stream:
        goal = fill_message(JointTrajectory(), yaml.safe_load(stream))
    # played once: a stall changes the motion, not the data (joint_states carry the forces
    # the drives gave), so the identification is as good
    run_move(demo, 'excitation', 'tuning_excitation', goal, params_file=nominal_file, bag=bag,
             attempts=1)
    runs = {}
    checks = (('nominal', nominal_file, True), ('identified', str(identified), True),
              ('PD alone', nominal_file, False))
    identify_s = 0.0
    for key, params_file, feedforward in checks:
        if key == 'identified':
            demo.progress('tuning: identifying, validating on the held-out move ...')
            began = time.monotonic()
            result, report = run_identification(str(bag), nominal_file, str(identified),
                                                plot=str(out / 'identified_forces.png'),
                                                validate=[str(held_out)])
            identify_s = time.monotonic() - began
        overrides: dict[str, dict[str, Any]] = {
            'simulator_node': {'feedforward': feedforward},
            'trajectory_node': {'duration': TUNING_MOVE,
                                **({} if feedforward else UNSUPERVISED)}}
        recording, start, end = run_move(demo, f'check ({key})', f'tuning_{key[:2].lower()}',
                                         P2, overrides, params_file=params_file,
                                         hold=min(CHECK_HOLD, demo.args.hold),
                                         bag=held_out if key == 'nominal' else None)
        runs[key] = demo_report.MoveRun(recording, start, end, demo.args.settle)
    summary = demo_report.TuningSummary(excitation, condition, bag, result, identify_s,
                                        held_out)
    files = [(excitation_file, 'the excitation (JointTrajectory, for ros2 topic pub)'),
             (bag, 'the run recorded by record (rosbag2, MCAP): fitted'),
             (held_out, 'the paper\'s path with the nominal file, recorded by record: held '
              'out, the identified file validated on it'),
             (identified, 'the identified parameter file'),
             (out / 'identified_forces.png', 'measured vs predicted forces, nominal and '
              'identified, on the fitted and the held-out run')]
    files += demo_report.write_tuning_outputs(runs, out)
    return ActResult(lambda: demo_report.print_tuning_table(summary, runs, report), files)


def act_push(demo: Demo) -> ActResult:
    """Act 4: a push the drives cannot hold, during a move: the abort, the stop."""
    from isoglide_ros.cli.demo_safety import act_push as play
    return play(demo)


# Acts in the order they play; each takes the Demo and returns an ActResult.
ACTS = {
    'paper': act_paper_move,
    'time_optimal': act_time_optimal,
    'tuning': act_tuning,
    'push': act_push,
}


# --- main ------------------------------------------------------------------------------------


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='demo', description='The paper\'s move through trajectory_node -> dynamics_node '
        '-> simulator_node (three processes), with and without feedforward: peak forces, '
        'tracking errors, PNG plots and a CSV.',
        epilog=__doc__.split('\n\n', 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--acts', default=','.join(ACTS),
                        help=f'acts to play, comma-separated, of {", ".join(ACTS)} '
                        '(default: all, in that order)')
    parser.add_argument('--params-file', help='ROS 2 params file (default: the package\'s '
                        'config/isoglide_t3.yaml)')
    parser.add_argument('--output', default='out', help='folder of the plots, CSV and node '
                        'logs (default: out)')
    parser.add_argument('--duration', type=float, default=DURATION,
                        help=f'duration of the move [s] (default: the paper\'s {DURATION:g})')
    parser.add_argument('--short', action='store_const', dest='duration',
                        const=SHORT_DURATION, help=f'a {SHORT_DURATION:g} s paper move, a '
                        f'{SHORT_EXCITATION["period"]:g} s excitation (tests)')
    parser.add_argument('--hold', type=float, default=1.0,
                        help='time at P1 before the goal, to settle [s] (default 1)')
    parser.add_argument('--settle', type=float, default=0.5,
                        help='time recorded after the move [s] (default 0.5)')
    parser.add_argument('--nodes', choices=MODES, default='auto',
                        help='where the node executables come from (default auto, see below)')
    parser.add_argument('--build-dir', default=str(DEFAULT_BUILD_DIR),
                        help='colcon workspace of --nodes build (default: build/demo_ws of '
                        'the source tree)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID of the demo (default: ROS_DOMAIN_ID if set, else '
                        'one from the process id)')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='longest wait for the nodes to start or stop [s] (default 30)')
    args = parser.parse_args(argv)
    if not (args.duration > 0 and args.hold >= 0 and args.settle >= 0):
        parser.error('--duration must be > 0, --hold and --settle >= 0')
    args.acts = [a.strip() for a in args.acts.split(',') if a.strip()]
    unknown = [a for a in args.acts if a not in ACTS]
    if unknown or not args.acts:
        parser.error(f'--acts: unknown {unknown}, expected some of {", ".join(ACTS)}')
    return args


def demo_domain(option: int | None, env: Mapping[str, str]) -> tuple[int, str]:
    """(the ROS domain of the demo, where it comes from): --domain-id, else a set
    ROS_DOMAIN_ID (so that `ros2 topic echo` beside the demo sees it), else one of its own
    (1-100, one that no other demo or test run on this machine holds).

    Raises:
        ValueError: ROS_DOMAIN_ID is set but not a whole number.
    """
    if option is not None:
        return option, 'from --domain-id'
    value = env.get('ROS_DOMAIN_ID', '').strip()
    if value:
        try:
            return int(value), 'from the environment\'s ROS_DOMAIN_ID'
        except ValueError:
            raise ValueError(f'ROS_DOMAIN_ID={value!r} is not a domain number') from None
    return claim_domain(), ('a domain of its own: set ROS_DOMAIN_ID or --domain-id '
                                   'to watch it with ros2 topic echo')


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    began = time.monotonic()

    def progress(text: str) -> None:
        print(f'[demo {time.monotonic() - began:5.1f} s] {text}', file=sys.stderr, flush=True)

    try:
        args.domain_id, whence = demo_domain(args.domain_id, os.environ)
    except ValueError as error:
        print(f'demo: {error}', file=sys.stderr)
        return 2
    use_local_domain(args.domain_id)
    progress(f'ROS_DOMAIN_ID={args.domain_id} ({whence}), this machine only')
    try:
        executables = find_executables(args.nodes, args.build_dir, progress)
        demo = Demo(args, executables, progress)
        progress(f'nodes: {executables.how}')
        results = [ACTS[name](demo) for name in args.acts]
    except (DemoError, GraphError, ValueError) as error:
        print(f'demo: {error}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
        return 130
    demo_report.print_header(executables.how, demo.params_file)
    for result in results:
        result.report()
    print(f'wall time {time.monotonic() - began:.1f} s')
    print('\nfiles:')
    for result in results:
        for path, what in result.files:
            print(f'  {path}  {what}')
    print(f'  {demo.output / "logs"}/  the nodes\' output')
    return 0


if __name__ == '__main__':
    sys.exit(main())
