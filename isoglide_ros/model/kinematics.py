"""Geometry and kinematics of the Isoglide T3 (paper section 3, MODEL.md conventions).

States are numpy arrays of shape (3,) (one state) or (N, 3) (a batch), in the order
a, b, c and SI units; results keep the leading shape. The arithmetic is in `arm.py`.
"""

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from isoglide_ros.errors import StateError
from isoglide_ros.model.arm import ArmConstants, ArmSolution, PoseCheck, arm_solve, refuse
from isoglide_ros.model.types import ArrayLike, FloatArray, FloatOrArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

_STATE_NAMES = ('q', 'qd', 'qdd')


def as_states(name: str, value: ArrayLike) -> FloatArray:
    """`value` as a float array of shape (3,) or (N, 3), or StateError naming `name`."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise StateError(f'{name}: expected numbers, got {value!r}') from None
    if array.ndim not in (1, 2) or array.shape[-1] != 3:
        raise StateError(f'{name}: expected shape (3,) or (N, 3), got {array.shape}')
    if not np.isfinite(array).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise StateError(f'{name}{list(bad)}: must be finite, got {array[bad]}')
    return array


def as_state_set(*values: ArrayLike, names: Sequence[str] = _STATE_NAMES) -> list[FloatArray]:
    """Validate arrays that must share one shape, e.g. (q, qd, qdd)."""
    arrays = [as_states(name, v) for name, v in zip(names, values)]
    shapes = {name: a.shape for name, a in zip(names, arrays)}
    if len(set(shapes.values())) > 1:
        raise StateError(f'shapes differ: {shapes}')
    return arrays


def batch_check(params: 'RobotParams', q: FloatArray, offset: int = 0) -> PoseCheck:
    """A `check` for arm_solve on a batch q (N, 3): refuse its first bad state."""
    margin_sq = params.singularity_margin ** 2

    def check(c: ArmConstants, cos2: FloatOrArray) -> FloatOrArray:
        cosines = np.asarray(cos2)          # (N,): a batch
        sin2sq = 1.0 - cosines * cosines
        bad = ~(sin2sq >= margin_sq)
        if bad.any():
            i = int(np.argmax(bad))
            refuse(params, c, q[i], cosines[i], index=offset + i)
        return sin2sq
    return check


def solve_arms(params: 'RobotParams', q: FloatArray, qd: FloatArray | None = None,
               qdd: FloatArray | None = None, gravity: bool = True) -> list[ArmSolution]:
    """arm_solve for the three arms of a batch (validated (N, 3) arrays)."""
    zero = np.zeros_like(q)
    qd = zero if qd is None else qd
    qdd = zero if qdd is None else qdd
    check = batch_check(params, q)
    return [ArmSolution(*arm_solve(c, q.T, qd.T, qdd.T, gravity, check))
            for c in params.arm_constants]


def _per_arm(params: 'RobotParams', fields: Sequence[str], *states: ArrayLike) -> FloatArray:
    """Stack arm_solve fields into (..., 3, len(fields)) for (3,) or (N, 3) states."""
    arrays = as_state_set(*states)
    batch = [a.reshape(-1, 3) for a in arrays]
    rates = batch[1] if len(batch) > 1 else None
    accelerations = batch[2] if len(batch) > 2 else None
    solutions = solve_arms(params, batch[0], rates, accelerations)
    out = np.stack([np.stack([getattr(s, f) for f in fields], -1) for s in solutions], -2)
    return out.reshape(arrays[0].shape[:-1] + out.shape[1:])


def direct_geometry(params: 'RobotParams', q: ArrayLike) -> FloatArray:
    """Platform point E from the active joints (eq. 1): E = q - l4 [m], shape (..., 3).

    Raises OutOfReachError or SingularityError if an arm cannot take that pose.
    """
    passive_angles(params, q)
    return as_states('q', q) - np.asarray(params.platform.offsets)


def inverse_geometry(params: 'RobotParams', point: ArrayLike) -> FloatArray:
    """Active joints from the platform point E (eq. 2): q = E + l4 [m], shape (..., 3).

    Raises OutOfReachError or SingularityError if an arm cannot take that pose.
    """
    q = as_states('E', point) + np.asarray(params.platform.offsets)
    passive_angles(params, q)
    return q


def passive_angles(params: 'RobotParams', q: ArrayLike) -> FloatArray:
    """(phi1, phi2) of arms a, b, c [rad], shape (..., 3, 2), on each arm's elbow branch."""
    cs = _per_arm(params, ('cos1', 'sin1', 'cos2', 'sin2'), q)
    return np.arctan2(cs[..., 1::2], cs[..., 0::2])


def passive_rates(params: 'RobotParams', q: ArrayLike, qd: ArrayLike) -> FloatArray:
    """(phi1_dot, phi2_dot) of arms a, b, c [rad/s], shape (..., 3, 2)."""
    return _per_arm(params, ('rate1', 'rate2'), q, qd)


def passive_accelerations(params: 'RobotParams', q: ArrayLike, qd: ArrayLike,
                          qdd: ArrayLike) -> FloatArray:
    """(phi1_ddot, phi2_ddot) of arms a, b, c [rad/s^2], shape (..., 3, 2)."""
    return _per_arm(params, ('acc1', 'acc2'), q, qd, qdd)


def passive_jacobians(params: 'RobotParams', q: ArrayLike) -> FloatArray:
    """J_qj of eq. 19 for arms a, b, c, shape (..., 3, 3, 3): [..., j, :, :] maps the
    active rates (qd_a, qd_b, qd_c) to arm j's joint rates (qd_j, phi1_dot, phi2_dot).

    Column k holds the passive rates for a unit velocity of joint k.
    """
    q = as_states('q', q)
    columns = []
    for k in range(3):
        unit = np.zeros_like(q)
        unit[..., k] = 1.0
        columns.append(passive_rates(params, q, unit))      # (..., 3 arms, 2)
    jac = np.zeros(q.shape[:-1] + (3, 3, 3))
    jac[..., :, 1:, :] = np.stack(columns, -1)
    for j, c in enumerate(params.arm_constants):
        jac[..., j, 0, c.e] = 1.0
    return jac


__all__ = ['as_state_set', 'as_states', 'batch_check', 'direct_geometry', 'inverse_geometry',
           'passive_accelerations', 'passive_angles', 'passive_jacobians', 'passive_rates',
           'solve_arms']
