"""Build the package with colcon and run its executables the way `ros2 run` finds them."""

import configparser
import importlib.metadata
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from isoglide_ros.tools.executables import colcon_build
from pkgtest import EXECUTABLES, PACKAGE, REPO, check_runs, clean_env, module_in_source

PYVER = f'python{sys.version_info.major}.{sys.version_info.minor}'
BUILD_TIMEOUT = 300


class Workspace:
    """Paths of one colcon build of the repo into a temporary workspace."""

    def __init__(self, root):
        self.root = root
        self.install = root / 'install'
        self.prefix = self.install / PACKAGE  # colcon's default isolated layout
        self.site_packages = self.prefix / 'lib' / PYVER / 'site-packages'
        self.share = self.prefix / 'share' / PACKAGE

    def env(self, **extra):
        """Environment as after sourcing install/setup.bash on top of this venv."""
        return clean_env(AMENT_PREFIX_PATH=os.pathsep.join([str(self.prefix), sys.prefix]),
                         PYTHONPATH=str(self.site_packages), **extra)


@pytest.fixture(scope='session')
def workspace(tmp_path_factory):
    """Plain (copying) `colcon build` of the repo, once per session."""
    setuptools = importlib.metadata.version('setuptools')
    assert int(setuptools.split('.')[0]) < 80, (
        f'setuptools {setuptools} in {sys.prefix}: colcon needs setuptools<80 '
        '(requirements.txt)')
    ws = Workspace(tmp_path_factory.mktemp('colcon_ws'))
    # no sourced workspace, no user defaults.yaml (e.g. symlink-install) in the build
    prefix = colcon_build(ws.root, REPO, timeout=BUILD_TIMEOUT,
                          extra_args=['--event-handlers', 'console_direct+'])
    assert prefix == ws.prefix, f'colcon installed {PACKAGE} into {prefix}, not {ws.prefix}'
    return ws


@pytest.fixture
def ament_env(workspace, monkeypatch):
    """AMENT_PREFIX_PATH of the built workspace, for ament_index_python in this process."""
    monkeypatch.setenv('AMENT_PREFIX_PATH', workspace.env()['AMENT_PREFIX_PATH'])
    return workspace


def ros2_run_path(executable):
    """The file `ros2 run isoglide_ros <executable>` would start."""
    return Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / executable


def test_test_venv_has_requirements():
    missing = [m for m in ('rclpy', 'ament_index_python', 'colcon_core', 'colcon_ros')
               if importlib.util.find_spec(m) is None]
    assert not missing, f'{sys.executable} lacks {missing}: use `make test`'


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(REPO / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{PACKAGE}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{PACKAGE}'


def test_package_resolves_to_workspace(ament_env):
    assert Path(get_package_prefix(PACKAGE)) == ament_env.prefix
    assert Path(get_package_share_directory(PACKAGE)) == ament_env.share


@pytest.mark.parametrize('rel', [
    f'share/ament_index/resource_index/packages/{PACKAGE}',
    f'share/{PACKAGE}/package.xml',
    f'share/{PACKAGE}/config/isoglide_t3.yaml',
])
def test_data_file_installed(workspace, rel):
    assert (workspace.prefix / rel).is_file(), f'{rel} not installed under {workspace.prefix}'


@pytest.mark.parametrize('src, dst', [
    ('config', f'share/{PACKAGE}/config'),
    ('msg_examples', f'share/{PACKAGE}/msg_examples'),
    ('launch', f'share/{PACKAGE}/launch'),
])
def test_source_dir_installed(workspace, src, dst):
    """Every file of config/ and msg_examples/, and every launch/*.launch.py, is installed."""
    pattern = '*.launch.py' if src == 'launch' else '**/*'
    wanted = sorted(p.relative_to(REPO / src) for p in (REPO / src).glob(pattern)
                    if p.is_file() and '__pycache__' not in p.parts)
    missing = [str(p) for p in wanted if not (workspace.prefix / dst / p).is_file()]
    assert not missing, f'not installed to {dst}: {missing}'


def test_installed_package_is_importable(workspace, tmp_path):
    code = 'import isoglide_ros; print(isoglide_ros.__file__)'
    out = subprocess.run([sys.executable, '-c', code], env=workspace.env(), cwd=tmp_path,
                         text=True, capture_output=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()).is_relative_to(workspace.site_packages), out.stdout


def test_entry_points_match_list(workspace):
    """setup.py's console_scripts are exactly pkgtest.EXECUTABLES, each `module:main`."""
    dists = list(importlib.metadata.distributions(path=[str(workspace.site_packages)]))
    names = [d.metadata['Name'].replace('-', '_') for d in dists]
    assert names == [PACKAGE], f'distributions in {workspace.site_packages}: {names}'
    scripts = {ep.name: ep.value for ep in dists[0].entry_points
               if ep.group == 'console_scripts'}
    assert scripts == {name: f'{module}:main' for name, (module, _) in EXECUTABLES.items()}


def test_run_check_listed(executable):
    """An executable whose module exists must say in EXECUTABLES how it is run."""
    module, check = EXECUTABLES[executable]
    if module_in_source(module):
        assert check, (f'{module} exists: give {executable!r} a check in '
                       'test/package/pkgtest.py EXECUTABLES')


def test_executable_installed(ament_env, executable):
    path = ros2_run_path(executable)
    assert path.is_file(), f'ros2 run would not find {path}'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    shebang = path.read_text().splitlines()[0]
    python = Path(shebang[2:].strip())
    assert python.parent == Path(sys.executable).parent, (
        f'{path} runs {python}, not the venv of {sys.executable}')


def test_executable_runs(ament_env, runnable, ros_env, tmp_path):
    """Start each executable that has a check, from outside the source tree."""
    check_runs(runnable, ros2_run_path(runnable), sys.executable,
               ament_env.env(**ros_env), tmp_path,
               ament_env.share / 'config' / 'isoglide_t3.yaml')
