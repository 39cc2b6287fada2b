"""The dynamics node: joint setpoints in, feedforward forces out (``ros2 run isoglide_ros
dynamics_node``).

For each setpoint it publishes on ``joint_feedforward`` a sensor_msgs/JointState with the
setpoint's stamp, the joints in the robot's ``joint_names`` order, position and velocity
copied from the setpoint and effort = (F_Aa, F_Ab, F_Ac) [N]: a complete command for a drive
with cascaded position and velocity loops and force feedforward.

Input (parameter ``acceleration_source``, fixed at start):

- ``differentiate``: ``joint_setpoints`` (sensor_msgs/JointState, position and velocity);
  qdd is reconstructed from the velocities over the stamps (isoglide_ros.planning.acceleration_estimator).
- ``trajectory``: ``joint_setpoints_full`` (trajectory_msgs/JointTrajectory with one point
  with positions, velocities, accelerations; planned time = header.stamp + time_from_start),
  which gives exact forces.

Treatment of bad input (never a crash; counted by reason in the diagnostics):

- dropped with a warning (throttled per reason) that says why: a joint missing, unknown
  or repeated, field lengths that differ from the names', NaN or inf, a JointTrajectory
  without exactly one point, a stamp older than the last one (``stamp_backwards``: the
  acceleration history restarts with the next message) or equal to it (``stamp_repeated``),
  a planned time outside (0, 2^31 s) (``stamp_out_of_range``);
- stamped: a stamp of zero gets the receive time (node clock), as ROS tools do;
- dropped as implausible, before the model: a stamp closer to the last than
  ``min_stamp_spacing`` (``stamp_too_close``: a stamp glitch, two publishers on one topic);
- refused (no force, nothing published, logged and counted): a velocity beyond the drive's
  ``velocity_limit`` (``velocity_over_limit``), an acceleration no drive could have produced
  (``acceleration_implausible``: its force by the model beyond twice a drive's
  ``force_limit``, or beyond ``max_acceleration`` when set), a setpoint out of reach or
  within the singularity margin, one whose
  force overflows (``model_error``) and, as a last line of defence, one that meets a bug
  (``internal_error``, logged with the exception). A refused setpoint never enters the
  acceleration history: the next good one gets the acceleration it would have had;
- saturated: a force beyond the drive's ``force_limit`` is published clipped to it, counted
  (``force_saturated``) and logged (the README says why clipping, not refusing).

Beside the stream, whole trajectories (trajectory_msgs/JointTrajectory, any number of
points) on ``trajectory_in`` come back on ``trajectory_out`` with ``effort`` filled at every
point, points inserted for ``effort_tolerance``, or are refused as a whole
(nodes/trajectory_annotator.py, in a thread of its own).

Robot parameters changed at runtime are validated as a whole set and swapped in between two
messages (RobotParameterGuard); a change under which the last setpoint would get no force is
refused with the reason; a refused change keeps the old model.
"""

import time
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.planning.acceleration_estimator import START_ASSUMED, START_TWO_POINT, AccelerationEstimator
from isoglide_ros.errors import ParameterError
from isoglide_ros.reasons import DROP_REASONS, OVERLOAD_REASONS, Reason
from isoglide_ros.planning.feedforward import MODEL_TERMS, Feedforward
from isoglide_ros.nodes.feedforward_output import (
    FLAG_REASONS, REFUSE_REASONS, Counters, FeedforwardOutput)
from isoglide_ros.io.cdr import JointStateReader, read_stamp
from isoglide_ros.nodes.convert import (
    NS_PER_S, MessageError, duration_ns, pick_joints, stamp_ns, trajectory_point_arrays)
from isoglide_ros.nodes.draining import create_draining_subscription
from isoglide_ros.nodes.parameters import (
    RobotParameterGuard, declare_parameter, declare_robot_parameters)
from isoglide_ros.nodes.run import run
from isoglide_ros.nodes.diagnostics import publish_status
from isoglide_ros.nodes.trajectory_annotator import TrajectoryAnnotator

NAME = 'dynamics_node'
DIAGNOSTIC_NAME = 'isoglide_ros: dynamics_node'
INPUT_TOPICS = {'differentiate': 'joint_setpoints', 'trajectory': 'joint_setpoints_full'}
OUTPUT_TOPIC = 'joint_feedforward'
RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
               'best_effort': ReliabilityPolicy.BEST_EFFORT}
