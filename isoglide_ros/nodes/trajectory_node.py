"""The trajectory node: goals in, a stream of joint setpoints out (``ros2 run isoglide_ros
trajectory_node``).

Every 1 / ``rate`` s it publishes the setpoint of planned time t_k (planning.setpoint_clock)
on the current move, or where it holds (planning.motion), through nodes.setpoint_output.
Goals are planned from the current setpoint's state and checked as a whole
(planning.planner); whole trajectories take over as JTC's do (planning.takeover).
doc/nodes.md describes its topics, ``~/status`` and parameters (settings.py).
"""

from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.constants import NS_PER_S, q_text
from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.model.kinematics import inverse_geometry, passive_angles
from isoglide_ros.nodes.convert import joint_state_arrays, stamp_ns, trajectory_arrays
from isoglide_ros.nodes.diagnostics import Counters, StatusTopic, Throttle
from isoglide_ros.nodes.draining import create_draining_subscription
from isoglide_ros.nodes.feedforward_output import COUNTER_KEYS, FeedforwardOutput
from isoglide_ros.nodes.parameters import declare_node_parameters, guard_robot, guard_settings
from isoglide_ros.nodes.planned_trajectory import PlannedTrajectoryPublisher
from isoglide_ros.nodes.reports import trajectory_report
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.setpoint_output import DEPTH, SetpointOutput
from isoglide_ros.planning.feedforward import Feedforward, check_move
from isoglide_ros.planning.motion import Motion
from isoglide_ros.planning.planner import (
    Limits, plan, plan_trajectory, refusal_fields, resends_goal)
from isoglide_ros.planning.setpoint_clock import SetpointClock
from isoglide_ros.planning.takeover import Tolerances
from isoglide_ros.settings import TrajectoryNodeSettings

NAME = 'trajectory_node'
DIAGNOSTIC_NAME = 'isoglide_ros: trajectory_node'
TRAJECTORY = 'joint_trajectory'   # the source, and the generator shown, of trajectory goals
STATUS_KEYS = ('state', 'motion', 'reason', 'goal', 'start_time', 'duration', 'generator',
               'failing_time', 'failing_q', 'failing_axis', 'failing_value')


