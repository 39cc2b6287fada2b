"""Setuptools entry point for the isoglide_ros ament_python package."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'isoglide_ros'
here = os.path.dirname(os.path.abspath(__file__))


def files(pattern):
    """Files (not directories) matching ``pattern`` relative to this file, sorted."""
    found = glob(os.path.join(here, pattern), recursive=True)
    return sorted(os.path.relpath(f, here) for f in found if os.path.isfile(f))


def tree(src, dst):
    """data_files entries installing every file under ``src`` below ``dst``, keeping subdirs."""
    entries = {}
    for f in files(os.path.join(src, '**', '*')):
        sub = os.path.dirname(os.path.relpath(f, src))
        entries.setdefault(os.path.join(dst, sub) if sub else dst, []).append(f)
    return sorted(entries.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', files('launch/*.launch.py')),
        *tree('config', 'share/' + package_name + '/config'),
        *tree('msg_examples', 'share/' + package_name + '/msg_examples'),
    ],
    # What the package imports at run time besides ROS (rclpy and the message packages come
    # from a ROS install or the ros-jazzy-* wheels, and are not on PyPI under these names):
    # package.xml's exec_depends say the same to rosdep; requirements.txt pins the versions
    # the suite was verified with.
    install_requires=['numpy', 'PyYAML', 'matplotlib', 'ruckig', 'scipy', 'rosbags'],
    zip_safe=True,
    maintainer='isoglide_ros maintainers',
    maintainer_email='isoglide@example.com',
    description='ROS 2 nodes and model code for the IsoGlide T3 parallel robot.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'demo = isoglide_ros.cli.demo:main',
            'force_profile = isoglide_ros.cli.force_profile:main',
            'trajectory_node = isoglide_ros.nodes.trajectory_node:main',
            'dynamics_node = isoglide_ros.nodes.dynamics_node:main',
            'simulator_node = isoglide_ros.nodes.simulator_node:main',
            'record = isoglide_ros.nodes.record_node:main',
            'identify = isoglide_ros.cli.identify:main',
            'excitation = isoglide_ros.cli.excitation:main',
            'describe = isoglide_ros.cli.describe:main',
            'robot_state_node = isoglide_ros.nodes.robot_state_node:main',
        ],
    },
)
