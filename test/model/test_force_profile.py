"""The force_profile command: files and peaks of a move, refusal of a move that leaves the
workspace, argument errors (no ROS graph)."""

import os

import numpy as np
import pytest

from isoglide_ros.cli import force_profile
from isoglide_ros.dynamics import inverse_dynamics
from isoglide_ros.paper import P1, P2, PAPER_LEVELS, paper_move
from isoglide_ros.params import RobotParams

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(REPO, 'config', 'isoglide_t3.yaml')


def read_csv(path):
    with open(path, encoding='utf-8') as stream:
        header = stream.readline().strip().split(',')
    return header, np.loadtxt(path, delimiter=',', skiprows=1)


def test_paper_move_by_default(tmp_path, capsys):
    assert force_profile.main(['--output', str(tmp_path), '--params-file', CONFIG]) == 0
    out = capsys.readouterr().out
    header, data = read_csv(tmp_path / 'force_profile.csv')
    assert header[0] == 't [s]' and header[-1] == 'F_Ac [N]' and len(header) == 13
    t = data[:, 0]
    assert len(t) == 1001 and t[-1] == pytest.approx(10.0)
    q, qd, qdd = paper_move(t)
    np.testing.assert_allclose(data[:, 1:10], np.hstack([q, qd, qdd]), rtol=1e-8, atol=1e-12)
    forces = data[:, 10:]
    np.testing.assert_allclose(forces, inverse_dynamics(RobotParams(), q, qd, qdd),
                               rtol=1e-8)
    assert forces[:, 2].min() == pytest.approx(PAPER_LEVELS['F_Ac min'], abs=3.0)
    assert forces[:, 2].max() == pytest.approx(PAPER_LEVELS['F_Ac max'], abs=1.0)
    assert (tmp_path / 'force_profile.png').stat().st_size > 10_000
    assert f'{forces[:, 2].max():.3f}' in out   # the peak printed
    assert str(tmp_path / 'force_profile.csv') in out and 'plot:' in out


def test_ruckig_move_within_its_limits(tmp_path, capsys):
    code = force_profile.main([
        '--output', str(tmp_path), '--name', 'rk', '--generator', 'ruckig',
        '--goal', '0.8', '0.9', '0.7', '--max-velocity', '0.2', '--max-acceleration', '1',
        '--max-jerk', '10', '--dt', '0.002'])
    assert code == 0, capsys.readouterr().err
    _, data = read_csv(tmp_path / 'rk.csv')
    np.testing.assert_allclose(data[0, 1:4], P1)
    np.testing.assert_allclose(data[-1, 1:4], (0.8, 0.9, 0.7), atol=1e-9)
    assert np.abs(data[:, 4:7]).max() <= 0.2 + 1e-9
    assert np.abs(data[:, 7:10]).max() <= 1.0 + 1e-9
    assert (tmp_path / 'rk.png').is_file()


def test_quintic_shortest_within_limits(tmp_path, capsys):
    code = force_profile.main(['--output', str(tmp_path), '--max-velocity', '0.1',
                               '--max-acceleration', '0.5'])
    assert code == 0, capsys.readouterr().err
    _, data = read_csv(tmp_path / 'force_profile.csv')
    assert data[-1, 0] < 10.0   # faster than the paper's 10 s
    assert np.abs(data[:, 4:7]).max() <= 0.1 + 1e-9
    np.testing.assert_allclose(data[-1, 1:4], P2, atol=1e-12)


def test_move_leaving_the_workspace_is_refused_at_its_first_failing_point(tmp_path, capsys):
    code = force_profile.main(['--output', str(tmp_path), '--goal', '1.3', '1.3', '0.3'])
    assert code == 1
    err = capsys.readouterr().err
    assert 'move refused' in err
    assert 'path at t=' in err and 'q=(' in err and 'arm' in err
    assert not (tmp_path / 'force_profile.csv').exists()


@pytest.mark.parametrize('argv, message', [
    (['--generator', 'ruckig'], 'ruckig needs --max-velocity'),
    (['--max-jerk', '3'], '--max-jerk is for --generator ruckig'),
    (['--max-velocity', '1', '2'], 'give 1 or 3 values'),
    (['--dt', '0'], '--dt must be > 0'),
])
def test_bad_arguments(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        force_profile.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_bad_limits_and_files_exit_1(tmp_path, capsys):
    assert force_profile.main(['--output', str(tmp_path), '--duration', '1',
                               '--max-velocity', '0.01', '--max-acceleration', '1']) == 1
    assert 'force_profile:' in capsys.readouterr().err
    assert force_profile.main(['--params-file', str(tmp_path / 'missing.yaml')]) == 1
    assert 'cannot read the parameter file' in capsys.readouterr().err
