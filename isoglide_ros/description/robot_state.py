"""What the robot_state node does with a message, without ROS: the active joints of a
joint state to every joint of the description, the tree's transforms of that state, the
force arrows of a feedforward, each visual update at most once per period.

A message names its joints: the active ones are picked by name (others, a gripper's say,
are ignored), and a state the kinematics refuses (out of reach, inside the singularity
margin) gives nothing, with the model's reason: a wrong passive angle is never published.
"""

from collections.abc import Sequence
from dataclasses import dataclass

from isoglide_ros.description.markers import FULL_LENGTH, Arrow, force_arrows
from isoglide_ros.description.state import (
    full_joint_names, full_positions, full_velocities, joint_transforms, static_transforms)
from isoglide_ros.description.tree import Description, describe, quaternion_of
from isoglide_ros.description.urdf import urdf_text
from isoglide_ros.errors import MessageError
from isoglide_ros.model.joints import joint_indices
from isoglide_ros.model.kinematics import as_states
from isoglide_ros.model.params import RobotParams
from isoglide_ros.model.types import FloatArray
from isoglide_ros.reasons import Reason

# (parent frame, child frame, translation (x, y, z) [m], rotation (x, y, z, w)): a
# geometry_msgs/TransformStamped's content, quaternion in ROS's order
Transform = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]


@dataclass(frozen=True)
class FullState:
    """Every joint of the description: `names`, `positions` [m, rad], and `velocities`
    [m/s, rad/s] (empty when the message had none)."""

    names: tuple[str, ...]
    positions: list[float]
    velocities: list[float]

    def active(self, count: int = 3) -> list[float]:
        """The active joints' positions [m]."""
        return self.positions[:count]


def picked(names: Sequence[str], values: Sequence[float], joint_names: Sequence[str]
           ) -> list[float]:
    """The values of `joint_names` in a message's (names, values), extra joints ignored.

    Raises:
        MessageError: a joint missing or repeated, or fewer values than names.
    """
    if len(values) != len(names):
        raise MessageError(Reason.LENGTH_MISMATCH, f'{len(values)} values for '
                           f'{len(names)} joints')
    index = joint_indices(tuple(names), tuple(joint_names), True)
    return [float(values[i]) for i in (range(len(joint_names)) if index is None else index)]


class RobotState:
    """The description of `params` and what a message becomes on it.

    Attributes:
        params, description, urdf: the robot, its tree, its URDF (as `describe` writes it).
        names: the joints of full_joint_states.
    """

    def __init__(self, params: RobotParams, arrow_length: float = FULL_LENGTH,
                 period_ns: int = 0) -> None:
        self.params = params
        self.description: Description = describe(params)
        self.urdf = urdf_text(self.description, source='the robot parameters of the node')
        self.names = full_joint_names(params)
        self.arrow_length = arrow_length
        self.period_ns = period_ns
        self._last: dict[str, int] = {}

    def full_state(self, names: Sequence[str], position: Sequence[float],
                   velocity: Sequence[float] = ()) -> FullState:
        """Every joint from a joint state's active joints (velocities if it has them).

        Raises:
            MessageError: the active joints cannot be read from it (named).
            StateError: a value is not finite.
            OutOfReachError, SingularityError: no arm can take the pose.
        """
        q = as_states('position', picked(names, position, self.params.joint_names))
        positions = full_positions(self.params, q).tolist()
        velocities: list[float] = []
        if len(velocity):
            qd = as_states('velocity', picked(names, velocity, self.params.joint_names))
            velocities = full_velocities(self.params, q, qd).tolist()
        return FullState(self.names, positions, velocities)

    def due(self, what: str, stamp_ns: int) -> bool:
        """Whether `what` ('tf', 'markers') may be published at `stamp_ns`: at most once per
        period; a stamp that goes back (a replay, a restarted clock) starts over."""
        last = self._last.get(what)
        if last is not None and last <= stamp_ns < last + self.period_ns:
            return False
        self._last[what] = stamp_ns
        return True

    def transforms(self, state: FullState) -> list[Transform]:
        """The movable joints' transforms at `state` (robot_state_publisher's /tf)."""
        return [_transform(joint.parent, joint.child, matrix) for joint, matrix in
                joint_transforms(self.description, dict(zip(state.names, state.positions)))]

    def static_transforms(self) -> list[Transform]:
        """The fixed joints' transforms (robot_state_publisher's /tf_static)."""
        return [_transform(joint.parent, joint.child, matrix)
                for joint, matrix in static_transforms(self.description)]

    def arrows(self, names: Sequence[str], position: Sequence[float],
               effort: Sequence[float]) -> list[Arrow]:
        """Force arrows of a joint_feedforward message (positions and efforts by name).

        Raises:
            MessageError: the active joints cannot be read from it.
        """
        q = picked(names, position, self.params.joint_names)
        forces = picked(names, effort, self.params.joint_names)
        as_states('effort', forces)
        return force_arrows(self.params, q, forces, self.arrow_length)


def _transform(parent: str, child: str, matrix: FloatArray) -> Transform:
    w, x, y, z = quaternion_of(matrix[:3, :3])
    return (parent, child, (float(matrix[0][3]), float(matrix[1][3]), float(matrix[2][3])),
            (x, y, z, w))


__all__ = ['FullState', 'RobotState', 'Transform', 'picked']
