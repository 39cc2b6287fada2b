"""A complete, physical parameter vector for fitted base parameters (no ROS).

The data fix the base parameters theta = B pi; the rest of pi is free. The identified robot
is the pi that reproduces theta with the smallest relative change from the nominal pi
(minimum norm in z = (pi - pi_nominal) / scale): what the data cannot identify keeps its
nominal value. It must obey the schema's rules: every mass >= MIN_MASS, every centre of
mass on its link (0 <= s <= m l), every inertia about the centre of mass >= 0
(J m >= s^2, given to SLSQP as [[J, s], [s, m]] positive semi-definite), friction >= 0, each
to within a tolerance of the parameters' scales (physical_violations), what is within it
put on the rule (_polish). The rules are convex in pi, so the constrained problems below
(SLSQP) have one solution:

- the minimum-norm pi obeys them: done, closed form;
- else the closest pi that obeys them and still reproduces theta exactly (the fit
  unchanged, only the unidentifiable part chosen differently);
- else no physical robot has these base parameters: the fit is redone under the rules,
  minimizing (B pi - theta)^T Cov^-1 (B pi - theta).
"""

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.optimize

from isoglide_ros.errors import IdentificationError
from isoglide_ros.identification.regressor import (
    FIRST_ARM, FIRST_FRICTION, PARAMETER_NAMES, PLATFORM, BaseParameters, barycentric)
from isoglide_ros.model.types import FloatArray, FloatOrArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import LinkParams, RobotParams

MIN_MASS = 1e-3          # kg, the smallest mass the constrained fit may give a body
# scale of each kind of parameter where the nominal value is 0 (for relative changes)
FLOORS = {'mass': 0.1, 'first_moment': 0.01, 'joint_inertia': 0.01, 'coulomb': 1.0,
          'viscous': 1.0}


def scales(nominal_pi: FloatArray) -> FloatArray:
    """Per-parameter scale for relative changes: |nominal|, or a floor where it is 0."""
    floors = np.array([FLOORS['mass' if n.endswith('mass') else n.rsplit('.', 1)[-1]]
                       for n in PARAMETER_NAMES])
    return np.maximum(np.abs(nominal_pi), floors)


def _links(params: 'RobotParams') -> list[tuple[int, int, int, float]]:
    """(mass, first moment, joint inertia) indices and length of each link."""
    out = []
    for j, arm in enumerate(params.arms):
        first = FIRST_ARM + 7 * j
        out += [(first + 1, first + 2, first + 3, arm.link2.length),
                (first + 4, first + 5, first + 6, arm.link3.length)]
    return out


def _masses() -> list[int]:
    return [PLATFORM] + [FIRST_ARM + 7 * j + k for j in range(3) for k in (0, 1, 4)]


def physical_violations(params: 'RobotParams', pi: FloatArray,
                        tolerance: float = 1e-12) -> list[str]:
    """The schema rules that pi breaks, as readable strings (empty: none).

    A rule counts as broken when obeying it would move a parameter by more than
    `tolerance` times that parameter's scale (`scales` of params' pi: its nominal magnitude,
    or a floor): the unit the fits work in, so the tolerance does not vanish when the rule
    is active (a mass on MIN_MASS, an inertia about the centre of mass of 0). What is within
    it `_polish` puts on the rule.

    Args:
        params: the nominal RobotParams (its link lengths and the scales).
        pi: the parameter vector (28,).
        tolerance: relative to each parameter's scale.
    """
    scale = scales(barycentric(params))
    broken = []
    for k in _masses():
        if not MIN_MASS - pi[k] <= tolerance * scale[k]:
            broken.append(f'{PARAMETER_NAMES[k]} = {pi[k]:.6g} kg (must be >= {MIN_MASS} kg)')
    for m, s, J, length in _links(params):
        if not pi[m] > 0:
            continue                                    # (its mass is reported)
        link = PARAMETER_NAMES[m].rsplit('.', 1)[0]
        if not max(-pi[s], pi[s] - pi[m] * length) <= tolerance * scale[s]:
            broken.append(f'{link}: centre of mass {pi[s] / pi[m]:.6g} m, off the link '
                          f'[0, {length}]')
        if not pi[s] ** 2 / pi[m] - pi[J] <= tolerance * scale[J]:
            broken.append(f'{link}: inertia about the centre of mass '
                          f'{pi[J] - pi[s] ** 2 / pi[m]:.6g} kg*m^2 < 0')
    for k in range(FIRST_FRICTION, FIRST_FRICTION + 6):
        if not -pi[k] <= tolerance * scale[k]:
            broken.append(f'{PARAMETER_NAMES[k]} = {pi[k]:.6g} < 0')
    return broken


def minimum_change(nominal: 'RobotParams', base: BaseParameters
                   ) -> tuple[FloatArray, FloatArray]:
    """The affine map theta -> pi of the minimum relative change from the nominal pi that
    reproduces theta: (M (28, r), c (28,)) with pi = M theta + c (the identified robot when no
    rule of the schema is active; what the gravity fit's forces are computed with)."""
    pi0 = barycentric(nominal)
    scale = scales(pi0)
    M = scale[:, None] * np.linalg.pinv(base.B * scale)
    return M, pi0 - M @ (base.B @ pi0)


