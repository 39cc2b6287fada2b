"""The dynamics node: joint setpoints in, feedforward forces out (``ros2 run isoglide_ros
dynamics_node``), a managed (lifecycle) node.

Each setpoint (``joint_setpoints``, qdd reconstructed over the stamps; or
``joint_setpoints_full``, exact) gets its drive forces on ``joint_feedforward``; bad, stale
or out-of-order setpoints are dropped and counted by reason, states no drive may be
commanded refused (planning.stamp_filter, nodes.feedforward_output). Whole trajectories on
``trajectory_in`` come back on ``trajectory_out`` with efforts. doc/nodes.md describes its
topics and parameters (settings.py).
"""

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.constants import NS_PER_S
from isoglide_ros.errors import MessageError, StampError
from isoglide_ros.io.cdr import JointStateReader
from isoglide_ros.nodes.convert import planned_stamp, read_setpoint
from isoglide_ros.nodes.diagnostics import Counters
from isoglide_ros.nodes.draining import create_draining_subscription
from isoglide_ros.nodes.feedforward_output import COUNTER_KEYS, FeedforwardOutput
from isoglide_ros.nodes.lifecycle import ManagedNode
from isoglide_ros.nodes.parameters import (
    declare_node_parameters, guard_robot, guard_settings, qos_overrides, qos_parameters,
    robot_params_of, settings_of, stream_qos)
from isoglide_ros.nodes.reports import dynamics_report
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.trajectory_annotator import TrajectoryAnnotator
from isoglide_ros.planning.acceleration_estimator import (
    START_ASSUMED, START_TWO_POINT, AccelerationEstimator)
from isoglide_ros.planning.feedforward import Feedforward
from isoglide_ros.planning.stamp_filter import StampFilter
from isoglide_ros.reasons import DROP_REASONS, OVERLOAD_REASONS, Reason
from isoglide_ros.settings import DynamicsNodeSettings

NAME = 'dynamics_node'
DIAGNOSTIC_NAME = 'isoglide_ros: dynamics_node'
INPUT_TOPICS = {'differentiate': 'joint_setpoints', 'trajectory': 'joint_setpoints_full'}
OUTPUT_TOPIC = 'joint_feedforward'
DEPTH = 1000   # rides out a 0.5 s stall at 2 kHz (a backlog is served newest first)


