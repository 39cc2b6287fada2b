"""Time-optimal timing of the straight joint-space path to a goal, within the drive limits.

Time-optimal path parameterization (TOPP) of the line q(s) = q0 + s delta, s in [0, 1].
Along it q_dot = delta s_dot and q_ddot = delta s_ddot, so the drive forces are

    F(s) = a(s) u + b(s) x + c(s) + friction(delta s_dot),   u = s_ddot, x = s_dot^2,

with a = M(q) delta, b the velocity-quadratic terms along delta and c gravity, all from the
model (one batch of inverse_dynamics). Each drive's |F_j| <= force_limit_j, its speed
|q_dot_j| <= velocity_limit_j and, where given, the kinematic max_velocity and
max_acceleration bound (u, x) linearly at every s; friction is bounded by lines in x.

The path is cut into segments of s (path_spacing long, shorter ones next to the ends); on
each one u is constant (so x is linear in s, as in TOPP-RA), and the constraints hold at
BOTH ends of every segment with the segment's u. Between the ends the force leaves the
chord of its end values by the curvature of a, b, c only, bounded from their second
differences and taken off the limits beforehand: the timed move keeps every limit at every
instant, not only at grid points. The timing is the largest x at every s that can still
stop at the goal: a backward pass computes, segment by segment, the largest controllable x
(exact for the discretized problem: a small linear programme in (u, x) solved in closed
form) and a forward pass accelerates as hard as the limits allow without leaving it; both
are loops over precomputed lines (isoglide_ros.planning.line_timing).

A start that moves (a goal that arrives during a move) continues along its line if the goal
lies ahead on it and can still be reached at rest; otherwise the move brakes time-optimally
along its current velocity to rest, then goes straight to the goal: one trajectory, q and
q_dot continuous, every limit kept (q_ddot steps, as at every switch of a bang-bang profile).

No ROS import. States are (3,) arrays in the order a, b, c, SI units.
"""

import bisect
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import TrajectoryError
from isoglide_ros.model.dynamics import inverse_dynamics
from isoglide_ros.model.types import ArrayLike, FloatArray, State
from isoglide_ros.planning.line_timing import Line, LineLimits, OutOfRange, Timing
from isoglide_ros.planning.move import Move
from isoglide_ros.planning.trajectory import as_vector, axis_limits, holding

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

MIN_SEGMENTS = 200          # segments of s on any line (accuracy of the timing)
MAX_SEGMENTS = 4000         # a line longer than this many path_spacing steps: coarser steps
COARSE = 4                  # with friction: a first estimate of the speeds on every 4th node
COLLINEAR = 1e-9            # relative: a start velocity this close to the line is on it
MIN_LENGTH = 1e-12          # m: a goal this close to the start is reached in no time
REST = 1e-12                # relative to the velocity limit: a start this slow is at rest
_TOL = 1e-9                 # relative slack on the start velocity and the stop


