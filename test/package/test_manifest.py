"""package.xml is a valid format-3 ament_python manifest with the dependencies the code uses."""

import pytest
from catkin_pkg.package import parse_package

from pkgtest import PACKAGE, REPO

EXEC_DEPENDS = [
    'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs', 'sensor_msgs',
    'geometry_msgs', 'trajectory_msgs', 'diagnostic_msgs',
    'python3-numpy', 'python3-yaml', 'python3-matplotlib', 'python3-ruckig-pip',
]


@pytest.fixture(scope='module')
def manifest():
    pkg = parse_package(str(REPO / 'package.xml'))
    pkg.validate()
    return pkg


def test_identity(manifest):
    assert manifest.package_format == 3
    assert manifest.name == PACKAGE
    assert manifest.get_build_type() == 'ament_python'
    assert manifest.licenses and manifest.maintainers


@pytest.mark.parametrize('dep', EXEC_DEPENDS)
def test_exec_depend(manifest, dep):
    names = {d.name for d in manifest.exec_depends + manifest.run_depends}
    assert dep in names, f'package.xml lacks <exec_depend>{dep}</exec_depend>'


def test_test_depend(manifest):
    assert 'python3-pytest' in {d.name for d in manifest.test_depends}


def test_resource_marker_exists():
    assert (REPO / 'resource' / PACKAGE).is_file()
