"""The nodes' own parameters: one schema per node, as the robot's (isoglide_ros.schema).

Each dataclass is the single place where a node parameter's default, unit, range and
meaning are written: the node declares its ROS parameters from it (descriptors with
ranges), validates a change as a whole set against it, and doc/nodes.md's tables are
generated from it (``python -m isoglide_ros.tools.parameter_tables``). No ROS import.
"""

from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping

from isoglide_ros.errors import ParameterError
from isoglide_ros.model.paper import DURATION, P1
from isoglide_ros.planning.feedforward import MODEL_TERMS
from isoglide_ros.planning.planner import GENERATORS
from isoglide_ros.schema import from_flat, parameter_specs, setting, validate


ACCELERATION_SOURCES = ('differentiate', 'trajectory')
START_FROM = ('measured', 'initial_position')
MIN_EFFORT_TOLERANCE = 1e-4   # N: finer asks for thousands of points, below any drive's use


def _diagnostics_period() -> Any:
    return setting(1.0, 's', 'period of the /diagnostics status', 'range', limits=(0.1, 60.0),
                   read_only=True)


def _autostart() -> Any:
    return setting(True, '-', 'configure and activate at start (ros2 run as one command); '
                   'false: wait for the lifecycle transitions (ros2 lifecycle set, a launch '
                   'file)', 'flag', read_only=True)


def _cia402_offsets() -> Any:
    return setting(False, '-', 'with a transmission, also publish cia402_offsets (JointState: '
                   'velocity = the CiA 402 velocity offset 0x60B1 in the drive\'s '
                   'velocity_unit, effort = the torque offset 0x60B2 in per mille of '
                   'rated_torque; doc/drives.md) beside motor_feedforward', 'flag',
                   read_only=True)


def _model_terms(what: str) -> Any:
    return setting('full', '-', f'{what}: full (rigid body and friction: what the drives '
                   'deliver), rigid_body (inverse dynamics without friction) or gravity_only '
                   '(the forces that hold the robot still at q)', 'choice', choices=MODEL_TERMS)


