"""Identify the robot's inertial and friction parameters from recorded runs (no ROS).

The filtered equations L[effort] = Phi pi of each run (identification.samples: the model in
Lagrange form, both sides low-passed) are fitted by weighted least squares
(identification.least_squares), the base parameters turned into a complete, physical pi
(physical_parameters) and the identified robot checked: a refit at twice the cut-off (the
filter's bias), the noise floor and the misfit test (noise), held-out runs (validation).
A robot with a transmission has its efforts modelled as the drive's k T
(identification.transmission: the screw's losses and the rotor inertia).

Steps: samples.segments, samples.prepare, least_squares.fit, :func:`identify` (all of it),
params_file.write_params_file. The names of samples, least_squares and params_file that
were this module's are still importable from it.
"""

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from isoglide_ros.errors import IdentificationError, ParameterError
from isoglide_ros.identification.gravity import GravityFit, fit_with_gravity
from isoglide_ros.identification.least_squares import Fit, fit
from isoglide_ros.identification.noise import (
    Misfit, NoiseFloor, friction_noise, misfit_tests, noise_floor)
from isoglide_ros.identification.params_file import write_params_file
from isoglide_ros.identification.physical_parameters import (
    minimum_change, params_from_barycentric, physical_parameters, scales)
from isoglide_ros.identification.regressor import (
    PARAMETER_NAMES, BaseParameters, barycentric, base_parameters, regressor)
from isoglide_ros.identification.samples import (
    CUTOFF, FILTER_ORDER, MIN_SAMPLES, RATE_TOLERANCE, RecordedRun, Samples, Segment,
    at_gravity, combine, filter_statistics_of, prepare, reading_notes, recorded_pieces,
    segments, unpowered)
from isoglide_ros.identification.transmission import (
    RotorFit, file_parameters, fit_through_screw, predicted_efforts, prepared, rotor_warnings,
    screw_noise)
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.model.types import FloatArray

if TYPE_CHECKING:
    from isoglide_ros.identification.validation import Validation

MIN_SPEED = 1e-3         # m/s: the fastest axis must move at least this fast
MAX_CONDITION = 1e4      # beyond it the data identify nothing reliably: an error
WARN_CONDITION = 200.0   # beyond it a warning: poor excitation
WARN_RELATIVE_STD = 0.05  # a base parameter known worse than this (relative): a warning
WARN_BIAS_SIGMA = 1.0    # the refit at twice the cut-off moves a parameter more: a warning
BIAS_RESOLUTION = 1e-6   # relative: a smaller move is no bias (exact data have std ~ 1e-9)
CHECK_STATES = 2000      # states on which the written file's forces are checked


class Identification(NamedTuple):
    """What `identify` found.

    Attributes:
        params: the identified RobotParams; nominal: the nominal one.
        base: regressor.BaseParameters of the data.
        theta_nominal, theta: (r,) base parameters of the nominal and the identified robot
            (theta is the fit, or the fit under the constraints).
        fit: the unconstrained weighted Fit.
        samples: Samples.
        rms_nominal, rms_identified: (3,) RMS of L[effort] - Phi pi per axis [N].
        predicted_nominal, predicted_identified: (N, 3) Phi pi [N].
        constraints: '' or what the schema's rules changed (physical.physical_parameters).
        bias_cutoff: [Hz] of the refit; bias_shift: largest |theta(bias_cutoff) -
            theta(cutoff)| / max(std, BIAS_RESOLUTION |theta|).
        reproduction: largest |drive_forces(identified) - Y (M theta + c)| [N] over
            CHECK_STATES of the data (M, c: physical_parameters.minimum_change): the file's
            forces are the fitted ones.
        warnings: tuple of strings; source: where the runs came from ('; '-joined).
        noise: the NoiseFloor of the fitted runs (from their raw efforts, not the fit).
        misfit: per axis the noise.Misfit test of the fit's residual against it (and
            against what the velocity noise adds through the friction law).
        gravity: the GravityFit (fit_gravity), else None.
        sources: each fitted run's source, in the order of samples.run.
        validations: a validation.Validation per held-out run.
        velocity_noise: the NoiseFloor of the fitted runs' velocities [m/s].
        rotor: for a robot with a transmission the transmission.RotorFit (the efforts are
            k T, the samples' Phi weighted by the identified file's loss factor e, the
            predicted forces k T too), else None.
    """

    params: RobotParams
    nominal: RobotParams
    base: BaseParameters
    theta_nominal: FloatArray
    theta: FloatArray
    fit: Fit
    samples: Samples
    rms_nominal: FloatArray
    rms_identified: FloatArray
    predicted_nominal: FloatArray
    predicted_identified: FloatArray
    constraints: str
    bias_cutoff: float
    bias_shift: float
    reproduction: float
    warnings: tuple[str, ...]
    source: str
    noise: NoiseFloor | None = None
    misfit: tuple[Misfit, ...] = ()
    gravity: GravityFit | None = None
    sources: tuple[str, ...] = ()
    validations: tuple['Validation', ...] = ()
    velocity_noise: NoiseFloor | None = None
    rotor: RotorFit | None = None

    @property
    def misfits(self) -> tuple[str, ...]:
        """The misfit warnings: axes of the fitted runs, and of the held-out runs, that the
        model does not explain."""
        return tuple(w for w in self.warnings if w.startswith(MISFIT_WARNING))


