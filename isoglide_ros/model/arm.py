"""One arm of the Isoglide T3 in closed form: the kernel shared by kinematics and dynamics.

Arm j works in the plane (u_j, w_j) normal to its slider axis e_j:
a: e=X0, (u, w)=(Y0, Z0); b: e=Y0, (Z0, X0); c: e=Z0, (X0, Y0).
The in-plane vector rho = D_j - B_j fixes the 2R chain of links 2 and 3; the platform only
translates, so rho = (q_u, q_w) + constant and its derivatives are the active ones.

`arm_solve` is plain arithmetic: it runs unchanged on Python floats (one state, the fast
path) and on numpy arrays (batches). It needs no trigonometric call: the cosines and sines
of phi1 and phi1 + phi2 follow from rho and cos phi2 algebraically.
"""

import math
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, NamedTuple, NoReturn

from isoglide_ros.constants import AXES
from isoglide_ros.errors import OutOfReachError, SingularityError
from isoglide_ros.model.types import Coordinates, FloatArray, FloatOrArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

ARM_NAMES = AXES            # arm j drives axis j: the arms are named after their axes
# (e, u, w) coordinate indices of each arm's slider axis and in-plane basis.
ARM_AXES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


class ArmConstants(NamedTuple):
    """Constants of one arm's closed-form model, derived once from the parameters."""

    name: str
    e: int
    u: int
    w: int
    elbow: int
    l2: float
    l3: float
    rho_offset_u: float   # rho_u = q_u + rho_offset_u
    rho_offset_w: float
    l2sq_plus_l3sq: float
    inv_2l2l3: float
    a0: float             # A0j = m1 + m2 + m3 (eq. 10)
    a1_const: float       # A1j without its cos(phi2) term
    a2: float             # A2j
    h: float              # m3 l2 c3: coefficient of cos/sin phi2 (eq. 10, 13)
    gm1: float            # m2 c2 + m3 l2: gravity moment of links 2 and 3 about B_j
    gm2: float            # m3 c3: gravity moment of link 3 about C_j
    g_e: float            # gravity components along e, u, w
    g_u: float
    g_w: float


class ArmSolution(NamedTuple):
    """The fields of what `arm_solve` returns for one arm (floats or arrays)."""

    cos1: FloatOrArray
    sin1: FloatOrArray
    cos12: FloatOrArray   # of phi1 + phi2
    sin12: FloatOrArray
    cos2: FloatOrArray
    sin2: FloatOrArray
    rate1: FloatOrArray   # phi1_dot, phi2_dot [rad/s]
    rate2: FloatOrArray
    acc1: FloatOrArray    # phi1_ddot, phi2_ddot [rad/s^2]
    acc2: FloatOrArray
    force_e: FloatOrArray  # the arm's share of the active forces along e, u, w [N]
    force_u: FloatOrArray
    force_w: FloatOrArray


# check(c, cos2): raises for a pose out of reach or inside the singularity margin, else
# returns sin(phi2)^2 (see arm_solve)
PoseCheck = Callable[[ArmConstants, FloatOrArray], FloatOrArray]
# what arm_solve returns: the fields of ArmSolution, in its order
ArmResult = tuple[FloatOrArray, ...]


