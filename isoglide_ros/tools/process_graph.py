"""Run some of the package's executables as a graph of processes, and stop every one of them.

The one place that starts node processes and stops them, for the demo, the benches, the soak
and the tests. Each process runs in a session of its own (so a Ctrl-C at the terminal
reaches only the driver, which then stops the graph in order), writes to a log file of its
own (never a pipe nobody reads: a chatty node would block on it), and is stopped with SIGINT
to its process group, a bounded wait, then SIGKILL. Used as a context manager, nothing
outlives a failed test or a Ctrl-C.

    from isoglide_ros.tools.executables import find_executables
    from isoglide_ros.tools.process_graph import NodeGraph

    with NodeGraph(find_executables('source'), log_dir='out/logs') as graph:
        graph.start('dynamics_node', overrides={'stale_after': 0.1})
        graph.wait_for_publishers(['joint_feedforward'], timeout=30)
        ...                                  # graph.check() raises if a node died
        codes = graph.stop()                 # {'dynamics_node': 0}

No ROS import at module level: only wait_for_publishers without a node of the caller's
imports rclpy. Linux: CPU time and memory are read from /proc.
"""

import contextlib
import fcntl
import os
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:   # for the annotations only: executables imports this module
    from isoglide_ros.tools.executables import Executables

STOP_TIMEOUT = 20.0    # s from SIGINT to SIGKILL
START_TIMEOUT = 30.0   # s: the longest wait for a graph to come up
TAIL_LINES = 15        # lines of a log shown with an error


class GraphError(RuntimeError):
    """The graph cannot go on; the message says why."""


class NodeExited(GraphError):
    """A process of the graph exited while it should have run; the message has its log
    tail."""

    def __init__(self, process: 'NodeProcess', doing: str = '') -> None:
        self.name, self.code, self.tail = process.name, process.returncode, process.tail()
        while_ = f' while {doing}' if doing else ''
        super().__init__(f'{self.name} exited with status {self.code}{while_} '
                         f'(log {process.log_path}):\n{self.tail}')


class GraphTimeout(GraphError):
    """A wait of the graph ran out of time."""


# --- the environment ----------------------------------------------------------------------


_CLAIMED: dict[int, int] = {}   # domain -> the open, locked file that claims it


def claim_domain(first: int = 1, last: int = 100) -> int:
    """A ROS domain in first..last that no other process on this machine claimed: an
    exclusive lock on a file per domain, held while this process lives (the kernel lets go
    at exit, even at a kill), so that parallel test runs and demos never share a domain.
    The same process asking again gets its domain back. 1-100 are safe on Linux.

    Raises:
        GraphError: every domain of the range is claimed.
    """
    for domain in _CLAIMED:
        if first <= domain <= last:
            return domain
    start = os.getpid() % (last - first + 1)   # processes start their search apart
    for k in range(last - first + 1):
        domain = first + (start + k) % (last - first + 1)
        path = os.path.join(tempfile.gettempdir(), f'isoglide_ros-domain-{domain}.lock')
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _CLAIMED[domain] = fd
        return domain
    raise GraphError(f'ROS domains {first}-{last}: all claimed by other processes here')


def default_domain_id() -> int:
    """ROS_DOMAIN_ID of this process if set, else a domain no other process here claimed."""
    return int(os.environ.get('ROS_DOMAIN_ID') or claim_domain())


def local_ros_env(base: Mapping[str, str], domain_id: int) -> dict[str, str]:
    """`base` with DDS on this machine only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and on
    ROS domain `domain_id`."""
    env = dict(base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)   # deprecated in Jazzy
    return env


def use_local_domain(domain_id: int | str | None = None) -> int:
    """Put this process (its rclpy, before rclpy.init) on the graph's terms: this machine
    only, domain `domain_id` (default: default_domain_id()). Returns the domain id."""
    domain_id = default_domain_id() if domain_id is None else int(domain_id)
    os.environ.update(local_ros_env({}, domain_id))
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    return domain_id


def parameter_value(value: Any) -> str:
    """A Python value as a `-p name:=value` argument writes it (bool, number, str, list)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(parameter_value(v) for v in value) + ']'
    return str(value)


def parameter_args(overrides: Mapping[str, Any] | None) -> list[str]:
    """['-p', 'name:=value', ...] of a {name: value} dict (None: none)."""
    args = []
    for name, value in (overrides or {}).items():
        args += ['-p', f'{name}:={parameter_value(value)}']
    return args


# --- /proc ----------------------------------------------------------------------------------


def cpu_seconds(pid: int) -> float:
    """CPU time of process `pid` so far, user + system, all its threads [s] (/proc/<pid>/stat
    utime + stime; resolution one clock tick, 10 ms)."""
    with open(f'/proc/{pid}/stat', 'rb') as stat:
        data = stat.read()
    fields = data[data.rindex(b')') + 2:].split()   # after "pid (comm) ": field 3 on
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def rss_mb(pid: int) -> float:
    """Resident memory of process `pid` [MB] (VmRSS of /proc/<pid>/status)."""
    with open(f'/proc/{pid}/status', encoding='ascii') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return float('nan')


def group_alive(pgid: int) -> bool:
    """Whether any process of process group `pgid` is left."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's group of that number: none of ours
        return False
    return True


