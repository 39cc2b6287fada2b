"""Names and units every layer shares."""

from typing import Final

AXES: Final = ('a', 'b', 'c')          # the sliders along X0, Y0, Z0, in array order
NS_PER_S: Final = 1_000_000_000         # ROS stamps and durations are integer nanoseconds
S_PER_NS: Final = 1e-9

__all__ = ['AXES', 'NS_PER_S', 'S_PER_NS']
