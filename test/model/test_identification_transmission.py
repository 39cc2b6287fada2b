"""Identification of a robot on ball screws (issue 20, item 5; doc/drives.md).

The "real" robot: the ball-screw file's (config/isoglide_t3_ballscrew.yaml: 10 mm lead,
k = 2 pi / 0.01 rad/m, efficiencies 0.9 driving / 0.8 braking), its masses, centres of mass
and inertias off by up to 30 %, a payload, friction, and a rotor inertia 30 % above the
file's. It follows a move exactly; joint_states carries what SimpleTransmission makes of
the motor torque, k T, written out here apart from the package:

    k T = J k^2 qdd + (e_mid F + e_half |F| tanh(qd / band)),

F the drive force of the independent reference model (reference.py) plus friction, and
white effort noise of 1 N (as test_misfit), sampled at 500 Hz.
"""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import reference as ref_model
from isoglide_ros.cli import identify as identify_cli
from isoglide_ros.identification.excitation import design_excitation
from isoglide_ros.identification.fit import identify, write_params_file
from isoglide_ros.identification.least_squares import fit
from isoglide_ros.identification.regressor import FIRST_ARM, barycentric
from isoglide_ros.identification.samples import prepare
from isoglide_ros.identification.report import report_text
from isoglide_ros.io.csv_runs import write_csv
from isoglide_ros.io.run_data import RunData
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams, with_arms
from isoglide_ros.planning.trajectory import plan_quintic
from isoglide_ros.sim.simulator import SensorNoise, off_nominal_robot, track

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'isoglide_t3_ballscrew.yaml'
FILE = RobotParams.from_yaml(CONFIG)
K = 2 * math.pi / 0.01          # rad/m: 10 mm lead, 1:1
J_FILE = 1.0e-4                 # kg*m^2, the file's rotor inertia
J_TRUE = 1.3e-4                 # the real one, 30 % more
RATE = 500.0                    # Hz
NOISE = 1.0                     # N, effort noise


@pytest.fixture(scope='module')
def excitation():
    """An 8 s Fourier excitation of the ball-screw robot (it accelerates and brakes each
    axis: the screw's losses change between the two)."""
    return design_excitation(FILE, P1, period=8.0, periods=1, iterations=5)[0]


def with_screws(params, efficiency, back_efficiency, rotor_inertia):
    return with_arms(params, transmission={'efficiency': efficiency,
                                           'back_efficiency': back_efficiency,
                                           'rotor_inertia': rotor_inertia})


def run_of(robot, move, rng, source, efficiency=0.9, back_efficiency=0.8, rotor=J_TRUE):
    """`robot` (RobotParams: its masses and friction) following `move`, its joint efforts
    k T with white noise; the screw's law written out, not the package's."""
    t = np.arange(0.0, move.duration, 1.0 / RATE)
    q, qd, qdd = move.at(t)
    coulomb, viscous, band = (np.array(c) for c in robot.friction_constants)
    force = (ref_model.inverse_dynamics(ref_model.from_params(robot), q, qd, qdd)
             + coulomb * np.tanh(qd / band) + viscous * qd)
    middle = 0.5 * (1.0 / efficiency + back_efficiency)
    half = 0.5 * (1.0 / efficiency - back_efficiency)
    effort = rotor * K ** 2 * qdd + middle * force + half * np.abs(force) * np.tanh(qd / band)
    return RunData(t, q, qd, effort + rng.normal(0.0, NOISE, effort.shape),
                   FILE.joint_names, source)


