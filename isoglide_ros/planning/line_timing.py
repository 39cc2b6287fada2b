"""The timing problem of one straight joint-space line, discretized (for time_optimal).

On q(s) = q0 + s delta, s in [0, 1], cut into segments (equal ones, the first and the last
cut again into geometrically shorter ones towards the ends: see `Line`), segment i (nodes i
and i + 1, length ds_i) has a constant u_i = s_ddot, so x = s_dot^2 is linear in s:
x_{i+1} = x_i + 2 ds_i u_i.
The drive forces F = a(s) u + b(s) x + c(s) + friction must stay within the limits at BOTH
ends of every segment, with that segment's u: one-sided rows A u_i + B x_i <= E per segment
(`_Table`), per axis the upper and the lower force limit at node i and at node i + 1, and the
acceleration limit. The velocity limit caps x. Friction enters through lines in x that bound
it from above and below (`_friction_lines`).

Three passes use the rows, each a Python loop over precomputed lines (a few per segment):
`Line.backward` (the largest x at each node that can still stop at the end: for each
segment a linear programme in (u_i, x_i) solved in closed form), `Line.forward` (accelerate
as hard as the rows allow without leaving it) and `Line.brake` (decelerate as hard as they
allow until rest). Each profile is checked row by row afterwards.

Friction helps braking (and hinders accelerating) by an amount that depends on the speed:
Coulomb friction rises from 0 at rest to nearly `coulomb` within a few velocity bands, the
viscous term grows with the speed. Its upper bound is valid at any speed; the lower bound
that counts on its help holds only in a range of x per segment, fitted to an estimate of
the speeds (a first pass on a coarse grid) or, before that, above `fast` (4 bands on every
axis: tanh(4) = 0.9993). A pass that leaves those ranges raises OutOfRange and is run again
choosing, segment by segment, between that table, the one above `fast` and one that holds
at any speed, from the end it knows and the end it computes (`Line.prepare`).
"""

import math
from typing import TYPE_CHECKING

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import TrajectoryError, WorkspaceError
from isoglide_ros.model.dynamics import inverse_dynamics
from isoglide_ros.model.types import BoolArray, FloatArray, IntArray
from isoglide_ros.planning.trajectory import first_workspace_failure, path_spacing

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

REL_MARGIN = 1e-7           # taken off every force limit: rounding of the planned forces
CHORD_SAFETY = 4.0          # factor on the estimated force deviation inside a segment
COULOMB_RISE = 4.0          # velocity bands after which Coulomb friction is counted on
END_NODES = 6               # extra nodes in the first and in the last segment
END_RATIO = 1.0 / 3.0       # each of them that much closer to the end than the one before
_TOL = 1e-9                 # relative slack of the checks of a profile
_RANGE = 1e-12              # relative slack on the range of x of friction lines (rounding)

# a pass's profile: (s, x, u) with nodes s (n + 1,), x = s_dot^2 (n + 1,), s_ddot u (n,)
Timing = tuple[FloatArray, FloatArray, FloatArray]
# where a line first fails: (node, the error to raise)
_Failure = tuple[int, Exception]
# per segment the range of x where a table's friction lines hold: (floors, ceilings)
_Ranges = tuple[list[float], list[float]]


class OutOfRange(Exception):
    """A pass left the range of x where its friction lines hold, at segment `args[0]`."""


class LineLimits:
    """The limits a line is timed within (one set per plan).

    Attributes:
        params: RobotParams; vmax: per-axis velocity limits (3,) [m/s]; amax: per-axis
            acceleration limits (3,) [m/s^2] or None; force: the drives' force_limit (3,)
            [N]; coulomb, viscous, band: the sliders' friction (3,) each; spacing: the
            path step of trajectory.path_spacing [m].
        drives: the transmissions (model.transmission) or None; with them k, inertia,
            middle, half, peak (3,) each, and blended: the axes whose screw's loss factor
            changes with the direction of the power (half > 0).
    """

    def __init__(self, params: 'RobotParams', vmax: FloatArray,
                 amax: FloatArray | None) -> None:
        self.params = params
        self.vmax = vmax
        self.amax = amax
        self.force = np.array(params.force_limits, dtype=float)
        self.coulomb, self.viscous, self.band = (np.array(c, dtype=float)
                                                 for c in params.friction_constants)
        self.spacing = path_spacing(params)
        self.drives = params.transmissions
        self.blended = np.zeros(3, bool)
        if self.drives is not None:
            self.k, self.inertia, self.middle, self.half, self.peak = (
                np.array([getattr(d, n) for d in self.drives])
                for n in ('k', 'inertia', 'middle', 'half', 'peak'))
            self.blended = self.half > 0


