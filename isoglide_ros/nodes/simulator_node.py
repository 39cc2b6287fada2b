"""The simulator node: a simulated Isoglide T3 driven by ``joint_feedforward`` (``ros2 run
isoglide_ros simulator_node``).

It integrates the direct dynamics under the PD + feedforward drive of
`isoglide_ros.sim.simulator` (RK4, fixed step 1 / ``rate``) and publishes ``joint_states``
(sensor_msgs/JointState: measured position [m], velocity [m/s], and the applied, saturated
drive force as effort [N], what ros2_control's joint_state_broadcaster publishes on a real
robot) at ``publish_rate``, stamped on the node's clock. It measures like a real drive:
``effort_noise`` [N] and ``velocity_noise`` [m/s] (standard deviations of white Gaussian
noise) and ``position_resolution`` [m] (positions rounded to it), drawn from a generator
seeded with ``noise_seed``; all 0 by default (exact).

The robot it simulates is the parameter file's, and may differ from the one the other
nodes use: a ``simulator_node:`` section overlays the shared ``/**`` robot for this node
only (say a heavier platform, other link masses, friction), so that the simulator plays
"the real robot" while the dynamics node computes the feedforward of the nominal one. The
node's own section wins whatever its place in the file (param_files.own_sections_first).

Commands: any sensor_msgs/JointState with position, velocity and effort for the robot's
``joint_names`` (the dynamics node's output). A command takes effect at its header stamp (the
time it is planned for) and is held until the next one takes effect (zero-order hold). The
simulated time runs ``delay`` behind the clock: each tick of the publish timer integrates
the steps up to now - delay, each step under the command in effect at its start, so
commands that arrive late by less than ``delay`` (transport, scheduling) still act at their
stamp, as in a drive that buffers its setpoints; a command that arrives later, or has a
stamp of zero or more than 1 s ahead of the clock, acts at once. joint_states is stamped
with the simulated time. A message that is not a complete, finite command is dropped with
a warning (throttled).

Start and stop:

- until the first command takes effect the robot stands still at ``initial_position`` (brakes
  on: it does not fall under gravity) and joint_states reports it with zero velocity and force;
- a step that would reach a pose out of reach or inside the singularity margin is not taken:
  the simulator stops integrating (fault), logs an ERROR with the reason, and keeps publishing
  the last good position with zero velocity and force (the drive is off, the robot braked);
  ``/diagnostics`` reports the fault. Setting ``initial_position`` resets the robot to it, at
  rest and braked until the next command, and clears the fault.

Gains and ``feedforward`` can be changed at runtime (validated first); the robot parameters
too (RobotParameterGuard), the state is kept. The drives saturate at the robot's
``arm_X.drive.force_limit``, the rating every node of the package respects.
"""

import collections
import time

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from sensor_msgs.msg import JointState

from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.io.cdr import JointStateReader, JointStateWriter
from isoglide_ros.nodes.convert import MessageError, pick_joints
from isoglide_ros.nodes.draining import create_draining_subscription, drain
from isoglide_ros.nodes.parameters import (
    RobotParameterGuard, declare_parameter, declare_robot_parameters)
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.diagnostics import publish_status
from isoglide_ros.model.paper import P1
from isoglide_ros.sim.simulator import Command, Drive, SensorNoise, Simulator

NAME = 'simulator_node'
COMMAND_TOPIC = 'joint_feedforward'
STATE_TOPIC = 'joint_states'
DIAGNOSTIC_NAME = 'isoglide_ros: simulator_node'
MAX_CATCH_UP = 1.0     # s of simulated time per tick at most; beyond, the simulation slips
STAMP_WINDOW = 1.0     # s: a command stamped further ahead of the clock acts at once
MAX_PENDING = 1000     # commands waiting for their stamp at most
COMMAND_DEPTH = 1000   # commands kept through a 1 s stall at 1 kHz; only the newest acts
WARN_PERIOD = 1.0      # s, per kind of warning
NS_PER_S = 1_000_000_000


def _range(description, low, high, read_only=False):
    return ParameterDescriptor(
        description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)])


def _array(description, constraint):
    return ParameterDescriptor(description=description,
                               additional_constraints=f'array of 3 (a, b, c), {constraint}')


