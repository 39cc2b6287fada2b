"""The ROS 2 nodes (rclpy): thin wiring of parameters, topics and timers to the library.

- :class:`~isoglide_ros.nodes.trajectory_node.TrajectoryNode`, ``trajectory_node``;
- :class:`~isoglide_ros.nodes.dynamics_node.DynamicsNode`, ``dynamics_node``;
- :class:`~isoglide_ros.nodes.simulator_node.SimulatorNode`, ``simulator_node``;
- :class:`~isoglide_ros.nodes.record_node.RecordNode`, ``record``;

and what they share: ``parameters`` (the schemas as ROS parameters), ``run`` (start, spin,
stop), ``convert`` (messages to arrays), ``diagnostics``, ``feedforward_output``. A node
class is imported on first use: importing one node does not import the others.
"""

from typing import TYPE_CHECKING

from isoglide_ros.lazy import lazy_exports

if TYPE_CHECKING:
    from isoglide_ros.nodes.dynamics_node import DynamicsNode
    from isoglide_ros.nodes.record_node import RecordNode
    from isoglide_ros.nodes.simulator_node import SimulatorNode
    from isoglide_ros.nodes.trajectory_node import TrajectoryNode

__all__ = ['DynamicsNode', 'RecordNode', 'SimulatorNode', 'TrajectoryNode']

_EXPORTS = {'dynamics_node': ('DynamicsNode',), 'record_node': ('RecordNode',),
            'simulator_node': ('SimulatorNode',), 'trajectory_node': ('TrajectoryNode',)}
if not TYPE_CHECKING:   # (the type checker reads the imports above instead)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, __all__)
