"""The trajectory node: goals in, a stream of joint setpoints out (``ros2 run isoglide_ros
trajectory_node``).

Every 1 / ``rate`` seconds it publishes the setpoint of planned time t_k = t_0 + k / rate
(node clock, so ``use_sim_time`` works; k skips a period only if the timer ran a whole
period late; if the clock goes back by more than 1 s, e.g. a simulation restarted, t_0
moves to the new time), evaluated on the current trajectory at t_k:

- ``joint_setpoints`` (sensor_msgs/JointState): header.stamp = t_k, ``name`` from the
  robot's ``joint_names``, ``position`` [m] and ``velocity`` [m/s];
- ``joint_setpoints_full`` (trajectory_msgs/JointTrajectory): header.stamp = t_k, one
  point with ``positions``, ``velocities``, ``accelerations`` [m/s^2] and time_from_start 0,
  the convention of ros2_control's joint trajectory controller.

After a move it keeps publishing its goal at rest, so the feedforward downstream stays alive.

Goals (``joint_goal``: sensor_msgs/JointState, positions matched by name;
``cartesian_goal``: geometry_msgs/PointStamped, the platform point E in the base frame,
q = E + l4) are planned from the state of the last published setpoint (a goal during a
move replans without a jump in q, qd or qdd) with the ``generator`` (quintic or ruckig),
and the whole path is checked before it is accepted (isoglide_ros.planning.feedforward.check_move):
against the workspace, and the model's drive forces and the velocities along it against the
drives' ``force_limit`` and ``velocity_limit``. A refused goal (NaN, a joint missing,
unknown or repeated, lengths that differ, out of reach, in the singularity margin, beyond
the kinematic limits or the drives' ratings) is logged with its reason and first failing
point and the node goes on with what it was doing.

Whole trajectories (``joint_trajectory``: trajectory_msgs/JointTrajectory, as from a planner,
joints matched by name) are played through the spline JTC runs through their points
(isoglide_ros.planning.jtc.JointTrajectorySpline), with JTC's timing: a header.stamp of 0 puts the
points after the current setpoint, another stamp at stamp + time_from_start. A first point
after the current setpoint is joined from its state as JTC joins (no jump); a first point
at or before it must be where the trajectory meets the current setpoint (within
``start_tolerance`` and ``start_velocity_tolerance``: JTC would jump there), else it is
refused with the distance; so is a trajectory that ends in the past, or whose last point is
not at rest. The whole path is checked (workspace, drive ratings) before it is accepted.

With ``publish_planned_trajectory`` every accepted move, whatever its generator, is also
published on ``planned_trajectory`` as one JointTrajectory a JTC can run by itself
(nodes/planned_trajectory.py); the setpoint stream is unchanged.

A robot-parameter change under which the held position, or the rest of the running move,
would be out of reach, in the singularity margin or beyond a drive's rating is refused with
the reason (the old robot stays).

``~/status`` (diagnostic_msgs/DiagnosticStatus, transient local: a late subscriber gets the
last one) says what the node does: ``message`` is ``holding`` (at the initial position, no
goal yet), ``moving``, ``arrived`` or ``refused`` (the last goal; the robot goes on with its
move or holds), ``level`` WARN for ``refused``; ``values`` give the details (STATUS_KEYS).

Its own parameters (PARAMETERS) are validated as a set before they apply; a refused change
leaves the node as it was. Limits, generator and duration apply from the next goal; a new
rate from the next setpoint.
"""

