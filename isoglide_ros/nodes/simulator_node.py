"""The simulator node: a simulated Isoglide T3 driven by ``joint_feedforward`` (``ros2 run
isoglide_ros simulator_node``).

It integrates the direct dynamics under PD + feedforward drives (sim.simulator: RK4 at
``rate``), commands acting at their stamps ``delay`` behind the clock (sim.realtime), and
publishes ``joint_states`` (position, velocity, the applied, saturated drive force as
effort, as joint_state_broadcaster does) at ``publish_rate``, measured like a real drive
(noise, resolution). The robot is the parameter file's; a ``simulator_node:`` section may
overlay it, so the simulator plays "the real robot" while the other nodes use the nominal
one. Braked at ``initial_position`` until the first command (the drives off: efforts
exactly 0, noise or not); a step out of the workspace
stops it (fault, on /diagnostics) until ``initial_position`` is set again. doc/nodes.md
describes the parameters (isoglide_ros.settings.SimulatorNodeSettings).
"""

from dataclasses import replace
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import IsoglideError, MessageError, ParameterError
from isoglide_ros.io.cdr import JointStateReader, JointStateWriter
from isoglide_ros.nodes.convert import joint_state_arrays, pick_joints
from isoglide_ros.nodes.diagnostics import ERROR, OK, WARN, Throttle, publish_status
from isoglide_ros.nodes.draining import create_draining_subscription, drain
from isoglide_ros.nodes.parameters import (
    declare_node_parameters, guard_robot, guard_settings, qos_overrides, qos_parameters)
from isoglide_ros.nodes.run import run
from isoglide_ros.settings import SimulatorNodeSettings
from isoglide_ros.sim.realtime import RealTimeSimulation
from isoglide_ros.sim.simulator import Command, Drive, SensorNoise, Simulator

NAME = 'simulator_node'
COMMAND_TOPIC = 'joint_feedforward'
STATE_TOPIC = 'joint_states'
EXTERNAL_TOPIC = 'external_force'   # a push from outside, effort [N] per joint
DIAGNOSTIC_NAME = 'isoglide_ros: simulator_node'
COMMAND_DEPTH = 1000   # commands kept through a 1 s stall at 1 kHz; only the newest acts
BEHIND = ('slipped_steps', 'late_commands', 'superseded_commands', 'queue_drops')
EXACT = SensorNoise()


