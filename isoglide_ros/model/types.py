"""Type aliases of the package's annotations (no runtime role)."""

from collections.abc import Sequence
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

# float arrays (float64 in practice; numpy's stubs type many results as floating[Any])
FloatArray: TypeAlias = NDArray[np.floating[Any]]
IntArray: TypeAlias = NDArray[np.intp]
BoolArray: TypeAlias = NDArray[np.bool_]
# (q, qd, qdd): positions [m], velocities [m/s], accelerations [m/s^2], (3,) or (N, 3) each
State: TypeAlias = tuple[FloatArray, FloatArray, FloatArray]
# what the closed-form kernel computes on: one Python float, or an array of them (a batch)
FloatOrArray: TypeAlias = float | FloatArray
# coordinates indexable as x[0], x[1], x[2]: 3 floats, or the rows of a (3, N) array
Coordinates: TypeAlias = Sequence[float] | FloatArray

__all__ = ['ArrayLike', 'BoolArray', 'Coordinates', 'FloatArray', 'FloatOrArray', 'IntArray',
           'State']
