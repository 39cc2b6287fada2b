"""Identify the robot's inertial and friction parameters from a recorded run (no ROS).

The model in Lagrange form is linear in the parameters pi and needs no acceleration
(regressor.lagrange_columns):

    F = d/dt [P(q, qd) pi] + R(q, qd) pi,   P pi = M(q) qd,  R pi = -dT/dq + G(q) + friction.

A zero-phase low-pass filter L (Butterworth, run forwards and backwards by scipy's
``sosfiltfilt``) applied to both sides keeps it exact, since L commutes with d/dt:

    L[F] = (d/dt L[P] + L[R]) pi = Phi pi.

So the accelerations come from the logged velocities, filtered without phase lag and
differentiated (fourth-order central differences), weighted by M(q): d/dt L[M(q) qd]. Why
not the filtered qdd in the plain model Y(q, L[qd], d/dt L[qd]): at each velocity reversal
Coulomb friction makes qdd jump while the drive force does not; the filter smears the jump
in qdd only, and on the closed-loop simulation of the tests that biased base parameters by
up to 25 % with exact data (bench/ and doc/identification.md). Filtering both sides of the
equation treats the effort and the model alike.

Steps: :func:`segments` (gap-free pieces on a uniform grid, unfiltered columns),
:func:`prepare` (the filtered equations, filter start-up trimmed), :func:`fit` (weighted
least squares of the base parameters), `physical.physical_parameters` (a complete, physical
pi), :func:`identify` (all of it, with the filter's bias check: a refit at twice the
cut-off), :func:`write_params_file`.
"""

import dataclasses
import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
import scipy.signal
import yaml

from isoglide_ros.errors import IdentificationError, WorkspaceError
from isoglide_ros.identification.gravity import GravityFit, fit_with_gravity
from isoglide_ros.identification.noise import (
    FilterStatistics, Misfit, NoiseFloor, filter_statistics, friction_noise, misfit_tests,
    noise_floor)
from isoglide_ros.identification.physical_parameters import (
    minimum_change, params_from_barycentric, physical_parameters, scales)
from isoglide_ros.identification.regressor import (
    PARAMETER_NAMES, BaseParameters, barycentric, base_parameters, gravity_columns,
    lagrange_columns, regressor)
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.params import RobotParams, deep_merge, parameter_specs
from isoglide_ros.model.types import FloatArray

if TYPE_CHECKING:
    from isoglide_ros.identification.validation import Validation

CUTOFF = 10.0            # Hz: the default cut-off of the filter (-6 dB after two passes)
FILTER_ORDER = 4         # Butterworth order of one pass
TRIM_CYCLES = 3.0        # dropped at each end of a segment: TRIM_CYCLES / cutoff [s]
GAP_FACTOR = 5.0         # a step longer than GAP_FACTOR sampling periods cuts the run
JITTER = 1e-3            # relative step variation beyond which samples are interpolated
MIN_SAMPLES = 200        # samples, before and after trimming, at least
MIN_SPEED = 1e-3         # m/s: the fastest axis must move at least this fast
MAX_CONDITION = 1e4      # beyond it the data identify nothing reliably: an error
WARN_CONDITION = 200.0   # beyond it a warning: poor excitation
WARN_RELATIVE_STD = 0.05  # a base parameter known worse than this (relative): a warning
WARN_BIAS_SIGMA = 1.0    # the refit at twice the cut-off moves a parameter more: a warning
BIAS_RESOLUTION = 1e-6   # relative: a smaller move is no bias (exact data have std ~ 1e-9)
CHECK_STATES = 2000      # states on which the written file's forces are checked
RATE_TOLERANCE = 0.01    # runs fitted together: sampling rates within 1 % of each other


class RecordedRun(Protocol):
    """The joint states of a run that an identification reads (io.bags.RunData is one).

    Attributes:
        t: sample times [s], (N,); q, qd, effort: (N, 3) [m, m/s, N], in the robot's joint
            order; source: where the data came from (for messages and reports).
        (optional) warnings: what reading it found (a recording cut short); they join the
            identification's warnings.
    """

    @property
    def t(self) -> FloatArray: ...
    @property
    def q(self) -> FloatArray: ...
    @property
    def qd(self) -> FloatArray: ...
    @property
    def effort(self) -> FloatArray: ...
    @property
    def source(self) -> str: ...


