"""The identified file checked on a run it was not fitted to (held-out validation, no ROS).

A run held out of the fit is filtered as the fitted ones were (`fit.prepare`, the same
cut-off and order); per axis the errors L[effort] - Phi pi of the nominal and of the
identified parameter file are its force errors in the fitted band, their RMS and their
largest magnitude reported. What a perfect file leaves is the noise there: the run's own
noise floor (noise.noise_floor, from its raw efforts), plus what the identified parameters'
uncertainty adds (mean of phi Cov phi^T over the run, phi the rows of the base regressor),
and the misfit test (noise.misfit_tests, no parameter taken from these data) says whether
the identified file explains the run to that floor (with the velocity noise's share through
the friction law, as for the fitted runs). A robot with a transmission is compared in k T,
each file with its own loss factor e and rotor inertia (identification.transmission).
"""

from typing import NamedTuple

import numpy as np

from isoglide_ros.identification.fit import (
    Identification, RecordedRun, at_gravity, filter_statistics_of, prepare, reading_notes,
    recorded_noise, segments)
from isoglide_ros.identification.noise import Misfit, NoiseFloor, misfit_tests
from isoglide_ros.identification.physical_parameters import minimum_change
from isoglide_ros.identification.regressor import barycentric
from isoglide_ros.identification.transmission import (
    predicted_efforts, prepared, rotor_columns, screw_noise)
from isoglide_ros.model.types import FloatArray


class Validation(NamedTuple):
    """The nominal and the identified file on a held-out run.

    Attributes:
        source: where the run came from.
        t: (N,) times of the samples compared [s] (each segment's filter start-up trimmed).
        effort: (N, 3) filtered measured efforts [N].
        predicted_nominal, predicted_identified: (N, 3) the files' filtered forces [N].
        rms_nominal, rms_identified: (3,) RMS force error per axis [N].
        worst_nominal, worst_identified: (3,) largest |force error| per axis [N].
        noise: the run's NoiseFloor.
        misfit: per axis the misfit test of the identified file's error.
        warnings: what reading the run found, and the failed misfit tests.
    """

    source: str
    t: FloatArray
    effort: FloatArray
    predicted_nominal: FloatArray
    predicted_identified: FloatArray
    rms_nominal: FloatArray
    rms_identified: FloatArray
    worst_nominal: FloatArray
    worst_identified: FloatArray
    noise: NoiseFloor
    misfit: tuple[Misfit, ...]
    warnings: tuple[str, ...]


def validate(result: Identification, run: RecordedRun) -> Validation:
    """The nominal and the identified file of `result` on the held-out `run`.

    Raises:
        IdentificationError: as fit.prepare ('samples', 'data').
    """
    nominal, params = result.nominal, result.params
    tilted = tuple(params.gravity) != tuple(nominal.gravity)
    s = result.samples
    pieces = segments(nominal, run, tilted)
    if result.rotor is None:
        samples = prepare(nominal, run, s.cutoff, s.order, pieces)
        Phi = at_gravity(samples, params.gravity, nominal.gravity)
        identified: FloatArray = Phi @ barycentric(params)
        predicted_nominal: FloatArray = samples.Phi @ barycentric(nominal)
    else:       # each file's k T with its own loss factor e (identification.transmission)
        samples = prepared(params, [run], [pieces], s.cutoff, s.order, nominal)
        Phi = samples.Phi
        identified = predicted_efforts(params, samples)
        predicted_nominal = predicted_efforts(nominal, prepared(nominal, [run], [pieces],
                                                                s.cutoff, s.order))
    M, _ = minimum_change(nominal, result.base)
    rows = Phi @ M                                    # d forces / d theta, (N, 3, r)
    covariance = result.fit.covariance
    if result.rotor is not None:                      # and d forces / d J of the fitted J
        fitted = list(np.flatnonzero(result.rotor.separable))
        rows = np.concatenate([rows, rotor_columns(nominal, samples.qdd)[..., fitted]], -1)
        covariance = result.rotor.covariance
    spread = np.einsum('njk,kl,njl->j', rows, covariance, rows) / len(rows)
    floor, velocity, through_friction = recorded_noise([run], params)
    if result.rotor is not None:
        through_friction = through_friction + screw_noise(params, samples, velocity.sigma)
    error = samples.effort - identified
    misfit = misfit_tests(error, floor, filter_statistics_of(samples), 0,
                          extra_variance=spread + samples.noise_gain * through_friction)
    where = f' on held-out run {run.source}'
    warnings = tuple(reading_notes(run)) + tuple(m.warning(where) for m in misfit if m.failed)
    nominal_error = samples.effort - predicted_nominal
    return Validation(run.source, samples.t, samples.effort, predicted_nominal, identified,
                      _rms(nominal_error), _rms(error), np.abs(nominal_error).max(axis=0),
                      np.abs(error).max(axis=0), floor, misfit, warnings)


def _rms(error: FloatArray) -> FloatArray:
    return np.sqrt(np.mean(error ** 2, axis=0))


__all__ = ['Validation', 'validate']
