"""The drive forces as arrows on the sliders, scaled and coloured against the drive limits
(no ROS: the robot_state node turns them into visualization_msgs/MarkerArray).

Arrow j starts beside the slider's joint B_j (`OFFSET` from the rail's axis, diagonally in
the arm's plane, so that neither the rail nor the slider hides it) and points along e_j,
as the force the drive applies to its slider: length ``full_length`` x F_j /
force_limit_j (the full length at the rating), colour from green (no force) through
yellow (half the rating) to red (the rating); a force beyond the rating is magenta and its
arrow stops at the full length.
"""

import math
from dataclasses import dataclass

import numpy as np

from isoglide_ros.constants import AXES
from isoglide_ros.description.tree import axes_of
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import ArrayLike, FloatArray

FULL_LENGTH = 0.4          # m: an arrow at the drive's force_limit
OFFSET = 0.07              # m: from the rail's axis, along u_j + w_j
OVER_LIMIT = (1.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True, eq=False)
class Arrow:
    """One force arrow in the base frame: from `start` to `end` [m], `rgba`, the force
    over its rating `ratio` (signed), and a `label` ('F_Ac 249.6 N')."""

    joint: str
    start: FloatArray
    end: FloatArray
    rgba: tuple[float, float, float, float]
    ratio: float
    label: str


def force_colour(ratio: float) -> tuple[float, float, float, float]:
    """Green at 0, yellow at 0.5, red at 1 of |force| / force_limit; magenta beyond."""
    level = abs(ratio)
    if not level <= 1.0:
        return OVER_LIMIT
    if level <= 0.5:
        return (2.0 * level, 1.0, 0.0, 1.0)
    return (1.0, 2.0 * (1.0 - level), 0.0, 1.0)


def force_arrows(params: RobotParams, q: ArrayLike, effort: ArrayLike,
                 full_length: float = FULL_LENGTH) -> list[Arrow]:
    """Arrows of the forces `effort` (F_Aa, F_Ab, F_Ac) [N] on the sliders at positions q
    [m] (any q: the sliders' places need no reachable pose)."""
    q, effort = np.asarray(q, dtype=float), np.asarray(effort, dtype=float)
    arrows = []
    for k, (name, arm, joint) in enumerate(zip(AXES, params.arms, params.joint_names)):
        frame = axes_of(k)
        e = frame[:, 2]
        start = (float(q[k]) * e + (arm.rail_offset[0] + OFFSET / math.sqrt(2)) * frame[:, 0]
                 + (arm.rail_offset[1] + OFFSET / math.sqrt(2)) * frame[:, 1])
        force = float(effort[k])
        ratio = force / arm.drive.force_limit
        length = full_length * float(np.clip(ratio, -1.0, 1.0))
        arrows.append(Arrow(joint, start, start + length * e, force_colour(ratio), ratio,
                            f'F_A{name} {force:.1f} N'))
    return arrows


__all__ = ['FULL_LENGTH', 'OFFSET', 'OVER_LIMIT', 'Arrow', 'force_arrows', 'force_colour']