class Line:
    """The timing problem of q0 + s delta (delta != 0), s in [0, 1].

    The grid: `count` equal segments, the first and the last cut again at END_NODES nodes
    ds END_RATIO^k from the ends (k = 1 .. END_NODES). On a segment u is constant, so the
    force limit holds at the segment's worst point; next to rest that is where friction has
    not risen yet, and short end segments keep that stretch short.

    Args:
        limits: the plan's LineLimits.
        q0: start (3,) [m]; delta: the line (3,) [m]; count: number of equal segments.
        name: what the messages call the line.
    """

    def __init__(self, limits: LineLimits, q0: FloatArray, delta: FloatArray, count: int,
                 name: str = 'straight path') -> None:
        self.limits, self.q0, self.delta, self.name = limits, q0, delta, name
        base = np.linspace(0.0, 1.0, count + 1)
        ends = base[1] * END_RATIO ** np.arange(END_NODES, 0, -1)    # ascending
        s = np.concatenate([[0.0], ends, base[1:-1], 1.0 - ends[::-1], [1.0]])
        indices = np.arange(count + 1) + END_NODES                   # base nodes in s
        indices[0], indices[-1] = 0, len(s) - 1
        self._grid(s, indices)
        self.workspace_error: _Failure | None = None
        coefficients = self._coefficients()
        # a, b, c only on a line inside the workspace (else workspace_error says where not)
        if coefficients is not None:
            self.a, self.b, self.c = coefficients
            self.margin = self._chord_margin()

    def _grid(self, s: FloatArray, base: IntArray) -> None:
        """Set the nodes s, the equal-step ones among them (indices `base`) and what depends
        on the line and its grid only."""
        limits, delta = self.limits, self.delta
        self.s, self.base = s, base
        self.count = count = len(s) - 1
        self.ds = np.diff(s)
        self.step = 1.0 / (len(base) - 1)
        self.q = self.q0 + s[:, None] * delta
        self.moving = moving = delta != 0
        length = np.abs(delta[moving])
        self.xv = float(np.min((limits.vmax[moving] / length) ** 2))
        self.ua = (math.inf if limits.amax is None else
                   float(np.min(limits.amax[moving] / length)))
        # the screw's loss factor rises over the velocity band as Coulomb friction does
        rubbing = moving & ((limits.coulomb > 0) | limits.blended)
        fast = (float(np.max((COULOMB_RISE * limits.band[rubbing]
                              / np.abs(delta[rubbing])) ** 2)) if rubbing.any() else 0.0)
        self.fast = fast if fast < self.xv else 0.0
        self.viscous = bool(np.any(limits.viscous[moving] > 0))
        self.rubbing = self.viscous or bool(np.any(moving & (limits.coulomb > 0)))
        self.friction = self.rubbing or bool(np.any(rubbing))
        self.tangent = np.full(count, 0.5 * math.sqrt(self.xv))  # s_dot of the viscous lines
        self.floor = np.zeros(count)             # the range of x the fitted friction lines
        self.ceiling = np.full(count, self.xv)   # hold in (refine_friction)
        self.refined = False
        self.tables: list[_Table] = []
        self._ranges: list[_Ranges] = []
        self._bands: list[_Ranges] = []
        # (kind, braking): (table, range, band) of prepare
        self._built: dict[tuple[str, bool], tuple[_Table, _Ranges, _Ranges]] = {}

    def coarse(self, every: int) -> 'Line | None':
        """The same line on every `every`-th equal-step node and the last (None if that
        leaves fewer than 20 segments): a cheap first estimate of the speeds, not checked
        against the limits between its nodes."""
        base = self.base[::every]
        if base[-1] != self.base[-1]:
            base = np.append(base, self.base[-1])
        if len(base) < 21:
            return None
        line = object.__new__(Line)
        line.limits, line.q0, line.delta, line.name = (self.limits, self.q0, self.delta,
                                                       self.name)
        line._grid(self.s[base], np.arange(len(base)))
        line.workspace_error = None
        line.a, line.b, line.c = self.a[base], self.b[base], self.c[base]
        line.margin = (self.margin[0][base], self.margin[1][base])     # the fine line's
        return line

    def _coefficients(self) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """a, b, c (count + 1, 3) from one inverse_dynamics batch, or None and
        self.workspace_error = (node, error) if a node is outside the workspace.

        a and b are taken along the unit direction and scaled by |delta| and |delta|^2 (a
        is linear in delta, b quadratic): ID(q, 0, delta) - c for a short delta would lose
        a's digits to c's (250 N against 1e-8 N for a 1 nm line)."""
        n = len(self.q)
        params = self.limits.params
        zero = np.zeros((n, 3))
        length = float(np.linalg.norm(self.delta))
        along = np.broadcast_to(self.delta / length, (n, 3))
        try:
            forces = inverse_dynamics(params, np.vstack([self.q, self.q, self.q]),
                                      np.vstack([zero, zero, along]),
                                      np.vstack([zero, along, zero]))
        except WorkspaceError:
            failing = first_workspace_failure(params, self.q)
            if failing is None:
                raise
            first, error, reason = failing
            failure = type(error)(
                f'{self.name} {_round(self.q[0])} -> {_round(self.q[-1])} m at '
                f's={self.s[first]:.6g}: {reason}')
            failure.q = self.q[first].copy()
            self.workspace_error = (int(first), failure)
            return None
        c = forces[:n]
        return (forces[n:2 * n] - c) * length, (forces[2 * n:] - c) * (length * length), c

    def first_infeasible(self, nodes: int | None = None) -> _Failure | None:
        """(node, error) of the first node outside the workspace or where the drives cannot
        hold the robot still (and overcome Coulomb friction, inside), or whose segment has
        no admissible speed (after prepare); None if none among the first `nodes` nodes."""
        found: list[_Failure] = []
        if self.workspace_error is not None:
            found.append(self.workspace_error)
        else:
            force = self.limits.force * (1 - REL_MARGIN)
            need, rubbing = self._static_need()
            bad = np.argwhere(force - need <= 0)
            if len(bad):
                i, j = (int(v) for v in bad[0])
                end = {0: 'start', self.count: 'goal'}.get(i)
                hold = self.c[i, j]
                if end:
                    what = f'{end} q={_round(self.q[i])}: holding it needs {hold:.6g} N'
                else:
                    what = f'the {self.name} at s={self.s[i]:.6g}, q={_round(self.q[i])}: '
                    what += (f'moving on needs {hold + rubbing[i, j]:.6g} N ({hold:.6g} N '
                             f'to hold still, {abs(rubbing[i, j]):g} N of Coulomb friction '
                             f'against the drive)' if need[i, j] > abs(hold) else
                             f'holding still needs {hold:.6g} N')
                found.append((i, TrajectoryError(
                    f'{what} on axis {AXES[j]}, beyond the drive\'s force_limit '
                    f'{self.limits.force[j]:g} N')))
            elif self.limits.drives is not None:
                torque = self._torque_need(rubbing)
                bad = np.argwhere(self.limits.peak * (1 - REL_MARGIN) - torque <= 0)
                if len(bad):
                    i, j = (int(v) for v in bad[0])
                    end = {0: 'start', self.count: 'goal'}.get(i)
                    where = (f'{end} q={_round(self.q[i])}' if end else
                             f'the {self.name} at s={self.s[i]:.6g}, q={_round(self.q[i])}')
                    found.append((i, TrajectoryError(
                        f'{where}: {"holding it" if end else "moving on"} needs '
                        f'{torque[i, j]:.6g} N*m of motor torque on axis {AXES[j]}, beyond '
                        f'the motor\'s peak_torque {self.limits.peak[j]:g} N*m')))
        for table in self.tables:
            if table.empty is not None:
                found.append(table.empty)
        found = [f for f in found if nodes is None or f[0] < nodes]
        return min(found, key=lambda f: f[0]) if found else None

    def _static_need(self) -> tuple[FloatArray, FloatArray]:
        """The force each drive needs, per node, to hold the robot still and, inside the
        line, to move on slowly (count + 1, 3) [N]; and the Coulomb force on the drive there
        (count + 1, 3) [N], coulomb sign(delta) (0 at the ends, at rest).

        Moving slowly the drive delivers c + f, the friction f between 0 (at rest) and
        coulomb sign(delta) (a few velocity bands on): against the drive where it works
        against gravity (c and delta of one sign), with it where gravity pulls the robot
        along (moving down: friction helps hold it). |c + f| is convex in f, so the worst
        is at one end of that range. (Creeping within the band, where friction has not
        risen, is the tanh's smoothing of sign(q_dot), not a motion to plan on.)"""
        rubbing = np.where(self.moving, self.limits.coulomb * np.sign(self.delta), 0.0)
        rubbing = np.broadcast_to(rubbing, self.c.shape).copy()
        rubbing[[0, -1]] = 0.0                                   # at rest: no friction yet
        return np.maximum(np.abs(self.c), np.abs(self.c + rubbing)), rubbing

    def _torque_need(self, rubbing: FloatArray) -> FloatArray:
        """The motor torque each axis needs, per node, to hold the robot still (at the ends,
        at rest: e_mid) and, inside, to move on slowly along the line (count + 1, 3)
        [N*m]: (F / k) e with the force of _static_need (friction at either end of its
        range) and e that of the direction of the power (moving: no blend)."""
        limits = self.limits
        sign = np.sign(self.delta)
        need = np.broadcast_to(limits.middle * np.abs(self.c) / limits.k, self.c.shape).copy()
        inner = [sign * (self.c[1:-1] + f) for f in (0.0, rubbing[1:-1])]
        moving = np.maximum.reduce([np.where(g > 0, g * (limits.middle + limits.half),
                                             -g * (limits.middle - limits.half)) / limits.k
                                    for g in inner])
        need[1:-1] = np.where(self.moving, moving, need[1:-1])
        return need

    def require_feasible(self, nodes: int) -> None:
        """Raise the first problem among the first `nodes` nodes (see first_infeasible)."""
        bad = self.first_infeasible(nodes)
        if bad is not None:
            raise bad[1]

    def _chord_margin(self) -> tuple[FloatArray, FloatArray]:
        """Per node and axis: how far the force can leave its chord next to the node, as
        m0 + m1 x ([N], [N per unit of x], (count + 1, 3) each).

        Inside a segment x is linear in s and u constant, so the force leaves the chord of
        its end values by at most ds^2 / 8 max|F''|, F'' = a'' u + b'' x + 4 b' u + c''
        (friction is bounded by lines in x). The derivatives come from the grid's
        differences, |u| from what the drives and the limits allow; the b'' x part stays a
        line in x (large where b curves fast, as near a stretched arm, but only at speed)."""
        a, b, c = self.a[self.base], self.b[self.base], self.c[self.base]
        limits = self.limits
        friction = np.where(self.moving, limits.coulomb + limits.viscous
                            * np.abs(self.delta) * math.sqrt(self.xv), 0.0)
        with np.errstate(divide='ignore'):
            reach = (2 * limits.force + np.abs(b) * self.xv + friction) / np.abs(a)
        u_bound = min(float(np.max(np.min(reach, axis=1))), self.ua)
        second = [np.abs(v[:-2] - 2 * v[1:-1] + v[2:]) for v in (a, b, c)]
        first = np.abs(b[2:] - b[:-2]) / 2
        margins: list[FloatArray] = []
        for inner in ((second[0] * u_bound + 4 * first * u_bound * self.step + second[2]) / 8,
                      second[1] / 8):
            per_node = np.vstack([inner[:1], inner[:1], inner, inner[-1:], inner[-1:]])
            base = np.maximum.reduce([per_node[:-2], per_node[1:-1], per_node[2:]])
            # the nodes inside the end segments: the margin of those segments (shorter)
            margin = np.empty((len(self.s), 3))
            margin[:END_NODES + 1] = np.maximum(base[0], base[1])
            margin[-END_NODES - 1:] = np.maximum(base[-1], base[-2])
            margin[self.base] = base
            margins.append(CHORD_SAFETY * margin)
        return margins[0], margins[1]

    def prepare(self, braking: bool = False, fallback: bool = False,
                slow_only: bool = False) -> None:
        """Build the tables of rows, each for friction lines that hold in a range of x per
        segment; lines for the braking pass if `braking`, else for the backward and forward
        passes.

        Without friction one table (valid at any speed). With friction first one table that
        counts on it, in the fitted ranges (after refine_friction) or above `fast` (less
        next to the ends, see _near_rest): a pass that leaves its ranges raises OutOfRange.
        With `fallback` that table, then the one above `fast` and the one for any speed (no
        range), the first that holds taken on each segment; with `slow_only` the last
        alone."""
        count = self.count
        kinds = []
        if self.friction and not slow_only:
            kinds.append('fitted')
            if fallback and self.refined and self.fast:
                kinds.append('fast')
        if fallback or slow_only or not kinds:
            kinds.append('anywhere')
        self.strict = not (fallback or slow_only or not self.friction)
        built: list[tuple[_Table, _Ranges, _Ranges]] = []
        for kind in kinds:
            # a table is built once per set of friction lines (guess_speeds and
            # refine_friction start a new set): a fallback reuses the first pass's
            key = (kind, braking)
            if key not in self._built:
                if kind == 'anywhere':
                    floor, ceiling = np.zeros(count), np.full(count, self.xv)
                elif kind == 'fast':
                    floor, ceiling = np.full(count, self.fast), np.full(count, self.xv)
                elif self.refined:
                    floor, ceiling = self.floor, self.ceiling
                else:
                    floor = np.minimum(self.fast, self._near_rest())
                    ceiling = np.full(count, self.xv)
                # the ranges as lists, and with their rounding slack, for the passes' tests
                self._built[key] = (_Table(self, floor, ceiling, braking),
                                    (floor.tolist(), ceiling.tolist()),
                                    ((floor * (1 - _RANGE)).tolist(),
                                     (ceiling * (1 + _RANGE)).tolist()))
            built.append(self._built[key])
        self.tables = [table for table, _, _ in built]
        self._ranges = [ranges for _, ranges, _ in built]
        self._bands = [band for _, _, band in built]

    def _slowest(self) -> float:
        """The smallest |u| the drives allow anywhere on the line at rest (every axis, every
        node, Coulomb friction at its worst: see _static_need), >= 0."""
        reach = ((self.limits.force - self._static_need()[0])
                 / np.maximum(np.abs(self.a), 1e-300))
        return max(float(np.min(reach)), 0.0)

    def _near_rest(self) -> FloatArray:
        """Per segment, half the x it would have at the slowest acceleration from rest at
        either end (2 u s): where a move from or to rest cannot be faster (an estimate for
        the first floors: a pass that goes slower raises OutOfRange)."""
        return self._slowest() * np.minimum(self.s[:-1], 1.0 - self.s[1:])

    def guess_speeds(self, x0: float, braking: bool) -> None:
        """First viscous tangents from a guess of x: from x0 at the slowest acceleration up
        and, for a move, down to rest at the end; a braking from x0 down to a tenth of it at
        the end of its line. The tangent at the guessed speed: its excess at rest (viscous
        |delta| t / 2) stays small next to rest."""
        if braking:     # (too slow a guess would overrate friction at speed: no lower)
            x = x0 * np.clip(1.0 - self.s, 0.1, 1.0)
        else:
            slowest = self._slowest()
            x = np.minimum(x0 + 2 * slowest * self.s, 2 * slowest * (1.0 - self.s))
        x = np.clip(0.5 * (x[:-1] + x[1:]), 1e-6 * self.xv, self.xv)
        self.tangent = np.sqrt(x)
        self._built = {}

    def backward(self) -> tuple[FloatArray, list[int]]:
        """The largest x at each node from which the line's end is reached at rest,
        (count + 1,), and the table used on each segment (count,)."""
        bounds = [0.0] * (self.count + 1)
        used = [0] * self.count
        tables = [(t.x_high.tolist(), *t.back, *r, *band)
                  for t, r, band in zip(self.tables, self._ranges, self._bands)]
        last, strict = len(tables) - 1, self.strict
        X = 0.0
        for i in range(self.count - 1, -1, -1):
            for k, (highs, lines, extra, _, ceilings, lows, tops) in enumerate(tables):
                # within the table's range: x_i up to its ceiling, aiming at most there
                ceiling = ceilings[i]
                target = X if X <= ceiling else ceiling
                a0, b0, a1, b1 = lines[i]
                best = min(highs[i], ceiling, a0 * target + b0, a1 * target + b1)
                if extra and i in extra:
                    best = min([best] + [a * target + b for a, b in zip(*extra[i])])
                if lows[i] <= min(target, best) and max(target, best) <= tops[i]:
                    break
                if k == last:
                    if strict:
                        raise OutOfRange(i)
                    break
            X = best
            bounds[i] = X
            used[i] = k
        bound = np.array(bounds)
        if (bound < 0).any():
            i = int(np.flatnonzero(bound < 0)[-1])
            raise TrajectoryError(f'the {self.name} cannot be timed within the drive '
                                  f'limits: no way to stop after s={self.s[i]:.6g}, '
                                  f'q={_round(self.q[i])}')
        return bound, used

    def forward(self, x0: float, bound: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Accelerate as hard as the rows allow from x0, within `bound`: x (count + 1,),
        u (count,) (checked)."""
        steps = (2 * self.ds).tolist()
        tables = [(*t.ahead, *band) for t, band in zip(self.tables, self._bands)]
        last, strict = len(tables) - 1, self.strict
        nodes, used = [x0], []
        X = x0
        for i, (target, ds2) in enumerate(zip(bound.tolist()[1:], steps)):
            for k, (lines, extra, lows, tops) in enumerate(tables):
                r0, p0, r1, p1 = lines[i]
                best = min((target - X) / ds2, p0 + r0 * X, p1 + r1 * X)
                if extra and i in extra:
                    best = min([best] + [p + r * X for r, p in zip(*extra[i])])
                following = X + ds2 * best
                # (x reaching 0 at the end: following is 0 up to rounding, either sign)
                if lows[i] <= min(X, max(following, 0.0)) and max(X, following) <= tops[i]:
                    break
                if k == last:
                    if strict:
                        raise OutOfRange(i)
                    break
            X = following if following > 0.0 else 0.0
            nodes.append(X)
            used.append(k)
        x = np.array(nodes)
        x[-1] = 0.0
        stall = np.flatnonzero(x[1:-1] <= 0.0)
        if len(stall):
            i = int(stall[0]) + 1
            raise TrajectoryError(f'the {self.name} cannot be timed within the drive '
                                  f'limits: it stalls at s={self.s[i]:.6g}, '
                                  f'q={_round(self.q[i])}')
        return x, self.checked(x, np.diff(x) / (2 * self.ds), used)

    def brake(self, x0: float) -> Timing | None:
        """Decelerate as hard as the rows allow from x0 to rest.

        Returns (s, x, u) up to the stop (the last segment cut where x reaches 0; u
        checked), or None if the line is too short to stop on."""
        steps = (2 * self.ds).tolist()
        tables = [(*t.behind, (t.x_high * (1 + _TOL)).tolist(), *band)
                  for t, band in zip(self.tables, self._bands)]
        last, strict = len(tables) - 1, self.strict
        nodes, used = [x0], []
        X = x0
        for i, ds2 in enumerate(steps):
            for k, (lines, extra, highs, lows, tops) in enumerate(tables):
                r0, p0, r1, p1 = lines[i]
                best = max(p0 + r0 * X, p1 + r1 * X)
                if extra and i in extra:
                    best = max([best] + [p + r * X for r, p in zip(*extra[i])])
                following = X + ds2 * best
                # x reaching 0 inside the segment: the floor is met by X (and 0 if 0); and
                # X admissible on the segment (some u within every row)
                if lows[i] <= min(X, max(following, 0.0)) and X <= tops[i] and X <= highs[i]:
                    break
                if k == last:
                    if strict:
                        raise OutOfRange(i)
                    break
            empty = self.tables[k].empty
            if empty is not None and empty[0] <= i:
                raise empty[1]
            if not (best < 0 and X <= tables[k][2][i]):
                raise TrajectoryError(
                    f'the drives cannot brake along the start velocity at s={self.s[i]:.6g} '
                    f'of the {self.name}, q={_round(self.q[i])}')
            used.append(k)
            if following <= 0.0:
                s = np.append(self.s[:i + 1], self.s[i] + X / (-2 * best))
                nodes.append(0.0)
                x = np.array(nodes)
                u = np.append(np.diff(x[:-1]) / (2 * self.ds[:i]), best)
                return s, x, self.checked(x, u, used)
            X = following
            nodes.append(X)
        return None

    def checked(self, x: FloatArray, u: FloatArray, used: list[int]) -> FloatArray:
        """u, after checking the profile (x (n + 1,), u (n,)) against every row of the table
        each segment used, and that each segment kept in the range of x where the friction
        lines of its table hold."""
        n = len(u)
        tables = np.array(used)
        rows = [np.where(tables[:, None] == k, getattr(self.tables[k], name)[:n], 0.0)
                for k in range(len(self.tables)) for name in ('A', 'B', 'E')]
        A, B, E = (sum(rows[m::3]) for m in range(3))
        slack = A * u[:, None] + B * x[:n, None] - E
        scale = np.abs(A * u[:, None]) + np.abs(B * x[:n, None]) + np.abs(E)
        bad = slack > _TOL * np.maximum(scale, 1.0)
        low, high = np.minimum(x[:-1], x[1:]), np.maximum(x[:-1], x[1:])
        slow = np.zeros(n, bool)
        for k, (floor, ceiling) in enumerate(self._ranges):
            slow |= (tables == k) & ((low < np.array(floor[:n]) * (1 - 2 * _RANGE))
                                   | (high > np.array(ceiling[:n]) * (1 + 2 * _RANGE)))
        if bad.any() or slow.any():
            i = int(np.argmax(bad.any(axis=1) | slow))
            raise TrajectoryError(
                f'the {self.name} cannot be timed within the drive limits: the timing '
                f'fails its check at s={self.s[i]:.6g}, q={_round(self.q[i])}')
        return u

    def refine_friction(self, x: FloatArray, s: FloatArray | None = None) -> None:
        """Fit the friction lines to profile x (on nodes s, default this line's): tangents
        at each segment's mean speed, its range of x to [half, twice] its own."""
        if s is not None:                   # a profile on another grid: x linear in s
            x = np.interp(self.s, s, x, right=0.0)
        sd = np.sqrt(np.maximum(x, 0.0))
        self.tangent = np.maximum(0.5 * (sd[:-1] + sd[1:]), 1e-3 * math.sqrt(self.xv))
        self.floor = 0.5 * np.minimum(x[:-1], x[1:])
        self.ceiling = np.clip(2 * np.maximum(x[:-1], x[1:]), 1e-9 * self.xv, self.xv)
        self.refined = True
        self._built = {}


class _Table:
    """The rows A u + B x <= E of every segment of a line (count, 12 or 14), with the lines
    of its passes, for friction lines that hold for x in [floor, ceiling] (count,) each.

    Attributes:
        A, B, E: the rows; x_high: the largest x_i with an admissible u (count,);
        empty: (segment, TrajectoryError) of the first segment without one, or None;
        back, ahead or behind: the passes' lines (see `_envelope`).
    """

    # the lines of the passes: per segment (slope0, offset0, slope1, offset1), and the
    # segments where more lines count ({segment: (slopes, offsets)})
    back: tuple[list[list[float]], dict[int, tuple[list[float], list[float]]]]
    ahead: tuple[list[list[float]], dict[int, tuple[list[float], list[float]]]]
    behind: tuple[list[list[float]], dict[int, tuple[list[float], list[float]]]]

    def __init__(self, line: Line, floor: FloatArray, ceiling: FloatArray,
                 braking: bool) -> None:
        ds, a, b, c = line.ds[:, None], line.a, line.b, line.c
        m0, m1 = line.margin                                         # (count + 1, 3) each
        h = line.limits.force * (1 - REL_MARGIN) - m0
        # the upper (sign +1) and the lower (-1) force limits: (A, B, E)
        sides: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        for sign, f0, f1 in zip((1.0, -1.0), *_friction_lines(line, floor, ceiling)):
            # sign (a u + (b + f1) x + c + f0) + m1 x <= h at both ends, x_{i+1} = x + 2 ds u
            slope0 = sign * (b[:-1] + f1) + m1[:-1]
            slope1 = sign * (b[1:] + f1) + m1[1:]
            sides.append((np.hstack([sign * a[:-1], sign * a[1:] + 2 * ds * slope1]),
                          np.hstack([slope0, slope1]),
                          np.hstack([h[:-1] - sign * (c[:-1] + f0),
                                     h[1:] - sign * (c[1:] + f0)])))
        (pa, pb, pe), (ma, mb, me) = sides
        torque = _torque_rows(line, floor, ceiling)
        A, B, E = (np.hstack([p, m] + [r[k] for r in torque])
                   for k, (p, m) in enumerate(((pa, ma), (pb, mb), (pe, me))))
        ones = np.ones((line.count, 1))
        accel = math.isfinite(line.ua)
        if accel:
            A, B, E = (np.hstack([r, ones * v, ones * w]) for r, v, w in
                       zip((A, B, E), (1.0, 0.0, line.ua), (-1.0, 0.0, line.ua)))
        self.A, self.B, self.E = A, B, E
        # rows bounding u from above (A > 0) and from below (A < 0); rows without u bound x
        plus = pa > 0
        if not torque and np.all(plus == (ma < 0)) and np.all(plus | (pa < 0)):
            # one of each, always
            up = [np.where(plus, p, m) for p, m in zip((pa, pb, pe), (ma, mb, me))]
            low = [np.where(plus, m, p) for p, m in zip((pa, pb, pe), (ma, mb, me))]
            if accel:
                up = [np.hstack([v, ones * w]) for v, w in zip(up, (1.0, 0.0, line.ua))]
                low = [np.hstack([v, ones * w]) for v, w in zip(low, (-1.0, 0.0, line.ua))]
        else:
            up, low = _rows(A, B, E, A > 0, 1.0), _rows(A, B, E, A < 0, -1.0)
        (ua, ub, ue), (la, lb, le) = up, low
        top = np.full(line.count, line.xv)
        with np.errstate(divide='ignore', invalid='ignore'):
            # u_i <= p + r x_i per upper row, u_i >= p + r x_i per lower row (as -(-p - r x))
            ahead, ahead_extra = _envelope(-ub / ua, ue / ua, top)
            behind, behind_extra = _envelope(lb / la, -le / la, top)
        behind = -behind    # (r0, p0, r1, p1) of the two lines whose max is the lower bound
        self.x_high, x_low, never = self._admissible(line, ahead, behind, A, B, E, ds)
        extra = sorted(set(ahead_extra) | set(behind_extra))
        if extra:                           # more than two lines: every pair
            self.x_high[extra], x_low[extra], never[extra] = self._admissible_rows(
                line, extra, up, low, A, B, E)
        never |= x_low > self.x_high * (1 + _TOL)
        self.empty: _Failure | None = None
        if never.any():
            i = int(np.argmax(never))
            self.empty = (i, TrajectoryError(
                f'the {line.name} cannot be timed within the drive limits: no admissible '
                f'speed at s={line.s[i]:.6g}, q={_round(line.q[i])}'))
        if braking:
            self.behind = (behind.tolist(), _lines(-lb / la, le / la, behind_extra))
            return
        with np.errstate(divide='ignore', invalid='ignore'):
            # backward: x_i <= alpha X_{i+1} + beta for each lower row with 2 ds B - A > 0
            # (u >= (E - B x) / A and u <= (X_{i+1} - x) / (2 ds) admit a common u)
            gam = 2 * ds * lb - la
            use = gam > 0
            alpha = np.where(use, -la / gam, 0.0)
            beta = np.where(use, 2 * ds * le / gam, np.inf)
        back, back_extra = _envelope(alpha, beta, top)
        self.back = (back.tolist(), _lines(alpha, beta, back_extra))
        self.ahead = (ahead.tolist(), _lines(-ub / ua, ue / ua, ahead_extra))

    @staticmethod
    def _admissible(line: Line, ahead: FloatArray, behind: FloatArray, A: FloatArray,
                    B: FloatArray, E: FloatArray, ds: FloatArray
                    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The range of x_i in which some u_i is admissible, per segment: (x_high, x_low,
        never) from the two lines of the upper and of the lower bound of u (each pair
        gamma x <= delta), the rows without u, and x_{i+1} >= 0 against the upper lines."""
        (ur0, up0, ur1, up1), (lr0, lp0, lr1, lp1) = ahead.T, behind.T
        gam = np.stack([lr0 - ur0, lr1 - ur0, lr0 - ur1, lr1 - ur1,
                        -1 / (2 * ds[:, 0]) - ur0, -1 / (2 * ds[:, 0]) - ur1], axis=1)
        dlt = np.stack([up0 - lp0, up0 - lp1, up1 - lp0, up1 - lp1, up0, up1], axis=1)
        flat = A == 0
        gam = np.hstack([gam, np.where(flat, B, 0.0)])
        dlt = np.hstack([dlt, np.where(flat, E, 0.0)])
        return _range(gam, dlt, line.xv)

    @staticmethod
    def _admissible_rows(line: Line, rows: list[int], up: list[FloatArray],
                         low: list[FloatArray], A: FloatArray, B: FloatArray, E: FloatArray
                         ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """_admissible for some segments from every (lower, upper) pair of their rows."""
        (ua, ub, ue), (la, lb, le) = ((v[rows] for v in side) for side in (up, low))
        a, b, e, ds = A[rows], B[rows], E[rows], line.ds[rows, None]
        gam = (lb[:, :, None] * ua[:, None, :] - ub[:, None, :] * la[:, :, None])
        dlt = (le[:, :, None] * ua[:, None, :] - ue[:, None, :] * la[:, :, None])
        flat = a == 0
        gam = np.hstack([gam.reshape(len(rows), -1), np.where(flat, b, 0.0),
                         2 * ds * ub - ua])
        dlt = np.hstack([dlt.reshape(len(rows), -1), np.where(flat, e, 0.0), 2 * ds * ue])
        return _range(gam, dlt, line.xv)


def _range(gam: FloatArray, dlt: FloatArray, xv: float
           ) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Per row of gamma x <= delta (rows, k): the largest x (at most xv), the smallest x (at
    least 0) and whether some inequality holds for no x."""
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = dlt / gam
    high = np.minimum(np.min(np.where(gam > 0, ratio, np.inf), axis=1), xv)
    low = np.max(np.where(gam < 0, ratio, 0.0), axis=1)
    return high, low, ((gam == 0) & (dlt < 0)).any(axis=1)


def _friction_lines(line: Line, floor: FloatArray, ceiling: FloatArray
                    ) -> tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
    """Lines in x that bound each segment's friction force where floor <= x <= ceiling
    ((count,) each):
    ((up0, low0), (up1, low1)), each (count, 3): friction <= up0 + up1 x and
    friction >= low0 + low1 x.

    The friction is sign(delta) phi(s_dot), phi = coulomb tanh(|delta| s_dot / band) +
    viscous |delta| s_dot, increasing and concave in x = s_dot^2. Above: coulomb +
    viscous |delta| (t / 2 + x / (2 t)), the tangent of the viscous term at any t > 0 (here
    line.tangent, the planned speed). Below, for x in [floor, ceiling]: coulomb
    tanh(|delta| sqrt(floor) / band) plus the chord of the viscous term."""
    limits = line.limits
    d = np.abs(line.delta)
    t, floor, ceiling = line.tangent[:, None], floor[:, None], ceiling[:, None]
    root = np.sqrt(floor)
    chord = 1 / (np.sqrt(ceiling) + root)                 # slope of the square root's chord
    coulomb = np.where(line.moving, limits.coulomb, 0.0)
    hi0 = coulomb + limits.viscous * d * t / 2
    hi1 = np.broadcast_to(limits.viscous * d, hi0.shape) / (2 * t)
    lo0 = coulomb * np.tanh(d * root / limits.band) + limits.viscous * d * (root
                                                                           - floor * chord)
    lo1 = limits.viscous * d * chord
    positive = line.delta > 0
    up0, up1 = np.where(positive, hi0, -lo0), np.where(positive, hi1, -lo1)
    low0, low1 = np.where(positive, lo0, -hi0), np.where(positive, lo1, -hi1)
    return (up0, low0), (up1, low1)


def _torque_rows(line: Line, floor: FloatArray, ceiling: FloatArray
                 ) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """The motor-torque rows (A, B, E) of every segment, (count, 6) each, for friction
    lines that hold for x in [floor, ceiling]; none without transmissions.

    Per axis the motor torque is T = J k q_ddot + (e_mid F + e_half |F| tanh(q_dot /
    band)) / k. Along the line q_dot = delta s_dot keeps the sign sigma of delta, so with
    G = sigma F and tau = tanh(|q_dot| / band) in [0, 1): sigma T = r u + (e_mid G +
    e_half |G| tau) / k, r = J k |delta|. That is at most r u + max(G / eta, G eta_b) / k
    (tau = 1): two rows, exact at speed, bound sigma T from above. From below it is at
    least r u + G (e_mid - e_half tau_min) / k for tau >= tau_min, the blend at the
    segment's slowest speed sqrt(floor): one row, exact at rest (and for G >= 0). An axis
    that does not move (delta = 0) has T = e_mid F / k exactly. Each row is the force
    row of its side (the friction lines and the chord margin of the force, scaled by the
    loss factor) with the limit k peak / e and the rotor's term k r u / e in u."""
    limits = line.limits
    if limits.drives is None:
        return []
    ds, a, b, c = line.ds[:, None], line.a, line.b, line.c
    m0, m1 = line.margin
    (up0, low0), (up1, low1) = _friction_lines(line, floor, ceiling)
    sigma = np.where(line.moving, np.sign(line.delta), 1.0)
    tau = np.tanh(np.abs(line.delta) * np.sqrt(floor)[:, None] / limits.band)
    middle, half = limits.middle, limits.half
    rows: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    for sign, factor in ((sigma, np.where(line.moving, middle + half, middle)),
                         (sigma, np.where(line.moving, middle - half, middle)),
                         (-sigma, np.where(line.moving, middle - half * tau, middle))):
        factor = np.broadcast_to(factor, (line.count, 3))
        f0, f1 = np.where(sign > 0, up0, low0), np.where(sign > 0, up1, low1)
        scale = limits.k / factor                                    # (count, 3)
        rotor = scale * sign * limits.inertia * line.delta
        h = scale * limits.peak * (1 - REL_MARGIN)
        slope0 = sign * (b[:-1] + f1) + m1[:-1]
        slope1 = sign * (b[1:] + f1) + m1[1:]
        rows.append((np.hstack([sign * a[:-1] + rotor, sign * a[1:] + 2 * ds * slope1 + rotor]),
                     np.hstack([slope0, slope1]),
                     np.hstack([h - m0[:-1] - sign * (c[:-1] + f0),
                                h - m0[1:] - sign * (c[1:] + f0)])))
    return rows


def _rows(A: FloatArray, B: FloatArray, E: FloatArray, mask: BoolArray, sign: float
          ) -> list[FloatArray]:
    """The rows of A u + B x <= E where `mask`, gathered to the left of each segment's row
    and padded with sign u <= inf (rows that bound nothing): three (count, width) arrays."""
    width = max(int(mask.sum(axis=1).max()), 1)
    order = np.argsort(~mask, axis=1, kind='stable')[:, :width]
    kept = np.take_along_axis(mask, order, axis=1)
    return [np.where(kept, np.take_along_axis(A, order, axis=1), sign),
            np.where(kept, np.take_along_axis(B, order, axis=1), 0.0),
            np.where(kept, np.take_along_axis(E, order, axis=1), np.inf)]


def _envelope(slopes: FloatArray, offsets: FloatArray, high: FloatArray
              ) -> tuple[FloatArray, list[int]]:
    """The lines y = offset + slope t (a row per segment) whose minimum over t in
    [0, high[row]] matters.

    Mostly two lines make the minimum: the lowest at t = 0 and the lowest at t = high (one
    line if it is the same). Their minimum is concave, so every other line is above it on
    the whole range if it is above it at the ends and at their crossing. Returns the two
    lines of every row, (rows, 4) as (slope0, offset0, slope1, offset1), and the rows where
    two are not enough (a list)."""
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
    return np.stack([s0, o0, s1, o1], axis=1), np.flatnonzero(bad).tolist()


def _lines(slopes: FloatArray, offsets: FloatArray, rows: list[int]
           ) -> dict[int, tuple[list[float], list[float]]]:
    """{row: (slopes, offsets)} of the given rows, as lists (for the passes)."""
    if not rows:
        return {}
    return dict(zip(rows, zip(slopes[rows].tolist(), offsets[rows].tolist())))


def _round(q: FloatArray) -> list[float]:
    """q as a short list for messages."""
    return [round(float(v), 6) for v in q]


__all__ = ['Line', 'LineLimits', 'OutOfRange', 'Timing']
