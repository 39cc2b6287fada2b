"""Time of `identify` on 60 s of joint states at 1 kHz (target: under 10 s), by stage,
beside a baseline in the same run; what the checks of issue 19 cost (the noise floor, the
misfit test, --fit-gravity, a held-out run, reading a recording cut short); and the misfit
test's false alarms on many robots that match the file (its calibration, full size).

The run: a robot off the nominal one (heavier platform, other link masses, friction) plays
the optimized excitation in the offline simulator at 1 kHz, with effort noise 1 N; its
joint_states are written to an MCAP bag through the record node's writer (not timed). Timed:
the whole command as `identify --bag ... --params-file ... --output ...` runs it
(cli.identify.run_identification: read the bag, identify with the bias check, write the
parameter file and the PNG), its stages, and the baseline:

- baseline: the textbook one-pass fit: accelerations by filtering and differentiating the
  velocities, the plain regressor Y(q, qd, qdd), one unweighted least-squares fit (no
  Lagrange form, no weights, no bias check, no report). It is biased (its error on the
  base parameters is printed beside ours) but shows what the rest costs.

The calibration: --robots random robots of the file's geometry (the package's own model,
drive_forces, which the fit explains by construction) follow a 10 s excitation
exactly, efforts with 0.2-2 N of white noise; the fraction of axis-tests below each p.

    make bench            # or: PYTHONPATH=. .venv/bin/python bench/bench_identification.py
"""

import argparse
import os
import tempfile

import numpy as np
import scipy.signal

from timing import call_times  # bench/ is the script's folder
from isoglide_ros.cli.identify import run_identification
from isoglide_ros.constants import NS_PER_S
from isoglide_ros.identification.excitation import design_excitation
from isoglide_ros.identification.fit import (
    CUTOFF, fit, identify, prepare, recorded_noise, segments)
from isoglide_ros.identification.validation import validate
from isoglide_ros.io.bags import BagWriter, JOINT_STATE
from isoglide_ros.io.cdr import JointStateWriter
from isoglide_ros.nodes.convert import joint_state
from isoglide_ros.nodes.record_node import write_messages
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams
from isoglide_ros.identification.regressor import barycentric, base_parameters, regressor
from isoglide_ros.io.run_files import read_run
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.paper import P2
from isoglide_ros.io.run_data import RunData
from isoglide_ros.planning.trajectory import plan_quintic
from isoglide_ros.sim.simulator import SensorNoise, off_nominal_robot, track

CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config', 'isoglide_t3.yaml')
TRUE_ROBOT = """/**:
  ros__parameters:
    platform: {mass: 8.5}
    arm_a:
      link2: {mass: 7.0, com: 0.35, inertia: 0.25}
      friction: {coulomb: 8.0, viscous: 12.0}
    arm_b:
      slider_mass: 1.3
      friction: {coulomb: 5.0, viscous: 6.0}
    arm_c:
      link3: {mass: 5.2, com: 0.28}
      friction: {coulomb: 11.0, viscous: 9.0}
"""


def baseline(nominal, run, cutoff=CUTOFF):
    """One pass: filtered qd, its derivative, Y(q, qd, qdd), unweighted least squares."""
    step = float(np.median(np.diff(run.t)))
    sos = scipy.signal.butter(4, cutoff, fs=1.0 / step, output='sos')
    qd = scipy.signal.sosfiltfilt(sos, run.qd, axis=0)
    qdd = np.gradient(qd, step, axis=0)
    margin = int(3.0 / cutoff / step)
    rows = slice(margin, len(run.t) - margin)
    Y = regressor(nominal, run.q[rows], qd[rows], qdd[rows])
    base = base_parameters(Y)
    Yb = Y[..., list(base.independent)].reshape(-1, base.rank)
    theta = np.linalg.lstsq(Yb, run.effort[rows].reshape(-1), rcond=None)[0]
    return base, theta