def physical_parameters(nominal: 'RobotParams', base: BaseParameters, theta: FloatArray,
                        covariance: FloatArray) -> tuple[FloatArray, str]:
    """A pi that obeys the schema, as close as possible to the fit and to the nominal robot.

    Args:
        nominal: RobotParams.
        base: BaseParameters.
        theta: fitted base parameters (r,); covariance: their (r, r) covariance.

    Returns:
        (pi (28,), note): note is '' when the minimum-norm change from the nominal pi that
        reproduces theta obeys every rule; otherwise it says what was done: another pi with
        the same base parameters (the fit unchanged), or a fit under the constraints.
    """
    pi0 = barycentric(nominal)
    scale = scales(pi0)
    BD = base.B * scale                                   # in z = (pi - pi0) / scale
    z = np.linalg.lstsq(BD, theta - base.B @ pi0, rcond=None)[0]   # minimum norm
    pi = pi0 + scale * z
    broken = physical_violations(nominal, pi)
    if not broken:
        return _polish(nominal, pi), ''
    constraints = _constraints(nominal, pi0, scale)
    equality = {'type': 'eq', 'fun': lambda z: (BD @ z - (theta - base.B @ pi0)) / _theta_scale(
        base, scale), 'jac': lambda z: BD / _theta_scale(base, scale)[:, None]}
    # |z|^2 relative to the minimum norm's, to 1e-12 (SLSQP's ftol is absolute: on |z|^2 ~
    # 1e3 it ran its 500 iterations at the solution, unchanged to 16 digits, without
    # meeting 1e-15, and the fit went on to the constrained misfit)
    norm = max(float(z @ z), 1e-12)
    result = _minimize(lambda z: (z @ z / norm, 2.0 * z / norm), z, constraints + [equality],
                       ftol=1e-12)
    candidate = pi0 + scale * result.x
    # (status 8, "positive directional derivative in the line search": SLSQP stopped at the
    # limit of its precision, mostly at the solution; what it gives is checked here)
    exact = np.allclose(base.B @ candidate, theta, rtol=1e-9,
                        atol=1e-12 * np.abs(theta).max())
    if result.status in (0, 8) and exact and not physical_violations(nominal, candidate, 1e-9):
        return _polish(nominal, candidate), (
            'the minimum change from the nominal file breaks ' + '; '.join(broken)
            + ': the parts the data cannot identify were chosen to obey the schema (fit '
            'unchanged)')
    # no physical robot has these base parameters: fit under the constraints
    weight = np.linalg.inv(covariance)
    weight /= np.abs(weight).max()

    def misfit(z: FloatArray) -> tuple[FloatOrArray, FloatArray]:
        d = BD @ z - (theta - base.B @ pi0)
        return d @ weight @ d + 1e-10 * (z @ z), 2.0 * (BD.T @ (weight @ d)) + 2e-10 * z

    result = _minimize(misfit, np.zeros_like(z), constraints)
    candidate = pi0 + scale * result.x
    left = physical_violations(nominal, candidate, 1e-6)
    if left:
        raise IdentificationError('data', 'no physical robot near the fit: the constrained '
                                  f'fit ({result.message}) still breaks ' + '; '.join(left))
    pi = _polish(nominal, candidate)
    theta_c = base.B @ pi
    std = np.sqrt(np.diag(covariance))
    moved = float(np.max(np.abs(theta_c - theta) / std))
    return pi, ('the unconstrained fit breaks ' + '; '.join(broken) + ': fitted under the '
                f'constraints (SLSQP); base parameters moved by up to {moved:.2f} std')


def _theta_scale(base: BaseParameters, scale: FloatArray) -> FloatArray:
    return np.maximum(np.abs(base.B) @ scale, 1e-12)


