"""A short run of the demo: its acts on node processes, their tables and files."""

import os
import re
import sys

import numpy as np
import pytest

from node_helpers import REPO
from isoglide_ros.tools.process_graph import NodeGraph

TIMEOUT = 240   # s: the short demo takes about 60 s


def run_demo(*args, env=None):
    """(exit status, stdout, stderr) of the demo; past TIMEOUT it gets a Ctrl-C (SIGINT),
    so that it stops its nodes, and the test fails."""
    env = dict(os.environ if env is None else env)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [REPO, env.get('PYTHONPATH')]))
    with NodeGraph(env=env, cwd=REPO, stop_timeout=60.0) as graph:
        demo = graph.start_command('demo', [sys.executable, '-m', 'isoglide_ros.cli.demo',
                                            *args], stderr_apart=True)
        code = demo.wait(TIMEOUT)
        return code, demo.output(), demo.errors()


@pytest.fixture(scope='module')
def short_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    code, stdout, stderr = run_demo('--short', '--hold', '0.5', '--nodes', 'source',
                                    '--output', str(out), '--domain-id',
                                    os.environ['ROS_DOMAIN_ID'])
    assert code == 0, f'demo exited {code}:\n{stdout}\n{stderr}'
    return out, stdout, stderr


def table_row(stdout, name):
    """The numbers of the table row that starts with `name`."""
    for line in stdout.splitlines():
        if line.startswith(name):
            return [float(v) for v in re.findall(r'[-+]?\d+\.\d+', line[len(name):])]
    raise AssertionError(f'no row {name!r} in:\n{stdout}')


def test_prints_the_peak_forces_beside_the_paper(short_demo):
    _, stdout, _ = short_demo
    assert 'three processes' in stdout
    for name, low, high in (('F_Aa peak', 10, 25), ('|F_Ab| peak', 18, 35),
                            ('F_Ac min', 235, 250), ('F_Ac max', 252, 265)):
        pipeline, paper = table_row(stdout, name)[:2]
        assert low < pipeline < high, f'{name}: {pipeline} N'
        assert paper in (12.0, 22.0, 249.0, 255.0)


def test_feedforward_tracks_far_better_than_the_pd_alone(short_demo):
    _, stdout, _ = short_demo
    with_ff = table_row(stdout, 'feedforward + PD')    # max [mm] per axis
    pd_alone = table_row(stdout, 'PD alone')
    # about 0.01 mm on an idle machine, 1 mm when the nodes are starved (setpoint gaps);
    # the PD alone sags under gravity on axis c: F_Ac / Kp = 250 N / 2000 N/m
    assert max(with_ff) < 30.0, f'with feedforward: {with_ff} mm'
    assert 50.0 < pd_alone[2] < 200.0, f'PD alone, axis c (gravity): {pd_alone[2]} mm'
    assert max(pd_alone) > 4 * max(with_ff)


def test_writes_plots_csv_and_logs_and_says_where(short_demo):
    out, stdout, stderr = short_demo
    for name in ('demo_profiles.png', 'demo_tracking.png', 'demo.csv'):
        assert (out / name).stat().st_size > 10_000, name
        assert str(out / name) in stdout
    with open(out / 'demo.csv', encoding='utf-8') as stream:
        header = stream.readline().strip().split(',')
    data = np.loadtxt(out / 'demo.csv', delimiter=',', skiprows=1)
    assert len(header) == data.shape[1] == 22
    assert header[0] == 't [s]' and header[-1] == 'error_c PD alone [m]'
    assert data.shape[0] > 500 and data[-1, 0] > 3.0          # the 3 s move and after
    np.testing.assert_allclose(data[0, 1:4], (0.7, 0.8, 0.9), atol=1e-6)
    np.testing.assert_allclose(data[-1, 1:4], (0.95, 1.05, 0.65), atol=1e-6)
    assert np.isfinite(data).all()
    logs = sorted(p.name for p in (out / 'logs').iterdir())
    first = [name for name in logs if '_again' not in name]   # a held-up move played again
    # act 1: 2 runs x 3 nodes; act 2: simulator, trajectory node; act 3: the excitation
    # (3 nodes and record), 3 check runs x 3 nodes, the first recorded too (held out); the
    # push: simulator, trajectory node
    assert len(first) == 6 + 2 + 4 + 9 + 1 + 2, logs
    for log in (out / 'logs').iterdir():
        assert 'Traceback' not in log.read_text(), log.name
    # progress on stderr while it ran, and a clean stop of every run, replays included
    replays = stderr.count('playing it again')
    assert stderr.count('nodes stopped cleanly') == 2 + 1 + 4 + 1 + replays
    assert len(logs) - len(first) >= 2 * replays
    assert 'moving, t =' in stderr


