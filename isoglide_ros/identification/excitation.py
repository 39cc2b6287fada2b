"""Excitation trajectories for identification: a finite Fourier series per axis.

    q_j(t) = q0_j + sum_k [alpha_jk sin(k w t) + beta_jk (1 - cos(k w t))],  w = 2 pi / period

is periodic, so a run of whole periods ends where it started; sum_k k alpha_jk = 0 and
sum_k k^2 beta_jk = 0 make it start and end at rest (qd = qdd = 0). The coefficients are
chosen (scipy SLSQP, from a seeded random start) to minimize the condition number of the
base regressor over one period, the robot's own states: well-conditioned data identify every
base parameter with about the same relative accuracy. The constraints hold on a fine
sampling of the period: |qd| and |qdd| within the kinematic limits (and |qd| within the
drives' velocity_limit), |q - q0| within an excursion, every arm's |sin phi2| at least the
singularity margin plus a clearance. The result is then checked as a whole move by
feedforward.check_move (workspace at the path spacing, drive force and velocity limits).

`FourierExcitation` is a trajectory like those of `isoglide_ros.planning.trajectory` (``.at(t)``,
``.duration``, ``.start``, ``.goal``, ``.speed_bound``); `joint_trajectory` turns it into a
trajectory_msgs/JointTrajectory as a nested dict (the YAML that ``ros2 topic pub`` takes).
No ROS import.
"""

import math
import os
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
import scipy.optimize
import yaml

from isoglide_ros.constants import AXES, NS_PER_S
from isoglide_ros.errors import TrajectoryError
from isoglide_ros.identification.regressor import base_parameters, columns, lenient_check
from isoglide_ros.model.arm import ArmConstants, arm_solve
from isoglide_ros.model.types import ArrayLike, FloatArray, FloatOrArray, State
from isoglide_ros.planning.feedforward import check_move
from isoglide_ros.planning.move import Move

if TYPE_CHECKING:
    from isoglide_ros.model.params import RobotParams

PERIOD = 15.0           # s, base period (4 periods: the 60 s run)
PERIODS = 4
HARMONICS = 5
MAX_VELOCITY = 0.5      # m/s, per axis (kinematic limit of the excitation)
MAX_ACCELERATION = 2.0  # m/s^2
MAX_EXCURSION = 0.2     # m, largest |q - q0| per axis
CLEARANCE = 0.1         # added to the singularity margin on |sin phi2|
SAMPLES = 100           # per period, for the condition number
CONSTRAINT_SAMPLES = 400   # per period, for the limits
FINE_SAMPLES = 8000     # per period, for the final bound of every peak
# sin^2 phi2 dips between two fine samples by at most max|d^2/dt^2| h^2 / 8: about 2e-6
# at the excitation's speeds and accelerations on links of 0.63 m (h = 2 ms); 1e-5 covers
# links down to 0.15 m
CLEARANCE_SLACK = 1e-5
ITERATIONS = 60         # SLSQP iterations
SPACING = 0.1           # s between JointTrajectory points (the YAML stays < 128 kB for 60 s)


