"""The model as a linear function of the inertial and friction parameters, and its base.

The drive forces are linear in the barycentric parameters pi of the bodies: per arm the
slider mass m1 and, per link, its mass m, first moment s = m c (c: centre of mass from the
proximal joint) and inertia about that joint J = I + m c^2; the platform mass m4; per slider
the Coulomb and viscous friction coefficients (the velocity band stays fixed):

    F = Y(q, qd, qdd) pi.

The arm constants of `arm.arm_constants` are linear in pi (a0 = m1 + m2 + m3,
a1 = J2 + J3 + l2^2 m3, a2 = J3, h = l2 s3, gm1 = s2 + l2 m3, gm2 = s3) and the forces of
`arm.arm_solve` are linear in the constants, since the kinematics does not depend on the
masses. So each column comes from the one kernel, `arm_solve`, run with one constant set to
1 and the others to 0: no second model of the robot.

Not every parameter acts on the forces: the three arms' slider masses and the platform mass
only act through their sums per axis, a link's mass is seen only through a0, a1 and gm1, and
a gravity moment whose arm plane is normal to gravity never acts. The base parameters are
the combinations theta = B pi that the forces determine (F = Y_b theta, Y_b the independent
columns of Y); :func:`base_parameters` finds them numerically on the data's own states.
"""

import dataclasses
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import scipy.linalg

from isoglide_ros.model.arm import ARM_NAMES, ArmConstants, PoseCheck, arm_solve
from isoglide_ros.model.kinematics import as_state_set, batch_check
from isoglide_ros.model.types import ArrayLike, FloatArray, FloatOrArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

ARM_CONSTANTS = ('a0', 'a1_const', 'a2', 'h', 'gm1', 'gm2')
ARM_PARAMETERS = ('slider_mass', 'link2.mass', 'link2.first_moment', 'link2.joint_inertia',
                  'link3.mass', 'link3.first_moment', 'link3.joint_inertia')
FRICTION_PARAMETERS = ('friction.coulomb', 'friction.viscous')
PARAMETER_NAMES = (('platform.mass',)
                   + tuple(f'arm_{a}.{p}' for a in ARM_NAMES for p in ARM_PARAMETERS)
                   + tuple(f'arm_{a}.{p}' for a in ARM_NAMES for p in FRICTION_PARAMETERS))
UNITS = {'mass': 'kg', 'first_moment': 'kg*m', 'joint_inertia': 'kg*m^2', 'coulomb': 'N',
         'viscous': 'N*s/m'}
PLATFORM = 0
FIRST_ARM = 1                       # arm j's parameters: FIRST_ARM + 7 j + (0..6)
FIRST_FRICTION = 1 + 7 * 3          # axis j: coulomb at FIRST_FRICTION + 2 j, viscous + 1
RANK_TOLERANCE = 1e-9   # relative to unit-norm columns: only structural dependencies drop
CHUNK = 8192            # states per numpy pass, as dynamics.CHUNK


def unit(name: str) -> str:
    """The unit of parameter `name` of PARAMETER_NAMES."""
    last = name.rsplit('.', 1)[-1]
    return 'kg' if last.endswith('mass') else UNITS[last]


def barycentric(params: 'RobotParams') -> FloatArray:
    """The parameter vector pi of a robot, ordered as PARAMETER_NAMES, shape (28,).

    Per link: mass [kg], first moment m c [kg m], inertia about the proximal joint
    I + m c^2 [kg m^2]; friction coulomb [N], viscous [N s/m].
    """
    pi = [params.platform.mass]
    for arm in params.arms:
        pi.append(arm.slider_mass)
        for link in (arm.link2, arm.link3):
            pi += [link.mass, link.mass * link.com, link.inertia + link.mass * link.com ** 2]
    for arm in params.arms:
        pi += [arm.friction.coulomb, arm.friction.viscous]
    return np.array(pi)


