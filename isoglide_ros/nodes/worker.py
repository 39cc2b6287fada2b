"""One background thread for a node's long jobs (whole trajectories), off its executor.

Why: annotating a 1000-point trajectory takes 30-70 ms of Python; in the executor it would
hold up the setpoint stream beside it for as long (at 1 kHz, 30-70 setpoints late, the older
of them stale). In a thread of its own the executor gets the interpreter back at every
switch interval (5 ms): measured on this machine, a 1 kHz loop beside a 1000-point
annotation waits at most 6.4 ms instead of 45 ms (doc/ros2_control.md).

The rule that keeps it simple: a job touches only what it was given, values the node swaps
as a whole (a model, a float), its own publisher and its own Counters; the executor's
thread only reads those counts (for /diagnostics). rclpy's publish and logging are
thread-safe. The EventsExecutor has no guard conditions, so results are not handed back.
"""

import queue
import threading

STOP_TIMEOUT = 5.0   # s: the longest a node's destruction waits for a running job


class Worker:
    """Runs submitted jobs one at a time, in order, in a daemon thread.

    Args:
        name: the thread's name.
        depth: how many jobs may wait; a job submitted beyond is refused.
        on_error: called (in the thread) with an exception a job let through; the thread
            goes on with the next job.
    """

    def __init__(self, name, depth, on_error):
        self._jobs = queue.Queue(maxsize=depth)
        self._on_error = on_error
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job, *args):
        """Queue job(*args); False (nothing queued) if `depth` jobs wait already."""
        try:
            self._jobs.put_nowait((job, args))
        except queue.Full:
            return False
        return True

    def waiting(self):
        """How many jobs wait (not counting the one running)."""
        return self._jobs.qsize()

    def stop(self, timeout=STOP_TIMEOUT):
        """Let the running job finish, drop the waiting ones, end the thread."""
        while True:
            try:
                self._jobs.get_nowait()
            except queue.Empty:
                break
        try:
            self._jobs.put((None, ()), timeout=timeout)
        except queue.Full:
            return
        self._thread.join(timeout)

    def _run(self):
        while True:
            job, args = self._jobs.get()
            if job is None:
                return
            try:
                job(*args)
            except Exception as error:  # noqa: BLE001 (reported; the next job runs)
                try:
                    self._on_error(error)
                except Exception:  # noqa: BLE001 (a node torn down meanwhile)
                    pass