class FourierExcitation:
    """A periodic excitation from rest at q0 back to rest at q0.

    Attributes:
        start: (q0, 0, 0), each (3,) [m, m/s, m/s^2].
        goal: q0 (3,) [m]: a run of whole periods ends where it started.
        duration: period * periods [s].
        period: [s]; alpha, beta: (3, H) coefficients [m] of sin(k w t) and 1 - cos(k w t).
    """

    def __init__(self, q0: ArrayLike, alpha: ArrayLike, beta: ArrayLike,
                 period: float = PERIOD, periods: int = PERIODS) -> None:
        start = np.asarray(q0, dtype=float).reshape(3)
        sines = np.asarray(alpha, dtype=float)
        cosines = np.asarray(beta, dtype=float)
        if sines.shape != cosines.shape or sines.ndim != 2 or sines.shape[0] != 3:
            raise TrajectoryError(f'alpha and beta: expected two (3, H) arrays, got '
                                  f'{sines.shape} and {cosines.shape}')
        values = np.concatenate([start, sines.ravel(), cosines.ravel(), [period]])
        if not np.isfinite(values).all() or not period > 0 or int(periods) != periods \
                or periods < 1:
            raise TrajectoryError(f'excitation: finite coefficients, period > 0 and a whole '
                                  f'number of periods >= 1 needed (period {period!r}, '
                                  f'periods {periods!r})')
        k = np.arange(1, sines.shape[1] + 1)
        rest = np.abs(np.stack([sines @ k, cosines @ k ** 2])).max()
        if rest > 1e-9 * max(1.0, np.abs(values).max()):
            raise TrajectoryError('excitation: sum k alpha_k and sum k^2 beta_k must be 0 '
                                  'on every axis (start and end at rest)')
        self.start: State = (start, np.zeros(3), np.zeros(3))
        self.goal = start.copy()
        self.alpha, self.beta = sines, cosines
        self.period = float(period)
        self.periods = int(periods)
        self.duration = self.period * self.periods
        self._omega = 2.0 * math.pi / self.period * k          # (H,) rad/s

    @property
    def harmonics(self) -> int:
        """H, the number of harmonics per axis."""
        return int(self.alpha.shape[1])

    def at(self, t: ArrayLike) -> State:
        """(q, qd, qdd) at time t [s]: shapes (3,) for a scalar t, (N, 3) for N times;
        outside [0, duration] the start at rest."""
        scalar = np.ndim(t) == 0
        times = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        phase = times[:, None] * self._omega                    # (N, H)
        sin, cos = np.sin(phase), np.cos(phase)
        w, w2 = self._omega, self._omega ** 2
        q = self.start[0] + sin @ self.alpha.T + (1.0 - cos) @ self.beta.T
        qd = (cos * w) @ self.alpha.T + (sin * w) @ self.beta.T
        qdd = -(sin * w2) @ self.alpha.T + (cos * w2) @ self.beta.T
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    @property
    def peak_velocity(self) -> FloatArray:
        """An upper bound of |qd| per axis (3,) [m/s]."""
        return np.hypot(self.alpha, self.beta) @ self._omega

    @property
    def speed_bound(self) -> float:
        """An upper bound of the joint-space speed |qd| over the move [m/s]."""
        return float(np.linalg.norm(self.peak_velocity))

    def to_dict(self) -> dict[str, Any]:
        """The coefficients as plain lists (for a YAML or JSON file)."""
        return {'start': self.start[0].tolist(), 'period': self.period,
                'periods': self.periods, 'alpha': self.alpha.tolist(),
                'beta': self.beta.tolist()}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> 'FourierExcitation':
        """The excitation of a to_dict mapping."""
        return cls(values['start'], values['alpha'], values['beta'], values['period'],
                   values['periods'])


def _rest_basis(harmonics: int) -> tuple[FloatArray, FloatArray]:
    """Null-space bases (H, H - 1) of sum k alpha_k = 0 and sum k^2 beta_k = 0."""
    k = np.arange(1, harmonics + 1, dtype=float)
    return scipy.linalg.null_space(k[None]), scipy.linalg.null_space((k ** 2)[None])


def _design_matrices(harmonics: int, period: float, times: FloatArray) -> State:
    """Linear maps from (alpha_j, beta_j) (2H,) to q - q0, qd, qdd at `times`: (3, N, 2H)."""
    w = 2.0 * math.pi / period * np.arange(1, harmonics + 1)
    phase = times[:, None] * w
    sin, cos = np.sin(phase), np.cos(phase)
    return (np.hstack([sin, 1.0 - cos]), np.hstack([cos * w, sin * w]),
            np.hstack([-sin * w ** 2, cos * w ** 2]))


def arm_cosines(params: 'RobotParams', q: FloatArray) -> FloatArray:
    """cos phi2 of each arm at q (N, 3), from the kernel, for any q: (N, 3)."""
    out = np.empty_like(q)
    coordinates = np.ascontiguousarray(q.T)
    zero = np.zeros_like(coordinates)

    def capture(c: ArmConstants, cos2: FloatOrArray) -> FloatOrArray:
        out[:, ARM_INDEX[c.name]] = cos2
        return np.ones_like(cos2)       # no pose check here: only cos phi2 is wanted

    with np.errstate(all='ignore'):   # the rest of the pose is not wanted, even if NaN
        for c in params.arm_constants:
            arm_solve(c, coordinates, zero, zero, False, capture)
    return out