MISFIT_WARNING = 'the model does not explain'   # how noise.Misfit.warning begins

# --- 3. all of it ------------------------------------------------------------------------------

def identify(nominal: RobotParams, runs: RecordedRun | Sequence[RecordedRun],
             cutoff: float = CUTOFF, order: int = FILTER_ORDER, bias_check: bool = True,
             fit_gravity: bool = False, held_out: Sequence[RecordedRun] = ()
             ) -> Identification:
    """Identify the base parameters from one run or several fitted together, build the
    identified robot, and check it on held-out runs.

    Args:
        nominal: RobotParams of the nominal parameter file: the geometry, the friction
            velocity bands and whatever the data cannot identify come from it.
        runs: a RecordedRun (io.bags.RunData), or several (their sampling rates within
            RATE_TOLERANCE of each other).
        cutoff, order: the filter (see prepare).
        bias_check: refit with twice the cut-off (at most 0.45 times the sampling rate) and
            report how far the base parameters move, in standard deviations.
        fit_gravity: fit the gravity direction too (identification.gravity); the identified
            robot gets the rotated gravity vector.
        held_out: runs to validate the identified file on (validation.validate).

    Returns:
        Identification.

    Raises:
        ParameterError: fit_gravity with a transmission in the nominal file.
        IdentificationError: 'samples' (too few), 'data' (a state out of the workspace),
            'excitation' (the robot does not move, or the condition number of the base
            regressor is beyond MAX_CONDITION).
    """
    if fit_gravity and nominal.transmissions is not None:   # refused before the work
        raise ParameterError('the nominal file has a transmission: --fit-gravity on such a '
                             'robot is not supported (the loss-weighted gravity columns are '
                             'not built): fit without it')
    runs = as_runs(runs)
    sources = tuple(run.source for run in runs)
    pieces = [segments(nominal, run, fit_gravity) for run in runs]
    samples = combine([prepare(nominal, run, cutoff, order, p)
                       for run, p in zip(runs, pieces)], sources)
    peak = np.abs(samples.qd).max(0)
    if not peak.max() >= MIN_SPEED:
        raise IdentificationError('excitation', f'{"; ".join(sources)}: the robot does not '
                                  f'move (peak |qd| {peak.max():.3g} m/s < {MIN_SPEED} m/s)')
    base = base_parameters(samples.Phi)
    M, c = minimum_change(nominal, base)
    screw = nominal.transmissions is not None
    rotor: RotorFit | None = None
    if screw:
        through = fit_through_screw(nominal, runs, pieces, cutoff, order, base, M, c)
        result, rotor, gravity = through.fit, through.rotor, None
    else:
        result, residual, gravity = _fit_samples(samples, base, M, c, nominal, fit_gravity)
    if not result.condition <= MAX_CONDITION:
        raise IdentificationError('excitation', f'{"; ".join(sources)}: too little excitation: '
                                  f'the condition number of the base regressor is '
                                  f'{result.condition:.3g} (> {MAX_CONDITION:g}); record a '
                                  f'run of the excitation trajectory')
    if rotor is not None:
        pi, constraints, inertia = file_parameters(nominal, base, result, rotor)
    else:
        pi, constraints = physical_parameters(nominal, base, result.theta, result.covariance)
    params = params_from_barycentric(nominal, pi)
    if gravity is not None:
        gx, gy, gz = (float(v) for v in gravity.gravity)
        params = dataclasses.replace(params, gravity=(gx, gy, gz))
    if rotor is not None:
        params = with_arms(params, transmission=[{'rotor_inertia': float(j)}
                                                 for j in inertia])
    pi_file = barycentric(params)
    theta = base.B @ pi_file
    bias_cutoff, shift = math.nan, math.nan
    if bias_check:
        bias_cutoff = min(2.0 * cutoff, 0.45 * samples.rate)
        resolution = np.maximum(result.std, BIAS_RESOLUTION * _sizes(result, base, nominal))
        if rotor is not None:
            again = fit_through_screw(nominal, runs, pieces, bias_cutoff, order, base, M, c)
            shifts = np.abs(again.fit.theta - result.theta) / resolution
            fitted = list(np.flatnonzero(rotor.separable))
            shifts = np.append(shifts, np.abs(again.rotor.inertia - rotor.inertia)[fitted]
                               / np.maximum(rotor.std[fitted], 1e-300))
        else:
            other = combine([prepare(nominal, run, bias_cutoff, order, p)
                             for run, p in zip(runs, pieces)], sources)
            refit, _, moved = _fit_samples(other, base, M, c, nominal, fit_gravity)
            shifts = np.abs(refit.theta - result.theta) / resolution
            if gravity is not None and moved is not None:
                shifts = np.append(shifts, np.abs(moved.angles - gravity.angles)
                                   / np.maximum(gravity.std, 1e-12))
        shift = float(np.max(shifts))
    if rotor is not None:      # each file's forces with its own e: k T as joint_states has it
        samples = prepared(params, runs, pieces, cutoff, order, nominal)
        predicted = predicted_efforts(params, samples)
        predicted_nominal = predicted_efforts(nominal, prepared(nominal, runs, pieces, cutoff,
                                                                order))
        residual = samples.effort - predicted
    else:
        predicted = at_gravity(samples, params.gravity, nominal.gravity) @ pi_file
        predicted_nominal = samples.Phi @ barycentric(nominal)
    theta_nominal = base.B @ barycentric(nominal)
    floor, velocity, through_friction = recorded_noise(runs, params)
    if rotor is not None:      # velocity noise through e's blend too
        through_friction = through_friction + screw_noise(params, samples, velocity.sigma)
    fitted_count = len(result.theta) + (2 if gravity is not None else 0) + (
        0 if rotor is None else sum(rotor.separable))
    misfit = misfit_tests(residual, floor, filter_statistics_of(samples), fitted_count,
                          extra_variance=samples.noise_gain * through_friction)
    notes = [note for run in runs for note in reading_notes(run)]
    warnings = notes + _warnings(result, base, theta_nominal, constraints, shift, bias_cutoff,
                                 cutoff) + [m.warning() for m in misfit if m.failed]
    if rotor is not None:
        warnings += rotor_warnings(rotor, WARN_RELATIVE_STD)
    identification = Identification(
        params, nominal, base, theta_nominal, theta, result, samples,
        _rms(samples.effort - predicted_nominal), _rms(samples.effort - predicted),
        predicted_nominal, predicted, constraints, bias_cutoff, shift,
        _reproduction(params, M @ theta + c, samples), tuple(warnings), '; '.join(sources),
        floor, misfit, gravity, sources, velocity_noise=velocity,
        rotor=None if rotor is None else rotor._replace(inertia=inertia))
    if not held_out:
        return identification
    from isoglide_ros.identification.validation import validate   # (it uses this module)
    validations = tuple(validate(identification, run) for run in held_out)
    return identification._replace(validations=validations, warnings=identification.warnings
                                   + tuple(w for v in validations for w in v.warnings))


