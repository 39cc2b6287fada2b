"""A complete, physical parameter vector for fitted base parameters (no ROS).

The data fix the base parameters theta = B pi; the rest of pi is free. The identified robot
is the pi that reproduces theta with the smallest relative change from the nominal pi
(minimum norm in z = (pi - pi_nominal) / scale): what the data cannot identify keeps its
nominal value. It must obey the schema's rules: every mass >= MIN_MASS, every centre of
mass on its link (0 <= s <= m l), every inertia about the centre of mass >= 0
(J m >= s^2), friction >= 0. The rules are convex in pi, so the constrained problems below
(SLSQP) have one solution:

- the minimum-norm pi obeys them: done, closed form;
- else the closest pi that obeys them and still reproduces theta exactly (the fit
  unchanged, only the unidentifiable part chosen differently);
- else no physical robot has these base parameters: the fit is redone under the rules,
  minimizing (B pi - theta)^T Cov^-1 (B pi - theta).
"""

import dataclasses

import numpy as np
import scipy.optimize

from isoglide_ros.errors import IdentificationError
from isoglide_ros.regressor import (
    FIRST_ARM, FIRST_FRICTION, PARAMETER_NAMES, PLATFORM, barycentric)

MIN_MASS = 1e-3          # kg, the smallest mass the constrained fit may give a body
# scale of each kind of parameter where the nominal value is 0 (for relative changes)
FLOORS = {'mass': 0.1, 'first_moment': 0.01, 'joint_inertia': 0.01, 'coulomb': 1.0,
          'viscous': 1.0}


def scales(nominal_pi):
    """Per-parameter scale for relative changes: |nominal|, or a floor where it is 0."""
    floors = np.array([FLOORS['mass' if n.endswith('mass') else n.rsplit('.', 1)[-1]]
                       for n in PARAMETER_NAMES])
    return np.maximum(np.abs(nominal_pi), floors)


def _links(params):
    """(mass, first moment, joint inertia) indices and length of each link."""
    out = []
    for j, arm in enumerate(params.arms):
        first = FIRST_ARM + 7 * j
        out += [(first + 1, first + 2, first + 3, arm.link2.length),
                (first + 4, first + 5, first + 6, arm.link3.length)]
    return out


def _masses():
    return [PLATFORM] + [FIRST_ARM + 7 * j + k for j in range(3) for k in (0, 1, 4)]


def physical_violations(params, pi, tolerance=1e-12):
    """The schema rules that pi breaks, as readable strings (empty: none)."""
    broken = []
    for k in _masses():
        if not pi[k] >= MIN_MASS:
            broken.append(f'{PARAMETER_NAMES[k]} = {pi[k]:.6g} kg (must be >= {MIN_MASS} kg)')
    for m, s, J, length in _links(params):
        link = PARAMETER_NAMES[m].rsplit('.', 1)[0]
        scale = tolerance * max(abs(pi[s]), abs(pi[m]) * length, 1e-300)
        if pi[m] > 0 and not -scale <= pi[s] <= pi[m] * length + scale:
            broken.append(f'{link}: centre of mass {pi[s] / pi[m]:.6g} m, off the link '
                          f'[0, {length}]')
        if pi[m] > 0 and not pi[J] * pi[m] - pi[s] ** 2 >= -tolerance * abs(pi[J] * pi[m]):
            broken.append(f'{link}: inertia about the centre of mass '
                          f'{pi[J] - pi[s] ** 2 / pi[m]:.6g} kg*m^2 < 0')
    for k in range(FIRST_FRICTION, FIRST_FRICTION + 6):
        if not pi[k] >= -tolerance * scales(pi)[k]:
            broken.append(f'{PARAMETER_NAMES[k]} = {pi[k]:.6g} < 0')
    return broken


def physical_parameters(nominal, base, theta, covariance):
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
        return pi, ''
    constraints = _constraints(nominal, pi0, scale)
    equality = {'type': 'eq', 'fun': lambda z: (BD @ z - (theta - base.B @ pi0)) / _theta_scale(
        base, scale), 'jac': lambda z: BD / _theta_scale(base, scale)[:, None]}
    result = _minimize(lambda z: (z @ z, 2.0 * z), z, constraints + [equality])
    candidate = pi0 + scale * result.x
    if result.success and not physical_violations(nominal, candidate, 1e-9) and np.allclose(
            base.B @ candidate, theta, rtol=1e-9, atol=1e-12 * np.abs(theta).max()):
        return _polish(nominal, candidate), (
            'the minimum change from the nominal file breaks ' + '; '.join(broken)
            + ': the parts the data cannot identify were chosen to obey the schema (fit '
            'unchanged)')
    # no physical robot has these base parameters: fit under the constraints
    weight = np.linalg.inv(covariance)
    weight /= np.abs(weight).max()

    def misfit(z):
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


def _theta_scale(base, scale):
    return np.maximum(np.abs(base.B) @ scale, 1e-12)


def _constraints(params, pi0, scale):
    """The schema's rules as SLSQP inequalities g(z) >= 0, z = (pi - pi0) / scale."""
    rows, offsets = [], []

    def linear(coefficients, offset):   # sum c_k pi_k - offset >= 0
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

    def inertia(z):
        pi = pi0 + scale * z
        return np.array([(pi[J] * pi[m] - pi[s] ** 2) / (scale[J] * scale[m])
                         for m, s, J, _ in links])

    def inertia_jacobian(z):
        pi = pi0 + scale * z
        jac = np.zeros((len(links), len(z)))
        for i, (m, s, J, _) in enumerate(links):
            jac[i, J] = pi[m] * scale[J]
            jac[i, m] = pi[J] * scale[m]
            jac[i, s] = -2.0 * pi[s] * scale[s]
            jac[i] /= scale[J] * scale[m]
        return jac

    return [{'type': 'ineq', 'fun': lambda z: (A @ z - b) / norms,
             'jac': lambda z: A / norms[:, None]},
            {'type': 'ineq', 'fun': inertia, 'jac': inertia_jacobian}]


def _minimize(objective, z0, constraints):
    return scipy.optimize.minimize(objective, z0, jac=True, method='SLSQP',
                                   constraints=constraints,
                                   options={'maxiter': 500, 'ftol': 1e-15})


def _polish(params, pi):
    """pi with what the solver left a hair outside a rule (its tolerance) put on the rule:
    friction >= 0, 0 <= s <= m l, J >= s^2 / m."""
    pi = pi.copy()
    pi[FIRST_FRICTION:] = np.maximum(pi[FIRST_FRICTION:], 0.0)
    for m, s, J, length in _links(params):
        pi[s] = min(max(pi[s], 0.0), pi[m] * length)
        pi[J] = max(pi[J], pi[s] ** 2 / pi[m])
    return pi


def params_from_barycentric(nominal, pi):
    """The RobotParams of nominal's geometry with the inertial and friction values of pi.

    Centres of mass are c = s / m, inertias about the centre of mass I = J - s^2 / m; values
    a rounding outside their range (c a hair past the link's end, I = -1e-17) are clipped.
    Raises ParameterError if pi breaks a rule by more.
    """
    arms = []
    for j, arm in enumerate(nominal.arms):
        first = FIRST_ARM + 7 * j
        links = []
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
