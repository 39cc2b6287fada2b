"""A simulated Isoglide T3: the direct dynamics under a PD + feedforward drive, with RK4.

Each slider has a drive that turns a command (position, velocity, effort) into a force

    F_j = sat(effort_j + Kp_j (position_j - q_j) + Kd_j (velocity_j - qd_j), +-limit_j)

(the effort is left out with feedforward off; limit_j is the robot's
arm_j.drive.force_limit, the same rating the nodes respect), and the robot answers with the
direct dynamics qdd = M(q)^-1 (F - friction(qd) - h(q, qd)) of `isoglide_ros.model.dynamics`: the
sliders' friction (arm_j.friction) acts against the drive. `Simulator.step`
advances one fixed step with the classical fourth-order Runge-Kutta scheme.

With a transmission (model.transmission) the drive's output is a joint-side effort as
ros2_control's SimpleTransmission has it: the motor torque is T_j = F_j / k_j, saturated at
the motor's peak_torque (limit_j = k_j peak_torque_j), and the motor drives its slider
through the screw: J k qdd_j = T_j - (F_s / k) e_j with F_s the force the screw puts on the
slider, e_j the screw's loss factor of the direction of the power (blended across qd = 0
as the model has it), so that M(q) qdd + diag(k^2 J / e) qdd = k T / e - friction - h. The
efforts it reports (force, joint_states) are k T, the rotor's torque and the losses in
them, as a drive with SimpleTransmission reports them.

The command is either a `Command`, held over the whole step (zero-order hold, what the
simulator node does between messages), or a function of time, evaluated at each RK4
stage time (what an exact reference needs). A step that would meet a state out of reach
or inside the singularity margin, at any stage, raises and leaves the state as it was.

No ROS here: numpy and the model library only. One step costs four evaluations of the
direct dynamics on Python floats (about 12 us each).
"""

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from isoglide_ros.errors import ParameterError, StateError
from isoglide_ros.model.dynamics import state_friction, state_mass_bias
from isoglide_ros.model.transmission import Transmission
from isoglide_ros.model.types import ArrayLike, FloatArray
from isoglide_ros.planning.move import Move

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

DEFAULT_RATE = 2000.0   # Hz, internal integration rate
_ZERO = (0.0, 0.0, 0.0)

_Triple = tuple[float, float, float]


class Command(NamedTuple):
    """One drive command for the three sliders (order a, b, c)."""

    position: Sequence[float]   # m
    velocity: Sequence[float]   # m/s
    effort: Sequence[float]     # N, the feedforward force

    @classmethod
    def hold(cls, q: Iterable[float]) -> 'Command':
        """Stay at q: no velocity, no feedforward."""
        return cls(tuple(float(v) for v in q), _ZERO, _ZERO)


def _triple(name: str, value: Iterable[float], rule: str | None = None,
            error: type[Exception] = ParameterError) -> _Triple:
    """`value` as a tuple of 3 finite floats obeying `rule` (None, 'nonnegative' or
    'positive'), or `error` naming `name`."""
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise error(f'{name}: expected 3 numbers, got {value!r}') from None
    if len(values) != 3 or not all(map(math.isfinite, values)):
        raise error(f'{name}: expected 3 finite numbers, got {value!r}')
    if rule == 'nonnegative' and min(values) < 0:
        raise ParameterError(f'{name}: must be >= 0, got {value!r}')
    if rule == 'positive' and min(values) <= 0:
        raise ParameterError(f'{name}: must be > 0, got {value!r}')
    return values[0], values[1], values[2]