def recorded_noise(runs: Sequence[RecordedRun], params: RobotParams
                   ) -> tuple[NoiseFloor, NoiseFloor, FloatArray]:
    """The noise of the runs' raw samples (noise.noise_floor): (of the efforts, of the
    velocities, the variance per sample [N^2] that the velocity noise adds through the
    friction law of `params`, noise.friction_noise)."""
    pieces = [piece for run in runs for piece in recorded_pieces(run)[0]]
    efforts = noise_floor([(t, values[2]) for t, values in pieces])
    velocities = noise_floor([(t, values[1]) for t, values in pieces])
    through_friction = friction_noise([values[1] for _, values in pieces], velocities.sigma,
                                      *params.friction_constants)
    return efforts, velocities, through_friction


def as_runs(runs: RecordedRun | Sequence[RecordedRun]) -> list[RecordedRun]:
    """One run, or several, as a list (a RunData is a tuple itself: told apart by its t)."""
    if hasattr(runs, 't'):
        return [runs]   # type: ignore[list-item]
    return list(runs)



def _fit_samples(samples: Samples, base: BaseParameters, M: FloatArray, c: FloatArray,
                 nominal: RobotParams, fit_gravity: bool
                 ) -> tuple[Fit, FloatArray, GravityFit | None]:
    """(the Fit of the base parameters, the residual (N, 3) [N], the GravityFit or None)."""
    columns = list(base.independent)
    if not fit_gravity:
        result = fit(samples.Phi[..., columns], samples.effort, samples.noise_gain)
        return result, samples.effort - samples.Phi[..., columns] @ result.theta, None
    assert samples.gravity is not None, 'samples prepared without their gravity columns'
    solution = fit_with_gravity(samples.Phi, samples.gravity, samples.effort, M, c,
                                np.asarray(nominal.gravity, dtype=float),
                                lambda J, y: fit(J, y, samples.noise_gain))
    r = len(columns)
    step = solution.step
    result = Fit(solution.theta, step.covariance[:r, :r], step.sigma, step.condition)
    return result, solution.residual, solution.gravity


