"""The dynamics node started as `ros2 run isoglide_ros dynamics_node` would start it: the
executable installed by colcon, `--ros-args --params-file config/isoglide_t3.yaml`, with
nothing of the source tree on its PYTHONPATH."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from rclpy.node import Node
from sensor_msgs.msg import JointState

from node_helpers import CONFIG, spin_until
from isoglide_ros.model.dynamics import gravity_forces
from isoglide_ros.tools.executables import Executables, clean_env, colcon_build, site_packages
from isoglide_ros.tools.process_graph import NodeGraph
from isoglide_ros.nodes.convert import joint_state, stamp_ns
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

PACKAGE = 'isoglide_ros'


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """A copying `colcon build` of the repo into a temporary workspace: its install prefix."""
    return colcon_build(tmp_path_factory.mktemp('dynamics_ws'), timeout=120)


def _run_env(prefix):
    """As after sourcing install/setup.bash: the install's Python first, no source tree."""
    return clean_env(AMENT_PREFIX_PATH=os.pathsep.join([str(prefix), sys.prefix]),
                     PYTHONPATH=str(site_packages(prefix)))


def test_ros2_run_dynamics_node(install, monkeypatch, tmp_path, ros_context, executor):
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join([str(install), sys.prefix]))
    prefix = Path(get_package_prefix(PACKAGE))
    assert prefix == install
    exe = prefix / 'lib' / PACKAGE / 'dynamics_node'   # what `ros2 run` starts
    assert os.access(exe, os.X_OK), f'{exe} is not an executable'
    executables = Executables.installed(prefix, env=_run_env(prefix))
    assert executables.command('dynamics_node') == [str(exe)]
    where = subprocess.run(
        [sys.executable, '-c', 'import isoglide_ros.nodes.dynamics_node as m; print(m.__file__)'],
        env=executables.env, cwd=tmp_path, text=True, capture_output=True, timeout=60)
    assert Path(where.stdout.strip()).is_relative_to(prefix), where  # not the source tree

    ns = f'/ros2_run_test_{os.getpid()}'  # other runs may share the ROS domain
    with NodeGraph(executables, params_file=CONFIG, cwd=tmp_path, stop_timeout=15.0) as graph:
        process = graph.start('dynamics_node', namespace=ns)
        # the graph added nothing to the install's PYTHONPATH (no source tree)
        assert graph.env['PYTHONPATH'] == str(site_packages(prefix)), graph.env['PYTHONPATH']
        node = Node('ros2_run_test', namespace=ns, context=ros_context)
        out = []
        pub = node.create_publisher(JointState, 'joint_setpoints', 10)
        node.create_subscription(JointState, 'joint_feedforward', out.append, 10)
        executor.add_node(node)
        graph.wait_for_publishers(['joint_feedforward'], timeout=30, node=node)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, timeout=30), \
            'no dynamics_node'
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
        code = graph.stop()['dynamics_node']
    output = process.output()
    assert code == 0, f'dynamics_node exited {code}:\n{output}'
    assert 'joint_setpoints -> joint_feedforward' in output, output