def constants_map(l2: float) -> FloatArray:
    """The (6, 7) matrix K with (a0, a1_const, a2, h, gm1, gm2) = K pi_arm, pi_arm ordered
    as ARM_PARAMETERS, for an arm whose link 2 is l2 [m] long."""
    #             m1   m2   s2   J2   m3          s3   J3
    return np.array([[1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0],       # a0 = m1 + m2 + m3
                     [0.0, 0.0, 0.0, 1.0, l2 * l2, 0.0, 1.0],   # a1 = J2 + J3 + l2^2 m3
                     [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],       # a2 = J3
                     [0.0, 0.0, 0.0, 0.0, 0.0, l2, 0.0],        # h = l2 s3
                     [0.0, 0.0, 1.0, 0.0, l2, 0.0, 0.0],        # gm1 = s2 + l2 m3
                     [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])      # gm2 = s3


def regressor(params: 'RobotParams', q: ArrayLike, qd: ArrayLike, qdd: ArrayLike
              ) -> FloatArray:
    """Y(q, qd, qdd) with drive_forces(params, q, qd, qdd) = Y @ barycentric(params).

    Only the robot's geometry, gravity and friction velocity bands are taken from `params`.

    Args:
        params: RobotParams.
        q, qd, qdd: positions [m], velocities [m/s], accelerations [m/s^2], (N, 3) or (3,).

    Returns:
        (N, 3, 28) (or (3, 28)): rows the axes, columns the parameters of PARAMETER_NAMES.

    Raises:
        StateError, OutOfReachError, SingularityError: as dynamics.inverse_dynamics.
    """
    states = as_state_set(q, qd, qdd)
    single = states[0].ndim == 1
    positions, velocities, accelerations = (np.atleast_2d(a) for a in states)
    out = np.zeros((len(positions), 3, len(PARAMETER_NAMES)))
    for start in range(0, len(positions), CHUNK):
        rows = slice(start, start + CHUNK)
        out[rows] = columns(params, positions[rows], velocities[rows], accelerations[rows],
                            batch_check(params, positions[rows], start))
    return out[0] if single else out


def columns(params: 'RobotParams', q: FloatArray, qd: FloatArray, qdd: FloatArray,
            check: PoseCheck, gravity: bool = True, friction: bool = True) -> FloatArray:
    """The regressor of (N, 3) states that are already validated, with `check` the pose
    check of arm.arm_solve: (N, 3, 28). Without `gravity` or `friction`, those terms'
    share is left out (M(q) qdd + C(q, qd) qd alone)."""
    out = np.zeros((len(q), 3, len(PARAMETER_NAMES)))
    g = np.asarray(params.gravity) if gravity else np.zeros(3)
    for j in range(3):                                   # platform: m4 (qdd - g) (eq. 15)
        out[:, j, PLATFORM] = qdd[:, j] - g[j]
    q_rows, qd_rows, qdd_rows = (np.ascontiguousarray(a.T) for a in (q, qd, qdd))
    zero: dict[str, Any] = dict.fromkeys(ARM_CONSTANTS, 0.0)
    for j, c in enumerate(params.arm_constants):
        per_constant = np.zeros((len(q), 3, len(ARM_CONSTANTS)))
        for k, name in enumerate(ARM_CONSTANTS):
            unit_arm: ArmConstants = c._replace(**{**zero, name: 1.0})
            force_e, force_u, force_w = arm_solve(unit_arm, q_rows, qd_rows, qdd_rows, gravity,
                                                  check)[10:]
            per_constant[:, c.e, k] += force_e
            per_constant[:, c.u, k] += force_u
            per_constant[:, c.w, k] += force_w
        first = FIRST_ARM + 7 * j
        out[:, :, first:first + 7] = per_constant @ constants_map(c.l2)
    if friction:
        out += friction_columns(params, qd)
    return out


def friction_columns(params: 'RobotParams', qd: FloatArray) -> FloatArray:
    """The friction part of the regressor (N, 3, 28): tanh(qd_j / band_j) and qd_j."""
    out = np.zeros((len(qd), 3, len(PARAMETER_NAMES)))
    _, _, band = params.friction_constants
    for j in range(3):
        out[:, j, FIRST_FRICTION + 2 * j] = np.tanh(qd[:, j] / band[j])
        out[:, j, FIRST_FRICTION + 2 * j + 1] = qd[:, j]
    return out


def gravity_columns(params: 'RobotParams', q: FloatArray, check: PoseCheck | None = None
                    ) -> FloatArray:
    """The gravity part of the regressor per unit gravity along X0, Y0, Z0: (N, 3, 28, 3),
    [..., i] the columns for the gravity vector e_i. The gravity part for a gravity g is
    gravity_columns @ g: the forces are linear in g (identification.gravity fits its
    direction).

    Args:
        params: RobotParams (its geometry; its gravity is not used).
        q: validated (N, 3) positions [m]; check: their pose check (default
            kinematics.batch_check).
    """
    zero = np.zeros_like(q)
    check = batch_check(params, q) if check is None else check
    return np.stack([columns(dataclasses.replace(params, gravity=tuple(axis)), q, zero, zero,
                             check, friction=False) for axis in np.eye(3)], axis=-1)


KINETIC_STEP = 1e-5   # m, central-difference step of dT/dq (error ~ step^2, ~1e-10 relative)


def lagrange_columns(params: 'RobotParams', q: FloatArray, qd: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
    """The regressor in Lagrange form, without accelerations: (momentum, rest), each
    (N, 3, 28), with

        drive_forces = d/dt (momentum @ pi) + rest @ pi,

    momentum = M(q) qd (the generalized momentum dT/dqd) and rest = -dT/dq + gravity +
    friction, T = qd^T M(q) qd / 2 the kinetic energy of every body. dT/dq is a central
    difference of T over KINETIC_STEP in each q_i. Since a linear filter commutes with
    d/dt, filtering both sides keeps the equation exact (identification.prepare).

    Args:
        params: RobotParams (geometry, gravity and friction bands).
        q, qd: validated (N, 3) positions [m] and velocities [m/s].

    Raises:
        OutOfReachError, SingularityError: a state out of the workspace.
    """
    zero = np.zeros_like(q)
    check = batch_check(params, q)
    rest = columns(params, q, zero, zero, check, friction=False)         # gravity
    rest += friction_columns(params, qd)
    momentum = columns(params, q, zero, qd, check, gravity=False, friction=False)
    lenient = lenient_check(params)
    for i in range(3):
        step = np.zeros(3)
        step[i] = KINETIC_STEP
        energies = []
        for shifted in (q + step, q - step):
            p = columns(params, shifted, zero, qd, lenient, gravity=False, friction=False)
            energies.append(0.5 * np.einsum('nj,njp->np', qd, p))
        rest[:, i, :] -= (energies[0] - energies[1]) / (2.0 * KINETIC_STEP)
    return momentum, rest


def lenient_check(params: 'RobotParams') -> PoseCheck:
    """A pose check that refuses nothing, for states a finite-difference step away from
    checked ones."""
    floor = params.singularity_margin ** 2

    def check(c: ArmConstants, cos2: FloatOrArray) -> FloatOrArray:
        sin2sq: FloatArray = np.maximum(1.0 - cos2 * cos2, floor)
        return sin2sq
    return check


# The order in which columns are preferred as representatives of a base parameter: slider
# masses stand for their axis' mass, link moments and inertias for the links, masses of
# links and platform last (they are seen only through sums).
def _preference() -> list[int]:
    order = []
    for j in range(3):
        order.append(FIRST_ARM + 7 * j)
    for j in range(3):
        order += [FIRST_ARM + 7 * j + k for k in (2, 3, 5, 6)]
    order += list(range(FIRST_FRICTION, FIRST_FRICTION + 6))
    for j in range(3):
        order += [FIRST_ARM + 7 * j + 1, FIRST_ARM + 7 * j + 4]
    order.append(PLATFORM)
    return order


PREFERENCE = tuple(_preference())


class BaseParameters(NamedTuple):
    """The identifiable combinations theta = B pi of the parameters.

    Attributes:
        B: (r, 28) map from pi to theta.
        independent: (r,) column of PARAMETER_NAMES each base parameter stands for
            (B[i, independent[i]] = 1).
        unidentified: columns that act on no force of the data (zero columns of Y).
        names: (r,) readable expressions, e.g. 'arm_a.slider_mass + arm_a.link2.mass + ...'.
    """

    B: FloatArray
    independent: tuple[int, ...]
    unidentified: tuple[int, ...]
    names: tuple[str, ...]

    @property
    def rank(self) -> int:
        """r, the number of base parameters."""
        return len(self.independent)


def base_parameters(Y: FloatArray, tolerance: float = RANK_TOLERANCE) -> BaseParameters:
    """The base parameters of a regressor, found numerically.

    The columns are scaled to unit norm; the rank is that of QR with column pivoting
    (|R_kk| > tolerance |R_00|). Columns are then taken in the order PREFERENCE, each kept if
    it is independent of those kept before (QR without pivoting in that order), so the base
    parameters read the same for every data set of the same structure; the dependent
    columns are expressed in the kept ones by least squares, Y_d = Y_b beta, and
    theta = pi_b + beta pi_d.

    Args:
        Y: regressor, (N, 3, 28) or (M, 28).
        tolerance: relative rank tolerance.

    Returns:
        BaseParameters.
    """
    A = Y.reshape(-1, Y.shape[-1])
    norms = np.linalg.norm(A, axis=0)
    acting = np.flatnonzero(norms > tolerance * norms.max())
    unidentified = tuple(int(k) for k in np.flatnonzero(norms <= tolerance * norms.max()))
    scaled = A[:, acting] / norms[acting]
    r_pivoted, _ = scipy.linalg.qr(scaled, mode='r', pivoting=True)
    diagonal = np.abs(np.diag(r_pivoted))
    rank = int(np.sum(diagonal > tolerance * diagonal[0]))
    order = [k for k in PREFERENCE if k in set(acting.tolist())]
    r_ordered = scipy.linalg.qr(A[:, order] / norms[order], mode='r')[0]
    kept = np.abs(np.diag(r_ordered)) > tolerance * diagonal[0]
    independent = [order[i] for i in np.flatnonzero(kept)]
    if len(independent) != rank:   # a borderline column: take the pivoted choice instead
        _, _, pivots = scipy.linalg.qr(scaled, mode='economic', pivoting=True)
        independent = sorted((int(acting[p]) for p in pivots[:rank]),
                             key=PREFERENCE.index)
    dependent = [k for k in acting.tolist() if k not in independent]
    B = np.zeros((rank, A.shape[1]))
    B[np.arange(rank), independent] = 1.0
    if dependent:
        Yb = A[:, independent] / norms[independent]
        beta, *_ = np.linalg.lstsq(Yb, A[:, dependent] / norms[dependent], rcond=None)
        beta = beta * norms[dependent] / norms[independent][:, None]
        beta[np.abs(beta) < 1e-12 * np.abs(beta).max()] = 0.0
        B[:, dependent] = beta
    names = tuple(_expression(row) for row in B)
    return BaseParameters(B, tuple(independent), unidentified, names)


def _expression(row: FloatArray) -> str:
    """'arm_a.slider_mass + 0.63 arm_a.link3.mass - 1.587 arm_a.link3.joint_inertia' for one
    row of B."""
    text = ''
    for k in np.flatnonzero(row):
        coefficient = row[k]
        size = '' if abs(abs(coefficient) - 1.0) < 1e-9 else f'{abs(coefficient):.4g} '
        sign = '-' if coefficient < 0 else '+'
        text += f' {sign} {size}{PARAMETER_NAMES[k]}' if text else \
            f'{"-" if coefficient < 0 else ""}{size}{PARAMETER_NAMES[k]}'
    return text


__all__ = ['FIRST_ARM', 'FIRST_FRICTION', 'PARAMETER_NAMES', 'PLATFORM', 'BaseParameters',
           'barycentric', 'base_parameters', 'columns', 'constants_map', 'friction_columns',
           'gravity_columns', 'lagrange_columns', 'lenient_check', 'regressor', 'unit']
