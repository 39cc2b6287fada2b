"""Inverse and direct dynamics of the Isoglide T3 (paper section 4, errata of MODEL.md).

Each arm is an open P-R-R chain with Lagrange equations in (q_j, phi1j, phi2j)
(eq. 11-14, any gravity vector), projected on the active joints with J_qj^T (eq. 17-19);
the platform adds m4 (qdd - g) (eq. 15); the total is their sum (eq. 21). The per-arm
arithmetic is `arm.arm_solve`.

One state runs on Python floats (no numpy call on the hot path: a few microseconds);
a batch runs on numpy arrays, in chunks small enough for the temporaries to stay in cache.
"""

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from isoglide_ros.errors import StateError
from isoglide_ros.model.arm import PoseCheck, arm_mass, arm_solve, single_check
from isoglide_ros.model.kinematics import as_state_set, as_states, batch_check
from isoglide_ros.model.types import ArrayLike, Coordinates, FloatArray, FloatOrArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

_REST = (0.0, 0.0, 0.0)
CHUNK = 8192  # states per numpy pass (bench/bench_dynamics.py: 4096 to 16384 are best)


def _active_forces(params: 'RobotParams', q: Coordinates, qd: Coordinates, qdd: Coordinates,
                   gravity: bool, check: PoseCheck) -> list[FloatOrArray]:
    """[F_a, F_b, F_c] for coordinates indexable as q[0], q[1], q[2] (floats or rows)."""
    m4 = params.platform.mass
    g = params.gravity if gravity else (0.0, 0.0, 0.0)
    forces: list[FloatOrArray] = [m4 * (qdd[0] - g[0]), m4 * (qdd[1] - g[1]),
                                  m4 * (qdd[2] - g[2])]                          # eq. 15
    for c in params.arm_constants:
        force_e, force_u, force_w = arm_solve(c, q, qd, qdd, gravity, check)[10:]
        forces[c.e] += force_e
        forces[c.u] += force_u
        forces[c.w] += force_w
    return forces


def state_forces(params: 'RobotParams', q: Sequence[float], qd: Sequence[float],
                 qdd: Sequence[float], gravity: bool = True,
                 friction: bool = False) -> list[float]:
    """Forces [N] for one state given as lists of 3 Python floats, as a list of 3 floats:
    the hot path of the nodes (no numpy call). With `friction`, drive_forces; without,
    inverse_dynamics. Raises WorkspaceError for a bad pose, StateError on overflow."""
    # on floats the kernel computes floats
    forces: list[float] = _active_forces(params, q, qd, qdd, gravity,  # type: ignore[assignment]
                                         single_check(params, q))
    if friction:
        forces = [f + r for f, r in zip(forces, state_friction(params, qd))]
    if not all(map(math.isfinite, forces)):
        raise StateError(f'non-finite force (overflow) at q={q}, qd={qd}, qdd={qdd}')
    return forces


def _single(params: 'RobotParams', q: Sequence[float], qd: Sequence[float],
            qdd: Sequence[float], gravity: bool, friction: bool) -> FloatArray:
    """One state given as lists of Python floats."""
    return np.array(state_forces(params, q, qd, qdd, gravity, friction))


def batch_forces(params: 'RobotParams', q: FloatArray, qd: FloatArray, qdd: FloatArray,
                 gravity: bool = True, friction: bool = False, chunk: int = CHUNK) -> FloatArray:
    """The forces [N] of validated (N, 3) states, `chunk` states per numpy pass, each
    transposed so that each coordinate is contiguous: inverse_dynamics (drive_forces with
    `friction`) without the validation."""
    out = np.empty_like(q)
    for start in range(0, len(q), chunk):
        rows = slice(start, start + chunk)
        check = batch_check(params, q[rows], offset=start)
        q_rows, qd_rows, qdd_rows = (np.ascontiguousarray(a[rows].T) for a in (q, qd, qdd))
        forces = _active_forces(params, q_rows, qd_rows, qdd_rows, gravity, check)
        for k in range(3):
            out[rows, k] = forces[k]
    if friction:
        out += friction_forces(params, qd)
    if not np.isfinite(out).all():
        i = int(np.argwhere(~np.isfinite(out))[0, 0])
        raise StateError(f'non-finite force (overflow) at state {i}: '
                         f'q={q[i]}, qd={qd[i]}, qdd={qdd[i]}')
    return out