@dataclass(frozen=True)
class TrajectoryNodeSettings:
    """trajectory_node: goals in, a setpoint stream out."""

    generator: str = setting(
        'quintic', '-', 'quintic: fifth-degree polynomial per axis (the paper\'s move); '
        'ruckig: time-optimal within the kinematic limits, jerk-limited, axes synchronized; '
        'time_optimal: the shortest timing of the straight path within the drives\' force '
        'and velocity ratings (and max_velocity, max_acceleration)', 'choice',
        choices=GENERATORS)
    rate: float = setting(500.0, 'Hz', 'setpoint rate', 'range', limits=(1.0, 10000.0))
    max_velocity: tuple = setting((0.2, 0.2, 0.2), 'm/s', 'per-axis velocity limit a, b, c '
                                  '(bounds time_optimal too)', 'positive', size=3)
    max_acceleration: tuple = setting((0.5, 0.5, 0.5), 'm/s^2', 'per-axis acceleration '
                                      'limit a, b, c (bounds time_optimal too)', 'positive',
                                      size=3)
    max_jerk: tuple = setting((5.0, 5.0, 5.0), 'm/s^3', 'per-axis jerk limit a, b, c '
                              '(ruckig)', 'positive', size=3)
    duration: float = setting(DURATION, 's', 'quintic move duration; 0: the shortest within '
                              'max_velocity and max_acceleration; a duration that breaks a '
                              'limit is refused', 'range', limits=(0.0, 7000.0))
    start_from: str = setting(
        'measured', '-', 'where the stream starts on activation: measured (hold the first '
        'fresh joint_states; nothing is published until one comes) or initial_position (for '
        'runs without joint_states)', 'choice', choices=START_FROM, read_only=True)
    initial_position: tuple = setting(P1, 'm', 'joint position q (a, b, c) held at start '
                                      'with start_from initial_position', 'finite', size=3,
                                      read_only=True)
    goals: tuple = setting((), 'm', 'start-up joint goals, run once in order from where the '
                           'stream starts: a flat list q1a, q1b, q1c, q2a, ... (empty: none)',
                           'triples', read_only=True)
    path_tolerance: float = setting(
        0.02, 'm', 'largest following error per axis while moving: the measured q at its '
        'stamp against the setpoint planned for that stamp; beyond, the move is aborted '
        '(0: not checked)', 'range', limits=(0.0, 1.0))
    goal_tolerance: float = setting(
        0.005, 'm', 'largest distance per axis to the goal, at rest, by goal_time after the '
        'planned end; beyond, the move is aborted (0: not checked)', 'range',
        limits=(0.0, 1.0))
    goal_time: float = setting(
        1.0, 's', 'how long after the planned end the robot may take to settle within '
        'goal_tolerance (0: the goal is not checked)', 'range', limits=(0.0, 60.0))
    state_timeout: float = setting(
        0.2, 's', 'oldest joint_states accepted while moving (by receive time), and the '
        'freshness a state needs to start from; beyond, the move is aborted (0: not '
        'checked)', 'range', limits=(0.0, 10.0))
    stopped_velocity_tolerance: float = setting(
        0.01, 'm/s', 'largest |qd| per axis of a robot at rest, for the goal check', 'range',
        limits=(1e-6, 1.0))
    autostart: bool = _autostart()
    publish_feedforward: bool = setting(
        False, '-', 'also publish joint_feedforward (position, velocity, effort = the drive '
        'forces) for each setpoint, from its exact planned qdd, as the dynamics node would: '
        'one process and one tick for setpoints and forces', 'flag', read_only=True)
    model_terms: str = _model_terms('forces of joint_feedforward and planned_trajectory')
    publish_cia402_offsets: bool = _cia402_offsets()
    diagnostics_period: float = _diagnostics_period()
    publish_planned_trajectory: bool = setting(
        False, '-', 'also publish each accepted move on planned_trajectory as one '
        'JointTrajectory (positions, velocities, accelerations, efforts of model_terms) a '
        'JTC can run by itself', 'flag', read_only=True)
    effort_tolerance: float = setting(
        0.01, 'N', 'planned_trajectory: points are added until JTC\'s linear interpolation '
        'of the efforts stays within this of the model\'s force', 'range',
        limits=(MIN_EFFORT_TOLERANCE, 1000.0))
    start_tolerance: float = setting(
        1e-4, 'm', 'joint_trajectory: largest distance per axis between the current '
        'setpoint and where a trajectory starting at or before it takes over (JTC jumps '
        'there)', 'range', limits=(0.0, 0.01))
    start_velocity_tolerance: float = setting(
        1e-3, 'm/s', 'joint_trajectory: the same for the velocity there', 'range',
        limits=(0.0, 0.1))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class DynamicsNodeSettings:
    """dynamics_node: joint setpoints in, feedforward forces out."""

    acceleration_source: str = setting(
        'differentiate', '-', 'differentiate: subscribe joint_setpoints (JointState) and '
        'reconstruct qdd from the velocities; trajectory: subscribe joint_setpoints_full '
        '(JointTrajectory with accelerations, exact)', 'choice',
        choices=ACCELERATION_SOURCES, read_only=True)
    model_terms: str = _model_terms('forces of joint_feedforward and trajectory_out')
    publish_cia402_offsets: bool = _cia402_offsets()
    max_acceleration: float = setting(
        0.0, 'm/s^2', 'largest plausible |qdd| of an axis, checked before the model; a '
        'setpoint beyond is refused (acceleration_implausible); 0: no cap (a setpoint whose '
        'force is beyond twice a drive\'s force_limit is refused anyway)', 'range',
        limits=(0.0, 1e5))
    stale_after: float = setting(
        0.05, 's', 'when the node falls behind, a setpoint older than the newest one waiting '
        'by more than this gets no force (stale: counted, its velocity still enters the '
        'history); 0: never', 'range', limits=(0.0, 60.0))
    min_stamp_spacing: float = setting(
        1e-4, 's', 'closest spacing of two setpoints; a setpoint closer to the last is '
        'dropped (stamp_too_close: a stamp glitch, two publishers on one topic)', 'range',
        limits=(0.0, 1.0))
    stamp_gap_timeout: float = setting(
        0.1, 's', 'longest stamp spacing within one setpoint stream; a longer gap restarts '
        'the acceleration history', 'range', limits=(1e-4, 60.0))
    diagnostics_period: float = _diagnostics_period()
    effort_tolerance: float = setting(
        0.0, 'N', 'trajectory_out: points are inserted until JTC\'s linear interpolation of '
        'the efforts stays within this of the model\'s force along the spline; 0: the '
        'points as given, efforts at the points only', 'range', limits=(0.0, 1000.0),
        zero_or_at_least=MIN_EFFORT_TOLERANCE)
    autostart: bool = _autostart()

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class SimulatorNodeSettings:
    """simulator_node: a simulated robot driven by joint_feedforward."""

    rate: float = setting(2000.0, 'Hz', 'internal integration rate: fixed RK4 step 1 / rate',
                          'range', limits=(10.0, 20000.0), read_only=True)
    publish_rate: float = setting(500.0, 'Hz', 'rate of joint_states, at most rate', 'range',
                                  limits=(1.0, 20000.0), read_only=True)
    delay: float = setting(0.02, 's', 'the simulated time runs this far behind the clock, '
                           'so that a command arriving late by less acts at its stamp',
                           'range', limits=(0.0, 1.0), read_only=True)
    kp: tuple = setting((2000.0,) * 3, 'N/m', 'drive position gains Kp a, b, c',
                        'nonnegative', size=3)
    kd: tuple = setting((200.0,) * 3, 'N*s/m', 'drive velocity gains Kd a, b, c',
                        'nonnegative', size=3)
    initial_position: tuple = setting(P1, 'm', 'start position q; setting it resets the '
                                      'robot there, at rest (it must be reachable)', 'finite',
                                      size=3)
    feedforward: bool = setting(True, '-', 'add the command effort to the PD (false: the PD '
                                'alone)', 'flag')
    diagnostics_period: float = _diagnostics_period()
    effort_noise: float = setting(0.0, 'N', 'standard deviation of the noise on the measured '
                                  'effort', 'range', limits=(0.0, 1e4))
    velocity_noise: float = setting(0.0, 'm/s', 'standard deviation of the noise on the '
                                    'measured velocity', 'range', limits=(0.0, 10.0))
    position_resolution: float = setting(0.0, 'm', 'measured positions are rounded to '
                                         'multiples of it (0: exact)', 'range',
                                         limits=(0.0, 0.1))
    noise_seed: int = setting(0, '-', 'seed of the measurement noise generator', 'integer',
                              limits=(0, 2 ** 31 - 1), read_only=True)

    def __post_init__(self) -> None:
        validate(self)
        if self.publish_rate > self.rate:
            raise ParameterError(f'publish_rate: must be <= rate = {self.rate:g} Hz, '
                                 f'got {self.publish_rate:g}')