@pytest.mark.parametrize('real_rotor', [J_TRUE, 0.7 * J_FILE])
def test_a_rotor_inertia_30_percent_off_the_file_is_identified(excitation, rng, tmp_path,
                                                               real_rotor):
    """J 30 % off the file on every axis (11.8 kg of slider-side mass): the fit finds it
    within 2 % and within 4 std, and on a held-out move the identified file's force error
    is the noise floor, where the nominal file's is ten times larger or more."""
    true = off_nominal_robot(FILE, rng)
    held = run_of(true, ref_model.Quintic(P1, P2, 2.5), rng, 'held out', rotor=real_rotor)
    result = identify(FILE, run_of(true, excitation, rng, 'fitted', rotor=real_rotor),
                      bias_check=False, held_out=[held])
    rotor = result.rotor
    assert rotor is not None and rotor.separable == (True, True, True)
    np.testing.assert_allclose(rotor.nominal, J_FILE)
    error = np.abs(rotor.inertia - real_rotor)
    assert (error < 0.02 * real_rotor).all(), rotor.inertia
    assert (error < 4.0 * rotor.std).all(), (rotor.inertia, rotor.std)
    assert (rotor.std < 0.015 * real_rotor).all(), rotor.std    # known to 1.5 % or better
    _, masses, _ = rotor.masses
    np.testing.assert_allclose(masses, real_rotor * K ** 2, rtol=0.02)     # 51.3, 27.6 kg
    (v,) = result.validations
    floor = np.array([m.floor for m in v.misfit])
    assert (v.rms_identified < 1.3 * floor).all(), (v.rms_identified, floor)
    assert (v.rms_nominal > 10.0 * floor).all(), (v.rms_nominal, floor)
    assert not result.misfits, result.misfits
    assert (result.rms_identified < 1.3 * np.array([m.floor for m in result.misfit])).all()
    # the identified file carries the rotor inertias
    path = tmp_path / 'identified.yaml'
    write_params_file(path, result.params, nominal_path=CONFIG)
    written = RobotParams.from_yaml(path)
    np.testing.assert_allclose([a.transmission.rotor_inertia for a in written.arms],
                               rotor.inertia, rtol=1e-12)
    report = report_text(result)
    assert 'J k^2 adds to the qdd column' in report and 'not separable' not in report


def test_the_simulators_joint_states_of_a_ball_screw_robot(excitation, rng):
    """The closed-loop simulator (sim.simulator.track: PD + the nominal file's feedforward,
    the drive acting through the screw, joint_states its k T) measured with 1 N of effort
    noise and 1e-4 m/s of velocity noise (a tenth of the friction band): the rotor inertia
    30 % above the file is found within 2 % and 4 std, no misfit on the fitted run, and the
    held-out move's error is the noise floor."""
    true = with_screws(off_nominal_robot(FILE, rng), 0.9, 0.8, J_TRUE)
    noise = SensorNoise(effort=NOISE, velocity=1e-4)

    def simulated(move, source):
        t, q, qd, effort = track(true, FILE, move)
        q, qd, effort = noise.measure(rng, q, qd, effort)
        return RunData(t, q, qd, effort, FILE.joint_names, source)
    held = simulated(plan_quintic(P1, np.zeros(3), np.zeros(3), P2, 2.5), 'held out')
    result = identify(FILE, simulated(excitation, 'fitted'), bias_check=False,
                      held_out=[held])
    rotor = result.rotor
    assert rotor is not None and rotor.separable == (True, True, True)
    error = np.abs(rotor.inertia - J_TRUE)
    assert (error < 0.02 * J_TRUE).all() and (error < 4.0 * rotor.std).all(), (
        rotor.inertia, rotor.std)
    assert not result.misfits, result.misfits
    (v,) = result.validations
    floor = np.array([m.floor for m in v.misfit])
    assert (v.rms_identified < 1.3 * floor).all(), (v.rms_identified, floor)
    assert (v.rms_nominal > 10.0 * floor).all(), (v.rms_nominal, floor)


def test_a_perfect_screw_leaves_the_rotor_in_the_slider_mass(excitation, rng):
    """Efficiency = back efficiency = 1: e = 1, the rotor's column k^2 qdd_j is the slider
    mass' qdd_j column. On axes a and b (horizontal) J is not separable: the file's J is
    kept and the slider-mass base parameter holds the rest, identified + J_file k^2 = true
    + J_true k^2. On axis c gravity acts on the slider mass and not on the rotor: J is
    separated there."""
    nominal = with_screws(FILE, 1.0, 1.0, J_FILE)
    true = off_nominal_robot(nominal, rng)
    result = identify(nominal, run_of(true, excitation, rng, 'perfect screws', 1.0, 1.0),
                      bias_check=False)
    rotor = result.rotor
    assert rotor is not None and rotor.separable == (False, False, True)
    np.testing.assert_array_equal(rotor.inertia[:2], J_FILE)
    assert abs(rotor.inertia[2] - J_TRUE) < 4.0 * rotor.std[2] < 0.04 * J_TRUE
    true_theta = result.base.B @ barycentric(true)
    for j in (0, 1):
        i = result.base.independent.index(FIRST_ARM + 7 * j)    # the slider-mass base one
        identified = result.fit.theta[i] + J_FILE * K ** 2
        expected = true_theta[i] + J_TRUE * K ** 2
        assert abs(identified - expected) < 4.0 * result.fit.std[i] + 1e-3 * expected, (
            j, identified, expected, result.fit.std[i])
    report = report_text(result)
    assert report.count('not separable') == 2