def _forces(params: 'RobotParams', q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
            gravity: bool = True, friction: bool = False) -> FloatArray:
    """Validate (3,) or (N, 3) inputs and take the single-state or the batch path."""
    if (type(q) is np.ndarray and type(qd) is np.ndarray and type(qdd) is np.ndarray
            and q.shape == qd.shape == qdd.shape == (3,)
            and q.dtype.kind == qd.dtype.kind == qdd.dtype.kind == 'f'):
        values = q.tolist(), qd.tolist(), qdd.tolist()
        if all(map(math.isfinite, values[0] + values[1] + values[2])):
            return _single(params, *values, gravity, friction)
    q, qd, qdd = as_state_set(q, qd, qdd)
    if q.ndim == 1:
        return _single(params, q.tolist(), qd.tolist(), qdd.tolist(), gravity, friction)
    return batch_forces(params, q, qd, qdd, gravity, friction)


def inverse_dynamics(params: 'RobotParams', q: ArrayLike, qd: ArrayLike,
                     qdd: ArrayLike) -> FloatArray:
    """Active forces (F_Aa, F_Ab, F_Ac) that produce the motion (eq. 21): the rigid body,
    without friction (drive_forces adds it).

    Args:
        params: RobotParams.
        q: active joint positions [m], shape (3,) or (N, 3).
        qd: active joint velocities [m/s], same shape.
        qdd: active joint accelerations [m/s^2], same shape.

    Returns:
        Forces [N], same shape.

    Raises:
        StateError: wrong shape, NaN or inf.
        OutOfReachError, SingularityError: an arm cannot take the pose, or is within
            params.singularity_margin of a stretched or folded configuration.
    """
    return _forces(params, q, qd, qdd)


def friction_forces(params: 'RobotParams', qd: ArrayLike) -> FloatArray:
    """The force each drive spends on its slider's friction [N], shape of qd.

    coulomb tanh(qd / velocity_band) + viscous qd per axis (params.arm_X.friction): the
    friction on the slider is its negative, against the motion. Smooth in qd.

    Args:
        params: RobotParams.
        qd: active joint velocities [m/s], shape (3,) or (N, 3).
    """
    if type(qd) is np.ndarray and qd.shape == (3,) and qd.dtype.kind == 'f':
        values = qd.tolist()
        if all(map(math.isfinite, values)):
            return np.array(state_friction(params, values))
    velocities = as_states('qd', qd)
    coulomb, viscous, band = (np.array(c) for c in params.friction_constants)
    forces: FloatArray = coulomb * np.tanh(velocities / band) + viscous * velocities
    return forces


def state_friction(params: 'RobotParams', qd: Sequence[float]) -> list[float]:
    """friction_forces for one state given as 3 Python floats: a list of 3 floats."""
    coulomb, viscous, band = params.friction_constants
    return [coulomb[j] * math.tanh(qd[j] / band[j]) + viscous[j] * qd[j] for j in range(3)]


def drive_forces(params: 'RobotParams', q: ArrayLike, qd: ArrayLike,
                 qdd: ArrayLike) -> FloatArray:
    """What the drives must deliver along the sliders [N]: inverse_dynamics + friction_forces.

    Args and Raises: as inverse_dynamics (shapes (3,) or (N, 3)).
    """
    return _forces(params, q, qd, qdd, friction=True)


def gravity_forces(params: 'RobotParams', q: ArrayLike) -> FloatArray:
    """Forces that hold the robot still at q [N]: inverse_dynamics(q, 0, 0)."""
    zero = np.zeros_like(as_states('q', q))
    return _forces(params, q, zero, zero)


