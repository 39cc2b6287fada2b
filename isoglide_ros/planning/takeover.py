"""How a whole trajectory takes over from a running stream: JTC's rules.

A planner's JointTrajectory (header stamp, points with time_from_start) replaces whatever
the stream does at the current setpoint, as ros2_controllers' joint_trajectory_controller
(JTC) does: a header stamp of 0 starts the points at the current setpoint, another stamp
puts them at stamp + time_from_start. A first point after the current setpoint is joined
from the current state (JTC's segment from its state to the first point: no jump); a first
point at or before it must be where the trajectory meets the current setpoint (JTC would
jump there), within a tolerance. A trajectory that ends in the past, or whose last point is
not at rest, is refused as JTC refuses it.
"""

from typing import NamedTuple

import numpy as np

from isoglide_ros.model.types import State

from isoglide_ros.constants import NS_PER_S, q_text
from isoglide_ros.errors import TrajectoryError
from isoglide_ros.planning.jtc import JointTrajectorySpline

END_AT_REST = 1.1920929e-07   # JTC's end check: |last velocity| <= float epsilon


class TrajectoryArrays(NamedTuple):
    """A JointTrajectory's points as arrays in the robot's joint order.

    Attributes:
        times_ns: (N,) int64, each point's time_from_start [ns], as given.
        kind: 'linear' (positions), 'cubic' (+ velocities) or 'quintic' (+ accelerations):
            the segments JTC runs through the points.
        positions: (N, 3) [m]; velocities (N, 3) [m/s] and accelerations (N, 3) [m/s^2], or
            None where the points carry none.
        permutation: (3,) int, the message's column of each robot joint:
            ``message_values[:, permutation]`` is in robot order, ``np.argsort`` goes back.
    """

    times_ns: np.ndarray
    kind: str
    positions: np.ndarray
    velocities: np.ndarray | None
    accelerations: np.ndarray | None
    permutation: np.ndarray

    @property
    def times(self) -> np.ndarray:
        """time_from_start of the points [s], (N,)."""
        return self.times_ns / NS_PER_S


class Tolerances(NamedTuple):
    """How far a trajectory that starts at or before the current setpoint may be from it
    there, per axis: position [m] and velocity [m/s]."""

    position: float
    velocity: float




def take_over(arrays: TrajectoryArrays, stamp: int, start: int, state: State,
              tolerances: Tolerances) -> tuple[JointTrajectorySpline, int]:
    """JTC's spline through a trajectory's points, taking over at planned time `start` [ns]
    from `state`, the current setpoint's (q, qd, qdd).

    Args:
        arrays: the trajectory's points.
        stamp: its header stamp [ns] (0: the points count from `start`).

    Returns:
        (the spline, its planned start [ns]).

    Raises:
        TrajectoryError: it ends in the past, its last point is not at rest, or it starts at
            or before `start` away from the current setpoint.
    """
    times = arrays.times_ns
    origin = stamp or start
    end = origin + int(times[-1])
    if end < start:
        raise TrajectoryError(f'it ends {(start - end) / NS_PER_S:.6g} s before the current '
                              'setpoint: JTC refuses a trajectory that ends in the past')
    for name, values in (('velocity', arrays.velocities),
                         ('acceleration', arrays.accelerations)):
        if values is not None and np.abs(values[-1]).max() > END_AT_REST:
            raise TrajectoryError(
                f'the last point\'s {name} is {q_text(values[-1])}, not 0: the move would '
                'not end at rest (JTC refuses a last velocity that is not 0)')
    first = origin + int(times[0])
    fields = (arrays.positions, arrays.velocities, arrays.accelerations)
    if first > start:                 # JTC joins its state to the first point
        return JointTrajectorySpline((times + (origin - start)) / NS_PER_S, *fields,
                                     start=state), start
    spline = JointTrajectorySpline((times - times[0]) / NS_PER_S, *fields)
    q, qd, _ = spline.at((start - first) / NS_PER_S)   # JTC jumps to where it is now
    jump = float(np.abs(q - state[0]).max())
    speed = float(np.abs(qd - state[1]).max()) if arrays.velocities is not None else 0.0
    if jump > tolerances.position or speed > tolerances.velocity:
        where = ('its first point (time 0)' if first == start else
                 f'where it is {(start - first) / NS_PER_S:.6g} s after its first point')
        raise TrajectoryError(
            f'{where} is {jump * 1e3:.6g} mm and {speed * 1e3:.6g} mm/s from the current '
            f'setpoint q={q_text(state[0])} (start_tolerance {tolerances.position * 1e3:g} '
            f'mm, start_velocity_tolerance {tolerances.velocity * 1e3:g} mm/s): JTC would '
            'jump there; give its first point a time after the current setpoint (it is then '
            'joined) or start it at the current setpoint')
    return spline, first


__all__ = ['END_AT_REST', 'TrajectoryArrays', 'Tolerances', 'take_over']
