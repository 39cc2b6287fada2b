"""The efforts' measurement noise, estimated apart from the fit, and the misfit test (no ROS).

A fit's residual is the noise only if the model explains the data: a wrong link length, a
tilted base or an unmodelled cable adds to it, and a noise estimated from the residual then
absorbs the model's error. So the noise floor is estimated from the raw efforts alone, from
differences of neighbouring samples: the second difference d_k = e_{k-1} - 2 e_k + e_{k+1}
of white noise of standard deviation sigma has the standard deviation sqrt(6) sigma, while
a drive force that varies at the excitation's frequencies (below a few Hz) contributes
F'' h^2 (h the sampling step: ~0.004 N at 500 Hz for the default robot's 100 N at 0.5 Hz).
Samples at uneven times take the second divided difference instead (the combination of
three neighbours that cancels a constant and a slope), scaled to unit noise: the same
estimate on a uniform grid. It is robust, 1.4826 median |d - median d| over its noise
scale: the few samples where Coulomb friction turns the force around within a sample (a
jump of twice the Coulomb force) do not move it.

The velocities are measured too, and the model turns their noise into force through its
steepest term, the Coulomb friction near rest: slope coulomb / velocity_band (6000 N per
m/s for 6 N over the default 1 mm/s band), so 1e-4 m/s of velocity noise on a robot at rest
reads as 0.6 N of force noise, which no effort measurement shows. Its share,
mean((d friction / d qd)^2) sigma_qd^2 per axis over the run (sigma_qd the velocities' noise
floor, estimated as the efforts'), is added to the effort noise's.

The misfit test compares the fit's residual r_j on axis j, in the fitted band (the zero-phase
filter L of `fit.prepare`), with what this noise explains there. Under the hypothesis that
the model is right and the noise white and Gaussian, L[noise] has the variance g sigma^2
(g = mean |H|^4 over [0, rate / 2], |H|^2 the two passes' response) and

    F_j = mean(r_j^2) / (g sigma_j^2 (1 - p / (3 nu_j)))

(sigma_j^2 the effort noise's variance plus the velocity noise's share) follows an F
distribution with (nu_j - p / 3, m_j) degrees of freedom:

- nu_j, the residual's effective number of independent samples: N (mean |H|^4)^2 /
  mean |H|^8 (Satterthwaite: a sum of squares of filtered noise is a scaled chi-square with
  that many degrees of freedom; about 2 cut-off x duration), less the p fitted parameters'
  share, p / 3 per axis;
- m_j, the noise floor's: 0.37 M / 1.94 for M second differences (0.37 is the Gaussian
  efficiency of the median absolute deviation, 1.94 the sum of the squared correlations of
  second differences of white noise: 1 + 2 ((4/6)^2 + (1/6)^2)).

An axis fails the test when F_j lies beyond the (1 - MISFIT_LEVEL) quantile of that
distribution: with MISFIT_LEVEL = 1e-3 per axis, a robot that the model explains triggers
the warning once in 1000 axis-runs. What the test assumes and cannot check: white noise (a
drive whose noise is larger at low frequencies than at high ones fails it although the
model is right; one whose noise is larger at high frequencies passes a misfit it should
catch) and samples of the efforts at the times of the positions.
"""

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import scipy.signal
import scipy.stats

from isoglide_ros.constants import AXES
from isoglide_ros.model.types import FloatArray

MISFIT_LEVEL = 1e-3       # significance level of the misfit test, per axis
MAD_SCALE = 1.482602218505602   # 1 / Phi^-1(3/4): median |x| of a unit normal is 1 / this
DIFFERENCE_VARIANCE = 6.0       # variance of e_{k-1} - 2 e_k + e_{k+1} over that of e
MAD_EFFICIENCY = 0.3675         # asymptotic efficiency of the MAD for a normal sample
DIFFERENCE_CORRELATION = 1.0 + 2.0 * ((4.0 / 6.0) ** 2 + (1.0 / 6.0) ** 2)
RESPONSE_POINTS = 16384   # frequencies on which the filter's statistics are computed

