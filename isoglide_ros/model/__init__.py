"""The robot: its parameters, geometry, kinematics and dynamics (no ROS).

- :mod:`~isoglide_ros.model.params`: the parameter schema (RobotParams and its sections);
- :mod:`~isoglide_ros.model.arm`: one arm in closed form, the kernel of what follows;
- :mod:`~isoglide_ros.model.kinematics`: geometry, passive joints and Jacobians;
- :mod:`~isoglide_ros.model.dynamics`: inverse and direct dynamics, friction, M(q);
- :mod:`~isoglide_ros.model.transmission`: transmission, motor torque, CiA 402 offsets;
- :mod:`~isoglide_ros.model.joints`: joint names to array order;
- :mod:`~isoglide_ros.model.paper`: the paper's test move and force levels;
- :mod:`~isoglide_ros.model.types`: the type aliases of the annotations (not re-exported).

The package re-exports its modules' public names (dynamics.CHUNK, a tuning constant, stays
in its module). Every module is imported with the package: each of them needs the others.
"""

from isoglide_ros.model.arm import (
    ARM_AXES, ARM_NAMES, ArmConstants, ArmResult, ArmSolution, PoseCheck, arm_constants,
    arm_mass, arm_solve, refuse, single_check)
from isoglide_ros.model.dynamics import (
    batch_forces, bias_forces, drive_forces, forward_dynamics, friction_forces, gravity_forces,
    inverse_dynamics, mass_matrix, state_forces, state_friction, state_mass_bias)
from isoglide_ros.model.joints import joint_indices, joint_permutation
from isoglide_ros.model.kinematics import (
    as_state_set, as_states, batch_check, direct_geometry, inverse_geometry,
    passive_accelerations, passive_angles, passive_jacobians, passive_rates, solve_arms)
from isoglide_ros.model.paper import DURATION, P1, P2, PAPER_LEVELS, force_levels, paper_move
from isoglide_ros.model.params import (
    ArmParams, DriveParams, FrictionParams, LinkParams, ParameterSpec, PlatformParams,
    RobotParams, TransmissionParams, deep_merge, parameter_specs, with_arms)
from isoglide_ros.model.transmission import (
    Transmission, cia402_offsets, joint_efforts, motor_state, motor_torques,
    state_forces_of_torques, state_offsets, state_torques, transmissions)

__all__ = [
    # params
    'ArmParams', 'DriveParams', 'FrictionParams', 'LinkParams', 'ParameterSpec',
    'PlatformParams', 'RobotParams', 'TransmissionParams', 'deep_merge', 'parameter_specs',
    'with_arms',
    # transmission
    'Transmission', 'cia402_offsets', 'joint_efforts', 'motor_state', 'motor_torques',
    'state_forces_of_torques', 'state_offsets', 'state_torques', 'transmissions',
    # arm
    'ARM_AXES', 'ARM_NAMES', 'ArmConstants', 'ArmResult', 'ArmSolution', 'PoseCheck',
    'arm_constants', 'arm_mass', 'arm_solve', 'refuse', 'single_check',
    # kinematics
    'as_state_set', 'as_states', 'batch_check', 'direct_geometry', 'inverse_geometry',
    'passive_accelerations', 'passive_angles', 'passive_jacobians', 'passive_rates',
    'solve_arms',
    # dynamics
    'batch_forces', 'bias_forces', 'drive_forces', 'forward_dynamics', 'friction_forces',
    'gravity_forces', 'inverse_dynamics', 'mass_matrix', 'state_forces', 'state_friction',
    'state_mass_bias',
    # joints
    'joint_indices', 'joint_permutation',
    # paper
    'DURATION', 'P1', 'P2', 'PAPER_LEVELS', 'force_levels', 'paper_move',
]
