"""Whole joint trajectories as ros2_control's joint trajectory controller runs them (no ROS).

JTC (ros2_controllers, joint_trajectory_controller/src/trajectory.cpp, doc/ros2_control.md)
interpolates a trajectory_msgs/JointTrajectory segment by segment: quintic where both ends
carry positions, velocities and accelerations, cubic with positions and velocities, linear
with positions alone; the ``effort`` field linearly. :class:`JointTrajectorySpline` is that
spline, built from point arrays; it has the ``duration``, ``speed_bound`` and ``at(t)`` of the
planners of :mod:`isoglide_ros.planning.trajectory`, so ``trajectory.check_path`` and
``feedforward.check_move`` take it unchanged.

- :func:`annotate_trajectory`: the drive forces at every point (one batch model call; with a
  transmission the joint-side efforts k T of the motor torques, doc/drives.md), the
  whole trajectory refused at its first failing point; with an ``effort_tolerance`` points are
  inserted on the same spline until JTC's linear interpolation of the efforts stays within the
  tolerance of the model's force along the spline (the bound is stated and guaranteed as
  :func:`annotate_trajectory` explains).
- :func:`move_trajectory`: any planned move (``at``, ``duration``) as JointTrajectory point
  arrays with positions, velocities, accelerations and efforts, dense enough that JTC's
  quintic through them is the move (within ``position_tolerance``) and that its efforts meet
  ``effort_tolerance``.
- :func:`joint_permutation`: a trajectory's joint order to the robot's and back.

Times are seconds after the trajectory's start (``time_from_start``), states (N, 3) in the
order a, b, c, SI units.
"""

import bisect
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

# np.unique (union1d, isin) imports numpy.ma at its first call: 12 ms, in the first goal
# callback of a node streaming setpoints, unless it is imported with the module
import numpy.ma  # noqa: F401
from isoglide_ros.constants import AXES, S_PER_NS
from isoglide_ros.errors import DriveLimitError, StateError, TrajectoryError, WorkspaceError
from isoglide_ros.model.joints import joint_permutation  # noqa: F401 (re-exported)
from isoglide_ros.model.types import ArrayLike, BoolArray, FloatArray, IntArray, State
from isoglide_ros.planning.feedforward import checked_efforts, model_efforts
from isoglide_ros.planning.move import Move

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

KINDS = ('linear', 'cubic', 'quintic')   # by the fields every point carries
SAMPLES = 16                  # sub-intervals of each interval checked for the tolerance
CURVATURE_SAFETY = 2.0        # |F''| between samples: at most this times the sampled maximum
MAX_POINTS = 200_000          # refinement gives up beyond this many points
JUMP_WINDOW = 1e-3            # s: where a force jump at a point is bridged


def _segment_coefficients(kind: str, duration: FloatArray, qa: FloatArray, va: FloatArray,
                          aa: FloatArray, qb: FloatArray, vb: FloatArray,
                          ab: FloatArray) -> FloatArray:
    """Power coefficients (S, 6, 3) in local time of JTC's segments (trajectory.cpp's
    formulas: linear in positions, cubic Hermite, quintic Hermite)."""
    T = duration[:, None]
    dq = qb - qa
    c = np.zeros((len(duration), 6, 3))
    c[:, 0] = qa
    if kind == 'linear':
        c[:, 1] = dq / T
    elif kind == 'cubic':
        c[:, 1] = va
        c[:, 2] = (3 * dq - (2 * va + vb) * T) / T ** 2
        c[:, 3] = (-2 * dq + (va + vb) * T) / T ** 3
    else:
        c[:, 1] = va
        c[:, 2] = 0.5 * aa
        c[:, 3] = (20 * dq - (8 * vb + 12 * va) * T - (3 * aa - ab) * T ** 2) / (2 * T ** 3)
        c[:, 4] = (-30 * dq + (14 * vb + 16 * va) * T + (3 * aa - 2 * ab) * T ** 2) / (
            2 * T ** 4)
        c[:, 5] = (12 * dq - 6 * (vb + va) * T + (ab - aa) * T ** 2) / (2 * T ** 5)
    return c


# power basis of a degree-4 polynomial on [0, 1] to its Bernstein coefficients
_TO_BERNSTEIN = np.array([[math.comb(j, k) / math.comb(4, k) if k <= j else 0.0
                           for k in range(5)] for j in range(5)])


