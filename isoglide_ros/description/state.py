"""Every joint of the description from the active ones, and the transforms of the tree (no ROS).

`full_joint_states` is what robot_state_publisher needs to place every link of the URDF:
the three sliders as measured, the passive joints from this package's kinematics
(model.kinematics.passive_angles and passive_rates, the closed-form kernel), and
phi3_j = -(phi1_j + phi2_j), which keeps each end link oriented as its slider.

`joint_transforms` is what robot_state_publisher computes from them (its
``publishTransforms``: per joint, the child link's frame in the parent's, origin * motion),
and `link_poses` the links in the base frame. The robot_state node publishes the first on
/tf where no robot_state_publisher runs.
"""

import math
from collections.abc import Mapping, Sequence

import numpy as np

from isoglide_ros.description.tree import BASE, Description, Joint, passive_joint_names
from isoglide_ros.model.kinematics import as_states, passive_angles, passive_rates
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import ArrayLike, FloatArray


def full_joint_names(params: RobotParams) -> tuple[str, ...]:
    """The names of full_joint_states: the active joints a, b, c, then phi1, phi2, phi3 of
    arms a, b, c (every movable joint of the description)."""
    return tuple(params.joint_names) + passive_joint_names(params)


def wrap(angle: FloatArray) -> FloatArray:
    """Angles in [-pi, pi) [rad]."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def full_positions(params: RobotParams, q: ArrayLike) -> FloatArray:
    """Positions of full_joint_names for active positions q [m], shape (..., 12): q, then
    (phi1, phi2, phi3) of each arm [rad].

    Raises:
        OutOfReachError, SingularityError: an arm cannot take the pose (the kinematics').
        StateError: q is not (3,) or (N, 3) finite numbers.
    """
    q = as_states('q', q)
    angles = passive_angles(params, q)                      # (..., 3, 2)
    phi3 = wrap(-(angles[..., 0] + angles[..., 1]))
    passive = np.concatenate([angles, phi3[..., None]], axis=-1)
    return np.concatenate([q, passive.reshape(q.shape[:-1] + (9,))], axis=-1)


def full_velocities(params: RobotParams, q: ArrayLike, qd: ArrayLike) -> FloatArray:
    """Velocities of full_joint_names [m/s, rad/s], shape (..., 12), as full_positions."""
    qd = as_states('qd', qd)
    rates = passive_rates(params, q, qd)                    # (..., 3, 2)
    rate3 = -(rates[..., 0] + rates[..., 1])
    passive = np.concatenate([rates, rate3[..., None]], axis=-1)
    return np.concatenate([qd, passive.reshape(qd.shape[:-1] + (9,))], axis=-1)


def joint_transforms(description: Description, positions: Mapping[str, float]
                     ) -> list[tuple[Joint, FloatArray]]:
    """(joint, child frame in the parent frame, 4 x 4) for each movable joint named in
    `positions` [m or rad], in the description's order: robot_state_publisher's /tf."""
    return [(joint, joint.transform(float(positions[joint.name])))
            for joint in description.movable_joints if joint.name in positions]


def static_transforms(description: Description) -> list[tuple[Joint, FloatArray]]:
    """(joint, transform) of the fixed joints: robot_state_publisher's /tf_static."""
    return [(joint, joint.transform(0.0)) for joint in description.fixed_joints]


def link_poses(description: Description, positions: Mapping[str, float]
               ) -> dict[str, FloatArray]:
    """Every link's frame in the base frame (4 x 4) at the joint `positions` (all movable
    joints named), composed along the tree from the base."""
    poses: dict[str, FloatArray] = {BASE: np.eye(4)}
    for joint in description.joints:
        value = 0.0 if joint.kind == 'fixed' else float(positions[joint.name])
        poses[joint.child] = poses[joint.parent] @ joint.transform(value)
    return poses


def positions_by_name(params: RobotParams, q: Sequence[float]) -> dict[str, float]:
    """{joint name: position} of full_joint_states at one active state q [m]."""
    return dict(zip(full_joint_names(params), (float(v) for v in full_positions(params, q))))


__all__ = ['full_joint_names', 'full_positions', 'full_velocities', 'joint_transforms',
           'link_poses', 'positions_by_name', 'static_transforms', 'wrap']