def _rms(residual: FloatArray) -> FloatArray:
    return np.sqrt(np.mean(residual ** 2, axis=0))


def _reproduction(params: RobotParams, pi: FloatArray, samples: Samples) -> float:
    """Largest |drive_forces(params) - Y pi| [N] on states of the data, pi = M theta + c the
    minimum-change parameters of the identified base parameters: the model code with the
    identified file gives the fitted forces."""
    rows = np.linspace(0, len(samples.t) - 1, min(CHECK_STATES, len(samples.t))).astype(int)
    q, qd, qdd = samples.q[rows], samples.qd[rows], samples.qdd[rows]
    return float(np.abs(drive_forces(params, q, qd, qdd) - regressor(params, q, qd, qdd) @ pi
                        ).max())


def relative_std(result: Fit, base: BaseParameters, theta_nominal: FloatArray) -> FloatArray:
    """std / max(|theta|, |theta_nominal|, floor) per base parameter (r,); the floor (the
    physical.FLOORS of its parameters) keeps a parameter that is 0 (no friction) from
    counting as unknown."""
    return result.std / _sizes(result, base, theta_nominal=theta_nominal)


def _sizes(result: Fit, base: BaseParameters, nominal: RobotParams | None = None,
           theta_nominal: FloatArray | None = None) -> FloatArray:
    """max(|theta|, |theta_nominal|, floor) per base parameter."""
    if theta_nominal is None:
        assert nominal is not None, 'the nominal robot or its base parameters'
        theta_nominal = base.B @ barycentric(nominal)
    floors = np.abs(base.B) @ scales(np.zeros(len(PARAMETER_NAMES)))
    return np.maximum.reduce([np.abs(result.theta), np.abs(theta_nominal), floors])


def _warnings(result: Fit, base: BaseParameters, theta_nominal: FloatArray, constraints: str,
              shift: float, bias_cutoff: float, cutoff: float) -> list[str]:
    out = []
    if result.condition > WARN_CONDITION:
        out.append(f'poor excitation: condition number {result.condition:.3g} > '
                   f'{WARN_CONDITION:g} (record a run of the excitation trajectory)')
    rel = relative_std(result, base, theta_nominal)
    for i in np.flatnonzero(rel > WARN_RELATIVE_STD):
        out.append(f'poorly identified: {base.names[i]} (relative std {rel[i]:.2g})')
    if shift > WARN_BIAS_SIGMA:
        out.append(f'the filter may bias the fit: the refit at {bias_cutoff:g} Hz moves a '
                   f'base parameter by {shift:.2f} std (cut-off {cutoff:g} Hz)')
    if constraints:
        out.append(f'constraints: {constraints}')
    return out



__all__ = ['CUTOFF', 'FILTER_ORDER', 'MAX_CONDITION', 'MIN_SAMPLES', 'MIN_SPEED',
           'MISFIT_WARNING', 'RATE_TOLERANCE', 'WARN_BIAS_SIGMA', 'WARN_CONDITION',
           'WARN_RELATIVE_STD', 'Fit', 'Identification', 'RecordedRun', 'Samples', 'Segment',
           'as_runs', 'at_gravity', 'combine', 'filter_statistics_of', 'fit', 'identify',
           'prepare', 'reading_notes', 'recorded_noise', 'recorded_pieces', 'relative_std',
           'segments', 'unpowered', 'write_params_file']
