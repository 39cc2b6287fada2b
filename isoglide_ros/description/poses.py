"""The bodies' poses straight from the closed-form kernel (model.arm.arm_solve), no tree.

For arm j with in-plane basis (u_j, w_j) and axis e_j: the slider at B_j = q_j e_j +
rail offset; link 2 at B_j turned by phi1 about e_j; link 3 at C_j = B_j + l2 d(phi1)
turned by phi1 + phi2; the end frame at D_j = C_j + l3 d(phi1 + phi2), oriented as the
slider; the platform at E = q - l4 with the base's axes (MODEL.md). The cosines and sines
are the kernel's own (cos1, sin1, cos12, sin12): no angle is formed. This is what the
description's TF must reproduce (tested), and a second route to it, not a second model.
"""

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.description.tree import PLATFORM, axes_of
from isoglide_ros.model.kinematics import as_states, solve_arms
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import ArrayLike, FloatArray


def _pose(rotation: FloatArray, origin: FloatArray) -> FloatArray:
    """(N, 4, 4) from rotations (N, 3, 3) and origins (N, 3)."""
    out = np.zeros(origin.shape[:-1] + (4, 4))
    out[..., :3, :3] = rotation
    out[..., :3, 3] = origin
    out[..., 3, 3] = 1.0
    return out


def body_poses(params: RobotParams, q: ArrayLike) -> dict[str, FloatArray]:
    """Frames of slider_j, link2_j, link3_j, end_j (j = a, b, c) and the platform in the
    base frame for active positions q [m]: arrays (..., 4, 4), as the tree names them.

    Raises:
        OutOfReachError, SingularityError: an arm cannot take the pose.
    """
    q = as_states('q', q)
    batch = q.reshape(-1, 3)
    n = batch.shape[0]
    poses = {}
    for k, (name, arm, solution) in enumerate(zip(AXES, params.arms,
                                                  solve_arms(params, batch))):
        frame = axes_of(k)
        u, w, e = frame[:, 0], frame[:, 1], frame[:, 2]
        b = batch[:, k, None] * e + arm.rail_offset[0] * u + arm.rail_offset[1] * w
        c1, s1 = np.asarray(solution.cos1)[:, None], np.asarray(solution.sin1)[:, None]
        c12, s12 = np.asarray(solution.cos12)[:, None], np.asarray(solution.sin12)[:, None]
        d1, d12 = c1 * u + s1 * w, c12 * u + s12 * w            # link directions
        n1, n12 = -s1 * u + c1 * w, -s12 * u + c12 * w          # their normals in-plane
        c = b + arm.link2.length * d1
        d = c + arm.link3.length * d12
        along = np.broadcast_to(e, (n, 3))
        fixed = np.broadcast_to(frame, (n, 3, 3))
        poses[f'slider_{name}'] = _pose(fixed, b)
        poses[f'link2_{name}'] = _pose(np.stack([d1, n1, along], axis=-1), b)
        poses[f'link3_{name}'] = _pose(np.stack([d12, n12, along], axis=-1), c)
        poses[f'end_{name}'] = _pose(fixed, d)
    poses[PLATFORM] = _pose(np.broadcast_to(np.eye(3), (n, 3, 3)),
                            batch - np.asarray(params.platform.offsets))
    return {name: pose.reshape(q.shape[:-1] + (4, 4)) for name, pose in poses.items()}


__all__ = ['body_poses']
