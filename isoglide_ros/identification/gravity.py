"""The gravity direction of a mounting that is not level, fitted with the masses (no ROS).

A base tilted by 0.3 degrees puts sin(0.3 deg) of each axis' weight on the horizontal axes:
about 1 N on axes a and b of the default robot, which no mass of a level model explains.
The gravity vector keeps its magnitude |g0| (the nominal file's) and turns from g0 by two
small angles, (alpha, beta), about two unit axes u, v normal to g0 (for g0 along -Z, u = X0
and v = Y0):

    g(alpha, beta) = R(alpha u + beta v) g0   (Rodrigues: a rotation by |omega| about omega).

The forces are linear in g (regressor.gravity_columns) and in the parameters: bilinear in
(g, pi). Of pi the fit takes the base parameters theta of the level data and, for the rest,
the minimum change from the nominal file (physical_parameters.minimum_change: pi =
M theta + c), the robot the parameter file gets; a tilt makes a combination act that a level
base never shows (arm c's gravity moment s2 + l2 m3, its plane being horizontal), and that
combination stays the nominal file's. Then

    L[F] = (Phi + G (g - g0)) (M theta + c),

Phi the filtered regressor at g0, G its gravity part per unit gravity. `fit_with_gravity`
solves it by Gauss-Newton in (theta, alpha, beta) from the level fit, each step the weighted
least-squares solution of the linearized model (the level fit's weights); a last step by
`fit.fit` at the solution gives the covariance and the weights' noise.
"""

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from isoglide_ros.model.types import FloatArray

if TYPE_CHECKING:
    from isoglide_ros.identification.fit import Fit

MAX_ITERATIONS = 20
ANGLE_TOLERANCE = 1e-10   # rad: a Gauss-Newton step smaller than this ends the iteration
ANGLE_STEP = 1e-6         # rad: central difference of g(alpha, beta) (error ~ 1e-12 relative)
AXIS_NAMES = ('X0', 'Y0', 'Z0')


class GravityFit(NamedTuple):
    """The fitted gravity direction.

    Attributes:
        gravity: (3,) the gravity vector [m/s^2] (|gravity| = |nominal|).
        nominal: (3,) the nominal file's gravity vector.
        axes: (2, 3) the unit axes u, v the angles turn g about.
        angles: (2,) [rad] about u and v.
        covariance: (2, 2) of the angles [rad^2].
        iterations: Gauss-Newton steps taken.
    """

    gravity: FloatArray
    nominal: FloatArray
    axes: FloatArray
    angles: FloatArray
    covariance: FloatArray
    iterations: int

    @property
    def tilt(self) -> float:
        """The angle between the gravity vector and the nominal one [rad]."""
        return float(np.hypot(*self.angles))

    @property
    def tilt_std(self) -> float:
        """Standard deviation of `tilt` [rad] (first order; the larger angle's std when the
        tilt is 0)."""
        if self.tilt == 0:
            return float(np.sqrt(np.max(np.diag(self.covariance))))
        direction = self.angles / self.tilt
        return float(np.sqrt(direction @ self.covariance @ direction))

    @property
    def std(self) -> FloatArray:
        """(2,) standard deviations of the angles [rad]."""
        return np.sqrt(np.diag(self.covariance))

    def axis_names(self) -> tuple[str, str]:
        """The names of the axes u, v: 'X0', 'Y0', 'Z0' where they are base axes, else the
        vector."""
        def name(axis: FloatArray) -> str:
            k = int(np.argmax(np.abs(axis)))
            if abs(abs(axis[k]) - 1.0) < 1e-12:
                return ('-' if axis[k] < 0 else '') + AXIS_NAMES[k]
            return '[' + ', '.join(f'{v:.4g}' for v in axis) + ']'
        u, v = self.axes
        return name(u), name(v)

    def describe(self) -> str:
        """One line: the tilt with its std, the two angles, the gravity vector."""
        u, v = self.axis_names()
        deg = math.degrees
        return (f'{deg(self.tilt):.4f} deg +- {deg(self.tilt_std):.4f} (std): '
                f'{deg(self.angles[0]):+.4f} deg +- {deg(self.std[0]):.4f} about {u}, '
                f'{deg(self.angles[1]):+.4f} deg +- {deg(self.std[1]):.4f} about {v}; gravity '
                '[' + ', '.join(f'{x:.6g}' for x in self.gravity) + '] m/s^2')


def tilt_axes(nominal: FloatArray) -> FloatArray:
    """(2, 3): unit axes u, v normal to the nominal gravity: u the base axis least aligned
    with it (made normal to it), v = u x g0 / |g0| (for g0 along -Z: X0 and Y0)."""
    down = np.asarray(nominal, dtype=float) / np.linalg.norm(nominal)
    k = int(np.argmin(np.abs(down) + 1e-9 * np.arange(3)))   # the first of equals
    u = np.eye(3)[k] - down[k] * down
    u /= np.linalg.norm(u)
    return np.array([u, np.cross(u, down)])


