"""Helpers of the description tests (imported by name: a bare `from conftest import` would
find another folder's conftest): the URDF of a robot as `xacro` makes it and as yourdfpy
loads it, random robots and reachable states from the model tests' independent reference
(test/model/reference.py, robots.py)."""

import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'model'))
import reference  # noqa: E402
import robots  # noqa: E402

from isoglide_ros.description import describe, xacro_text  # noqa: E402
from isoglide_ros.model.params import RobotParams  # noqa: E402

SEED = 20260117
XACRO = Path(sys.executable).with_name('xacro')


def run_xacro(path, *args):
    """The URDF that the `xacro` command (PyPI's, as ROS's) makes of the file at `path`."""
    result = subprocess.run([str(XACRO), str(path), *args], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout


def xacro_urdf(params, folder, *args, name='robot'):
    """The xacro of `params` written to `folder`, run through xacro with `args`."""
    path = Path(folder) / f'{name}.urdf.xacro'
    path.write_text(xacro_text(describe(params)))
    return run_xacro(path, *args)


def load_urdf(text, folder, name='robot.urdf'):
    """yourdfpy's model of a URDF document (its own parser and forward kinematics)."""
    import yourdfpy
    path = Path(folder) / name
    path.write_text(text)
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)


def random_cases(n_robots=6, n_states=8, seed=SEED):
    """[(reference robot, RobotParams, reachable q (n_states, 3))]: the default robot, then
    n_robots random ones (masses, lengths, centres of mass, inertias, offsets, elbows,
    gravity), reachability decided by the reference geometry."""
    rng = np.random.default_rng(seed)
    default = reference.default_robot()
    cases = [(default, RobotParams(), robots.reachable_states(rng, default, n_states))]
    for _ in range(n_robots):
        ref = robots.random_robot(rng)
        cases.append((ref, robots.params_of(ref), robots.reachable_states(rng, ref, n_states)))
    return cases