def bias_forces(params: 'RobotParams', q: ArrayLike, qd: ArrayLike) -> FloatArray:
    """Coriolis, centrifugal and gravity forces h(q, qd) [N]: F = M(q) qdd + h(q, qd)."""
    positions, velocities = as_state_set(q, qd)
    return _forces(params, positions, velocities, np.zeros_like(positions))


def _mass_bias(params: 'RobotParams', q: Coordinates, qd: Coordinates, check: PoseCheck
               ) -> tuple[list[list[FloatOrArray]], list[FloatOrArray]]:
    """M(q) as rows [[m00, m01, m02], ...] and h(q, qd) as [h0, h1, h2], for coordinates
    indexable as q[0], q[1], q[2] (floats or rows); one arm_solve pass per arm."""
    m4 = params.platform.mass
    g = params.gravity
    bias: list[FloatOrArray] = [-m4 * g[0], -m4 * g[1], -m4 * g[2]]
    mass: list[list[FloatOrArray]] = [[m4, 0.0, 0.0], [0.0, m4, 0.0], [0.0, 0.0, m4]]  # eq. 15
    for c in params.arm_constants:
        arm = arm_solve(c, q, qd, _REST, True, check)
        bias[c.e] += arm[10]
        bias[c.u] += arm[11]
        bias[c.w] += arm[12]
        m_ee, m_uu, m_ww, m_uw = arm_mass(c, arm, q)
        mass[c.e][c.e] += m_ee
        mass[c.u][c.u] += m_uu
        mass[c.w][c.w] += m_ww
        mass[c.u][c.w] += m_uw
        mass[c.w][c.u] += m_uw
    return mass, bias


def state_mass_bias(params: 'RobotParams', q: Sequence[float], qd: Sequence[float]
                    ) -> tuple[list[list[float]], list[float]]:
    """M(q) (3 lists of 3 floats) and h(q, qd) (3 floats) for one state given as Python
    floats: the hot path of a simulator. Raises WorkspaceError for a bad pose."""
    mass, bias = _mass_bias(params, q, qd, single_check(params, q))
    if not all(map(math.isfinite, bias)):
        raise StateError(f'non-finite force (overflow) at q={q}, qd={qd}')
    return mass, bias  # type: ignore[return-value]  # on floats the kernel computes floats


def mass_matrix(params: 'RobotParams', q: ArrayLike) -> FloatArray:
    """Mass matrix M(q) of the active joints [kg], shape (3, 3) or (N, 3, 3).

    The platform's m4 on every axis, each arm's A0j along its slider and its links' inertia
    (eq. 10-12) seen through J_qj (eq. 19): symmetric positive definite.
    """
    positions = as_states('q', q)
    if positions.ndim == 1:
        return np.array(state_mass_bias(params, positions.tolist(), _REST)[0])
    batch = positions.reshape(-1, 3)
    rows, _ = _mass_bias(params, batch.T, np.zeros((3, 1)), batch_check(params, batch))
    out = np.stack([np.stack(np.broadcast_arrays(*row), -1) for row in rows], -2)
    return out.reshape(positions.shape[:-1] + (3, 3))


def forward_dynamics(params: 'RobotParams', q: ArrayLike, qd: ArrayLike,
                     force: ArrayLike) -> FloatArray:
    """Accelerations [m/s^2] that the active forces produce: M(q)^-1 (force - h(q, qd)).

    Args:
        params: RobotParams.
        q, qd: positions [m] and velocities [m/s], shape (3,) or (N, 3).
        force: active forces [N], same shape.
    """
    positions, velocities, forces = as_state_set(q, qd, force, names=('q', 'qd', 'force'))
    if positions.ndim == 1:
        mass, bias = state_mass_bias(params, positions.tolist(), velocities.tolist())
        return np.linalg.solve(mass, forces - bias)
    rhs = forces - bias_forces(params, positions, velocities)
    return np.linalg.solve(mass_matrix(params, positions), rhs[..., None])[..., 0]


__all__ = ['CHUNK', 'batch_forces', 'bias_forces', 'drive_forces', 'forward_dynamics',
           'friction_forces', 'gravity_forces', 'inverse_dynamics', 'mass_matrix', 'state_forces',
           'state_friction', 'state_mass_bias']
