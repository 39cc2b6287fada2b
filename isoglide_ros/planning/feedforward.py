"""What a drive gets for a state: the model's force, within the drive's ratings (no ROS).

The one code path from a state to a drive command, shared by the dynamics node (setpoint
streams and whole trajectories), the trajectory node's own feedforward and the checks of a
move before it is accepted:

- MODEL_TERMS, which forces: ``full`` (drive_forces: rigid body plus friction),
  ``rigid_body`` (inverse_dynamics) or ``gravity_only`` (gravity_forces: static holding).
- Implausible states: a setpoint whose force, by the model, is more than
  IMPLAUSIBLE_FACTOR times a drive's rating is one no real stream can have (a stamp glitch,
  wrong units); it gets no force. Between the rating and that, the force is clipped.
- :func:`state_command` for one state on Python floats (a stream's hot path): the efforts
  saturated at the drives' ratings, and which axes were saturated.
- :func:`check_drive_limits` and :func:`check_move` for batches and whole moves: the first
  sample over a rating, refused as a whole.

With a transmission (model.transmission, doc/drives.md) the effort is the joint-side effort
k T [N] of the motor torque T, as ros2_control's SimpleTransmission maps it (rotor inertia
and screw losses included), and the ratings are the slider's force_limit on the force F
and the motor's peak_torque on T; without one it is the force F, as it always was.
"""

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import (
    DriveLimitError, ImplausibleStateError, ParameterError, WorkspaceError)
from isoglide_ros.model.dynamics import (
    drive_forces, gravity_forces, inverse_dynamics, state_forces)
from isoglide_ros.model.transmission import (
    joint_efforts, motor_torques, state_torques, torque_text)
from isoglide_ros.model.types import ArrayLike, FloatArray
from isoglide_ros.planning.move import Move

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams
    from isoglide_ros.planning.trajectory import QuinticTrajectory

MODEL_TERMS = ('full', 'rigid_body', 'gravity_only')
IMPLAUSIBLE_FACTOR = 2.0    # a force beyond this many ratings: no real stream, a glitch
LIMIT_TOLERANCE = 1e-9      # relative: rounding of a value planned exactly at a limit
_REST = [0.0, 0.0, 0.0]


def model_forces(params: 'RobotParams', terms: str, q: ArrayLike, qd: ArrayLike,
                 qdd: ArrayLike) -> FloatArray:
    """The forces of `terms` [N] for (3,) or (N, 3) states, as the dynamics functions."""
    if terms == 'full':
        return drive_forces(params, q, qd, qdd)
    if terms == 'rigid_body':
        return inverse_dynamics(params, q, qd, qdd)
    if terms == 'gravity_only':
        return gravity_forces(params, q)
    raise ParameterError(f'model_terms: expected one of {", ".join(MODEL_TERMS)}, '
                         f'got {terms!r}')


def model_efforts(params: 'RobotParams', terms: str, q: ArrayLike, qd: ArrayLike,
                  qdd: ArrayLike) -> FloatArray:
    """The joint-side efforts [N] of `terms` for (3,) or (N, 3) states: with a
    transmission k T, T the motor torque of the forces (gravity_only: at rest); without
    one the forces of model_forces."""
    forces = model_forces(params, terms, q, qd, qdd)
    if params.transmissions is None:
        return forces
    if terms == 'gravity_only':
        qd = qdd = np.zeros_like(forces)
    return joint_efforts(params, motor_torques(params, qd, qdd, forces))


def checked_efforts(params: 'RobotParams', terms: str, q: ArrayLike, qd: ArrayLike,
                    qdd: ArrayLike, times: ArrayLike | None = None) -> FloatArray:
    """model_efforts of (N, 3) states after check_drive_limits on their forces (with a
    transmission their motor torques too): the efforts a trajectory carries.

    Raises:
        DriveLimitError: as check_drive_limits (`times` and q name the sample).
    """
    forces = model_forces(params, terms, q, qd, qdd)
    rest = terms == 'gravity_only'
    speeds, accelerations = ((np.zeros_like(forces), np.zeros_like(forces)) if rest
                             else (qd, qdd))
    check_drive_limits(params, qd, forces, times, q, qdd=accelerations)
    if params.transmissions is None:
        return forces
    return joint_efforts(params, motor_torques(params, speeds, accelerations, forces))


