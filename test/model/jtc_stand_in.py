"""A stand-in for the joint trajectory controller's interpolation (ros2_controllers, "splines").

Written from JTC's documented behaviour, not from isoglide_ros.planning.jtc (numpy only):

- userdoc.rst: a segment is linear where its points give positions only, cubic with
  positions and velocities, quintic with positions, velocities and accelerations; the effort
  field of the points is interpolated linearly (feed-forward, ros2_controllers #1200).
- trajectory.cpp (sample): at a time t with t_i <= t < t_i+1 the segment from point i to
  i + 1 is sampled; before the first point, a segment from the state at reception (time 0
  here) to point 0; from the last point on, the last point is held, its missing velocities
  and accelerations taken as 0.

Each segment's polynomial is found by solving its boundary conditions (np.linalg.solve), in
local time: q, q' (, q'') at both ends.
"""

import numpy as np


def _segment(duration, a, b, order):
    """Coefficients (order + 1, 3) of the polynomial meeting the end conditions a, b
    (lists of (3,) arrays: q, qd, qdd as far as used) over [0, duration]."""
    derivatives = (order + 1) // 2            # 1: linear, 2: cubic, 3: quintic
    rows, rhs = [], []
    for tau, state in ((0.0, a), (duration, b)):
        for d in range(derivatives):
            row = np.zeros(order + 1)
            for k in range(d, order + 1):
                row[k] = np.prod(np.arange(k - d + 1, k + 1)) * tau ** (k - d)
            rows.append(row)
            rhs.append(state[d])
    return np.linalg.solve(np.array(rows), np.array(rhs))


def _polyval(coef, tau, d):
    out = np.zeros(3)
    for k in range(d, len(coef)):
        out = out + np.prod(np.arange(k - d + 1, k + 1)) * coef[k] * tau ** (k - d)
    return out


class JtcStandIn:
    """JTC's sampling of one trajectory (times [s] after its start, arrays (N, 3))."""

    def __init__(self, times, positions, velocities=None, accelerations=None, efforts=None,
                 start=None):
        self.times = np.asarray(times, dtype=float)
        n = len(self.times)
        self.order = 1 if velocities is None else 3 if accelerations is None else 5
        zero = np.zeros((n, 3))
        vel = zero if velocities is None else np.asarray(velocities, dtype=float)
        acc = zero if accelerations is None else np.asarray(accelerations, dtype=float)
        self.states = [(np.asarray(positions[i], dtype=float), vel[i], acc[i])
                       for i in range(n)]
        self.efforts = None if efforts is None else np.asarray(efforts, dtype=float)
        self.segments = [_segment(self.times[i + 1] - self.times[i], self.states[i],
                                  self.states[i + 1], self.order) for i in range(n - 1)]
        self.join = None
        if start is not None and self.times[0] > 0:
            self.join = _segment(self.times[0], start, self.states[0], self.order)

    def sample(self, t):
        """(q, qd, qdd, effort or None) at time t [s]."""
        times = self.times
        if t >= times[-1]:
            q, qd, qdd = self.states[-1]
            return q, qd, qdd, None if self.efforts is None else self.efforts[-1]
        if t < times[0]:
            if self.join is None:
                q, qd, qdd = self.states[0]
                return q, qd, qdd, None
            return tuple(_polyval(self.join, t, d) for d in range(3)) + (None,)
        i = int(np.searchsorted(times, t, side='right')) - 1
        tau = t - times[i]
        state = tuple(_polyval(self.segments[i], tau, d) for d in range(3))
        effort = None
        if self.efforts is not None:
            s = tau / (times[i + 1] - times[i])
            effort = (1 - s) * self.efforts[i] + s * self.efforts[i + 1]
        return state + (effort,)

    def sample_many(self, ts):
        """Arrays (M, 3) of q, qd, qdd and effort (or None) at times ts."""
        out = [self.sample(float(t)) for t in ts]
        arrays = [np.array([o[k] for o in out]) for k in range(3)]
        effort = None if self.efforts is None else np.array([o[3] for o in out])
        return arrays + [effort]
