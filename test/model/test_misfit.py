"""What a user judges an identification by, on data from the independent reference model
(reference.py: body placements and virtual power, no code of the package): the misfit
warning on a robot whose geometry is off the parameter file, its absence on robots that
match it, the noise floor, the mounting's tilt (--fit-gravity), several runs fitted together,
and the held-out validation's numbers against an independent computation.

Each "real" robot (masses, centres of mass and inertias off the file by up to 30 %, a
payload, Coulomb and viscous friction) follows a move exactly: its drive forces are the
reference's along the move, plus friction, plus white effort noise of 1 N, sampled at
500 Hz. The parameter file is the default robot, level, of the nominal geometry.
"""

import math

import numpy as np
import pytest
import scipy.signal

import reference as ref_model
from isoglide_ros.cli import identify as identify_cli
from isoglide_ros.errors import IdentificationError
from isoglide_ros.identification.excitation import design_excitation
from isoglide_ros.identification.fit import (
    CUTOFF, FILTER_ORDER, identify, prepare, write_params_file)
from isoglide_ros.io.csv_runs import write_csv
from isoglide_ros.io.run_data import RunData
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams

NOMINAL = RobotParams()
BAND = NOMINAL.arm_a.friction.velocity_band   # the file's band, the real robot's too
RATE = 500.0     # Hz
NOISE = 1.0      # N, effort noise of every drive


@pytest.fixture(scope='module')
def excitation():
    """A 10 s Fourier excitation from P1 (five optimizer steps: condition number ~50)."""
    return design_excitation(NOMINAL, P1, period=10.0, periods=1, iterations=5)[0]


@pytest.fixture(scope='module')
def short_excitation():
    """A 6 s one, for the many small runs."""
    return design_excitation(NOMINAL, P1, period=6.0, periods=1, iterations=5)[0]


HELD_OUT = ref_model.Quintic(P1, P2, 2.5)


def real_robot(rng, gravity=None):
    """(RefRobot, (coulomb, viscous, band)): the file's robot off by up to 30 % in every
    mass, centre of mass and inertia, a payload of 1-5 kg, friction on every axis."""
    import dataclasses
    base = ref_model.from_params(NOMINAL)

    def off(value):
        return float(value * rng.uniform(0.7, 1.3))

    arms = tuple(dataclasses.replace(a, m1=off(a.m1), m2=off(a.m2), c2=off(a.c2), i2=off(a.i2),
                                     m3=off(a.m3), c3=off(a.c3), i3=off(a.i3))
                 for a in base.arms)
    robot = dataclasses.replace(base, arms=arms, m4=base.m4 + float(rng.uniform(1.0, 5.0)),
                                gravity=gravity or base.gravity)
    return robot, (rng.uniform(2.0, 15.0, 3), rng.uniform(2.0, 20.0, 3), np.full(3, BAND))


def true_forces(robot, friction, q, qd, qdd):
    return ref_model.inverse_dynamics(robot, q, qd, qdd) + ref_model.friction(qd, *friction)


def run_of(robot, friction, move, rng, source, noise=NOISE, rate=RATE):
    """The robot following `move` exactly, its efforts measured with white noise."""
    t = np.arange(0.0, move.duration, 1.0 / rate)
    q, qd, qdd = move.at(t)
    forces = true_forces(robot, friction, q, qd, qdd)
    return RunData(t, q, qd, forces + rng.normal(0.0, noise, forces.shape),
                   NOMINAL.joint_names, source)


def misfit_axes(result):
    return {m.axis for m in result.misfit if m.failed}


# arm j's links move in the plane of the two other axes: its geometry shows on those two
# drives only (its slider, and the whole arm with it, translates along its own axis, which
# no link length or rail offset changes). Arm c's plane is horizontal, gravity does not act
# in it: the masses absorb most of its geometry (doc/identification.md), so it is not here.
@pytest.mark.parametrize('arm, named', [(1, {'a', 'c'}), (0, {'b', 'c'})])
def test_a_geometry_off_the_file_is_named_by_its_axes(excitation, rng, arm, named):
    """Link 3 of the arm 2 % longer than the file says, its rail 3 mm off: the misfit
    warning names the two axes of the arm's plane and not the arm's own, and the noise
    floor stays the drives' noise (within 20 %), where the fit's residual does not."""
    robot, friction = real_robot(rng)
    robot = ref_model.with_arm(robot, arm, l3=robot.arms[arm].l3 * 1.02, rail=(0.003, 0.0))
    result = identify(NOMINAL, run_of(robot, friction, excitation, rng, 'off geometry'),
                      bias_check=False)
    assert misfit_axes(result) == named, [m.statistic for m in result.misfit]
    for axis in named:
        (warning,) = [w for w in result.warnings
                      if w.startswith(f'the model does not explain axis {axis}:')]
        assert 'against a noise floor of' in warning and 'geometry' in warning
    np.testing.assert_allclose(result.noise.sigma, NOISE, rtol=0.2)
    worst = 'abc'.index(max(named, key=lambda a: result.misfit['abc'.index(a)].statistic))
    assert result.fit.sigma[worst] > 1.5 * NOISE     # what the noise estimate used to be


