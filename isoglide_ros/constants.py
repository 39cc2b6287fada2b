"""Names and units every layer shares."""

from typing import Any, Final
from collections.abc import Iterable

AXES: Final = ('a', 'b', 'c')          # the sliders along X0, Y0, Z0, in array order
NS_PER_S: Final = 1_000_000_000         # ROS stamps and durations are integer nanoseconds
S_PER_NS: Final = 1e-9


def q_text(q: Iterable[Any]) -> str:
    """A joint vector as logs and status fields show it: [0.7, 0.8, 0.9] (9 digits)."""
    return '[' + ', '.join(f'{float(v):.9g}' for v in q) + ']'


__all__ = ['AXES', 'NS_PER_S', 'S_PER_NS', 'q_text']