@dataclass(frozen=True)
class Drive:
    """The PD + feedforward drive of the three sliders, validated when built.

    Attributes:
        kp: position gains [N/m], 3 values >= 0.
        kd: velocity gains [N*s/m], 3 values >= 0.
        feedforward: add the command's effort (False: the PD alone).

    The saturation is the robot's (RobotParams.force_limits), not the drive's own setting:
    one rating for the simulator and the nodes.
    """

    kp: _Triple = (2000.0, 2000.0, 2000.0)
    kd: _Triple = (200.0, 200.0, 200.0)
    feedforward: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, 'kp', _triple('kp', self.kp, 'nonnegative'))
        object.__setattr__(self, 'kd', _triple('kd', self.kd, 'nonnegative'))
        if not isinstance(self.feedforward, bool):
            raise ParameterError(f'feedforward: expected a bool, got {self.feedforward!r}')

    def force(self, command: Command, q: Sequence[float], qd: Sequence[float],
              limits: Sequence[float]) -> list[float]:
        """The drive forces [N] (list of 3) for `command` at the state (q, qd), saturated
        at `limits` (3 values > 0 [N])."""
        effort = command.effort if self.feedforward else _ZERO
        forces = []
        for j in range(3):
            f = (effort[j] + self.kp[j] * (command.position[j] - q[j])
                 + self.kd[j] * (command.velocity[j] - qd[j]))
            limit = limits[j]
            forces.append(limit if f > limit else -limit if f < -limit else f)
        return forces


class _Model(NamedTuple):
    """M(q)^-1 (row-major, 9 floats), h(q, qd) and M(q) (9 floats) at one state."""

    inverse_mass: tuple[float, ...]
    bias: tuple[float, ...]
    mass: tuple[float, ...]


def _model(params: 'RobotParams', q: Sequence[float], qd: Sequence[float]) -> _Model:
    """M^-1 and h at (q, qd) (lists of floats); raises WorkspaceError for a bad pose."""
    m, h = state_mass_bias(params, q, qd)
    (a, b, c_), (d, e_, f), (g_, h_, i) = m
    co_a, co_b, co_c = e_ * i - f * h_, f * g_ - d * i, d * h_ - e_ * g_
    det = a * co_a + b * co_b + c_ * co_c
    if not det > 0.0 or not math.isfinite(det):
        raise StateError(f'mass matrix not positive definite (det {det!r}) at q={q}')
    inv = 1.0 / det
    inverse_mass = (co_a * inv, (c_ * h_ - b * i) * inv, (b * f - c_ * e_) * inv,
                    co_b * inv, (a * i - c_ * g_) * inv, (c_ * d - a * f) * inv,
                    co_c * inv, (b * g_ - a * h_) * inv, (a * e_ - b * d) * inv)
    return _Model(inverse_mass, tuple(h), (a, b, c_, d, e_, f, g_, h_, i))


def _solve(m: Sequence[float], r: Sequence[float]) -> list[float]:
    """x of m x = r for a 3 x 3 matrix m (row-major, 9 floats), by cofactors."""
    a, b, c, d, e, f, g, h, i = m
    co_a, co_b, co_c = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co_a + b * co_b + c * co_c
    if not det > 0.0 or not math.isfinite(det):
        raise StateError(f'driven mass matrix not positive definite (det {det!r})')
    inv = 1.0 / det
    r0, r1, r2 = r
    return [(co_a * r0 + (c * h - b * i) * r1 + (b * f - c * e) * r2) * inv,
            (co_b * r0 + (a * i - c * g) * r1 + (c * d - a * f) * r2) * inv,
            (co_c * r0 + (b * g - a * h) * r1 + (a * e - b * d) * r2) * inv]


def _driven_qdd(model: _Model, drives: Sequence[Transmission], torque: Sequence[float],
                qd: Sequence[float], friction: Sequence[float]) -> list[float]:
    """qdd of the robot whose sliders are driven through their transmissions by motor
    torques `torque` [N*m]: (M + diag(k^2 J / e)) qdd = k T / e - friction - h, e of the
    sign of the screw's load T - J k qdd (found by trying: the load's sign decides e, and
    where a try disagrees with its result the sign is flipped; the force k y / e is
    continuous across y = 0, so a flip there changes nothing)."""
    blend = [d.half * math.tanh(qd[j] / d.band) for j, d in enumerate(drives)]
    signs = [t >= 0.0 for t in torque]
    qdd = [0.0, 0.0, 0.0]
    for _ in range(4):
        e = [d.middle + (blend[j] if signs[j] else -blend[j]) for j, d in enumerate(drives)]
        m = list(model.mass)
        for j, d in enumerate(drives):
            m[4 * j] += d.k * d.inertia / e[j]
        h = model.bias
        qdd = _solve(m, [drives[j].k * torque[j] / e[j] - friction[j] - h[j]
                         for j in range(3)])
        load = [torque[j] - drives[j].inertia * qdd[j] >= 0.0 for j in range(3)]
        if load == signs:
            break
        signs = load
    return qdd


