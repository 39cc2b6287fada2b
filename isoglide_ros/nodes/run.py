"""The `main` shared by the package's nodes: start, spin, always clean up."""

import gc
import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from isoglide_ros.errors import IsoglideError

SPIN_TIMEOUT = 0.1  # s: EventsExecutor.spin() without a timeout busy-waits and runs nothing
STOP_TIMEOUT = 5.0  # s: the longest teardown before the process leaves regardless


def _executor():
    """rclpy's EventsExecutor (a third of the CPU per message of the default executor at
    1 kHz); ISOGLIDE_EXECUTOR=single_threaded selects the default one."""
    if os.environ.get('ISOGLIDE_EXECUTOR', 'events') == 'single_threaded':
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def _stop_on_signals():
    """SIGINT and SIGTERM only ask the spin loop to stop (it looks between two spin_once).

    rclpy's own handler raises KeyboardInterrupt wherever Python runs, often inside a
    callback that the EventsExecutor called from C++; rclpy 7.1.6 cannot hand such an
    exception back ('Unable to convert call argument') and the node exited 1 about once
    in 12 stops. A flag lets the callback finish; the loop leaves within SPIN_TIMEOUT.
    """
    stop = []

    def handler(signum, frame):
        if stop:                  # a second one: do not wait for the loop
            raise KeyboardInterrupt
        stop.append(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def run(node_class, args=None):
    """Spin one node until Ctrl-C, SIGTERM or shutdown; a bad parameter file exits with
    status 1."""
    rclpy.init(args=args, signal_handler_options=rclpy.SignalHandlerOptions.NO)
    stop = _stop_on_signals()
    node = None
    executor = None
    try:
        node = node_class()
        # what start-up allocated (~36k objects) stays out of the cyclic collector, whose
        # full passes over it (5-9 ms) would stall a 2 kHz stream
        gc.freeze()
        executor = _executor()
        executor.add_node(node)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
    except IsoglideError as error:  # refuse to start with an invalid robot
        rclpy.logging.get_logger(node_class.__name__).fatal(str(error))
        sys.exit(1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok() and not stop:
            raise
        # a second Ctrl-C, or the context shut down by another hand, while a callback ran
    finally:
        _stop(executor, node)


def _stop(executor, node):
    """Tear down after a stop. The EventsExecutor keeps the node's handle in use, and
    destroy_node() would then spin forever without releasing the GIL: with it, the node is
    left to the process exit. SIGALRM (its default action ends the process, no Python
    needed) bounds whatever teardown remains to STOP_TIMEOUT."""
    signal.alarm(int(STOP_TIMEOUT))
    # the context first, as rclpy's own signal handler did: an EventsExecutor torn down
    # while its context lives hung past the alarm about once in a full test run
    rclpy.try_shutdown()
    events = executor is not None and not isinstance(executor, SingleThreadedExecutor)
    if executor is not None:
        if node is not None:
            executor.remove_node(node)
        executor.shutdown()
    if node is not None and not events:
        node.destroy_node()
    rclpy.try_shutdown()
