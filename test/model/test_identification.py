"""Identification on exact data, the physical parameter vector, CSV runs and bad input.

The closed-loop simulated runs with noise, recorded as bags, are in
test/nodes/test_identification_run.py.
"""

import dataclasses

import numpy as np
import pytest
import yaml

import reference as ref_model
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.errors import IdentificationError
from isoglide_ros.identification.excitation import design_excitation
from isoglide_ros.identification.fit import (
    MIN_SAMPLES, identify, prepare, write_params_file)
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams
from isoglide_ros.identification.physical_parameters import (
    MIN_MASS, params_from_barycentric, physical_parameters, physical_violations)
from isoglide_ros.identification.regressor import (
    PARAMETER_NAMES, barycentric, base_parameters, regressor)
from isoglide_ros.io.csv_runs import read_csv, write_csv
from isoglide_ros.io.run_data import RunData
from isoglide_ros.io.run_files import read_run
from isoglide_ros.sim.simulator import off_nominal_robot
from isoglide_ros.planning.trajectory import plan_quintic

NOMINAL = RobotParams()
RATE = 500.0   # Hz


@pytest.fixture(scope='module')
def move():
    """A rest-to-rest Fourier move, not optimized (a quick one for exact-data tests)."""
    excitation, _ = design_excitation(NOMINAL, P1, period=10.0, periods=2, iterations=0)
    return excitation


def true_forces(robot, q, qd, qdd):
    """The drive forces of `robot`, computed independently of the library (whose kernel the
    regressor shares): whole-chain virtual power plus the friction law written out."""
    coulomb, viscous, band = (np.array(c) for c in robot.friction_constants)
    return (ref_model.inverse_dynamics(ref_model.from_params(robot), q, qd, qdd)
            + coulomb * np.tanh(qd / band) + viscous * qd)


def exact_run(robot, move, rate=RATE):
    """The robot following `move` exactly: the efforts are its drive forces."""
    t = np.arange(0.0, move.duration, 1.0 / rate)
    q, qd, qdd = move.at(t)
    return RunData(t, q, qd, true_forces(robot, q, qd, qdd), NOMINAL.joint_names, 'exact')


def test_exact_data_give_the_base_parameters(move, rng):
    true = off_nominal_robot(NOMINAL, rng)
    result = identify(NOMINAL, exact_run(true, move))
    expected = result.base.B @ barycentric(true)
    relative = np.abs(result.fit.theta - expected) / np.abs(expected)
    assert relative.max() < 1e-6, dict(zip(result.base.names, relative))
    np.testing.assert_allclose(result.theta, result.fit.theta, rtol=1e-9)  # no constraint
    assert result.constraints == ''
    assert result.reproduction < 1e-9
    assert result.rms_identified.max() < 1e-4 < result.rms_nominal.min()
    # on another move the identified file gives the true robot's forces
    validation = plan_quintic(P1, np.zeros(3), np.zeros(3), P2, 2.0)
    q, qd, qdd = validation.at(np.linspace(0, 2, 501))
    np.testing.assert_allclose(drive_forces(result.params, q, qd, qdd),
                               true_forces(true, q, qd, qdd), atol=1e-4)


def test_uneven_stamps_and_gaps(move, rng):
    """Jittered stamps are interpolated onto a grid, a gap cuts the run in two segments."""
    true = off_nominal_robot(NOMINAL, rng)
    run = exact_run(true, move, rate=1000.0)
    t = run.t + rng.uniform(-2e-5, 2e-5, run.t.shape)
    t[0] = 0.0
    keep = (run.t < 6.0) | (run.t > 7.0)
    jittered = run._replace(t=t[keep], q=run.q[keep], qd=run.qd[keep],
                            effort=run.effort[keep])
    samples = prepare(NOMINAL, jittered)
    assert samples.segments == 2 and samples.resampled
    result = identify(NOMINAL, jittered, bias_check=False)
    expected = result.base.B @ barycentric(true)
    assert (np.abs(result.fit.theta - expected) / np.abs(expected)).max() < 1e-3