# The node's own parameters: name -> (default, descriptor).
PARAMETERS = {
    'rate': (2000.0, _range('internal integration rate: fixed RK4 step 1 / rate [Hz]',
                            10.0, 20000.0, read_only=True)),
    'publish_rate': (500.0, _range('rate of joint_states, at most rate [Hz]', 1.0, 20000.0,
                                   read_only=True)),
    'delay': (0.02, _range('the simulated time runs this far behind the clock, so that a '
                           'command arriving late by less acts at its stamp [s]', 0.0, 1.0,
                           read_only=True)),
    'kp': ([2000.0] * 3, _array('drive position gains Kp [N/m]', '>= 0')),
    'kd': ([200.0] * 3, _array('drive velocity gains Kd [N*s/m]', '>= 0')),
    'initial_position': (list(P1), _array(
        'start position q [m]; setting it resets the robot there, at rest', 'reachable')),
    'feedforward': (True, ParameterDescriptor(
        description='add the command effort to the PD (false: the PD alone) [-]')),
    'diagnostics_period': (1.0, _range('period of the /diagnostics status [s]', 0.1, 60.0,
                                       read_only=True)),
    'effort_noise': (0.0, _range('standard deviation of the noise on the measured effort '
                                 '[N]', 0.0, 1e4)),
    'velocity_noise': (0.0, _range('standard deviation of the noise on the measured '
                                   'velocity [m/s]', 0.0, 10.0)),
    'position_resolution': (0.0, _range('measured positions are rounded to multiples of it '
                                        '(0: exact) [m]', 0.0, 0.1)),
    'noise_seed': (0, ParameterDescriptor(
        description='seed of the measurement noise generator [-]', read_only=True,
        integer_range=[IntegerRange(from_value=0, to_value=2 ** 31 - 1, step=1)])),
}
DRIVE_PARAMETERS = ('kp', 'kd', 'feedforward')  # the saturation: arm_X.drive.force_limit
NOISE_PARAMETERS = ('effort_noise', 'velocity_noise', 'position_resolution')