def arm_constants(params: 'RobotParams') -> tuple[ArmConstants, ...]:
    """The three arms' ArmConstants (cached on the frozen params as params.arm_constants)."""
    consts = []
    l4 = params.platform.offsets
    g = params.gravity
    for name, (e, u, w), arm in zip(ARM_NAMES, ARM_AXES, params.arms):
        l2, l3 = arm.link2.length, arm.link3.length
        m2, m3 = arm.link2.mass, arm.link3.mass
        c2, c3 = arm.link2.com, arm.link3.com
        consts.append(ArmConstants(
            name=name, e=e, u=u, w=w, elbow=arm.elbow, l2=l2, l3=l3,
            rho_offset_u=-l4[u] + arm.joint_offset[0] - arm.rail_offset[0],
            rho_offset_w=-l4[w] + arm.joint_offset[1] - arm.rail_offset[1],
            l2sq_plus_l3sq=l2 * l2 + l3 * l3, inv_2l2l3=1.0 / (2.0 * l2 * l3),
            a0=arm.slider_mass + m2 + m3,
            a1_const=(arm.link2.inertia + arm.link3.inertia + m2 * c2 * c2
                      + m3 * (l2 * l2 + c3 * c3)),
            a2=arm.link3.inertia + m3 * c3 * c3,
            h=m3 * l2 * c3, gm1=m2 * c2 + m3 * l2, gm2=m3 * c3,
            g_e=g[e], g_u=g[u], g_w=g[w]))
    return tuple(consts)


def arm_solve(c: ArmConstants, q: Coordinates, qd: Coordinates, qdd: Coordinates,
              gravity: bool, check: PoseCheck) -> ArmResult:
    """Pose, passive rates and accelerations, and projected forces of arm c, as a tuple
    ordered as ArmSolution.

    Args:
        c: ArmConstants.
        q, qd, qdd: active positions, velocities, accelerations, indexable by coordinate
            (lists of floats, or (3, N) arrays).
        gravity: include the gravity terms.
        check: check(c, cos2) raises for a pose out of reach or inside the singularity
            margin, else returns sin(phi2)^2.
    """
    (_, e, u, w, elbow, l2, l3, off_u, off_w, l2sq_l3sq, inv_2l2l3,
     a0, a1_const, a2, h, gm1, gm2, g_e, g_u, g_w) = c
    # inverse geometry of the 2R chain (MODEL.md): cos phi2, then phi1 = atan2(rho) - beta
    rho_u = q[u] + off_u
    rho_w = q[w] + off_w
    rho_sq = rho_u * rho_u + rho_w * rho_w
    cos2 = (rho_sq - l2sq_l3sq) * inv_2l2l3
    sin2 = elbow * check(c, cos2) ** 0.5
    a = l2 + l3 * cos2                 # (a, b) = l2 + l3 exp(i phi2) has length |rho|
    b = l3 * sin2
    cos1 = (rho_u * a + rho_w * b) / rho_sq
    sin1 = (rho_w * a - rho_u * b) / rho_sq
    cos12 = (rho_u - l2 * cos1) / l3   # link 3 closes the chain to D_j
    sin12 = (rho_w - l2 * sin1) / l3
    # J_2R x = b is solved by x1 = (cos12 b_u + sin12 b_w) k, x2 = -(rho . b) k / l3 (eq. 19)
    k = 1.0 / (l2 * sin2)
    k3 = k / l3
    vu, vw = qd[u], qd[w]
    rate1 = (cos12 * vu + sin12 * vw) * k
    rate2 = -(rho_u * vu + rho_w * vw) * k3
    # J_2R phi_ddot = rho_ddot - Jdot_2R phi_dot
    sq1 = rate1 * rate1
    sq12 = (rate1 + rate2) * (rate1 + rate2)
    bu = qdd[u] + l2 * cos1 * sq1 + l3 * cos12 * sq12
    bw = qdd[w] + l2 * sin1 * sq1 + l3 * sin12 * sq12
    acc1 = (cos12 * bu + sin12 * bw) * k
    acc2 = -(rho_u * bu + rho_w * bw) * k3
    # Lagrange equations of the open arm (eq. 11-13)
    hc = h * cos2
    hs = h * sin2
    a3 = a2 + hc
    tau1 = (a1_const + 2.0 * hc) * acc1 + a3 * acc2 - hs * (2.0 * rate1 + rate2) * rate2
    tau2 = a3 * acc1 + a2 * acc2 + hs * sq1
    force_e = a0 * qdd[e]
    if gravity:  # G_j = dP_j/d(q_j, phi1, phi2), P_j = -g . sum m r_G (errata 2, 3)
        link3 = gm2 * (g_u * sin12 - g_w * cos12)
        tau1 = tau1 + gm1 * (g_u * sin1 - g_w * cos1) + link3
        tau2 = tau2 + link3
        force_e = force_e - a0 * g_e
    # projection on the active joints with J_qj^T (eq. 17)
    force_u = (cos12 * tau1 - rho_u / l3 * tau2) * k
    force_w = (sin12 * tau1 - rho_w / l3 * tau2) * k
    # a plain tuple in ArmSolution's order: a NamedTuple costs a microsecond per state here
    return (cos1, sin1, cos12, sin12, cos2, sin2, rate1, rate2, acc1, acc2,
            force_e, force_u, force_w)


