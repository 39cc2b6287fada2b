"""Full joint states (the passive joints from the kinematics), the tree's transforms as
robot_state_publisher forms them, rotations as URDF and MJCF write them, force arrows."""

import math

import numpy as np
import pytest

import reference
from isoglide_ros.description import (
    describe, force_arrows, force_colour, full_joint_names, full_positions, full_velocities,
    joint_transforms, link_poses, positions_by_name, static_transforms)
from isoglide_ros.description.markers import FULL_LENGTH, OFFSET, OVER_LIMIT
from isoglide_ros.description.tree import axes_of, quaternion_of, rpy_of
from isoglide_ros.errors import OutOfReachError, SingularityError
from isoglide_ros.model.params import RobotParams, with_arms


def rotation(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quaternion_matrix(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_rpy_and_quaternion_give_back_the_rotation(rng):
    """URDF's rpy (Rz Ry Rx) and MJCF's (w, x, y, z) of random rotations, of the arms'
    frames and of the gimbal-locked pitches rebuild the matrix to 1e-12."""
    cases = [rotation(*rng.uniform(-math.pi, math.pi, 3)) for _ in range(200)]
    cases += [axes_of(k) for k in range(3)] + [axes_of(k).T for k in range(3)]
    cases += [rotation(r, s * math.pi / 2, y) for r, y in rng.uniform(-3, 3, (20, 2))
              for s in (-1, 1)]
    for matrix in cases:
        np.testing.assert_allclose(rotation(*rpy_of(matrix)), matrix, rtol=0, atol=1e-12)
        w, x, y, z = quaternion_of(matrix)
        assert w >= 0 and math.isclose(w * w + x * x + y * y + z * z, 1.0, rel_tol=1e-12)
        np.testing.assert_allclose(quaternion_matrix(w, x, y, z), matrix, rtol=0, atol=1e-12)


def test_full_positions_are_the_reference_angles(cases):
    """phi1, phi2 of each arm are the reference's (circle intersection), phi3 closes the
    angles to the slider's orientation: phi1 + phi2 + phi3 = 0 (mod 2 pi)."""
    for ref, params, q in cases:
        full = full_positions(params, q)
        np.testing.assert_array_equal(full[:, :3], q)
        angles = reference.passive_angles(ref, q)       # (N, 3, 2)
        passive = full[:, 3:].reshape(-1, 3, 3)
        difference = np.remainder(passive[..., :2] - angles + math.pi, 2 * math.pi) - math.pi
        assert np.abs(difference).max() < 1e-10
        closing = np.remainder(passive.sum(-1) + math.pi, 2 * math.pi) - math.pi
        assert np.abs(closing).max() < 1e-12
        assert len(full_joint_names(params)) == full.shape[1] == 12


def test_full_velocities_are_the_reference_rates(cases, rng):
    for ref, params, q in cases:
        qd = rng.uniform(-0.5, 0.5, q.shape)     # m/s
        full = full_velocities(params, q, qd)
        np.testing.assert_array_equal(full[:, :3], qd)
        passive = full[:, 3:].reshape(-1, 3, 3)
        rates = reference.passive_rates(ref, q, qd)
        np.testing.assert_allclose(passive[..., :2], rates, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(passive.sum(-1), 0.0, rtol=0, atol=1e-12)


def test_a_state_no_arm_can_take_is_refused_by_the_kinematics():
    params = RobotParams()
    with pytest.raises(OutOfReachError, match='arm'):
        full_positions(params, [3.0, 0.8, 0.9])
    with pytest.raises(SingularityError, match='arm b'):      # arm b stretched: |rho| = l2 + l3
        full_positions(params, [0.2 + 1.26 * math.sin(0.3), 0.2, 0.2 + 1.26 * math.cos(0.3)])


def test_transforms_are_robot_state_publishers_per_joint_frames():
    """One transform per movable joint named (parent -> child, origin x motion), the fixed
    joint apart (/tf_static); composed from the base they give the links' poses."""
    params = RobotParams()
    description = describe(params)
    positions = positions_by_name(params, [0.75, 0.85, 0.8])
    moving = joint_transforms(description, positions)
    assert [j.name for j, _ in moving] == [j.name for j in description.movable_joints]
    assert [j.name for j, _ in static_transforms(description)] == ['platform_mount']
    frames = {'base_link': np.eye(4)}
    for joint, transform in moving + static_transforms(description):
        frames[joint.child] = transform
    poses = link_poses(description, positions)
    for joint in description.joints:        # parent's pose x the joint's transform
        np.testing.assert_allclose(poses[joint.parent] @ frames[joint.child],
                                   poses[joint.child], rtol=0, atol=1e-12)
    partial = joint_transforms(description, {'q_a': 0.7})
    assert [j.name for j, _ in partial] == ['q_a']


def test_arrows_scale_and_colour_against_the_drive_limits():
    params = with_arms(RobotParams(), drive=[{'force_limit': 100.0}, {'force_limit': 200.0},
                                             {'force_limit': 400.0}])
    q = (0.7, 0.8, 0.9)
    arrows = force_arrows(params, q, (50.0, -200.0, 800.0))
    assert [a.joint for a in arrows] == ['q_a', 'q_b', 'q_c']
    for k, arrow in enumerate(arrows):     # beside the rail, diagonally in the arm plane
        frame = axes_of(k)
        side = (frame[:, 0] + frame[:, 1]) / math.sqrt(2)
        np.testing.assert_allclose(arrow.start, q[k] * np.eye(3)[k] + OFFSET * side)
    np.testing.assert_allclose(arrows[0].end - arrows[0].start, [0.5 * FULL_LENGTH, 0, 0])
    np.testing.assert_allclose(arrows[1].end - arrows[1].start, [0, -FULL_LENGTH, 0])
    np.testing.assert_allclose(arrows[2].end - arrows[2].start, [0, 0, FULL_LENGTH])
    assert [a.ratio for a in arrows] == [0.5, -1.0, 2.0]
    assert arrows[0].rgba == (1.0, 1.0, 0.0, 1.0)          # half the rating: yellow
    assert arrows[1].rgba == (1.0, 0.0, 0.0, 1.0)          # the rating: red
    assert arrows[2].rgba == OVER_LIMIT                    # beyond: magenta
    assert arrows[2].label == 'F_Ac 800.0 N'
    assert force_colour(0.0) == (0.0, 1.0, 0.0, 1.0)
    assert force_colour(float('nan')) == OVER_LIMIT