LIKELY_CAUSES = ('geometry (link lengths, rail or joint offsets)',
                 'the mounting (a tilted base: try --fit-gravity)',
                 'an unmodelled load (cables, a tool, a hose)',
                 "a drive's torque constant (the effort's scale)",
                 'efforts and positions sampled at other instants (a delay)')


class NoiseFloor(NamedTuple):
    """A signal's noise per axis, from neighbouring-sample differences of its raw samples.

    Attributes:
        sigma: (3,) standard deviation of the noise per sample [N for efforts].
        differences: how many second differences the estimate used (all runs).
        dof: (3,) its degrees of freedom as a variance estimate (m_j of the module).
    """

    sigma: FloatArray
    differences: int
    dof: float


class FilterStatistics(NamedTuple):
    """What the zero-phase filter does to white noise.

    Attributes:
        gain: variance after over variance before, mean |H|^4.
        dof_fraction: the filtered noise's effective independent samples per sample,
            (mean |H|^4)^2 / mean |H|^8.
    """

    gain: float
    dof_fraction: float


class Misfit(NamedTuple):
    """The misfit test of one axis.

    Attributes:
        axis: 'a', 'b' or 'c'.
        residual: RMS of the residual in the fitted band [N].
        floor: RMS the noise explains there, sqrt(g (1 - p / (3 nu))) sigma [N] (with, on
            a held-out run, what the parameters' uncertainty adds).
        statistic: F = (residual / floor)^2.
        dof: (nu - p / 3, m) of the F distribution.
        p_value: P(F' > statistic) for F' of that distribution.
        level: the significance level of the test.
    """

    axis: str
    residual: float
    floor: float
    statistic: float
    dof: tuple[float, float]
    p_value: float
    level: float

    @property
    def failed(self) -> bool:
        """Whether the residual exceeds what the noise explains (p below the level)."""
        return self.p_value < self.level

    @property
    def unexplained(self) -> float:
        """RMS of the part of the residual the noise does not explain [N] (0 if none)."""
        return math.sqrt(max(self.residual ** 2 - self.floor ** 2, 0.0))

    def warning(self, where: str = '') -> str:
        """The warning of a failed test, with the likely causes."""
        p = f'p = {self.p_value:.2g}' if self.p_value > 0 else 'p < 1e-300'
        return (f'the model does not explain axis {self.axis}{where}: residual '
                f'{self.residual:.3g} N against a noise floor of {self.floor:.3g} N (RMS in '
                f'the fitted band; F = {self.statistic:.3g} on ({self.dof[0]:.0f}, '
                f'{self.dof[1]:.0f}) degrees of freedom, {p} < {self.level:g}): '
                f'{self.unexplained:.3g} N RMS unexplained. Likely causes: '
                + '; '.join(LIKELY_CAUSES))


def noise_floor(pieces: Sequence[tuple[FloatArray, FloatArray]]) -> NoiseFloor:
    """The noise floor of a signal recorded in gap-free pieces: (t (n,) [s], values (n, 3))
    each, samples in time order as recorded (not interpolated).

    Returns:
        NoiseFloor. On an axis whose differences are mostly 0 (a signal quantized coarser
        than its noise) sigma comes from their RMS instead of their median; it is 0 only for
        a signal that changes linearly (exact, noise-free data).
    """
    differences = [_unit_differences(np.asarray(t, dtype=float), np.asarray(v, dtype=float))
                   for t, v in pieces if len(t) >= 3]
    if not differences:
        return NoiseFloor(np.full(3, math.nan), 0, 0.0)
    d = np.concatenate(differences)
    spread = MAD_SCALE * np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    # a signal quantized coarser than its noise has mostly zero differences: their RMS
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    sigma = np.where(spread > 0, spread, rms)
    return NoiseFloor(sigma, len(d), MAD_EFFICIENCY * len(d) / DIFFERENCE_CORRELATION)