ARM_INDEX = {name: j for j, name in enumerate(AXES)}


class _Problem:
    """The optimization: variables x = per axis the free coordinates of alpha and beta."""

    def __init__(self, params: 'RobotParams', q0: ArrayLike, period: float, harmonics: int,
                 max_velocity: ArrayLike, max_acceleration: ArrayLike, max_excursion: ArrayLike,
                 clearance: float) -> None:
        self.params = params
        self.q0 = np.asarray(q0, dtype=float)
        self.period, self.harmonics = period, harmonics
        self.basis_alpha, self.basis_beta = _rest_basis(harmonics)
        self.free = 2 * (harmonics - 1)                            # per axis
        times = np.arange(SAMPLES) * period / SAMPLES
        self.objective_maps = _design_matrices(harmonics, period, times)
        fine = np.arange(CONSTRAINT_SAMPLES) * period / CONSTRAINT_SAMPLES
        self.constraint_maps = _design_matrices(harmonics, period, fine)
        self.limits = (np.asarray(max_excursion, float) * np.ones(3),
                       np.asarray(max_velocity, float) * np.ones(3),
                       np.asarray(max_acceleration, float) * np.ones(3))
        self.min_sin_sq = min(params.singularity_margin + clearance, 0.99) ** 2
        # the base parameters of the structure, from rich random states near q0
        rng = np.random.default_rng(0)
        q = self.q0 + rng.uniform(-0.02, 0.02, (200, 3))
        qd, qdd = rng.uniform(-0.5, 0.5, (200, 3)), rng.uniform(-2, 2, (200, 3))
        self.base = base_parameters(columns(params, q, qd, qdd, lenient_check(params)))

    def coefficients(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """alpha, beta (3, H) of the variables x."""
        x = x.reshape(3, self.free)
        h = self.harmonics - 1
        return x[:, :h] @ self.basis_alpha.T, x[:, h:] @ self.basis_beta.T

    def states(self, x: FloatArray, maps: State) -> State:
        alpha, beta = self.coefficients(x)
        ab = np.hstack([alpha, beta])                              # (3, 2H)
        q, qd, qdd = (m @ ab.T for m in maps)
        return self.q0 + q, qd, qdd

    def objective(self, x: FloatArray) -> float:
        """log10 of the condition number of the unit-column base regressor."""
        q, qd, qdd = self.states(x, self.objective_maps)
        Y = columns(self.params, q, qd, qdd, lenient_check(self.params))
        Yb = Y.reshape(-1, Y.shape[-1])[:, list(self.base.independent)]
        norms = np.linalg.norm(Yb, axis=0)
        if not norms.min() > 0:
            return 20.0
        s = np.linalg.svd(Yb / norms, compute_uv=False)
        return float(np.log10(s[0] / max(s[-1], 1e-300)))

    def linear_constraints(self) -> tuple[FloatArray, FloatArray]:
        """A x <= b for the excursion, velocity and acceleration limits."""
        rows: list[FloatArray] = []
        bounds: list[FloatArray] = []
        lift = scipy.linalg.block_diag(self.basis_alpha, self.basis_beta)   # (2H, free)
        for m, limit in zip(self.constraint_maps, self.limits):
            per_axis = m @ lift                                             # (N, free)
            for j in range(3):
                block = np.zeros((len(per_axis), 3 * self.free))
                block[:, j * self.free:(j + 1) * self.free] = per_axis
                rows += [block, -block]
                bounds += [np.full(len(per_axis), limit[j])] * 2
        return np.vstack(rows), np.concatenate(bounds)

    def peak_ratio(self, x: FloatArray) -> float:
        """An upper bound of the largest |q - q0|, |qd|, |qdd| over their limits, over the
        whole period (the constraints hold only at CONSTRAINT_SAMPLES).

        Each is a trigonometric polynomial f: at its peak f' = 0, so a sample within h/2
        of it is below the peak by at most max|f''| h^2 / 8, and max|f''| is at most the
        sum of its harmonics' amplitudes (k w)^2 hypot(alpha_k, beta_k) (times (k w)^n
        for the n-th derivative). Scaling x by 1 / peak_ratio puts every peak within its
        limit by construction, whatever the machine's last digits."""
        fine = np.arange(FINE_SAMPLES) * self.period / FINE_SAMPLES
        h = self.period / FINE_SAMPLES
        q, qd, qdd = self.states(x, _design_matrices(self.harmonics, self.period, fine))
        alpha, beta = self.coefficients(x)
        w = 2.0 * math.pi / self.period * np.arange(1, self.harmonics + 1)
        amplitude = np.hypot(alpha, beta)                              # (3, H)
        ratio = 0.0
        for n, (values, limit) in enumerate(zip((q - self.q0, qd, qdd), self.limits)):
            curvature = amplitude @ w ** (n + 2)                       # (3,) max |f''|
            peak = np.abs(values).max(axis=0) + curvature * h ** 2 / 8.0
            ratio = max(ratio, float((peak / limit).max()))
        return ratio * (1.0 + 1e-12)   # the rounding of the bound itself

    def fine_clearance(self, x: FloatArray) -> float:
        """The smallest sin^2 phi2 - (margin + clearance)^2 over arms on the fine sampling,
        less CLEARANCE_SLACK (what a sin^2 phi2 can dip between two fine samples)."""
        fine = np.arange(FINE_SAMPLES) * self.period / FINE_SAMPLES
        q = self.states(x, _design_matrices(self.harmonics, self.period, fine))[0]
        cos2 = arm_cosines(self.params, q)
        return float((1.0 - cos2 ** 2 - self.min_sin_sq).min()) - CLEARANCE_SLACK

    def workspace(self, x: FloatArray) -> FloatArray:
        """sin^2 phi2 - (margin + clearance)^2 >= 0 at every fine sample and arm."""
        q = self.states(x, self.constraint_maps)[0]
        cos2 = arm_cosines(self.params, q)
        return (1.0 - cos2 ** 2 - self.min_sin_sq).ravel()

    def workspace_jacobian(self, x: FloatArray) -> FloatArray:
        q = self.states(x, self.constraint_maps)[0]
        cos2 = arm_cosines(self.params, q)                          # (N, 3 arms)
        lift = scipy.linalg.block_diag(self.basis_alpha, self.basis_beta)
        dq_dx = self.constraint_maps[0] @ lift                      # (N, free), per axis
        n = len(q)
        jac = np.zeros((n, 3, 3 * self.free))
        for a, c in enumerate(self.params.arm_constants):
            for axis, offset in ((c.u, c.rho_offset_u), (c.w, c.rho_offset_w)):
                # d cos2 / d q_axis = 2 rho_axis / (2 l2 l3)
                dcos = 2.0 * (q[:, axis] + offset) * c.inv_2l2l3
                jac[:, a, axis * self.free:(axis + 1) * self.free] += (
                    (-2.0 * cos2[:, a] * dcos)[:, None] * dq_dx)
        return jac.reshape(n * 3, -1)


def design_excitation(params: 'RobotParams', q0: ArrayLike, period: float = PERIOD,
                      periods: int = PERIODS, harmonics: int = HARMONICS,
                      max_velocity: ArrayLike = MAX_VELOCITY,
                      max_acceleration: ArrayLike = MAX_ACCELERATION,
                      max_excursion: ArrayLike = MAX_EXCURSION, clearance: float = CLEARANCE,
                      iterations: int = ITERATIONS,
                      seed: int = 0) -> tuple['FourierExcitation', float]:
    """An excitation for `params` from rest at q0, optimized for the regressor's condition.

    Args:
        params: RobotParams (the nominal robot: its geometry, limits and friction bands).
        q0: start and end position (3,) [m].
        period: base period [s]; periods: how many (duration = period * periods).
        harmonics: number of harmonics per axis (>= 3).
        max_velocity, max_acceleration: kinematic limits, scalar or (3,) [m/s, m/s^2]
            (the velocity is also kept within the drives' velocity_limit).
        max_excursion: largest |q - q0| per axis, scalar or (3,) [m].
        clearance: added to params.singularity_margin on every arm's |sin phi2|.
        iterations: SLSQP iterations at most.
        seed: of the random start.

    Returns:
        (FourierExcitation, condition number of its base regressor over one period).

    Raises:
        TrajectoryError: bad arguments, or no excitation within the limits was found.
        OutOfReachError, SingularityError: q0 itself is not a pose with the clearance.
        DriveLimitError: the optimized move needs more force than a drive is rated for.
    """
    if int(harmonics) != harmonics or harmonics < 3:
        raise TrajectoryError(f'harmonics: expected an integer >= 3, got {harmonics!r}')
    for name, value in (('max_velocity', max_velocity), ('max_acceleration', max_acceleration),
                        ('max_excursion', max_excursion), ('period', period)):
        if not (np.all(np.isfinite(value)) and np.all(np.asarray(value) > 0)):
            raise TrajectoryError(f'{name}: expected values > 0, got {value!r}')
    speeds = np.minimum(np.asarray(max_velocity, float) * np.ones(3), params.velocity_limits)
    problem = _Problem(params, q0, float(period), int(harmonics), speeds,
                       max_acceleration, max_excursion, float(clearance))
    if problem.workspace(np.zeros(3 * problem.free)).min() < 0:
        raise TrajectoryError(f'start q0={problem.q0.tolist()}: an arm is within the '
                              f'singularity margin plus the clearance {clearance} there')
    A, b = problem.linear_constraints()
    x0 = _feasible_start(problem, A, b, np.random.default_rng(seed))
    result = scipy.optimize.minimize(
        problem.objective, x0, method='SLSQP',
        constraints=[{'type': 'ineq', 'fun': lambda x: b - A @ x, 'jac': lambda x: -A},
                     {'type': 'ineq', 'fun': problem.workspace,
                      'jac': problem.workspace_jacobian}],
        options={'maxiter': int(iterations), 'ftol': 1e-6})
    x = result.x
    x = _shrink_into(problem, A, b, result.x)   # SLSQP may stop a hair outside a limit
    if problem.objective(x) > problem.objective(x0):
        x = x0   # it did worse than its feasible start
    x = x / max(1.0, problem.peak_ratio(x))     # peaks between the constraint samples
    x = _keep_clearance(problem, x)
    alpha, beta = problem.coefficients(x)
    excitation = FourierExcitation(q0, alpha, beta, period, periods)
    check_move(params, excitation)
    return excitation, 10.0 ** problem.objective(x)


def _keep_clearance(problem: _Problem, x: FloatArray) -> FloatArray:
    """x, or x scaled down (towards q0, which has the clearance) until the fine sampling
    keeps the clearance too."""
    if problem.fine_clearance(x) >= 0:
        return x
    low, high = 0.0, 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if problem.fine_clearance(middle * x) >= 0 else (low, middle)
    if low == 0.0:
        raise TrajectoryError('no excitation keeps the clearance: q0 itself is within '
                              f'{CLEARANCE_SLACK:g} of it in sin^2 phi2')
    return low * x


def _feasible_start(problem: _Problem, A: FloatArray, b: FloatArray,
                    rng: np.random.Generator) -> FloatArray:
    """Random coefficients scaled to 90 % of the kinematic limits (within the workspace)."""
    x = rng.normal(size=3 * problem.free)
    return _largest_scale(problem, A, b, x, fraction=0.9) * x


def _shrink_into(problem: _Problem, A: FloatArray, b: FloatArray, x: FloatArray) -> FloatArray:
    """x, or x scaled down until every constraint holds."""
    return x if _feasible(problem, A, b, x) else _largest_scale(problem, A, b, x) * x


def _feasible(problem: _Problem, A: FloatArray, b: FloatArray, x: FloatArray,
              fraction: float = 1.0) -> bool:
    return bool((A @ x <= fraction * b + 1e-12).all()
                and problem.workspace(x).min() >= 0)


def _largest_scale(problem: _Problem, A: FloatArray, b: FloatArray, x: FloatArray,
                   fraction: float = 1.0) -> float:
    """The largest scale s (to 1e-12 relative) with s x within every constraint."""
    low, high = 0.0, 1.0
    while _feasible(problem, A, b, high * x, fraction) and high < 1e6:
        low, high = high, 2.0 * high
    for _ in range(50):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _feasible(problem, A, b, middle * x, fraction) \
            else (low, middle)
    if low == 0.0:
        raise TrajectoryError('no excitation within the limits: every direction leaves the '
                              'workspace at once')
    return low


def joint_trajectory(excitation: Move, joint_names: Iterable[str],
                     spacing: float = SPACING) -> dict[str, Any]:
    """The excitation as a trajectory_msgs/JointTrajectory (nested dict, as ``ros2 topic pub``
    and `nodes.convert.fill_message` take it): a point every `spacing` [s] from 0 to the
    duration (the last point at the duration), with positions [m], velocities [m/s] and
    accelerations [m/s^2] rounded to 1e-7 m, 1e-7 m/s and 1e-6 m/s^2; header stamp 0 (ROS:
    start on receipt)."""
    if not spacing > 0:
        raise TrajectoryError(f'spacing: expected > 0 s, got {spacing!r}')
    count = max(1, int(math.ceil(excitation.duration / spacing - 1e-9)))
    times = np.minimum(np.arange(count + 1) * spacing, excitation.duration)
    q, qd, qdd = excitation.at(times)
    points = []
    for t, p, v, a in zip(times.tolist(), np.round(q, 7).tolist(), np.round(qd, 7).tolist(),
                          np.round(qdd, 6).tolist()):
        ns = int(round(t * NS_PER_S))
        points.append({'positions': p, 'velocities': [x + 0.0 for x in v],
                       'accelerations': [x + 0.0 for x in a],
                       'time_from_start': {'sec': ns // NS_PER_S, 'nanosec': ns % NS_PER_S}})
    return {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
            'joint_names': list(joint_names), 'points': points}


def _flow(value: object) -> str:
    """A YAML flow-style rendering of a point (numbers as Python writes them, floats with a
    '.': YAML 1.1, which PyYAML and so `ros2 topic pub` read, takes 9e-05 for a string)."""
    if isinstance(value, dict):
        return '{' + ', '.join(f'{k}: {_flow(v)}' for k, v in value.items()) + '}'
    if isinstance(value, list):
        return '[' + ', '.join(_flow(v) for v in value) + ']'
    text = repr(value)
    if isinstance(value, float) and '.' not in text and 'e' in text:
        mantissa, exponent = text.split('e')
        text = f'{mantissa}.0e{exponent}'
    return text


def joint_trajectory_yaml(message: Mapping[str, Any], comment: str = '') -> str:
    """YAML text of a JointTrajectory dict, one line per point, `comment` on top."""
    header = ''.join(f'# {line}'.rstrip() + '\n' for line in comment.splitlines())
    names = ', '.join(yaml.safe_dump(n).strip().removesuffix('...').strip()
                      for n in message['joint_names'])
    lines = [f'header: {{stamp: {_flow(message["header"]["stamp"])}, frame_id: \'\'}}',
             f'joint_names: [{names}]', 'points:']
    lines += [f'  - {_flow(point)}' for point in message['points']]
    return header + '\n'.join(lines) + '\n'


def write_joint_trajectory(path: str | os.PathLike[str], excitation: Move,
                           joint_names: Iterable[str], spacing: float = SPACING,
                           comment: str = '') -> int:
    """Write the JointTrajectory YAML of `excitation` to `path`; returns its size [bytes].

    `ros2 topic pub --once /topic trajectory_msgs/msg/JointTrajectory "$(cat path)"` sends it;
    one argument is at most 128 kB on Linux (60 s at the default 0.1 s spacing: about 90 kB).
    """
    text = joint_trajectory_yaml(joint_trajectory(excitation, joint_names, spacing), comment)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return len(text.encode())


__all__ = ['CLEARANCE', 'HARMONICS', 'ITERATIONS', 'MAX_ACCELERATION', 'MAX_EXCURSION',
           'MAX_VELOCITY', 'PERIOD', 'PERIODS', 'SPACING', 'FourierExcitation', 'arm_cosines',
           'design_excitation', 'joint_trajectory', 'joint_trajectory_yaml',
           'write_joint_trajectory']