class Samples(NamedTuple):
    """The filtered equations of a run: L[effort] = Phi pi at every kept sample.

    Attributes:
        t: (N,) times [s]; q: (N, 3) measured positions [m]; qd: (N, 3) filtered velocities
            L[qd] [m/s]; qdd: (N, 3) their derivative [m/s^2] (for checks and plots).
        effort: (N, 3) filtered efforts L[effort] [N].
        Phi: (N, 3, 28) filtered regressor d/dt L[P] + L[R].
        rate: sampling rate [Hz]; cutoff [Hz], order: the filter; noise_gain: variance of
            white noise after the filter over before; trim: [s] dropped at each end of each
            segment; segments: gap-free pieces used; resampled: whether uneven stamps were
            interpolated onto a uniform grid.
        dof_fraction: the filtered noise's independent samples per sample
            (noise.FilterStatistics).
        gravity: (N, 3, 28, 3) the filtered gravity part of Phi per unit gravity along X0,
            Y0, Z0 (regressor.gravity_columns), or None (not computed).
        run: (N,) index of the run each sample comes from, or None (one run).
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    effort: FloatArray
    Phi: FloatArray
    rate: float
    cutoff: float
    order: int
    noise_gain: float
    trim: float
    segments: int
    resampled: bool
    dof_fraction: float = 1.0
    gravity: FloatArray | None = None
    run: np.ndarray | None = None


class Segment(NamedTuple):
    """A gap-free piece of a run on a uniform grid, with its unfiltered Lagrange columns
    (and the gravity part per unit gravity, (n, 3, 28, 3), if asked for)."""

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    effort: FloatArray
    momentum: FloatArray
    rest: FloatArray
    gravity: FloatArray | None = None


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

    @property
    def misfits(self) -> tuple[str, ...]:
        """The misfit warnings: axes of the fitted runs, and of the held-out runs, that the
        model does not explain."""
        return tuple(w for w in self.warnings if w.startswith(MISFIT_WARNING))


MISFIT_WARNING = 'the model does not explain'   # how noise.Misfit.warning begins


# --- 1. the samples -------------------------------------------------------------------------

def segments(nominal: RobotParams, run: RecordedRun, gravity: bool = False
             ) -> tuple[list[Segment], float, bool]:
    """The run cut at its gaps, each piece on a uniform grid, with its Lagrange columns.

    Samples are sorted by time (a repeated stamp keeps its first sample); a step longer
    than GAP_FACTOR times the median step cuts the run; within a piece, stamps that vary
    by more than JITTER of the step are interpolated (linearly) onto a uniform grid.

    Args:
        nominal: RobotParams (geometry, gravity, friction bands).
        run: a RecordedRun.
        gravity: also the gravity part of the columns per unit gravity (Segment.gravity).

    Returns:
        (list of Segment, sampling rate [Hz], whether samples were interpolated).

    Raises:
        IdentificationError: 'samples' (fewer than MIN_SAMPLES), 'data' (a state out of the
            nominal robot's workspace).
    """
    pieces, step = recorded_pieces(run)
    out, resampled = [], False
    for piece_t, values in pieces:
        if np.abs(np.diff(piece_t) - step).max() > JITTER * step:
            count = int(np.floor((piece_t[-1] - piece_t[0]) / step + 1e-9)) + 1
            grid = piece_t[0] + step * np.arange(count)
            values = [np.column_stack([np.interp(grid, piece_t, v[:, k]) for k in range(3)])
                      for v in values]
            piece_t, resampled = grid, True
        q, qd, effort = values
        try:
            momentum, rest = lagrange_columns(nominal, q, qd)
        except WorkspaceError as error:
            raise IdentificationError('data', f'{run.source}: a recorded state is not a pose '
                                      f'of the nominal robot: {error}') from None
        out.append(Segment(piece_t, q, qd, effort, momentum, rest,
                           gravity_columns(nominal, q) if gravity else None))
    return out, 1.0 / step, resampled


def recorded_pieces(run: RecordedRun) -> tuple[list[tuple[FloatArray, list[FloatArray]]], float]:
    """The run's samples as recorded, cut at its gaps: ([(t, [q, qd, effort])] of the pieces
    of at least 2 samples, the median step [s]). Sorted by time, a repeated stamp keeping
    its first sample; not interpolated (noise.noise_floor reads the efforts so). Samples
    whose efforts are all exactly 0 are left out (`unpowered`): drives switched off or
    braked (the simulator before its first command) deliver no force the model describes.

    Raises:
        IdentificationError: 'samples' (fewer than MIN_SAMPLES).
    """
    t = np.asarray(run.t, dtype=float)
    if len(t) < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {len(t)} samples, at least '
                                  f'{MIN_SAMPLES} needed')
    order = np.argsort(t, kind='stable')
    t = t[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    keep &= np.any(np.asarray(run.effort, dtype=float)[order] != 0.0, axis=1)
    if np.count_nonzero(keep) < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {np.count_nonzero(keep)} samples '
                                  f'with a drive force (the efforts of {unpowered(run)} are '
                                  f'all 0: drives off or braked), at least {MIN_SAMPLES} '
                                  'needed')
    signals = [np.asarray(a, dtype=float)[order][keep] for a in (run.q, run.qd, run.effort)]
    t = t[keep]
    step = float(np.median(np.diff(t)))
    breaks = np.flatnonzero(np.diff(t) > GAP_FACTOR * step) + 1
    return [(t[rows], [a[rows] for a in signals])
            for rows in np.split(np.arange(len(t)), breaks) if len(rows) >= 2], step


def unpowered(run: RecordedRun) -> int:
    """How many samples of the run have every effort exactly 0 (drives off or braked;
    recorded_pieces leaves them out)."""
    return int(np.count_nonzero(~np.any(np.asarray(run.effort, dtype=float) != 0.0, axis=1)))


def reading_notes(run: RecordedRun) -> list[str]:
    """What the identification must say about a run before its numbers: what reading it
    found (a recording cut short), samples left out as unpowered."""
    notes = list(getattr(run, 'warnings', ()))
    count = unpowered(run)
    if count:
        notes.append(f'{run.source}: {count} samples with every effort exactly 0 left out '
                     '(drives off or braked, as before a first command: no drive force)')
    return notes


def prepare(nominal: RobotParams, run: RecordedRun, cutoff: float = CUTOFF,
            order: int = FILTER_ORDER,
            pieces: tuple[list[Segment], float, bool] | None = None) -> Samples:
    """The filtered equations of a run (see the module docstring and Samples).

    Args:
        nominal: RobotParams (geometry, gravity, friction bands).
        run: a RecordedRun (io.bags.RunData).
        cutoff: the low-pass cut-off [Hz] (-6 dB after the two passes), below half the
            sampling rate.
        order: the Butterworth order of one pass.
        pieces: what segments(nominal, run) returns, if already computed.

    Returns:
        Samples.

    Raises:
        IdentificationError: 'samples' (too few samples left, a cut-off at or beyond half
            the sampling rate), 'data' (see segments).
    """
    parts, rate, resampled = pieces or segments(nominal, run)
    if not 0 < cutoff < 0.5 * rate:
        raise IdentificationError('samples', f'cut-off {cutoff} Hz: must be below half the '
                                  f'sampling rate ({rate:.6g} Hz)')
    sos = scipy.signal.butter(order, cutoff, fs=rate, output='sos')
    trim = TRIM_CYCLES / cutoff
    margin = int(math.ceil(trim * rate)) + 2
    step = 1.0 / rate
    out = []
    gravity = bool(parts) and parts[0].gravity is not None
    for piece in parts:
        n = len(piece.t)
        if n <= 2 * margin + 10:
            continue

        def low_pass(x: FloatArray, n: int = n) -> FloatArray:
            return scipy.signal.sosfiltfilt(sos, x.reshape(n, -1), axis=0).reshape(x.shape)

        qd = low_pass(piece.qd)
        momentum = low_pass(piece.momentum)
        Phi = _derivative(momentum.reshape(n, -1), step).reshape(momentum.shape)
        Phi += low_pass(piece.rest)
        kept = slice(margin, n - margin)
        columns = [piece.t[kept], piece.q[kept], qd[kept], _derivative(qd, step)[kept],
                   low_pass(piece.effort)[kept], Phi[kept]]
        if gravity and piece.gravity is not None:
            columns.append(low_pass(piece.gravity)[kept])
        out.append(columns)
    total = sum(len(p[0]) for p in out)
    if total < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {total} samples left after '
                                  f'trimming {trim:.3g} s of filter start-up at each end of '
                                  f'{len(parts)} segment(s), at least {MIN_SAMPLES} needed')
    t, q, qd, qdd, effort, Phi, *G = (np.concatenate(a) for a in zip(*out))
    statistics = filter_statistics(sos, rate)
    return Samples(t, q, qd, qdd, effort, Phi, rate, float(cutoff), int(order),
                   statistics.gain, trim, len(out), resampled, statistics.dof_fraction,
                   G[0] if G else None)


def combine(samples: Sequence[Samples], sources: Sequence[str]) -> Samples:
    """The samples of several runs as one Samples (`run` the index of each sample's run).

    Raises:
        IdentificationError: 'samples': the runs' sampling rates differ by more than
            RATE_TOLERANCE (the filter's statistics would differ between them).
    """
    first = samples[0]
    for other, source in zip(samples[1:], sources[1:]):
        if abs(other.rate - first.rate) > RATE_TOLERANCE * first.rate:
            raise IdentificationError('samples', f'{source}: sampled at {other.rate:.6g} Hz, '
                                      f'{sources[0]} at {first.rate:.6g} Hz: runs fitted '
                                      f'together must share their sampling rate (within '
                                      f'{RATE_TOLERANCE:.0%})')
    run = np.concatenate([np.full(len(s.t), k) for k, s in enumerate(samples)])
    if len(samples) == 1:
        return first._replace(run=run)
    t, q, qd, qdd, effort, Phi = (np.concatenate([getattr(s, name) for s in samples])
                                  for name in ('t', 'q', 'qd', 'qdd', 'effort', 'Phi'))
    gravity = (np.concatenate([s.gravity for s in samples if s.gravity is not None])
               if first.gravity is not None else None)
    return first._replace(t=t, q=q, qd=qd, qdd=qdd, effort=effort, Phi=Phi,
                          segments=sum(s.segments for s in samples),
                          resampled=any(s.resampled for s in samples), gravity=gravity,
                          run=run)


def at_gravity(samples: Samples, gravity: Sequence[float], nominal: Sequence[float]
               ) -> FloatArray:
    """Phi of `samples` (made at the `nominal` gravity) at another gravity vector."""
    dg = np.asarray(gravity, dtype=float) - np.asarray(nominal, dtype=float)
    if not dg.any():
        return samples.Phi
    if samples.gravity is None:
        raise ValueError('samples without their gravity columns (segments(..., gravity=True))')
    Phi: FloatArray = samples.Phi + samples.gravity @ dg
    return Phi


def _derivative(x: FloatArray, step: float) -> FloatArray:
    """d/dt of uniformly sampled rows x (N, k): fourth-order central differences (error
    step^4 / 30 times the fifth derivative), first order at the two first and last rows."""
    out = np.empty_like(x)
    out[2:-2] = (x[:-4] - 8.0 * x[1:-3] + 8.0 * x[3:-1] - x[4:]) / (12.0 * step)
    out[:2] = (x[1:3] - x[0:2]) / step
    out[-2:] = (x[-2:] - x[-3:-1]) / step
    return out


# --- 2. the fit -------------------------------------------------------------------------------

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
        IdentificationError: 'samples' (too few), 'data' (a state out of the workspace),
            'excitation' (the robot does not move, or the condition number of the base
            regressor is beyond MAX_CONDITION).
    """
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
    result, residual, gravity = _fit_samples(samples, base, M, c, nominal, fit_gravity)
    if not result.condition <= MAX_CONDITION:
        raise IdentificationError('excitation', f'{"; ".join(sources)}: too little excitation: '
                                  f'the condition number of the base regressor is '
                                  f'{result.condition:.3g} (> {MAX_CONDITION:g}); record a '
                                  f'run of the excitation trajectory')
    pi, constraints = physical_parameters(nominal, base, result.theta, result.covariance)
    params = params_from_barycentric(nominal, pi)
    if gravity is not None:
        gx, gy, gz = (float(v) for v in gravity.gravity)
        params = dataclasses.replace(params, gravity=(gx, gy, gz))
    pi_file = barycentric(params)
    theta = base.B @ pi_file
    bias_cutoff, shift = math.nan, math.nan
    if bias_check:
        bias_cutoff = min(2.0 * cutoff, 0.45 * samples.rate)
        other = combine([prepare(nominal, run, bias_cutoff, order, p)
                         for run, p in zip(runs, pieces)], sources)
        refit, _, moved = _fit_samples(other, base, M, c, nominal, fit_gravity)
        resolution = np.maximum(result.std, BIAS_RESOLUTION * _sizes(result, base, nominal))
        shifts = np.abs(refit.theta - result.theta) / resolution
        if gravity is not None and moved is not None:
            shifts = np.append(shifts, np.abs(moved.angles - gravity.angles)
                               / np.maximum(gravity.std, 1e-12))
        shift = float(np.max(shifts))
    predicted = at_gravity(samples, params.gravity, nominal.gravity) @ pi_file
    predicted_nominal = samples.Phi @ barycentric(nominal)
    theta_nominal = base.B @ barycentric(nominal)
    floor, velocity, through_friction = recorded_noise(runs, params)
    misfit = misfit_tests(residual, floor, filter_statistics_of(samples),
                          len(result.theta) + (2 if gravity is not None else 0),
                          extra_variance=samples.noise_gain * through_friction)
    notes = [note for run in runs for note in reading_notes(run)]
    warnings = notes + _warnings(result, base, theta_nominal, constraints, shift, bias_cutoff,
                                 cutoff) + [m.warning() for m in misfit if m.failed]
    identification = Identification(
        params, nominal, base, theta_nominal, theta, result, samples,
        _rms(samples.effort - predicted_nominal), _rms(samples.effort - predicted),
        predicted_nominal, predicted, constraints, bias_cutoff, shift,
        _reproduction(params, M @ theta + c, samples), tuple(warnings), '; '.join(sources),
        floor, misfit, gravity, sources, velocity_noise=velocity)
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


def filter_statistics_of(samples: Samples) -> FilterStatistics:
    """The noise.FilterStatistics of the filter that made `samples`."""
    return FilterStatistics(samples.noise_gain, samples.dof_fraction)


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


def write_params_file(path: str | os.PathLike[str], params: RobotParams, comment: str = '',
                      nominal_path: str | os.PathLike[str] | None = None) -> None:
    """Write `params` as a complete parameter file of the package's schema: the robot under
    ``/**: ros__parameters:``, every parameter spelt out, readable by RobotParams.from_yaml
    and by every node.

    With `nominal_path`, its other keys under ``/**`` and its other sections are copied. A
    section that sets robot parameters for its node (``simulator_node:`` playing another
    robot) is written with that node's whole robot spelt out, as the nominal file made it:
    the identified ``/**`` does not leak into it, the node keeps its robot.

    Raises:
        ParameterError: such a section breaks the schema.
    """
    document: dict[str, Any] = {'/**': {'ros__parameters': _robot_tree(params)}}
    if nominal_path:
        with open(nominal_path, encoding='utf-8') as stream:
            nominal = yaml.safe_load(stream) or {}
        shared = (nominal.get('/**') or {}).get('ros__parameters') or {}
        robot_keys = {spec.name.split('.')[0] for spec in parameter_specs()}
        document['/**']['ros__parameters'].update(
            {k: v for k, v in shared.items() if k not in robot_keys})
        for name, section in nominal.items():
            if name == '/**':
                continue
            values = (section or {}).get('ros__parameters') if isinstance(section, dict) \
                else None
            if isinstance(values, dict) and robot_keys & set(values):
                own = RobotParams.from_dict(deep_merge(shared, values))
                values = {**{k: v for k, v in values.items() if k not in robot_keys},
                          **_robot_tree(own)}
                section = {**section, 'ros__parameters': values}
            document[name] = section
    header = ''.join(f'# {line}'.rstrip() + '\n' for line in comment.splitlines())
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(header)
        yaml.safe_dump(document, stream, sort_keys=False, default_flow_style=None, width=99)


def _robot_tree(params: RobotParams) -> dict[str, Any]:
    """Every robot parameter of `params` as the nested mapping of a parameter file."""
    robot: dict[str, Any] = {}
    for spec in parameter_specs():
        node = robot
        *sections, leaf = spec.name.split('.')
        for key in sections:
            node = node.setdefault(key, {})
        node[leaf] = spec.get(params)
    return robot


__all__ = ['CUTOFF', 'FILTER_ORDER', 'MAX_CONDITION', 'MIN_SAMPLES', 'MIN_SPEED',
           'MISFIT_WARNING', 'RATE_TOLERANCE', 'WARN_BIAS_SIGMA', 'WARN_CONDITION',
           'WARN_RELATIVE_STD', 'Fit', 'Identification', 'RecordedRun', 'Samples', 'Segment',
           'as_runs', 'at_gravity', 'combine', 'filter_statistics_of', 'fit', 'identify',
           'prepare', 'reading_notes', 'recorded_noise', 'recorded_pieces', 'relative_std',
           'segments', 'unpowered', 'write_params_file']