def _finite(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise StateError(f'{name}: expected shape {shape}, got {array.shape}')
    if not np.isfinite(array).all():
        index = np.argwhere(~np.isfinite(array))[0]
        where = f'point {index[0]}' if array.ndim == 2 else f'axis {AXES[index[0]]}'
        raise StateError(f'{name} of {where} is {array[tuple(index)]}: not finite')
    return array


class JointTrajectorySpline:
    """The motion JTC runs through a trajectory's points (splines interpolation method).

    Every point carries the same fields: positions (linear segments), positions and
    velocities (cubic), or all three (quintic); a mixture, or accelerations without
    velocities (which JTC turns into zero commands), is refused. With a ``start`` state and a
    first point after t = 0 the spline first joins the start to point 0 as JTC joins its
    state at reception to the first point (same kind of segment; a linear join ignores the
    start's velocity). A first point at t = 0 is not joined: JTC jumps to it, and so does the
    spline (``start_jump`` says how far). After the last point it holds the last point,
    velocities and accelerations the point's (0 where it has none), as JTC does.

    Attributes:
        kind: 'linear', 'cubic' or 'quintic'.
        times: the points' times (N,) [s]; positions (N, 3) [m]; velocities, accelerations
            (N, 3) or None, as given.
        duration: the last point's time [s].
        start: (q, qd, qdd) at t = 0, each (3,).
        goal: the last point's positions (3,) [m].
        start_jump: largest |q_start - q_0| [m] when a start is given with times[0] == 0,
            else 0.
        joined: whether the spline begins with a join segment from ``start``.
        knots: segment boundaries (S + 1,) [s] (the join's 0 first where joined).
    """

    def __init__(self, times: ArrayLike, positions: ArrayLike,
                 velocities: ArrayLike | None = None, accelerations: ArrayLike | None = None,
                 start: Sequence[ArrayLike] | None = None) -> None:
        given = np.asarray(times, dtype=float)
        if given.ndim != 1 or given.size == 0:
            raise TrajectoryError(f'times: expected a non-empty 1-D array, got shape '
                                  f'{given.shape}')
        n = given.size
        times = _finite('times', given, (n,))
        if times[0] < 0:
            raise TrajectoryError(f'time_from_start of point 0 is {times[0]:g} s: must be >= 0')
        steps = np.diff(times)
        if (steps <= 0).any():
            k = int(np.argmax(steps <= 0))
            raise TrajectoryError(f'times must increase strictly: point {k} at {times[k]:.9g} s,'
                                  f' point {k + 1} at {times[k + 1]:.9g} s')
        points = _finite('positions', positions, (n, 3))
        if accelerations is not None and velocities is None:
            raise TrajectoryError('accelerations without velocities: JTC has no segment for '
                                  'them and would command zero positions; give velocities too')
        rates = None if velocities is None else _finite('velocities', velocities, (n, 3))
        accels = (None if accelerations is None
                  else _finite('accelerations', accelerations, (n, 3)))
        self.kind = KINDS[(rates is not None) + (accels is not None)]
        self.times, self.positions = times, points
        self.velocities, self.accelerations = rates, accels
        self.duration = float(times[-1])
        self.goal = points[-1].copy()
        zeros = np.zeros((n, 3))
        vel = zeros if rates is None else rates
        acc = zeros if accels is None else accels
        self._hold = (points[-1].copy(), vel[-1].copy(), acc[-1].copy())
        self.start_jump = 0.0
        self.joined = False
        qa, va, aa = points[:-1], vel[:-1], acc[:-1]
        qb, vb, ab = points[1:], vel[1:], acc[1:]
        knots = times
        if start is not None:
            q0, qd0, qdd0 = (_finite(name, value, (3,)) for name, value in
                             zip(('start q', 'start qd', 'start qdd'), start))
            if times[0] > 0:
                self.joined = True
                knots = np.concatenate([[0.0], times])
                qa = np.vstack([q0, qa])
                va, aa = np.vstack([qd0, va]), np.vstack([qdd0, aa])
                qb = np.vstack([points[0], qb])
                vb, ab = np.vstack([vel[0], vb]), np.vstack([acc[0], ab])
            else:
                self.start_jump = float(np.abs(q0 - points[0]).max())
        self.knots = knots
        self._coef = _segment_coefficients(self.kind, np.diff(knots), qa, va, aa, qb, vb, ab)
        self._d1 = self._coef[:, 1:] * np.arange(1, 6)[None, :, None]        # (S, 5, 3)
        self._d2 = self._d1[:, 1:] * np.arange(1, 5)[None, :, None]          # (S, 4, 3)
        self._knot_list = knots.tolist()
        self._coef_lists = [[c.tolist() for c in (s, d1, d2)] for s, d1, d2 in
                            zip(self._coef.transpose(0, 2, 1), self._d1.transpose(0, 2, 1),
                                self._d2.transpose(0, 2, 1))]
        self.start = self.at(0.0)

    def as_points(self) -> 'JointTrajectorySpline':
        """The same motion as a spline of points only (no start state): points of this kind
        at the knots, the join's start included. JTC's spline through them is this one: each
        segment is the Hermite interpolant of its own end values."""
        if not self.joined:
            return self
        q, qd, qdd = self.at(self.knots)
        kind = KINDS.index(self.kind)
        return JointTrajectorySpline(self.knots, q, qd if kind > 0 else None,
                                     qdd if kind > 1 else None)

    @property
    def segments(self) -> int:
        """Number of polynomial segments (the join included)."""
        return len(self._coef)

    def segment_of(self, t: ArrayLike) -> IntArray:
        """Index of the segment JTC samples at times t (its start <= t < its end), (M,)."""
        seg = np.searchsorted(self.knots, np.asarray(t, dtype=float), side='right') - 1
        return np.clip(seg, 0, max(self.segments - 1, 0))

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (..., 3) for an array.

        Right-continuous, as JTC samples: at a point's time, the segment that starts there.
        """
        if isinstance(t, (int, float)):
            return self._at_scalar(float(t))
        times = np.asarray(t, dtype=float)
        flat = times.reshape(-1)
        q = np.empty((flat.size, 3))
        qd, qdd = np.empty_like(q), np.empty_like(q)
        after = flat >= self.duration
        before = flat < self.knots[0]
        inside = ~(after | before)
        q[after], qd[after], qdd[after] = self._hold
        if before.any():
            first = self.evaluate(np.zeros(1, dtype=int), np.zeros(1)) if self.segments \
                else tuple(h[None] for h in self._hold)
            q[before], qd[before], qdd[before] = (f[0] for f in first)
        if inside.any():
            seg = self.segment_of(flat[inside])
            q[inside], qd[inside], qdd[inside] = self.evaluate(seg, flat[inside] -
                                                               self.knots[seg])
        shape = times.shape + (3,)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def evaluate(self, segment: IntArray, tau: ArrayLike) -> State:
        """(q, qd, qdd) of given segments (M,) at local times tau (M,) [s] (no clipping: tau
        at the segment's duration gives the left limit at its end)."""
        local = np.asarray(tau, dtype=float)[:, None]
        out = []
        for coef in (self._coef, self._d1, self._d2):
            c = coef[segment]
            value = c[:, -1]
            for k in range(c.shape[1] - 2, -1, -1):
                value = value * local + c[:, k]
            out.append(value)
        return out[0], out[1], out[2]

    def _at_scalar(self, t: float) -> State:
        """at(t) on Python floats: bisection over the knots, Horner per axis (1 kHz path)."""
        if not t < self.duration or not self._coef_lists:
            q, qd, qdd = self._hold
            return q.copy(), qd.copy(), qdd.copy()
        knots = self._knot_list
        if t < knots[0]:
            t = knots[0]
        seg = bisect.bisect_right(knots, t) - 1
        tau = t - knots[seg]
        out = []
        for per_axis in self._coef_lists[seg]:
            values = []
            for c in per_axis:
                value = c[-1]
                for ci in c[-2::-1]:
                    value = value * tau + ci
                values.append(value)
            out.append(np.array(values))
        return out[0], out[1], out[2]

    @property
    def speed_bound(self) -> float:
        """An upper bound of |qd| over the spline [m/s]: per axis the largest Bernstein
        coefficient of qd on each segment (the convex-hull property), then the norm."""
        if not self.segments:
            return 0.0
        T = np.diff(self.knots)
        scaled = self._d1 * T[:, None, None] ** np.arange(5)[None, :, None]  # qd(s), s in [0,1]
        bernstein = np.einsum('jk,skd->sjd', _TO_BERNSTEIN, scaled)
        return float(np.linalg.norm(np.abs(bernstein).max(axis=(0, 1))))


class AnnotatedTrajectory(NamedTuple):
    """JointTrajectory point arrays with efforts, and what the efforts guarantee.

    Attributes:
        kind: which fields the points carry: 'linear' (positions), 'cubic' (+ velocities),
            'quintic' (+ accelerations).
        times: (N,) [s] after the trajectory's start, on the nanosecond grid of
            time_from_start.
        positions: (N, 3) [m]; velocities, accelerations: (N, 3) or None, as ``kind``.
        efforts: (N, 3) [N], the model's forces at each point's state.
        inserted: (N,) bool, the points added for the tolerance.
        tolerance: the effort_tolerance asked for [N], or None.
        bound: the guaranteed largest |interpolated - model force| between the points [N]
            (<= tolerance), or None without a tolerance.
        sampled_error: the largest difference met on the check samples [N] (or None).
        jumps: ((point index, time [s], largest force jump [N]), ...): points where the
            spline's velocity (linear) or acceleration (cubic) jumps and the force with it
            by more than half the tolerance; a point JUMP_WINDOW before each bridges it, and
            the bound holds outside those windows.
    """

    kind: str
    times: FloatArray
    positions: FloatArray
    velocities: FloatArray | None
    accelerations: FloatArray | None
    efforts: FloatArray
    inserted: BoolArray
    tolerance: float | None = None
    bound: float | None = None
    sampled_error: float | None = None
    jumps: tuple[tuple[int, float, float], ...] = ()

    @property
    def added(self) -> int:
        """How many points were inserted."""
        return int(self.inserted.sum())


def check_trajectory(params: 'RobotParams', spline: JointTrajectorySpline, terms: str = 'full',
                     spacing: float | None = None) -> tuple[FloatArray, FloatArray]:
    """The whole spline against the workspace and the drives, refused at its first failure.

    The states checked: every point, and the path between at least every
    ``trajectory.path_spacing`` (as check_move samples), in time order.

    Returns:
        (times [s] (M,), forces [N] (M, 3)) of the samples.

    Raises:
        OutOfReachError, SingularityError, DriveLimitError: the first failing sample in time;
            the error carries ``time`` [s], ``q`` (3,) and ``point``: the index of the failing
            point, or of the point that starts the failing segment (-1: the join before
            point 0); the message names it.
    """
    from isoglide_ros.planning.trajectory import first_workspace_failure, sample_path

    times, q, qd, qdd = sample_path(params, spline, spacing, spline.times)
    try:   # the model refuses the poses the workspace check refuses (one kernel)
        forces = checked_efforts(params, terms, q, qd, qdd, times)
    except WorkspaceError:
        failing = first_workspace_failure(params, q)
        if failing is None:
            raise
        first, error, reason = failing
        raise _at_point(error, spline, times[first], q[first], reason) from None
    except DriveLimitError as error:
        assert error.time is not None and error.q is not None   # (times and q were given)
        raise _at_point(error, spline, error.time, error.q, str(error)) from None
    return times, forces


def _at_point(error: WorkspaceError | DriveLimitError, spline: JointTrajectorySpline,
              time: float, q: ArrayLike, reason: str) -> WorkspaceError | DriveLimitError:
    """The error of a failing sample, naming the trajectory point where it lies."""
    index = int(np.searchsorted(spline.times, time, side='right')) - 1
    if index < 0 and not spline.joined:
        index = 0                                   # held at point 0 before its time
    if index >= 0 and spline.times[index] >= time or index == len(spline.times) - 1:
        where = f'at point {index} (t={time:.6f} s)'
    elif index < 0:
        where = f'on the join to point 0 at t={time:.6f} s'
    else:
        where = f'between points {index} and {index + 1} at t={time:.6f} s'
    failure = error if isinstance(error, DriveLimitError) else type(error)(reason)
    failure.args = (f'trajectory refused {where}: {reason}',)
    failure.time, failure.q, failure.point = float(time), np.asarray(q).copy(), index
    return failure


def annotate_trajectory(params: 'RobotParams', spline: JointTrajectorySpline,
                        terms: str = 'full', effort_tolerance: float | None = None,
                        jump_window: float = JUMP_WINDOW) -> AnnotatedTrajectory:
    """The drive forces of a trajectory's points; with a tolerance, the points JTC needs.

    The whole spline is first checked (:func:`check_trajectory`): one failing state refuses
    the trajectory. Each point gets the model's force at the state JTC commands there
    (``spline.at``). With ``effort_tolerance`` points are inserted on the spline, with the
    fields the others carry and the spline's own state (JTC's segment through them is the
    same polynomial: Hermite interpolation of a polynomial's own values is exact, for
    quintic as for cubic and linear segments), until JTC's linear interpolation of the efforts
    stays within the tolerance of the model's force F(t) along the spline.

    The guarantee. Each interval [a, b] between two output points is checked on 17 samples
    (16 equal steps h). Between two samples the error e = F - interpolation satisfies
    |e| <= max(|e_k|, |e_k+1|) + h^2 / 8 max|F''|; max|F''| is taken as CURVATURE_SAFETY (2)
    times the largest second difference of the samples (each equals F'' somewhere in its
    two steps). An interval is accepted when max|e_k| + h^2 / 8 * that bound is within the
    tolerance; others are split, in as many equal parts as the quadratic decay of the error
    asks. ``bound`` is the largest accepted value. It holds wherever F'' varies by less than
    a factor 2 over (b - a) / 8, i.e. wherever F is smooth at that scale; the tests verify it
    against an independent JTC interpolator on other samples.

    A point where the spline's velocity (linear) or acceleration (cubic) jumps makes the
    force jump there (JTC samples the new segment at the point). Jumps above half the
    tolerance are bridged by a point ``jump_window`` before (capped at half the interval);
    the window is not checked and the jump is reported.

    Args:
        params: RobotParams; terms: one of feedforward.MODEL_TERMS.
        spline: JointTrajectorySpline.
        effort_tolerance: [N] > 0, or None for the points as they are.
        jump_window: [s] > 0.

    Returns:
        AnnotatedTrajectory (the join from a start state is checked, not annotated: its
        efforts are JTC's, from its last command).

    Raises:
        OutOfReachError, SingularityError, DriveLimitError: as check_trajectory.
        TrajectoryError: a tolerance that is not > 0, or not met within MAX_POINTS points.
    """
    check_trajectory(params, spline, terms)
    times = spline.times
    if effort_tolerance is None:
        return _points(params, terms, spline, times, np.zeros(len(times), bool))
    tolerance = float(effort_tolerance)
    if not tolerance > 0 or not math.isfinite(tolerance):
        raise TrajectoryError(f'effort_tolerance must be a finite number > 0 N, got '
                              f'{effort_tolerance!r}')
    knots, exempt, jumps = _bridge_jumps(params, terms, spline, tolerance, float(jump_window))
    knots, bound, sampled = _refine(params, terms, spline, knots, exempt, tolerance)
    inserted = ~np.isin(knots, times)
    return _points(params, terms, spline, knots, inserted)._replace(
        tolerance=tolerance, bound=bound, sampled_error=sampled, jumps=tuple(jumps))


def _points(params: 'RobotParams', terms: str, spline: JointTrajectorySpline,
            knots: FloatArray, inserted: BoolArray) -> AnnotatedTrajectory:
    q, qd, qdd = spline.at(knots)
    efforts = checked_efforts(params, terms, q, qd, qdd, knots)
    return AnnotatedTrajectory(
        spline.kind, knots, q, qd if spline.kind != 'linear' else None,
        qdd if spline.kind == 'quintic' else None, efforts, inserted)


def _bridge_jumps(params: 'RobotParams', terms: str, spline: JointTrajectorySpline,
                  tolerance: float, window: float
                  ) -> tuple[FloatArray, set[float], list[tuple[int, float, float]]]:
    """Points before the force jumps of linear and cubic splines: (knots, exempt interval
    starts, jumps)."""
    times = spline.times
    exempt: set[float] = set()
    jumps: list[tuple[int, float, float]] = []
    if spline.kind == 'quintic' or len(times) < 2:
        return times, exempt, jumps
    first = int(spline.joined)                       # the segment that ends at point 1
    ends = np.arange(1, len(times))
    seg = ends - 1 + first
    tau = spline.knots[seg + 1] - spline.knots[seg]
    left = spline.evaluate(seg, tau)                 # state just before each point
    right = spline.at(times[1:])                     # the state JTC commands at the point
    jump = np.abs(model_efforts(params, terms, *left) -
                  model_efforts(params, terms, *right)).max(axis=1)
    bridges = []
    for k in np.flatnonzero(jump > 0.5 * tolerance):
        i = int(ends[k])
        delta = min(window, 0.5 * (times[i] - times[i - 1]))
        bridge = _on_grid(times[i] - delta)
        if times[i - 1] < bridge < times[i]:
            bridges.append(bridge)
            exempt.add(bridge)
        jumps.append((i, float(times[i]), float(jump[k])))
    return np.union1d(times, bridges), exempt, jumps


def _on_grid(t: float) -> float:
    """t [s] rounded to the nanosecond grid of time_from_start."""
    return round(t / S_PER_NS) * S_PER_NS


def _refine(params: 'RobotParams', terms: str, spline: JointTrajectorySpline,
            knots: FloatArray, exempt: set[float], tolerance: float
            ) -> tuple[FloatArray, float, float]:
    """Insert knots until every non-exempt interval meets the tolerance (see
    annotate_trajectory): (knots, bound, largest sampled error)."""
    steps = np.arange(SAMPLES + 1) / SAMPLES
    accepted_bound, sampled = 0.0, 0.0
    pending = np.array([a not in exempt for a in knots[:-1]])
    efforts = dict(zip(knots.tolist(), model_efforts(params, terms, *spline.at(knots))))
    while pending.any():
        starts, ends = knots[:-1][pending], knots[1:][pending]
        seg = spline.segment_of(starts)          # the segment each interval lies in
        t = starts[:, None] + (ends - starts)[:, None] * steps             # (I, 17)
        tau = (t - spline.knots[seg][:, None]).reshape(-1)
        states = spline.evaluate(np.repeat(seg, SAMPLES + 1), tau)
        force = checked_efforts(params, terms, *states, t.reshape(-1)).reshape(
            len(starts), SAMPLES + 1, 3)
        fa = np.array([efforts[a] for a in starts.tolist()])
        fb = np.array([efforts[b] for b in ends.tolist()])
        error = force - (fa[:, None] + (fb - fa)[:, None] * steps[None, :, None])
        h = (ends - starts) / SAMPLES
        curvature = np.abs(error[:, :-2] - 2 * error[:, 1:-1] + error[:, 2:]).max(axis=1) \
            / h[:, None] ** 2                                              # (I, 3)
        bound = (np.abs(error).max(axis=1) +
                 h[:, None] ** 2 / 8 * CURVATURE_SAFETY * curvature).max(axis=1)
        ok = bound <= tolerance
        if ok.any():
            accepted_bound = max(accepted_bound, float(bound[ok].max()))
            sampled = max(sampled, float(np.abs(error[ok]).max()))
        splits: list[float] = []
        for a, b, value in zip(starts[~ok], ends[~ok], bound[~ok]):
            parts = int(min(SAMPLES, max(2, math.ceil(math.sqrt(value / (0.8 * tolerance))))))
            cuts = [_on_grid(a + (b - a) * k / parts) for k in range(1, parts)]
            cuts = [c for c in cuts if a < c < b]
            if not cuts:
                raise TrajectoryError(
                    f'effort_tolerance {tolerance:g} N cannot be met at t={a:.9f} s: the '
                    f'force varies by {value:.3g} N within one nanosecond')
            splits += cuts
        if not splits:
            break
        new = np.array(splits)
        if len(knots) + len(new) > MAX_POINTS:
            raise TrajectoryError(f'effort_tolerance {tolerance:g} N needs more than '
                                  f'{MAX_POINTS} points: raise it')
        efforts.update(zip(new.tolist(), model_efforts(params, terms, *spline.at(new))))
        fresh = set(new.tolist())
        knots = np.union1d(knots, new)
        # recheck the intervals that start or end at a new knot
        flags = [(a in fresh or b in fresh) and a not in exempt
                 for a, b in zip(knots[:-1].tolist(), knots[1:].tolist())]
        pending = np.array(flags)
    return knots, accepted_bound, sampled


def _move_breakpoints(move: Move) -> FloatArray:
    """Times where a move is not smooth (Ruckig's phase switches), as far as known."""
    points = getattr(move, 'breakpoints', None)
    if points is not None:
        return np.asarray(points, dtype=float)
    return np.zeros(0)


def move_trajectory(params: 'RobotParams', move: Move, terms: str = 'full',
                    effort_tolerance: float | None = 0.01, position_tolerance: float = 1e-7,
                    max_spacing: float | None = None) -> AnnotatedTrajectory:
    """A planned move as JointTrajectory point arrays that a JTC can run by itself.

    The points carry positions, velocities and accelerations (JTC runs quintic segments).
    A JointTrajectorySpline is taken as it is instead (its points, of its kind, the join's
    start included: :meth:`JointTrajectorySpline.as_points`), with points added for the
    tolerance only. Other moves' points start from the move's start, its end and its known
    breakpoints (Ruckig's phase switches: there a quintic through the samples reproduces
    each cubic piece exactly), then intervals are halved until JTC's quintic through the
    points stays within ``position_tolerance`` of the move (checked on 17 samples per
    interval), then
    :func:`annotate_trajectory` adds points for ``effort_tolerance`` on that spline.

    Args:
        params: RobotParams; terms: one of feedforward.MODEL_TERMS.
        move: QuinticTrajectory, RuckigTrajectory or any object with ``duration`` [s] and
            vectorized ``at(t) -> (q, qd, qdd)``.
        effort_tolerance: [N] > 0, or None for no effort refinement.
        position_tolerance: [m] > 0, the largest |q_JTC - q_move| allowed.
        max_spacing: [s], the largest time between points (optional).

    Returns:
        AnnotatedTrajectory, kind 'quintic' (a spline's own kind), times from 0 (the move's
        start) to its duration.

    Raises:
        As annotate_trajectory; TrajectoryError for a bad tolerance or one not met.
    """
    if isinstance(move, JointTrajectorySpline):
        return annotate_trajectory(params, move.as_points(), terms, effort_tolerance)
    position_tolerance = float(position_tolerance)
    if not position_tolerance > 0:
        raise TrajectoryError(f'position_tolerance must be > 0 m, got {position_tolerance!r}')
    duration = float(move.duration)
    if duration <= 0:
        spline = JointTrajectorySpline([0.0], move.at(np.zeros(1))[0], np.zeros((1, 3)),
                                       np.zeros((1, 3)))
        return annotate_trajectory(params, spline, terms, effort_tolerance)
    count = 2 if max_spacing is None else max(2, int(math.ceil(duration / max_spacing)) + 1)
    times = np.linspace(0.0, duration, count)
    inner = _move_breakpoints(move)
    inner = inner[(inner > 0) & (inner < duration)]
    times = np.unique(np.round(np.concatenate([times, inner]) / S_PER_NS) * S_PER_NS)
    times[-1] = duration
    steps = np.arange(1, SAMPLES) / SAMPLES
    for _ in range(60):
        spline = JointTrajectorySpline(times, *move.at(times))
        starts, spans = times[:-1], np.diff(times)
        t = (starts[:, None] + spans[:, None] * steps).reshape(-1)
        deviation = np.abs(spline.at(t)[0] - move.at(t)[0]).max(axis=1)
        worst = deviation.reshape(len(starts), -1).max(axis=1)
        bad = worst > position_tolerance
        if not bad.any():
            break
        mids = np.round((starts[bad] + 0.5 * spans[bad]) / S_PER_NS) * S_PER_NS
        mids = mids[(mids > starts[bad]) & (mids < times[1:][bad])]
        if not mids.size:
            raise TrajectoryError(f'position_tolerance {position_tolerance:g} m cannot be met:'
                                  f' JTC\'s quintic leaves the move by {worst.max():.3g} m '
                                  f'within a nanosecond')
        times = np.union1d(times, mids)
    else:
        raise TrajectoryError(f'position_tolerance {position_tolerance:g} m not met after 60 '
                              'halvings')
    return annotate_trajectory(params, spline, terms, effort_tolerance)


__all__ = ['CURVATURE_SAFETY', 'JUMP_WINDOW', 'KINDS', 'MAX_POINTS', 'SAMPLES',
           'AnnotatedTrajectory', 'JointTrajectorySpline', 'annotate_trajectory',
           'check_trajectory', 'move_trajectory']
