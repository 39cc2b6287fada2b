"""package.xml is a valid format-3 ament_python manifest with the dependencies the code uses."""

import pytest
from catkin_pkg.package import parse_package

from pkgtest import PACKAGE, REPO

EXEC_DEPENDS = [
    'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs', 'sensor_msgs',
    'geometry_msgs', 'trajectory_msgs', 'diagnostic_msgs', 'visualization_msgs', 'tf2_msgs',
    'robot_state_publisher',
    'python3-numpy', 'python3-yaml', 'python3-matplotlib', 'python3-ruckig-pip',
    'python3-scipy', 'python3-rosbags-pip',
]
# rosdep keys that rosdistro defines (Aug 2026) besides the ROS packages; every other
# system key of package.xml must come with the package's rosdep source file.
ROSDISTRO_KEYS = {'python3-numpy', 'python3-yaml', 'python3-matplotlib', 'python3-pytest',
                  'python3-scipy', 'python3-rosbags-pip', 'python3-toppra-pip'}
ROS_PACKAGES = {'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs', 'sensor_msgs',
                'geometry_msgs', 'trajectory_msgs', 'diagnostic_msgs', 'visualization_msgs',
                'tf2_msgs', 'robot_state_publisher'}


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


def test_every_rosdep_key_resolves(manifest):
    """`rosdep install` fails on a key nobody defines: python3-ruckig-pip is not in
    rosdistro, so rosdep/isoglide_ros.yaml defines it (a pip package per platform)."""
    import yaml
    own = yaml.safe_load((REPO / 'rosdep' / 'isoglide_ros.yaml').read_text())
    for key, platforms in own.items():
        for platform in ('debian', 'ubuntu'):
            assert platforms[platform]['pip']['packages'], (key, platform)
    deps = manifest.exec_depends + manifest.run_depends + manifest.test_depends \
        + manifest.build_depends
    unknown = {d.name for d in deps} - ROSDISTRO_KEYS - ROS_PACKAGES - set(own)
    assert not unknown, f'no rosdep definition for {sorted(unknown)}'
    assert 'python3-ruckig-pip' in own


def test_resource_marker_exists():
    assert (REPO / 'resource' / PACKAGE).is_file()
