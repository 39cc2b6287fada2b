"""Independent reference model of the Isoglide T3 for the model tests (numpy only).

Built from the body placements alone (docs/MODEL.md, "Independent checks worth having"):
for a joint position q the inverse geometry gives the position of every body's centre of
mass and, for links 2 and 3, its angle about the arm axis e_j.  Everything else is obtained
by differentiating those placements exactly, with truncated Taylor series in one variable
(class `Jet`), along the path q(t) = q + qd t + qdd t^2 / 2:

* velocities and accelerations of the bodies are the Taylor coefficients of their
  placements (v = p_1, a = 2 p_2);
* the body Jacobians J_b = dp_b/dq are the first coefficients along q(t) = q + e_k t;
* forces come from the whole-chain virtual power,
  F = sum_b J_b^T m_b (a_b - g) + Jtheta_b^T I_b alpha_b,
  and the time derivative of the energy from the energy written as a series in t.

There are no per-arm Lagrange terms, no closed-form Jacobian (eq. 19) and no code shared
with ``isoglide_ros``; this module does not import it.  The link-3 angle comes from the
positions of C_j and D_j, and C_j from a circle intersection, not from the atan2 formula
of MODEL.md, so a shared slip in that formula would also show.

Conventions (MODEL.md): arm j has axis e_j and in-plane basis (u_j, w_j),
a: (X; Y, Z), b: (Y; Z, X), c: (Z; X, Y).  E = q - l4.  B_j = q_j e_j + rail_u u_j + rail_w w_j,
D_j at in-plane (E.u_j + joint_u, E.w_j + joint_w); phi1 from u_j to link 2, phi2 from
link 2 to link 3, right-handed about e_j; sign(sin phi2) = elbow.  Link CoMs at
B + c2 (C - B)/l2 and C + c3 (D - C)/l3.  The slider translates with q_j e_j, the
platform with E; only links 2 and 3 rotate (inertia about the joint axis through the CoM).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np

ARM_NAMES = ('a', 'b', 'c')
# Indices (e, u, w) of the arm axis and of the in-plane basis in the base frame.
AXES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


# ----------------------------------------------------------------------------------------
# Truncated Taylor arithmetic
# ----------------------------------------------------------------------------------------
class Jet:
    """A truncated Taylor series f(t) = sum_k c[k] t^k, k = 0..K, batched over trailing axes.

    c[k] = f^(k)(0) / k!.  Arithmetic is exact to degree K (up to rounding).
    """

    __array_priority__ = 1000  # so that ndarray (op) Jet defers to Jet

    def __init__(self, c):
        self.c = np.asarray(c, dtype=float)

    # -- helpers -------------------------------------------------------------------------
    @property
    def degree(self):
        return self.c.shape[0] - 1

    def _lift(self, x):
        if isinstance(x, Jet):
            return x
        x = np.asarray(x, dtype=float)
        c = np.zeros((self.c.shape[0],) + np.broadcast_shapes(self.c.shape[1:], x.shape))
        c[0] = x
        return Jet(c)

    @staticmethod
    def constant(x, degree, shape=()):
        c = np.zeros((degree + 1,) + tuple(shape))
        c[0] = x
        return Jet(c)

    def value(self):
        return self.c[0]

    def deriv(self):
        """The series of df/dt, of degree K - 1."""
        k = np.arange(1, self.c.shape[0]).reshape((-1,) + (1,) * (self.c.ndim - 1))
        return Jet(self.c[1:] * k)

    def truncate(self, degree):
        return Jet(self.c[:degree + 1])

    @staticmethod
    def integrate(d, c0):
        """The series f with f(0) = c0 and df/dt = d (degree of d plus one)."""
        k = np.arange(1, d.c.shape[0] + 1).reshape((-1,) + (1,) * (d.c.ndim - 1))
        c0 = np.broadcast_to(np.asarray(c0, float), d.c.shape[1:])
        return Jet(np.concatenate([c0[None], d.c / k], axis=0))

    # -- arithmetic ----------------------------------------------------------------------
    def __add__(self, o):
        o = self._lift(o)
        return Jet(self.c + o.c)

    __radd__ = __add__

    def __neg__(self):
        return Jet(-self.c)

    def __sub__(self, o):
        o = self._lift(o)
        return Jet(self.c - o.c)

    def __rsub__(self, o):
        return self._lift(o) - self

    def __mul__(self, o):
        if not isinstance(o, Jet):
            return Jet(self.c * np.asarray(o, float))
        a, b = np.broadcast_arrays(self.c, o.c)
        out = np.zeros_like(a)
        for k in range(a.shape[0]):
            for i in range(k + 1):
                out[k] = out[k] + a[i] * b[k - i]
        return Jet(out)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if not isinstance(o, Jet):
            return Jet(self.c / np.asarray(o, float))
        a, b = np.broadcast_arrays(self.c, o.c)
        q = np.zeros_like(a)
        for k in range(a.shape[0]):
            s = a[k].copy()
            for i in range(k):
                s = s - q[i] * b[k - i]
            q[k] = s / b[0]
        return Jet(q)

    def __rtruediv__(self, o):
        return self._lift(o) / self


def sqrt(x):
    a = x.c
    s = np.zeros_like(a)
    s[0] = np.sqrt(a[0])
    for k in range(1, a.shape[0]):
        acc = a[k].copy()
        for i in range(1, k):
            acc = acc - s[i] * s[k - i]
        s[k] = acc / (2.0 * s[0])
    return Jet(s)


def sincos(x):
    a = x.c
    s = np.zeros_like(a)
    c = np.zeros_like(a)
    s[0] = np.sin(a[0])
    c[0] = np.cos(a[0])
    for k in range(1, a.shape[0]):
        ss = np.zeros_like(a[0])
        cc = np.zeros_like(a[0])
        for i in range(1, k + 1):
            ss = ss + i * a[i] * c[k - i]
            cc = cc - i * a[i] * s[k - i]
        s[k] = ss / k
        c[k] = cc / k
    return Jet(s), Jet(c)


def atan2(y, x):
    """Series of atan2(y, x): integrate d/dt = (x y' - y x') / (x^2 + y^2)."""
    K = max(y.degree, x.degree)
    theta0 = np.arctan2(y.c[0], x.c[0])
    if K == 0:
        return Jet(theta0[None])
    xs, ys = x.truncate(K - 1), y.truncate(K - 1)
    d = (xs * y.deriv() - ys * x.deriv()) / (xs * xs + ys * ys)
    return Jet.integrate(d, theta0)


def acos(x):
    """Series of acos(x): integrate d/dt = -x' / sqrt(1 - x^2)."""
    theta0 = np.arccos(x.c[0])
    if x.degree == 0:
        return Jet(theta0[None])
    xs = x.truncate(x.degree - 1)
    d = -x.deriv() / sqrt(1.0 - xs * xs)
    return Jet.integrate(d, theta0)


