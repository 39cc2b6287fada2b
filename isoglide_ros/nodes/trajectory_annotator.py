"""Whole trajectories through the dynamics node: ``trajectory_in`` -> ``trajectory_out`` with
``effort`` filled (the part of the dynamics node beside its setpoint stream).

For each trajectory_msgs/JointTrajectory on ``trajectory_in`` (any number of points, joints
matched by name) it publishes the same trajectory on ``trajectory_out``: header, joint order,
the points' fields and times as given, ``effort`` = the drive forces [N] of the state JTC
commands at each point (isoglide_ros.planning.jtc: the spline JTC runs, quintic, cubic or linear by
the fields given). With ``effort_tolerance`` > 0 points are inserted on that spline until
JTC's linear interpolation of the efforts stays within the tolerance of the model's force.

A trajectory with a point (or a stretch between points) out of reach, inside the
singularity margin or over a drive's rating, a malformed one, or one whose tolerance cannot
be met is refused as a whole: nothing is published; the reason and the first failing point
are logged and counted (/diagnostics, through the dynamics node).

The work runs in a thread of its own (nodes/worker.py says why), one trajectory at a time,
in order of arrival.
"""

import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.errors import (
    DriveLimitError, MessageError, OutOfReachError, SingularityError, TrajectoryError)
from isoglide_ros.reasons import TRAJECTORY_REASONS, Reason
from isoglide_ros.planning.jtc import JointTrajectorySpline, annotate_trajectory
from isoglide_ros.nodes.convert import annotated_message, trajectory_arrays
from isoglide_ros.nodes.diagnostics import Counters
from isoglide_ros.nodes.lifecycle import publisher
from isoglide_ros.nodes.worker import Worker

INPUT_TOPIC, OUTPUT_TOPIC = 'trajectory_in', 'trajectory_out'
DEPTH = 10   # trajectories waiting (subscription, publisher and the worker's queue)
# reliable, volatile: one message is a whole move and must not be lost; not transient local,
# a JTC (re)connecting would run a stale move
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                 reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
REFUSE_REASONS = TRAJECTORY_REASONS


class TrajectoryAnnotator:
    """The trajectory_in subscription, the trajectory_out publisher and their worker.

    Args:
        node: the rclpy node.
        model: a callable returning the Feedforward in force (read once per trajectory).
        effort_tolerance: [N], 0 for the points as given; set the attribute to change it.
    """

    def __init__(self, node, model, effort_tolerance):
        self.effort_tolerance = effort_tolerance
        self._model = model
        self._node = node
        self._logger = node.get_logger()
        # touched by the worker thread only; the executor's thread reads .total
        self.counters = Counters(self._logger, REFUSE_REASONS + (
            'received', 'annotated', 'points_in', 'points_added'))
        self.last_bound = None         # N, of the last annotated trajectory (with tolerance)
        self.last_time = None          # s, its wall time in the worker
        self.queue_full = 0            # counted in the executor's thread
        self._reported = 0             # refusals up to the last report
        self._pub = publisher(node, JointTrajectory, OUTPUT_TOPIC, QOS)
        self._worker = Worker(f'{node.get_name()} trajectories', DEPTH, self._crashed)
        node.create_subscription(JointTrajectory, INPUT_TOPIC, self._received, QOS)

    def _received(self, msg):
        if not getattr(self._node, 'active', True):
            self._logger.warn('trajectory_in ignored: the node is not active')
            return
        if not self._worker.submit(self._annotate, msg):
            self.queue_full += 1
            self._logger.error(f'trajectory refused: {DEPTH} trajectories wait already '
                               f'(the node annotates one at a time) [{self.queue_full} so far]')

    def _annotate(self, msg):
        """One trajectory, in the worker thread: publish it annotated, or refuse it."""
        start = time.perf_counter()
        model, tolerance = self._model(), self.effort_tolerance or None
        counters = self.counters
        counters.count('received')
        counters.count('points_in', len(msg.points))
        what = f'trajectory of {len(msg.points)} points refused'
        try:
            arrays = trajectory_arrays(msg, model.params.joint_names)
        except MessageError as error:
            return self._refuse(error.reason, f'{what}: {error}')
        try:
            spline = JointTrajectorySpline(arrays.times, arrays.positions, arrays.velocities,
                                           arrays.accelerations)
        except TrajectoryError as error:
            return self._refuse(Reason.TIMES, f'{what}: {error}')
        try:
            points = annotate_trajectory(model.params, spline, model.terms, tolerance)
            out = annotated_message(msg, arrays, points)
        except OutOfReachError as error:
            return self._refuse(Reason.OUT_OF_REACH, f'{what}: {error}')
        except SingularityError as error:
            return self._refuse(Reason.SINGULARITY, f'{what}: {error}')
        except DriveLimitError as error:
            return self._refuse(Reason(f'{error.kind}_over_limit'), f'{what}: {error}')
        except TrajectoryError as error:
            return self._refuse(Reason.TOLERANCE, f'{what}: {error}')
        self._pub.publish(out)
        counters.count('annotated')
        counters.count('points_added', points.added)
        self.last_bound = points.bound
        self.last_time = time.perf_counter() - start

    def _refuse(self, reason, text):
        self.counters.problem(reason, text, error=True)

    def _crashed(self, error):
        self._refuse(Reason.INTERNAL_ERROR, f'trajectory refused: {type(error).__name__}: {error}')

    def refused_since_report(self):
        """Trajectories refused since the last call (executor's thread)."""
        total = sum(self.counters.total[r] for r in REFUSE_REASONS) + self.queue_full
        count, self._reported = total - self._reported, total
        return count

    def diagnostics(self):
        """The trajectory path's counts, as /diagnostics values."""
        total = self.counters.total
        bound = self.last_bound
        return {
            'trajectory effort_tolerance [N]': f'{self.effort_tolerance:g}',
            'trajectories received': total['received'],
            'trajectories annotated': total['annotated'],
            'trajectory points received': total['points_in'],
            'trajectory points added': total['points_added'],
            'trajectories refused': sum(total[r] for r in REFUSE_REASONS) + self.queue_full,
            **{f'trajectories refused {r}': total[r] for r in REFUSE_REASONS},
            'trajectories refused queue_full': self.queue_full,
            'last trajectory bound [N]': '' if bound is None else f'{bound:.3g}',
            'last trajectory annotation [ms]': ('' if self.last_time is None
                                                else f'{self.last_time * 1e3:.1f}'),
            'last trajectory error': self.counters.last_error,
        }

    def stop(self):
        self._worker.stop()
