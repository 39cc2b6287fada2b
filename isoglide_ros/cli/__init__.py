"""The package's commands, each a module with ``main(argv) -> exit status``:

- ``demo`` (:mod:`~isoglide_ros.cli.demo`, its tables and plots in
  :mod:`~isoglide_ros.cli.demo_report`): the whole chain on a simulated robot;
- ``force_profile``: the forces of a move, offline (CSV, PNG);
- ``excitation``: an excitation trajectory for identification;
- ``identify``: the parameter file from a recorded run;
- ``describe``: the robot description (URDF, xacro, MJCF) from the parameter file.

What scripts use of them is exported here, and imported on first use: importing this
package loads neither matplotlib nor the identification.
"""

import importlib
from typing import Any

# exported name -> the module that defines it
_EXPORTS = {
    'make_excitation': 'isoglide_ros.cli.excitation',
    'plan': 'isoglide_ros.cli.force_profile',
    'plot_profiles': 'isoglide_ros.cli.plots',
    'profile': 'isoglide_ros.cli.force_profile',
    'run_identification': 'isoglide_ros.cli.identify',
    'run_move': 'isoglide_ros.cli.demo',
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """An exported function, its module imported now (``from isoglide_ros.cli import
    run_identification``); submodules import as usual."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
