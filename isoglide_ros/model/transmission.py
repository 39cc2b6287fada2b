"""What stands between a slider's force and its motor: the transmission (no ROS).

Per axis (params.arm_X.transmission, doc/drives.md) the motor angle is theta = k q with
k = 2 pi gear_ratio / lead [rad/m], and the motor torque for the drive force F of the model
(rigid body plus friction, dynamics.drive_forces) is

    T = J k qdd + (F / k) e,

J the rotor inertia (on the motor side: not through the screw's efficiency), e the screw's
loss factor: 1 / efficiency while the motor drives the load (F qd > 0), back_efficiency
while the load drives the motor (F qd < 0). Across qd = 0, e is blended over the slider's
friction velocity_band as the Coulomb friction is:

    e = e_mid + e_half sign(F) tanh(qd / velocity_band),
    e_mid = (1 / efficiency + back_efficiency) / 2,
    e_half = (1 / efficiency - back_efficiency) / 2,

so (F / k) e = (e_mid F + e_half |F| tanh(qd / band)) / k: continuous in F and qd, smooth in
qd, and at rest the holding torque is F e_mid / k, the middle of the band of torques that
hold the load still (from F back_efficiency / k, below which the load drives the screw
back, to F / (k efficiency), above which the motor moves it), as the Coulomb friction is 0,
the middle of its own band, at rest.

The joint-side effort of a drive, as ros2_control's SimpleTransmission (reduction k) makes
of the motor torque, is k T [N]: the rotor's inertia torque and the screw's losses
included. Without a transmission (lead 0) the robot has none of this: the effort is F.

CiA 402 (doc/drives.md): :func:`cia402_offsets` turns a motor torque and speed into the
torque offset 0x60B2 (INTEGER16, per mille of the rated torque) and the velocity offset
0x60B1 (INTEGER32, in the drive's velocity unit).
"""

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.errors import ParameterError
from isoglide_ros.model.types import ArrayLike, FloatArray

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

INT16 = (-32768, 32767)              # 0x60B2 torque offset
INT32 = (-2 ** 31, 2 ** 31 - 1)      # 0x60B1 velocity offset
VELOCITY_SCALE = {'rpm': 60.0 / (2 * math.pi), 'rad/s': 1.0}   # per rad/s of motor speed


class Transmission(NamedTuple):
    """The constants of one axis's transmission and motor, derived once.

    Attributes:
        k: motor angle per slider travel [rad/m].
        inertia: J k, the rotor's torque per slider acceleration [N*m / (m/s^2)].
        middle, half: e_mid and e_half of the loss factor [-] (module docstring).
        band: the slider's friction velocity_band [m/s].
        peak, rated: the motor's peak and rated torque [N*m]; max_speed [rad/s].
        velocity_unit, resolution: the CiA 402 velocity unit and the encoder's increments
            per motor revolution.
    """

    k: float
    inertia: float
    middle: float
    half: float
    band: float
    peak: float
    rated: float
    max_speed: float
    velocity_unit: str
    resolution: int

    @property
    def forward(self) -> float:
        """1 / efficiency: the loss factor while the motor drives the load."""
        return self.middle + self.half

    @property
    def backward(self) -> float:
        """back_efficiency: the loss factor while the load drives the motor."""
        return self.middle - self.half


def transmissions(params: 'RobotParams') -> tuple[Transmission, Transmission,
                                                  Transmission] | None:
    """The Transmission of axes a, b, c, or None when the robot has direct drives (lead 0:
    RobotParams refuses a transmission on some axes only)."""
    if params.arm_a.transmission.lead == 0:
        return None
    out = []
    for arm in params.arms:
        screw, drive = arm.transmission, arm.drive
        k = 2 * math.pi * screw.gear_ratio / screw.lead
        forward, backward = 1.0 / screw.efficiency, screw.back_efficiency
        out.append(Transmission(k, screw.rotor_inertia * k, 0.5 * (forward + backward),
                                0.5 * (forward - backward), arm.friction.velocity_band,
                                drive.peak_torque, drive.rated_torque, drive.max_speed,
                                drive.velocity_unit, drive.encoder_resolution))
    return out[0], out[1], out[2]


def state_torques(drives: Sequence[Transmission], qd: Sequence[float],
                  qdd: Sequence[float], force: Sequence[float]) -> list[float]:
    """The motor torques [N*m] of one state on Python floats (3 of each): the hot path."""
    out = []
    for j in range(3):
        d, f = drives[j], force[j]
        out.append(d.inertia * qdd[j] + (d.middle * f + d.half * abs(f)
                                         * math.tanh(qd[j] / d.band)) / d.k)
    return out


def motor_torques(params: 'RobotParams', qd: ArrayLike, qdd: ArrayLike,
                  force: ArrayLike) -> FloatArray:
    """The motor torques [N*m] for drive forces `force` [N] at velocities qd [m/s] and
    accelerations qdd [m/s^2], shapes (3,) or (N, 3); for direct drives the forces.

    T = J k qdd + (e_mid F + e_half |F| tanh(qd / band)) / k per axis (module docstring).
    """
    drives = params.transmissions
    f = np.asarray(force, dtype=float)
    if drives is None:
        return f.copy()
    v, a = np.asarray(qd, dtype=float), np.asarray(qdd, dtype=float)
    k, inertia, middle, half, band = (np.array([getattr(d, n) for d in drives])
                                      for n in ('k', 'inertia', 'middle', 'half', 'band'))
    out: FloatArray = inertia * a + (middle * f + half * np.abs(f) * np.tanh(v / band)) / k
    return out


