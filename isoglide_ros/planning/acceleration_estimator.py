"""Joint accelerations reconstructed from a stream of stamped velocities (no ROS).

A sensor_msgs/JointState setpoint carries positions and velocities but no accelerations.
:class:`AccelerationEstimator` differentiates the velocities over the stamps with the
three-point backward difference for uneven spacing: the derivative at the newest stamp of
the parabola through the last three samples,

    qdd_2 = v_0 h2 / (h1 (h1 + h2)) - v_1 (h1 + h2) / (h1 h2) + v_2 (h1 + 2 h2) / (h2 (h1 + h2)),

with h1 = t_1 - t_0 and h2 = t_2 - t_1. It is exact while the velocity is quadratic in time,
i.e. in a constant-jerk phase (Ruckig's profiles are made of them), and second order
otherwise: the error is q''''(xi) h2 (h1 + h2) / 6. Across a jerk switch (a kink in qdd) the
two samples after the switch are off by at most |jerk change| h / 3 (uniform spacing h).

A stream is assumed to start at rest in acceleration (qdd = 0 at its first sample, as a
trajectory from standstill does):

- sample 1: qdd = 0;
- sample 2: the parabola through v_0 and v_1 with qdd(t_0) = 0, qdd = 2 (v_1 - v_0) / h;
- sample 3 on: the three-point backward difference.

Samples 1 and 2 are exact for a stream that starts at rest with constant jerk; a stream that
starts while accelerating is off by about its actual qdd on both. The history restarts on a
gap longer than `gap_timeout` or on a stamp older than the last one.

Stamps are integer nanoseconds (ROS time is ~1.7e9 s: as float seconds it would keep only
~0.2 us of resolution, which the 1 / h of the difference would amplify).
"""

import math
from collections.abc import Iterable

import numpy as np

from isoglide_ros.constants import NS_PER_S, S_PER_NS
from isoglide_ros.errors import StateError
from isoglide_ros.model.types import ArrayLike, FloatArray, IntArray

START_ASSUMED = 0    # Estimate.order: the first sample of a stream, qdd = 0 assumed
START_TWO_POINT = 1  # the second sample, with qdd = 0 at the first
THREE_POINT = 2      # the three-point backward difference


def three_point_weights(h1: float, h2: float) -> tuple[float, float, float]:
    """Weights (w0, w1, w2) [1/s] of v_0, v_1, v_2 in the three-point backward difference
    at t_2, for spacings h1 = t_1 - t_0 and h2 = t_2 - t_1 [s] (both > 0)."""
    s = h1 + h2
    return h2 / (h1 * s), -s / (h1 * h2), (h1 + 2.0 * h2) / (h2 * s)


class AccelerationEstimator:
    """qdd [m/s^2] of each joint from velocities [m/s] stamped in integer nanoseconds.

    Args:
        gap_timeout: longest spacing between two samples of one stream [s] (> 0, inf for
            never); a longer gap restarts the history.
        size: number of joints.
    """

    def __init__(self, gap_timeout: float, size: int = 3) -> None:
        if (isinstance(gap_timeout, bool) or not isinstance(gap_timeout, (int, float))
                or not gap_timeout > 0):
            raise StateError(f'gap_timeout: must be a number > 0 s, got {gap_timeout!r}')
        self.gap_timeout_ns = (math.inf if math.isinf(gap_timeout)
                               else round(gap_timeout * NS_PER_S))
        self.size = size
        self.restarts = 0   # history restarts after the first sample (gap or stamp backwards)
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next sample starts a stream."""
        self._stamps: list[int] = []
        self._velocities: list[list[float]] = []
        self._before: tuple[list[int], list[list[float]], int] | None = None

    def undo(self) -> None:
        """Take back the last update, as if its sample had never come (a sample refused
        after its acceleration was seen must not become history)."""
        if self._before is not None:
            self._stamps, self._velocities, self.restarts = self._before
            self._before = None

    @property
    def last_stamp(self) -> int | None:
        """Stamp of the newest sample [ns], or None at the start of a stream."""
        return self._stamps[-1] if self._stamps else None

    def update(self, stamp_ns: int, velocity: Iterable[float]) -> tuple[list[float], int]:
        """Add one sample and return the acceleration at its stamp.

        Args:
            stamp_ns: the sample's stamp [ns] (int).
            velocity: joint velocities [m/s], `size` finite numbers.

        Returns:
            (qdd, order): accelerations [m/s^2] as a list of floats, and how they were found
            (START_ASSUMED, START_TWO_POINT or THREE_POINT).

        Raises:
            StateError: the stamp repeats the last one (no time to differentiate over), or
                the velocity has the wrong size or is not finite. The history is unchanged.
        """
        values = [float(v) for v in velocity]
        if len(values) != self.size or not all(map(math.isfinite, values)):
            raise StateError(f'velocity: expected {self.size} finite numbers, got {values}')
        last = self.last_stamp
        before = (self._stamps[:], self._velocities[:], self.restarts)
        if last is not None:
            if stamp_ns == last:
                raise StateError(f'stamp {stamp_ns} ns repeats the last one: nothing to '
                                 'differentiate over')
            if stamp_ns < last or stamp_ns - last > self.gap_timeout_ns:
                self.restarts += 1
                self.reset()
        self._before = before
        stamps, velocities = self._stamps, self._velocities
        stamps.append(stamp_ns)
        velocities.append(values)
        if len(stamps) > 3:
            del stamps[0], velocities[0]
        if len(stamps) == 1:
            return [0.0] * self.size, START_ASSUMED
        if len(stamps) == 2:
            k = 2.0 * NS_PER_S / (stamps[1] - stamps[0])
            return [k * (b - a) for a, b in zip(*velocities)], START_TWO_POINT
        w0, w1, w2 = three_point_weights((stamps[1] - stamps[0]) * S_PER_NS,
                                         (stamps[2] - stamps[1]) * S_PER_NS)
        v0, v1, v2 = velocities
        return [w0 * a + w1 * b + w2 * c for a, b, c in zip(v0, v1, v2)], THREE_POINT


def differentiate(stamps_ns: ArrayLike, velocities: ArrayLike,
                  gap_timeout: float = math.inf) -> tuple[FloatArray, IntArray]:
    """Run an AccelerationEstimator over a whole stream (for tests and offline use).

    Args:
        stamps_ns: stamps [ns], shape (N,), integers.
        velocities: velocities [m/s], shape (N, size).
        gap_timeout: as for AccelerationEstimator [s]; inf never restarts on a gap.

    Returns:
        (qdd, orders): accelerations [m/s^2] of shape (N, size) and the order of each sample.
    """
    values = np.asarray(velocities, dtype=float)
    estimator = AccelerationEstimator(gap_timeout, values.shape[1])
    qdd = np.empty_like(values)
    orders = np.empty(len(values), dtype=int)
    for i, (stamp, velocity) in enumerate(zip(np.asarray(stamps_ns), values)):
        qdd[i], orders[i] = estimator.update(int(stamp), velocity)
    return qdd, orders


__all__ = ['START_ASSUMED', 'START_TWO_POINT', 'THREE_POINT', 'AccelerationEstimator',
           'differentiate', 'three_point_weights']
