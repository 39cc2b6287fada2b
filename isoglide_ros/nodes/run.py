"""The `main` shared by the package's nodes: start, spin, always clean up."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from isoglide_ros.errors import IsoglideError


def run(node_class, args=None):
    """Spin one node until Ctrl-C or shutdown; a bad parameter file exits with status 1."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except IsoglideError as error:  # refuse to start with an invalid robot
        rclpy.logging.get_logger(node_class.__name__).fatal(str(error))
        sys.exit(1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
