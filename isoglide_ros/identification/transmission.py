"""The fit of a robot whose drives act through a transmission (no ROS; doc/drives.md).

joint_states then carries per axis the joint effort y = k T (ros2_control's
SimpleTransmission), model.transmission's

    y_j = k_j^2 J_j qdd_j + e_j F_j,   F_j = Y_j pi (the rigid-body and friction regressor),

e_j the screw's loss factor: 1 / efficiency while driving, back_efficiency while braking,
blended across qd_j = 0 over the friction band (model.transmission.loss_factors). With the
efficiencies from the file and the sign of F_j taken from a model's force estimate, y is
linear in (pi, J): every column of row j weighted by e_j (inside the filter:
samples.prepare's `screw`), and one column k_j^2 L[qdd_j] per axis for its rotor inertia.
The sign comes from the nominal file first, then from the refitted robot: REFITS refits.

What J does to the slider-mass base parameter A0j: J_j k_j^2 L[qdd_j] is, but for e_j, the
qdd_j column of A0j, so J k^2 adds to A0j's inertia. With e_j constant (a perfect screw:
both efficiencies 1) the two are one base parameter on the axes where gravity does not act
along the slider (separable_axes finds it on the data): the file's J is kept and A0j
absorbs any error of J k^2. Otherwise they separate through e changing between driving and
braking phases, and J is fitted with its standard deviation.
"""

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.identification.least_squares import Fit, fit
from isoglide_ros.identification.physical_parameters import physical_parameters
from isoglide_ros.identification.regressor import BaseParameters, barycentric
from isoglide_ros.identification.samples import (
    RecordedRun, Samples, ScrewModel, Segment, combine, prepare)
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import FloatArray

# Refits after the nominal file's: the first corrects e where the nominal force had the
# wrong sign (its error, J k^2 qdd for a J 30 % off, crosses zero elsewhere than the true
# force: ~900 samples x axes, moving parameters by 2-4 std on the tests' runs); the second
# starts from a force within the noise of the true one, where a wrong sign changes e F by
# at most 2 e_half |F - F_hat|: it moves them by < 0.05 std, a third by < 1e-4 std.
REFITS = 2
REST_BANDS = 3.0        # |qd| within a few friction bands: e is blended, the least certain
WEIGHT_FLOOR = 0.05     # no sample gets less weight: the fit keeps its degrees of freedom
SEPARATION = 1e-6       # sin of the angle between a rotor column and the others' span