INTERNAL_ERROR = Reason.INTERNAL_ERROR   # a bug met by one message: counted, the node goes on
TIME_LIMIT_NS = 2**31 * 10**9   # builtin_interfaces/Time: sec is an int32
MIN_EFFORT_TOLERANCE = 1e-4     # N: finer asks for thousands of points, below any drive's use


def _choice(description, choices, read_only=False):
    return ParameterDescriptor(description=description, read_only=read_only,
                               additional_constraints='one of ' + ', '.join(choices))


def _number(description, low, high, read_only=False, integer=False):
    if integer:
        return ParameterDescriptor(description=description, read_only=read_only,
                                   integer_range=[IntegerRange(from_value=low, to_value=high,
                                                               step=1)])
    return ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=[FloatingPointRange(from_value=low,
                                                                        to_value=high)])


# The node's own parameters: (default, descriptor, allowed values or None).
PARAMETERS = {
    'acceleration_source': ('differentiate', _choice(
        'differentiate: subscribe joint_setpoints (JointState) and reconstruct qdd from the '
        'velocities; trajectory: subscribe joint_setpoints_full (JointTrajectory with '
        'accelerations, exact) [-]', INPUT_TOPICS, read_only=True), tuple(INPUT_TOPICS)),
    'model_terms': ('full', _choice(
        'full: what the drives deliver at (q, qd, qdd), rigid body plus friction; rigid_body: '
        'inverse dynamics without friction; gravity_only: the forces that hold the robot '
        'still at q (static holding, velocity and acceleration ignored) [-]', MODEL_TERMS),
        MODEL_TERMS),
    'max_acceleration': (0.0, _number(
        'largest plausible |qdd| of an axis, checked before the model; a setpoint beyond is '
        'refused (acceleration_implausible); 0: no cap (a setpoint whose force is beyond '
        'twice a drive\'s force_limit is refused anyway) [m/s^2]', 0.0, 1e5), None),
    'stale_after': (0.05, _number(
        'when the node falls behind, a setpoint older than the newest one waiting by more '
        'than this gets no force (stale: counted, its velocity still enters the history); '
        '0: never [s]', 0.0, 60.0), None),
    'min_stamp_spacing': (1e-4, _number(
        'closest spacing of two setpoints; a setpoint closer to the last is dropped '
        '(stamp_too_close: a stamp glitch, two publishers on one topic) [s]', 0.0, 1.0),
        None),
    'qos_reliability': ('reliable', _choice(
        'reliability of the setpoint subscription and the feedforward publisher [-]',
        RELIABILITY, read_only=True), tuple(RELIABILITY)),
    'qos_depth': (1000, _number('history depth (keep last) of the setpoint subscription and '
                                'the feedforward publisher; 1000 rides out a 0.5 s stall of '
                                'the node at 2 kHz (a backlog is served newest first: '
                                'stale_after) [messages]', 1, 10000, read_only=True,
                                integer=True), None),
    'stamp_gap_timeout': (0.1, _number(
        'longest stamp spacing within one setpoint stream; a longer gap restarts the '
        'acceleration history [s]', 1e-4, 60.0), None),
    'diagnostics_period': (1.0, _number('period of the /diagnostics status [s]', 0.1, 60.0,
                                        read_only=True), None),
    'effort_tolerance': (0.0, _number(
        'trajectory_out: points are inserted until JTC\'s linear interpolation of the '
        'efforts stays within this of the model\'s force along the spline; 0: the points '
        f'as given, efforts at the points only; else at least {MIN_EFFORT_TOLERANCE:g} [N]',
        0.0, 1000.0), None),
}