class Feedforward(NamedTuple):
    """What turns a state into a drive command; swapped as a whole, read once per message.

    Attributes:
        params: RobotParams (its drives' ratings included).
        terms: one of MODEL_TERMS.
        max_acceleration: a user's cap on |qdd| [m/s^2], checked before the model (0: none).
        revision: 0 at start, +1 for each applied change (for diagnostics).

    Why the plausibility is judged on the force, not on qdd alone: no bound on |qdd| that
    ignores the state holds. At rest the drives give at most |F_limit| / (m4 + min_j A0j)
    and gravity |g| sqrt(m_total / (m4 + min_j A0j)) (70 m/s^2 on the default robot), but
    at 2 m/s near the singularity margin the velocity terms reach 10 to 30 times that
    (independent review). The model's force at the state is exact: beyond twice the
    rating, no drive could have produced the motion.
    """

    params: 'RobotParams'
    terms: str
    max_acceleration: float
    revision: int = 0

    @classmethod
    def of(cls, params: 'RobotParams', terms: str, max_acceleration: float = 0.0,
           revision: int = 0) -> 'Feedforward':
        """A Feedforward (max_acceleration 0: no cap on |qdd| before the model)."""
        if terms not in MODEL_TERMS:
            raise ParameterError(f'model_terms: expected one of {", ".join(MODEL_TERMS)}, '
                                 f'got {terms!r}')
        return cls(params, terms, float(max_acceleration), revision)

    @property
    def implausible_forces(self) -> tuple[float, ...]:
        """The forces [N] per axis beyond which a state is implausible."""
        return tuple(IMPLAUSIBLE_FACTOR * f for f in self.params.force_limits)


def state_command(feedforward: Feedforward, q: Sequence[float], qd: Sequence[float],
                  qdd: Sequence[float]) -> tuple[list[float], tuple[int, ...]]:
    """The drive efforts for one state, within the drives' ratings.

    Args:
        feedforward: Feedforward.
        q, qd, qdd: lists of 3 Python floats [m, m/s, m/s^2] (finite).

    Returns:
        (efforts, saturated): 3 floats [N]: the forces, each within +-force_limit; with a
        transmission the joint-side efforts k T of the motor torques T, each T within
        +-peak_torque (and its force within +-force_limit); the indices of the axes whose
        model force or torque was beyond a rating and was clipped to it (empty: none).

    Raises:
        DriveLimitError: a velocity beyond the drive's velocity_limit (kind 'velocity').
        ImplausibleStateError: a force beyond IMPLAUSIBLE_FACTOR times a drive's rating
            (a motor torque beyond that many peak torques), or an |qdd| beyond
            feedforward.max_acceleration (when set).
        OutOfReachError, SingularityError, StateError: from the model.
    """
    params = feedforward.params
    for j, limit in enumerate(params.velocity_limits):
        if abs(qd[j]) > limit * (1.0 + LIMIT_TOLERANCE):
            raise DriveLimitError(
                f'axis {AXES[j]}: velocity {qd[j]:.6g} m/s beyond the drive\'s velocity_limit '
                f'{limit:g} m/s', 'velocity', j, qd[j], limit)
    bound = feedforward.max_acceleration
    if bound:
        for j in range(3):
            if not abs(qdd[j]) <= bound:
                raise ImplausibleStateError(
                    f'axis {AXES[j]}: acceleration {qdd[j]:.6g} m/s^2 beyond max_acceleration '
                    f'{bound:g} m/s^2')
    terms = feedforward.terms
    if terms == 'gravity_only':
        qd = qdd = _REST
        forces = state_forces(params, q, _REST, _REST)
    else:
        forces = state_forces(params, q, qd, qdd, friction=terms == 'full')
    saturated: tuple[int, ...] = ()
    for j, limit in enumerate(params.force_limits):
        f = forces[j]
        if f > limit or f < -limit:
            if abs(f) > IMPLAUSIBLE_FACTOR * limit:
                holding = state_forces(params, q, _REST, _REST)[j]   # the error path only
                why = (f'holding the robot still here alone needs {holding:.6g} N: a '
                       'force_limit below that cannot be the drive\'s'
                       if abs(holding) > limit else 'no drive produced this motion')
                raise ImplausibleStateError(
                    f'axis {AXES[j]}: the state needs {f:.6g} N, more than '
                    f'{IMPLAUSIBLE_FACTOR:g} times the drive\'s force_limit {limit:g} N: '
                    f'{why} (qdd={[round(a, 6) for a in qdd]} m/s^2)')
            forces[j] = limit if f > 0 else -limit
            saturated += (j,)
    drives = params.transmissions
    if drives is None:
        return forces, saturated
    torques = state_torques(drives, qd, qdd, forces)
    for j, d in enumerate(drives):
        t = torques[j]
        if t > d.peak or t < -d.peak:
            if abs(t) > IMPLAUSIBLE_FACTOR * d.peak:
                raise ImplausibleStateError(
                    f'{torque_text(drives, torques, j)}, more than {IMPLAUSIBLE_FACTOR:g} '
                    f'times it: no drive produced this motion (qdd='
                    f'{[round(a, 6) for a in qdd]} m/s^2)')
            torques[j] = d.peak if t > 0 else -d.peak
            if j not in saturated:
                saturated += (j,)
    return [d.k * t for d, t in zip(drives, torques)], saturated