import math
import time
from typing import NamedTuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import (
    FloatingPointRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.errors import IsoglideError, ParameterError, TrajectoryError, WorkspaceError
from isoglide_ros.planning.jtc import JointTrajectorySpline, check_trajectory
from isoglide_ros.model.kinematics import inverse_geometry, passive_angles
from isoglide_ros.io.cdr import JointStateWriter, SetpointTrajectoryWriter
from isoglide_ros.nodes.convert import joint_state_arrays, stamp_ns, trajectory_arrays
from isoglide_ros.nodes.draining import create_draining_subscription
from isoglide_ros.nodes.planned_trajectory import PlannedTrajectoryPublisher
from isoglide_ros.nodes.parameters import (
    RobotParameterGuard, declare_parameter, declare_robot_parameters)
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.diagnostics import publish_status
from isoglide_ros.model.paper import DURATION, P1, P2
from isoglide_ros.planning.feedforward import AXES, MODEL_TERMS, Feedforward, check_move
from isoglide_ros.nodes.feedforward_output import (
    FLAG_REASONS, REFUSE_REASONS, Counters, FeedforwardOutput)
from isoglide_ros.planning.time_optimal import plan_time_optimal
from isoglide_ros.planning.trajectory import (
    Remainder, first_workspace_failure, holding, plan_quintic, plan_ruckig)

NAME = 'trajectory_node'
DIAGNOSTIC_NAME = 'isoglide_ros: trajectory_node'
GENERATORS = ('quintic', 'ruckig', 'time_optimal')
NS = 1_000_000_000
WARN_PERIOD = 1.0          # s
JUMP_BACK = NS             # ns: the clock going back further re-anchors the stamps
STATUS_KEYS = ('state', 'motion', 'reason', 'goal', 'start_time', 'duration', 'generator',
               'failing_time', 'failing_q', 'failing_axis', 'failing_value')
TRAJECTORY = 'joint_trajectory'   # the source, and the generator shown, of trajectory goals
END_AT_REST = 1.1920929e-07       # JTC's end check: |last velocity| <= float epsilon


def _described(description, constraints='', low=None, high=None, read_only=False,
               dynamic=False):
    desc = ParameterDescriptor(description=description, additional_constraints=constraints,
                               read_only=read_only, dynamic_typing=dynamic)
    if low is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    return desc


# The node's own parameters: name -> (default, descriptor).
PARAMETERS = {
    'generator': ('quintic', _described(
        'quintic: fifth-degree polynomial per axis (the paper\'s move); ruckig: time-optimal '
        'within the kinematic limits, jerk-limited, axes synchronized; time_optimal: the '
        'shortest timing of the straight path within the drives\' force and velocity ratings '
        '(and max_velocity, max_acceleration) [-]', 'one of ' + ', '.join(GENERATORS))),
    'rate': (500.0, _described('setpoint rate [Hz]', 'from 1 to 10000', 1.0, 10000.0)),
    'max_velocity': ([0.2, 0.2, 0.2], _described(
        'per-axis velocity limit a, b, c [m/s]', 'array of 3, each > 0')),
    'max_acceleration': ([0.5, 0.5, 0.5], _described(
        'per-axis acceleration limit a, b, c [m/s^2]', 'array of 3, each > 0')),
    'max_jerk': ([5.0, 5.0, 5.0], _described(
        'per-axis jerk limit a, b, c (ruckig) [m/s^3]', 'array of 3, each > 0')),
    'duration': (DURATION, _described(
        'quintic move duration; 0: the shortest within max_velocity and max_acceleration; '
        'a duration that breaks a limit is refused [s]', '>= 0', 0.0, 7000.0)),
    'initial_position': (list(P1), _described(
        'joint position q (a, b, c) held at start [m]', 'array of 3, in the workspace',
        read_only=True)),
    'goals': (list(P2), _described(
        'start-up joint goals, run once in order: a flat list q1a, q1b, q1c, q2a, ... '
        '(empty: none) [m]', 'a multiple of 3 numbers', read_only=True, dynamic=True)),
    'publish_feedforward': (False, _described(
        'also publish joint_feedforward (position, velocity, effort = the drive forces) for '
        'each setpoint, from its exact planned qdd, as the dynamics node would: one process '
        'and one tick for setpoints and forces [-]', read_only=True)),
    'model_terms': ('full', _described(
        'forces of joint_feedforward (with publish_feedforward): full (rigid body and '
        'friction), rigid_body or gravity_only, as the dynamics node [-]',
        'one of ' + ', '.join(MODEL_TERMS))),
    'diagnostics_period': (1.0, _described('period of the /diagnostics status [s]',
                                           'from 0.1 to 60', 0.1, 60.0, read_only=True)),
    'publish_planned_trajectory': (False, _described(
        'also publish each accepted move on planned_trajectory as one JointTrajectory '
        '(positions, velocities, accelerations, efforts of model_terms) a JTC can run by '
        'itself [-]', read_only=True)),
    'effort_tolerance': (0.01, _described(
        'planned_trajectory: points are added until JTC\'s linear interpolation of the '
        'efforts stays within this of the model\'s force [N]', 'from 1e-4 to 1000', 1e-4,
        1000.0)),
    'start_tolerance': (1e-4, _described(
        'joint_trajectory: largest distance per axis between the current setpoint and '
        'where a trajectory starting at or before it takes over (JTC jumps there) [m]',
        'from 0 to 0.01', 0.0, 0.01)),
    'start_velocity_tolerance': (1e-3, _described(
        'joint_trajectory: the same for the velocity there [m/s]', 'from 0 to 0.1', 0.0,
        0.1)),
}


class Settings(NamedTuple):
    """The validated values of the node's runtime parameters."""

    generator: str
    rate: float                  # Hz
    max_velocity: np.ndarray     # (3,) m/s
    max_acceleration: np.ndarray  # (3,) m/s^2
    max_jerk: np.ndarray         # (3,) m/s^3
    duration: float              # s, 0: shortest
    model_terms: str             # of joint_feedforward and planned_trajectory
    effort_tolerance: float      # N, of planned_trajectory
    start_tolerance: float       # m, of joint_trajectory goals
    start_velocity_tolerance: float  # m/s, ditto


def settings_of(values):
    """Settings from a dict of parameter values; ParameterError names the first bad one."""
    generator = values['generator']
    if values['model_terms'] not in MODEL_TERMS:
        raise ParameterError(f'model_terms: expected one of {", ".join(MODEL_TERMS)}, '
                             f'got {values["model_terms"]!r}')
    if generator not in GENERATORS:
        raise ParameterError(f'generator: expected one of {", ".join(GENERATORS)}, '
                             f'got {generator!r}')
    rate = _real('rate', values['rate'])
    if not rate > 0:
        raise ParameterError(f'rate: must be > 0 Hz, got {rate!r}')
    duration = _real('duration', values['duration'])
    if not duration >= 0:
        raise ParameterError(f'duration: must be >= 0 s (0: shortest), got {duration!r}')
    limits = []
    for name in ('max_velocity', 'max_acceleration', 'max_jerk'):
        limit = _reals(name, values[name])
        if len(limit) != 3 or not all(v > 0 for v in limit):
            raise ParameterError(f'{name}: expected 3 values > 0 (axes a, b, c), '
                                 f'got {list(values[name])!r}')
        limits.append(np.array(limit))
    tolerances = []
    for name, low in (('effort_tolerance', 1e-4), ('start_tolerance', 0.0),
                      ('start_velocity_tolerance', 0.0)):
        value = _real(name, values[name])
        if not value >= low:
            raise ParameterError(f'{name}: must be >= {low:g}, got {value!r}')
        tolerances.append(value)
    return Settings(generator, rate, *limits, duration, values['model_terms'], *tolerances)


def _real(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise ParameterError(f'{name}: expected a finite number, got {value!r}')
    return float(value)


def _reals(name, values):
    if values is None or isinstance(values, (str, bytes)):
        raise ParameterError(f'{name}: expected an array of numbers, got {values!r}')
    return [_real(name, v) for v in values]


SETPOINT_DEPTH = 1000   # a reliable reader may stall 1 s at 1 kHz and lose nothing


class TrajectoryNode(Node):
    """Setpoint stream from goals; `kwargs` go to rclpy's Node (tests: context, overrides)."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self._last_refusal = (None, 0.0)   # (reason, time.monotonic()) last logged
        for name, (default, desc) in PARAMETERS.items():
            declare_parameter(self, name, default, desc)
        self._robot = declare_robot_parameters(self)
        self._settings = settings_of(self._own_values())
        self._hold = self._initial_position()
        self._queue = self._startup_goals()
        RobotParameterGuard(self, self._set_robot, check=self._check_robot)
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)

        self._setpoints = self.create_publisher(JointState, 'joint_setpoints', SETPOINT_DEPTH)
        self._setpoints_full = self.create_publisher(JointTrajectory, 'joint_setpoints_full',
                                                     SETPOINT_DEPTH)
        self._writers = None       # (names, JointState writer, JointTrajectory writer)
        self._counters = Counters(self.get_logger(), REFUSE_REASONS + FLAG_REASONS + (
            'ticks', 'skipped_ticks', 'feedforward_published'))
        self._output = None
        if self.get_parameter('publish_feedforward').value:
            self._output = FeedforwardOutput(
                self, 'joint_feedforward', SETPOINT_DEPTH,
                Feedforward.of(self._robot, self._settings.model_terms), self._counters)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/status', latched)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        create_draining_subscription(self, JointState, 'joint_goal', self._on_joint_goal, 10)
        create_draining_subscription(self, PointStamped, 'cartesian_goal',
                                     self._on_cartesian_goal, 10)
        create_draining_subscription(self, JointTrajectory, TRAJECTORY,
                                     self._on_joint_trajectory, 10)
        self._planned = None
        if self.get_parameter('publish_planned_trajectory').value:
            self._planned = PlannedTrajectoryPublisher(self)

        self._t0 = None            # ns, planned time of setpoint 0 (first tick)
        self._k = 0                # index of the last setpoint
        self._last = None          # ns, planned time of the last setpoint
        self._move = None          # the trajectory being followed, or None (holding)
        self._move_start = 0       # ns, its planned start time
        self._status = {}
        self._set_status(state='holding', motion='at rest', goal=_text(self._hold))
        self._timer = self.create_timer(1.0 / self._settings.rate, self._tick)
        self._window_start = self.get_clock().now().nanoseconds
        self.create_timer(self.get_parameter('diagnostics_period').value,
                          self._publish_diagnostics)
        fused = ', joint_feedforward' if self._output else ''
        fused += ', planned_trajectory' if self._planned else ''
        self.get_logger().info(
            f'joint_setpoints, joint_setpoints_full{fused} at {self._settings.rate:g} Hz, '
            f'{self._settings.generator}, holding q={_text(self._hold)}, '
            f'{len(self._queue)} start-up goal(s)')

    # --- parameters -----------------------------------------------------------------

    def _own_values(self, changes=()):
        values = {name: self.get_parameter(name).value for name in PARAMETERS}
        values.update({p.name: p.value for p in changes if p.name in PARAMETERS})
        return values

    def _initial_position(self):
        value = self.get_parameter('initial_position').value
        q = np.array(_reals('initial_position', value))
        if q.shape != (3,):
            raise ParameterError(f'initial_position: expected 3 values, got {list(value)!r}')
        try:
            passive_angles(self._robot, q)
        except WorkspaceError as error:
            raise ParameterError(f'initial_position: {error}') from None
        return q

    def _startup_goals(self):
        value = self.get_parameter('goals').value
        flat = [] if value is None else _reals('goals', value)
        if len(flat) % 3:
            raise ParameterError(f'goals: expected a multiple of 3 numbers (q_a, q_b, q_c per '
                                 f'goal), got {len(flat)}')
        return [('start-up', np.array(flat[i:i + 3])) for i in range(0, len(flat), 3)]

    def _on_set(self, parameters):
        if not any(p.name in PARAMETERS for p in parameters):
            return SetParametersResult(successful=True)
        try:
            settings_of(self._own_values(parameters))
        except ParameterError as error:
            self.get_logger().warn(f'refused parameter change: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _post_set(self, parameters):
        if not any(p.name in PARAMETERS for p in parameters):
            return
        old, self._settings = self._settings, settings_of(self._own_values())
        if self._output is not None and self._settings.model_terms != old.model_terms:
            self._output.model = self._feedforward(self._robot)
        if self._settings.rate != old.rate:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            if self._last is not None:  # the new grid continues from the last setpoint
                self._t0, self._k = self._last, 0
            self._timer = self.create_timer(1.0 / self._settings.rate, self._tick)
        self.get_logger().info(f'parameters applied: {self._settings.generator}, '
                               f'{self._settings.rate:g} Hz (limits from the next goal)')

    def _set_robot(self, params):
        self._robot = params
        if self._output is not None:
            self._output.model = self._feedforward(params)

    def _feedforward(self, params):
        revision = self._output.model.revision + 1
        return Feedforward.of(params, self._settings.model_terms, revision=revision)

    def _check_robot(self, params):
        """Refuse a robot under which the current setpoint, or the rest of the current
        move, would be out of reach, in the singularity margin or over a drive limit."""
        if self._move is None:
            what, move = f'the held position q={_text(self._hold)}', holding(self._hold)
        else:
            now = 0.0 if self._last is None else (self._last - self._move_start) / NS
            what = f'the rest of the current move (from t={now:.4f} s)'
            move = Remainder(self._move, now)
        try:
            check_move(params, move)
        except IsoglideError as error:
            raise ParameterError(f'{what} would not be safe under the new robot: '
                                 f'{error}') from None

    # --- goals ----------------------------------------------------------------------

    def _on_joint_goal(self, msg):
        try:
            (q,) = joint_state_arrays(msg, self._robot.joint_names, fields=('position',))
        except IsoglideError as error:
            return self._refuse(f'joint_goal: {error}')
        self._goal('joint_goal', q)

    def _on_cartesian_goal(self, msg):
        point = (msg.point.x, msg.point.y, msg.point.z)
        try:
            q = inverse_geometry(self._robot, point)
        except IsoglideError as error:
            return self._refuse(f'cartesian_goal E={list(point)}: {error}', error)
        self._goal('cartesian_goal', q)

    def _on_joint_trajectory(self, msg):
        try:
            arrays = trajectory_arrays(msg, self._robot.joint_names)
        except IsoglideError as error:
            return self._refuse(f'{TRAJECTORY} of {len(msg.points)} points: {error}')
        self._goal(TRAJECTORY, (arrays, stamp_ns(msg.header.stamp)))

    def _goal(self, source, goal):
        """A user's goal (q, or a joint_trajectory's (TrajectoryArrays, stamp [ns])) replaces
        the start-up goals and whatever move runs; the goal of the running time-optimal
        move, sent again, changes nothing (a replan would brake and come back)."""
        move = self._move
        if (source != TRAJECTORY and move is not None and self._settings.generator ==
                'time_optimal' and getattr(move, 'braking', None) is not None
                and np.array_equal(move.goal, goal)):
            return
        self._queue = [(source, goal)]
        if self._last is not None:  # else the first setpoint starts it
            self._start_next(self._last)

    def _start_next(self, start):
        """Plan the next queued goal from the state at planned time `start` [ns]."""
        source, goal = self._queue.pop(0)
        state = self._state_at(start)
        s = self._settings
        generator, move_start = s.generator, start
        target = goal[0].positions[-1] if source == TRAJECTORY else goal
        try:
            if source == TRAJECTORY:
                generator = TRAJECTORY
                move, move_start = self._trajectory_move(*goal, start, state)
                check_trajectory(self._robot, move)   # names the failing point
            elif s.generator == 'ruckig':
                move = plan_ruckig(*state, goal, s.max_velocity, s.max_acceleration,
                                   s.max_jerk)
            elif s.generator == 'time_optimal':   # from a moving start: brake, then go
                move = plan_time_optimal(self._robot, *state, goal, s.max_velocity,
                                         s.max_acceleration)
            else:
                move = plan_quintic(*state, goal, duration=s.duration or None,
                                    max_velocity=s.max_velocity,
                                    max_acceleration=s.max_acceleration)
            if source != TRAJECTORY:
                check_move(self._robot, move)   # workspace and drive ratings, whole path
        except IsoglideError as error:
            if source != TRAJECTORY and not isinstance(error, WorkspaceError):
                # a goal out of reach is named so, not by the limit its plan broke first
                failing = first_workspace_failure(self._robot, np.array([target], dtype=float))
                if failing is not None:
                    error = type(failing[1])(f'the goal is outside the workspace: {failing[2]}')
            if self._queue:
                self.get_logger().warn(f'{len(self._queue)} later start-up goal(s) dropped')
                self._queue = []
            return self._refuse(f'{source} q={_text(target)}: {error}', error)
        self._move, self._move_start = move, move_start
        self._set_status(state='moving', motion='moving', reason='', goal=_text(target),
                         start_time=str(move_start), duration=f'{move.duration:.9g}',
                         generator=generator, failing_time='', failing_q='',
                         failing_axis='', failing_value='')
        self.get_logger().info(f'{source} q={_text(target)} accepted: {generator}, '
                               f'{move.duration:.4g} s')
        if self._planned is not None:
            self._planned.submit(self._robot, s.model_terms, s.effort_tolerance, move,
                                 move_start)

    def _trajectory_move(self, arrays, stamp, start, state):
        """JTC's spline through a joint_trajectory goal, taking over from `state`, the
        current setpoint's (q, qd, qdd) at planned time `start` [ns].

        Returns:
            (JointTrajectorySpline, its planned start [ns]).

        Raises:
            TrajectoryError: it ends in the past, its last point is not at rest, or it
                starts at or before `start` away from the current setpoint.
        """
        times = arrays.times_ns
        origin = stamp or start           # stamp 0: the points count from the setpoint
        end = origin + int(times[-1])
        if end < start:
            raise TrajectoryError(f'it ends {(start - end) / NS:.6g} s before the current '
                                  'setpoint: JTC refuses a trajectory that ends in the past')
        for name, values in (('velocity', arrays.velocities),
                             ('acceleration', arrays.accelerations)):
            if values is not None and np.abs(values[-1]).max() > END_AT_REST:
                raise TrajectoryError(
                    f'the last point\'s {name} is {_text(values[-1])}, not 0: the move would '
                    'not end at rest (JTC refuses a last velocity that is not 0)')
        first = origin + int(times[0])
        fields = (arrays.positions, arrays.velocities, arrays.accelerations)
        if first > start:                 # JTC joins its state to the first point
            return JointTrajectorySpline((times + (origin - start)) / NS, *fields,
                                         start=state), start
        spline = JointTrajectorySpline((times - times[0]) / NS, *fields)
        q, qd, _ = spline.at((start - first) / NS)   # JTC jumps to where it is now
        jump = float(np.abs(q - state[0]).max())
        speed = float(np.abs(qd - state[1]).max()) if arrays.velocities is not None else 0.0
        s = self._settings
        if jump > s.start_tolerance or speed > s.start_velocity_tolerance:
            where = ('its first point (time 0)' if first == start else
                     f'where it is {(start - first) / NS:.6g} s after its first point')
            raise TrajectoryError(
                f'{where} is {jump * 1e3:.6g} mm and {speed * 1e3:.6g} mm/s from the current '
                f'setpoint q={_text(state[0])} (start_tolerance {s.start_tolerance * 1e3:g} '
                f'mm, start_velocity_tolerance {s.start_velocity_tolerance * 1e3:g} mm/s): '
                'JTC would jump there; give its first point a time after the current '
                'setpoint (it is then joined) or start it at the current setpoint')
        return spline, first

    def _refuse(self, reason, error=None):
        # every refusal is logged (goals are a user's, rare), one that repeats the last
        # within WARN_PERIOD not again (a client sending the same bad goal in a loop)
        now = time.monotonic()
        if reason != self._last_refusal[0] or now - self._last_refusal[1] >= WARN_PERIOD:
            self.get_logger().warn(f'goal refused: {reason}')
            self._last_refusal = (reason, now)
        failing = getattr(error, 'time', None)
        axis = getattr(error, 'axis', None)
        unit = {'force': 'N', 'velocity': 'm/s'}.get(getattr(error, 'kind', None), '')
        self._set_status(state='refused', reason=reason,
                         failing_time='' if failing is None else f'{failing:.9g}',
                         failing_q='' if failing is None else _text(error.q),
                         failing_axis='' if axis is None else AXES[axis],
                         failing_value='' if axis is None else f'{error.value:.6g} {unit}')

    def _state_at(self, t):
        """(q, qd, qdd) at planned time t [ns]: on the move, or at rest where it holds."""
        if self._move is None:
            return self._hold, np.zeros(3), np.zeros(3)
        return self._move.at((t - self._move_start) / NS)

    # --- the stream -----------------------------------------------------------------

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        if now == 0:           # simulated time not received yet
            return
        rate = self._settings.rate
        if self._t0 is None:
            self._t0, self._k = now, 0
        elif now < self._last - JUMP_BACK:
            self._clock_went_back(now, rate)
        elif now < self._last:  # a second tick within one period, or a small step back:
            return              # the stamps never repeat nor run ahead of the clock
        else:
            k = max(self._k + 1, int((now - self._t0) * rate // NS))
            if k > self._k + 1:   # woke up too late for those: skipped, never sent late
                self._counters.count('skipped_ticks', k - self._k - 1)
            self._k = k
        self._counters.count('ticks')
        t = self._t0 + round(self._k * NS / rate)
        start = t              # of a queued goal: now, or where the last move ended
        if self._move is not None and t >= self._move_start + round(self._move.duration * NS):
            start = self._arrive()
        if self._queue and self._move is None:
            self._start_next(start)
        q, qd, qdd = self._state_at(t)
        self._last = t
        self._publish(t, q, qd, qdd)

    def _clock_went_back(self, now, rate):
        """Re-anchor the grid at `now` (e.g. a simulation restarted): the stamps start
        again from `now`, the move goes on from where it was."""
        shift = now - self._last - round(NS / rate)
        self.get_logger().warn(f'clock went back by {-shift / NS:.6g} s: the setpoint stamps '
                               'restart at the new time')
        self._t0, self._k = now, 0
        self._move_start += shift

    def _arrive(self):
        """The move is over: hold its goal; return its planned end [ns]."""
        end = self._move_start + round(self._move.duration * NS)
        self._hold = self._move.goal
        self._move = None
        if self._status.get('state') == 'moving':
            self._set_status(state='arrived', motion='at rest')
        else:
            self._set_status(motion='at rest')
        return end

    def _publish(self, t, q, qd, qdd):
        """The setpoint of planned time t [ns] on each output that has a subscriber, written
        as the bytes DDS carries (nodes.cdr: rclpy's messages and serializer cost more)."""
        names = self._robot.joint_names
        if self._writers is None or self._writers[0] is not names:
            self._writers = (names, JointStateWriter(names, effort=False),
                             SetpointTrajectoryWriter(names))
        _, setpoint, full = self._writers
        sec, nanosec = divmod(t, NS)
        q, qd, qdd = q.tolist(), qd.tolist(), qdd.tolist()
        if self._setpoints.get_subscription_count():
            self._setpoints.publish(setpoint.write(sec, nanosec, q, qd))
        if self._setpoints_full.get_subscription_count():
            self._setpoints_full.publish(full.write(sec, nanosec, q, qd, qdd))
        if self._output is not None and self._output.send(t, q, qd, qdd):
            self._counters.count('feedforward_published')

    def _publish_diagnostics(self):
        now = self.get_clock().now().nanoseconds
        elapsed = max((now - self._window_start) / NS, 1e-9)
        self._window_start = now
        window, total = self._counters.take_window(), self._counters.total
        refused = sum(window[r] for r in REFUSE_REASONS)
        unplanned = self._planned.failed_since_report() if self._planned else 0
        if refused or unplanned:
            level = DiagnosticStatus.ERROR
            message = '; '.join(filter(None, [
                refused and f'{refused} setpoints without force',
                unplanned and f'{unplanned} moves not published on planned_trajectory']))
        elif window['skipped_ticks'] or window['force_saturated']:
            level = DiagnosticStatus.WARN
            message = '; '.join(filter(None, [
                window['skipped_ticks'] and f'{window["skipped_ticks"]} ticks skipped (late)',
                window['force_saturated'] and
                f'{window["force_saturated"]} efforts clipped to the force limit']))
        else:
            level, message = DiagnosticStatus.OK, self._status.get('state', '')
        values = {
            'state': self._status.get('state', ''),
            'generator': self._settings.generator,
            'rate [Hz]': f'{self._settings.rate:g}',
            'achieved rate [Hz]': f'{window["ticks"] / elapsed:.1f}',
            'ticks': total['ticks'],
            'skipped ticks': total['skipped_ticks'],
            'skipped ticks in the period': window['skipped_ticks'],
            'publish_feedforward': self._output is not None,
            'publish_planned_trajectory': self._planned is not None,
        }
        if self._planned is not None:
            values.update(self._planned.diagnostics())
        if self._output is not None:
            values.update({'feedforward published': total['feedforward_published'],
                           **self._output.diagnostics(),
                           'last error': self._counters.last_error})
        publish_status(self, self._diagnostics, DIAGNOSTIC_NAME, level, message, values)

    def _set_status(self, **fields):
        status = {**self._status, **fields}
        if status == self._status:
            return
        self._status = status
        state = status['state']
        self._status_pub.publish(DiagnosticStatus(
            level=DiagnosticStatus.WARN if state == 'refused' else DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(), message=state, hardware_id='isoglide_t3',
            values=[KeyValue(key=k, value=status.get(k, '')) for k in STATUS_KEYS]))


    def destroy_node(self):
        if self._planned is not None:
            self._planned.stop()   # a running job ends before its publisher goes
        return super().destroy_node()


def _text(q):
    return '[' + ', '.join(f'{float(v):.9g}' for v in q) + ']'


def main():
    run(TrajectoryNode)


if __name__ == '__main__':
    main()
