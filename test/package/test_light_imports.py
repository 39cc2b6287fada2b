"""io, tools and cli import without what only some of their functions need: io and tools
without ROS (io is the library's file layer; tools is imported by tests and benches before
any rclpy.init), cli without matplotlib (the commands' --help stays fast); every name in
their __all__ is there."""

import importlib
import json
import subprocess
import sys

import pytest

from pkgtest import REPO

HEAVY = ('rclpy', 'rosbags', 'matplotlib', 'scipy')


@pytest.mark.parametrize('package', ['isoglide_ros.io', 'isoglide_ros.tools', 'isoglide_ros.cli'])
def test_imports_nothing_heavy(package):
    code = (f'import json, sys, {package}; '
            f'print(json.dumps(sorted({{m.split(".")[0] for m in sys.modules}})))')
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, text=True,
                         capture_output=True, timeout=60, check=True)
    loaded = set(json.loads(out.stdout)) & set(HEAVY)
    assert not loaded, f'import {package} loads {sorted(loaded)}'


@pytest.mark.parametrize('package', ['isoglide_ros.io', 'isoglide_ros.tools', 'isoglide_ros.cli'])
def test_every_exported_name_resolves(package):
    module = importlib.import_module(package)
    assert module.__all__, f'{package} exports nothing'
    missing = [name for name in module.__all__ if not hasattr(module, name)]
    assert not missing, f'{package}.__all__ names what it lacks: {missing}'