class TrajectoryNode(Node):
    """Setpoint stream from goals; `kwargs` go to rclpy's Node (tests: context, overrides)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        self._robot, self.settings = declare_node_parameters(
            self, TrajectoryNodeSettings, kwargs.get('cli_args'))
        s = self.settings
        self._motion = Motion(self._reachable('initial_position', s.initial_position))
        goals = np.reshape(s.goals, (-1, 3))
        self._queue = [('start-up', goal) for goal in goals]
        self._grid = SetpointClock(s.rate)
        self._refusals = Throttle()
        guard_robot(self, self._set_robot, check=self._check_robot)
        guard_settings(self, TrajectoryNodeSettings, self._apply_settings)

        self.counters = Counters(self.get_logger(), COUNTER_KEYS + (
            'ticks', 'skipped_ticks', 'feedforward_published'))
        self.output = None
        if s.publish_feedforward:
            self.output = FeedforwardOutput(self, 'joint_feedforward', DEPTH,
                                            self._feedforward(self._robot), self.counters,
                                            offsets=s.publish_cia402_offsets)
        self._outputs = SetpointOutput(self, self.output)
        self.status = StatusTopic(self, STATUS_KEYS, warn_states=('refused',))
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        create_draining_subscription(self, JointState, 'joint_goal', self._on_joint_goal, 10)
        create_draining_subscription(self, PointStamped, 'cartesian_goal',
                                     self._on_cartesian_goal, 10)
        create_draining_subscription(self, JointTrajectory, TRAJECTORY,
                                     self._on_joint_trajectory, 10)
        self.planned = PlannedTrajectoryPublisher(self) if s.publish_planned_trajectory \
            else None
        self.status.set(state='holding', motion='at rest', goal=q_text(self._motion.hold))
        self._timer = self.create_timer(1.0 / s.rate, self._tick)
        self.window_start = self.get_clock().now().nanoseconds
        self.create_timer(s.diagnostics_period, self._publish_diagnostics)
        extra = ', joint_feedforward' * bool(self.output) + ', planned_trajectory' * bool(
            self.planned)
        self.get_logger().info(
            f'joint_setpoints, joint_setpoints_full{extra} at {s.rate:g} Hz, {s.generator}, '
            f'holding q={q_text(self._motion.hold)}, {len(self._queue)} start-up goal(s)')

    # --- parameters -----------------------------------------------------------------

    def _reachable(self, name: str, q: Any) -> np.ndarray:
        q = np.array(q, dtype=float)
        try:
            passive_angles(self._robot, q)
        except IsoglideError as error:
            raise ParameterError(f'{name}: {error}') from None
        return q

    def _apply_settings(self, settings: TrajectoryNodeSettings) -> None:
        old, self.settings = self.settings, settings
        if self.output is not None and settings.model_terms != old.model_terms:
            self.output.model = self._feedforward(self._robot)
        if settings.rate != old.rate:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._grid.set_rate(settings.rate)
            self._timer = self.create_timer(1.0 / settings.rate, self._tick)
        self.get_logger().info(f'parameters applied: {settings.generator}, '
                               f'{settings.rate:g} Hz (limits from the next goal)')

    def _set_robot(self, params: Any) -> None:
        self._robot = params
        if self.output is not None:
            self.output.model = self._feedforward(params)

    def _feedforward(self, params: Any) -> Feedforward:
        revision = 0 if self.output is None else self.output.model.revision + 1
        return Feedforward.of(params, self.settings.model_terms, revision=revision)

    def _check_robot(self, params: Any) -> None:
        """Refuse a robot under which the current setpoint, or the rest of the current
        move, would be out of reach, in the singularity margin or over a drive limit."""
        if self.output is not None:
            self.output.check_geared(params)   # no transmission added or removed
        what, move = self._motion.rest(self._grid.last)
        try:
            check_move(params, move)
        except IsoglideError as error:
            raise ParameterError(f'{what} would not be safe under the new robot: '
                                 f'{error}') from None

    # --- goals ----------------------------------------------------------------------

    def _on_joint_goal(self, msg: JointState) -> None:
        try:
            (q,) = joint_state_arrays(msg, self._robot.joint_names, fields=('position',))
        except IsoglideError as error:
            return self._refuse(f'joint_goal: {error}')
        self._goal('joint_goal', q)

    def _on_cartesian_goal(self, msg: PointStamped) -> None:
        point = (msg.point.x, msg.point.y, msg.point.z)
        try:
            q = inverse_geometry(self._robot, point)
        except IsoglideError as error:
            return self._refuse(f'cartesian_goal E={list(point)}: {error}', error)
        self._goal('cartesian_goal', q)

    def _on_joint_trajectory(self, msg: JointTrajectory) -> None:
        try:
            arrays = trajectory_arrays(msg, self._robot.joint_names)
        except IsoglideError as error:
            return self._refuse(f'{TRAJECTORY} of {len(msg.points)} points: {error}')
        self._goal(TRAJECTORY, (arrays, stamp_ns(msg.header.stamp)))

    def _goal(self, source: str, goal: Any) -> None:
        """A user's goal replaces the start-up goals and whatever move runs."""
        if source != TRAJECTORY and resends_goal(self.settings.generator, self._motion.move,
                                                 goal):
            return
        self._queue = [(source, goal)]
        if self._grid.last is not None:  # else the first setpoint starts it
            self._start_next(self._grid.last)

    def _start_next(self, start: int) -> None:
        """Plan the next queued goal from the state at planned time `start` [ns]."""
        source, goal = self._queue.pop(0)
        state, s = self._motion.state_at(start), self.settings
        target = goal[0].positions[-1] if source == TRAJECTORY else goal
        generator, move_start = (TRAJECTORY if source == TRAJECTORY else s.generator), start
        move: Any
        try:
            if source == TRAJECTORY:
                arrays, stamp = goal
                tolerances = Tolerances(s.start_tolerance, s.start_velocity_tolerance)
                move, move_start = plan_trajectory(self._robot, arrays, stamp, start, state,
                                                   tolerances)
            else:
                move = plan(s.generator, self._robot, state, goal, Limits.of(s))
        except IsoglideError as error:
            if self._queue:
                self.get_logger().warn(f'{len(self._queue)} later start-up goal(s) dropped')
                self._queue = []
            return self._refuse(f'{source} q={q_text(target)}: {error}', error)
        self._motion.follow(move, move_start)
        self.status.set(state='moving', motion='moving', reason='', goal=q_text(target),
                        start_time=str(move_start), duration=f'{move.duration:.9g}',
                        generator=generator, **refusal_fields(None))
        self.get_logger().info(f'{source} q={q_text(target)} accepted: {generator}, '
                               f'{move.duration:.4g} s')
        if self.planned is not None:
            self.planned.submit(self._robot, s.model_terms, s.effort_tolerance, move,
                                move_start)

    def _refuse(self, reason: str, error: Any = None) -> None:
        # every refusal is logged (goals are a user's, rare), the same one again within a
        # second once (a client sending the same bad goal in a loop)
        if self._refusals.ready(reason):
            self.get_logger().warn(f'goal refused: {reason}')
        self.status.set(state='refused', reason=reason, **refusal_fields(error))

    # --- the stream -----------------------------------------------------------------

    def _tick(self) -> None:
        tick = self._grid.tick(self.get_clock().now().nanoseconds)
        if tick is None:
            return
        if tick.shift:
            self.get_logger().warn(f'clock went back by {-tick.shift / NS_PER_S:.6g} s: the '
                                   'setpoint stamps restart at the new time')
            self._motion.shift(tick.shift)
        if tick.skipped:   # woke up too late for those: skipped, never sent late
            self.counters.count('skipped_ticks', tick.skipped)
        self.counters.count('ticks')
        start = self._motion.arrive_by(tick.t)   # a queued goal starts where a move ended
        if start is not None:
            self.status.set(**({'state': 'arrived'} if self.status.get('state') == 'moving'
                               else {}), motion='at rest')
        if self._queue and self._motion.move is None:
            self._start_next(tick.t if start is None else start)
        if self._outputs.send(self._robot.joint_names, tick.t,
                              *self._motion.state_at(tick.t)):
            self.counters.count('feedforward_published')

    def _publish_diagnostics(self) -> None:
        trajectory_report(self, self._diagnostics, DIAGNOSTIC_NAME)

    def destroy_node(self) -> None:
        if self.planned is not None:
            self.planned.stop()   # a running job ends before its publisher goes
        super().destroy_node()


def main() -> None:
    run(TrajectoryNode)


if __name__ == '__main__':
    main()