def check_drive_limits(params: 'RobotParams', qd: ArrayLike, forces: ArrayLike,
                       times: ArrayLike | None = None, q: ArrayLike | None = None,
                       tolerance: float = LIMIT_TOLERANCE,
                       qdd: ArrayLike | None = None) -> None:
    """Refuse a batch whose velocities, forces or motor torques break a drive's rating.

    Args:
        params: RobotParams.
        qd: velocities [m/s], (N, 3); forces: the forces they need [N], (N, 3).
        times: the samples' times [s], (N,), for the message (optional); q: (N, 3), ditto.
        tolerance: relative slack on the limits.
        qdd: accelerations [m/s^2], (N, 3): with a transmission, the motor torques of
            the forces are checked against the peak_torque too (kind 'torque').

    Raises:
        DriveLimitError: at the first failing sample (velocity first where both fail), with
            its index, time, q, axis, value and limit.
    """
    checks = [('velocity', np.asarray(qd), np.array(params.velocity_limits), 'm/s'),
              ('force', np.asarray(forces), np.array(params.force_limits), 'N')]
    drives = params.transmissions
    if drives is not None and qdd is not None:
        checks.append(('torque', motor_torques(params, qd, qdd, forces),
                       np.array([d.peak for d in drives]), 'N*m'))
    first = None
    for kind, values, limits, unit in checks:
        over = np.abs(values) > limits * (1.0 + tolerance)
        rows = np.flatnonzero(over.any(axis=-1))
        if rows.size and (first is None or rows[0] < first[0]):
            first = (int(rows[0]), kind, values, limits, unit, over)
    if first is None:
        return
    i, kind, values, limits, unit, over = first
    axis = int(np.argmax(over[i]))
    value, limit = float(values[i, axis]), float(limits[axis])
    where = f'sample {i}'
    stamps = None if times is None else np.asarray(times, dtype=float)
    if stamps is not None:
        where = f't={float(stamps[i]):.4f} s'
    state = None if q is None else np.asarray(q)[i].copy()
    if state is not None:
        where += f', q={tuple(round(float(v), 6) for v in state)}'
    rating = 'motor\'s peak_torque' if kind == 'torque' else f'drive\'s {kind}_limit'
    raise DriveLimitError(
        f'{kind} limit at {where}: axis {AXES[axis]} needs {value:.6g} {unit}, beyond the '
        f'{rating} {limit:g} {unit}', kind, axis, value, limit, index=i,
        time=None if stamps is None else float(stamps[i]), q=state)


def check_move(params: 'RobotParams', trajectory: Move, terms: str = 'full',
               spacing: float | None = None) -> tuple[FloatArray, FloatArray]:
    """A whole move against the workspace and the drives' ratings, in one batch.

    The path is sampled as trajectory.check_path samples it (at least every path_spacing);
    at each sample the forces of `terms` (full: what the drives deliver, friction included)
    must be within force_limit, the velocities within velocity_limit and, with a
    transmission, the motor torques within peak_torque.

    Returns:
        (times [s] (N,), forces [N] (N, 3)).

    Raises:
        OutOfReachError, SingularityError: as check_path (with .time and .q).
        DriveLimitError: the first sample over a rating (message names the time, axis and
            force; the error carries .time, .q, .axis, .value, .limit).
    """
    # (trajectory.py imports ruckig: not needed for a setpoint stream)
    from isoglide_ros.planning.trajectory import raise_path_failure, sample_path

    times, q, qd, qdd = sample_path(params, trajectory, spacing)
    try:   # the model refuses the poses check_path refuses (the same kernel and check)
        forces = model_forces(params, terms, q, qd, qdd)
    except WorkspaceError:
        raise_path_failure(params, trajectory, times, q)   # names the first failing sample
        raise
    try:
        if terms == 'gravity_only':
            qdd = np.zeros_like(qdd)
        check_drive_limits(params, qd, forces, times, q, qdd=qdd)
    except DriveLimitError as error:
        error.args = (f'path of {trajectory.duration:.4f} s: {error}',)
        raise
    return times, forces


def shortest_quintic(params: 'RobotParams', start: ArrayLike, goal: ArrayLike,
                     terms: str = 'full', tolerance: float = 1e-4) -> 'QuinticTrajectory':
    """The shortest rest-to-rest quintic from `start` to `goal` whose drive forces and
    velocities stay within the ratings (check_move), by bisection on its duration.

    Args:
        params: RobotParams; start, goal: q (3,) [m]; terms: as check_move.
        tolerance: relative precision of the duration.

    Returns:
        The QuinticTrajectory (its duration within `tolerance` above the shortest).

    Raises:
        DriveLimitError: no duration up to 1000 s fits (holding still needs more).
        OutOfReachError, SingularityError: the path leaves the workspace.
    """
    from isoglide_ros.planning.trajectory import plan_quintic

    rest = np.zeros(3)

    def fits(duration: float) -> bool:
        try:
            check_move(params, plan_quintic(start, rest, rest, goal, duration), terms)
            return True
        except DriveLimitError:
            if duration >= 1000.0:
                raise
            return False

    high = 0.1
    while not fits(high):
        high *= 2
    low = high / 2
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if fits(middle) else (middle, high)
    return plan_quintic(start, rest, rest, goal, high)


__all__ = ['IMPLAUSIBLE_FACTOR', 'LIMIT_TOLERANCE', 'MODEL_TERMS', 'Feedforward',
           'check_drive_limits', 'check_move', 'checked_efforts', 'model_efforts', 'model_forces',
           'shortest_quintic', 'state_command']
