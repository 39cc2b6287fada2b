"""Joint-space trajectories for the Isoglide T3: quintic and Ruckig jerk-limited moves.

Both planners go from any current state (q, qd, qdd) to a goal at rest and return an
object with a ``duration`` [s] and ``at(t) -> (q, qd, qdd)``, vectorized over t. Time is
the trajectory's own, from 0 at the start state; outside [0, duration] it is clipped, so
after the end the trajectory holds the goal at rest.

- :func:`plan_quintic`: per axis, the fifth-degree polynomial that meets the start state
  and the goal at rest; from rest it is the paper's q1 + dq (10 s^3 - 15 s^4 + 6 s^5),
  s = t / T (section 5). The duration is given, or the shortest one within the limits.
- :func:`plan_ruckig`: time-optimal and jerk-limited, from the `ruckig` package
  (community edition), the axes time-synchronized: from rest a straight line in joint
  space, as the paper's linear move.
- :func:`check_path`: the whole path against the workspace (reach and singularity margin),
  before a goal is accepted.

Ruckig's community edition ignores position limits and cannot plan through intermediate
waypoints offline: the workspace is checked here instead, and a goal list is a sequence
of rest-to-rest moves.

States are arrays of shape (3,) in the order a, b, c, SI units. No ROS import.
"""

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import ruckig

from isoglide_ros.constants import AXES
from isoglide_ros.errors import StateError, TrajectoryError, WorkspaceError
from isoglide_ros.model.kinematics import as_states, passive_angles
from isoglide_ros.model.types import ArrayLike, FloatArray, State
from isoglide_ros.planning.move import Move

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

RUCKIG_MAX_DURATION = 7e3   # s, the longest trajectory Ruckig computes
QUINTIC_MAX_DURATION = 7e3  # s, the longest quintic the shortest-duration search tries
DEFAULT_SPACING = 1e-3      # m, the largest path step check_path uses
_REL = 1e-12                # relative slack on limit checks (rounding of the peaks)


# Quintic to a goal at rest, in s = t / T: q(s) = q0 + D b1(s) + V b2(s) + A b3(s) with
# D = goal - q0, V = qd0 T, A = qdd0 T^2. Coefficients of 1, s, ..., s^5 (low first).
_BASIS = np.array([
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],     # D: the paper's 10 s^3 - 15 s^4 + 6 s^5
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],      # V
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],      # A
])
_POWERS = np.arange(6)
_D1 = _BASIS[:, 1:] * _POWERS[1:]           # d/ds: coefficients of 1 .. s^4
_D2 = _D1[:, 1:] * _POWERS[1:5]             # d2/ds2: 1 .. s^3
_PAPER_V = 15.0 / 8.0                       # peak of b1' (at s = 1/2)
_PAPER_A = 10.0 / math.sqrt(3.0)            # peak of |b1''| (at s = 1/2 -+ sqrt(3)/6)


def as_vector(name: str, value: ArrayLike) -> FloatArray:
    """`value` as a finite (3,) float array (one state, a goal), or StateError naming
    `name`."""
    array = as_states(name, value)
    if array.shape != (3,):
        raise StateError(f'{name}: expected 3 values (axes a, b, c), got shape '
                         f'{array.shape}')
    return array


def axis_limits(name: str, value: ArrayLike) -> FloatArray:
    """Per-axis limits (3,): 3 finite values > 0, or a scalar for every axis; else
    TrajectoryError (StateError for a wrong shape or a NaN) naming `name`."""
    array = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy() \
        if np.ndim(value) == 0 else as_vector(name, value)
    if not (np.isfinite(array).all() and (array > 0).all()):
        raise TrajectoryError(f'{name}: every axis limit must be finite and > 0, got '
                              f'{array.tolist()}')
    return array


