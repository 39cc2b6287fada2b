"""The `main` shared by the package's nodes: start, spin, always clean up."""

import gc
import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from isoglide_ros.errors import IsoglideError
from isoglide_ros.nodes.draining import hand_message_info

SPIN_TIMEOUT = 0.1  # s: EventsExecutor.spin() without a timeout busy-waits and runs nothing
STOP_TIMEOUT = 5.0  # s: the longest teardown before the process leaves regardless


def _events():
    """Whether to spin with rclpy's EventsExecutor (a third of the CPU per message of the
    default executor at 1 kHz); ISOGLIDE_EXECUTOR=single_threaded selects the default one."""
    return os.environ.get('ISOGLIDE_EXECUTOR', 'events') != 'single_threaded'


def _executor(events):
    if not events:
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def run(node_class, args=None):
    """Spin one node until Ctrl-C or shutdown; a bad parameter file exits with status 1."""
    rclpy.init(args=args)
    node = None
    executor = None
    events = _events()
    hand_message_info(not events)   # the EventsExecutor fails on callbacks that take it
    try:
        node = node_class()
        # what start-up allocated (~36k objects) stays out of the cyclic collector, whose
        # full passes over it (5-9 ms) would stall a 2 kHz stream
        gc.freeze()
        executor = _executor(events)
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    except IsoglideError as error:  # refuse to start with an invalid robot
        rclpy.logging.get_logger(node_class.__name__).fatal(str(error))
        sys.exit(1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok():
            raise
        # Ctrl-C shut the context down while a callback ran (a publish then fails): a stop
    finally:
        _stop(executor, node)


def _stop(executor, node):
    """Tear down after a stop. The EventsExecutor keeps the node's handle in use, and
    destroy_node() would then spin forever without releasing the GIL: with it, the node is
    left to the process exit. SIGALRM (its default action ends the process, no Python
    needed) bounds whatever teardown remains to STOP_TIMEOUT."""
    signal.alarm(int(STOP_TIMEOUT))
    events = executor is not None and not isinstance(executor, SingleThreadedExecutor)
    if executor is not None:
        if node is not None:
            executor.remove_node(node)
        executor.shutdown()
    if node is not None and not events:
        node.destroy_node()
    rclpy.try_shutdown()