def _qdd(model: _Model, force: Sequence[float]) -> list[float]:
    m, h = model.inverse_mass, model.bias
    r0, r1, r2 = force[0] - h[0], force[1] - h[1], force[2] - h[2]
    return [m[0] * r0 + m[1] * r1 + m[2] * r2,
            m[3] * r0 + m[4] * r1 + m[5] * r2,
            m[6] * r0 + m[7] * r1 + m[8] * r2]


def accelerations(params: 'RobotParams', q: Iterable[float], qd: Iterable[float],
                  force: Sequence[float]) -> list[float]:
    """forward_dynamics for one state on floats: qdd [m/s^2] (list of 3).

    Args:
        params: RobotParams.
        q, qd, force: positions [m], velocities [m/s], forces [N], 3 floats each.

    Raises:
        OutOfReachError, SingularityError: a bad pose; StateError: overflow.
    """
    return _qdd(_model(params, list(q), list(qd)), force)


@dataclass
class Simulator:
    """The robot's state and its fixed-step RK4 integrator.

    Attributes:
        params: RobotParams; drive: Drive; rate: steps per second [Hz].
        t: simulated time [s]; q, qd: positions [m] and velocities [m/s] (tuples of 3);
        force: the drive forces [N] at (t, q, qd) under the last command (tuple of 3),
            saturated at `limits`; with a transmission the joint-side efforts k T.
        external_force: a force on each slider from outside [N] (tuple of 3: a collision,
            a stuck axis), added to the drives' until replaced.
    """

    params: 'RobotParams'
    drive: Drive
    q: _Triple
    qd: _Triple = _ZERO
    rate: float = DEFAULT_RATE
    t: float = 0.0
    force: tuple[float, ...] = field(default=_ZERO, init=False)
    external_force: tuple[float, ...] = field(default=_ZERO, init=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.rate, (int, float)) and math.isfinite(self.rate)
                and self.rate > 0):
            raise ParameterError(f'rate: expected a rate > 0 [Hz], got {self.rate!r}')
        self.q = _state('q', self.q)
        self.qd = _state('qd', self.qd)
        self._model = _model(self.params, list(self.q), list(self.qd))  # refuses a bad start
        self._drives = self.params.transmissions
        self._limits = (self.params.force_limits if self._drives is None else
                        tuple(d.k * d.peak for d in self._drives))

    @property
    def limits(self) -> tuple[float, ...]:
        """Where the drives saturate [N]: force_limit, or with a transmission k peak_torque
        (the joint-side effort of the motor's peak torque)."""
        return self._limits

    @property
    def dt(self) -> float:
        """The step [s]."""
        return 1.0 / self.rate

    def step(self, command: 'Command | Callable[[float], Command]') -> None:
        """Advance one step of 1/rate.

        Args:
            command: a Command held over the step, or a function t [s] -> Command,
                evaluated at the stage times t, t + dt/2 and t + dt.

        Raises:
            OutOfReachError, SingularityError: a stage or the new state is out of reach or
                inside the singularity margin; StateError: the state overflowed. The state
                is left unchanged.
        """
        params, drive, dt = self.params, self.drive, self.dt
        limits, drives = self._limits, self._drives
        at = _command_at(command)
        t, q, qd, external = self.t, self.q, self.qd, self.external_force
        half = 0.5 * dt

        def stage(time: float, dq: Sequence[float], dqd: Sequence[float], scale: float,
                  model: _Model | None = None) -> tuple[list[float], list[float]]:
            qs = [q[j] + scale * dq[j] for j in range(3)]
            qds = [qd[j] + scale * dqd[j] for j in range(3)]
            model = model or _model(params, qs, qds)
            force = drive.force(at(time), qs, qds, limits)
            friction = state_friction(params, qds)
            resisting = [friction[j] - external[j] for j in range(3)]   # a push helps
            if drives is not None:
                torque = [force[j] / drives[j].k for j in range(3)]
                return qds, _driven_qdd(model, drives, torque, qds, resisting)
            return qds, _qdd(model, [force[j] - resisting[j] for j in range(3)])

        v1, a1 = stage(t, _ZERO, _ZERO, 0.0, self._model)
        v2, a2 = stage(t + half, v1, a1, half)
        v3, a3 = stage(t + half, v2, a2, half)
        v4, a4 = stage(t + dt, v3, a3, dt)
        sixth = dt / 6.0
        q_new = _triple_of([q[j] + sixth * (v1[j] + 2.0 * (v2[j] + v3[j]) + v4[j])
                            for j in range(3)])
        qd_new = _triple_of([qd[j] + sixth * (a1[j] + 2.0 * (a2[j] + a3[j]) + a4[j])
                             for j in range(3)])
        if not all(map(math.isfinite, q_new + qd_new)):
            raise StateError(f'state overflowed in the step from t={t}: q={q_new}, '
                             f'qd={qd_new}')
        model = _model(params, list(q_new), list(qd_new))  # refuses stepping into a bad pose
        self.t, self.q, self.qd, self._model = t + dt, q_new, qd_new, model
        self.force = tuple(drive.force(at(self.t), q_new, qd_new, limits))

    def applied_force(self, command: 'Command | Callable[[float], Command]'
                      ) -> tuple[float, ...]:
        """The drive forces [N] at the current state under `command` (tuple of 3): what
        the drives deliver (friction takes its share of it)."""
        at = _command_at(command)
        return tuple(self.drive.force(at(self.t), self.q, self.qd, self._limits))


