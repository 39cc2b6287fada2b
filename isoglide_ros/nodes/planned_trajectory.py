"""The trajectory node's ``planned_trajectory``: each accepted move as one JointTrajectory that
a joint trajectory controller can run by itself.

The message: header.stamp = the move's planned start (node clock), joint_names the robot's,
points from time_from_start 0 with positions, velocities, accelerations and efforts (the
drive forces [N] of ``model_terms``), spaced so that JTC's quintic through them stays within
1e-7 m of the move and its linear interpolation of the efforts within ``effort_tolerance``
of the model's force (isoglide_ros.planning.jtc.move_trajectory). A joint_trajectory goal comes out
as its own points (and kind), the join from the node's state first.

Computed in a thread of its own (5-15 ms a move: in the tick it would skip setpoints);
published in order of acceptance. A move whose points cannot be made (a tolerance not met)
is logged and counted; the stream goes on regardless.
"""

import time

from trajectory_msgs.msg import JointTrajectory

from isoglide_ros.errors import IsoglideError
from isoglide_ros.planning.jtc import move_trajectory
from isoglide_ros.nodes.convert import trajectory_message
from isoglide_ros.nodes.diagnostics import Counters
from isoglide_ros.nodes.trajectory_annotator import QOS
from isoglide_ros.nodes.worker import Worker

TOPIC = 'planned_trajectory'
DEPTH = 10


class PlannedTrajectoryPublisher:
    """planned_trajectory's publisher and worker; `counters` are the worker's (read only
    from the node's thread)."""

    def __init__(self, node):
        self._logger = node.get_logger()
        self.counters = Counters(self._logger, ('published', 'points', 'failed',
                                                'internal_error'))
        self.last_time = None     # s, the last move's wall time in the worker
        self.queue_full = 0
        self._reported = 0
        self._pub = node.create_publisher(JointTrajectory, TOPIC, QOS)
        self._worker = Worker(f'{node.get_name()} planned_trajectory', DEPTH, self._crashed)

    def submit(self, params, terms, effort_tolerance, move, start_ns):
        """Publish `move` (planned start `start_ns` [ns]) as one trajectory, soon."""
        if not self._worker.submit(self._publish, params, terms, effort_tolerance, move,
                                   start_ns):
            self.queue_full += 1
            self._logger.error(f'planned_trajectory: {DEPTH} moves wait already; this one '
                               'is not published')

    def _publish(self, params, terms, effort_tolerance, move, start_ns):
        begin = time.perf_counter()
        try:
            points = move_trajectory(params, move, terms, effort_tolerance)
        except IsoglideError as error:
            return self.counters.problem('failed', f'planned_trajectory of the move from '
                                         f'{start_ns} ns not published: {error}', error=True)
        self._pub.publish(trajectory_message(params.joint_names, start_ns, points))
        self.counters.count('published')
        self.counters.count('points', len(points.times))
        self.last_time = time.perf_counter() - begin

    def _crashed(self, error):
        self.counters.problem('internal_error', f'planned_trajectory not published: '
                              f'{type(error).__name__}: {error}', error=True)

    def failed(self):
        total = self.counters.total
        return total['failed'] + total['internal_error'] + self.queue_full

    def failed_since_report(self):
        """Moves not published since the last call (node's thread)."""
        failed = self.failed()
        count, self._reported = failed - self._reported, failed
        return count

    def diagnostics(self):
        total = self.counters.total
        return {
            'planned trajectories published': total['published'],
            'planned trajectory points': total['points'],
            'planned trajectories failed': self.failed(),
            'last planned trajectory [ms]': ('' if self.last_time is None
                                             else f'{self.last_time * 1e3:.1f}'),
            'last planned trajectory error': self.counters.last_error,
        }

    def stop(self):
        self._worker.stop()