# ----------------------------------------------------------------------------------------
# Robot description (plain numbers; built from library params by duck typing only)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RefArm:
    m1: float
    l2: float
    m2: float
    c2: float
    i2: float
    l3: float
    m3: float
    c3: float
    i3: float
    rail: tuple = (0.0, 0.0)
    joint: tuple = (0.0, 0.0)
    elbow: int = 1


@dataclass(frozen=True)
class RefRobot:
    gravity: tuple
    m4: float
    l4: tuple
    arms: tuple
    margin: float = 0.1


def default_robot():
    """The default robot of MODEL.md, typed in from the document (Table 1)."""
    def arm(elbow):
        return RefArm(0.98, 0.63, 6.17, 0.315, 0.204, 0.63, 6.17, 0.315, 0.204,
                      (0.0, 0.0), (0.0, 0.0), elbow)
    return RefRobot((0.0, 0.0, -9.81), 5.66, (0.2, 0.2, 0.2), (arm(-1), arm(1), arm(1)), 0.1)


def from_params(p):
    """RefRobot from an ``isoglide_ros.model.params.RobotParams`` (public attributes only)."""
    arms = []
    for a in (p.arm_a, p.arm_b, p.arm_c):
        arms.append(RefArm(
            float(a.slider_mass),
            float(a.link2.length), float(a.link2.mass), float(a.link2.com),
            float(a.link2.inertia),
            float(a.link3.length), float(a.link3.mass), float(a.link3.com),
            float(a.link3.inertia),
            tuple(float(v) for v in a.rail_offset), tuple(float(v) for v in a.joint_offset),
            int(a.elbow)))
    return RefRobot(tuple(float(v) for v in p.gravity), float(p.platform.mass),
                    tuple(float(v) for v in p.platform.offsets), tuple(arms),
                    float(p.singularity_margin))


