"""The robot's joints by name: which value of a message or a file is which joint.

Messages (JointState, JointTrajectory) and recorded runs name their joints; the model
wants arrays in the order of the robot's ``joint_names``. One matcher serves them all.
"""

import functools
from collections.abc import Sequence

import numpy as np

from isoglide_ros.errors import MessageError
from isoglide_ros.reasons import Reason


@functools.lru_cache(maxsize=64)
def joint_indices(names: tuple[str, ...], joint_names: tuple[str, ...],
                  extra_joints: bool = False) -> tuple[int, ...] | None:
    """Where each of `joint_names` stands in `names` (cached: streams repeat their names).

    Args:
        names: the message's joint names, in its order (a tuple).
        joint_names: the joints wanted, in array order (a tuple).
        extra_joints: whether names outside `joint_names` are ignored (else refused).

    Returns:
        None if `names` is `joint_names` in order, else the index in `names` of each
        wanted joint.

    Raises:
        MessageError: a joint repeated (duplicate_joint), missing (missing_joint), or not
            one of `joint_names` without `extra_joints` (unknown_joint).
    """
    if names == joint_names:
        return None
    seen = set()
    for name in names:
        if name in seen:
            raise MessageError(Reason.DUPLICATE_JOINT,
                               f'joint {name!r} appears twice in {list(names)}')
        seen.add(name)
    missing = [n for n in joint_names if n not in seen]
    if missing:
        raise MessageError(Reason.MISSING_JOINT, f'joint {missing[0]!r} missing from '
                           f'{list(names)} (expected {list(joint_names)})')
    if not extra_joints and len(names) != len(joint_names):
        unknown = [n for n in names if n not in joint_names]
        raise MessageError(Reason.UNKNOWN_JOINT, f'unknown joint {unknown[0]!r} in '
                           f'{list(names)} (expected {list(joint_names)})')
    return tuple(names.index(n) for n in joint_names)


def joint_permutation(names: Sequence[str], joint_names: Sequence[str]) -> np.ndarray:
    """Column order that takes a message's joints to the robot's (no extra joints).

    Returns:
        (3,) int array p: ``values[:, p]`` is in robot order; ``np.argsort(p)`` goes back.

    Raises:
        MessageError: as joint_indices.
    """
    index = joint_indices(tuple(names), tuple(joint_names))
    return np.arange(len(joint_names)) if index is None else np.array(index)


__all__ = ['joint_indices', 'joint_permutation']