class RotorFit(NamedTuple):
    """The rotor inertias of a transmission robot's fit.

    Attributes:
        nominal: (3,) the file's rotor inertia J per axis [kg*m^2, at the motor].
        inertia: (3,) the identified J: fit_through_screw's fit; in an Identification the
            J its file has (file_parameters: moved with the base parameters the file
            gets, the nominal file's where not separable).
        std: (3,) its standard deviation (0 on axes not separable).
        separable: per axis whether the data tell J from the slider-mass base parameter.
        k: (3,) motor angle per slider travel [rad/m]: J k^2 is the slider-side mass [kg].
        covariance: (r + s, r + s) of the base parameters and the s separable J's.
        sign_changes: samples x axes whose F sign (so e) the last refit changed.
    """

    nominal: FloatArray
    inertia: FloatArray
    std: FloatArray
    separable: tuple[bool, ...]
    k: FloatArray
    covariance: FloatArray
    sign_changes: int

    @property
    def masses(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(file's, identified, std) of the slider-side mass J k^2 [kg] per axis."""
        k2 = self.k ** 2
        return self.nominal * k2, self.inertia * k2, self.std * k2


class ScrewFit(NamedTuple):
    """fit_through_screw's result: the Fit of the base parameters (their block of the
    joint fit), the RotorFit, the samples of the last refit (e from the robot before it)
    and the weighted-down samples' weights (N, 3)."""

    fit: Fit
    rotor: RotorFit
    samples: Samples
    weights: FloatArray


def gear_constants(params: RobotParams) -> FloatArray:
    """(3,) k [rad/m] per axis. Raises ValueError for direct drives."""
    drives = params.transmissions
    if drives is None:
        raise ValueError('a robot without a transmission has no gear constant')
    return np.array([d.k for d in drives])


def rotor_inertias(params: RobotParams) -> FloatArray:
    """(3,) the file's rotor inertias J [kg*m^2]."""
    return np.array([arm.transmission.rotor_inertia for arm in params.arms])


def rotor_columns(params: RobotParams, qdd: FloatArray) -> FloatArray:
    """(N, 3, 3): k_j^2 qdd_j on row j, column j: the joint effort per unit rotor inertia."""
    out = np.zeros(qdd.shape + (3,))
    k2 = gear_constants(params) ** 2
    for j in range(3):
        out[:, j, j] = k2[j] * qdd[:, j]
    return out


def predicted_efforts(params: RobotParams, samples: Samples, pi: FloatArray | None = None,
                      inertia: FloatArray | None = None) -> FloatArray:
    """(N, 3) the filtered joint efforts k T = e F + J k^2 qdd [N] of `params` (or of its
    transmission with parameters pi (28,) and rotor inertias `inertia` (3,)) on samples
    prepared with the same e (screw=ScrewModel(params, pi))."""
    pi = barycentric(params) if pi is None else pi
    inertia = rotor_inertias(params) if inertia is None else inertia
    out: FloatArray = samples.Phi @ pi + rotor_columns(params, samples.qdd) @ inertia
    return out


def prepared(params: RobotParams, runs: list[RecordedRun],
             pieces: list[tuple[list[Segment], float, bool]], cutoff: float, order: int,
             nominal: RobotParams | None = None) -> Samples:
    """The runs' samples with e from `params`' own force (the columns of `nominal`'s
    geometry, default params')."""
    return combine([prepare(nominal or params, run, cutoff, order, p,
                            screw=ScrewModel.of(params)) for run, p in zip(runs, pieces)],
                   [run.source for run in runs])


def conditioned(mean: FloatArray, covariance: FloatArray, fixed: Sequence[int],
                values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(mean, covariance) of the other entries of a least-squares fit's estimate given the
    entries `fixed` held at `values`: the fit of the others with those held (the Gaussian
    conditional, through the precision matrix)."""
    fixed = list(fixed)
    others = [i for i in range(len(mean)) if i not in fixed]
    precision = np.linalg.inv(covariance)
    inner = precision[np.ix_(others, others)]
    shift = np.linalg.solve(inner, precision[np.ix_(others, fixed)]
                            @ (np.asarray(values) - mean[fixed]))
    return mean[others] - shift, np.linalg.inv(inner)


def file_parameters(nominal: RobotParams, base: BaseParameters, fitted: Fit,
                    rotor: RotorFit) -> tuple[FloatArray, str, FloatArray]:
    """(pi (28,), physical_parameters' note, J (3,)) for the identified file of a
    transmission robot, each consistent with the joint fit of (theta, J):

    - a fitted J <= 0 (the schema wants > 0) is written as the file's, and the base
      parameters are those fitted with it held there;
    - the base parameters go through physical_parameters (with their covariance given
      those J's: J and the slider-mass parameter are correlated, up to 0.99999 near a
      perfect screw);
    - the other separable J's are those fitted with the base parameters held where the
      file has them: a constraint that moves a slider mass moves its J with it (written
      unchanged, the file's forces were 29 N RMS off the fit's on a 0.999 / 0.998 screw).

    J is the file's on axes not separable (or, rarely, where the last step leaves it <= 0).
    """
    r = len(fitted.theta)
    separable = [int(j) for j in np.flatnonzero(rotor.separable)]
    mean = np.concatenate([fitted.theta, rotor.inertia[separable]])
    covariance = rotor.covariance
    bad = [i for i, j in enumerate(separable) if not rotor.inertia[j] > 0]
    if bad:
        mean, covariance = conditioned(mean, covariance, [r + i for i in bad],
                                       rotor.nominal[[separable[i] for i in bad]])
        separable = [j for i, j in enumerate(separable) if i not in bad]
    pi, note = physical_parameters(nominal, base, mean[:r], covariance[:r, :r])
    inertia = rotor.nominal.copy()
    if separable:
        inertia[separable] = conditioned(mean, covariance, range(r), base.B @ pi)[0]
    inertia = np.where(inertia > 0, inertia, rotor.nominal)
    return pi, note, inertia


def rotor_warnings(rotor: RotorFit, relative_std: float) -> list[str]:
    """What the identification must say about the rotor inertias: a fitted J <= 0, a J
    known worse than `relative_std` of the file's."""
    out = []
    for j, axis in enumerate(AXES):
        if not rotor.separable[j]:
            continue
        if not rotor.inertia[j] > 0:
            out.append(f'axis {axis}: the fitted rotor inertia {rotor.inertia[j]:.3g} kg*m^2 '
                       f'is not > 0: the file keeps {rotor.nominal[j]:.3g} kg*m^2, and its '
                       'forces differ from the fit (excite the axis with more acceleration '
                       'and braking)')
        size = max(abs(rotor.inertia[j]), rotor.nominal[j])
        if rotor.std[j] > relative_std * size:
            out.append(f'poorly identified: axis {axis} rotor inertia (relative std '
                       f'{rotor.std[j] / size:.2g}): the screw\'s losses barely change '
                       'between driving and braking, or the axis brakes too little')
    return out


def certainty(samples: Samples, params: RobotParams, scale: FloatArray) -> FloatArray:
    """(N, 3) the weights of the samples: low where e is uncertain.

    e switches with the sign of F, which a force estimate within its own error `scale`
    (3,) [N] of 0 may have wrong, and it is blended within a few friction bands of rest,
    where a real screw's losses are least known: the weight is tanh^2(|F| / scale) times
    tanh^2(|qd| / (REST_BANDS band)), at least WEIGHT_FLOOR, then scaled to RMS 1 per axis
    (the fit's noise estimate stays a per-sample noise).
    """
    assert samples.model_force is not None, 'samples prepared without a screw'
    w = (np.tanh(np.abs(samples.model_force) / np.maximum(scale, 1e-9)) ** 2
         * np.tanh(np.abs(samples.qd) / (REST_BANDS * band_of(params))) ** 2)
    w = np.maximum(w, WEIGHT_FLOOR)
    out: FloatArray = w / np.sqrt(np.mean(w ** 2, axis=0))
    return out


def screw_noise(params: RobotParams, samples: Samples, sigma: FloatArray) -> FloatArray:
    """(3,) the variance [N^2] per sample that velocity noise `sigma` (3,) [m/s] adds to the
    model's efforts through e's blend across rest, e_half |F| tanh(qd / band), F the
    samples' model force (linearized as noise.friction_noise does for Coulomb friction):
    the misfit test's share of it, beside the friction law's."""
    assert samples.model_force is not None, 'samples prepared without a screw'
    band = band_of(params)
    assert params.transmissions is not None
    half = np.array([d.half for d in params.transmissions])
    slope = half * np.abs(samples.model_force) / band * (1.0 - np.tanh(samples.qd / band) ** 2)
    out: FloatArray = np.mean(slope ** 2, axis=0) * np.nan_to_num(np.asarray(sigma)) ** 2
    return out


def band_of(params: RobotParams) -> FloatArray:
    """(3,) the friction velocity bands [m/s] (e's blend too)."""
    return np.asarray(params.friction_constants[2], dtype=float)


def separable_axes(Yb: FloatArray, rotor: FloatArray) -> tuple[bool, ...]:
    """Per axis whether its rotor column (rotor[..., j], (N, 3)) leaves the span of the
    base columns Yb (N, 3, r) by more than SEPARATION (sin of the angle, unit-norm
    columns): with e constant it lies in the slider-mass base parameter's column."""
    A = Yb.reshape(-1, Yb.shape[-1])
    A = A / np.linalg.norm(A, axis=0)
    q, _ = np.linalg.qr(A)
    out = []
    for j in range(3):
        column = rotor[..., j].reshape(-1)
        size = np.linalg.norm(column)
        if not size > 0:
            out.append(False)
            continue
        column = column / size
        out.append(bool(np.linalg.norm(column - q @ (q.T @ column)) > SEPARATION))
    return tuple(out)


def fit_through_screw(nominal: RobotParams, runs: list[RecordedRun],
                      pieces: list[tuple[list[Segment], float, bool]], cutoff: float,
                      order: int, base: BaseParameters, M: FloatArray, c: FloatArray
                      ) -> ScrewFit:
    """The weighted fit of the base parameters and the separable rotor inertias of a
    transmission robot: e from the nominal file's force, then REFITS refits with e from
    the robot fitted before (pi = M theta + c, the minimum change; its J where fitted).

    Args:
        nominal: RobotParams with a transmission; runs, pieces: the runs and their
            samples.segments; cutoff, order: the filter; base: BaseParameters; M, c:
            physical_parameters.minimum_change(nominal, base).
    """
    sources = [run.source for run in runs]
    columns = list(base.independent)
    r = len(columns)
    pi, inertia, signs, changes = barycentric(nominal), rotor_inertias(nominal), None, 0
    for _ in range(1 + REFITS):
        samples = combine([prepare(nominal, run, cutoff, order, p,
                                   screw=ScrewModel(nominal, pi))
                           for run, p in zip(runs, pieces)], sources)
        assert samples.model_force is not None
        rotor = rotor_columns(nominal, samples.qdd)
        Yb = samples.Phi[..., columns]
        separable = separable_axes(Yb, rotor)
        kept = [j for j in range(3) if separable[j]]
        known = [j for j in range(3) if not separable[j]]
        error = samples.effort - predicted_efforts(nominal, samples, pi, inertia)
        weights = certainty(samples, nominal, np.sqrt(np.mean(error ** 2, axis=0)))
        target = samples.effort - rotor[..., known] @ inertia[known]
        A = np.concatenate([Yb, rotor[..., kept]], axis=-1)
        joint = fit(A * weights[..., None], target * weights, samples.noise_gain)
        inertia = inertia.copy()
        inertia[kept] = joint.theta[r:]
        new_signs = samples.model_force < 0
        changes = 0 if signs is None else int(np.count_nonzero(new_signs != signs))
        signs = new_signs
        pi = M @ joint.theta[:r] + c      # the minimum change: the next e's force
    std = np.zeros(3)
    std[kept] = joint.std[r:]
    rotor_fit = RotorFit(rotor_inertias(nominal), inertia, std, separable,
                         gear_constants(nominal), joint.covariance, changes)
    base_fit = Fit(joint.theta[:r], joint.covariance[:r, :r], joint.sigma, joint.condition)
    return ScrewFit(base_fit, rotor_fit, samples, weights)


__all__ = ['REFITS', 'REST_BANDS', 'SEPARATION', 'WEIGHT_FLOOR', 'RotorFit', 'ScrewFit',
           'band_of', 'certainty', 'fit_through_screw', 'gear_constants', 'predicted_efforts',
           'prepared', 'rotor_columns', 'rotor_inertias', 'rotor_warnings', 'screw_noise',
           'separable_axes', 'conditioned', 'file_parameters']