def arm_mass(c: ArmConstants, arm: Sequence[FloatOrArray], q: Coordinates
             ) -> tuple[float, FloatOrArray, FloatOrArray, FloatOrArray]:
    """Arm c's share of the mass matrix M(q), from its arm_solve result `arm`.

    Returns (m_ee, m_uu, m_ww, m_uw): A0j along the slider, and P^T A P in the arm plane,
    where A = [[A1j, A3j], [A3j, A2j]] (eq. 10-12) and P (rows 2-3 of J_qj, eq. 19) maps the
    in-plane active velocities to (phi1_dot, phi2_dot).
    """
    cos12, sin12, cos2, sin2 = arm[2], arm[3], arm[4], arm[5]
    k = 1.0 / (c.l2 * sin2)
    k3 = k / c.l3
    p11, p12 = cos12 * k, sin12 * k
    p21, p22 = -(q[c.u] + c.rho_offset_u) * k3, -(q[c.w] + c.rho_offset_w) * k3
    hc = c.h * cos2
    a11, a12, a22 = c.a1_const + 2.0 * hc, c.a2 + hc, c.a2
    t11, t12 = a11 * p11 + a12 * p21, a11 * p12 + a12 * p22
    t21, t22 = a12 * p11 + a22 * p21, a12 * p12 + a22 * p22
    return c.a0, p11 * t11 + p21 * t21, p12 * t12 + p22 * t22, p11 * t12 + p21 * t22


def single_check(params: 'RobotParams', q: Sequence[float]) -> PoseCheck:
    """A `check` for arm_solve on one state q (floats): refuse it, or return sin(phi2)^2."""
    margin_sq = params.singularity_margin ** 2

    def check(c: ArmConstants, cos2: FloatOrArray) -> FloatOrArray:
        sin2sq = 1.0 - cos2 * cos2
        if not sin2sq >= margin_sq:
            refuse(params, c, q, cos2)
        return sin2sq
    return check


def refuse(params: 'RobotParams', c: ArmConstants, q: Iterable[float] | FloatArray,
           cos2: FloatOrArray, index: int | None = None) -> NoReturn:
    """Raise the error for arm c out of reach or inside the singularity margin at q."""
    where = f'q={tuple(round(float(v), 6) for v in q)}'
    if index is not None:
        where = f'state {index}, {where}'
    cos2 = float(cos2)
    if not abs(cos2) <= 1.0:
        raise OutOfReachError(
            f'arm {c.name}: out of reach at {where}: |cos phi2| = {abs(cos2):.4g} > 1 '
            f'(links 2 and 3 cannot span the distance to the platform joint)')
    raise SingularityError(
        f'arm {c.name}: too close to a singularity at {where}: |sin phi2| = '
        f'{math.sqrt(1.0 - cos2 * cos2):.4g} < singularity_margin '
        f'{params.singularity_margin} (arm {"stretched" if cos2 > 0 else "folded"})')


__all__ = ['ARM_AXES', 'ARM_NAMES', 'ArmConstants', 'ArmResult', 'ArmSolution', 'PoseCheck',
           'arm_constants', 'arm_mass', 'arm_solve', 'refuse', 'single_check']
