"""Identification of simulated robots that differ from the nominal one, from bags written by
the record path, checked on another move against the true robot's forces.

Each "real" robot: masses, centres of mass and inertias off by up to +-30 %, a payload on
the platform, random friction. It runs the optimized excitation (60 s, sampled at 500 Hz)
in the offline simulator under PD + the nominal model's feedforward; joint_states (position,
velocity, measured drive force) go through the record node's writer into a bag, with effort
noise sigma = 1 N. The identified file must give the true robot's forces on the paper's move
in 2 s within 0.5 N RMS per axis, and within a tenth of the nominal file's error; with exact
data the base parameters come back to 1e-6.
"""

import dataclasses
import os

import numpy as np
import pytest

from isoglide_ros.cli.identify import run_identification
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.identification.excitation import design_excitation
from isoglide_ros.identification.fit import identify, write_params_file
from isoglide_ros.nodes.convert import joint_state
from isoglide_ros.nodes.dynamics_node import DynamicsNode
from isoglide_ros.nodes.record_node import write_messages
from isoglide_ros.nodes.parameters import robot_params_of
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import RobotParams
from isoglide_ros.identification.regressor import barycentric
from isoglide_ros.io.run_data import RunData
from isoglide_ros.sim.simulator import off_nominal_robot, SensorNoise, track
from isoglide_ros.planning.trajectory import plan_quintic

CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'isoglide_t3.yaml')
NOMINAL = RobotParams.from_yaml(CONFIG)
RATE = 500.0                       # Hz
START = 1_760_000_000 * 10 ** 9    # ns, the bag's first stamp


def with_band(params, band):
    arms = [dataclasses.replace(a, friction=dataclasses.replace(a.friction, velocity_band=band))
            for a in params.arms]
    return dataclasses.replace(params, arm_a=arms[0], arm_b=arms[1], arm_c=arms[2])


def record(path, names, t, q, qd, effort):
    """joint_states of a run into a bag, through the record node's writer."""
    messages = []
    for k in range(len(t)):
        stamp = START + int(round(t[k] * 1e9))
        messages.append((stamp + 200_000, joint_state(names, stamp, q[k], qd[k], effort[k])))
    return write_messages(path, '/joint_states', messages)


@pytest.fixture(scope='module')
def excitation():
    return design_excitation(NOMINAL, P1, iterations=20)[0]


@pytest.fixture(scope='module')
def validation():
    """The paper's move in 2 s: (q, qd, qdd) at 1 ms."""
    move = plan_quintic(P1, np.zeros(3), np.zeros(3), P2, 2.0)
    return move.at(np.linspace(0.0, 2.0, 2001))


CASES = {
    # the default nominal file (velocity band 1 mm/s), a drive that measures like a real one
    'default band, noisy drive': dict(band=None, seed=11, noise=SensorNoise(
        effort=1.0, velocity=1e-4, position_resolution=1e-6)),
    # a smoother Coulomb characteristic (20 mm/s) in the nominal file: exact data exact too
    'band 20 mm/s': dict(band=0.02, seed=12, noise=SensorNoise(effort=1.0)),
}


@pytest.fixture(scope='module')
def runs(excitation, tmp_path_factory):
    """Per case: (nominal, nominal file, true robot, noise-free run, bag)."""
    out = {}
    for name, case in CASES.items():
        rng = np.random.default_rng(case['seed'])
        folder = tmp_path_factory.mktemp('run')
        nominal = NOMINAL if case['band'] is None else with_band(NOMINAL, case['band'])
        nominal_file = folder / 'nominal.yaml'
        write_params_file(nominal_file, nominal)
        true = off_nominal_robot(nominal, rng)
        t, q, qd, force = track(true, nominal, excitation, rate=RATE)
        measured = case['noise'].measure(rng, q, qd, force)
        assert record(folder / 'bag', nominal.joint_names, t, *measured) == len(t)
        exact = RunData(t, q, qd, force, nominal.joint_names, 'exact simulation')
        out[name] = (nominal, nominal_file, true, exact, folder)
    return out


@pytest.fixture(scope='module')
def identified(runs):
    """Per case: identify's (Identification, report, file written), from the bag."""
    out = {}
    for name, (_, nominal_file, _, _, folder) in runs.items():
        output = folder / 'identified.yaml'
        result, report = run_identification(folder / 'bag', nominal_file, str(output),
                                            plot=str(folder / 'identified.png'))
        out[name] = result, report, output
    return out


def rms(a, b):
    return np.sqrt(np.mean((a - b) ** 2, axis=0))


@pytest.mark.parametrize('name', list(CASES))
def test_identified_file_gives_the_true_forces(runs, identified, validation, name):
    nominal, _, true, _, folder = runs[name]
    result, report, output = identified[name]
    identified = RobotParams.from_yaml(output)
    assert identified == result.params
    truth = drive_forces(true, *validation)
    error = rms(drive_forces(identified, *validation), truth)
    nominal_error = rms(drive_forces(nominal, *validation), truth)
    print(f'\n{name}: validation RMS error [N] identified {np.round(error, 4)}, nominal '
          f'{np.round(nominal_error, 3)}; noise estimate {np.round(result.fit.sigma, 3)} N')
    assert error.max() < 0.5
    assert (error < 0.1 * nominal_error).all()
    # the fit saw the drive's noise, and nothing else
    np.testing.assert_allclose(result.fit.sigma, 1.0, rtol=0.15)
    assert result.bias_shift < 1.0 and result.warnings == ()
    assert 'condition number' in report and os.path.getsize(folder / 'identified.png') > 0
    # the standard deviations are honest: the true base parameters within 4 std
    expected = result.base.B @ barycentric(true)
    assert (np.abs(result.fit.theta - expected) / result.fit.std).max() < 4.0


def test_exact_data_give_the_base_parameters(runs):
    nominal, _, true, exact, _ = runs['band 20 mm/s']
    result = identify(nominal, exact)
    expected = result.base.B @ barycentric(true)
    relative = np.abs(result.fit.theta - expected) / np.abs(expected)
    print(f'\nexact closed-loop data, band 20 mm/s: largest relative error {relative.max():.2g}')
    assert relative.max() < 1e-6, dict(zip(result.base.names, relative))


def test_a_node_starts_on_the_identified_file(identified, ros_context):
    output = identified['default band, noisy drive'][2]
    node = DynamicsNode(context=ros_context,
                        cli_args=['--ros-args', '--params-file', str(output)])
    try:
        assert robot_params_of(node) == RobotParams.from_yaml(output)
    finally:
        node.destroy_node()