@dataclass(frozen=True)
class RobotStateNodeSettings:
    """robot_state_node: the active joints in; every joint, TF, the description and the
    force arrows out (doc/description.md)."""

    publish_tf: bool = setting(
        True, '-', 'publish the tree\'s transforms on /tf and /tf_static, as '
        'robot_state_publisher would from full_joint_states (false where it runs)', 'flag',
        read_only=True)
    publish_robot_description: bool = setting(
        True, '-', 'publish the URDF made from the robot parameters on robot_description '
        '(transient local; false where robot_state_publisher publishes it)', 'flag',
        read_only=True)
    publish_period: float = setting(
        0.05, 's', 'shortest spacing of /tf and of the force arrows (full_joint_states goes '
        'out for every joint state)', 'range', limits=(0.0, 10.0))
    arrow_length: float = setting(0.4, 'm', 'length of a force arrow at its drive\'s '
                                  'force_limit', 'range', limits=(0.01, 10.0))

    def __post_init__(self) -> None:
        validate(self)


# node name -> its settings schema (the executables of the package that take parameters)
NODE_SETTINGS: Mapping[str, type] = {
    'trajectory_node': TrajectoryNodeSettings,
    'dynamics_node': DynamicsNodeSettings,
    'simulator_node': SimulatorNodeSettings,
    'robot_state_node': RobotStateNodeSettings,
}


def settings_from_flat(cls: type, values: Mapping[str, Any]) -> Any:
    """Settings of `cls` from ROS parameter values (names outside the schema refused)."""
    return from_flat(cls, values)


def setting_names(cls: type) -> tuple:
    """The parameter names of a settings schema."""
    return tuple(spec.name for spec in parameter_specs(cls))


__all__ = ['ACCELERATION_SOURCES', 'START_FROM', 'DynamicsNodeSettings', 'GENERATORS',
           'MIN_EFFORT_TOLERANCE', 'NODE_SETTINGS', 'RobotStateNodeSettings',
           'SimulatorNodeSettings',
           'TrajectoryNodeSettings', 'setting_names', 'settings_from_flat']
