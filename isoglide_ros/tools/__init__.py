"""Running the package's executables as a graph of processes, for the demo, the benches, the
soak and the tests.

- :mod:`~isoglide_ros.tools.executables`: where the executables come from (a colcon
  install, a colcon build of the source tree, the source tree, a pip install);
- :mod:`~isoglide_ros.tools.process_graph`: start them, wait for them, stop every one;
- :mod:`~isoglide_ros.tools.topic_recorder`: one light rclpy node that records what they
  publish.

rclpy is imported only when a Recorder (or a graph's own probe node) is made.
"""

from isoglide_ros.tools.executables import (
    ENTRY_POINTS, MODES, NODES, Executables, clean_env, colcon_build, find_executables)
from isoglide_ros.tools.process_graph import (
    GraphError, GraphTimeout, NodeExited, NodeGraph, NodeProcess, default_domain_id,
    use_local_domain)
from isoglide_ros.tools.topic_recorder import Recorder, Track

__all__ = [
    'ENTRY_POINTS', 'MODES', 'NODES', 'Executables', 'GraphError', 'GraphTimeout',
    'NodeExited', 'NodeGraph', 'NodeProcess', 'Recorder', 'Track', 'clean_env',
    'colcon_build', 'default_domain_id', 'find_executables', 'use_local_domain',
]