def test_robots_that_match_the_file_give_no_misfit(short_excitation, rng):
    """20 random robots of the file's geometry, efforts with 0.3-2 N of noise: no misfit
    warning on any axis, and the noise floor within 20 % of the noise every time."""
    for k in range(20):
        robot, friction = real_robot(rng)
        noise = float(rng.uniform(0.3, 2.0))
        result = identify(NOMINAL, run_of(robot, friction, short_excitation, rng, f'robot {k}',
                                          noise=noise), bias_check=False)
        assert not result.misfits, (k, result.misfits)
        np.testing.assert_allclose(result.noise.sigma, noise, rtol=0.2, err_msg=str(k))


def angle_deg(u, v):
    """The angle between two vectors [deg]."""
    cos = np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))
    return math.degrees(math.acos(min(1.0, cos)))


def test_a_tilted_mounting_is_fitted(excitation, rng, tmp_path):
    """The base tilted by 0.3 deg about a random horizontal axis. --fit-gravity finds the
    gravity vector to within 0.02 deg (its std here ~0.003 deg: the bound is ~7 std); the
    file gets it, and its forces on held-out moves are within 0.5 N RMS of the truth.
    Without it, the misfit warning fires on the horizontal axes and names the mounting."""
    azimuth = rng.uniform(0.0, 2.0 * math.pi)
    gravity = ref_model.tilted(NOMINAL.gravity, (math.cos(azimuth), math.sin(azimuth), 0.0),
                               0.3)
    robot, friction = real_robot(rng, gravity)
    run = run_of(robot, friction, excitation, rng, 'tilted base')
    level = identify(NOMINAL, run, bias_check=False)
    assert misfit_axes(level) >= {'a', 'b'} and 'the mounting' in level.misfits[0]
    result = identify(NOMINAL, run, bias_check=False, fit_gravity=True)
    assert result.gravity is not None and not result.misfits
    assert angle_deg(result.gravity.gravity, gravity) < 0.02
    assert abs(math.degrees(result.gravity.tilt) - 0.3) < 0.02
    assert math.degrees(result.gravity.tilt_std) < 0.01
    path = tmp_path / 'identified.yaml'
    write_params_file(path, result.params)
    written = RobotParams.from_yaml(path)
    assert np.linalg.norm(written.gravity) == pytest.approx(9.81, rel=1e-12)
    np.testing.assert_allclose(written.gravity, result.gravity.gravity, rtol=0, atol=1e-12)
    other = design_excitation(NOMINAL, P2, period=8.0, periods=1, iterations=0)[0]
    for move in (HELD_OUT, other):
        t = np.arange(0.0, move.duration, 1.0 / RATE)
        q, qd, qdd = move.at(t)
        truth = true_forces(robot, friction, q, qd, qdd)
        error = np.sqrt(np.mean((drive_forces(written, q, qd, qdd) - truth) ** 2, axis=0))
        level_error = np.sqrt(np.mean((drive_forces(level.params, q, qd, qdd) - truth) ** 2,
                                      axis=0))
        print(f'\nheld-out RMS force error [N]: --fit-gravity {np.round(error, 3)}, level '
              f'{np.round(level_error, 3)}')
        assert error.max() < 0.5


def filtered(x):
    """The fitted band's filter, written out: Butterworth, zero phase (scipy)."""
    sos = scipy.signal.butter(FILTER_ORDER, CUTOFF, fs=RATE, output='sos')
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def test_validate_numbers_are_the_force_errors(excitation, rng, tmp_path):
    """identify --validate on a held-out run: per axis the RMS and the largest error of
    each file equal those of L[effort] - L[F_file], computed here with the reference model
    for the files' robots and scipy's filter, on the samples the report compares.

    The package filters the Lagrange form, d/dt L[M qd] + L[rest]; here L[F] is filtered.
    Equal in continuous time, they differ by (1) the numerical derivative of the filtered
    momentum (4th-order differences at 2 ms: h^4/30 times its 5th derivative, ~1e-9 N) and
    dT/dq by central differences (1e-10 relative): 1e-6 N bounds both, away from the ends;
    (2) the filters' start-up at the run's ends, where sosfiltfilt pads two different
    signals (odd extensions): the 3 / cutoff trimmed at each end damps it by exp(-0.38 x
    2 pi x 10 Hz x 0.3 s) = 7.5e-4 (the slowest pole of the 4th-order Butterworth) of the
    ~1 N by which the padded ends differ: 2e-3 N bounds the errors over all samples.
    Measured: 2e-10 N in the middle, 1.3e-4 N at the ends."""
    robot, friction = real_robot(rng)
    fitted, held = tmp_path / 'fitted.csv', tmp_path / 'held.csv'
    write_csv(fitted, run_of(robot, friction, excitation, rng, 'fitted'))
    held_run = run_of(robot, friction, HELD_OUT, rng, 'held')
    write_csv(held, held_run)
    nominal_file, output = tmp_path / 'nominal.yaml', tmp_path / 'identified.yaml'
    write_params_file(nominal_file, NOMINAL)
    result, report = identify_cli.run_identification(
        str(fitted), str(nominal_file), str(output), plot=str(tmp_path / 'forces.png'),
        validate=[str(held)])
    (v,) = result.validations
    assert v.source == str(held) and f'held-out run [H1] {held}' in report
    rows = np.searchsorted(held_run.t, v.t)
    np.testing.assert_array_equal(held_run.t[rows], v.t)
    q, qd, qdd = HELD_OUT.at(held_run.t)
    measured = filtered(held_run.effort)[rows]
    trim = int(3 * RATE / CUTOFF)
    middle = slice(2 * trim, len(rows) - 2 * trim)      # 3 / cutoff from the kept ends
    for params, predicted, rms, worst in (
            (RobotParams.from_yaml(output), v.predicted_identified, v.rms_identified,
             v.worst_identified),
            (NOMINAL, v.predicted_nominal, v.rms_nominal, v.worst_nominal)):
        c, visc, band = (np.array(x) for x in params.friction_constants)
        model = filtered(ref_model.inverse_dynamics(ref_model.from_params(params), q, qd, qdd)
                         + ref_model.friction(qd, c, visc, band))[rows]
        np.testing.assert_allclose(predicted[middle], model[middle], rtol=0, atol=1e-6)
        error = measured - model
        np.testing.assert_allclose(rms, np.sqrt(np.mean(error ** 2, axis=0)), rtol=0,
                                   atol=2e-3)
        np.testing.assert_allclose(worst, np.abs(error).max(axis=0), rtol=0, atol=2e-3)
    np.testing.assert_allclose(v.effort, measured, rtol=0, atol=1e-9)   # one filter, twice
    line = next(x for x in report.splitlines() if x.startswith('  identified file     RMS'))
    assert line.split()[-3:] == [f'{x:.4g}' for x in v.rms_identified]
    assert not result.misfits and (tmp_path / 'forces.png').stat().st_size > 0