class DynamicsNode(ManagedNode):
    """Feedforward forces for a stream of joint setpoints; `kwargs` go to rclpy's Node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        _, self.settings = declare_node_parameters(self, DynamicsNodeSettings,
                                                   kwargs.get('cli_args'))
        self.counters = Counters(self.get_logger(), DROP_REASONS + COUNTER_KEYS + (
            Reason.INTERNAL_ERROR,) + OVERLOAD_REASONS + (
            'received', 'published', 'stamp_zero', 'start_samples'))
        guard_robot(self, self._apply_robot, check=self._check_robot)
        guard_settings(self, DynamicsNodeSettings, self._apply_settings)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.output: Any = None
        self.trajectories: Any = None
        self.input_topic = INPUT_TOPICS[self.settings.acceleration_source]
        self.qos_text = ''
        self.latencies: list[int] = []
        self.window_start = time.monotonic()
        self.create_timer(self.settings.diagnostics_period, self._publish_diagnostics)
        self.start(self.settings.autostart)

    # --- lifecycle ------------------------------------------------------------------

    def configure(self) -> None:
        params, s = robot_params_of(self), settings_of(self, DynamicsNodeSettings)
        self.settings = s
        self._stamps = StampFilter(round(s.min_stamp_spacing * NS_PER_S),
                                   round(s.stale_after * NS_PER_S))
        self._estimator = AccelerationEstimator(s.stamp_gap_timeout)
        if self.output is not None:       # configured before: the new robot, same topics
            self.output.model = self._feedforward(params)
            return
        with qos_parameters(self, OUTPUT_TOPIC):
            self.output = FeedforwardOutput(self, OUTPUT_TOPIC, stream_qos(DEPTH),
                                            self._feedforward(params, -1), self.counters,
                                            qos_overriding_options=qos_overrides(),
                                            offsets=s.publish_cia402_offsets)
        self.trajectories = TrajectoryAnnotator(self, lambda: self.output.model,
                                                s.effort_tolerance)
        self._reader: JointStateReader | None = None
        raw = s.acceleration_source == 'differentiate'   # raw: its bytes are read directly
        msg_type = JointState if raw else JointTrajectory
        if raw:
            self._reader = JointStateReader(params.joint_names)
        self.output.warm_up(self._reader)   # before the first setpoint waits for it
        with qos_parameters(self, self.input_topic):
            self._sub = create_draining_subscription(
                self, msg_type, self.input_topic, self._on_batch, stream_qos(DEPTH),
                batch=True, on_lost=self._lost, raw=raw,
                qos_overriding_options=qos_overrides())
        qos = self._sub.qos_profile
        self.qos_text = (f'{qos.reliability.name.lower()}, keep last {qos.depth}, '
                         f'{qos.durability.name.lower()}')
        self.get_logger().info(
            f'{self.input_topic} -> {OUTPUT_TOPIC} ({self.qos_text}), model {s.model_terms}, '
            f'joints {list(params.joint_names)}; trajectory_in -> trajectory_out '
            f'(effort_tolerance {s.effort_tolerance:g} N)')

    def activate(self) -> None:
        self._stamps.last = None          # a new stream: the history starts again
        self._estimator.reset()

    # --- parameters -----------------------------------------------------------------

    def _apply_settings(self, settings: DynamicsNodeSettings) -> None:
        old, self.settings = self.settings, settings
        if self.output is None:   # not configured: configure reads the parameters
            return
        if (settings.model_terms, settings.max_acceleration) != (old.model_terms,
                                                                 old.max_acceleration):
            self.output.model = self._feedforward(self.output.model.params)
        if settings.stamp_gap_timeout != old.stamp_gap_timeout:
            self._estimator = AccelerationEstimator(settings.stamp_gap_timeout)
        self._stamps.min_spacing = round(settings.min_stamp_spacing * NS_PER_S)
        self._stamps.stale_after = round(settings.stale_after * NS_PER_S)
        self.trajectories.effort_tolerance = settings.effort_tolerance

    def _feedforward(self, params: Any, revision: int | None = None) -> Feedforward:
        """A Feedforward of `params` with the node's current terms and bound."""
        revision = self.output.model.revision if revision is None else revision
        return Feedforward.of(params, self.settings.model_terms,
                              self.settings.max_acceleration, revision + 1)

    def _check_robot(self, params: Any) -> None:
        """Refuse a robot under which the last setpoint would get no force."""
        if self.output is not None:
            self.output.check(self._feedforward(params))

    def _apply_robot(self, params: Any) -> None:
        if self.output is None:   # not configured: configure reads the parameters
            return
        self.output.model = self._feedforward(params)
        if self._reader is not None:   # its shortcut reads the robot's joint names
            self._reader = JointStateReader(params.joint_names)

    # --- setpoints ------------------------------------------------------------------

    def _on_batch(self, msgs: list) -> None:
        """The setpoints of one wake-up, oldest first; when the node has fallen behind, the
        older ones are stale: published now, their force would reach the drive too late.
        Inactive, the node takes no setpoint."""
        if not self.active:
            return
        if len(msgs) == 1:
            return self._guarded(msgs[0], True)
        planned = [planned_stamp(msg) for msg in msgs]
        cutoff = self._stamps.stale_before(planned)
        for msg, t in zip(msgs, planned):
            self._guarded(msg, cutoff is None or t is None or t >= cutoff)

    def _lost(self, count: int) -> None:
        self.counters.count(Reason.QUEUE_DROPS, count)
        self.counters.warn(Reason.QUEUE_DROPS, f'{count} setpoints lost in the queue before '
                           'this one (the node fell behind, or its QoS depth is too small)')

    def _guarded(self, msg: Any, serve: bool) -> None:
        """The last line of defence: a bug met by one message must not stop the stream."""
        try:
            self._setpoint(msg, serve)
        except Exception as error:  # noqa: BLE001 (counted, logged, the node goes on)
            self.counters.problem(Reason.INTERNAL_ERROR, f'no force for this setpoint: '
                                  f'{type(error).__name__}: {error}', error=True)

    def _setpoint(self, msg: Any, serve: bool) -> None:
        """One setpoint: a JointState's qdd from the velocity history, a JointTrajectory's
        exact. Without `serve` (stale) a velocity still enters the history, no force is
        published."""
        start = time.perf_counter_ns()
        self.counters.count('received')
        try:
            stamp, offset, q, qd, qdd = read_setpoint(msg, self._reader,
                                                      self.output.model.params.joint_names)
        except MessageError as error:
            return self.counters.problem(error.reason, f'setpoint dropped: {error}')
        planned = self._admit(stamp, offset)
        if planned is None:
            return
        estimated = qdd is None
        if estimated:
            qdd, order = self._estimator.update(planned, qd)
            if order in (START_ASSUMED, START_TWO_POINT):
                self.counters.count('start_samples')
        if not serve:
            return self._stale(planned)
        if not self._publish(planned, q, qd, qdd, start) and estimated:
            self._estimator.undo()   # a refused setpoint never becomes history

    def _admit(self, stamp: int, offset: int) -> int | None:
        """The setpoint's planned time [ns] if it may reach the model; else it is dropped
        and counted (an older one restarts the stream). A zero stamp is replaced by the
        receive time, as ROS tools do."""
        if stamp == 0:
            stamp = self.get_clock().now().nanoseconds
            self.counters.count('stamp_zero')
            self.counters.warn('stamp_zero', 'setpoint stamp is 0: the receive time stands in')
        try:
            planned = self._stamps.planned(stamp, offset)
            self._stamps.admit(planned)
        except StampError as error:
            restart = ('the acceleration history restarts' if self._reader is not None
                       else 'a new stream starts')
            then = f'; {restart} with the next setpoint' * (
                error.reason == Reason.STAMP_BACKWARDS)
            if error.reason == Reason.STAMP_BACKWARDS:
                self._estimator.reset()
            self.counters.problem(error.reason, f'setpoint dropped: {error}{then}')
            return None
        return planned

    def _stale(self, stamp: int) -> None:
        self.counters.count(Reason.STALE)
        self.counters.warn(Reason.STALE, f'setpoint {stamp} ns is stale: the node fell more '
                           f'than stale_after {self.settings.stale_after:g} s behind, newer '
                           'setpoints are served first')

    def _publish(self, stamp: int, q: Any, qd: Any, qdd: Any, start: int) -> bool:
        """Publish the command of one state (planned time [ns]); whether it got a force."""
        if not self.output.send(stamp, q, qd, qdd):
            return False
        self.counters.count('published')
        self.latencies.append(time.perf_counter_ns() - start)
        return True

    def _publish_diagnostics(self) -> None:
        dynamics_report(self, self._diagnostics, DIAGNOSTIC_NAME)

    def destroy_node(self) -> None:
        if self.trajectories is not None:
            self.trajectories.stop()   # a running annotation ends before its publisher goes
        super().destroy_node()


def main() -> None:
    run(DynamicsNode)


if __name__ == '__main__':
    main()
