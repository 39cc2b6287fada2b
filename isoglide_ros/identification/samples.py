"""The filtered equations of recorded runs: L[effort] = Phi pi at every kept sample (no ROS).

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
:func:`prepare` (the filtered equations, filter start-up trimmed), :func:`combine` (several
runs as one Samples). identification.fit fits them.
"""

import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np
import scipy.signal

from isoglide_ros.errors import IdentificationError, WorkspaceError
from isoglide_ros.identification.noise import FilterStatistics, filter_statistics
from isoglide_ros.identification.regressor import (
    barycentric, gravity_columns, lagrange_columns)
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.transmission import loss_factors
from isoglide_ros.model.types import FloatArray

CUTOFF = 10.0            # Hz: the default cut-off of the filter (-6 dB after two passes)
FILTER_ORDER = 4         # Butterworth order of one pass
TRIM_CYCLES = 3.0        # dropped at each end of a segment: TRIM_CYCLES / cutoff [s]
GAP_FACTOR = 5.0         # a step longer than GAP_FACTOR sampling periods cuts the run
JITTER = 1e-3            # relative step variation beyond which samples are interpolated
MIN_SAMPLES = 200        # samples, before and after trimming, at least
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
        loss: (N, 3) the screw's loss factor e that weights Phi (prepare's `screw`), or None
            (direct drives: Phi unweighted).
        model_force: (N, 3) the rigid-body force F of the `screw` robot whose sign chose e
            [N] (filtered), or None.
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
    loss: FloatArray | None = None
    model_force: FloatArray | None = None


class ScrewModel(NamedTuple):
    """What decides a transmission robot's loss factor e in prepare: `params` (its
    transmission), `pi` (28,) the rigid-body parameters whose force F gives e its sign."""

    params: RobotParams
    pi: FloatArray

    @classmethod
    def of(cls, params: RobotParams) -> 'ScrewModel':
        """The ScrewModel of a robot's own parameters."""
        return cls(params, barycentric(params))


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
            pieces: tuple[list[Segment], float, bool] | None = None,
            screw: 'ScrewModel | None' = None) -> Samples:
    """The filtered equations of a run (see the module docstring and Samples).

    Args:
        nominal: RobotParams (geometry, gravity, friction bands).
        run: a RecordedRun (io.bags.RunData).
        cutoff: the low-pass cut-off [Hz] (-6 dB after the two passes), below half the
            sampling rate.
        order: the Butterworth order of one pass.
        pieces: what segments(nominal, run) returns, if already computed.
        screw: for a robot with a transmission, the ScrewModel whose rigid-body force F
            decides the loss factor e = loss_factors(params, qd, F) per sample; Phi is
            then L[e (D[P] + R)] (D: d/dt): e multiplies the unfiltered equation, inside
            the filter, so an e that changes (driving to braking) is filtered as the effort
            is. Computed as e_mid Phi + L[(e - e_mid) (D[P] + R)], since D and L commute.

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
        if screw is not None:
            model_force = Phi @ screw.pi
            # e of the measured qd, not L[qd]: the screw switches with the slider's own
            # velocity, which the filter blurs at a reversal (on the vertical axis
            # 1e-5 m/s of it is 0.4 N of e_half |F| tanh(qd / band) under 250 N)
            factor = loss_factors(screw.params, piece.qd, model_force)
            # e = e_mid + (e - e_mid): the constant part on the filtered Lagrange form, only
            # the changing part through the unfiltered derivative; with e constant, Phi is
            # exactly e_mid times the unweighted one (the rotor's and the slider mass'
            # columns then coincide to rounding: transmission.separable_axes)
            middle = loss_factors(screw.params, np.zeros(3), np.ones(3))   # e at rest
            raw = _derivative(piece.momentum.reshape(n, -1), step).reshape(Phi.shape)
            Phi = middle[:, None] * Phi + low_pass((factor - middle)[..., None]
                                                   * (raw + piece.rest))
        columns = [piece.t[kept], piece.q[kept], qd[kept], _derivative(qd, step)[kept],
                   low_pass(piece.effort)[kept], Phi[kept]]
        if screw is not None:
            columns += [factor[kept], model_force[kept]]
        if gravity and piece.gravity is not None:
            columns.append(low_pass(piece.gravity)[kept])
        out.append(columns)
    total = sum(len(p[0]) for p in out)
    if total < MIN_SAMPLES:
        raise IdentificationError('samples', f'{run.source}: {total} samples left after '
                                  f'trimming {trim:.3g} s of filter start-up at each end of '
                                  f'{len(parts)} segment(s), at least {MIN_SAMPLES} needed')
    t, q, qd, qdd, effort, Phi, *extra = (np.concatenate(a) for a in zip(*out))
    loss: FloatArray | None = extra.pop(0) if screw is not None else None
    force: FloatArray | None = extra.pop(0) if screw is not None else None
    statistics = filter_statistics(sos, rate)
    return Samples(t, q, qd, qdd, effort, Phi, rate, float(cutoff), int(order),
                   statistics.gain, trim, len(out), resampled, statistics.dof_fraction,
                   extra[0] if extra else None, loss=loss, model_force=force)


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
    gravity, loss, force = (np.concatenate([getattr(s, name) for s in samples])
                            if getattr(first, name) is not None else None
                            for name in ('gravity', 'loss', 'model_force'))
    return first._replace(t=t, q=q, qd=qd, qdd=qdd, effort=effort, Phi=Phi,
                          segments=sum(s.segments for s in samples),
                          resampled=any(s.resampled for s in samples), gravity=gravity,
                          run=run, loss=loss, model_force=force)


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



def filter_statistics_of(samples: Samples) -> FilterStatistics:
    """The noise.FilterStatistics of the filter that made `samples`."""
    return FilterStatistics(samples.noise_gain, samples.dof_fraction)


__all__ = ['CUTOFF', 'FILTER_ORDER', 'GAP_FACTOR', 'JITTER', 'MIN_SAMPLES', 'RATE_TOLERANCE',
           'TRIM_CYCLES', 'RecordedRun', 'Samples', 'ScrewModel', 'Segment', 'at_gravity',
           'combine', 'filter_statistics_of', 'prepare', 'reading_notes', 'recorded_pieces',
           'segments', 'unpowered']