def timed(function, repeats):
    """(the median time of `repeats` calls [s], the last call's result)."""
    times, result = call_times(function, repeats)
    return float(np.median(times)), result


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--rate', type=float, default=1000.0, help='sample rate [Hz]')
    parser.add_argument('--robots', type=int, default=100,
                        help='matching robots of the misfit calibration (0: none)')
    args = parser.parse_args()
    nominal = RobotParams.from_yaml(CONFIG)
    with tempfile.TemporaryDirectory() as folder:
        true_file = os.path.join(folder, 'true.yaml')
        with open(true_file, 'w', encoding='utf-8') as stream:
            stream.write(TRUE_ROBOT)
        true = RobotParams.from_yaml(true_file)
        excitation, condition = design_excitation(nominal, P1, iterations=30)
        t, q, qd, force = track(true, nominal, excitation, rate=args.rate)
        q, qd, force = SensorNoise(effort=1.0).measure(np.random.default_rng(0), q, qd, force)
        bag = os.path.join(folder, 'bag')
        start = 1_760_000_000 * NS_PER_S
        write_messages(bag, '/joint_states', [
            (start + int(round(tk * NS_PER_S)), joint_state(nominal.joint_names,
                                                       start + int(round(tk * NS_PER_S)), *row))
            for tk, *row in zip(t, q, qd, force)])
        output = os.path.join(folder, 'identified.yaml')
        print(f'run: {t[-1]:.0f} s at {args.rate:g} Hz = {len(t)} joint states (MCAP bag of '
              f'{os.path.getsize(os.path.join(bag, "bag.mcap")) / 1e6:.1f} MB), excitation '
              f'condition number {condition:.1f}; median of {args.repeats}')

        total, (result, _) = timed(lambda: run_identification(
            bag, CONFIG, output, plot=os.path.join(folder, 'identified.png')), args.repeats)
        run = read_run(bag, nominal.joint_names)
        stages = [
            ('read the bag (60k JointState)', lambda: read_run(bag, nominal.joint_names)),
            ('Lagrange columns (8 regressors)', lambda: segments(nominal, run)),
        ]
        pieces = segments(nominal, run)
        stages.append(('filter both sides (84 columns)',
                       lambda: prepare(nominal, run, CUTOFF, pieces=pieces)))
        samples = prepare(nominal, run, CUTOFF, pieces=pieces)
        base = base_parameters(samples.Phi)
        columns = list(base.independent)
        stages += [
            ('base parameters (QR)', lambda: base_parameters(samples.Phi)),
            ('weighted fit', lambda: fit(samples.Phi[..., columns], samples.effort,
                                         samples.noise_gain)),
            ('identify() without bias check', lambda: identify(nominal, run,
                                                               bias_check=False)),
            ('identify() with bias check', lambda: identify(nominal, run)),
        ]
        print(f'{"stage":<40} {"median [s]":>10}')
        for name, function in stages:
            print(f'{name:<40} {timed(function, args.repeats)[0]:10.3f}')
        print(f'{"identify command (all, with PNG)":<40} {total:10.3f}   target < 10 s')
        base_time, (b_base, b_theta) = timed(lambda: baseline(nominal, run), args.repeats)
        print(f'{"baseline: one-pass textbook fit":<40} {base_time:10.3f}   '
              f'command / baseline = {total / base_time:.1f}x')
        ours = np.abs(result.fit.theta - result.base.B @ barycentric(true)) / \
            np.abs(result.base.B @ barycentric(true))
        theirs = np.abs(b_theta - b_base.B @ barycentric(true)) / \
            np.abs(b_base.B @ barycentric(true))
        print(f'largest relative error of a base parameter: identify {ours.max():.2g}, '
              f'baseline {theirs.max():.2g}')
        checks(nominal, true, run, bag, folder, args)
    if args.robots:
        calibration(nominal, args.robots)


def checks(nominal, true, run, bag, folder, args):
    """What the checks of issue 19 cost on the same run."""
    move = plan_quintic(P1, np.zeros(3), np.zeros(3), P2, 2.0)
    t = np.arange(0.0, 2.0, 1.0 / args.rate)
    q, qd, qdd = move.at(t)
    force = drive_forces(true, q, qd, qdd)
    held = RunData(t, q, qd, force + np.random.default_rng(1).normal(0.0, 1.0, force.shape),
                   nominal.joint_names, 'held out')
    result = identify(nominal, run, bias_check=False)
    cut = os.path.join(folder, 'cut')
    write_unclosed(cut, run)
    print(f'\n{"check (same run)":<40} {"median [s]":>10}')
    for name, function in (
            ('noise floor (efforts, velocities)', lambda: recorded_noise([run], result.params)),
            ('identify() --fit-gravity, no bias check',
             lambda: identify(nominal, run, bias_check=False, fit_gravity=True)),
            ('validate on a held-out run (2 s)', lambda: validate(result, held)),
            ('read the bag (closed)', lambda: read_run(bag, nominal.joint_names)),
            ('read it cut short (no metadata.yaml)', lambda: read_run(cut, nominal.joint_names))):
        print(f'{name:<40} {timed(function, args.repeats)[0]:10.3f}')


def write_unclosed(path, run):
    """The run as a bag that a crash left: chunks flushed every 0.5 s of data, never
    closed (the writer's file is copied before it closes)."""
    import shutil
    writer = JointStateWriter(run.joint_names)
    start = 1_760_000_000 * NS_PER_S
    every = int(round(0.5 / np.median(np.diff(run.t))))
    os.makedirs(path)
    with BagWriter(path + '_writing') as bag:
        bag.add_topic('/joint_states', JOINT_STATE)
        for k, (tk, qk, qdk, ek) in enumerate(zip(run.t, run.q, run.qd, run.effort)):
            stamp = start + int(round(tk * NS_PER_S))
            bag.write('/joint_states', stamp, writer.write(*divmod(stamp, NS_PER_S), qk, qdk, ek))
            if (k + 1) % every == 0:
                bag.flush()
        bag.flush()
        shutil.copy(os.path.join(path + '_writing', os.path.basename(path) + '_writing.mcap'),
                    os.path.join(path, 'cut.mcap'))


def calibration(nominal, robots):
    """The misfit test on robots the model explains: how often p falls below each level."""
    excitation, _ = design_excitation(nominal, P1, period=10.0, iterations=5)
    t = np.arange(0.0, excitation.duration, 1.0 / 500.0)
    q, qd, qdd = excitation.at(t)
    rng = np.random.default_rng(2)
    p_values = []
    for _ in range(robots):
        robot = off_nominal_robot(nominal, rng)
        force = drive_forces(robot, q, qd, qdd)
        effort = force + rng.normal(0.0, rng.uniform(0.2, 2.0), force.shape)
        result = identify(nominal, RunData(t, q, qd, effort, nominal.joint_names, 'x'),
                          bias_check=False)
        p_values += [m.p_value for m in result.misfit]
    p = np.array(p_values)
    print(f'\nmisfit test on {robots} robots that match the file ({len(p)} axis-tests, 10 s '
          'at 500 Hz each): fraction of p below')
    print('  ' + ', '.join(f'{level:g}: {np.mean(p < level):.4f}'
                           for level in (0.1, 0.01, 0.001)) + f'; smallest p {p.min():.2g}')


if __name__ == '__main__':
    main()