def test_a_constrained_fit_on_a_near_perfect_screw_moves_the_rotor_with_the_slider_mass(
        excitation):
    """Efficiencies 0.999 / 0.998: J and the slider-mass base parameter are one to 0.99999
    (correlation), and this robot's unconstrained fit breaks the schema (a link mass < 0),
    so the base parameters are fitted under the constraints. The file's J must follow the
    slider mass they move (written unchanged, the file was 29 N RMS off on axis a): the
    file's forces, on the fitted run and on a held-out move, are at the noise floor."""
    rng = np.random.default_rng(5)   # a robot whose unconstrained fit breaks the schema
    nominal = with_screws(FILE, 0.999, 0.998, J_FILE)
    true = off_nominal_robot(nominal, rng)
    held = run_of(true, ref_model.Quintic(P1, P2, 2.5), rng, 'held out', 0.999, 0.998)
    result = identify(nominal, run_of(true, excitation, rng, 'fitted', 0.999, 0.998),
                      bias_check=False, held_out=[held])
    assert result.constraints.startswith('the unconstrained fit breaks'), result.constraints
    floor = np.array([m.floor for m in result.misfit])
    assert (result.rms_identified < 1.3 * floor).all(), (result.rms_identified, floor)
    (v,) = result.validations
    floor = np.array([m.floor for m in v.misfit])
    assert (v.rms_identified < 1.3 * floor).all(), (v.rms_identified, floor)
    written = [a.transmission.rotor_inertia for a in result.params.arms]
    np.testing.assert_array_equal(written, result.rotor.inertia)


def test_direct_drives_take_the_unweighted_path(excitation, rng):
    """No transmission: no rotor fit, the samples unweighted, the fit the plain weighted
    least squares of the filtered equations (the path of before)."""
    nominal = RobotParams()
    true = off_nominal_robot(nominal, rng)
    run = run_of(true, excitation, rng, 'direct', 1.0, 1.0, rotor=0.0)
    result = identify(nominal, run, bias_check=False)
    assert result.rotor is None and result.samples.loss is None
    samples = prepare(nominal, run)
    columns = list(result.base.independent)
    expected = fit(samples.Phi[..., columns], samples.effort, samples.noise_gain)
    np.testing.assert_array_equal(result.fit.theta, expected.theta)
    assert 'rotor inertia' not in report_text(result)


def test_identify_command_on_a_ball_screw_file(excitation, rng, tmp_path, capsys):
    """The command on the ball-screw file: the rotor-inertia lines, the file written with
    the identified J."""
    true = off_nominal_robot(FILE, rng)
    fitted = tmp_path / 'fitted.csv'
    write_csv(fitted, run_of(true, excitation, rng, 'fitted'))
    output = tmp_path / 'identified.yaml'
    plot = tmp_path / 'identified.png'
    assert identify_cli.main(['--csv', str(fitted), '--params-file', str(CONFIG), '--output',
                              str(output), '--plot', str(plot), '--no-bias-check']) == 0
    assert plot.stat().st_size > 10_000
    out = capsys.readouterr().out
    assert 'rotor inertia' in out and 'J k^2 [kg, as slider mass]' in out
    for axis in 'abc':
        (line,) = [row for row in out.splitlines() if row.startswith(f'  axis {axis} ')]
        assert float(line.split()[2]) == pytest.approx(1e-4)            # the file's
        assert float(line.split()[3]) == pytest.approx(J_TRUE, rel=0.02)
    written = yaml.safe_load(output.read_text())['/**']['ros__parameters']
    assert written['arm_a']['transmission']['rotor_inertia'] == pytest.approx(J_TRUE,
                                                                             rel=0.02)
    # --fit-gravity on it: refused as the nominal file's (status 1), before any fitting
    assert identify_cli.main(['--csv', str(fitted), '--params-file', str(CONFIG), '--output',
                              str(tmp_path / 'tilted.yaml'), '--plot', '',
                              '--fit-gravity']) == 1
    assert 'has a transmission: --fit-gravity' in capsys.readouterr().err
    assert not (tmp_path / 'tilted.yaml').exists()
