"""What a move is to the checks, the converters and the simulator: the Move protocol.

The planners' trajectories (:class:`~isoglide_ros.planning.trajectory.QuinticTrajectory`,
:class:`~isoglide_ros.planning.trajectory.RuckigTrajectory`,
:class:`~isoglide_ros.planning.time_optimal.TimeOptimalTrajectory`), JTC's
:class:`~isoglide_ros.planning.jtc.JointTrajectorySpline`, the rest of a running move
(:class:`~isoglide_ros.planning.trajectory.Remainder`) and an identification's
:class:`~isoglide_ros.identification.excitation.FourierExcitation` are all moves: no common
base class, the protocol says what they share.
"""

from typing import Protocol

from isoglide_ros.model.types import ArrayLike, FloatArray, State


class Move(Protocol):
    """A motion in joint space, in its own time: t = 0 at its start, t = duration at its end.

    Outside [0, duration] a move holds its ends (the start state before, the goal at rest
    after; a JointTrajectorySpline holds its last point as JTC does). A move may also have
    ``breakpoints``, the times where it is not smooth (a RuckigTrajectory's phase switches),
    which jtc.move_trajectory puts points on.
    """

    @property
    def duration(self) -> float:
        """[s], >= 0."""
        ...

    @property
    def start(self) -> State:
        """(q, qd, qdd) at t = 0, each (3,) [m, m/s, m/s^2]."""
        ...

    @property
    def goal(self) -> FloatArray:
        """q at t = duration, (3,) [m]."""
        ...

    @property
    def speed_bound(self) -> float:
        """An upper bound of the joint-space speed |qd| over the move [m/s]: the checks
        sample the path at a step in time that bounds the distance between samples."""
        ...

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: each (3,) for a scalar t, (..., 3) for an array."""
        ...


__all__ = ['Move']