def rotated(nominal: FloatArray, axes: FloatArray, angles: FloatArray) -> FloatArray:
    """g0 turned by the rotation vector angles[0] u + angles[1] v (normal to g0)."""
    g0 = np.asarray(nominal, dtype=float)
    omega = np.asarray(angles, dtype=float) @ axes
    size = float(np.linalg.norm(omega))
    sinc = math.sin(size) / size if size > 1e-8 else 1.0 - size * size / 6.0
    return g0 * math.cos(size) + np.cross(omega, g0) * sinc


class GravitySolution(NamedTuple):
    """What fit_with_gravity returns: theta (r,), the last step's fit of (theta, angles),
    the residual (N, 3) [N] at the solution, and the GravityFit."""

    theta: FloatArray
    step: 'Fit'
    residual: FloatArray
    gravity: GravityFit


def fit_with_gravity(Phi: FloatArray, G: FloatArray, effort: FloatArray, M: FloatArray,
                     c: FloatArray, nominal: FloatArray,
                     fit: Callable[[FloatArray, FloatArray], 'Fit']) -> GravitySolution:
    """Fit theta and the gravity direction (see the module docstring).

    Args:
        Phi: (N, 3, 28) filtered regressor at the nominal gravity `nominal` (3,).
        G: (N, 3, 28, 3) its gravity part per unit gravity along X0, Y0, Z0.
        effort: (N, 3) filtered efforts [N].
        M, c: the minimum-change map pi = M theta + c.
        fit: the weighted least-squares fit, (Jacobian (N, 3, k), target (N, 3)) -> a Fit of
            k unknowns.

    Returns:
        GravitySolution; its step's theta is the last (vanishing) Gauss-Newton step, its
        covariance that of (theta, alpha, beta), (r + 2) x (r + 2).
    """
    g0 = np.asarray(nominal, dtype=float)
    axes = tilt_axes(g0)
    PhiM, Phic = Phi @ M, Phi @ c
    Gt = np.swapaxes(G, 2, 3)                      # (N, 3, 3, 28)
    GM = np.swapaxes(Gt @ M, 2, 3)                 # (N, 3, r, 3)
    Gc = Gt @ c                                    # (N, 3, 3)
    r = M.shape[1]
    level = fit(PhiM, effort - Phic)                # the level fit, and its weights
    theta, weights = level.theta, 1.0 / level.sigma
    angles = np.zeros(2)

    def model(theta: FloatArray, angles: FloatArray) -> tuple[FloatArray, FloatArray]:
        dg = rotated(g0, axes, angles) - g0
        A = PhiM + GM @ dg
        return A, effort - A @ theta - (Phic + Gc @ dg)

    def jacobian(A: FloatArray, theta: FloatArray, angles: FloatArray) -> FloatArray:
        moment = np.swapaxes(GM, 2, 3) @ theta + Gc      # d F / d g, (N, 3, 3)
        slopes = [(rotated(g0, axes, angles + ANGLE_STEP * e)
                   - rotated(g0, axes, angles - ANGLE_STEP * e)) / (2.0 * ANGLE_STEP)
                  for e in np.eye(2)]
        J: FloatArray = np.concatenate([A, np.stack([moment @ s for s in slopes], axis=-1)],
                                       axis=-1)
        return J

    for iterations in range(1, MAX_ITERATIONS + 1):   # Gauss-Newton, the level fit's weights
        A, residual = model(theta, angles)
        J = jacobian(A, theta, angles)
        delta = _weighted_step(J, residual, weights)
        theta = theta + delta[:r]
        angles = angles + delta[r:]
        if np.max(np.abs(delta[r:])) < ANGLE_TOLERANCE:
            break
    A, residual = model(theta, angles)
    step = fit(jacobian(A, theta, angles), residual)   # the covariance, at the solution
    theta, angles = theta + step.theta[:r], angles + step.theta[r:]
    _, residual = model(theta, angles)
    gravity = GravityFit(rotated(g0, axes, angles), g0, axes, angles,
                         step.covariance[r:, r:], iterations)
    return GravitySolution(theta, step, residual, gravity)


def _weighted_step(J: FloatArray, residual: FloatArray, weights: FloatArray) -> FloatArray:
    """The least-squares step of J step = residual, rows weighted per axis (normal
    equations on unit-norm columns: the systems here are conditioned to ~1e2)."""
    k = J.shape[-1]
    A = (J * weights[None, :, None]).reshape(-1, k)
    y = (residual * weights).reshape(-1)
    norms = np.linalg.norm(A, axis=0)
    A = A / norms
    step: FloatArray = np.linalg.solve(A.T @ A, A.T @ y) / norms
    return step


__all__ = ['GravityFit', 'GravitySolution', 'fit_with_gravity', 'rotated', 'tilt_axes']