# ----------------------------------------------------------------------------------------
# Placements of the bodies
# ----------------------------------------------------------------------------------------
@dataclass
class Body:
    name: str
    mass: float
    pos: list          # three Jets, base-frame coordinates of the centre of mass
    inertia: float = 0.0
    angle: Jet = None  # angle about the arm axis (links 2, 3) or None (pure translation)
    axis: int = None


@dataclass
class ArmGeometry:
    B: tuple     # in-plane (u, w) Jets
    C: tuple
    D: tuple
    sin_phi2: Jet
    reach: np.ndarray   # h^2 / l2^2: sin^2 of the angle at B between rho and link 2;
                        # < 0 means out of reach


def arm_geometry(robot, j, q):
    """In-plane points B, C, D of arm j for joint-position Jets q (circle intersection)."""
    arm = robot.arms[j]
    _, iu, iw = AXES[j]
    Bu = Jet.constant(arm.rail[0], q[0].degree, q[0].c.shape[1:])
    Bw = Jet.constant(arm.rail[1], q[0].degree, q[0].c.shape[1:])
    Du = q[iu] - robot.l4[iu] + arm.joint[0]
    Dw = q[iw] - robot.l4[iw] + arm.joint[1]
    ru, rw = Du - Bu, Dw - Bw
    rho2 = ru * ru + rw * rw
    rho = sqrt(rho2)
    # foot of C on the line B-D, at distance a from B; C off that line by h
    a = (rho2 + (arm.l2 ** 2 - arm.l3 ** 2)) / (2.0 * rho)
    h2 = arm.l2 ** 2 - a * a
    reach = h2.c[0] / arm.l2 ** 2
    with np.errstate(invalid='ignore'):
        h = sqrt(h2)
    # cross(C - B, D - C) = -s h rho with C = B + (a rho_hat + s h n_hat), n_hat = rho_hat
    # turned by +90 deg about e_j; sin(phi2) must have the elbow's sign, so s = -elbow.
    s = -float(arm.elbow)
    Cu = Bu + (a * ru - s * h * rw) / rho
    Cw = Bw + (a * rw + s * h * ru) / rho
    l2u, l2w = Cu - Bu, Cw - Bw
    l3u, l3w = Du - Cu, Dw - Cw
    sin_phi2 = (l2u * l3w - l2w * l3u) / (arm.l2 * arm.l3)
    return ArmGeometry((Bu, Bw), (Cu, Cw), (Du, Dw), sin_phi2, reach)


def _in_plane_to_base(j, along, pu, pw):
    ie, iu, iw = AXES[j]
    out = [None, None, None]
    out[ie], out[iu], out[iw] = along, pu, pw
    return out