class TimeOptimalTrajectory:
    """A move as a table of constant-acceleration segments in joint space.

    On segment k, for t in [times[k], times[k + 1]]: q = q_k + v_k tau + a_k tau^2 / 2,
    q_dot = v_k + a_k tau, q_ddot = a_k (tau = t - times[k]); q and q_dot are continuous,
    q_ddot steps between segments.

    Attributes:
        duration: [s].
        start: (q, qd, qdd) given at t = 0, each (3,) [m, m/s, m/s^2] (q_ddot(0) is the
            planned one, not qdd: a bang-bang profile steps in acceleration).
        goal: q at the end, (3,) [m], at rest.
        speed_bound: the largest joint-space speed |q_dot| over the move [m/s].
        braking: the time [s] of the braking piece at the start (0 if none).
        times: segment boundaries [s], (M + 1,).
    """

    def __init__(self, start: State, goal: FloatArray, times: FloatArray, q: FloatArray,
                 v: FloatArray, a: FloatArray, braking: float = 0.0) -> None:
        self.start = start
        self.goal = goal
        self.times = times
        self.duration = float(times[-1])
        self.braking = float(braking)
        self._q, self._v, self._a = q, v, a
        self._times = times.tolist()
        self._rows = np.hstack([q, v, a]).tolist() if len(q) else []
        end_speed = np.linalg.norm(v + a * np.diff(times)[:, None], axis=1) if len(q) else [0]
        start_speed = np.linalg.norm(v, axis=1) if len(q) else [0]
        self.speed_bound = float(max(np.max(start_speed), np.max(end_speed)) * (1 + 1e-12))
        self._first = (start[0].copy(), start[1].copy(),
                       a[0].copy() if len(a) else np.zeros(3))

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (N, 3) for N times.

        Before 0 the start state, from the duration on the goal at rest (exactly)."""
        if isinstance(t, (int, float)):
            return self._at_scalar(float(t))
        times = np.asarray(t, dtype=float)
        flat = times.reshape(-1)
        shape = times.shape + (3,)
        if not self._rows:
            return (np.broadcast_to(self.goal, shape).copy(), np.zeros(shape), np.zeros(shape))
        k = np.clip(np.searchsorted(self.times, flat, side='right') - 1, 0, len(self._q) - 1)
        tau = (np.clip(flat, 0.0, self.duration) - self.times[k])[:, None]
        v, a = self._v[k], self._a[k]
        q = self._q[k] + tau * (v + 0.5 * a * tau)
        qd = v + a * tau
        qdd = a.copy()
        before, after = flat <= 0.0, flat >= self.duration
        q[before], qd[before], qdd[before] = self._first
        q[after], qd[after], qdd[after] = self.goal, 0.0, 0.0
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def _at_scalar(self, t: float) -> State:
        """at(t) for one time on Python floats (a setpoint stream's hot path)."""
        if not t < self.duration:
            return self.goal.copy(), np.zeros(3), np.zeros(3)
        if not t > 0:
            q, qd, qdd = self._first
            return q.copy(), qd.copy(), qdd.copy()
        k = bisect.bisect_right(self._times, t) - 1
        tau = t - self._times[k]
        q0, q1, q2, v0, v1, v2, a0, a1, a2 = self._rows[k]
        h = 0.5 * tau * tau
        return (np.array([q0 + v0 * tau + a0 * h, q1 + v1 * tau + a1 * h,
                          q2 + v2 * tau + a2 * h]),
                np.array([v0 + a0 * tau, v1 + a1 * tau, v2 + a2 * tau]),
                np.array([a0, a1, a2]))


def plan_time_optimal(params: 'RobotParams', start_q: ArrayLike, start_qd: ArrayLike,
                      start_qdd: ArrayLike, goal: ArrayLike,
                      max_velocity: ArrayLike | None = None,
                      max_acceleration: ArrayLike | None = None) -> TimeOptimalTrajectory:
    """The shortest timing of the straight path to `goal`, within every limit.

    Limits: each drive's force_limit (on the forces of the full model, friction included)
    and velocity_limit (params.arm_X.drive), and the kinematic max_velocity and
    max_acceleration where given. From rest (every |q_dot_j| within 1e-12 of its velocity
    limit) the move is the straight line to the goal. From a moving start it continues along
    its line if the goal lies ahead on it and it can still stop there; otherwise it brakes
    time-optimally along its velocity to rest, then goes straight to the goal (q and q_dot
    continuous).

    Args:
        params: RobotParams.
        start_q, start_qd, start_qdd: the start state, (3,) each [m, m/s, m/s^2]; qdd is not
            kept (the profile's acceleration steps, as at any switch of a bang-bang profile).
        goal: the joint goal, (3,) [m].
        max_velocity, max_acceleration: optional per-axis kinematic limits, (3,) or a scalar
            [m/s, m/s^2], on top of the drives' ratings.

    Returns:
        TimeOptimalTrajectory.

    Raises:
        TrajectoryError: bad limits; a start beyond the velocity limits; a pose on the path
            where the drives cannot hold the robot still (static force beyond force_limit);
            no timing of the path keeps within the limits; a moving start that cannot brake.
        WorkspaceError (OutOfReachError, SingularityError): the path (or the braking) leaves
            the workspace at one of its grid points; the message names s and q. The whole
            path between them is for trajectory.check_path (feedforward.check_move).
        StateError: a state or the goal is not finite.
    """
    q0, qd0, qdd0 = (as_vector(n, v) for n, v in zip(
        ('start_q', 'start_qd', 'start_qdd'), (start_q, start_qd, start_qdd)))
    end = as_vector('goal', goal)
    vmax = np.array(params.velocity_limits, dtype=float)
    if max_velocity is not None:
        vmax = np.minimum(vmax, axis_limits('max_velocity', max_velocity))
    amax = (None if max_acceleration is None
            else axis_limits('max_acceleration', max_acceleration))
    over = np.abs(qd0) > vmax * (1 + _TOL)
    if over.any():
        j = int(np.argmax(over))
        raise TrajectoryError(f'start velocity of axis {AXES[j]} {qd0[j]:.6g} m/s is beyond '
                              f'its limit {vmax[j]:g} m/s')
    start = (q0, qd0, qdd0)
    limits = LineLimits(params, vmax, amax)
    if np.all(np.abs(qd0) <= REST * vmax):      # (its norm could underflow to 0)
        return _assemble(start, end, [_require(_move(limits, q0, end, 0.0))])
    delta = end - q0
    speed = float(np.linalg.norm(qd0))
    along = float(qd0 @ delta)
    distance = float(np.linalg.norm(delta))
    if along > 0 and np.linalg.norm(qd0 * distance ** 2 - delta * along) <= \
            COLLINEAR * speed * distance ** 2:
        piece = _move(limits, q0, end, along / distance ** 2, can_fail=True)
        if piece is not None:
            return _assemble(start, end, [piece])
    brake = _brake(limits, q0, qd0)
    stop = brake.end
    return _assemble(start, end, [brake, _require(_move(limits, stop, end, 0.0))],
                     braking=brake.duration)


def plan_stop(params: 'RobotParams', start_q: ArrayLike, start_qd: ArrayLike,
              start_qdd: ArrayLike) -> Move:
    """The shortest stop from a moving state: time-optimal braking to rest along its
    velocity's line within the drives' force and velocity ratings (a stop is for the
    drives' limits, not for max_acceleration's comfort); at rest already, a hold of q.

    Returns:
        A move whose goal is where it stops (q and qd continuous at its start; qdd steps,
        as at any switch of a bang-bang profile).

    Raises:
        TrajectoryError, WorkspaceError: as plan_time_optimal's braking (the line to rest
            leaves the workspace, or the drives cannot stop it).
    """
    q0, qd0, qdd0 = (as_vector(n, v) for n, v in zip(
        ('start_q', 'start_qd', 'start_qdd'), (start_q, start_qd, start_qdd)))
    vmax = np.array(params.velocity_limits, dtype=float)
    if np.all(np.abs(qd0) <= REST * vmax):
        return holding(q0)
    brake = _brake(LineLimits(params, vmax, None), q0, qd0)
    return _assemble((q0, qd0, qdd0), brake.end, [brake], braking=brake.duration)


class _Piece:
    """A timed piece of a line q0 + s delta: nodes s (n,), x = s_dot^2 (n,), u (n - 1,)."""

    def __init__(self, q0: FloatArray, delta: FloatArray, s: FloatArray, x: FloatArray,
                 u: FloatArray) -> None:
        self.q0, self.delta, self.s, self.x, self.u = q0, delta, s, x, u
        self.sd = np.sqrt(x)
        self.dt = 2 * np.diff(s) / (self.sd[1:] + self.sd[:-1])   # x > 0 inside (forward)
        self.duration = float(self.dt.sum())
        self.end = q0 + s[-1] * delta


def _require(piece: _Piece | None) -> _Piece:
    """The piece of a _move without can_fail (which raises rather than return None)."""
    assert piece is not None
    return piece


def _assemble(start: State, goal: FloatArray, pieces: Sequence[_Piece],
              braking: float = 0.0) -> TimeOptimalTrajectory:
    """One TimeOptimalTrajectory of pieces in a row (each ends at rest, the last at goal)."""
    times, qs, vs, accs = [np.zeros(1)], [], [], []
    for piece in pieces:
        if not len(piece.dt):
            continue
        qs.append(piece.q0 + piece.s[:-1, None] * piece.delta)
        vs.append(piece.sd[:-1, None] * piece.delta)
        accs.append(piece.u[:, None] * piece.delta)
        times.append(times[-1][-1] + np.cumsum(piece.dt))
    if not qs:
        empty = np.zeros((0, 3))
        return TimeOptimalTrajectory(start, goal, np.zeros(1), empty, empty, empty)
    return TimeOptimalTrajectory(start, goal, np.concatenate(times), np.vstack(qs),
                                 np.vstack(vs), np.vstack(accs), braking)


def _segments(limits: LineLimits, length: float) -> int:
    """Number of segments for a line of `length` [m]: at least MIN_SEGMENTS, and steps of at
    most path_spacing (so that the grid checks the workspace as check_path does)."""
    return int(min(MAX_SEGMENTS, max(MIN_SEGMENTS, math.ceil(length / limits.spacing))))


def _move(limits: LineLimits, q0: FloatArray, goal: FloatArray, sd0: float,
          can_fail: bool = False, name: str = 'straight path') -> _Piece | None:
    """The time-optimal piece from q0 (s_dot = sd0 along goal - q0) to goal at rest.

    A goal within MIN_LENGTH of q0 is reached from rest in no time (a step of at most 1e-12
    m, far below any encoder's count). With can_fail, None when the start is too fast to
    stop at the goal."""
    delta = goal - q0
    if float(np.linalg.norm(delta)) <= MIN_LENGTH:
        if sd0 > 0:
            if can_fail:
                return None
            raise TrajectoryError(f'the start is too fast to stop at the goal {goal.tolist()}')
        return _Piece(q0, delta, np.zeros(1), np.zeros(1), np.zeros(0))
    line = Line(limits, q0, delta, _segments(limits, float(np.linalg.norm(delta))), name)
    line.require_feasible(line.count + 1)
    x0 = sd0 * sd0

    def run(line: Line, estimate: bool = False) -> Timing | None:
        line.require_feasible(line.count)
        bound, _ = line.backward()
        if x0 > bound[0] * (1 + _TOL) and not estimate:
            return None
        return (line.s,) + line.forward(min(x0, bound[0]), bound)

    timing = _best_timing(line, run, x0)
    if timing is None:
        if can_fail:
            return None
        raise TrajectoryError(f'the start is too fast to stop at the goal {goal.tolist()}')
    return _Piece(q0, delta, *timing)


def _brake(limits: LineLimits, q0: FloatArray, qd0: FloatArray) -> _Piece:
    """Time-optimal braking to rest along the start velocity's line.

    The line is taken longer than the braking needs (and doubled until it is long enough);
    a line that leaves the workspace or the drives' static range beyond the stop is cut
    before its first bad node, and only a braking that reaches that node is refused."""
    speed = float(np.linalg.norm(qd0))
    direction = qd0 / speed
    length = _braking_guess(limits, q0, direction, speed)
    cut_error: Exception | None = None
    for _ in range(40):
        line = Line(limits, q0, direction * length, _segments(limits, length),
                    'braking line')
        bad = line.first_infeasible()
        if bad is not None:
            node, error = bad
            if node <= 1:
                raise error
            cut_error = error
            length *= line.s[node - 1]
            continue
        x0 = (speed / length) ** 2

        def brake(line: Line, estimate: bool = False, x0: float = x0) -> Timing | None:
            return line.brake(x0)

        timing = _best_timing(line, brake, x0, braking=True)
        if timing is not None:
            return _Piece(line.q0, line.delta, *timing)
        if cut_error is not None:
            raise cut_error
        length *= 2.0
    raise TrajectoryError(f'cannot brake to rest along the start velocity {qd0.tolist()} '
                          f'm/s within the limits')


# a pass on a prepared line: run(line, estimate) -> (s, x, u), or None for no timing
_Run = Callable[[Line, bool], Timing | None]


def _best_timing(line: Line, run: _Run, x0: float, braking: bool = False) -> Timing | None:
    """(s, x, u) of `run(line)`, a pass on the prepared line from x0 (None: no timing).

    With friction, a first pass on a coarse grid (every COARSE-th node) estimates the
    speeds, and the friction lines are fitted to them before the pass on the line. Where
    only the screws' loss factor depends on the speed (no friction on a moving axis), it
    does so only within a few velocity bands of rest: the first guess of the speeds is kept
    (a pass that leaves its ranges falls back, as with friction)."""
    if line.friction:
        line.guess_speeds(x0, braking)
        coarse = line.coarse(COARSE) if line.rubbing else None
        if coarse is not None:
            coarse.guess_speeds(x0, braking)
            try:
                estimate = _pass(coarse, run, braking, estimate=True)
            except TrajectoryError:
                estimate = None
            if estimate is not None:
                line.refine_friction(estimate[1], estimate[0])
    return _pass(line, run, braking)


def _pass(line: Line, run: _Run, braking: bool, estimate: bool = False) -> Timing | None:
    """run(line) on its table; with friction, if the pass leaves the range of speeds its
    friction lines hold in (or fails), again with the fallback tables, and if that fails,
    without friction's help. For an `estimate` of the speeds, a move from a start too fast
    to stop starts slower."""
    line.prepare(braking)
    try:
        return run(line, estimate)
    except (OutOfRange, TrajectoryError):
        if not line.friction:
            raise
    line.prepare(braking, fallback=True)
    try:
        return run(line, estimate)
    except TrajectoryError:
        pass
    line.prepare(braking, slow_only=True)
    return run(line, estimate)


def _duration(s: FloatArray, x: FloatArray) -> float:
    """Time [s] of a profile x = s_dot^2 (n,) on nodes s (n,), constant s_ddot between."""
    sd = np.sqrt(x)
    return float(np.sum(2 * np.diff(s) / (sd[1:] + sd[:-1])))


def _braking_guess(limits: LineLimits, q0: FloatArray, direction: FloatArray,
                   speed: float) -> float:
    """A first braking length [m]: the deceleration the drives allow at the start (friction
    helping), held, and half again (the line is doubled if it is too short)."""
    params = limits.params
    zero = np.zeros(3)
    c = inverse_dynamics(params, q0, zero, zero)
    a = inverse_dynamics(params, q0, zero, direction) - c
    b = inverse_dynamics(params, q0, direction, zero) - c
    friction = np.sign(direction) * (limits.coulomb + limits.viscous * np.abs(direction)
                                     * speed)
    decel = math.inf    # u < 0 within |F_j| <= limit
    for j in range(3):
        force = b[j] * speed ** 2 + c[j] + friction[j]
        room = limits.force[j] - (force if a[j] < 0 else -force)
        if abs(a[j]) > 1e-12 * limits.force[j]:
            decel = min(decel, max(room, 0.0) / abs(a[j]))
    if limits.amax is not None:
        moving = direction != 0
        decel = min(decel, float(np.min(limits.amax[moving] / np.abs(direction[moving]))))
    if not decel > 0:
        raise TrajectoryError(f'the drives cannot brake from the start velocity '
                              f'{(direction * speed).tolist()} m/s at q={q0.tolist()}')
    return 1.5 * speed ** 2 / (2 * min(decel, 1e6)) + 1e-9


__all__ = ['TimeOptimalTrajectory', 'plan_stop', 'plan_time_optimal']
