"""The trajectory node: goals in, a stream of joint setpoints out (``ros2 run isoglide_ros
trajectory_node``), a managed (lifecycle) node.

On activation it starts where the robot stands (the first fresh ``joint_states``) and holds
there; goals are planned from the current setpoint and checked as a whole; while a move runs
the measured state is supervised, and a violation, ``~/stop`` or a deactivation brakes to
rest within the drives' ratings and holds (planning.stream). doc/nodes.md describes its
topics, ``~/status``, the lifecycle and the parameters (settings.py).
"""

import functools
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import IsoglideError, ParameterError
from isoglide_ros.model.kinematics import passive_angles
from isoglide_ros.nodes.convert import read_goal
from isoglide_ros.nodes.diagnostics import Counters, StatusTopic, Throttle
from isoglide_ros.nodes.draining import StateTaker, create_draining_subscription
from isoglide_ros.nodes.feedforward_output import COUNTER_KEYS, FeedforwardOutput
from isoglide_ros.nodes.lifecycle import ManagedNode
from isoglide_ros.nodes.parameters import (
    declare_node_parameters, guard_robot, guard_settings, robot_params_of, settings_of)
from isoglide_ros.nodes.planned_trajectory import PlannedTrajectoryPublisher
from isoglide_ros.nodes.reports import trajectory_report
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.setpoint_output import DEPTH, SetpointOutput
from isoglide_ros.planning.feedforward import Feedforward, check_move
from isoglide_ros.planning.stream import STATE_LEVELS, STATUS_KEYS, TRAJECTORY, Stream
from isoglide_ros.settings import TrajectoryNodeSettings

NAME = 'trajectory_node'
DIAGNOSTIC_NAME = 'isoglide_ros: trajectory_node'
STATE_TOPIC = 'joint_states'
GOALS = {'joint_goal': JointState, 'cartesian_goal': PointStamped, TRAJECTORY: JointTrajectory}