def test_physical_parameters_minimum_change(rng):
    true = off_nominal_robot(NOMINAL, rng)
    q = P1 + rng.uniform(-0.1, 0.1, (400, 3))
    base = base_parameters(regressor(NOMINAL, q, rng.uniform(-1, 1, q.shape),
                                     rng.uniform(-3, 3, q.shape)))
    covariance = np.eye(base.rank) * 1e-4
    theta = base.B @ barycentric(true)
    pi, note = physical_parameters(NOMINAL, base, theta, covariance)
    assert note == ''
    np.testing.assert_allclose(base.B @ pi, theta, rtol=1e-12)
    # an unidentifiable parameter keeps its nominal value
    k = PARAMETER_NAMES.index('arm_c.link2.first_moment')
    assert pi[k] == pytest.approx(barycentric(NOMINAL)[k], rel=1e-12)

    # a nominal centre of mass at the end of its link, and a larger first moment: the
    # minimum change puts the centre of mass past the end, another pi with the same base
    # parameters (a heavier link 3) does not
    arm = dataclasses.replace(NOMINAL.arm_a, link2=dataclasses.replace(NOMINAL.arm_a.link2,
                                                                       com=0.63))
    nominal = dataclasses.replace(NOMINAL, arm_a=arm)
    i = next(i for i, n in enumerate(base.names) if n.startswith('arm_a.link2.first_moment'))
    shifted = base.B @ barycentric(nominal)
    shifted[i] += 0.5
    pi, note = physical_parameters(nominal, base, shifted, covariance)
    assert 'chosen to obey the schema (fit unchanged)' in note and 'arm_a.link2' in note
    np.testing.assert_allclose(base.B @ pi, shifted, rtol=1e-8)
    assert physical_violations(nominal, pi, 1e-9) == []

    # negative friction: no robot has it; fitted under the constraints
    j = base.names.index('arm_b.friction.coulomb')
    negative = theta.copy()
    negative[j] = -2.0
    pi, note = physical_parameters(NOMINAL, base, negative, covariance)
    assert 'fitted under the constraints' in note and 'arm_b.friction.coulomb' in note
    assert pi[PARAMETER_NAMES.index('arm_b.friction.coulomb')] == pytest.approx(0.0, abs=1e-9)
    others = np.arange(base.rank) != j
    np.testing.assert_allclose((base.B @ pi)[others], negative[others], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize('axis', ['a', 'c'])
def test_constrained_fit_on_the_mass_and_inertia_floors(rng, tmp_path, axis):
    """The mass an axis moves at 2 g: its platform, slider and two links weigh at least
    MIN_MASS each, so no robot has it; the fit under the constraints puts bodies on
    MIN_MASS and inertias about the centre of mass on 0. It lands there exactly (SLSQP
    leaves them a rounding below: 'platform.mass = 0.001 kg (must be >= 0.001 kg)',
    'inertia about the centre of mass -4.9e-29 kg*m^2 < 0' were refused as 'no physical
    robot near the fit'), and the file it gives loads."""
    true = off_nominal_robot(NOMINAL, rng)
    q = P1 + rng.uniform(-0.1, 0.1, (400, 3))
    base = base_parameters(regressor(NOMINAL, q, rng.uniform(-1, 1, q.shape),
                                     rng.uniform(-3, 3, q.shape)))
    theta = base.B @ barycentric(true)
    i = next(i for i, n in enumerate(base.names) if f'arm_{axis}.slider_mass' in n)
    theta[i] = 0.002
    pi, note = physical_parameters(NOMINAL, base, theta, np.eye(base.rank) * 1e-4)
    assert 'fitted under the constraints' in note
    masses = pi[[PARAMETER_NAMES.index(n) for n in PARAMETER_NAMES if n.endswith('mass')]]
    assert masses.min() == MIN_MASS and np.count_nonzero(masses == MIN_MASS) >= 2
    links = [(PARAMETER_NAMES.index(f'{link}.{field}') for field in
              ('mass', 'first_moment', 'joint_inertia'))
             for link in (f'arm_{j}.link{k}' for j in 'abc' for k in (2, 3))]
    about_com = np.array([pi[J] - pi[s] ** 2 / pi[m] for m, s, J in links])
    assert about_com.min() == 0.0
    assert physical_violations(NOMINAL, pi, 0.0) == []
    params = params_from_barycentric(NOMINAL, pi)
    path = tmp_path / 'floors.yaml'
    write_params_file(path, params)
    assert RobotParams.from_yaml(path) == params
    assert min(link.inertia for arm in params.arms for link in (arm.link2, arm.link3)) == 0.0


def test_parameter_file_round_trip(tmp_path, rng):
    true = off_nominal_robot(NOMINAL, rng)
    nominal_file = tmp_path / 'nominal.yaml'
    nominal_file.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'platform': {'mass': 5.66}, 'use_sim_time': False}},
        'dynamics_node': {'ros__parameters': {'model_terms': 'full'}},
        'simulator_node': {'ros__parameters': {'kp': [1.0, 2.0, 3.0],
                                               'arm_b': {'slider_mass': 2.5}}}}))
    path = tmp_path / 'identified.yaml'
    write_params_file(path, true, 'a comment\nsecond line', nominal_file)
    assert RobotParams.from_yaml(path) == true
    document = yaml.safe_load(path.read_text())
    assert document['dynamics_node'] == {'ros__parameters': {'model_terms': 'full'}}
    # the simulator keeps the robot the nominal file gave it, not the identified /**
    assert RobotParams.from_yaml(path, 'simulator_node') == RobotParams.from_yaml(
        nominal_file, 'simulator_node')
    assert document['simulator_node']['ros__parameters']['kp'] == [1.0, 2.0, 3.0]
    assert document['/**']['ros__parameters']['use_sim_time'] is False
    assert path.read_text().startswith('# a comment\n# second line\n')


