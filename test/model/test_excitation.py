"""Excitation trajectories: rest to rest, within every limit, well conditioned, as a
JointTrajectory."""

import numpy as np
import pytest
import yaml

import reference as ref_model
from isoglide_ros.identification import excitation as ex
from isoglide_ros.errors import TrajectoryError
from isoglide_ros.planning.feedforward import check_move
from isoglide_ros.identification.fit import WARN_CONDITION
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams

PARAMS = RobotParams()
LIMITS = dict(max_velocity=0.4, max_acceleration=1.5, max_excursion=0.15, clearance=0.15)


@pytest.fixture(scope='module')
def designed():
    return ex.design_excitation(PARAMS, P1, iterations=15, **LIMITS)


def test_starts_and_ends_at_rest_at_q0(designed):
    excitation, _ = designed
    assert excitation.duration == pytest.approx(ex.PERIOD * ex.PERIODS)
    for t in (0.0, excitation.period, excitation.duration):
        q, qd, qdd = excitation.at(t)
        np.testing.assert_allclose(q, P1, atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    # and it does move: a real excitation of every axis
    q, qd, _ = excitation.at(np.linspace(0, excitation.period, 2001))
    assert (np.ptp(q, axis=0) > 0.1).all()


def test_within_every_limit_on_a_fine_sampling(designed):
    excitation, _ = designed
    t = np.linspace(0.0, excitation.duration, 200001)
    q, qd, qdd = excitation.at(t)
    tolerance = 1 + 1e-9
    assert np.abs(q - P1).max() <= LIMITS['max_excursion'] * tolerance
    assert np.abs(qd).max() <= LIMITS['max_velocity'] * tolerance
    assert np.abs(qdd).max() <= LIMITS['max_acceleration'] * tolerance
    assert excitation.speed_bound >= np.linalg.norm(qd, axis=1).max()
    # workspace with the clearance, from the independent reference geometry
    reach, sin_phi2 = ref_model.arm_status(ref_model.default_robot(), q[::10])
    assert (reach > 0).all()
    assert np.abs(sin_phi2).min() >= PARAMS.singularity_margin + LIMITS['clearance'] - 1e-9
    check_move(PARAMS, excitation)   # path and drive limits: raises if not


def test_optimized_for_the_condition_number(designed):
    excitation, condition = designed
    start, start_condition = ex.design_excitation(PARAMS, P1, iterations=0, **LIMITS)
    assert condition < 0.5 * start_condition, (condition, start_condition)
    assert condition < WARN_CONDITION     # what identify calls good enough


def test_joint_trajectory_message(designed, tmp_path):
    excitation, _ = designed
    path = tmp_path / 'excitation.yaml'
    size = ex.write_joint_trajectory(path, excitation, PARAMS.joint_names, comment='hello')
    assert size == path.stat().st_size
    assert size < 131072          # fits in one command-line argument (ros2 topic pub)
    assert path.read_text().startswith('# hello\n')
    message = yaml.safe_load(path.read_text())
    assert message == ex.joint_trajectory(excitation, PARAMS.joint_names)
    assert message['joint_names'] == ['q_a', 'q_b', 'q_c']
    points = message['points']
    assert len(points) == round(excitation.duration / ex.SPACING) + 1
    times = np.array([p['time_from_start']['sec'] + 1e-9 * p['time_from_start']['nanosec']
                      for p in points])
    np.testing.assert_allclose(np.diff(times), ex.SPACING, atol=1e-9)
    assert times[-1] == excitation.duration
    q, qd, qdd = excitation.at(times)
    np.testing.assert_allclose([p['positions'] for p in points], q, atol=5.1e-8)
    np.testing.assert_allclose([p['velocities'] for p in points], qd, atol=5.1e-8)
    np.testing.assert_allclose([p['accelerations'] for p in points], qdd, atol=5.1e-7)


def test_every_number_reads_back_as_a_float():
    """PyYAML (YAML 1.1, what ros2 topic pub reads with) takes 9e-05 for a string: small
    and large values are written so that they come back as the same floats."""
    values = [9e-05, -3e-06, 1e-300, 1e+16, 0.0, -0.0, 0.7, 2.5e-08, 123456789.0]
    point = {'positions': values[:3], 'velocities': values[3:6], 'accelerations': values[6:],
             'time_from_start': {'sec': 1, 'nanosec': 5}}
    message = {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
               'joint_names': ['q_a', 'q_b', 'q_c'], 'points': [point]}
    (back,) = yaml.safe_load(ex.joint_trajectory_yaml(message))['points']
    for field in ('positions', 'velocities', 'accelerations'):
        assert all(type(v) is float for v in back[field]), back[field]
        assert back[field] == point[field]
    assert back['time_from_start'] == {'sec': 1, 'nanosec': 5}


def test_coefficients_round_trip(designed):
    excitation, _ = designed
    again = ex.FourierExcitation.from_dict(yaml.safe_load(yaml.safe_dump(excitation.to_dict())))
    t = np.linspace(0, excitation.duration, 101)
    for a, b in zip(excitation.at(t), again.at(t)):
        np.testing.assert_array_equal(a, b)


def test_bad_excitations_refused():
    with pytest.raises(TrajectoryError, match='at rest'):
        ex.FourierExcitation(P1, np.ones((3, 3)), np.zeros((3, 3)))
    with pytest.raises(TrajectoryError, match='harmonics'):
        ex.design_excitation(PARAMS, P1, harmonics=2)
    with pytest.raises(TrajectoryError, match='max_velocity'):
        ex.design_excitation(PARAMS, P1, max_velocity=0.0)
    with pytest.raises(TrajectoryError, match='singularity margin'):
        ex.design_excitation(PARAMS, (1.43, 0.2, 0.2), iterations=0)


def test_the_command_refuses_points_too_sparse_for_the_top_harmonic(capsys):
    """15 s and 5 harmonics: a 3 s top cycle needs a point every 0.3 s at most."""
    from isoglide_ros.cli import excitation as excitation_cli
    assert excitation_cli.parse_args(['--output', 'e.yaml', '--spacing', '0.3']).spacing == 0.3
    with pytest.raises(SystemExit) as exit_:
        excitation_cli.parse_args(['--output', 'e.yaml', '--spacing', '0.31'])
    assert exit_.value.code == 2
    assert '--spacing 0.31 s' in capsys.readouterr().err