class TrajectoryNode(ManagedNode):
    """Setpoint stream from goals; `kwargs` go to rclpy's Node (tests: context, overrides)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        self._robot, self.settings = declare_node_parameters(
            self, TrajectoryNodeSettings, kwargs.get('cli_args'))
        guard_robot(self, self._set_robot, check=self._check_robot)
        guard_settings(self, TrajectoryNodeSettings, self._apply_settings)
        self.status = StatusTopic(self, STATUS_KEYS, STATE_LEVELS)
        self.status.set(state='unconfigured', motion='at rest')
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.counters = Counters(self.get_logger(), COUNTER_KEYS + (
            'ticks', 'skipped_ticks', 'feedforward_published', 'aborts'))
        self._refusals = Throttle()
        self.stream: Stream | None = None
        self.output: FeedforwardOutput | None = None
        self.planned: PlannedTrajectoryPublisher | None = None
        self._outputs: SetpointOutput | None = None
        self._timer: Any = None
        self.window_start = self.get_clock().now().nanoseconds
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.create_timer(self.settings.diagnostics_period, self._publish_diagnostics)
        self.start(self.settings.autostart)

    # --- lifecycle ------------------------------------------------------------------

    def configure(self) -> None:
        self._robot, self.settings = robot_params_of(self), settings_of(
            self, TrajectoryNodeSettings)
        try:   # refused even when unused (start_from measured): a wrong value says so
            passive_angles(self._robot, self.settings.initial_position)
        except IsoglideError as error:
            raise ParameterError(f'initial_position: {error}') from None
        if self._outputs is None:      # what it publishes, once (kept across a cleanup)
            s = self.settings
            if s.publish_feedforward:
                self.output = FeedforwardOutput(self, 'joint_feedforward', DEPTH,
                                                self._feedforward(self._robot), self.counters,
                                                offsets=s.publish_cia402_offsets)
            self._outputs = SetpointOutput(self, self.output)
            self.planned = PlannedTrajectoryPublisher(self) if s.publish_planned_trajectory \
                else None
            self._states = StateTaker(self, STATE_TOPIC)
            for topic, msg_type in GOALS.items():
                create_draining_subscription(self, msg_type, topic,
                                             functools.partial(self._on_goal, topic), 10)
        self.status.set(state='inactive')

    def activate(self) -> None:
        s = self.settings
        start = s.initial_position if s.start_from == 'initial_position' else None
        self.stream = Stream(self._robot, s, start, self.status.set, self._log,
                             accepted=self._accepted,
                             now=lambda: self.get_clock().now().nanoseconds)
        self._timer = self.create_timer(1.0 / s.rate, self._tick)
        self.get_logger().info(
            f'joint_setpoints, joint_setpoints_full at {s.rate:g} Hz, {s.generator}, from '
            f'{s.start_from}, {len(self.stream.queue)} start-up goal(s)')

    def deactivate(self) -> None:
        """Brake to rest within the limits first, streaming the stop (the executor waits)."""
        stream = self.stream
        if stream is not None and stream.moving:
            stream.stop('deactivating')
            period = round(NS_PER_S / self.settings.rate)
            while stream.moving:       # each setpoint of the stop, none skipped
                self._tick(catch_up=True)
                last = stream.grid.last or 0
                time.sleep(max(0, last + period - self.get_clock().now().nanoseconds)
                           / NS_PER_S)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer, self.stream = None, None
        self.status.set(state='inactive', motion='at rest')

    def cleanup(self) -> None:
        self.status.set(state='unconfigured')

    # --- parameters -----------------------------------------------------------------

    def _apply_settings(self, settings: TrajectoryNodeSettings) -> None:
        old, self.settings = self.settings, settings
        if self.output is not None and settings.model_terms != old.model_terms:
            self.output.model = self._feedforward(self._robot)
        if self.stream is not None:
            self.stream.retune(self._robot, settings)
        if settings.rate != old.rate and self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / settings.rate, self._tick)
        self.get_logger().info(f'parameters applied: {settings.generator}, '
                               f'{settings.rate:g} Hz (limits from the next goal)')

    def _set_robot(self, params: Any) -> None:
        self._robot = params
        if self.stream is not None:
            self.stream.retune(params, self.settings)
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
        if self.stream is None or self.stream.motion is None:
            return
        what, move = self.stream.motion.rest(self.stream.grid.last)
        try:
            check_move(params, move)
        except IsoglideError as error:
            raise ParameterError(f'{what} would not be safe under the new robot: '
                                 f'{error}') from None

    # --- inputs ---------------------------------------------------------------------

    def _on_goal(self, source: str, msg: Any) -> None:
        try:
            goal = read_goal(source, msg, self._robot)
        except IsoglideError as error:
            return self._refuse(str(error), error)
        self._goal(source, goal)

    def _goal(self, source: str, goal: Any) -> None:
        if self.stream is None:
            return self._refuse(f'{source}: the node is {self.status.get("state")}')
        self.stream.goal(source, goal)

    def _refuse(self, reason: str, error: Any = None) -> None:
        if self.stream is not None:
            self.stream.refuse(reason, error)
        elif self._refusals.ready(reason):
            self.get_logger().warn(f'goal refused: {reason}')

    def _on_stop(self, request: Any, response: Any) -> Any:
        if self.stream is None or self.stream.motion is None:
            state = self.status.get('state')
            response.success, response.message = False, f'not streaming ({state})'
            return response
        duration = self.stream.stop('stop requested')
        response.success, response.message = True, f'at rest in {duration:.6g} s'
        return response

    # --- the stream -----------------------------------------------------------------

    def _tick(self, catch_up: bool = False) -> None:
        stream = self.stream
        if stream is None:
            return
        aborts = stream.aborts
        try:   # the newest joint_states, taken in the tick (StateTaker: why)
            state = self._states.newest_state(self._robot.joint_names,
                                              self.get_clock().now().nanoseconds)
        except IsoglideError as error:
            self.counters.warn('bad_state', f'{STATE_TOPIC} dropped: {error}')
        else:
            if state is not None:
                stream.measure(state)
        setpoint = stream.tick(self.get_clock().now().nanoseconds, catch_up)
        self.counters.count('aborts', stream.aborts - aborts)
        if setpoint is None or self._outputs is None:
            return
        self.counters.count('skipped_ticks', setpoint.skipped)
        self.counters.count('ticks')
        if self._outputs.send(self._robot.joint_names, setpoint.t, setpoint.q, setpoint.qd,
                              setpoint.qdd):
            self.counters.count('feedforward_published')

    def _accepted(self, move: Any, start: int) -> None:
        if self.planned is not None:
            s = self.settings
            self.planned.submit(self._robot, s.model_terms, s.effort_tolerance, move, start)

    def _log(self, level: str, text: str) -> None:
        # one call site per severity: rclpy refuses a severity change at a call site
        if level == 'error':
            self.get_logger().error(text)
        elif level == 'info':
            self.get_logger().info(text)
        elif not text.startswith('goal refused') or self._refusals.ready(text):
            self.get_logger().warn(text)   # the same bad goal within a second: once

    def _publish_diagnostics(self) -> None:
        trajectory_report(self, self._diagnostics, DIAGNOSTIC_NAME)

    def destroy_node(self) -> None:
        if self.planned is not None:
            self.planned.stop()   # a running job ends before its publisher goes
        if self._outputs is not None:
            self._states.destroy()
        super().destroy_node()


def main() -> None:
    run(TrajectoryNode)


if __name__ == '__main__':
    main()
