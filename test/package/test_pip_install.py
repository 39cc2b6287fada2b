"""`pip install` the package into a fresh venv layered on the test venv, use it from outside."""

import importlib.metadata
import json
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from pkgtest import PACKAGE, REPO, check_runs, clean_env

PYVER = f'python{sys.version_info.major}.{sys.version_info.minor}'
# Left out of the copy that pip builds from: pip's in-tree build writes build/ and
# *.egg-info next to setup.py, which must not land in the working tree.
IGNORE = shutil.ignore_patterns('.git', '.venv', 'build', 'install', 'log', '__pycache__',
                                '*.egg-info', '.pytest_cache', 'out')


class PipVenv:
    """A venv at ``root`` with the package pip-installed into it."""

    def __init__(self, root):
        self.root = root
        self.bin = root / 'bin'
        self.python = self.bin / 'python'
        self.site_packages = root / 'lib' / PYVER / 'site-packages'


@pytest.fixture(scope='module')
def pip_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('pip_install')
    src = tmp / 'src'
    shutil.copytree(REPO, src, ignore=IGNORE)
    env = PipVenv(tmp / 'venv')
    # --system-site-packages reaches the *base* interpreter's site-packages, not this
    # venv's, when made from a venv: a .pth adds the test venv's (the ROS wheels).
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env.root)
    (env.site_packages / '_test_venv.pth').write_text(
        '\n'.join(site.getsitepackages()) + '\n')
    cmd = [env.python, '-m', 'pip', 'install', '--no-deps', '--no-build-isolation',
           '--no-index', '--disable-pip-version-check', src]
    proc = subprocess.run([str(c) for c in cmd], cwd=tmp, env=clean_env(), text=True,
                          stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=120)
    assert proc.returncode == 0, f'pip install failed ({proc.returncode}):\n{proc.stdout}'
    return env


def test_import_from_outside_source_tree(pip_venv, tmp_path):
    code = 'import isoglide_ros, rclpy; print(isoglide_ros.__file__)'
    proc = subprocess.run([str(pip_venv.python), '-c', code], cwd=tmp_path, env=clean_env(),
                          text=True, capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    where = Path(proc.stdout.strip())
    assert where.is_relative_to(pip_venv.site_packages), f'imported from {where}'


def test_installed_version_matches_package_xml(pip_venv):
    dists = importlib.metadata.distributions(path=[str(pip_venv.site_packages)])
    versions = {d.metadata['Name'].replace('-', '_'): d.version for d in dists}
    xml = (REPO / 'package.xml').read_text()
    assert f'<version>{versions.get(PACKAGE)}</version>' in xml, versions


def test_console_script_in_bin(pip_venv, executable):
    path = pip_venv.bin / executable
    assert path.is_file(), f'pip installed no {path}'
    shebang = path.read_text().splitlines()[0]
    assert shebang == f'#!{pip_venv.python}', f'{path}: {shebang}'


def test_console_script_runs(pip_venv, runnable, ros_env, tmp_path):
    config = pip_venv.root / 'share' / PACKAGE / 'config' / 'isoglide_t3.yaml'
    assert config.is_file(), f'pip installed no {config}'
    check_runs(runnable, pip_venv.bin / runnable, pip_venv.python,
               clean_env(**ros_env), tmp_path, config)


def test_demo_runs_the_installed_modules(pip_venv, tmp_path):
    """Without a source tree or an ament_index entry (pip puts the executables in bin/), the
    demo's default --nodes auto runs the installed package's modules with the parameter
    file pip installed (it once exited 1: '--nodes source: no source tree')."""
    code = ('import json; from isoglide_ros.tools.executables import find_executables; '
            'e = find_executables(); '
            'print(json.dumps([e.params_file, e.command("dynamics_node")]))')
    proc = subprocess.run([str(pip_venv.python), '-c', code], cwd=tmp_path, env=clean_env(),
                          text=True, capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    params_file, command = json.loads(proc.stdout)
    assert Path(params_file) == pip_venv.root / 'share' / PACKAGE / 'config' / 'isoglide_t3.yaml'
    assert command == [str(pip_venv.python), '-m', 'isoglide_ros.nodes.dynamics_node']


# package.xml's rosdep keys of the Python modules the package imports -> their PyPI names
PYPI_NAMES = {'python3-numpy': 'numpy', 'python3-yaml': 'PyYAML',
              'python3-matplotlib': 'matplotlib', 'python3-ruckig-pip': 'ruckig',
              'python3-scipy': 'scipy', 'python3-rosbags-pip': 'rosbags'}


def test_requires_what_package_xml_depends_on(pip_venv):
    """pip installs the runtime dependencies rosdep installs for a colcon build (a pip
    install once ran into `No module named 'matplotlib'`); ROS packages come from ROS."""
    from catkin_pkg.package import parse_package
    manifest = parse_package(str(REPO / 'package.xml'))
    keys = {d.name for d in manifest.exec_depends if d.name.startswith('python3-')}
    assert keys == set(PYPI_NAMES), f'package.xml python3-* keys {sorted(keys)}: map them here'
    dists = importlib.metadata.distributions(path=[str(pip_venv.site_packages)])
    (dist,) = [d for d in dists if d.metadata['Name'].replace('-', '_') == PACKAGE]
    runtime = [r for r in dist.requires or [] if 'extra ==' not in r]   # not the test extra
    assert sorted(runtime) == sorted(PYPI_NAMES.values())