class QuinticTrajectory:
    """Per-axis fifth-degree polynomials from a start state to a goal at rest.

    Attributes:
        duration: T [s].
        start: (q, qd, qdd) at t = 0, each (3,) [m, m/s, m/s^2].
        goal: q at t = T, (3,) [m] (velocity and acceleration 0).
    """

    def __init__(self, start_q: ArrayLike, start_qd: ArrayLike, start_qdd: ArrayLike,
                 goal: ArrayLike, duration: float) -> None:
        self.start: State = _start_state(start_q, start_qd, start_qdd)
        self.goal = as_vector('goal', goal)
        duration = float(duration)
        if not (math.isfinite(duration) and duration >= 0):
            raise TrajectoryError(f'duration must be finite and >= 0, got {duration!r} s')
        q0, qd0, qdd0 = self.start
        if duration == 0 and not (np.array_equal(q0, self.goal) and not qd0.any()
                                  and not qdd0.any()):
            raise TrajectoryError('duration 0 s: only a start at rest on the goal')
        self.duration = duration
        # weights of the basis per axis: (3 basis, 3 axes)
        self._weights = np.stack([self.goal - q0, qd0 * duration, qdd0 * duration ** 2])
        self._poly = [self._weights.T @ b for b in (_BASIS, _D1, _D2)]  # (3 axes, deg+1)
        self._lists = [p.tolist() for p in self._poly]
        self._scales: tuple[float, ...] = ((1.0, 1.0 / duration, 1.0 / duration ** 2)
                                           if duration else ())

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (N, 3) for N times."""
        if isinstance(t, (int, float)):
            return self._at_scalar(float(t))
        times = np.asarray(t, dtype=float)
        q0, qd0, qdd0 = self.start
        if self.duration == 0:
            shape = times.shape + (3,)
            return (np.broadcast_to(self.goal, shape).copy(), np.zeros(shape),
                    np.zeros(shape))
        s = np.clip(times / self.duration, 0.0, 1.0)[..., None]
        q = q0 + _horner(self._poly[0], s)
        qd = _horner(self._poly[1], s) * self._scales[1]
        qdd = _horner(self._poly[2], s) * self._scales[2]
        # the ends exactly, not their rounding: the start state, the goal at rest
        start, end = s[..., 0] <= 0.0, s[..., 0] >= 1.0
        q[start], qd[start], qdd[start] = q0, qd0, qdd0
        q[end], qd[end], qdd[end] = self.goal, 0.0, 0.0
        return q, qd, qdd

    def _at_scalar(self, t: float) -> State:
        """at(t) for one time on Python floats (a setpoint stream's hot path)."""
        if not t < self.duration:
            return self.goal.copy(), np.zeros(3), np.zeros(3)
        if not t > 0:
            q0, qd0, qdd0 = self.start
            return q0.copy(), qd0.copy(), qdd0.copy()
        s = t / self.duration
        out = []
        for coeffs, scale in zip(self._lists, self._scales):
            values = []
            for c in coeffs:
                value = c[-1]
                for ci in c[-2::-1]:
                    value = value * s + ci
                values.append(value * scale)
            out.append(values)
        return self.start[0] + out[0], np.array(out[1]), np.array(out[2])

    @property
    def peak_velocity(self) -> FloatArray:
        """Largest |qd| of each axis over the move, exact (3,) [m/s]."""
        if self.duration == 0:
            return np.zeros(3)
        return _abs_max(self._poly[1]) / self.duration

    @property
    def peak_acceleration(self) -> FloatArray:
        """Largest |qdd| of each axis over the move, exact (3,) [m/s^2]."""
        if self.duration == 0:
            return np.zeros(3)
        return _abs_max(self._poly[2]) / self.duration ** 2

    @property
    def speed_bound(self) -> float:
        """An upper bound of the joint-space speed |qd| over the move [m/s]."""
        return float(np.linalg.norm(self.peak_velocity))


def _start_state(start_q: ArrayLike, start_qd: ArrayLike, start_qdd: ArrayLike) -> State:
    """A start state of 3 finite (3,) arrays, or StateError naming the bad one."""
    return (as_vector('start_q', start_q), as_vector('start_qd', start_qd),
            as_vector('start_qdd', start_qdd))


def _horner(coeffs: FloatArray, s: FloatArray) -> FloatArray:
    """Per-axis polynomials (3, n) (low first) at s (..., 1) -> (..., 3)."""
    out = np.zeros(s.shape[:-1] + (3,)) + coeffs[:, -1]
    for c in coeffs[:, -2::-1].T:
        out = out * s + c
    return out


def _abs_max(coeffs: FloatArray) -> FloatArray:
    """max over s in [0, 1] of |p(s)| for each axis's polynomial (3, n) (low first),
    exactly: at the ends and at the real roots of p' inside (eigenvalues of companion
    matrices, all axes in one call)."""
    if coeffs.shape[1] == 1:
        return np.abs(coeffs[:, 0])
    derivative = coeffs[:, 1:] * np.arange(1, coeffs.shape[1])     # (3, n - 1)
    candidates: list[np.ndarray] = [np.zeros((3, 1)), np.ones((3, 1))]
    lead = derivative[:, -1]
    regular = np.abs(lead) > 1e-12 * np.abs(derivative).max(1)
    if derivative.shape[1] > 1 and regular.all():
        k = derivative.shape[1] - 1
        companion = np.zeros((3, k, k))
        companion[:, 1:, :-1] = np.eye(k - 1)
        companion[:, :, -1] = -derivative[:, :-1] / lead[:, None]
        candidates.append(np.linalg.eigvals(companion))
    elif derivative.shape[1] > 1:   # a vanishing leading term: per axis, any degree
        roots = [np.roots(d[::-1]) if np.any(d) else np.zeros(0) for d in derivative]
        width = max(len(r) for r in roots)
        candidates.append(np.array([np.pad(r.astype(complex), (0, width - len(r)),
                                           constant_values=np.nan) for r in roots]))
    s = np.concatenate(candidates, axis=1)
    inside = (np.abs(s.imag) < 1e-9) & (s.real >= 0.0) & (s.real <= 1.0)
    s = np.where(inside, s.real, 0.0)
    values = np.zeros(s.shape)
    for c in coeffs.T[::-1]:                                          # Horner, per axis
        values = values * s + c[:, None]
    return np.abs(values).max(1)


def plan_quintic(start_q: ArrayLike, start_qd: ArrayLike, start_qdd: ArrayLike,
                 goal: ArrayLike, duration: float | None = None,
                 max_velocity: ArrayLike | None = None,
                 max_acceleration: ArrayLike | None = None) -> 'QuinticTrajectory':
    """A quintic move from a start state to `goal` at rest.

    Args:
        start_q, start_qd, start_qdd: the start state, (3,) each [m, m/s, m/s^2].
        goal: the joint goal, (3,) [m].
        duration: T [s]; None (or 0 with limits given) for the shortest T within the limits.
        max_velocity, max_acceleration: per-axis limits, (3,) or a scalar [m/s, m/s^2].
            With a duration they are checked; without one they fix the shortest T.

    Returns:
        QuinticTrajectory. From rest it is q1 + dq (10 s^3 - 15 s^4 + 6 s^5), s = t / T.

    Raises:
        TrajectoryError: bad limits or duration; the given duration breaks a limit; no
            duration keeps the move within the limits (a start beyond them).
        StateError: a state or the goal is not finite.
    """
    q0, qd0, qdd0 = _start_state(start_q, start_qd, start_qdd)
    end = as_vector('goal', goal)
    if (max_velocity is None) != (max_acceleration is None):
        raise TrajectoryError('give both max_velocity and max_acceleration, or neither')
    limits = None
    if max_velocity is not None and max_acceleration is not None:
        limits = (axis_limits('max_velocity', max_velocity),
                  axis_limits('max_acceleration', max_acceleration))
    if duration is not None and duration != 0:
        trajectory = QuinticTrajectory(q0, qd0, qdd0, end, duration)
        if limits is not None:
            _check_quintic_limits(trajectory, *limits)
        return trajectory
    if limits is None:
        raise TrajectoryError('the shortest quintic needs max_velocity and max_acceleration')
    return QuinticTrajectory(q0, qd0, qdd0, end,
                             _shortest_quintic(q0, qd0, qdd0, end, *limits))


def _check_quintic_limits(trajectory: 'QuinticTrajectory', vmax: FloatArray,
                          amax: FloatArray) -> None:
    for name, peak, limit, unit in (
            ('velocity', trajectory.peak_velocity, vmax, 'm/s'),
            ('acceleration', trajectory.peak_acceleration, amax, 'm/s^2')):
        over = peak > limit * (1 + _REL)
        if over.any():
            k = int(np.argmax(over))
            raise TrajectoryError(
                f'a {trajectory.duration:g} s quintic breaks the {name} limit of axis '
                f'{AXES[k]}: peak {peak[k]:.6g} > {limit[k]:.6g} {unit}')


def _fits(q0: FloatArray, qd0: FloatArray, qdd0: FloatArray, goal: FloatArray,
          duration: float, vmax: FloatArray, amax: FloatArray) -> bool:
    trajectory = QuinticTrajectory(q0, qd0, qdd0, goal, duration)
    return bool(np.all(trajectory.peak_velocity <= vmax * (1 + _REL))
                and np.all(trajectory.peak_acceleration <= amax * (1 + _REL)))


def _shortest_quintic(q0: FloatArray, qd0: FloatArray, qdd0: FloatArray, goal: FloatArray,
                      vmax: FloatArray, amax: FloatArray) -> float:
    """The shortest T [s] that keeps every axis within vmax and amax.

    From rest the peaks are closed-form (15/8 |dq| / T and 10/sqrt(3) |dq| / T^2). From a
    moving start the peaks are not monotonic in T (a start acceleration drives the speed
    up as T grows), so T is searched on a geometric grid (ratio 1.04) with the peaks
    sampled, then bisected (to 1e-7 T) on the exact peaks (roots of the derivatives).
    """
    delta = np.abs(goal - q0)
    if not qd0.any() and not qdd0.any():
        if not delta.any():
            return 0.0
        return float(max(np.max(_PAPER_V * delta / vmax),
                         np.max(np.sqrt(_PAPER_A * delta / amax))))
    for name, value, limit in (('velocity', qd0, vmax), ('acceleration', qdd0, amax)):
        if np.any(np.abs(value) > limit * (1 + _REL)):
            raise TrajectoryError(f'the start {name} {value.tolist()} is beyond the limits '
                                  f'{limit.tolist()}: no quintic keeps within them')
    grid = np.geomspace(1e-3, QUINTIC_MAX_DURATION, 400)           # ratio 1.04
    s = np.linspace(0.0, 1.0, 65)
    weights = np.stack([goal - q0, qd0, qdd0])                      # (3 basis, 3 axes)
    d1 = np.polynomial.polynomial.polyval(s, _D1.T).T               # (ns, 3 basis)
    d2 = np.polynomial.polynomial.polyval(s, _D2.T).T
    scale_v = np.stack([1 / grid, np.ones_like(grid), grid], -1)    # D/T, V/T, A/T
    scale_a = np.stack([1 / grid ** 2, 1 / grid, np.ones_like(grid)], -1)
    v = np.abs(np.tensordot(scale_v, d1[:, :, None] * weights, ([1], [1]))).max(1)
    a = np.abs(np.tensordot(scale_a, d2[:, :, None] * weights, ([1], [1]))).max(1)
    sampled = (v <= vmax).all(1) & (a <= amax).all(1)   # necessary: samples miss peaks
    for i in np.flatnonzero(sampled):
        if _fits(q0, qd0, qdd0, goal, grid[i], vmax, amax):
            break
    else:
        raise TrajectoryError(f'no quintic duration up to {QUINTIC_MAX_DURATION:g} s keeps '
                              f'within the limits from the start state qd={qd0.tolist()}, '
                              f'qdd={qdd0.tolist()}')
    low, high = (grid[i - 1] if i else 0.0), grid[i]   # low breaks a limit, high fits
    while high - low > 1e-7 * high:
        middle = 0.5 * (low + high)
        if _fits(q0, qd0, qdd0, goal, middle, vmax, amax):
            high = middle
        else:
            low = middle
    return float(high)


class RuckigTrajectory:
    """A time-optimal, jerk-limited move computed by Ruckig (community edition).

    Attributes:
        duration: [s].
        start: (q, qd, qdd) at t = 0, each (3,).
        goal: q at the end, (3,) [m] (at rest).
        max_velocity, max_acceleration, max_jerk: the limits it was planned with, (3,).
    """

    def __init__(self, trajectory: Any, start: State, goal: FloatArray, max_velocity: FloatArray,
                 max_acceleration: FloatArray, max_jerk: FloatArray) -> None:
        self._trajectory = trajectory   # a ruckig.Trajectory
        self.duration = float(trajectory.duration)
        self.start = start
        self.goal = goal
        self.max_velocity = max_velocity
        self.max_acceleration = max_acceleration
        self.max_jerk = max_jerk

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (N, 3) for N times."""
        if isinstance(t, (int, float)):
            if not t < self.duration:
                return self.goal.copy(), np.zeros(3), np.zeros(3)
            q, qd, qdd = self._trajectory.at_time(max(float(t), 0.0))
            return np.array(q), np.array(qd), np.array(qdd)
        times = np.asarray(t, dtype=float)
        flat = np.clip(times.reshape(-1), 0.0, self.duration)  # Ruckig extrapolates before 0
        out = np.empty((3, flat.size, 3))
        at_time = self._trajectory.at_time
        for i, ti in enumerate(flat.tolist()):
            out[:, i] = at_time(ti)
        end = flat >= self.duration  # exactly the goal at rest, not its rounding
        out[0, end], out[1:, end] = self.goal, 0.0
        shape = times.shape + (3,)
        return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape)

    @property
    def breakpoints(self) -> FloatArray:
        """The times [s] where the move is not smooth: the switches of Ruckig's phases
        (where the jerk steps), of its braking phase first if it has one."""
        profiles = getattr(self._trajectory, 'profiles', None)
        if not profiles:
            return np.zeros(0)
        out: list[float] = []
        for profile in profiles[0]:
            brake = np.cumsum(profile.brake.t)
            out += brake.tolist()
            out += (profile.brake.duration + np.cumsum(profile.t)).tolist()
        return np.array(out)

    @property
    def speed_bound(self) -> float:
        """An upper bound of the joint-space speed |qd| over the move [m/s].

        Within the limits each axis stays below its max velocity; a start beyond them is
        first braked at max jerk, so an axis never exceeds |qd0| + qdd0^2 / (2 jmax).
        """
        _, qd0, qdd0 = self.start
        per_axis = np.maximum(self.max_velocity,
                              np.abs(qd0) + qdd0 ** 2 / (2 * self.max_jerk))
        return float(np.linalg.norm(per_axis))


def plan_ruckig(start_q: ArrayLike, start_qd: ArrayLike, start_qdd: ArrayLike,
                goal: ArrayLike, max_velocity: ArrayLike, max_acceleration: ArrayLike,
                max_jerk: ArrayLike) -> RuckigTrajectory:
    """A time-optimal, jerk-limited move from a start state to `goal` at rest.

    The axes are synchronized: they all end together. From rest the move is the
    time-optimal straight line in joint space (the limits are first narrowed to the line's,
    see `_along_line`, so Ruckig's phase synchronization applies); from a moving start
    Ruckig phase-synchronizes if it can and otherwise falls back to time synchronization.
    The start state is met exactly, so replanning from the state of a running trajectory
    is continuous in q, qd and qdd.

    Args:
        start_q, start_qd, start_qdd: the start state, (3,) each [m, m/s, m/s^2].
        goal: the joint goal, (3,) [m].
        max_velocity, max_acceleration, max_jerk: per-axis limits, (3,) or a scalar
            [m/s, m/s^2, m/s^3].

    Returns:
        RuckigTrajectory.

    Raises:
        TrajectoryError: bad limits, Ruckig refuses the input (RuckigError) or fails, or
            the move would last longer than Ruckig's 7e3 s.
        StateError: a state or the goal is not finite.
    """
    start = _start_state(start_q, start_qd, start_qdd)
    end = as_vector('goal', goal)
    limits = [axis_limits(n, v) for n, v in zip(
        ('max_velocity', 'max_acceleration', 'max_jerk'),
        (max_velocity, max_acceleration, max_jerk))]
    if not start[1].any() and not start[2].any():
        limits = [_along_line(end - start[0], limit) for limit in limits]
    inp = ruckig.InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        s.tolist() for s in start)
    inp.target_position = end.tolist()
    inp.target_velocity = [0.0, 0.0, 0.0]
    inp.target_acceleration = [0.0, 0.0, 0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (v.tolist() for v in limits)
    inp.synchronization = ruckig.Synchronization.Phase
    trajectory = ruckig.Trajectory(3)
    try:
        result = ruckig.Ruckig(3).calculate(inp, trajectory)
    except ruckig.RuckigError as error:  # invalid input: e.g. limits Ruckig cannot use
        step = str(error).strip().split('\n')[0].replace('[ruckig] ', '').rstrip(' :')
        step = step.removesuffix(' input').rstrip(' ,:')
        raise TrajectoryError(
            f'ruckig refused the move ({step}) from q={start[0].tolist()}, '
            f'qd={start[1].tolist()}, qdd={start[2].tolist()} to {end.tolist()} with '
            f'max velocity {limits[0].tolist()}, acceleration {limits[1].tolist()}, '
            f'jerk {limits[2].tolist()}') from None
    except ValueError as error:  # the binding cannot map Ruckig's error -101 to Result
        if 'not a valid Result' not in str(error):
            raise TrajectoryError(f'ruckig failed: {error}') from None
        raise TrajectoryError(f'the move would last longer than Ruckig\'s '
                              f'{RUCKIG_MAX_DURATION:g} s (limits too low for the '
                              f'distance {np.abs(end - start[0]).tolist()} m)') from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryError(f'ruckig failed: {result!r}')
    return RuckigTrajectory(trajectory, start, end, *limits)


def _along_line(delta: FloatArray, limit: FloatArray) -> FloatArray:
    """Per-axis limits proportional to |delta|, the largest within `limit`: the limits of a
    straight line q0 + lambda delta (lambda_dot <= min_i limit_i / |delta_i|, and so on).

    With them Ruckig's phase synchronization is always possible from rest; with the plain
    per-axis limits it falls back to time synchronization, which leaves the line when the
    axes' limits are not in proportion to the move. Axes that do not move (|delta| <= 1e-12
    m) keep their limit.
    """
    moving = np.abs(delta) > 1e-12
    if not moving.any():
        return limit
    ratio = np.min(limit[moving] / np.abs(delta[moving]))
    return np.where(moving, np.minimum(ratio * np.abs(delta), limit), limit)


class Remainder:
    """The rest of a move from its time `t0` [s] on, as a move of its own (time from 0):
    what a check of the rest of a running move samples."""

    def __init__(self, move: Move, t0: float) -> None:
        self._move = move
        self._t0 = min(max(float(t0), 0.0), move.duration)
        self.duration = move.duration - self._t0
        self.goal = move.goal
        self.start = move.at(self._t0)

    def at(self, t: ArrayLike) -> State:
        """The move's (q, qd, qdd) at its time t0 + t (see Move.at)."""
        if isinstance(t, (int, float)):
            return self._move.at(self._t0 + t)
        return self._move.at(self._t0 + np.asarray(t, dtype=float))

    @property
    def speed_bound(self) -> float:
        """The whole move's bound (the rest of a move is no faster)."""
        return self._move.speed_bound


def holding(q: ArrayLike) -> QuinticTrajectory:
    """A move of duration 0 that holds q at rest (for the checks of a held position)."""
    position = as_vector('q', q)
    return QuinticTrajectory(position, np.zeros(3), np.zeros(3), position, 0.0)


def path_spacing(params: 'RobotParams') -> float:
    """The largest path step [m] that check_path may take for this robot.

    An arm's distance rho from B_j to D_j changes no faster than q (rho is the in-plane
    part of q plus a constant), so between two accepted samples a step h lets the path
    reach at most h / 2 closer to a singularity than the samples are. Refusing states with
    |sin phi2| below the margin keeps rho a band away from the stretched (l2 + l3) and
    folded (|l2 - l3|) values; with h at most half the narrowest band, a path accepted
    point by point never reaches a singular or out-of-reach state, and a dip out and back
    in deeper than h / 2 is caught. For the default robot the stretched band is 1.6 mm,
    so h = 0.79 mm; h is never above DEFAULT_SPACING = 1 mm.
    """
    cos_margin = math.sqrt(1.0 - params.singularity_margin ** 2)
    bands = []
    for arm in params.arms:
        l2, l3 = arm.link2.length, arm.link3.length
        stretched = l2 + l3 - math.sqrt(l2 * l2 + l3 * l3 + 2 * l2 * l3 * cos_margin)
        folded = math.sqrt(l2 * l2 + l3 * l3 - 2 * l2 * l3 * cos_margin) - abs(l2 - l3)
        bands += [stretched, folded]
    return min(DEFAULT_SPACING, 0.5 * min(bands))


def check_path(params: 'RobotParams', trajectory: Move,
               spacing: float | None = None) -> FloatArray:
    """Check the whole path against the workspace, in one vectorized model call.

    The path is sampled in time at a step that bounds the distance travelled between two
    samples by `spacing` (speed_bound * dt <= spacing), ends included (:func:`sample_path`).

    Args:
        params: RobotParams.
        trajectory: a Move (QuinticTrajectory, RuckigTrajectory, ...).
        spacing: the largest path step [m]; default :func:`path_spacing` (why: see there).

    Returns:
        The sample times [s], (N,).

    Raises:
        OutOfReachError, SingularityError: at the first failing sample; the message names
            its time and q, and the error carries them as ``time`` [s] and ``q`` (3,).
    """
    times, q, _, _ = sample_path(params, trajectory, spacing)
    raise_path_failure(params, trajectory, times, q)
    return times


def sample_path(params: 'RobotParams', trajectory: Move, spacing: float | None = None,
                times: ArrayLike = ()) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The states at which a whole path is checked: at a step in time that bounds the
    distance travelled between two samples by `spacing` (default :func:`path_spacing`),
    ends included, and at the given `times` [s] too, in time order.

    Returns:
        (times [s] (N,), q, qd, qdd (N, 3)).
    """
    step = path_spacing(params) if spacing is None else float(spacing)
    if not step > 0:
        raise TrajectoryError(f'spacing must be > 0, got {step!r} m')
    count = int(math.ceil(trajectory.duration * trajectory.speed_bound / step)) + 1
    grid = np.linspace(0.0, trajectory.duration, max(count, 2))
    if np.size(times):
        grid = np.union1d(grid, times)
    q, qd, qdd = trajectory.at(grid)
    return grid, q, qd, qdd


def raise_path_failure(params: 'RobotParams', trajectory: Move, times: FloatArray,
                       q: FloatArray) -> None:
    """Raise check_path's error for the first sample (times [s], q (N, 3)) outside the
    workspace; return if there is none."""
    failing = first_workspace_failure(params, q)
    if failing is None:
        return
    first, error, reason = failing
    failure = type(error)(f'path at t={times[first]:.4f} s of '
                          f'{trajectory.duration:.4f} s: {reason}')
    failure.time = float(times[first])
    failure.q = q[first].copy()
    raise failure from None


def first_workspace_failure(params: 'RobotParams', q: FloatArray
                            ) -> tuple[int, WorkspaceError, str] | None:
    """None if every state of q (N, 3) is in the workspace, else (index, the model's
    WorkspaceError for that state, its reason without the batch's 'state 0')."""
    try:
        passive_angles(params, q)
        return None
    except WorkspaceError:
        first = _first_failing(params, q)
    try:
        passive_angles(params, q[first])
    except WorkspaceError as error:
        return first, error, str(error).replace('at state 0, ', 'at ')  # a batch of one
    raise AssertionError('a failing batch whose first failing state passes')


def _first_failing(params: 'RobotParams', q: FloatArray) -> int:
    """Index of the first state of q (N, 3) that the model refuses, q as a whole failing:
    bisection on prefixes, as a batch names the first failure of one arm, not of the
    batch."""
    low, high = 0, len(q)      # q[:low] passes, q[:high] fails
    while high - low > 1:
        middle = (low + high) // 2
        try:
            passive_angles(params, q[:middle])
            low = middle
        except WorkspaceError:
            high = middle
    return low


__all__ = ['DEFAULT_SPACING', 'QUINTIC_MAX_DURATION', 'RUCKIG_MAX_DURATION', 'QuinticTrajectory',
           'Remainder', 'RuckigTrajectory', 'as_vector', 'axis_limits', 'check_path',
           'first_workspace_failure', 'holding', 'path_spacing', 'plan_quintic', 'plan_ruckig',
           'raise_path_failure', 'sample_path']