def test_csv_round_trip_and_plotjuggler_columns(tmp_path, rng):
    t = np.arange(300) * 0.002
    data = [rng.normal(size=(300, 3)) for _ in range(3)]
    run = RunData(t, *data, NOMINAL.joint_names, 'x')
    path = tmp_path / 'run.csv'
    write_csv(path, run)
    again = read_run(path, NOMINAL.joint_names)
    for a, b in zip(run[:4], again[:4]):
        np.testing.assert_array_equal(a, b)
    # PlotJuggler's export: __time and /topic/joint/field columns, any order, extra columns
    names = ['__time'] + [f'/joint_states/{j}/{f}' for f in ('effort', 'velocity', 'position')
                          for j in ('q_c', 'q_b', 'q_a')] + ['/other/x']
    rows = np.column_stack([t + 100.0] + [d[:, k] for d in data[::-1] for k in (2, 1, 0)]
                           + [t])
    plot = tmp_path / 'plotjuggler.csv'
    plot.write_text(','.join(names) + '\n' + '\n'.join(','.join(repr(v) for v in r)
                                                     for r in rows.tolist()) + '\n')
    again = read_csv(plot, NOMINAL.joint_names)
    np.testing.assert_allclose(again.t, t, atol=1e-12)
    for a, b in zip(data, again[1:4]):
        np.testing.assert_array_equal(a, b)


def test_csv_bad_input(tmp_path):
    path = tmp_path / 'bad.csv'
    path.write_text('t,q_a/position,q_b/position\n0,1,2\n')
    with pytest.raises(IdentificationError, match=r"q_c/position") as error:
        read_csv(path, NOMINAL.joint_names)
    assert error.value.kind == 'data'
    header = 't,' + ','.join(f'{j}/{f}' for f in ('position', 'velocity', 'effort')
                             for j in ('q_a', 'q_b', 'q_c'))
    path.write_text(header + '\n0' + ',1' * 9 + '\n0.1' + ',nan' * 9 + '\n')
    with pytest.raises(IdentificationError, match='row 2') as error:
        read_csv(path, NOMINAL.joint_names)
    assert error.value.kind == 'data'
    for bad_row, message in (('0.2,1,1,,1,1,1,1,1,1', "line 3, column 'q_c/position': '' is"),
                             ('0.2,1,1,1,1,x,1,1,1,1', "line 3, column 'q_b/velocity': 'x' is"),
                             ('0.2,1,1', "line 3, column 'q_c/position': no value")):
        path.write_text(header + '\n0' + ',1' * 9 + '\n' + bad_row + '\n')
        with pytest.raises(IdentificationError, match=message) as error:
            read_csv(path, NOMINAL.joint_names)
        assert error.value.kind == 'data'
    path.write_text('x,y\n1,2\n')
    with pytest.raises(IdentificationError, match='time column') as error:
        read_csv(path, NOMINAL.joint_names)
    assert error.value.kind == 'input'


def test_bad_runs(move, rng):
    true = off_nominal_robot(NOMINAL, rng)
    run = exact_run(true, move)
    few = run._replace(t=run.t[:MIN_SAMPLES - 1], q=run.q[:MIN_SAMPLES - 1],
                       qd=run.qd[:MIN_SAMPLES - 1], effort=run.effort[:MIN_SAMPLES - 1])
    with pytest.raises(IdentificationError, match='samples') as error:
        identify(NOMINAL, few)
    assert error.value.kind == 'samples'
    still = run._replace(q=np.tile(P1, (len(run.t), 1)), qd=np.zeros_like(run.qd),
                         effort=np.tile(drive_forces(true, np.array(P1), np.zeros(3),
                                                     np.zeros(3)), (len(run.t), 1)))
    with pytest.raises(IdentificationError, match='does not move') as error:
        identify(NOMINAL, still)
    assert error.value.kind == 'excitation'
    # one axis moving slowly: the motion says nothing about most parameters
    slow = run._replace(q=np.tile(P1, (len(run.t), 1)) + [[0, 0, 0.01]] * np.sin(
        run.t)[:, None], qd=np.zeros_like(run.qd) + [[0, 0, 0.01]] * np.cos(run.t)[:, None])
    with pytest.raises(IdentificationError, match='too little excitation') as error:
        identify(NOMINAL, slow)
    assert error.value.kind == 'excitation'
    away = run._replace(q=run.q + [1.0, 0.0, 0.0])
    with pytest.raises(IdentificationError, match='not a pose') as error:
        identify(NOMINAL, away)
    assert error.value.kind == 'data'
