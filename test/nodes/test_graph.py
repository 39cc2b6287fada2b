"""isoglide_ros.tools.process_graph: a node that dies is named with its log tail, a stop is
bounded, and nothing of a graph outlives its driver's Ctrl-C (checked by process group, in
/proc)."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from node_helpers import REPO
from isoglide_ros.tools.process_graph import GraphTimeout, NodeExited, group_alive, parameter_args

TIMEOUT = 30.0   # s: the helper's wait for a graph to come up


def groups_left(pgids):
    """The processes of /proc whose process group is one of `pgids`: {pid: pgid}."""
    left = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat', 'rb') as stat:
                data = stat.read()
        except OSError:          # gone meanwhile
            continue
        fields = data[data.rindex(b')') + 2:].split()
        state, pgrp = fields[0], int(fields[2])
        if pgrp in pgids and state != b'Z':
            left[int(entry)] = pgrp
    return left


def python(code):
    return [sys.executable, '-c', code]


def test_a_node_that_dies_at_start_is_named_with_its_log_tail(node_graph, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    singularity_margin: 2.0\n')
    namespace = f'/graph_dies_{os.getpid()}'
    node_graph.start('dynamics_node', params_file=bad, namespace=namespace)
    started = time.monotonic()
    with pytest.raises(NodeExited) as caught:
        node_graph.wait_for_publishers([f'{namespace}/joint_feedforward'], timeout=TIMEOUT)
    assert time.monotonic() - started < TIMEOUT   # noticed, not timed out
    error = caught.value
    assert (error.name, error.code) == ('dynamics_node', 1)
    message = str(error)
    assert message.startswith('dynamics_node exited with status 1 while waiting for '
                              f'publishers of {namespace}/joint_feedforward'), message
    # the node's own words, from its log
    assert 'singularity_margin: must be in (0, 1), got 2.0' in message, message


@pytest.mark.parametrize('signals', [1, 2], ids=['one Ctrl-C', 'two at once'])
def test_ctrl_c_to_the_driver_leaves_no_process_of_the_graph(node_graph, signals):
    """One Ctrl-C, or two in quick succession (a second one, or `timeout` forwarding its
    own: it once interrupted the cleanup the first had started and left the nodes running)."""
    namespace = f'/graph_ctrl_c_{os.getpid()}_{signals}'
    driver = node_graph.start_command('driver', [
        sys.executable, os.path.join(REPO, 'test', 'nodes', 'graph_driver.py'), namespace])
    node_graph.wait_for_output('driver', 'pgids', timeout=90.0)
    line = next(t for t in driver.output().splitlines() if t.startswith('pgids'))
    pgids = json.loads(line.split(' ', 1)[1])
    assert sorted(pgids) == ['dynamics_node', 'simulator_node', 'trajectory_node']
    assert all(group_alive(g) for g in pgids.values()), groups_left(set(pgids.values()))
    for _ in range(signals):
        os.kill(driver.pid, signal.SIGINT)         # the driver only, as a terminal's Ctrl-C
        time.sleep(0.0)   # back to back, as pkill reaches `timeout` and its child
    try:
        try:
            code = driver.wait(timeout=20.0)
        except GraphTimeout:
            os.kill(driver.pid, signal.SIGUSR1)        # its stacks, to see where it hangs
            time.sleep(1.0)
            raise AssertionError(f'{groups_left(set(pgids.values()))} left; driver:\n'
                                 f'{driver.output()}') from None
        assert code != 0 and 'KeyboardInterrupt' in driver.output(), driver.output()
        for name, pgid in pgids.items():
            with pytest.raises(ProcessLookupError):
                os.killpg(pgid, 0)
        assert not groups_left(set(pgids.values()))
    finally:   # the nodes have sessions of their own: a failed run must not leave them
        for pgid in pgids.values():   # loading the machine for the tests after it
            try:
                os.killpg(pgid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_a_stop_is_bounded_and_takes_what_a_process_left_in_its_group(node_graph):
    # deaf: ignores SIGINT, as does its child; polite: exits on SIGINT, its child stays
    deaf = node_graph.start_command('deaf', python(
        'import signal, subprocess, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
        'subprocess.Popen(["sleep", "300"]); print("ready", flush=True); time.sleep(300)'))
    polite = node_graph.start_command('polite', python(
        'import signal, subprocess, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
        'subprocess.Popen(["sleep", "300"]); '
        'signal.signal(signal.SIGINT, signal.default_int_handler); print("ready", flush=True)\n'
        'try:\n    time.sleep(300)\nexcept KeyboardInterrupt:\n    sys.exit(0)'))
    for name in ('deaf', 'polite'):
        node_graph.wait_for_output(name, 'ready', timeout=10.0)
    pgids = {deaf.pgid, polite.pgid}
    assert len(groups_left(pgids)) == 4               # each process and its sleep
    started = time.monotonic()
    codes = node_graph.stop(timeout=1.0)
    assert time.monotonic() - started < 3.0
    assert codes == {'deaf': -signal.SIGKILL, 'polite': 0}
    assert deaf.killed and deaf.exit_text() == 'killed (no exit within 1 s of SIGINT)'
    assert not polite.killed and polite.exit_text() == 'status 0'
    deadline = time.monotonic() + 5.0                 # the orphans: reaped by init
    while groups_left(pgids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not groups_left(pgids)


def test_cpu_seconds_of_a_process_match_its_own_count(node_graph):
    busy = node_graph.start_command('busy', python(
        'import time\nwhile time.process_time() < 0.3:\n    pass\n'
        'print("cpu", time.process_time(), flush=True); time.sleep(300)'))
    node_graph.wait_for_output('busy', 'cpu', timeout=20.0)
    own = float(busy.output().split()[1])
    assert own >= 0.3
    assert abs(busy.cpu_seconds() - own) <= 0.03   # 10 ms ticks, the print after
    assert node_graph.cpu_seconds() == {'busy': busy.cpu_seconds()}


def test_parameter_overrides_are_written_as_ros_reads_them():
    assert parameter_args({'feedforward': False, 'delay': 0.25, 'goals': [],
                           'max_velocity': [1.0, 2.5], 'qos_depth': 100,
                           'generator': 'ruckig'}) == [
        '-p', 'feedforward:=false', '-p', 'delay:=0.25', '-p', 'goals:=[]',
        '-p', 'max_velocity:=[1.0, 2.5]', '-p', 'qos_depth:=100', '-p', 'generator:=ruckig']


CLAIM = ('import sys, time; from isoglide_ros.tools.process_graph import claim_domain; '
         'print(claim_domain(int(sys.argv[1]), int(sys.argv[2])), flush=True); time.sleep(60)')


def test_parallel_processes_claim_different_domains_and_a_killed_ones_comes_free():
    """claim_domain: processes that hold a claim get different domains of the range, a full
    range is refused by name, and a killed holder's domain is free again (the kernel's lock)."""
    env = dict(os.environ, PYTHONPATH=REPO)
    first, last = 200, 202   # only locks, no DDS: a range no test run or demo claims
    holders = [subprocess.Popen(python(CLAIM) + [str(first), str(last)], env=env,
                                stdout=subprocess.PIPE, text=True) for _ in range(3)]
    try:
        domains = [int(h.stdout.readline()) for h in holders]
        assert sorted(domains) == [200, 201, 202]
        full = subprocess.run(python(CLAIM.replace('time.sleep(60)', 'pass'))
                              + [str(first), str(last)], env=env, capture_output=True,
                              text=True, timeout=TIMEOUT)
        assert full.returncode == 1 and 'ROS domains 200-202: all claimed' in full.stderr
        holders[1].kill()
        holders[1].wait()
        again = subprocess.run(python(CLAIM.replace('time.sleep(60)', 'pass'))
                               + [str(first), str(last)], env=env, capture_output=True,
                               text=True, timeout=TIMEOUT)
        assert int(again.stdout) == domains[1]
    finally:
        for h in holders:
            h.kill()
            h.wait()
