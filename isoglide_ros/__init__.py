"""isoglide_ros: feedforward forces of the Isoglide T3 parallel robot, and its ROS 2 nodes.

The package is layered; each layer imports only the ones above it in this list:

- :mod:`isoglide_ros.model`: the robot's parameters, geometry, kinematics and dynamics;
- :mod:`isoglide_ros.planning`: moves, time-optimal timing, JTC's spline, feedforward
  commands, and the policies of a setpoint stream (clock, stamp filter, take-over);
- :mod:`isoglide_ros.identification`: the parameter file from recorded runs;
- :mod:`isoglide_ros.io`: bags, CSV files and serialized messages (no ROS needed);
- :mod:`isoglide_ros.sim`: a simulated robot;
- :mod:`isoglide_ros.description`: the robot as URDF, xacro and MJCF, its passive joints,
  TF and force arrows;
- :mod:`isoglide_ros.nodes` (rclpy), :mod:`isoglide_ros.cli` (commands) and
  :mod:`isoglide_ros.tools` (the process graph of the demo, benches and tests).

The model API keeps its short names: ``isoglide_ros.params``, ``isoglide_ros.kinematics``,
``isoglide_ros.dynamics`` and ``isoglide_ros.trajectory`` are the modules of
``model/`` and ``planning/`` under the names scripts written before the layers use.
"""

import importlib
import importlib.abc
import importlib.machinery
import sys

__version__ = '0.1.0'

# short name -> the module it stands for (one module object under both names)
ALIASES = {
    'params': 'isoglide_ros.model.params',
    'kinematics': 'isoglide_ros.model.kinematics',
    'dynamics': 'isoglide_ros.model.dynamics',
    'trajectory': 'isoglide_ros.planning.trajectory',
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self._target = target

    def create_module(self, spec):  # type: ignore[no-untyped-def]
        return importlib.import_module(self._target)

    def exec_module(self, module) -> None:  # type: ignore[no-untyped-def]
        pass   # the target ran already


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):  # type: ignore[no-untyped-def]
        package, _, name = fullname.rpartition('.')
        if package != __name__ or name not in ALIASES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(ALIASES[name]))


if not any(isinstance(finder, _AliasFinder) for finder in sys.meta_path):
    sys.meta_path.insert(0, _AliasFinder())

__all__ = ['ALIASES', '__version__']


def __getattr__(name: str):  # type: ignore[no-untyped-def]
    """``isoglide_ros.dynamics`` and the other short names without importing them first."""
    if name in ALIASES:
        return importlib.import_module(f'{__name__}.{name}')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
