"""Weighted least squares of the base parameters (no ROS)."""

import math
from typing import NamedTuple

import numpy as np

from isoglide_ros.model.types import FloatArray


class Fit(NamedTuple):
    """A weighted least-squares fit of the base parameters.

    Attributes:
        theta: (r,); covariance: (r, r).
        sigma: (3,) effort noise per axis [N], as white noise before the filter; the
            weights are 1 / sigma.
        condition: of the weighted base regressor with unit-norm columns.
    """

    theta: FloatArray
    covariance: FloatArray
    sigma: FloatArray
    condition: float

    @property
    def std(self) -> FloatArray:
        """(r,) standard deviations of theta."""
        return np.sqrt(np.diag(self.covariance))


def fit(Yb: FloatArray, effort: FloatArray, noise_gain: float = 1.0) -> Fit:
    """Weighted least squares of effort = Yb theta.

    Args:
        Yb: base regressor (N, 3, r).
        effort: efforts (N, 3) [N].
        noise_gain: variance of white noise after the filter that made Yb and effort over
            its variance before (1: unfiltered data).

    Returns:
        Fit. The weights are 1 / sigma_j per axis, sigma_j from the residual of a first,
        unweighted fit on axis j. A filtered residual is correlated over about
        1 / noise_gain samples, so the covariance s^2 (Yw^T Yw)^-1 (s^2 the weighted
        residual variance) is scaled by 1 / noise_gain: for a regressor slowly varying
        against the noise this is the covariance of the fit to the unfiltered noise.
    """
    n, _, r = Yb.shape
    theta = _solve(Yb.reshape(-1, r), effort.reshape(-1))[0]
    residual = effort - Yb @ theta
    dof = max(3 * n - r, 1)
    sigma = np.sqrt((residual ** 2).sum(0) / (dof / 3.0))
    sigma = np.maximum(sigma, 1e-12 * max(np.sqrt(np.mean(effort ** 2)), 1e-300))
    weights = 1.0 / sigma
    Yw = (Yb * weights[None, :, None]).reshape(-1, r)
    yw = (effort * weights).reshape(-1)
    theta, singular, vt, norms = _solve(Yw, yw)
    s2 = float(((yw - Yw @ theta) ** 2).sum() / dof)
    scaled_inverse = (vt.T / singular ** 2) @ vt
    covariance = s2 / noise_gain * scaled_inverse / np.outer(norms, norms)
    return Fit(theta, covariance, sigma * math.sqrt(s2 / noise_gain),
               float(singular[0] / singular[-1]))


def _solve(A: FloatArray, y: FloatArray
           ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Least squares with unit-norm columns: (x, singular values, V^T, column norms)."""
    norms = np.linalg.norm(A, axis=0)
    u, singular, vt = np.linalg.svd(A / norms, full_matrices=False)
    x = (vt.T @ ((u.T @ y) / singular)) / norms
    return x, singular, vt, norms


__all__ = ['Fit', 'fit']
