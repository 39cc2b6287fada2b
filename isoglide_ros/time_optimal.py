"""Time-optimal timing of the straight joint-space path to a goal, within the drive limits.

Time-optimal path parameterization (TOPP) of the line q(s) = q0 + s delta, s in [0, 1].
Along it q_dot = delta s_dot and q_ddot = delta s_ddot, so the drive forces are

    F(s) = a(s) u + b(s) x + c(s) + friction(delta s_dot),   u = s_ddot, x = s_dot^2,

with a = M(q) delta, b the velocity-quadratic terms along delta and c gravity, all from the
model (one batch of inverse_dynamics). Each drive's |F_j| <= force_limit_j, its speed
|q_dot_j| <= velocity_limit_j and, where given, the kinematic max_velocity and
max_acceleration bound (u, x) linearly at every s; friction is bounded by lines in x (see
`_friction_bounds`).

The path is cut into equal segments of s; on each one u is constant (so x is linear in s, as
in TOPP-RA), and the constraints are enforced at BOTH ends of every segment with the
segment's u (TOPP-RA's collocation enforces them at one end only, which is why its profiles
exceed the limits between grid points). Between the ends the force departs from the chord
by the curvature of a, b, c only, bounded from their second differences and taken off the
limits beforehand (`_chord_margin`); the planned move is then checked against the model at
every segment's middle. The timing is the largest x at every s that can still stop at the
goal: a backward pass computes, segment by segment, the largest controllable x (exact for the
discretized problem: a small linear programme in (u, x) solved in closed form), and a
forward pass accelerates as hard as the limits allow without leaving it. Both passes are
loops over precomputed lines, a few microseconds per segment.

A start that moves (a goal that arrives during a move) continues along its line if the goal
lies ahead on it and can still be reached at rest; otherwise the move brakes time-optimally
along its current velocity to rest, then goes straight to the goal: one trajectory, q and
q_dot continuous, every limit kept (q_ddot steps, as at every switch of a bang-bang profile).

No ROS import. States are (3,) arrays in the order a, b, c, SI units.
"""

import bisect
import math

import numpy as np

from isoglide_ros.dynamics import inverse_dynamics
from isoglide_ros.errors import TrajectoryError, WorkspaceError
from isoglide_ros.trajectory import _first_failing, _limits, _vector, path_spacing