def test_runs_fitted_together_and_the_misfit_exit_status(excitation, short_excitation, rng,
                                                         tmp_path, capsys):
    """--csv A --csv B fits both (the report lists them); runs at other sampling rates are
    refused; --fail-on-misfit turns the misfit warning into exit status 7 (the files are
    written all the same)."""
    robot, friction = real_robot(rng)
    first = run_of(robot, friction, excitation, rng, 'first')
    second = run_of(robot, friction, short_excitation, rng, 'second')
    both = identify(NOMINAL, [first, second], bias_check=False)
    assert both.sources == ('first', 'second')
    assert len(both.samples.t) == sum(len(prepare(NOMINAL, r).t) for r in (first, second))
    np.testing.assert_array_equal(np.unique(both.samples.run), [0, 1])
    fast = run_of(robot, friction, short_excitation, rng, 'fast', rate=2 * RATE)
    with pytest.raises(IdentificationError, match='sampled at 1000 Hz') as error:
        identify(NOMINAL, [first, fast], bias_check=False)
    assert error.value.kind == 'samples'

    bent = ref_model.with_arm(robot, 1, l3=robot.arms[1].l3 * 1.02, rail=(0.003, 0.0))
    paths = [tmp_path / 'a.csv', tmp_path / 'b.csv']
    for path in paths:
        write_csv(path, run_of(bent, friction, short_excitation, rng, path.stem))
    nominal_file = tmp_path / 'nominal.yaml'
    write_params_file(nominal_file, NOMINAL)
    output = tmp_path / 'identified.yaml'
    args = ['--csv', str(paths[0]), '--csv', str(paths[1]), '--params-file',
            str(nominal_file), '--output', str(output), '--plot', '', '--no-bias-check']
    assert identify_cli.main(args) == 0
    out = capsys.readouterr().out
    assert f'[1] {paths[0]}' in out and f'[2] {paths[1]}' in out
    assert 'the model does not explain axis a: residual' in out
    output.unlink()
    assert identify_cli.main(args + ['--fail-on-misfit']) == identify_cli.EXIT_MISFIT == 7
    assert 'misfit warning(s) (--fail-on-misfit)' in capsys.readouterr().err
    assert output.exists()


def test_samples_of_unpowered_drives_are_left_out(short_excitation, rng):
    """A recording that starts while the drives are braked (the simulator before its first
    command reports efforts of exactly 0 while gravity's 250 N hold): those samples are left
    out with a warning that counts them, and the fit is the one without them, bit for bit."""
    robot, friction = real_robot(rng)
    run = run_of(robot, friction, short_excitation, rng, 'braked start')
    before = np.arange(-250, 0) / RATE
    braked = run._replace(
        t=np.concatenate([before, run.t]), q=np.concatenate([np.tile(run.q[0], (250, 1)),
                                                             run.q]),
        qd=np.concatenate([np.zeros((250, 3)), run.qd]),
        effort=np.concatenate([np.zeros((250, 3)), run.effort]))
    result = identify(NOMINAL, braked, bias_check=False)
    assert any('250 samples with every effort exactly 0 left out' in w
               for w in result.warnings), result.warnings
    np.testing.assert_array_equal(result.fit.theta,
                                  identify(NOMINAL, run, bias_check=False).fit.theta)
    assert not result.misfits
