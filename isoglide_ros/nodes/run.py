"""The `main` shared by the package's nodes: start, spin, always clean up.

A node that cannot start (a parameter file missing or malformed, a parameter refused)
says why in one line and exits 1. SIGINT and SIGTERM, however many arrive (a terminal's
Ctrl-C reaches the whole process group, and ``ros2 launch`` sends its own on top), stop
the node with exit status 0; a managed node is deactivated first (the trajectory node brakes
a running move to rest), within STOP_TIMEOUT; then everything is destroyed in a set order
and the process leaves without the interpreter's finalization (`_leave`: why).
"""

import faulthandler
import gc
import os
import signal
import sys
from typing import Any
from collections.abc import Callable

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from isoglide_ros.errors import IsoglideError

SPIN_TIMEOUT = 0.1  # s: EventsExecutor.spin() without a timeout busy-waits and runs nothing
STOP_TIMEOUT = 5.0  # s: the longest a stop may take before the process leaves regardless


def _executor() -> Any:
    """rclpy's EventsExecutor (a third of the CPU per message of the default executor at
    1 kHz); ISOGLIDE_EXECUTOR=single_threaded selects the default one."""
    if os.environ.get('ISOGLIDE_EXECUTOR', 'events') == 'single_threaded':
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def _stop_on_signals() -> list[int]:
    """SIGINT and SIGTERM only ask the spin loop to stop (it looks between two spin_once).

    rclpy's own handler raises KeyboardInterrupt wherever Python runs, often inside a
    callback that the EventsExecutor called from C++; rclpy 7.1.6 cannot hand such an
    exception back ('Unable to convert call argument') and the node exited 1 about once
    in 12 stops; a second signal raising during the teardown made it die of SIGINT. Here
    a signal never raises: the first arms SIGALRM (its default action ends the process, no
    Python needed), so a callback that never returns cannot hold the stop past
    STOP_TIMEOUT; later ones change nothing.
    """
    stop: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        if not stop:
            signal.alarm(int(STOP_TIMEOUT))
            faulthandler.dump_traceback_later(STOP_TIMEOUT - 1.0)   # what held it, if it hangs
        stop.append(signum)

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def params_file_problem(args: list[str]) -> str | None:
    """Why a ``--params-file`` among the ROS arguments cannot be read, in one line, or None.
    rcl would say it in a traceback (rclpy.init raises RCLError)."""
    inside = False
    for arg, following in zip(args, args[1:] + ['']):
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside and arg == '--params-file':
            try:
                with open(following, encoding='utf-8') as stream:
                    document = yaml.safe_load(stream)
            except OSError as error:
                return f'--params-file {following}: {error.strerror or error}'
            except yaml.YAMLError as error:
                where = getattr(error, 'problem_mark', None)
                line = f' (line {where.line + 1})' if where is not None else ''
                return f'--params-file {following}: not YAML{line}: ' \
                       f'{getattr(error, "problem", None) or error}'
            if document is not None and not isinstance(document, dict):
                return f'--params-file {following}: expected a mapping of node names'
    return None


def run(node_class: Callable[[], Any], args: list[str] | None = None,
        then: Callable[[], None] | None = None) -> None:
    """Spin one node until Ctrl-C, SIGTERM or shutdown, tear it down, call `then` (what the
    process does last: the recorder closes its bag) and leave with status 0 without the
    interpreter's finalization (see _leave); a node that cannot start exits with status 1
    and one line that says why."""
    name = getattr(node_class, '__name__', 'node')
    problem = params_file_problem(list(sys.argv if args is None else args))
    if problem:
        print(f'[FATAL] [{name}]: {problem}', file=sys.stderr)
        sys.exit(1)
    try:
        rclpy.init(args=args, signal_handler_options=rclpy.SignalHandlerOptions.NO)
    except _rclpy.RCLError as error:   # an argument rcl refuses
        print(f'[FATAL] [{name}]: {str(error).split(", at ")[0]}', file=sys.stderr)
        sys.exit(1)
    # a crash in rclpy's C++ (the experimental EventsExecutor has known segfaults at
    # teardown, ros2/rclpy#1644) leaves every thread's Python stack on stderr, in the log
    faulthandler.enable()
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
        if rclpy.ok() and hasattr(node, 'stop_before_exit'):
            node.stop_before_exit()   # a managed node brakes a running move first
    except IsoglideError as error:  # refuse to start with an invalid robot
        rclpy.logging.get_logger(name).fatal(str(error))
        sys.exit(1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok() and not stop:
            raise
        # the context shut down by another hand while a callback ran
    finally:
        _stop(executor, node)
    if then is not None:
        then()
    _leave()


def _ignore_signals() -> None:
    """A SIGINT or SIGTERM during the teardown (launch's own after the terminal's) changes
    nothing: the process is leaving."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def _stop(executor: Any, node: Any) -> None:
    """Tear down after a stop, everything destroyed here, in this order: the context, the
    executor (the node removed first), the node, the context's handle (its DDS participant:
    the other nodes see this one leave at once). SIGALRM bounds it to STOP_TIMEOUT."""
    signal.alarm(int(STOP_TIMEOUT))
    # a teardown stuck in C++ (the GIL held: no Python handler runs) dumps every thread's
    # stack before SIGALRM ends it
    faulthandler.dump_traceback_later(STOP_TIMEOUT - 1.0)
    _ignore_signals()
    # the context first, as rclpy's own signal handler did: an EventsExecutor torn down
    # while its context lives hung past the alarm about once in a full test run
    rclpy.try_shutdown()
    _ignore_signals()   # rclpy's shutdown puts back the handlers it found at init
    if executor is not None:
        if node is not None:
            executor.remove_node(node)
        executor.shutdown()
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    rclpy.get_default_context().destroy()


def _leave() -> None:
    """Exit 0 at once, what is buffered written first. The interpreter's finalization would
    destroy rclpy's and Fast DDS's remaining objects in no set order: a trajectory node
    died there of SIGSEGV (past faulthandler, which finalization turns off) or hung until
    SIGALRM in about one stop of a hundred (the demo's three nodes stopped together)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