def _unit_differences(t: FloatArray, values: FloatArray) -> FloatArray:
    """Second divided differences of rows `values` at times t, each scaled so that white
    noise of unit variance gives unit variance ((n - 2, 3)); on a uniform grid (e_{k-1} -
    2 e_k + e_{k+1}) / sqrt(6)."""
    h1, h2 = np.diff(t)[:-1], np.diff(t)[1:]
    weights = np.stack([1.0 / (h1 * (h1 + h2)), -1.0 / (h1 * h2), 1.0 / (h2 * (h1 + h2))])
    weights /= np.sqrt((weights ** 2).sum(axis=0))
    return (weights[0][:, None] * values[:-2] + weights[1][:, None] * values[1:-1]
            + weights[2][:, None] * values[2:])


def friction_noise(velocities: Sequence[FloatArray], sigma: FloatArray,
                   coulomb: Sequence[float], viscous: Sequence[float],
                   band: Sequence[float]) -> FloatArray:
    """(3,) the variance [N^2] per sample that velocity noise `sigma` (3,) [m/s] adds to the
    model's forces through the friction law coulomb tanh(qd / band) + viscous qd, averaged
    over the recorded velocities ((n, 3) arrays [m/s])."""
    qd = np.concatenate([np.asarray(v, dtype=float) for v in velocities])
    band_ = np.asarray(band, dtype=float)
    slope = (np.asarray(coulomb) / band_ * (1.0 - np.tanh(qd / band_) ** 2)
             + np.asarray(viscous))
    out: FloatArray = np.mean(slope ** 2, axis=0) * np.nan_to_num(np.asarray(sigma)) ** 2
    return out


def filter_statistics(sos: FloatArray, rate: float) -> FilterStatistics:
    """FilterStatistics of `sos` (second-order sections) run forwards and backwards."""
    _, response = scipy.signal.sosfreqz(sos, worN=RESPONSE_POINTS, fs=rate)
    power = np.abs(response) ** 4                 # |H|^2 of one pass, squared: two passes
    return FilterStatistics(float(np.mean(power)),
                            float(np.mean(power) ** 2 / np.mean(power ** 2)))


def misfit_tests(residual: FloatArray, floor: NoiseFloor, statistics: FilterStatistics,
                 parameters: int, level: float = MISFIT_LEVEL,
                 extra_variance: FloatArray | None = None) -> tuple[Misfit, ...]:
    """The misfit test of each axis (see the module docstring).

    Args:
        residual: (N, 3) residual of the filtered efforts [N].
        floor: the NoiseFloor of the same runs.
        statistics: the filter's FilterStatistics.
        parameters: how many parameters the fit took from these data (0: a held-out run).
        level: the significance level per axis.
        extra_variance: (3,) mean square [N^2] in the band that the residual holds beyond
            the effort noise when the model is right (the velocity noise through the
            friction law; on a held-out run, the identified parameters' uncertainty too),
            added to the floor.
    """
    n = len(residual)
    nu = n * statistics.dof_fraction
    share = parameters / 3.0
    out = []
    for j, axis in enumerate(AXES):
        rms = float(np.sqrt(np.mean(residual[:, j] ** 2)))
        dof = (max(nu - share, 1.0), max(floor.dof, 1.0))
        expected = statistics.gain * floor.sigma[j] ** 2 * dof[0] / max(nu, 1.0)
        if extra_variance is not None:
            expected += float(extra_variance[j])
        if not expected > 0:          # no noise floor: nothing to test against
            out.append(Misfit(axis, rms, math.sqrt(max(expected, 0.0)) if
                              math.isfinite(expected) else math.nan, math.nan, dof, 1.0,
                              level))
            continue
        statistic = rms ** 2 / expected
        p_value = float(scipy.stats.f.sf(statistic, *dof))
        out.append(Misfit(axis, rms, math.sqrt(expected), statistic, dof, p_value, level))
    return tuple(out)


__all__ = ['LIKELY_CAUSES', 'MISFIT_LEVEL', 'FilterStatistics', 'Misfit', 'NoiseFloor',
           'filter_statistics', 'friction_noise', 'misfit_tests', 'noise_floor']