class DynamicsNode(Node):
    """Feedforward forces for a stream of joint setpoints; `kwargs` go to rclpy's Node."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        params = declare_robot_parameters(self)
        own = {}
        for name, (default, desc, _) in PARAMETERS.items():
            value = declare_parameter(self, name, default, desc)
            reason = _refusal(name, value)
            if reason:
                raise ParameterError(reason)
            own[name] = value
        self._counters = Counters(self.get_logger(), DROP_REASONS + REFUSE_REASONS + (
            INTERNAL_ERROR,) + FLAG_REASONS + OVERLOAD_REASONS + (
            'received', 'published', 'stamp_zero', 'start_samples'))
        self._stale_after = round(own['stale_after'] * 1e9)   # ns
        self._estimator = AccelerationEstimator(own['stamp_gap_timeout'])
        self._min_spacing = round(own['min_stamp_spacing'] * 1e9)   # ns
        self._source = own['acceleration_source']
        model = Feedforward.of(params, own['model_terms'], own['max_acceleration'])
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=own['qos_depth'],
                         reliability=RELIABILITY[own['qos_reliability']],
                         durability=DurabilityPolicy.VOLATILE)
        self._qos_text = f'{own["qos_reliability"]}, keep last {own["qos_depth"]}, volatile'
        self._output = FeedforwardOutput(self, OUTPUT_TOPIC, qos, model, self._counters)
        RobotParameterGuard(self, self._apply_robot, check=self._check_robot)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._trajectories = TrajectoryAnnotator(self, lambda: self._output.model,
                                                 own['effort_tolerance'])
        if self._source == 'differentiate':   # raw: its bytes are read without rclpy
            self._handle, msg_type, raw = self._setpoint, JointState, True
            self._reader = JointStateReader(params.joint_names)
        else:
            self._handle, msg_type, raw = self._setpoint_full, JointTrajectory, False
            self._reader = None
        self._sub = create_draining_subscription(
            self, msg_type, INPUT_TOPICS[self._source], self._on_batch, qos, batch=True,
            on_lost=self._lost, raw=raw)
        self._last_stamp = None    # of the last setpoint that reached the model (ordering)

        self._latencies = []
        self._window_start = time.monotonic()
        self.create_timer(own['diagnostics_period'], self._publish_diagnostics)
        self.get_logger().info(
            f'{INPUT_TOPICS[self._source]} -> {OUTPUT_TOPIC} ({self._qos_text}), '
            f'model {own["model_terms"]}, joints {list(params.joint_names)}; trajectory_in -> '
            f'trajectory_out (effort_tolerance {own["effort_tolerance"]:g} N)')

    # --- parameters -----------------------------------------------------------------

    def _on_set(self, parameters):
        for p in parameters:
            reason = _refusal(p.name, p.value) if p.name in PARAMETERS else None
            if reason:
                self.get_logger().warn(f'refused parameter change: {reason}')
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters):
        for p in parameters:
            if p.name in ('model_terms', 'max_acceleration'):
                self._output.model = self._feedforward(self._output.model.params)
            elif p.name == 'stamp_gap_timeout':
                self._estimator = AccelerationEstimator(p.value)  # restarts the history
            elif p.name == 'min_stamp_spacing':
                self._min_spacing = round(p.value * 1e9)
            elif p.name == 'stale_after':
                self._stale_after = round(p.value * 1e9)
            elif p.name == 'effort_tolerance':
                self._trajectories.effort_tolerance = p.value

    def _feedforward(self, params):
        """A Feedforward of `params` with the node's current terms and bound."""
        return Feedforward.of(params, self.get_parameter('model_terms').value,
                              self.get_parameter('max_acceleration').value,
                              self._output.model.revision + 1)

    def _check_robot(self, params):
        """Refuse a robot under which the last setpoint would get no force."""
        self._output.check(self._feedforward(params))

    def _apply_robot(self, params):
        self._output.model = self._feedforward(params)
        if self._reader is not None:   # its shortcut reads the robot's joint names
            self._reader = JointStateReader(params.joint_names)

    # --- setpoints ------------------------------------------------------------------

    def _on_batch(self, msgs):
        """The setpoints of one wake-up, oldest first. When the node has fallen behind
        (a backlog spanning more than stale_after), the older ones are stale: a force
        published for them now would reach the drive too late to act at its stamp."""
        cutoff = None
        if len(msgs) > 1 and self._stale_after:
            cutoff = max(map(_planned_ns, msgs)) - self._stale_after
        for msg in msgs:
            self._guarded(msg, cutoff is None or _planned_ns(msg) >= cutoff)

    def _lost(self, count):
        self._counters.count('queue_drops', count)
        self._counters.warn('queue_drops', f'{count} setpoints lost in the queue before this '
                            f'one (the node fell behind, or qos_depth is too small)')

    def _guarded(self, msg, serve=True):
        """The last line of defence: a bug met by one message must not stop the stream."""
        try:
            self._handle(msg, serve)
        except Exception as error:  # noqa: BLE001 (counted, logged, the node goes on)
            self._counters.problem(INTERNAL_ERROR, f'no force for this setpoint: '
                                   f'{type(error).__name__}: {error}', error=True)

    def _setpoint(self, msg, serve=True):
        """sensor_msgs/JointState: position, velocity; qdd from the velocity history.
        Without `serve` (stale) the velocity enters the history, no force is published."""
        start = time.perf_counter_ns()
        self._counters.count('received')
        try:   # the bytes DDS carries (raw subscription): no Python message built
            sec, nanosec, names, position, velocity, _ = self._reader.fields(msg)
            q, qd = pick_joints(names, (('position', position), ('velocity', velocity)),
                                self._output.model.params.joint_names)
        except MessageError as error:
            return self._drop(error.reason, f'setpoint dropped: {error}')
        stamp = self._stamp(sec * NS_PER_S + nanosec, 0)
        if stamp is None or not self._in_order(stamp, 'the acceleration history restarts'):
            return
        qdd, order = self._estimator.update(stamp, qd)
        if order in (START_ASSUMED, START_TWO_POINT):
            self._counters.count('start_samples')
        if not serve:
            return self._stale(stamp)
        if not self._publish(stamp, q, qd, qdd, start):
            self._estimator.undo()   # a refused setpoint never becomes history

    def _setpoint_full(self, msg, serve=True):
        """trajectory_msgs/JointTrajectory with one point: exact (q, qd, qdd)."""
        start = time.perf_counter_ns()
        self._counters.count('received')
        try:
            if len(msg.points) != 1:
                raise MessageError('point_count', f'{len(msg.points)} points, expected 1')
            offset, q, qd, qdd = trajectory_point_arrays(
                msg, self._output.model.params.joint_names, lists=True)
        except MessageError as error:
            return self._drop(error.reason, f'setpoint dropped: {error}')
        stamp = self._stamp(stamp_ns(msg.header.stamp), offset)
        if stamp is None or not self._in_order(stamp, 'a new stream starts'):
            return
        if not serve:
            return self._stale(stamp)
        self._publish(stamp, q, qd, qdd, start)

    def _stale(self, stamp):
        self._counters.count('stale')
        self._counters.warn('stale', f'setpoint {stamp} ns is stale: the node fell more than '
                            f'stale_after {self._stale_after * 1e-9:g} s behind, newer '
                            'setpoints are served first')

    def _in_order(self, stamp, restart):
        """Whether a setpoint's planned time [ns] comes after the last one's by at least
        min_stamp_spacing (then it is the last one); if not, it is dropped and counted, and
        an older one restarts the stream (`restart` says what that means)."""
        last = self._last_stamp
        if last is not None and stamp < last:
            self._estimator.reset()
            self._last_stamp = None
            self._drop('stamp_backwards', f'setpoint dropped: planned time {stamp} ns is older '
                       f'than the last ({last} ns); {restart} with the next setpoint')
            return False
        if last is not None and stamp == last:
            self._drop('stamp_repeated', f'setpoint dropped: planned time {stamp} ns repeats '
                       'the last one')
            return False
        if last is not None and stamp - last < self._min_spacing:
            self._drop('stamp_too_close', f'setpoint dropped: planned time {stamp} ns is '
                       f'{(stamp - last) * 1e-3:.3f} us after the last, closer than '
                       f'min_stamp_spacing {self._min_spacing * 1e-3:g} us (a stamp glitch, '
                       'or two publishers on one topic)')
            return False
        self._last_stamp = stamp
        return True

    def _stamp(self, stamp, offset):
        """The planned time [ns]: the header stamp [ns] + offset; a zero header stamp is
        replaced by the receive time. None if the planned time is not a valid
        builtin_interfaces/Time (the message is dropped)."""
        if stamp == 0:
            stamp = self.get_clock().now().nanoseconds
            self._counters.count('stamp_zero')
            self._counters.warn('stamp_zero', 'setpoint stamp is 0: the receive time stands in')
        planned = stamp + offset
        if not 0 < planned < TIME_LIMIT_NS:
            self._drop('stamp_out_of_range', f'setpoint dropped: planned time {planned} ns '
                       f'(stamp {stamp} + time_from_start {offset}) is not in (0, 2^31 s)')
            return None
        return planned

    def _publish(self, stamp, q, qd, qdd, start):
        """Publish the command of one state (planned time [ns]); whether it got a force."""
        if not self._output.send(stamp, q, qd, qdd):
            return False
        self._counters.count('published')
        self._latencies.append(time.perf_counter_ns() - start)
        return True

    def _drop(self, reason, text):
        self._counters.problem(reason, text)

    def _publish_diagnostics(self):
        now = time.monotonic()
        elapsed = max(now - self._window_start, 1e-9)
        window, total = self._counters.take_window(), self._counters.total
        latencies, self._latencies = self._latencies, []
        self._window_start = now
        dropped = sum(window[r] for r in DROP_REASONS + OVERLOAD_REASONS)
        refused = sum(window[r] for r in REFUSE_REASONS + (INTERNAL_ERROR,))
        saturated = window['force_saturated']
        trajectories_refused = self._trajectories.refused_since_report()
        if refused or trajectories_refused:
            level = DiagnosticStatus.ERROR
            message = '; '.join(filter(None, [
                refused and f'{refused} setpoints without force',
                trajectories_refused and f'{trajectories_refused} trajectories refused'])) + \
                f' in the last {elapsed:.1f} s'
        elif dropped or saturated:
            level = DiagnosticStatus.WARN
            message = '; '.join(filter(None, [
                dropped and f'{dropped} setpoints dropped',
                saturated and f'{saturated} efforts clipped to the force limit'])) + \
                f' in the last {elapsed:.1f} s'
        else:
            level = DiagnosticStatus.OK
            message = 'ok' if window['received'] else 'no setpoints'
        if latencies:
            p50, p99, top = np.percentile(np.array(latencies) * 1e-3, (50, 99, 100))
        else:
            p50 = p99 = top = 0.0
        values = {
            'input topic': INPUT_TOPICS[self._source],
            'acceleration source': self._source,
            'qos': self._qos_text,
            'input rate [Hz]': f'{window["received"] / elapsed:.1f}',
            'processing latency p50 [us]': f'{p50:.1f}',
            'processing latency p99 [us]': f'{p99:.1f}',
            'processing latency max [us]': f'{top:.1f}',
            'received': total['received'],
            'published': total['published'],
            'dropped': sum(total[r] for r in DROP_REASONS),
            **{f'dropped {r}': total[r] for r in DROP_REASONS},
            'stale (no force, the node behind)': total['stale'],
            'queue drops': total['queue_drops'],
            f'refused {INTERNAL_ERROR}': total[INTERNAL_ERROR],
            **self._output.diagnostics(),
            'stamped with receive time': total['stamp_zero'],
            'acceleration start samples': total['start_samples'],
            'last error': self._counters.last_error,
            'min stamp spacing [us]': f'{self._min_spacing * 1e-3:g}',
            **self._trajectories.diagnostics(),
        }
        publish_status(self, self._diagnostics, DIAGNOSTIC_NAME, level, message, values)


    def destroy_node(self):
        self._trajectories.stop()   # a running annotation ends before its publisher goes
        return super().destroy_node()


def _planned_ns(msg):
    """A setpoint's planned time [ns] for staleness (a zero stamp, or bytes not in
    little-endian CDR: now, never stale)."""
    if isinstance(msg, bytes):
        sec, nanosec = read_stamp(msg)
        return sec * NS_PER_S + nanosec if sec or nanosec else TIME_LIMIT_NS
    stamp = msg.header.stamp
    if not stamp.sec and not stamp.nanosec:
        return TIME_LIMIT_NS
    planned = stamp_ns(stamp)
    points = getattr(msg, 'points', None)
    if points:
        planned += duration_ns(points[0].time_from_start)
    return planned


def _refusal(name, value):
    """Why an own parameter value is refused (naming the parameter), or None."""
    choices = PARAMETERS[name][2]
    if choices is not None and value not in choices:
        return f'{name}: must be one of {", ".join(choices)}, got {value!r}'
    if name == 'effort_tolerance' and 0 < value < MIN_EFFORT_TOLERANCE:
        return (f'effort_tolerance: 0 (the points as given) or at least '
                f'{MIN_EFFORT_TOLERANCE:g} N, got {value!r}')
    return None


def main():
    run(DynamicsNode)


if __name__ == '__main__':
    main()