def bodies(robot, q):
    """All bodies for joint-position Jets q = [q_a, q_b, q_c]."""
    out = []
    for j, name in enumerate(ARM_NAMES):
        arm = robot.arms[j]
        g = arm_geometry(robot, j, q)
        (Bu, Bw), (Cu, Cw), (Du, Dw) = g.B, g.C, g.D
        along = q[j]   # every body of arm j moves with its slider along e_j
        out.append(Body(f'slider {name}', arm.m1, _in_plane_to_base(j, along, Bu, Bw)))
        p2u = Bu + (Cu - Bu) * (arm.c2 / arm.l2)
        p2w = Bw + (Cw - Bw) * (arm.c2 / arm.l2)
        th2 = atan2(Cw - Bw, Cu - Bu)
        out.append(Body(f'link2 {name}', arm.m2, _in_plane_to_base(j, along, p2u, p2w),
                        arm.i2, th2, j))
        p3u = Cu + (Du - Cu) * (arm.c3 / arm.l3)
        p3w = Cw + (Dw - Cw) * (arm.c3 / arm.l3)
        th3 = atan2(Dw - Cw, Du - Cu)
        out.append(Body(f'link3 {name}', arm.m3, _in_plane_to_base(j, along, p3u, p3w),
                        arm.i3, th3, j))
    out.append(Body('platform', robot.m4, [q[i] - robot.l4[i] for i in range(3)]))
    return out


# ----------------------------------------------------------------------------------------
# Paths and derived quantities
# ----------------------------------------------------------------------------------------
def _as_batch(x):
    x = np.asarray(x, dtype=float)
    return np.atleast_2d(x), x.ndim == 1


def path(q, qd=None, qdd=None, degree=2):
    """Jets of q(t) = q + qd t + qdd t^2/2; q, qd, qdd of shape (N, 3)."""
    c = np.zeros((degree + 1,) + q.shape)
    c[0] = q
    if qd is not None and degree >= 1:
        c[1] = qd
    if qdd is not None and degree >= 2:
        c[2] = 0.5 * qdd
    return [Jet(c[:, :, i]) for i in range(3)]


def body_motion(robot, q, qd, qdd):
    """Per body: (mass, p, v, a, inertia, theta, omega, alpha) arrays over the batch."""
    res = []
    for b in bodies(robot, path(q, qd, qdd, 2)):
        p = np.stack([x.c[0] for x in b.pos], -1)
        v = np.stack([x.c[1] for x in b.pos], -1)
        a = np.stack([2.0 * x.c[2] for x in b.pos], -1)
        if b.angle is None:
            th = om = al = np.zeros(q.shape[0])
        else:
            th, om, al = b.angle.c[0], b.angle.c[1], 2.0 * b.angle.c[2]
        res.append((b, p, v, a, th, om, al))
    return res


def body_jacobians(robot, q):
    """Per body: (J (N, 3, 3) = dp/dq, Jtheta (N, 3) = dtheta/dq)."""
    n = q.shape[0]
    cols = []
    for k in range(3):
        dq = np.zeros_like(q)
        dq[:, k] = 1.0
        cols.append(bodies(robot, path(q, dq, None, 1)))
    res = []
    for ib, b in enumerate(cols[0]):
        J = np.stack([np.stack([cols[k][ib].pos[i].c[1] for i in range(3)], -1)
                      for k in range(3)], -1)
        if b.angle is None:
            Jt = np.zeros((n, 3))
        else:
            Jt = np.stack([cols[k][ib].angle.c[1] for k in range(3)], -1)
        res.append((b, J, Jt))
    return res


def inverse_dynamics(robot, q, qd, qdd):
    """Active forces [N] by whole-chain virtual power; inputs (3,) or (N, 3)."""
    q, single = _as_batch(q)
    qd = np.broadcast_to(np.asarray(qd, float), q.shape)
    qdd = np.broadcast_to(np.asarray(qdd, float), q.shape)
    g = np.asarray(robot.gravity, float)
    F = np.zeros_like(q)
    motion = body_motion(robot, q, qd, qdd)
    jac = body_jacobians(robot, q)
    for (b, p, v, a, th, om, al), (_, J, Jt) in zip(motion, jac):
        F += b.mass * np.einsum('nik,ni->nk', J, a - g)
        F += b.inertia * Jt * al[:, None]
    return F[0] if single else F