@contextlib.contextmanager
def _interrupt_deferred() -> Iterator[None]:
    """Hold a SIGINT that comes in the block until its end. A Python-level handler swap, not
    a signal mask: the children would inherit a mask, and never see their SIGINT."""
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous) or threading.current_thread() is not threading.main_thread():
        yield                  # not Python's to swap (rclpy's own handler), or not allowed
        return
    caught = []
    signal.signal(signal.SIGINT, lambda *received: caught.append(received))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            previous(*caught[0])


def _send(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


# --- one process ------------------------------------------------------------------------------


class NodeProcess:
    """One process of the graph: its argv, its log file, its exit.

    Attributes:
        name: the graph's name for it.
        argv: the command.
        log_path: its output (stdout, and stderr unless err_path is given).
        err_path: its stderr apart, or None.
        popen: the subprocess.Popen.
        pgid: its process group (= its pid: a session of its own).
        killed: whether it needed SIGKILL.
    """

    def __init__(self, name: str, argv: Sequence[str], log_path: str | os.PathLike[str],
                 env: Mapping[str, str] | None, cwd: str | os.PathLike[str] | None,
                 err_path: str | os.PathLike[str] | None = None) -> None:
        self.name, self.argv, self.log_path = name, list(argv), Path(log_path)
        self.err_path = None if err_path is None else Path(err_path)
        self.killed = False
        self.stop_timeout: float | None = None
        self._stopping = False
        with contextlib.ExitStack() as files:
            log = files.enter_context(open(self.log_path, 'w', encoding='utf-8'))
            err = (subprocess.STDOUT if self.err_path is None else
                   files.enter_context(open(self.err_path, 'w', encoding='utf-8')))
            self.popen = subprocess.Popen(self.argv, env=env, cwd=cwd,
                                          stdin=subprocess.DEVNULL, stdout=log, stderr=err,
                                          start_new_session=True)
        self.pid = self.pgid = self.popen.pid

    @property
    def returncode(self) -> int | None:
        """Its exit status, None while it runs (negative: ended by that signal)."""
        return self.popen.poll()

    def alive(self) -> bool:
        """Whether it still runs."""
        return self.popen.poll() is None

    def wait(self, timeout: float) -> int:
        """Wait for it to exit by itself; its exit status. Raises GraphTimeout."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise GraphTimeout(f'{self.name} still running after {timeout:g} s') from None

    def output(self) -> str:
        """What it has written so far (to stdout only, if its stderr is apart)."""
        return self.log_path.read_text(encoding='utf-8', errors='replace')

    def errors(self) -> str:
        """What it has written to its stderr apart so far ('' if its stderr is not apart)."""
        if self.err_path is None:
            return ''
        return self.err_path.read_text(encoding='utf-8', errors='replace')

    def tail(self, lines: int = TAIL_LINES) -> str:
        """The last lines of its log (of its stderr, if apart)."""
        text = self.output() if self.err_path is None else self.errors()
        return '\n'.join(text.splitlines()[-lines:])

    def exit_text(self) -> str:
        """Its exit in words: 'status 0', 'killed (...)', 'running'."""
        if self.killed:
            return ('killed' if self.stop_timeout is None else
                    f'killed (no exit within {self.stop_timeout:g} s of SIGINT)')
        code = self.returncode
        if code is None:
            return 'running'
        return f'status {code}' if code >= 0 else f'ended by signal {-code}'

    def cpu_seconds(self) -> float:
        """Its CPU time so far [s] (see cpu_seconds); while it runs."""
        return cpu_seconds(self.pid)

    def rss_mb(self) -> float:
        """Its resident memory [MB], while it runs."""
        return rss_mb(self.pid)

    def interrupt(self) -> None:
        """SIGINT to its group (once), if it runs."""
        self._stopping = True
        if self.alive():
            _send(self.pgid, signal.SIGINT)

    def kill(self) -> None:
        """SIGKILL to its group if it still runs, and reap it; then SIGKILL to whatever it
        left behind in its group (a child of its own that outlived it)."""
        self._stopping = True
        if self.alive():
            self.killed = True
            _send(self.pgid, signal.SIGKILL)
        self.popen.wait()
        if group_alive(self.pgid):
            _send(self.pgid, signal.SIGKILL)


# --- the graph -------------------------------------------------------------------------------


class NodeGraph:
    """Processes of the package's executables (or any command), stopped together.

    Args:
        executables: an isoglide_ros.tools.executables.Executables (how each executable is
            started, its default parameter file and environment), or None for start_command
            alone.
        log_dir: folder of the log files ('<log_prefix><name>.log'); default a temporary
            folder, removed with the graph object.
        log_prefix: start of each log file's name.
        domain_id: ROS_DOMAIN_ID of the graph (default: default_domain_id()); DDS stays on
            this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
        params_file: parameter file of every node (default: the executables').
        env: environment of the processes (default: the executables', else this one's);
            the graph only adds the ROS domain and discovery range to it.
        cwd: working folder of the processes (default: this one's).
        stop_timeout: s from SIGINT to SIGKILL.
    """

    def __init__(self, executables: 'Executables | None' = None, *,
                 log_dir: str | os.PathLike[str] | None = None, log_prefix: str = '',
                 domain_id: int | str | None = None,
                 params_file: str | os.PathLike[str] | None = None,
                 env: Mapping[str, str] | None = None, cwd: str | os.PathLike[str] | None = None,
                 stop_timeout: float = STOP_TIMEOUT) -> None:
        self.executables = executables
        if log_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix='node_graph_')
            log_dir = self._tmp.name
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.log_prefix = log_prefix
        self.domain_id = default_domain_id() if domain_id is None else int(domain_id)
        self.params_file = params_file or getattr(executables, 'params_file', None)
        base = env if env is not None else getattr(executables, 'env', None) or os.environ
        self.env = local_ros_env(base, self.domain_id)
        self.cwd = cwd
        self.stop_timeout = stop_timeout
        self.processes: dict[str, NodeProcess] = {}
        self._probe: tuple[Any, Any] | None = None

    # --- starting ---

    def start(self, name: str, *, executable: str | None = None,
              overrides: Mapping[str, Any] | None = None, namespace: str | None = None,
              ros_args: Sequence[str] = (),
              params_file: 'str | os.PathLike[str] | bool | None' = None,
              args: Sequence[str] = ()) -> NodeProcess:
        """Start one of the package's executables as a node.

        Args:
            name: the graph's name for it (also its log file's).
            executable: the package's executable (default: `name`).
            overrides: {parameter: value} given as `-p name:=value`, after the file.
            namespace: its namespace (`-r __ns:=`), e.g. to keep apart from other runs.
            ros_args: further arguments after `--ros-args`.
            params_file: its parameter file (default: the graph's; False: none).
            args: arguments before `--ros-args`.

        Returns:
            Its NodeProcess.
        """
        if self.executables is None:
            raise GraphError(f'{name}: a graph without executables runs commands only')
        argv = self.executables.command(executable or name) + list(args) + ['--ros-args']
        params_file = self.params_file if params_file is None else params_file
        if params_file:
            argv += ['--params-file', str(params_file)]
        if namespace:
            argv += ['-r', f'__ns:={namespace}']
        argv += parameter_args(overrides) + list(ros_args)
        return self.start_command(name, argv)

    def start_command(self, name: str, argv: Sequence[Any],
                      env: Mapping[str, str] | None = None,
                      stderr_apart: bool = False) -> NodeProcess:
        """Start any command as a process of the graph (a relay of a bench, a driver);
        `env` replaces the graph's environment for it; `stderr_apart`: its stderr to a log
        of its own ('<name>.stderr.log'). Returns its NodeProcess."""
        if name in self.processes:
            raise GraphError(f'{name}: already a process of this graph')
        log = self.log_dir / f'{self.log_prefix}{name}.log'
        err = self.log_dir / f'{self.log_prefix}{name}.stderr.log' if stderr_apart else None
        with _interrupt_deferred():   # a Ctrl-C between start and bookkeeping: unstoppable
            process = NodeProcess(name, [str(a) for a in argv], log,
                                  self.env if env is None else env, self.cwd, err)
            self.processes[name] = process
        return process

    def __getitem__(self, name: str) -> NodeProcess:
        return self.processes[name]

    # --- waiting ---

    def check(self, doing: str = '') -> None:
        """Raise NodeExited for a process that exited unasked (`doing`: what the graph was
        doing, for the message)."""
        for process in self.processes.values():
            if not process._stopping and not process.alive():
                raise NodeExited(process, doing)

    def wait(self, predicate: Callable[[], object], timeout: float,
             doing: str | Callable[[], str] = '', step: Callable[[], None] | None = None) -> None:
        """Call `step` (default: a 20 ms sleep) until predicate() is true.

        Args:
            predicate: () -> bool.
            timeout: s.
            doing: what is awaited, for the messages; a text or () -> text.
            step: () -> None, e.g. an executor's spin_once.

        Raises:
            NodeExited: a process exited meanwhile (with its log tail).
            GraphTimeout: `timeout` passed first.
        """
        deadline = time.monotonic() + timeout
        while not predicate():
            what = doing() if callable(doing) else doing
            self.check(what)
            if time.monotonic() > deadline:
                raise GraphTimeout(f'timed out after {timeout:g} s {what}'.rstrip())
            if step is None:
                time.sleep(0.02)
            else:
                step()

    def wait_for_publishers(self, topics: Iterable[str], timeout: float = START_TIMEOUT,
                            node: Any = None, step: Callable[[], None] | None = None) -> None:
        """Wait until every topic of `topics` has a publisher.

        Args:
            topics: topic names (relative ones resolve in `node`'s namespace).
            node: an rclpy node of the caller's, on the graph's domain; default a small one
                of the graph's own (rclpy imported then).
            step: as for wait().
        """
        node = node or self._probe_node()
        self.wait(lambda: all(node.count_publishers(t) for t in topics), timeout,
                  f'waiting for publishers of {", ".join(topics)}', step)

    def wait_for_output(self, name: str, text: str, timeout: float = START_TIMEOUT) -> None:
        """Wait until process `name` has written `text` in its log."""
        self.wait(lambda: text in self.processes[name].output(), timeout,
                  f'waiting for {name} to print {text!r}', lambda: time.sleep(0.05))

    def _probe_node(self) -> Any:
        if self._probe is None:
            import rclpy
            from rclpy.node import Node
            saved = {k: os.environ.get(k) for k in self.env if k.startswith('ROS_')}
            os.environ.update({k: self.env[k] for k in saved})   # rcl reads its range here
            try:
                context = rclpy.Context()
                rclpy.init(context=context, domain_id=self.domain_id,
                           signal_handler_options=rclpy.SignalHandlerOptions.NO)
                self._probe = (context, Node(f'node_graph_probe_{os.getpid()}',
                                             context=context))
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        return self._probe[1]

    # --- measuring ---

    def cpu_seconds(self, names: Iterable[str] | None = None) -> dict[str, float]:
        """{name: CPU time so far [s]} of the running processes (`names`, default all)."""
        return {n: self.processes[n].cpu_seconds()
                for n in (self.processes if names is None else names)
                if self.processes[n].alive()}

    # --- stopping ---

    def stop(self, names: Iterable[str] | None = None,
             timeout: float | None = None) -> dict[str, int | None]:
        """SIGINT to each process group (`names`, default all) at once, a bounded wait,
        SIGKILL for what is left (and for what a process left behind in its group).

        A second Ctrl-C during the wait kills at once.

        Returns:
            {name: exit status} of the processes asked (negative: ended by that signal;
            NodeProcess.killed says whether SIGKILL was needed).
        """
        timeout = self.stop_timeout if timeout is None else timeout
        chosen = [self.processes[n] for n in (self.processes if names is None else names)]
        try:
            for process in chosen:
                process.stop_timeout = timeout
                process.interrupt()
            deadline = time.monotonic() + timeout
            for process in chosen:
                try:
                    process.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
                process.kill()
        except KeyboardInterrupt:
            for process in chosen:
                process.kill()
            raise
        return {p.name: p.returncode for p in chosen}

    def close(self) -> None:
        """Stop every process; release the probe node."""
        try:
            self.stop()
        finally:
            if self._probe is not None:
                import rclpy
                context, node = self._probe
                self._probe = None
                node.destroy_node()
                rclpy.try_shutdown(context=context)

    def __enter__(self) -> 'NodeGraph':
        """While the graph is open, a Ctrl-C raises KeyboardInterrupt once; any later one
        (a second Ctrl-C, `timeout` forwarding its own) kills the graph's processes at once
        instead of interrupting the cleanup that the first one started (which would leave
        them running)."""
        self._previous_sigint = None
        previous = signal.getsignal(signal.SIGINT)
        if callable(previous) and threading.current_thread() is threading.main_thread():
            interrupted: list[int] = []

            def handler(signum: int, frame: Any) -> None:
                if interrupted:   # SIGKILL only: reaping here could deadlock a wait in progress
                    for process in list(self.processes.values()):
                        if process.alive():
                            process.killed = True
                            _send(process.pgid, signal.SIGKILL)
                    return
                interrupted.append(signum)
                raise KeyboardInterrupt

            self._previous_sigint = previous
            signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.close()
        finally:
            if self._previous_sigint is not None:
                signal.signal(signal.SIGINT, self._previous_sigint)
                self._previous_sigint = None