def state_forces_of_torques(drives: Sequence[Transmission], qd: Sequence[float],
                            qdd: Sequence[float], torque: Sequence[float]) -> list[float]:
    """The drive forces [N] that motor torques `torque` give at (qd, qdd): the inverse of
    state_torques (T - J k qdd = (F / k) e is increasing in F, e > 0 of the sign of F)."""
    out = []
    for j in range(3):
        d = drives[j]
        load = torque[j] - d.inertia * qdd[j]
        blend = d.half * math.tanh(qd[j] / d.band)
        out.append(d.k * load / (d.middle + (blend if load >= 0 else -blend)))
    return out


def loss_factors(params: 'RobotParams', qd: ArrayLike, force: ArrayLike) -> FloatArray:
    """The loss factor e [-] per axis of drive forces `force` [N] at velocities qd [m/s],
    shapes (3,) or (N, 3): k T = J k^2 qdd + e F (module docstring), e of the sign of F
    (F = 0 counts as positive). For direct drives 1.

    It is k T / F of a unit force of F's sign (motor_torques, so one formula for e): what
    the identification weights the rigid-body columns of a screw-driven axis by.
    """
    f = np.asarray(force, dtype=float)
    if params.transmissions is None:
        return np.ones_like(f)
    sign = np.where(f < 0, -1.0, 1.0)
    out: FloatArray = sign * joint_efforts(params, motor_torques(params, qd, np.zeros_like(f),
                                                                 sign))
    return out


def motor_state(params: 'RobotParams', q: ArrayLike, qd: ArrayLike
                ) -> tuple[FloatArray, FloatArray]:
    """(theta, omega): the motor angles k q [rad] and speeds k qd [rad/s]; for direct
    drives q and qd."""
    drives = params.transmissions
    k = 1.0 if drives is None else np.array([d.k for d in drives])
    return k * np.asarray(q, dtype=float), k * np.asarray(qd, dtype=float)


def joint_efforts(params: 'RobotParams', torque: ArrayLike) -> FloatArray:
    """The joint-side efforts k T [N] of motor torques, as ros2_control's SimpleTransmission
    (reduction k) maps them; for direct drives the forces themselves."""
    drives = params.transmissions
    k = 1.0 if drives is None else np.array([d.k for d in drives])
    return k * np.asarray(torque, dtype=float)


def _rounded(value: float, low: int, high: int) -> int:
    """`value` rounded half away from zero, clamped to [low, high] (NaN: refused)."""
    if math.isnan(value):
        raise ParameterError('CiA 402 offset: NaN')
    if value >= high:
        return high
    if value <= low:
        return low
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def cia402_offsets(torque: float, speed: float, rated_torque: float, peak_torque: float,
                   velocity_unit: str = 'rpm', encoder_resolution: int = 0
                   ) -> tuple[int, int]:
    """The CiA 402 offsets of cyclic synchronous position mode for one motor.

    Args:
        torque: motor torque [N*m]; speed: motor speed [rad/s].
        rated_torque: the drive's rated torque (object 0x6076) [N*m], > 0.
        peak_torque: the motor's peak torque [N*m], > 0.
        velocity_unit: 'rpm', 'rad/s' or 'increments/s' (of `encoder_resolution`
            increments per motor revolution).

    Returns:
        (torque_offset, velocity_offset): 0x60B2, per mille of the rated torque, the torque
        first clamped to +-peak_torque, rounded half away from zero and clamped to INTEGER16
        (and to the peak's per mille, rounded towards zero); 0x60B1, the speed in
        `velocity_unit`, rounded so and clamped to INTEGER32.

    Raises:
        ParameterError: a rating <= 0, an unknown unit, increments/s without a resolution.
    """
    if not (rated_torque > 0 and peak_torque > 0):
        raise ParameterError(f'CiA 402 offsets: rated_torque and peak_torque must be > 0, '
                             f'got {rated_torque!r}, {peak_torque!r}')
    if velocity_unit == 'increments/s':
        if not encoder_resolution > 0:
            raise ParameterError('CiA 402 offsets: increments/s needs encoder_resolution '
                                 f'> 0, got {encoder_resolution!r}')
        scale = encoder_resolution / (2 * math.pi)
    elif velocity_unit in VELOCITY_SCALE:
        scale = VELOCITY_SCALE[velocity_unit]
    else:
        raise ParameterError(f'CiA 402 offsets: velocity_unit must be one of rpm, rad/s, '
                             f'increments/s, got {velocity_unit!r}')
    top = min(math.floor(1000.0 * peak_torque / rated_torque), INT16[1])
    return (_rounded(1000.0 * torque / rated_torque, -top, top),
            _rounded(speed * scale, *INT32))


def state_offsets(drives: Sequence[Transmission], torque: Sequence[float],
                  qd: Sequence[float]) -> tuple[list[int], list[int]]:
    """The CiA 402 offsets of the three motors for torques [N*m] and slider velocities qd
    [m/s]: (torque offsets 0x60B2, velocity offsets 0x60B1), 3 integers each."""
    torques, speeds = [], []
    for j in range(3):
        d = drives[j]
        t, v = cia402_offsets(torque[j], d.k * qd[j], d.rated, d.peak, d.velocity_unit,
                              d.resolution)
        torques.append(t)
        speeds.append(v)
    return torques, speeds


def torque_text(drives: Sequence[Transmission], torque: Sequence[float], j: int) -> str:
    """'axis c needs 4.1 N*m, beyond the motor's peak_torque 3.8 N*m' (messages)."""
    return (f'axis {AXES[j]} needs {torque[j]:.6g} N*m, beyond the motor\'s peak_torque '
            f'{drives[j].peak:g} N*m')


__all__ = ['INT16', 'INT32', 'Transmission', 'cia402_offsets', 'joint_efforts',
           'loss_factors', 'motor_state', 'motor_torques', 'state_forces_of_torques',
           'state_offsets', 'state_torques', 'torque_text', 'transmissions']