def mass_matrix(robot, q):
    """M = sum_b m J^T J + I Jtheta Jtheta^T, (N, 3, 3) or (3, 3)."""
    q, single = _as_batch(q)
    M = np.zeros((q.shape[0], 3, 3))
    for b, J, Jt in body_jacobians(robot, q):
        M += b.mass * np.einsum('nik,nil->nkl', J, J) + b.inertia * Jt[:, :, None] * Jt[:, None, :]
    return M[0] if single else M


def energies(robot, q, qd):
    """(kinetic, potential) energy [J] of all bodies from their velocities and heights."""
    q, single = _as_batch(q)
    qd = np.broadcast_to(np.asarray(qd, float), q.shape)
    g = np.asarray(robot.gravity, float)
    T = np.zeros(q.shape[0])
    V = np.zeros(q.shape[0])
    for b, p, v, a, th, om, al in body_motion(robot, q, qd, np.zeros_like(q)):
        T += 0.5 * b.mass * np.sum(v * v, -1) + 0.5 * b.inertia * om * om
        V += -b.mass * (p @ g)
    return (T[0], V[0]) if single else (T, V)


def energy_rate(robot, q, qd, qdd):
    """d/dt (T + V) at t = 0 along q + qd t + qdd t^2/2, from the energy as a series in t."""
    q, single = _as_batch(q)
    qd = np.broadcast_to(np.asarray(qd, float), q.shape)
    qdd = np.broadcast_to(np.asarray(qdd, float), q.shape)
    g = np.asarray(robot.gravity, float)
    E = None
    for b in bodies(robot, path(q, qd, qdd, 3)):
        vel = [x.deriv() for x in b.pos]            # degree 2 series of the velocity
        e = 0.5 * b.mass * (vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        if b.angle is not None:
            om = b.angle.deriv()
            e = e + 0.5 * b.inertia * om * om
        e = e - b.mass * (b.pos[0].truncate(2) * g[0] + b.pos[1].truncate(2) * g[1]
                          + b.pos[2].truncate(2) * g[2])
        E = e if E is None else E + e
    rate = E.c[1]
    return rate[0] if single else rate


def passive_series(robot, q, qd=None, qdd=None, degree=2):
    """Jets of (phi1, phi2) per arm: list over arms of (phi1, phi2) Jets."""
    out = []
    for j in range(3):
        g = arm_geometry(robot, j, path(q, qd, qdd, degree))
        (Bu, Bw), (Cu, Cw), (Du, Dw) = g.B, g.C, g.D
        l2u, l2w = Cu - Bu, Cw - Bw
        l3u, l3w = Du - Cu, Dw - Cw
        phi1 = atan2(l2w, l2u)
        phi2 = atan2(l2u * l3w - l2w * l3u, l2u * l3u + l2w * l3w)
        out.append((phi1, phi2))
    return out


def passive_angles(robot, q):
    q, single = _as_batch(q)
    s = passive_series(robot, q, degree=0)
    out = np.stack([np.stack([p1.c[0], p2.c[0]], -1) for p1, p2 in s], -2)
    return out[0] if single else out


def passive_rates(robot, q, qd):
    q, single = _as_batch(q)
    qd = np.broadcast_to(np.asarray(qd, float), q.shape)
    s = passive_series(robot, q, qd, degree=1)
    out = np.stack([np.stack([p1.c[1], p2.c[1]], -1) for p1, p2 in s], -2)
    return out[0] if single else out


def passive_accelerations(robot, q, qd, qdd):
    q, single = _as_batch(q)
    qd = np.broadcast_to(np.asarray(qd, float), q.shape)
    qdd = np.broadcast_to(np.asarray(qdd, float), q.shape)
    s = passive_series(robot, q, qd, qdd, degree=2)
    out = np.stack([np.stack([2 * p1.c[2], 2 * p2.c[2]], -1) for p1, p2 in s], -2)
    return out[0] if single else out


def passive_jacobians(robot, q):
    """(N, 3, 3, 3): [n, j] maps (qd_a, qd_b, qd_c) to (qd_j, phi1d_j, phi2d_j)."""
    q, single = _as_batch(q)
    out = np.zeros((q.shape[0], 3, 3, 3))
    for k in range(3):
        dq = np.zeros_like(q)
        dq[:, k] = 1.0
        rates = passive_rates(robot, q, dq)
        for j in range(3):
            out[:, j, 0, k] = dq[:, j]
            out[:, j, 1:, k] = rates[:, j, :]
    return out[0] if single else out


def arm_status(robot, q):
    """(reach (N, 3), sin_phi2 (N, 3)): reach < 0 means out of reach (|cos phi2| > 1)."""
    q, single = _as_batch(q)
    reach = np.zeros((q.shape[0], 3))
    sphi = np.zeros((q.shape[0], 3))
    jets = path(q, degree=0)
    for j in range(3):
        g = arm_geometry(robot, j, jets)
        reach[:, j] = g.reach
        with np.errstate(invalid='ignore'):
            sphi[:, j] = np.where(g.reach > 0, g.sin_phi2.c[0], np.nan)
    return (reach[0], sphi[0]) if single else (reach, sphi)


# ----------------------------------------------------------------------------------------
# What a real robot adds: drive friction, a mounting that is not level, a geometry off the file
# ----------------------------------------------------------------------------------------
def friction(qd, coulomb, viscous, band):
    """Friction force of each slider [N], (N, 3): coulomb tanh(qd / band) + viscous qd per
    axis (the package's friction law, written out); coulomb, viscous, band of shape (3,)."""
    qd = np.asarray(qd, float)
    return (np.asarray(coulomb, float) * np.tanh(qd / np.asarray(band, float))
            + np.asarray(viscous, float) * qd)


def tilted(gravity, axis, degrees):
    """The gravity vector of a base turned by `degrees` about the unit vector `axis`:
    R g with R = cos t I + sin t [axis]x + (1 - cos t) axis axis^T (Rodrigues' matrix)."""
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(degrees)
    cross = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    R = math.cos(t) * np.eye(3) + math.sin(t) * cross + (1.0 - math.cos(t)) * np.outer(n, n)
    return tuple(float(v) for v in R @ np.asarray(gravity, float))


def with_arm(robot, j, **changes):
    """`robot` with arm j's fields changed (l3=..., rail=(u, w), ...)."""
    arms = list(robot.arms)
    arms[j] = replace(arms[j], **changes)
    return replace(robot, arms=tuple(arms))


# ----------------------------------------------------------------------------------------
# The paper's test move
# ----------------------------------------------------------------------------------------
P1 = np.array([0.7, 0.8, 0.9])
P2 = np.array([0.95, 1.05, 0.65])
T_MOVE = 10.0


def test_move(t):
    """q, qd, qdd of the fifth-degree rest-to-rest move P1 -> P2 in 10 s, t array [s]."""
    t = np.asarray(t, float)
    s = (t / T_MOVE)[:, None]
    dq = P2 - P1
    q = P1 + dq * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
    qd = dq * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T_MOVE
    qdd = dq * (60 * s - 180 * s ** 2 + 120 * s ** 3) / T_MOVE ** 2
    return q, qd, qdd


test_move.__test__ = False  # not a pytest test


def wrap(angle):
    """Angle difference brought into [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


class Quintic:
    """A rest-to-rest quintic from `start` to `goal` in `duration` s, written out (the
    identification tests' held-out move)."""

    def __init__(self, start, goal, duration):
        self.start, self.goal, self.duration = np.asarray(start), np.asarray(goal), duration

    def at(self, t):
        s = (np.asarray(t, float) / self.duration)[:, None]
        d = self.goal - self.start
        return (self.start + d * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
                d * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / self.duration,
                d * (60 * s - 180 * s ** 2 + 120 * s ** 3) / self.duration ** 2)
