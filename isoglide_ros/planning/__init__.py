"""Moves, their timing and checks, and what a drive is commanded (no ROS).

- :mod:`~isoglide_ros.planning.move`: the Move protocol every trajectory follows;
- :mod:`~isoglide_ros.planning.trajectory`: quintic and Ruckig moves, path checks;
- :mod:`~isoglide_ros.planning.time_optimal`: the time-optimal straight line within the
  drives' limits (its discretized timing problem: :mod:`~isoglide_ros.planning.line_timing`,
  not re-exported);
- :mod:`~isoglide_ros.planning.jtc`: a JointTrajectory as ros2_control's JTC runs it, efforts;
- :mod:`~isoglide_ros.planning.feedforward`: a state's drive command, a move's drive checks;
- :mod:`~isoglide_ros.planning.acceleration_estimator`: qdd from stamped velocities.

The package re-exports its modules' public names (tuning constants and defaults stay in
their modules). A module is imported when one of its names is first used: a setpoint
stream needs feedforward alone, not Ruckig and the time-optimal planner.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from isoglide_ros.planning.acceleration_estimator import (
        START_ASSUMED, START_TWO_POINT, THREE_POINT, AccelerationEstimator, differentiate,
        three_point_weights)
    from isoglide_ros.planning.feedforward import (
        MODEL_TERMS, Feedforward, check_drive_limits, check_move, model_forces,
        shortest_quintic, state_command)
    from isoglide_ros.planning.jtc import (
        KINDS, AnnotatedTrajectory, JointTrajectorySpline, annotate_trajectory,
        check_trajectory, move_trajectory)
    from isoglide_ros.planning.move import Move
    from isoglide_ros.planning.time_optimal import TimeOptimalTrajectory, plan_time_optimal
    from isoglide_ros.planning.trajectory import (
        QuinticTrajectory, Remainder, RuckigTrajectory, as_vector, axis_limits, check_path,
        first_workspace_failure, holding, path_spacing, plan_quintic, plan_ruckig,
        raise_path_failure, sample_path)

__all__ = [
    'START_ASSUMED', 'START_TWO_POINT', 'THREE_POINT', 'AccelerationEstimator', 'differentiate',
    'three_point_weights',
    'MODEL_TERMS', 'Feedforward', 'check_drive_limits', 'check_move', 'model_forces',
    'shortest_quintic', 'state_command',
    'KINDS', 'AnnotatedTrajectory', 'JointTrajectorySpline', 'annotate_trajectory',
    'check_trajectory', 'move_trajectory',
    'Move',
    'TimeOptimalTrajectory', 'plan_time_optimal',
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
                    'model_forces', 'shortest_quintic', 'state_command'),
    'jtc': ('KINDS', 'AnnotatedTrajectory', 'JointTrajectorySpline', 'annotate_trajectory',
            'check_trajectory', 'move_trajectory'),
    'move': ('Move',),
    'time_optimal': ('TimeOptimalTrajectory', 'plan_time_optimal'),
    'trajectory': ('QuinticTrajectory', 'Remainder', 'RuckigTrajectory', 'as_vector',
                   'axis_limits', 'check_path', 'first_workspace_failure', 'holding',
                   'path_spacing', 'plan_quintic', 'plan_ruckig', 'raise_path_failure',
                   'sample_path'),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
assert sorted(_MODULE_OF) == sorted(__all__), 'planning: __all__ and _EXPORTS differ'

if not TYPE_CHECKING:   # (the type checker reads the imports above instead)
    def __getattr__(name: str) -> Any:
        """A re-exported name: imports its module on first use."""
        if name not in _MODULE_OF:
            raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
        value = getattr(importlib.import_module(f'{__name__}.{_MODULE_OF[name]}'), name)
        globals()[name] = value     # found directly from now on
        return value

    def __dir__() -> list[str]:
        return sorted(set(globals()) | set(__all__))
