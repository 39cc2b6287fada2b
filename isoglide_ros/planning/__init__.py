"""Moves, their timing and checks, and what a drive is commanded (no ROS).

- :mod:`~isoglide_ros.planning.move`: the Move protocol every trajectory follows;
- :mod:`~isoglide_ros.planning.trajectory`: quintic and Ruckig moves, path checks;
- :mod:`~isoglide_ros.planning.time_optimal`: the time-optimal straight line within the
  drives' limits (its discretized timing problem: :mod:`~isoglide_ros.planning.line_timing`,
  not re-exported);
- :mod:`~isoglide_ros.planning.jtc`: a JointTrajectory as ros2_control's JTC runs it, efforts;
- :mod:`~isoglide_ros.planning.feedforward`: a state's drive command, a move's drive checks;
- :mod:`~isoglide_ros.planning.acceleration_estimator`: qdd from stamped velocities;
- :mod:`~isoglide_ros.planning.planner`: ``plan(generator, params, start, goal, limits)``;
- the policies of a setpoint stream: :mod:`~isoglide_ros.planning.setpoint_clock` (the grid of
  planned times), :mod:`~isoglide_ros.planning.stamp_filter` (which stamps reach the model),
  :mod:`~isoglide_ros.planning.motion` (what the stream follows),
  :mod:`~isoglide_ros.planning.takeover` (JTC's take-over of a whole trajectory),
  :mod:`~isoglide_ros.planning.supervisor` (whether the robot follows: tolerances, timeout).

The package re-exports its modules' public names (tuning constants and defaults stay in
their modules). A module is imported when one of its names is first used: a setpoint
stream needs feedforward alone, not Ruckig and the time-optimal planner.
"""

from typing import TYPE_CHECKING

from isoglide_ros.lazy import lazy_exports

if TYPE_CHECKING:
    from isoglide_ros.planning.acceleration_estimator import (
        START_ASSUMED, START_TWO_POINT, THREE_POINT, AccelerationEstimator, differentiate,
        three_point_weights)
    from isoglide_ros.planning.feedforward import (
        MODEL_TERMS, Feedforward, check_drive_limits, check_move, checked_efforts,
        model_efforts, model_forces, shortest_quintic, state_command)
    from isoglide_ros.planning.jtc import (
        KINDS, AnnotatedTrajectory, JointTrajectorySpline, annotate_trajectory,
        check_trajectory, move_trajectory)
    from isoglide_ros.planning.motion import Motion
    from isoglide_ros.planning.move import Move
    from isoglide_ros.planning.planner import (
        GENERATORS, Limits, plan, plan_trajectory, refusal_fields, resends_goal)
    from isoglide_ros.planning.setpoint_clock import SetpointClock, Tick
    from isoglide_ros.planning.stamp_filter import StampFilter
    from isoglide_ros.planning.takeover import Tolerances, TrajectoryArrays, take_over
    from isoglide_ros.planning.supervisor import (
        MeasuredState, SupervisionLimits, Supervisor, Violation)
    from isoglide_ros.planning.time_optimal import (
        TimeOptimalTrajectory, plan_stop, plan_time_optimal)
    from isoglide_ros.planning.trajectory import (
        QuinticTrajectory, Remainder, RuckigTrajectory, as_vector, axis_limits, check_path,
        first_workspace_failure, holding, path_spacing, plan_quintic, plan_ruckig,
        raise_path_failure, sample_path)

__all__ = [
    'START_ASSUMED', 'START_TWO_POINT', 'THREE_POINT', 'AccelerationEstimator', 'differentiate',
    'three_point_weights',
    'MODEL_TERMS', 'Feedforward', 'check_drive_limits', 'check_move', 'checked_efforts',
    'model_efforts', 'model_forces', 'shortest_quintic', 'state_command',
    'KINDS', 'AnnotatedTrajectory', 'JointTrajectorySpline', 'annotate_trajectory',
    'check_trajectory', 'move_trajectory',
    'Motion', 'Move',
    'GENERATORS', 'Limits', 'plan', 'plan_trajectory', 'refusal_fields', 'resends_goal',
    'SetpointClock', 'Tick', 'StampFilter', 'Tolerances', 'TrajectoryArrays', 'take_over',
    'MeasuredState', 'SupervisionLimits', 'Supervisor', 'Violation',
    'TimeOptimalTrajectory', 'plan_stop', 'plan_time_optimal',
    'QuinticTrajectory', 'Remainder', 'RuckigTrajectory', 'as_vector', 'axis_limits',
    'check_path', 'first_workspace_failure', 'holding', 'path_spacing', 'plan_quintic',
    'plan_ruckig', 'raise_path_failure', 'sample_path',
]

# where each name comes from (ruff checks __all__ against the imports above, this against
# __all__)
_EXPORTS = {
    'acceleration_estimator': ('START_ASSUMED', 'START_TWO_POINT', 'THREE_POINT',
                               'AccelerationEstimator', 'differentiate', 'three_point_weights'),
    'feedforward': ('MODEL_TERMS', 'Feedforward', 'check_drive_limits', 'check_move',
                    'checked_efforts', 'model_efforts', 'model_forces', 'shortest_quintic',
                    'state_command'),
    'jtc': ('KINDS', 'AnnotatedTrajectory', 'JointTrajectorySpline', 'annotate_trajectory',
            'check_trajectory', 'move_trajectory'),
    'motion': ('Motion',),
    'move': ('Move',),
    'planner': ('GENERATORS', 'Limits', 'plan', 'plan_trajectory', 'refusal_fields',
                'resends_goal'),
    'setpoint_clock': ('SetpointClock', 'Tick'),
    'stamp_filter': ('StampFilter',),
    'takeover': ('Tolerances', 'TrajectoryArrays', 'take_over'),
    'supervisor': ('MeasuredState', 'SupervisionLimits', 'Supervisor', 'Violation'),
    'time_optimal': ('TimeOptimalTrajectory', 'plan_stop', 'plan_time_optimal'),
    'trajectory': ('QuinticTrajectory', 'Remainder', 'RuckigTrajectory', 'as_vector',
                   'axis_limits', 'check_path', 'first_workspace_failure', 'holding',
                   'path_spacing', 'plan_quintic', 'plan_ruckig', 'raise_path_failure',
                   'sample_path'),
}
if not TYPE_CHECKING:   # (the type checker reads the imports above instead)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__)
