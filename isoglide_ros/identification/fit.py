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

import math
import os
from typing import Any, NamedTuple, Protocol

import numpy as np
import scipy.signal
import yaml

from isoglide_ros.errors import IdentificationError, WorkspaceError
from isoglide_ros.identification.physical_parameters import (
    params_from_barycentric, physical_parameters, scales)
from isoglide_ros.identification.regressor import (
    PARAMETER_NAMES, BaseParameters, barycentric, base_parameters, lagrange_columns, regressor)
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.params import RobotParams, deep_merge, parameter_specs
from isoglide_ros.model.types import FloatArray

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


class RecordedRun(Protocol):
    """The joint states of a run that an identification reads (io.bags.RunData is one).

    Attributes:
        t: sample times [s], (N,); q, qd, effort: (N, 3) [m, m/s, N], in the robot's joint
            order; source: where the data came from (for messages and reports).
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


class Segment(NamedTuple):
    """A gap-free piece of a run on a uniform grid, with its unfiltered Lagrange columns."""

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    effort: FloatArray
    momentum: FloatArray
    rest: FloatArray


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
        reproduction: largest |drive_forces(identified) - Y_b theta| [N] over CHECK_STATES
            of the data: the file's forces are the fitted ones.
        warnings: tuple of strings; source: where the run came from.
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


# --- 1. the samples -------------------------------------------------------------------------

def segments(nominal: RobotParams, run: RecordedRun
             ) -> tuple[list[Segment], float, bool]:
    """The run cut at its gaps, each piece on a uniform grid, with its Lagrange columns.

    Samples are sorted by time (a repeated stamp keeps its first sample); a step longer
    than GAP_FACTOR times the median step cuts the run; within a piece, stamps that vary
    by more than JITTER of the step are interpolated (linearly) onto a uniform grid.

    Returns:
        (list of Segment, sampling rate [Hz], whether samples were interpolated).

    Raises:
        IdentificationError: 'samples' (fewer than MIN_SAMPLES), 'data' (a state out of the
            nominal robot's workspace).
    """
    t = np.asarray(run.t, dtype=float)
    if len(t) < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {len(t)} samples, at least '
                                  f'{MIN_SAMPLES} needed')
    order = np.argsort(t, kind='stable')
    t = t[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    signals = [np.asarray(a, dtype=float)[order][keep] for a in (run.q, run.qd, run.effort)]
    t = t[keep]
    step = float(np.median(np.diff(t)))
    breaks = np.flatnonzero(np.diff(t) > GAP_FACTOR * step) + 1
    out, resampled = [], False
    for rows in np.split(np.arange(len(t)), breaks):
        if len(rows) < 2:
            continue
        piece_t = t[rows]
        values = [a[rows] for a in signals]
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
        out.append(Segment(piece_t, q, qd, effort, momentum, rest))
    return out, 1.0 / step, resampled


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
        out.append((piece.t[kept], piece.q[kept], qd[kept], _derivative(qd, step)[kept],
                    low_pass(piece.effort)[kept], Phi[kept]))
    total = sum(len(p[0]) for p in out)
    if total < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {total} samples left after '
                                  f'trimming {trim:.3g} s of filter start-up at each end of '
                                  f'{len(parts)} segment(s), at least {MIN_SAMPLES} needed')
    t, q, qd, qdd, effort, Phi = (np.concatenate(a) for a in zip(*out))
    return Samples(t, q, qd, qdd, effort, Phi, rate, float(cutoff), int(order),
                   _noise_gain(sos, rate), trim, len(out), resampled)


def _noise_gain(sos: FloatArray, rate: float) -> float:
    """Variance of white noise after sosfiltfilt over its variance before: the mean of
    |H|^4 over [0, rate / 2]."""
    _, response = scipy.signal.sosfreqz(sos, worN=16384, fs=rate)
    return float(np.mean(np.abs(response) ** 4))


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

def identify(nominal: RobotParams, run: RecordedRun, cutoff: float = CUTOFF,
             order: int = FILTER_ORDER, bias_check: bool = True) -> Identification:
    """Identify the base parameters from a run and build the identified robot.

    Args:
        nominal: RobotParams of the nominal parameter file: the geometry, the friction
            velocity bands and whatever the data cannot identify come from it.
        run: a RecordedRun (io.bags.RunData).
        cutoff, order: the filter (see prepare).
        bias_check: refit with twice the cut-off (at most 0.45 times the sampling rate) and
            report how far the base parameters move, in standard deviations.

    Returns:
        Identification.

    Raises:
        IdentificationError: 'samples' (too few), 'data' (a state out of the workspace),
            'excitation' (the robot does not move, or the condition number of the base
            regressor is beyond MAX_CONDITION).
    """
    pieces = segments(nominal, run)
    samples = prepare(nominal, run, cutoff, order, pieces)
    peak = np.abs(samples.qd).max(0)
    if not peak.max() >= MIN_SPEED:
        raise IdentificationError('excitation', f'{run.source}: the robot does not move '
                                  f'(peak |qd| {peak.max():.3g} m/s < {MIN_SPEED} m/s)')
    base = base_parameters(samples.Phi)
    columns = list(base.independent)
    result = fit(samples.Phi[..., columns], samples.effort, samples.noise_gain)
    if not result.condition <= MAX_CONDITION:
        raise IdentificationError('excitation', f'{run.source}: too little excitation: the '
                                  f'condition number of the base regressor is '
                                  f'{result.condition:.3g} (> {MAX_CONDITION:g}); record a '
                                  f'run of the excitation trajectory')
    pi, constraints = physical_parameters(nominal, base, result.theta, result.covariance)
    params = params_from_barycentric(nominal, pi)
    pi_file = barycentric(params)
    theta = base.B @ pi_file
    bias_cutoff, shift = math.nan, math.nan
    if bias_check:
        bias_cutoff = min(2.0 * cutoff, 0.45 * samples.rate)
        other = prepare(nominal, run, bias_cutoff, order, pieces)
        refit = fit(other.Phi[..., columns], other.effort, other.noise_gain)
        resolution = np.maximum(result.std, BIAS_RESOLUTION * _sizes(result, base, nominal))
        shift = float(np.max(np.abs(refit.theta - result.theta) / resolution))
    predicted = samples.Phi @ pi_file
    predicted_nominal = samples.Phi @ barycentric(nominal)
    theta_nominal = base.B @ barycentric(nominal)
    return Identification(
        params, nominal, base, theta_nominal, theta, result, samples,
        _rms(samples.effort - predicted_nominal), _rms(samples.effort - predicted),
        predicted_nominal, predicted, constraints, bias_cutoff, shift,
        _reproduction(params, base, theta, samples),
        tuple(_warnings(result, base, theta_nominal, constraints, shift, bias_cutoff, cutoff)),
        run.source)


def _rms(residual: FloatArray) -> FloatArray:
    return np.sqrt(np.mean(residual ** 2, axis=0))


def _reproduction(params: RobotParams, base: BaseParameters, theta: FloatArray,
                  samples: Samples) -> float:
    """Largest |drive_forces(params) - Y_b theta| [N] on states of the data: the model code
    with the identified parameters gives the fitted forces."""
    rows = np.linspace(0, len(samples.t) - 1, min(CHECK_STATES, len(samples.t))).astype(int)
    q, qd, qdd = samples.q[rows], samples.qd[rows], samples.qdd[rows]
    Yb = regressor(params, q, qd, qdd)[..., list(base.independent)]
    return float(np.abs(drive_forces(params, q, qd, qdd) - Yb @ theta).max())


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
           'WARN_BIAS_SIGMA', 'WARN_CONDITION', 'WARN_RELATIVE_STD', 'Fit', 'Identification',
           'RecordedRun', 'Samples', 'Segment', 'fit', 'identify', 'prepare', 'relative_std',
           'segments', 'write_params_file']