class SimulatorNode(Node):
    """The simulated robot; `kwargs` go to rclpy's Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        params, s = declare_node_parameters(self, SimulatorNodeSettings,
                                            kwargs.get('cli_args'))
        self.settings = s
        self.noise = _noise(s)
        self._rng = np.random.default_rng(s.noise_seed)
        self.simulation = RealTimeSimulation(
            _simulator(params, _drive(s), s.initial_position, s.rate),
            round(s.delay * NS_PER_S), round(NS_PER_S / s.publish_rate))
        self.counts = dict.fromkeys(('commands', 'dropped', 'published', 'queue_drops'), 0)
        self._reported = dict.fromkeys(BEHIND, 0)
        self._warnings = Throttle()
        guard_robot(self, self._apply_robot)
        guard_settings(self, SimulatorNodeSettings, self._apply_settings,
                       check=self._check_settings)
        self._pub = self.create_publisher(JointState, STATE_TOPIC, 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # the commands and joint_states as the bytes DDS carries (io.cdr): rclpy's
        # messages cost more than the reading and writing here
        self._reader = JointStateReader(params.joint_names)
        self._writer = (params.joint_names, JointStateWriter(params.joint_names))
        with qos_parameters(self, COMMAND_TOPIC):
            self._sub = create_draining_subscription(
                self, JointState, COMMAND_TOPIC, self._command_in, COMMAND_DEPTH, raw=True,
                on_lost=self._lost, qos_overriding_options=qos_overrides())
        self.create_subscription(JointState, EXTERNAL_TOPIC, self._external_force, 10)
        self.create_timer(1.0 / s.publish_rate, self._on_tick)
        self.create_timer(s.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(
            f'robot at q={list(self.simulation.simulator.q)} m, braked until the first '
            f'{COMMAND_TOPIC}; RK4 at {s.rate:g} Hz, {STATE_TOPIC} at {s.publish_rate:g} Hz, '
            f'{s.delay * 1e3:g} ms behind the clock, feedforward {"on" * s.feedforward}'
            f'{"off" * (not s.feedforward)}')

    # --- parameters -----------------------------------------------------------------

    def _check_settings(self, new: SimulatorNodeSettings) -> None:
        """Refuse an initial_position the robot cannot start at."""
        _simulator(self.simulation.simulator.params, _drive(new), new.initial_position,
                   new.rate)

    def _apply_settings(self, new: SimulatorNodeSettings) -> None:
        old, self.settings = self.settings, new
        sim = self.simulation.simulator
        sim.drive = _drive(new)
        self.noise = _noise(new)
        if tuple(new.initial_position) != tuple(old.initial_position):
            self.simulation.reset(_simulator(sim.params, sim.drive, new.initial_position,
                                             new.rate))
            self.get_logger().info(f'reset: robot at q={list(self.simulation.simulator.q)} m,'
                                   f' braked until the next {COMMAND_TOPIC}')

    def _apply_robot(self, params: Any) -> None:
        self._reader = JointStateReader(params.joint_names)   # its shortcut reads the names
        sim = self.simulation.simulator
        try:
            self.simulation.simulator = Simulator(params, sim.drive, sim.q, sim.qd,
                                                  rate=sim.rate, t=sim.t)
            self.simulation.simulator.external_force = sim.external_force
        except IsoglideError as error:   # keep the pose, on the new robot, stopped
            sim.params = params
            self.simulation.fault = ('the new robot parameters refuse the current state: '
                                     f'{error}')
            self._log_fault()

    # --- commands and steps -----------------------------------------------------------

    def _lost(self, count: int) -> None:
        self.counts['queue_drops'] += count
        self._warn('queue_drops', f'{count} commands lost in the queue before this one')

    def _command_in(self, raw: bytes) -> None:
        try:
            sec, nanosec, names, *fields = self._reader.fields(raw)
            position, velocity, effort = pick_joints(
                names, zip(('position', 'velocity', 'effort'), fields),
                self.simulation.simulator.params.joint_names)
        except MessageError as error:
            self.counts['dropped'] += 1
            return self._warn(error.reason, f'command dropped: {error}')
        self.counts['commands'] += 1
        self.simulation.command(sec * NS_PER_S + nanosec, self.get_clock().now().nanoseconds,
                                Command(tuple(position), tuple(velocity), tuple(effort)))

    def _external_force(self, msg: JointState) -> None:
        """A force on the sliders from outside (a collision, a stuck axis) [N], added to
        the drives' until the next one replaces it."""
        try:
            (effort,) = joint_state_arrays(msg, self.simulation.simulator.params.joint_names,
                                           fields=('effort',))
        except MessageError as error:
            return self._warn('external_force', f'{EXTERNAL_TOPIC} dropped: {error}')
        self.simulation.simulator.external_force = tuple(effort.tolist())
        self.get_logger().info(f'{EXTERNAL_TOPIC}: {effort.tolist()} N')

    def _on_tick(self) -> None:
        drain(self._sub, self._command_in, COMMAND_DEPTH)   # what came since the last wake-up
        now = self.get_clock().now().nanoseconds
        had_fault = self.simulation.fault
        warning = self.simulation.advance(now)
        if warning:
            self._warn('slip', warning)
        if self.simulation.fault and not had_fault:
            self._log_fault()
        self._publish(now)

    def _log_fault(self) -> None:
        self.get_logger().error(
            f'simulation stopped, robot braked at q={list(self.simulation.simulator.q)} m: '
            f'{self.simulation.fault}. Set initial_position to restart.')

    def _publish(self, now: int) -> None:
        if not self._pub.get_subscription_count():   # nobody listens: nothing to build
            return
        stamp, state = self.simulation.measured(now)
        # what the drives measure of it; braked, a drive that is off reports no torque: its
        # efforts stay exactly 0 (identify leaves such samples out)
        noise = replace(self.noise, effort=0.0) if self.simulation.braked else self.noise
        if noise != EXACT:
            state = tuple(v.tolist() for v in noise.measure(self._rng, *state))
        names = self.simulation.simulator.params.joint_names
        if self._writer[0] is not names:  # the robot's joint names changed
            self._writer = (names, JointStateWriter(names))
        sec, nanosec = divmod(stamp, NS_PER_S)
        self._pub.publish(self._writer[1].write(sec, nanosec, *state))
        self.counts['published'] += 1

    def _warn(self, key: str, text: str) -> None:
        if self._warnings.ready(key):
            self.get_logger().warn(text)

    def _publish_diagnostics(self) -> None:
        simulation, sim = self.simulation, self.simulation.simulator
        counts = {**self.counts, **simulation.counts}
        behind = {k: counts[k] - self._reported[k] for k in BEHIND}
        self._reported = {k: counts[k] for k in BEHIND}
        if simulation.fault:
            level, message = ERROR, f'stopped: {simulation.fault}'
        elif any(behind.values()):   # overload, seen, not silent
            level, message = WARN, 'behind: ' + ', '.join(
                f'{n} {k.replace("_", " ")}' for k, n in behind.items() if n)
        elif simulation.start is None:
            level, message = OK, f'braked, waiting for {COMMAND_TOPIC}'
        else:
            level, message = OK, 'running'
        values = {'simulated time [s]': f'{sim.t:.4f}', 'position [m]': str(list(sim.q)),
                  'feedforward': str(sim.drive.feedforward),
                  'step CPU time in the period [s]': f'{simulation.step_time:.4f}',
                  **{k: str(v) for k, v in counts.items()}}
        simulation.step_time = 0.0
        publish_status(self, self._diagnostics, DIAGNOSTIC_NAME, level, message, values)


def _drive(settings: SimulatorNodeSettings) -> Drive:
    return Drive(kp=tuple(settings.kp), kd=tuple(settings.kd),
                 feedforward=settings.feedforward)


def _noise(settings: SimulatorNodeSettings) -> SensorNoise:
    return SensorNoise(effort=settings.effort_noise, velocity=settings.velocity_noise,
                       position_resolution=settings.position_resolution)


def _simulator(params: Any, drive: Drive, initial_position: Any, rate: float) -> Simulator:
    """A Simulator at rest at `initial_position`; ParameterError if it cannot start there."""
    try:
        return Simulator(params, drive, tuple(initial_position), rate=rate)
    except IsoglideError as error:
        raise ParameterError(f'initial_position: {error}') from None


def main() -> None:
    run(SimulatorNode)


if __name__ == '__main__':
    main()
