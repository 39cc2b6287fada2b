"""The joint states of a recorded run, whatever file they came from (a bag, a CSV file)."""

from typing import NamedTuple

import numpy as np

FIELDS = ('position', 'velocity', 'effort')
UNITS = {'position': 'm', 'velocity': 'm/s', 'effort': 'N'}


class RunData(NamedTuple):
    """Joint states of a run, in the order of `joint_names`.

    Attributes:
        t: sample times [s], (N,) (header stamps; receive times where a stream has none).
        q, qd, effort: positions [m], velocities [m/s], efforts [N], (N, 3).
        joint_names: the joints, in column order.
        source: where the data came from (for reports).
        warnings: what reading the file found that a user must know (a recording cut short
            by a crash: what was recovered); identify reports them.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    joint_names: tuple[str, ...]
    source: str
    warnings: tuple[str, ...] = ()


__all__ = ['FIELDS', 'UNITS', 'RunData']