def test_help_needs_no_ros_graph():
    code, stdout, _ = run_demo('--help')
    assert code == 0 and '--short' in stdout and '--nodes' in stdout


def test_installed_nodes_missing_is_a_clear_error(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'}
    code, _, stderr = run_demo('--nodes', 'installed', '--output', str(tmp_path), env=env)
    assert code == 1
    assert 'not installed where ament_index looks' in stderr


def test_an_unknown_act_is_refused_naming_the_acts():
    code, _, stderr = run_demo('--acts', 'paper,encore')
    assert code == 2
    assert "--acts: unknown ['encore'], expected some of paper" in stderr


def test_the_time_optimal_act_is_faster_than_the_quintic_within_the_same_limits(short_demo):
    """The ball-screw robot (issue 20): 0.281 s within the motors' peak torque against the
    quintic's 0.469 s, every motor torque of joint_feedforward (effort / k) within the peak
    and the slider forces within force_limit."""
    out, stdout, _ = short_demo
    duration, *peaks = table_row(stdout, 'time_optimal (joint_feedforward)')
    quintic, *_ = table_row(stdout, 'shortest quintic at these limits')
    assert abs(duration - 0.2813) < 0.002 and abs(quintic - 0.4688) < 0.002
    forces, torques = peaks[:3], peaks[3:]
    assert max(torques) <= 3.8 * (1 + 1e-3) and max(torques) > 3.7
    assert max(forces) < 2000.0
    assert (out / 'demo_time_optimal.png').stat().st_size > 10_000


def test_the_tuning_act_identifies_the_real_robot_and_tracks_better(short_demo):
    """The identified file tracks the real robot (payload, friction) far better than the
    nominal one; the PD alone is the worst; the files are written and loadable."""
    from isoglide_ros.model.params import RobotParams
    out, stdout, _ = short_demo
    nominal = max(table_row(stdout, 'nominal file + PD'))
    identified = max(table_row(stdout, 'identified file + PD'))
    pd_alone = max(table_row(stdout, 'PD alone, real robot'))
    assert identified < nominal / 3, (identified, nominal)
    assert pd_alone > nominal
    params = RobotParams.from_yaml(out / 'identified.yaml')
    assert params.arm_c.friction.coulomb > 1.0        # the real robot's friction, found
    for name in ('excitation.yaml', 'identified_forces.png', 'demo_tuning.png'):
        assert (out / name).stat().st_size > 10_000, name
    assert (out / 'tuning_run' / 'metadata.yaml').is_file()
    # the hold-out check: the identified file on the recorded nominal check move, unfitted
    assert (out / 'tuning_check' / 'metadata.yaml').is_file()
    assert f'held-out run [H1] {out / "tuning_check"}' in stdout
    held_nominal = table_row(stdout, '  nominal file        RMS')
    held_identified = table_row(stdout, '  identified file     RMS')
    assert max(held_identified) < min(held_nominal) / 3, (held_identified, held_nominal)


def test_the_push_act_aborts_on_axis_c_and_stops_within_the_ratings(short_demo):
    """A push on axis c its 600 N drive cannot hold: the trajectory node aborts on its path
    tolerance, names axis c, brakes to rest; no force beyond the ratings is commanded."""
    out, stdout, _ = short_demo
    line = next(line for line in stdout.splitlines() if 'aborted at t =' in line)
    pushed = float(re.search(r'pushed at t = (\d+\.\d+) s', line).group(1))
    aborted = float(re.search(r'aborted at t = (\d+\.\d+) s', line).group(1))
    assert 'on axis c' in line and 0 < aborted - pushed < 0.5, line
    error = float(re.search(r'(\d+\.\d+) mm following error', line).group(1))
    assert error > 20.0                                   # the default path_tolerance
    peak, limit = (float(v) for v in re.findall(
        r'largest force commanded: (\d+\.\d+) N of (\d+) N', stdout)[0])
    assert peak <= limit
    assert (out / 'demo_push.png').stat().st_size > 10_000
