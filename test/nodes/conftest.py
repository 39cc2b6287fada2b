"""Fixtures for tests that start real ROS 2 nodes; the helpers are in node_helpers.py
(imported by name: a bare `from conftest import` would find another folder's conftest)."""

import pytest

import node_helpers  # noqa: F401  (sets the DDS environment before rclpy starts)
import rclpy
from rclpy.executors import SingleThreadedExecutor

from isoglide_ros.tools.executables import Executables
from isoglide_ros.tools.process_graph import NodeGraph


@pytest.fixture
def ros_context():
    """An initialised rclpy context of its own, shut down after the test."""
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """A single-threaded executor on the test's context; nodes added to it are destroyed
    at the end."""
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


@pytest.fixture
def start(ros_context, executor):
    """start(**parameters) -> a dynamics_harness.Harness on a fresh DynamicsNode."""
    from dynamics_harness import starter
    return starter(ros_context, executor)


@pytest.fixture
def node_graph():
    """A NodeGraph of the source tree's nodes (`python -m`, the shared parameter file) on
    this run's ROS domain; whatever it started is stopped at the end of the test."""
    with NodeGraph(Executables.source(), stop_timeout=10.0) as graph:
        yield graph