def _command_at(command: 'Command | Callable[[float], Command]'
                ) -> Callable[[float], Command]:
    """A command as a function of time (a Command is held)."""
    if callable(command):
        return command
    return lambda _t: command


def _triple_of(values: Sequence[float]) -> _Triple:
    return values[0], values[1], values[2]


def _state(name: str, value: Iterable[float]) -> _Triple:
    return _triple(name, value, error=StateError)


@dataclass(frozen=True)
class SensorNoise:
    """How the drives measure: what joint_states reports of the simulated robot.

    Attributes:
        effort: standard deviation of the effort noise [N] (white, Gaussian).
        velocity: standard deviation of the velocity noise [m/s].
        position_resolution: positions are rounded to multiples of it [m] (an encoder's
            count); 0: exact.
    """

    effort: float = 0.0
    velocity: float = 0.0
    position_resolution: float = 0.0

    def __post_init__(self) -> None:
        for name in ('effort', 'velocity', 'position_resolution'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0:
                raise ParameterError(f'{name}: expected a finite value >= 0, got {value!r}')
            object.__setattr__(self, name, float(value))

    def measure(self, rng: np.random.Generator, q: ArrayLike, qd: ArrayLike,
                force: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The measured (q, qd, effort) of true values (arrays of shape (3,) or (N, 3));
        `rng` a numpy Generator. Exact where a noise is 0 (no random draw)."""
        positions, velocities, forces = (np.asarray(a, dtype=float) for a in (q, qd, force))
        if self.position_resolution:
            positions = (np.round(positions / self.position_resolution)
                         * self.position_resolution)
        if self.velocity:
            velocities = velocities + rng.normal(0.0, self.velocity, velocities.shape)
        if self.effort:
            forces = forces + rng.normal(0.0, self.effort, forces.shape)
        return positions, velocities, forces


def track(robot: 'RobotParams', feedforward_params: 'RobotParams', trajectory: Move,
          drive: Drive | None = None, rate: float = 500.0, substeps: int = 1,
          terms: str = 'full') -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Run the simulated `robot` along `trajectory` under the PD + feedforward drive, the
    feedforward being the model forces of `feedforward_params` (the nominal file) at the
    planned states, as the dynamics node would send them; no ROS.

    Args:
        robot: RobotParams of the simulated ("real") robot.
        feedforward_params: RobotParams of the model that computes the feedforward.
        trajectory: a Move (planning.trajectory's, identification.excitation's).
        drive: Drive (default Drive()).
        rate: sample rate of the result [Hz]; substeps: RK4 steps per sample.
        terms: feedforward.MODEL_TERMS.

    Returns:
        (t (N,), q, qd, force (N, 3)): the true states and drive forces at each sample,
        from t = 0 to the end of the trajectory.
    """
    from isoglide_ros.planning.feedforward import model_efforts
    drive = Drive() if drive is None else drive
    step = 1.0 / (rate * substeps)
    steps = int(round(trajectory.duration * rate)) * substeps
    grid = np.arange(2 * steps + 1) * (0.5 * step)          # every RK4 stage time
    q, qd, qdd = trajectory.at(grid)
    effort = model_efforts(feedforward_params, terms, q, qd, qdd)
    commands = [Command(*map(tuple, row)) for row in zip(q.tolist(), qd.tolist(),
                                                          effort.tolist())]
    half = 0.5 * step

    def command(t: float) -> Command:
        return commands[min(int(round(t / half)), len(commands) - 1)]

    sim = Simulator(robot, drive, _triple_of(tuple(trajectory.start[0])),
                    _triple_of(tuple(trajectory.start[1])), rate=rate * substeps)
    samples = [(0.0, sim.q, sim.qd, sim.applied_force(command))]
    for k in range(1, steps + 1):
        sim.step(command)
        if k % substeps == 0:
            samples.append((sim.t, sim.q, sim.qd, sim.force))
    times, positions, velocities, forces = zip(*samples)
    return np.array(times), np.array(positions), np.array(velocities), np.array(forces)


def off_nominal_robot(nominal: 'RobotParams', rng: np.random.Generator, spread: float = 0.3,
                      payload: tuple[float, float] = (1.0, 5.0),
                      coulomb: tuple[float, float] = (2.0, 15.0),
                      viscous: tuple[float, float] = (2.0, 20.0)) -> 'RobotParams':
    """A robot that differs from `nominal` as a real robot differs from its CAD file (for
    simulated runs: the identification's tests and benchmark).

    Masses, centres of mass and inertias off by up to +-spread (centres kept on their
    links), a payload drawn from `payload` [kg] on the platform, Coulomb [N] and viscous
    [N*s/m] friction drawn from their ranges per axis (the nominal velocity band).

    Args:
        nominal: RobotParams; rng: a numpy Generator.
    """
    def off(x: float) -> float:
        return float(x * (1 + rng.uniform(-spread, spread)))
    arms = []
    for arm in nominal.arms:
        links = [dataclasses.replace(link, mass=off(link.mass),
                                     com=min(off(link.com), link.length),
                                     inertia=off(link.inertia))
                 for link in (arm.link2, arm.link3)]
        friction = dataclasses.replace(arm.friction, coulomb=float(rng.uniform(*coulomb)),
                                       viscous=float(rng.uniform(*viscous)))
        arms.append(dataclasses.replace(arm, slider_mass=off(arm.slider_mass), link2=links[0],
                                        link3=links[1], friction=friction))
    platform = dataclasses.replace(nominal.platform, mass=off(nominal.platform.mass)
                                   + float(rng.uniform(*payload)))
    return dataclasses.replace(nominal, platform=platform, arm_a=arms[0], arm_b=arms[1],
                               arm_c=arms[2])


__all__ = ['DEFAULT_RATE', 'Command', 'Drive', 'SensorNoise', 'Simulator', 'accelerations',
           'off_nominal_robot', 'track']