MIN_SEGMENTS = 200          # segments of s on any line (accuracy of the timing)
MAX_SEGMENTS = 4000         # a line longer than this many path_spacing steps: coarser steps
REL_MARGIN = 1e-7           # taken off every force limit: rounding of the planned forces
CHORD_SAFETY = 4.0          # factor on the estimated force deviation inside a segment
COLLINEAR = 1e-9            # relative: a start velocity this close to the line is on it
_TOL = 1e-9                 # relative slack of the planner's own feasibility checks
AXES = 'abc'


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

    def __init__(self, start, goal, times, q, v, a, braking=0.0):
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

    def at(self, t):
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (N, 3) for N times.

        Before 0 the start state, from the duration on the goal at rest (exactly)."""
        if isinstance(t, (int, float)):
            return self._at_scalar(float(t))
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        shape = t.shape + (3,)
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

    def _at_scalar(self, t):
        """at(t) for one time on Python floats (a setpoint stream's hot path)."""
        if not t < self.duration:
            return self.goal.copy(), np.zeros(3), np.zeros(3)
        if not t > 0:
            return tuple(x.copy() for x in self._first)
        k = bisect.bisect_right(self._times, t) - 1
        tau = t - self._times[k]
        q0, q1, q2, v0, v1, v2, a0, a1, a2 = self._rows[k]
        h = 0.5 * tau * tau
        return (np.array([q0 + v0 * tau + a0 * h, q1 + v1 * tau + a1 * h,
                          q2 + v2 * tau + a2 * h]),
                np.array([v0 + a0 * tau, v1 + a1 * tau, v2 + a2 * tau]),
                np.array([a0, a1, a2]))


def plan_time_optimal(params, start_q, start_qd, start_qdd, goal, max_velocity=None,
                      max_acceleration=None):
    """The shortest timing of the straight path to `goal`, within every limit.

    Limits: each drive's force_limit (on the forces of the full model, friction included)
    and velocity_limit (params.arm_X.drive), and the kinematic max_velocity and
    max_acceleration where given. From rest the move is the straight line to the goal. From a
    moving start it continues along its line if the goal lies ahead on it and it can still
    stop there; otherwise it brakes time-optimally along its velocity to rest, then goes
    straight to the goal (q and q_dot continuous).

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
    q0, qd0, qdd0 = (_vector(n, v) for n, v in zip(
        ('start_q', 'start_qd', 'start_qdd'), (start_q, start_qd, start_qdd)))
    goal = _vector('goal', goal)
    vmax = np.array(params.velocity_limits, dtype=float)
    if max_velocity is not None:
        vmax = np.minimum(vmax, _limits('max_velocity', max_velocity))
    amax = None if max_acceleration is None else _limits('max_acceleration', max_acceleration)
    over = np.abs(qd0) > vmax * (1 + _TOL)
    if over.any():
        j = int(np.argmax(over))
        raise TrajectoryError(f'start velocity of axis {AXES[j]} {qd0[j]:.6g} m/s is beyond '
                              f'its limit {vmax[j]:g} m/s')
    start = (q0, qd0, qdd0)
    limits = _Limits(params, vmax, amax)
    if not qd0.any():
        return _assemble(start, goal, [_move(limits, q0, goal, 0.0)])
    delta = goal - q0
    speed = float(np.linalg.norm(qd0))
    along = float(qd0 @ delta)
    distance = float(np.linalg.norm(delta))
    if along > 0 and np.linalg.norm(qd0 * distance ** 2 - delta * along) <= \
            COLLINEAR * speed * distance ** 2:
        piece = _move(limits, q0, goal, along / distance ** 2, can_fail=True)
        if piece is not None:
            return _assemble(start, goal, [piece])
    brake = _brake(limits, q0, qd0)
    stop = brake.end
    return _assemble(start, goal, [brake, _move(limits, stop, goal, 0.0)],
                     braking=brake.duration)


class _Limits:
    """The limits of a plan: params, per-axis velocity (3,) and acceleration (3,) or None."""

    def __init__(self, params, vmax, amax):
        self.params = params
        self.vmax = vmax
        self.amax = amax
        self.force = np.array(params.force_limits, dtype=float)
        self.coulomb, self.viscous, _ = (np.array(c, dtype=float)
                                         for c in params.friction_constants)
        self.spacing = path_spacing(params)


class _Piece:
    """A timed piece of a line q0 + s delta: nodes s (n,), x = s_dot^2 (n,), u (n - 1,)."""

    def __init__(self, q0, delta, s, x, u):
        self.q0, self.delta, self.s, self.x, self.u = q0, delta, s, x, u
        self.sd = np.sqrt(x)
        self.dt = 2 * np.diff(s) / (self.sd[1:] + self.sd[:-1])   # x > 0 inside (forward)
        self.duration = float(self.dt.sum())
        self.end = q0 + s[-1] * delta


def _assemble(start, goal, pieces, braking=0.0):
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


def _segments(limits, length):
    """Number of segments for a line of `length` [m]: at least MIN_SEGMENTS, and steps of at
    most path_spacing (so that the grid checks the workspace as check_path does)."""
    return int(min(MAX_SEGMENTS, max(MIN_SEGMENTS, math.ceil(length / limits.spacing))))


def _move(limits, q0, goal, sd0, can_fail=False):
    """The time-optimal piece from q0 (s_dot = sd0 along goal - q0) to goal at rest.

    With can_fail, None when the start is too fast to stop at the goal."""
    delta = goal - q0
    if not delta.any():
        return _Piece(q0, delta, np.zeros(1), np.zeros(1), np.zeros(0))
    line = _Line(limits, q0, delta, _segments(limits, float(np.linalg.norm(delta))))
    line.require_feasible(line.count + 1)
    x0 = sd0 * sd0
    while True:
        line.prepare()
        line.require_feasible(line.count)
        bound = line.backward()
        if x0 > bound[0] * (1 + _TOL):
            if can_fail:
                return None
            raise TrajectoryError(f'the start is too fast to stop at the goal '
                                  f'{goal.tolist()}')
        x, u = line.forward(min(x0, bound[0]), bound)
        if not line.refine_friction(x):
            return line.piece(line.s, x, u)


def _brake(limits, q0, qd0):
    """Time-optimal braking to rest along the start velocity's line.

    The line is taken longer than the braking needs (and doubled until it is long enough);
    a line that leaves the workspace or the drives' static range beyond the stop is cut
    before its first bad node, and only a braking that reaches that node is refused."""
    speed = float(np.linalg.norm(qd0))
    direction = qd0 / speed
    length = _braking_guess(limits, q0, direction, speed)
    cut_error = None
    for _ in range(40):
        line = _Line(limits, q0, direction * length, _segments(limits, length))
        bad = line.first_infeasible()
        if bad is not None:
            node, error = bad
            if node == 0 or cut_error is not None:
                raise error
            cut_error = error
            length *= line.s[node - 1]
            continue
        x0 = (speed / length) ** 2
        while True:
            line.prepare()
            s, x, u = line.brake(x0, cut_error)
            if not line.refine_friction(x):
                break
        if s is not None:
            return line.piece(s, x, u)
        if cut_error is not None:
            raise cut_error
        length *= 2.0
    raise TrajectoryError(f'cannot brake to rest along the start velocity {qd0.tolist()} '
                          f'm/s within the limits')


def _braking_guess(limits, q0, direction, speed):
    """A first braking length [m]: the start's deceleration, held, and half again."""
    params = limits.params
    zero = np.zeros(3)
    c = inverse_dynamics(params, q0, zero, zero)
    a = inverse_dynamics(params, q0, zero, direction) - c
    b = inverse_dynamics(params, q0, direction, zero) - c
    decel = math.inf    # u < 0 within |F_j| <= limit, friction taken against
    for j in range(3):
        force = b[j] * speed ** 2 + c[j]
        room = limits.force[j] - (force if a[j] < 0 else -force) - limits.coulomb[j]
        if abs(a[j]) > 1e-12 * limits.force[j]:
            decel = min(decel, max(room, 0.0) / abs(a[j]))
    if limits.amax is not None:
        moving = direction != 0
        decel = min(decel, float(np.min(limits.amax[moving] / np.abs(direction[moving]))))
    if not decel > 0:
        raise TrajectoryError(f'the drives cannot brake from the start velocity '
                              f'{(direction * speed).tolist()} m/s at q={q0.tolist()}')
    return 1.5 * speed ** 2 / (2 * min(decel, 1e6)) + 1e-9


class _Line:
    """The discretized timing problem on q0 + s delta, s in [0, 1], `count` segments.

    Segment i (nodes i, i + 1) has one-sided constraints A u_i + B x_i <= E on its
    (u_i, x_i); columns: per axis the upper and lower force limit at node i and at node i + 1
    (where x_{i+1} = x_i + 2 ds u_i), then the acceleration limit (u <= ua, -u <= ua).
    """

    def __init__(self, limits, q0, delta, count):
        self.limits, self.q0, self.delta, self.count = limits, q0, delta, count
        self.ds = 1.0 / count
        self.s = np.linspace(0.0, 1.0, count + 1)
        self.q = q0 + self.s[:, None] * delta
        self.moving = delta != 0
        moving = self.moving
        self.xv = float(np.min((limits.vmax[moving] / np.abs(delta[moving])) ** 2))
        self.ua = (math.inf if limits.amax is None else
                   float(np.min(limits.amax[moving] / np.abs(delta[moving]))))
        self.workspace_error = None
        self.a, self.b, self.c = self._coefficients()
        self.tangent = np.full(count, 0.5 * math.sqrt(self.xv))  # s_dot of the friction lines
        self.friction = bool(np.any(limits.viscous[moving] > 0))
        if self.a is not None:
            self.margin = self._chord_margin()
        self.empty = None

    def _coefficients(self):
        """a, b, c (count + 1, 3) from one inverse_dynamics batch (None, None, None and
        self.workspace_error = (node, error) if a node is outside the workspace)."""
        n = len(self.q)
        params = self.limits.params
        zero = np.zeros((n, 3))
        along = np.broadcast_to(self.delta, (n, 3))
        try:
            forces = inverse_dynamics(params, np.vstack([self.q, self.q, self.q]),
                                      np.vstack([zero, zero, along]),
                                      np.vstack([zero, along, zero]))
        except WorkspaceError:
            first = _first_failing(params, self.q)
            try:
                inverse_dynamics(params, self.q[first], np.zeros(3), np.zeros(3))
            except WorkspaceError as error:
                reason = str(error).replace('at state 0, ', 'at ')
                failure = type(error)(
                    f'straight path {_round(self.q[0])} -> {_round(self.q[-1])} m at '
                    f's={self.s[first]:.4f}: {reason}')
                failure.q = self.q[first].copy()
                self.workspace_error = (first, failure)
                return None, None, None
            raise
        c = forces[:n]
        return forces[n:2 * n] - c, forces[2 * n:] - c, c

    def first_infeasible(self, nodes=None):
        """(node, error) of the first node outside the workspace or where the drives cannot
        hold the robot still (friction included) or whose segment has no admissible speed;
        None if there is none among the first `nodes` nodes."""
        found = []
        if self.workspace_error is not None:
            found.append(self.workspace_error)
        else:
            force = self.limits.force * (1 - REL_MARGIN)
            coulomb = np.where(self.moving, self.limits.coulomb, 0.0)
            room = force - np.abs(self.c) - coulomb
            room[0] = force - np.abs(self.c[0])         # at rest: no friction yet
            room[-1] = force - np.abs(self.c[-1])
            bad = np.argwhere(room <= 0)
            if len(bad):
                i, j = bad[0]
                end = {0: 'start', self.count: 'goal'}.get(int(i))
                where = (f'{end} q={_round(self.q[i])}: holding it' if end else
                         f'the straight path at s={self.s[i]:.4f}, q={_round(self.q[i])}: '
                         f'holding still (with {coulomb[j]:g} N of Coulomb friction to move)')
                found.append((int(i), TrajectoryError(
                    f'{where} needs {self.c[i, j]:.6g} N on axis {AXES[j]}, beyond the '
                    f'drive\'s force_limit {self.limits.force[j]:g} N')))
        if self.empty is not None:
            found.append(self.empty)
        found = [f for f in found if nodes is None or f[0] < nodes]
        return min(found, key=lambda f: f[0]) if found else None

    def require_feasible(self, nodes):
        """Raise the first problem among the first `nodes` nodes (see first_infeasible)."""
        bad = self.first_infeasible(nodes)
        if bad is not None:
            raise bad[1]

    def _chord_margin(self):
        """Per node and axis [N]: how far the force can leave its chord next to the node.

        Inside a segment x is linear in s and u constant, so the force leaves the chord of
        its end values by at most ds^2 / 8 max|F''|, F'' = a'' u + b'' x + 4 b' u + c''
        (friction is bounded by lines in x, see `_friction_bounds`). The derivatives come
        from the grid's differences, |u| and x from what the drives and limits allow."""
        a, b, c = self.a, self.b, self.c
        limits = self.limits
        friction = np.where(self.moving, limits.coulomb + limits.viscous
                            * np.abs(self.delta) * math.sqrt(self.xv), 0.0)
        with np.errstate(divide='ignore'):
            reach = (2 * limits.force + np.abs(b) * self.xv + friction) / np.abs(a)
        u_bound = min(float(np.max(np.min(reach, axis=1))), self.ua)
        second = [np.abs(v[:-2] - 2 * v[1:-1] + v[2:]) for v in (a, b, c)]
        first = np.abs(b[2:] - b[:-2]) / 2
        inner = (second[0] * u_bound + second[1] * self.xv + 4 * first * u_bound * self.ds
                 + second[2]) / 8
        per_node = np.vstack([inner[:1], inner[:1], inner, inner[-1:], inner[-1:]])
        nearby = np.maximum.reduce([per_node[:-2], per_node[1:-1], per_node[2:]])
        return CHORD_SAFETY * nearby

    def prepare(self):
        """The constraint table of every segment and the lines of the passes."""
        ds = self.ds
        a, b, c = self.a, self.b, self.c
        h = self.limits.force * (1 - REL_MARGIN) - self.margin       # (count + 1, 3)
        up0, up1, lo0, lo1 = self._friction_bounds()                 # (count, 3) each
        columns = ([], [], [])
        for node in (0, 1):
            an, bn, cn, hn = (v[node:self.count + node] for v in (a, b, c, h))
            for sign, f0, f1 in ((1.0, up0, up1), (-1.0, lo0, lo1)):
                slope = bn + f1
                for column, value in zip(columns, (
                        sign * (an + 2 * ds * slope if node else an), sign * slope,
                        hn - sign * (cn + f0))):
                    column.append(value)
        A, B, E = (np.concatenate(column, axis=1) for column in columns)
        if math.isfinite(self.ua):
            ones = np.ones((self.count, 1))
            A = np.hstack([A, ones, -ones])
            B = np.hstack([B, 0 * ones, 0 * ones])
            E = np.hstack([E, self.ua * ones, self.ua * ones])
        self.A, self.B, self.E = A, B, E
        # rows bounding u from above (A > 0) and from below (A < 0), padded with rows that
        # bound nothing (u <= inf, u >= -inf); rows without u (A == 0) bound x alone
        up, low = _rows(A, B, E, A > 0, 1.0), _rows(A, B, E, A < 0, -1.0)
        (ua, ub, ue), (la, lb, le) = up, low
        # the range of x_i where some u is admissible: gamma x <= delta for every (lower,
        # upper) pair, for the rows without u, and for x_{i+1} >= 0 against each upper row
        gam = (lb[:, :, None] * ua[:, None, :] - ub[:, None, :] * la[:, :, None])
        dlt = (le[:, :, None] * ua[:, None, :] - ue[:, None, :] * la[:, :, None])
        flat = A == 0
        gam = np.hstack([gam.reshape(self.count, -1), np.where(flat, B, 0.0),
                         2 * ds * ub - ua])
        dlt = np.hstack([dlt.reshape(self.count, -1), np.where(flat, E, 0.0), 2 * ds * ue])
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = dlt / gam
        self.x_high = np.minimum(np.min(np.where(gam > 0, ratio, np.inf), axis=1), self.xv)
        x_low = np.max(np.where(gam < 0, ratio, 0.0), axis=1)
        never = ((gam == 0) & (dlt < 0)).any(axis=1) | (x_low > self.x_high * (1 + _TOL))
        self.empty = None
        if never.any():
            i = int(np.argmax(never))
            self.empty = (i, TrajectoryError(
                f'the straight path cannot be timed within the drive limits: no admissible '
                f'speed at s={self.s[i]:.4f}, q={_round(self.q[i])}'))
        with np.errstate(divide='ignore', invalid='ignore'):
            # backward: x_i <= alpha X_{i+1} + beta for each lower row with 2 ds B - A > 0
            # (u >= (E - B x) / A and u <= (X_{i+1} - x) / (2 ds) admit a common u)
            gam = 2 * ds * lb - la
            use = gam > 0
            alpha = np.where(use, -la / gam, 0.0)
            beta = np.where(use, 2 * ds * le / gam, np.inf)
            # forward: u_i <= p + r x_i per upper row; braking: u_i >= p + r x_i per lower
            ahead = (-ub / ua, ue / ua)
            behind = (-lb / la, le / la)
        self.back = _envelope(alpha, beta, np.append(self.x_high[1:], 0.0))
        self.ahead = _envelope(*ahead, self.x_high)
        slopes, offsets = _envelope(-behind[0], -behind[1], self.x_high)
        self.behind = ([(-r0, -p0, -r1, -p1) for r0, p0, r1, p1 in slopes],
                       {i: ([-r for r in rs], [-p for p in ps])
                        for i, (rs, ps) in offsets.items()})

    def _friction_bounds(self):
        """Lines in x that bound each segment's friction force, (count, 3) each:
        friction <= up0 + up1 x and friction >= lo0 + lo1 x wherever 0 <= s_dot^2 = x.

        The friction is sign(delta) phi(s_dot), phi = coulomb tanh(|delta| s_dot / band)
        + viscous |delta| s_dot, and viscous |delta| x / s_dot_max <= phi (the chord of the
        square root, x up to the velocity limit) <= coulomb + viscous |delta| (t / 2 + x /
        (2 t)) (its tangent at any t > 0: here t = self.tangent, the planned speed)."""
        limits = self.limits
        d = np.abs(self.delta)
        t = self.tangent[:, None]
        hi0 = np.where(self.moving, limits.coulomb, 0.0) + limits.viscous * d * t / 2
        hi1 = limits.viscous * d / (2 * t)
        lo1 = np.broadcast_to(limits.viscous * d / math.sqrt(self.xv), hi0.shape)
        lo0 = np.zeros_like(hi0)
        positive = self.delta > 0
        return (np.where(positive, hi0, -lo0), np.where(positive, hi1, -lo1),
                np.where(positive, lo0, -hi0), np.where(positive, lo1, -hi1))

    def refine_friction(self, x):
        """Move the friction tangents to the planned speeds; True if a new pass is due."""
        if not self.friction:
            return False
        sd = np.sqrt(np.maximum(x, 0.0))
        mean = np.maximum(0.5 * (sd[:-1] + sd[1:]), 1e-3 * math.sqrt(self.xv))
        tangent = self.tangent.copy()
        tangent[:len(mean)] = mean
        if np.allclose(tangent, self.tangent, rtol=0.05):
            return False
        self.tangent = tangent
        return True

    def backward(self):
        """The largest x at each node from which the goal is reached at rest, (count + 1,)."""
        bound = [0.0] * (self.count + 1)
        X = 0.0
        highs = self.x_high.tolist()
        lines, extra = self.back
        for i in range(self.count - 1, -1, -1):
            best = highs[i]
            a0, b0, a1, b1 = lines[i]
            value = a0 * X + b0
            if value < best:
                best = value
            value = a1 * X + b1
            if value < best:
                best = value
            if extra and i in extra:
                for alpha, beta in zip(*extra[i]):
                    best = min(best, alpha * X + beta)
            X = best
            bound[i] = X
        bound = np.array(bound)
        if (bound < 0).any():
            i = int(np.flatnonzero(bound < 0)[-1])
            raise TrajectoryError(f'the straight path cannot be timed within the drive '
                                  f'limits: no way to stop after s={self.s[i]:.4f}, '
                                  f'q={_round(self.q[i])}')
        return bound

    def forward(self, x0, bound):
        """Accelerate as hard as the limits allow, within `bound`: x (count + 1,), u (count,)."""
        ds2 = 2 * self.ds
        x = [x0]
        X = x0
        lines, extra = self.ahead
        for i, (target, (r0, p0, r1, p1)) in enumerate(zip(bound.tolist()[1:], lines)):
            best = (target - X) / ds2
            value = p0 + r0 * X
            if value < best:
                best = value
            value = p1 + r1 * X
            if value < best:
                best = value
            if extra and i in extra:
                for r, p in zip(*extra[i]):
                    best = min(best, p + r * X)
            X += ds2 * best
            x.append(X if X > 0.0 else 0.0)
        x = np.array(x)
        x[-1] = 0.0
        stall = np.flatnonzero(x[1:-1] <= 0.0)
        if len(stall):
            i = int(stall[0]) + 1
            raise TrajectoryError(f'the straight path cannot be timed within the drive '
                                  f'limits: it stalls at s={self.s[i]:.4f}, '
                                  f'q={_round(self.q[i])}')
        return x, self._checked(x, np.diff(x) / ds2)

    def brake(self, x0, cut_error=None):
        """Decelerate as hard as the limits allow from x0 to rest.

        Returns (s, x, u) up to the stop, the last segment cut where x reaches 0, or
        (None, x, None) if the line is too short to stop on."""
        ds2 = 2 * self.ds
        x = [x0]
        X = x0
        lines, extra = self.behind
        for i, (r0, p0, r1, p1) in enumerate(lines):
            if self.empty is not None and self.empty[0] <= i:
                raise self.empty[1]
            best = max(p0 + r0 * X, p1 + r1 * X)
            if extra and i in extra:
                for r, p in zip(*extra[i]):
                    best = max(best, p + r * X)
            if not best < 0:
                raise TrajectoryError(
                    f'the drives cannot brake along the start velocity at s={self.s[i]:.4f} '
                    f'of the braking line, q={_round(self.q[i])}')
            following = X + ds2 * best
            if following <= 0.0:
                s = np.append(self.s[:i + 1], self.s[i] + X / (-2 * best))
                x.append(0.0)
                x = np.array(x)
                u = np.append(np.diff(x[:-1]) / ds2, best)
                return s, x, self._checked(x, u)
            X = following
            x.append(X)
        return None, np.array(x), None

    def _checked(self, x, u):
        """u, after checking every constraint of every segment of the profile."""
        count = len(u)
        A, B, E = self.A[:count], self.B[:count], self.E[:count]
        slack = A * u[:, None] + B * x[:count, None] - E
        scale = np.abs(A * u[:, None]) + np.abs(B * x[:count, None]) + np.abs(E)
        bad = slack > _TOL * np.maximum(scale, 1.0)
        if bad.any():
            i, k = np.argwhere(bad)[0]
            raise TrajectoryError(
                f'the straight path cannot be timed within the drive limits: constraint '
                f'{k} broken by {slack[i, k]:.3g} at s={self.s[i]:.4f}, q={_round(self.q[i])}')
        return u

    def piece(self, s, x, u):
        """The _Piece of a planned profile."""
        return _Piece(self.q0, self.delta, s, x, u)


def _round(q):
    """q as a short list for messages."""
    return [round(float(v), 6) for v in q]


def _rows(A, B, E, mask, sign):
    """The rows of A u + B x <= E where `mask`, gathered to the left of each segment's row
    and padded with sign u <= inf (rows that bound nothing): three (count, width) arrays."""
    width = max(int(mask.sum(axis=1).max()), 1)
    order = np.argsort(~mask, axis=1, kind='stable')[:, :width]
    kept = np.take_along_axis(mask, order, axis=1)
    return (np.where(kept, np.take_along_axis(A, order, axis=1), sign),
            np.where(kept, np.take_along_axis(B, order, axis=1), 0.0),
            np.where(kept, np.take_along_axis(E, order, axis=1), np.inf))


def _envelope(slopes, offsets, high):
    """The lines y = offset + slope t (a row per segment) whose minimum over t in
    [0, high[row]] matters.

    Mostly two lines make the minimum: the lowest at t = 0 and the lowest at t = high (one
    line if it is the same). Their minimum is concave, so every other line is above it on
    the whole range if it is above it at the ends and at their crossing. Returns the two
    lines of every row as a list of (slope0, offset0, slope1, offset1) and, for the rows
    where two are not enough, every line: {row: (slopes, offsets)}."""
    high = np.where(np.isfinite(high), high, 0.0)
    rows = np.arange(len(slopes))
    k0 = np.argmin(offsets, axis=1)
    k1 = np.argmin(offsets + slopes * high[:, None], axis=1)
    s0, o0, s1, o1 = slopes[rows, k0], offsets[rows, k0], slopes[rows, k1], offsets[rows, k1]
    with np.errstate(divide='ignore', invalid='ignore'):
        cross = (o1 - o0) / (s0 - s1)
        cross = np.where(np.isfinite(cross) & (cross > 0) & (cross < high), cross, 0.0)
        envelope = np.minimum(o0 + s0 * cross, o1 + s1 * cross)
        values = offsets + slopes * cross[:, None]
    tolerance = 1e-12 * np.abs(envelope)
    bad = ~np.all((values >= (envelope - tolerance)[:, None]) | np.isnan(values), axis=1)
    bad &= np.isfinite(envelope)
    extra = {int(i): (slopes[i].tolist(), offsets[i].tolist()) for i in np.flatnonzero(bad)}
    return np.stack([s0, o0, s1, o1], axis=1).tolist(), extra
