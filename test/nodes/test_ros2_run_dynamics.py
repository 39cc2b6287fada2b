"""The dynamics node started as `ros2 run isoglide_ros dynamics_node` would start it: the
executable installed by colcon, `--ros-args --params-file config/isoglide_t3.yaml`."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from rclpy.node import Node
from sensor_msgs.msg import JointState

from node_helpers import CONFIG, REPO, spin_until
from isoglide_ros.dynamics import gravity_forces
from isoglide_ros.nodes.convert import joint_state, stamp_ns
from isoglide_ros.paper import P1
from isoglide_ros.params import RobotParams

PACKAGE = 'isoglide_ros'
PYVER = f'python{sys.version_info.major}.{sys.version_info.minor}'


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """A copying `colcon build` of the repo into a temporary workspace: its install prefix."""
    root = tmp_path_factory.mktemp('dynamics_ws')
    cmd = [sys.executable, '-m', 'colcon', '--log-base', root / 'log', 'build',
           '--base-paths', REPO, '--build-base', root / 'build',
           '--install-base', root / 'install']
    env = _clean_env(COLCON_HOME=str(root / 'colcon_home'))
    proc = subprocess.run([str(c) for c in cmd], cwd=root, env=env, text=True,
                          stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=120)
    assert proc.returncode == 0, f'colcon build failed:\n{proc.stdout}'
    return root / 'install' / PACKAGE


def _clean_env(**extra):
    """This environment without workspace variables (keeping the venv's own bootstrap)."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('COLCON_', 'AMENT_', 'ROS_', 'RMW_'))
           and k not in ('PYTHONPATH', 'CMAKE_PREFIX_PATH', 'PYTEST_ADDOPTS')}
    env.update(extra)
    return env


def _run_env(prefix):
    """As after sourcing install/setup.bash; DDS settings of this test run (conftest)."""
    return _clean_env(
        AMENT_PREFIX_PATH=os.pathsep.join([str(prefix), sys.prefix]),
        PYTHONPATH=str(prefix / 'lib' / PYVER / 'site-packages'),
        ROS_DOMAIN_ID=os.environ['ROS_DOMAIN_ID'],
        ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])


def test_ros2_run_dynamics_node(install, monkeypatch, tmp_path, ros_context, executor):
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join([str(install), sys.prefix]))
    prefix = Path(get_package_prefix(PACKAGE))
    assert prefix == install
    exe = prefix / 'lib' / PACKAGE / 'dynamics_node'   # what `ros2 run` starts
    assert os.access(exe, os.X_OK), f'{exe} is not an executable'
    env = _run_env(prefix)
    where = subprocess.run(
        [sys.executable, '-c', 'import isoglide_ros.nodes.dynamics_node as m; print(m.__file__)'],
        env=env, cwd=tmp_path, text=True, capture_output=True, timeout=60)
    assert Path(where.stdout.strip()).is_relative_to(prefix), where  # not the source tree

    ns = f'/ros2_run_test_{os.getpid()}'  # other runs may share the ROS domain
    proc = subprocess.Popen([str(exe), '--ros-args', '--params-file', CONFIG,
                             '-r', f'__ns:={ns}'], env=env,
                            cwd=tmp_path, start_new_session=True, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        node = Node('ros2_run_test', namespace=ns, context=ros_context)
        out = []
        pub = node.create_publisher(JointState, 'joint_setpoints', 10)
        node.create_subscription(JointState, 'joint_feedforward', out.append, 10)
        executor.add_node(node)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                          and node.count_publishers('joint_feedforward') > 0
                          or proc.poll() is not None, timeout=30), 'no dynamics_node'
        assert proc.poll() is None, 'dynamics_node exited'
        spin_until(executor, lambda: False, timeout=0.3)
        stamp = 1_700_000_000 * 10**9
        for k in range(50):  # until the reliable connection is up in both directions
            pub.publish(joint_state(['q_c', 'q_a', 'q_b'], stamp + k * 10**6,
                                    [P1[2], P1[0], P1[1]], [0.0] * 3))
            if spin_until(executor, lambda: out, timeout=0.2):
                break
        assert out, 'no feedforward from the installed dynamics_node'
        msg = out[0]
        assert list(msg.name) == ['q_a', 'q_b', 'q_c']
        assert stamp <= stamp_ns(msg.header.stamp) < stamp + 50 * 10**6
        expected = gravity_forces(RobotParams.from_yaml(CONFIG), np.array(P1))
        np.testing.assert_allclose(msg.effort, expected, rtol=0, atol=1e-9)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        try:
            output, _ = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            output, _ = proc.communicate()
    assert proc.returncode == 0, f'dynamics_node exited {proc.returncode}:\n{output}'
    assert 'joint_setpoints -> joint_feedforward' in output, output
