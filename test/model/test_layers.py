"""The layers as the package's docstring states them: model/, planning/, identification/,
io/, sim/ and description/ (and the top-level errors, reasons, constants, schema,
settings) import no ROS; a fresh interpreter imports each of them with rclpy and every ROS
message package blocked."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'isoglide_ros'
ROS_FREE = ('model', 'planning', 'identification', 'io', 'sim', 'description')
TOP_LEVEL = ('errors', 'reasons', 'constants', 'schema', 'settings')
ROS = ('rclpy', 'rcl_interfaces', 'rosidl_parser', 'builtin_interfaces', 'sensor_msgs',
       'trajectory_msgs', 'geometry_msgs', 'diagnostic_msgs', 'std_msgs', 'ament_index_python',
       'visualization_msgs', 'tf2_msgs',
       'isoglide_ros.nodes', 'isoglide_ros.cli', 'isoglide_ros.tools')


def ros_free_modules():
    modules = [f'isoglide_ros.{name}' for name in TOP_LEVEL]
    for layer in ROS_FREE:
        for path in sorted((PACKAGE / layer).glob('*.py')):
            stem = '' if path.stem == '__init__' else '.' + path.stem
            modules.append(f'isoglide_ros.{layer}{stem}')
    return modules


def imported_names(path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            yield node.module


@pytest.mark.parametrize('module', ros_free_modules())
def test_no_ros_import_in_the_source(module):
    """Also the imports inside functions (a lazy rclpy import counts: it fails without ROS)."""
    relative = module.replace('.', '/')
    path = PACKAGE.parent / (relative + '.py')
    if not path.is_file():
        path = PACKAGE.parent / relative / '__init__.py'
    bad = [name for name in imported_names(path)
           if any(name == ros or name.startswith(ros + '.') for ros in ROS)]
    assert not bad, f'{module} imports {bad}'


BLOCKER = '''
import importlib.abc, sys
BLOCKED = {blocked!r}
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if any(name == b or name.startswith(b + '.') for b in BLOCKED):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Blocker())
for module in {modules!r}:
    importlib.import_module(module)
print(sorted(m for m in sys.modules if any(m == b or m.startswith(b + '.') for b in BLOCKED)))
'''


def test_every_ros_free_module_imports_with_ros_blocked():
    code = BLOCKER.format(blocked=ROS, modules=ros_free_modules())
    env = {**os.environ, 'PYTHONPATH': str(PACKAGE.parent)}
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'