def _constraints(params: 'RobotParams', pi0: FloatArray, scale: FloatArray
                 ) -> list[dict[str, Any]]:
    """The schema's rules as SLSQP inequalities g(z) >= 0, z = (pi - pi0) / scale."""
    rows: list[FloatArray] = []
    offsets: list[float] = []

    def linear(coefficients: dict[int, float], offset: float) -> None:
        # sum c_k pi_k - offset >= 0
        row = np.zeros(len(pi0))
        for k, c in coefficients.items():
            row[k] = c
        rows.append(row)
        offsets.append(offset)

    for k in _masses():
        linear({k: 1.0}, MIN_MASS)
    links = _links(params)
    for m, s, _, length in links:
        linear({s: 1.0}, 0.0)
        linear({m: length, s: -1.0}, 0.0)
    for k in range(FIRST_FRICTION, FIRST_FRICTION + 6):
        linear({k: 1.0}, 0.0)
    A = np.array(rows) * scale
    b = np.array(offsets) - np.array(rows) @ pi0
    norms = np.linalg.norm(A, axis=1)

    # J m >= s^2 (m > 0) as [[J, s], [s, m]] positive semi-definite, scaled by the
    # parameters' scales (a congruence, same set): twice its smallest eigenvalue, a concave
    # function, so that SLSQP's linearizations stay consistent (J m - s^2 is indefinite:
    # from some starts SLSQP found its linearized rules "incompatible" and gave up)
    mi, si, Ji = (np.array(k) for k in zip(*[(m, s, J) for m, s, J, _ in links]))
    cross = scale[si] / np.sqrt(scale[Ji] * scale[mi])

    def inertia_terms(z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        pi = pi0 + scale * z
        Jn, mn = pi[Ji] / scale[Ji], pi[mi] / scale[mi]
        sn = pi[si] / np.sqrt(scale[Ji] * scale[mi])
        return Jn - mn, sn, np.hypot(Jn - mn, 2.0 * sn), Jn + mn

    def inertia(z: FloatArray) -> FloatArray:
        _, _, root, total = inertia_terms(z)
        return total - root

    def inertia_jacobian(z: FloatArray) -> FloatArray:
        diff, sn, root, _ = inertia_terms(z)
        with np.errstate(divide='ignore', invalid='ignore'):
            along = np.where(root > 0, diff / root, 0.0)
            across = np.where(root > 0, 4.0 * sn / root, 0.0)
        jac = np.zeros((len(links), len(z)))
        rows = np.arange(len(links))
        jac[rows, Ji] = 1.0 - along
        jac[rows, mi] = 1.0 + along
        jac[rows, si] = -across * cross
        return jac

    return [{'type': 'ineq', 'fun': lambda z: (A @ z - b) / norms,
             'jac': lambda z: A / norms[:, None]},
            {'type': 'ineq', 'fun': inertia, 'jac': inertia_jacobian}]


# an objective for SLSQP: z -> (value, gradient); numpy types z @ z as an array
_Objective = Callable[[FloatArray], tuple[FloatOrArray, FloatArray]]


def _minimize(objective: _Objective, z0: FloatArray,
              constraints: list[dict[str, Any]], ftol: float = 1e-15) -> Any:
    return scipy.optimize.minimize(objective, z0, jac=True, method='SLSQP',
                                   constraints=constraints,
                                   options={'maxiter': 500, 'ftol': ftol})


def _polish(params: 'RobotParams', pi: FloatArray) -> FloatArray:
    """pi with what the solver left a hair outside a rule (within the tolerance of
    physical_violations, checked before) put on the rule: masses >= MIN_MASS, friction
    >= 0, 0 <= s <= m l, J >= s^2 / m (in that order: each rule uses the values before)."""
    pi = pi.copy()
    masses = _masses()
    pi[masses] = np.maximum(pi[masses], MIN_MASS)
    pi[FIRST_FRICTION:] = np.maximum(pi[FIRST_FRICTION:], 0.0)
    for m, s, J, length in _links(params):
        pi[s] = min(max(pi[s], 0.0), pi[m] * length)
        pi[J] = max(pi[J], pi[s] ** 2 / pi[m])
    return pi


def params_from_barycentric(nominal: 'RobotParams', pi: FloatArray) -> 'RobotParams':
    """The RobotParams of nominal's geometry with the inertial and friction values of pi.

    Centres of mass are c = s / m, inertias about the centre of mass I = J - s^2 / m; values
    a rounding outside their range (c a hair past the link's end, I = -1e-17) are clipped.
    Raises ParameterError if pi breaks a rule by more.
    """
    arms = []
    for j, arm in enumerate(nominal.arms):
        first = FIRST_ARM + 7 * j
        links: list[LinkParams] = []
        for link, (m, s, J) in zip((arm.link2, arm.link3), ((1, 2, 3), (4, 5, 6))):
            mass, moment, joint = pi[first + m], pi[first + s], pi[first + J]
            com = moment / mass
            inertia = joint - moment * com
            tolerance = 1e-9 * max(abs(joint), 1e-12)
            if -tolerance <= inertia < 0:
                inertia = 0.0
            if -1e-9 * link.length <= com < 0:
                com = 0.0
            elif link.length < com <= link.length * (1 + 1e-9):
                com = link.length
            links.append(dataclasses.replace(link, mass=float(mass), com=float(com),
                                             inertia=float(inertia)))
        friction = dataclasses.replace(
            arm.friction, coulomb=float(max(pi[FIRST_FRICTION + 2 * j], 0.0)),
            viscous=float(max(pi[FIRST_FRICTION + 2 * j + 1], 0.0)))
        arms.append(dataclasses.replace(arm, slider_mass=float(pi[first]), link2=links[0],
                                        link3=links[1], friction=friction))
    platform = dataclasses.replace(nominal.platform, mass=float(pi[PLATFORM]))
    return dataclasses.replace(nominal, platform=platform, arm_a=arms[0], arm_b=arms[1],
                               arm_c=arms[2])


__all__ = ['FLOORS', 'MIN_MASS', 'minimum_change', 'params_from_barycentric',
           'physical_parameters', 'physical_violations', 'scales']
