"""The force_profile command: files and peaks of a move, refusal of a move that leaves the
workspace or needs more than the drives, the time-optimal generator, the limits on the plot,
argument errors (no ROS graph)."""

import os

import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml

from isoglide_ros.cli import plots
from isoglide_ros.cli import force_profile
from isoglide_ros.model.dynamics import drive_forces, inverse_dynamics
from isoglide_ros.model.paper import P1, P2, PAPER_LEVELS, paper_move
from isoglide_ros.model.params import RobotParams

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


def friction_config(tmp_path, force_limit=400.0, coulomb=10.0, viscous=20.0):
    """The shipped parameter file with other drive ratings and friction on every arm."""
    with open(CONFIG, encoding='utf-8') as stream:
        config = yaml.safe_load(stream)
    for arm in ('arm_a', 'arm_b', 'arm_c'):
        robot = config['/**']['ros__parameters'][arm]
        robot['drive']['force_limit'] = force_limit
        robot['friction'].update(coulomb=coulomb, viscous=viscous)
    path = tmp_path / 'friction.yaml'
    path.write_text(yaml.safe_dump(config), encoding='utf-8')
    return str(path)


def test_time_optimal_move_within_the_drive_limits(tmp_path, capsys):
    """The fastest move within the file's drives (400 N, 2 m/s, friction): every sample
    within the limits, the forces those of the full model (friction included), some at
    the limit, and far shorter than the paper's 10 s."""
    path = friction_config(tmp_path)
    code = force_profile.main(['--output', str(tmp_path), '--generator', 'time_optimal',
                               '--params-file', path, '--dt', '0.0005'])
    assert code == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    _, data = read_csv(tmp_path / 'force_profile.csv')
    params = RobotParams.from_yaml(path, 'force_profile')
    q, qd, qdd, forces = data[:, 1:4], data[:, 4:7], data[:, 7:10], data[:, 10:]
    np.testing.assert_allclose(forces, drive_forces(params, q, qd, qdd), rtol=1e-7, atol=1e-5)
    assert np.abs(forces).max() <= 400.0 * (1 + 1e-8)
    assert np.abs(forces).max() >= 399.0
    assert np.abs(qd).max() <= 2.0 + 1e-9
    assert data[-1, 0] < 0.5
    np.testing.assert_allclose(data[-1, 1:4], P2, atol=1e-12)
    assert 'time_optimal' in out and 'peak/limit' in out and '400' in out
    assert (tmp_path / 'force_profile.png').stat().st_size > 10_000


def test_time_optimal_with_kinematic_limits(tmp_path, capsys):
    code = force_profile.main(['--output', str(tmp_path), '--generator', 'time_optimal',
                               '--max-velocity', '0.3', '--max-acceleration', '2',
                               '--dt', '0.001'])
    assert code == 0, capsys.readouterr().err
    _, data = read_csv(tmp_path / 'force_profile.csv')
    assert np.abs(data[:, 4:7]).max() <= 0.3 + 1e-9
    assert np.abs(data[:, 7:10]).max() <= 2.0 + 1e-9
    assert np.abs(data[:, 4:7]).max() > 0.299


def test_move_beyond_the_drives_is_refused(tmp_path, capsys):
    """A quintic of 0.3 s needs more than 400 N: refused with its first failing sample, as
    the trajectory node would refuse it; no files."""
    code = force_profile.main(['--output', str(tmp_path), '--duration', '0.3',
                               '--params-file', friction_config(tmp_path)])
    assert code == 1
    err = capsys.readouterr().err
    assert 'move refused, it needs more than the drives' in err
    assert 'force limit at t=' in err and 'beyond the drive\'s force_limit 400 N' in err
    assert not (tmp_path / 'force_profile.csv').exists()


def test_the_plot_shows_the_limits(tmp_path):
    """+-limit lines where they are near the profile, a note where they are far off."""
    fig, (near, far) = plt.subplots(1, 2)
    values = np.array([[-250.0], [280.0]])
    plots._limit_lines(near, values, 300.0, 'red', 'N', 0)
    plots._limit_lines(far, values / 100, 300.0, 'red', 'N', 0)
    assert sorted(line.get_ydata()[0] for line in near.lines) == [-300.0, 300.0]
    assert not far.lines and 'off scale' in far.texts[0].get_text()
    plt.close(fig)
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 3))
    plots.plot_profiles(str(tmp_path / 'p.png'), t, q, q, q, q + 1.0, 'limits',
                        force_limits=(1.0, 2.0, 3.0), velocity_limits=(2.0, 2.0, 1.0))
    assert (tmp_path / 'p.png').stat().st_size > 10_000


@pytest.mark.parametrize('argv, message', [
    (['--generator', 'ruckig'], 'ruckig needs --max-velocity'),
    (['--generator', 'time_optimal', '--duration', '1'], 'time_optimal finds its own duration'),
    (['--generator', 'time_optimal', '--max-jerk', '1'], '--max-jerk is for --generator ruckig'),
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


def test_the_motor_torques_of_a_robot_with_a_transmission(tmp_path, capsys):
    """The ball-screw robot, time_optimal: the CSV has the motor torques (T = J k qdd +
    F e / k, written out here away from rest), the table their peaks beside the peak torque
    and the RMS beside the rated one, each within the peak."""
    import math
    path = os.path.join(REPO, 'config', 'isoglide_t3_ballscrew.yaml')
    assert force_profile.main(['--output', str(tmp_path), '--params-file', path,
                               '--generator', 'time_optimal', '--dt', '0.001']) == 0
    out = capsys.readouterr().out
    header, data = read_csv(tmp_path / 'force_profile.csv')
    assert header[-3:] == ['T_a [N*m]', 'T_b [N*m]', 'T_c [N*m]'] and len(header) == 16
    qd, qdd, force, torque = data[:, 4:7], data[:, 7:10], data[:, 10:13], data[:, 13:]
    k = 2 * math.pi / 0.01
    e = np.where(force * qd > 0, 1 / 0.9, 0.8)
    moving = np.abs(qd) > 0.04
    np.testing.assert_allclose(torque[moving], (1e-4 * k * qdd + force * e / k)[moving],
                               rtol=1e-8, atol=1e-8)   # the CSV's 9 digits
    assert np.abs(torque).max() <= 3.8 * (1 + 1e-8)
    assert 'rms T [N*m]' in out and 'T_c' in out