class SimulatorNode(Node):
    """The simulated robot; `kwargs` go to rclpy's Node."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        params = declare_robot_parameters(self, kwargs.get('cli_args'))
        own = {}
        for name, (default, desc) in PARAMETERS.items():
            own[name] = declare_parameter(self, name, default, desc)
        self._rate = own['rate']
        if own['publish_rate'] > self._rate:
            raise ParameterError(f'publish_rate: must be <= rate = {self._rate} Hz, '
                                 f'got {own["publish_rate"]}')
        drive = _drive({n: own[n] for n in DRIVE_PARAMETERS})
        self._noise = _noise({n: own[n] for n in NOISE_PARAMETERS})
        self._rng = np.random.default_rng(own['noise_seed'])
        self._sim = _simulator(params, drive, own['initial_position'], self._rate)
        self._delay = int(round(own['delay'] * NS_PER_S))   # ns
        self._tick_ns = int(round(NS_PER_S / own['publish_rate']))
        self._pending = collections.deque()   # (effect time ns, Command), in time order
        self._command = None       # the command in force (None: braked, waiting)
        self._start_ns = None      # clock time of step 0 of the current run
        self._steps = 0            # steps taken in the current run
        self._fault = ''
        self._counts = dict.fromkeys(('commands', 'dropped', 'published', 'steps',
                                      'slipped_steps', 'late_commands',
                                      'superseded_commands', 'queue_drops'), 0)
        self._reported = dict(self._counts)   # the counts at the last diagnostics
        self._last_warn = {}
        self._step_time = 0.0      # s of CPU in steps since the last diagnostics
        RobotParameterGuard(self, self._apply_robot)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)

        self._pub = self.create_publisher(JointState, STATE_TOPIC, 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # the commands and joint_states as the bytes DDS carries (nodes.cdr): rclpy's
        # messages cost more than the reading and writing here
        self._reader = JointStateReader(params.joint_names)
        self._writer = (params.joint_names, JointStateWriter(params.joint_names))
        self._sub = create_draining_subscription(self, JointState, COMMAND_TOPIC,
                                                 self._command_in, COMMAND_DEPTH, raw=True,
                                                 on_lost=self._lost)
        self.create_timer(1.0 / own['publish_rate'], self._on_tick)
        self.create_timer(own['diagnostics_period'], self._publish_diagnostics)
        self.get_logger().info(
            f'robot at q={list(self._sim.q)} m, braked until the first {COMMAND_TOPIC}; '
            f'RK4 at {self._rate:g} Hz, {STATE_TOPIC} at {own["publish_rate"]:g} Hz, '
            f'{own["delay"] * 1e3:g} ms behind the clock, '
            f'feedforward {"on" if drive.feedforward else "off"}')

    # --- parameters -----------------------------------------------------------------

    def _on_set(self, parameters):
        changes = {p.name: p.value for p in parameters if p.name in PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            values = {n: self.get_parameter(n).value for n in DRIVE_PARAMETERS}
            _drive({**values, **{n: v for n, v in changes.items() if n in values}})
            values = {n: self.get_parameter(n).value for n in NOISE_PARAMETERS}
            _noise({**values, **{n: v for n, v in changes.items() if n in values}})
            if 'initial_position' in changes:
                _simulator(self._sim.params, self._sim.drive, changes['initial_position'],
                           self._rate)
        except IsoglideError as error:
            self.get_logger().warn(f'refused parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _post_set(self, parameters):
        names = {p.name for p in parameters}
        if names & set(DRIVE_PARAMETERS):
            self._sim.drive = _drive({n: self.get_parameter(n).value for n in DRIVE_PARAMETERS})
        if names & set(NOISE_PARAMETERS):
            self._noise = _noise({n: self.get_parameter(n).value for n in NOISE_PARAMETERS})
        if 'initial_position' in names:
            self._sim = _simulator(self._sim.params, self._sim.drive,
                                   self.get_parameter('initial_position').value, self._rate)
            self._command = self._start_ns = None
            self._pending.clear()
            self._fault = ''
            self.get_logger().info(f'reset: robot at q={list(self._sim.q)} m, braked until '
                                   f'the next {COMMAND_TOPIC}')

    def _apply_robot(self, params):
        self._reader = JointStateReader(params.joint_names)   # its shortcut reads the names
        sim = self._sim
        try:
            self._sim = Simulator(params, sim.drive, sim.q, sim.qd, rate=sim.rate, t=sim.t)
        except IsoglideError as error:   # keep the pose, on the new robot, stopped
            sim.params = params
            self._stop(f'the new robot parameters refuse the current state: {error}')

    # --- commands and steps -----------------------------------------------------------

    def _lost(self, count):
        self._counts['queue_drops'] += count
        self._warn('queue_drops', f'{count} commands lost in the queue before this one')

    def _command_in(self, raw):
        try:
            sec, nanosec, names, *fields = self._reader.fields(raw)
            position, velocity, effort = pick_joints(
                names, zip(('position', 'velocity', 'effort'), fields),
                self._sim.params.joint_names)
        except MessageError as error:
            self._counts['dropped'] += 1
            return self._warn(error.reason, f'command dropped: {error}')
        self._counts['commands'] += 1
        now = self.get_clock().now().nanoseconds
        stamp = sec * NS_PER_S + nanosec
        effect = stamp if 0 < stamp <= now + STAMP_WINDOW * NS_PER_S else now - self._delay
        if self._pending:   # never before the one queued last
            effect = max(effect, self._pending[-1][0])
        if self._start_ns is not None and effect < self._stamp():
            # its time has passed in the simulation: it acts from the next step (late), or
            # not at all if a newer one is due by then
            self._counts['late_commands'] += 1
        self._pending.append((effect, Command(tuple(position), tuple(velocity),
                                              tuple(effort))))
        if len(self._pending) > MAX_PENDING:
            self._command = self._pending.popleft()[1]

    def _on_tick(self):
        drain(self._sub, self._command_in, COMMAND_DEPTH)   # what arrived since the last wake-up
        target = self.get_clock().now().nanoseconds - self._delay
        if not self._fault:
            if self._start_ns is None and self._pending and self._pending[0][0] <= target:
                effect, self._command = self._pending.popleft()   # brakes released
                self._start_ns = max(effect, target - self._tick_ns)
                self._steps = 0
            if self._start_ns is not None:
                self._advance(target)
        self._publish(target)

    def _advance(self, target):
        """Integrate the steps up to `target` [ns], each under the command in effect."""
        due = int((target - self._start_ns) * self._rate / NS_PER_S) - self._steps
        limit = max(1, int(MAX_CATCH_UP * self._rate))
        if due > limit:   # far behind (starved CPU, a clock jump): slip rather than race
            slipped = due - limit
            self._start_ns += int(slipped * NS_PER_S / self._rate)
            self._counts['slipped_steps'] += slipped
            self._warn('slip', f'simulation behind the clock: skipped {slipped} steps '
                       f'({slipped / self._rate * 1e3:.1f} ms)')
            due = limit
        started, first = time.perf_counter(), self._steps
        try:
            for _ in range(due):
                self._take_effect(self._stamp())
                self._sim.step(self._command)
                self._steps += 1
        except IsoglideError as error:
            self._stop(f'refused the step to t={self._sim.t + self._sim.dt:.4f} s: {error}')
        self._take_effect(self._stamp())
        self._counts['steps'] += self._steps - first
        self._step_time += time.perf_counter() - started

    def _take_effect(self, t):
        """Make the last command due at `t` [ns] the one in force; those due before it
        never act (superseded: the newest is served)."""
        pending = self._pending
        taken = 0
        while pending and pending[0][0] <= t:
            self._command = pending.popleft()[1]
            taken += 1
        if taken > 1:
            self._counts['superseded_commands'] += taken - 1

    def _stop(self, reason):
        self._fault = reason
        self.get_logger().error(f'simulation stopped, robot braked at q={list(self._sim.q)} '
                                f'm: {reason}. Set initial_position to restart.')

    def _publish(self, target):
        sim = self._sim
        names = sim.params.joint_names
        if self._start_ns is None:        # braked, waiting for the first command
            stamp, state = target, (sim.q, (0.0,) * 3, (0.0,) * 3)
        elif self._fault:                 # stopped: the last good pose, at rest
            stamp, state = self._stamp(), (sim.q, (0.0,) * 3, (0.0,) * 3)
        else:
            stamp, state = self._stamp(), (sim.q, sim.qd, sim.applied_force(self._command))
        if not self._pub.get_subscription_count():   # nobody listens: nothing to build
            return
        if self._noise != _EXACT:         # what the drives measure of it
            state = [v.tolist() for v in self._noise.measure(self._rng, *state)]
        if self._writer[0] is not names:  # the robot's joint names changed
            self._writer = (names, JointStateWriter(names))
        sec, nanosec = divmod(stamp, NS_PER_S)
        self._pub.publish(self._writer[1].write(sec, nanosec, *state))
        self._counts['published'] += 1

    def _stamp(self):
        """The simulated time of the current state on the node's clock [ns]."""
        return self._start_ns + int(round(self._steps * NS_PER_S / self._rate))

    # --- bookkeeping ------------------------------------------------------------------

    def _warn(self, key, text):
        now = time.monotonic()
        if now - self._last_warn.get(key, -WARN_PERIOD) >= WARN_PERIOD:
            self._last_warn[key] = now
            self.get_logger().warn(text)

    def _publish_diagnostics(self):
        if self._fault:
            level, message = DiagnosticStatus.ERROR, f'stopped: {self._fault}'
        elif self._start_ns is None:
            level, message = DiagnosticStatus.OK, f'braked, waiting for {COMMAND_TOPIC}'
        else:
            level, message = DiagnosticStatus.OK, 'running'
        behind = {k: self._counts[k] - self._reported[k]
                  for k in ('slipped_steps', 'late_commands', 'superseded_commands',
                            'queue_drops')}
        self._reported = dict(self._counts)
        if not self._fault and any(behind.values()):   # overload, seen, not silent
            level = DiagnosticStatus.WARN
            message = 'behind: ' + ', '.join(f'{n} {k.replace("_", " ")}'
                                             for k, n in behind.items() if n)
        values = {'simulated time [s]': f'{self._sim.t:.4f}',
                  'position [m]': str(list(self._sim.q)),
                  'feedforward': str(self._sim.drive.feedforward),
                  'step CPU time in the period [s]': f'{self._step_time:.4f}',
                  **{k: str(v) for k, v in self._counts.items()}}
        self._step_time = 0.0
        publish_status(self, self._diagnostics, DIAGNOSTIC_NAME, level, message, values)


def _drive(values):
    """A Drive from the parameter values (ParameterError names the bad one)."""
    return Drive(kp=tuple(values['kp']), kd=tuple(values['kd']),
                 feedforward=values['feedforward'])


def _noise(values):
    """The SensorNoise of the parameter values (ParameterError names the bad one)."""
    return SensorNoise(effort=values['effort_noise'], velocity=values['velocity_noise'],
                       position_resolution=values['position_resolution'])


_EXACT = SensorNoise()


def _simulator(params, drive, initial_position, rate):
    """A Simulator at rest at `initial_position`; ParameterError if it cannot start there."""
    try:
        return Simulator(params, drive, tuple(initial_position), rate=rate)
    except IsoglideError as error:
        raise ParameterError(f'initial_position: {error}') from None


def main():
    run(SimulatorNode)


if __name__ == '__main__':
    main()
