"""time_optimal beside TOPP-RA within the motors' ratings (config/isoglide_t3_ballscrew.yaml).

The paper's path P1 -> P2 and two others, from rest to rest, on the ball-screw robot (400 W
servos, peak 3.8 N*m, 10 mm lead, efficiencies 0.9 and 0.8, rotor 1.0e-4 kg*m^2, 1 m/s),
the slider force_limit raised out of the way so that the motors alone bind:

- time_optimal: the motor torque T = J k qdd + (F / k) e in its constraints (rotor inertia
  on the motor side, e of the direction of the power, blended across rest).
- TOPP-RA (test/model/toppra_reference.py, 1000 segments, ParametrizeConstAccel) on the
  same path with the same motor limits in the only form its joint-force constraint takes:
  the rotor inertia as added slider mass J k^2, the efficiency's worst case (the motor
  driving through 1 / eta) as a force limit k eta T_peak. That stand-in is neither exact
  nor always on the safe side: it passes the rotor's torque through the screw (1 / eta,
  too much) and, where the load's force and the rotor's torque have opposite signs (the
  screw holding gravity while the rotor accelerates downwards), F + J k^2 qdd cancels in
  part what the motor must give for each: the true torque then exceeds the peak (the
  column max|T|/peak says by how much).

Columns: duration [s], the largest |T| / T_peak at 10 kHz samples (the true torque of
model.transmission), the planning time p50 [ms]. Then the durations of P1 -> P2 with and
without the rotor inertia (time_optimal and TOPP-RA), and the default robot's 300 N move of
the demo's act 2 before, for scale. The targets are asserted first: time_optimal within
the peak at every sample, and no longer than TOPP-RA's (within 1 %).

    make bench    # or: PYTHONPATH=. .venv/bin/python bench/bench_drives.py
"""

import dataclasses
import os
import sys

import numpy as np

from timing import percentiles_ms  # bench/ is the script's folder
from isoglide_ros.model.dynamics import drive_forces
from isoglide_ros.model.paper import P1, P2
from isoglide_ros.model.params import DriveParams, RobotParams, TransmissionParams, with_arms
from isoglide_ros.model.transmission import motor_torques
from isoglide_ros.planning.time_optimal import plan_time_optimal

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test',
                                'model'))
from toppra_reference import ToppraMove  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
BALLSCREW = RobotParams.from_yaml(os.path.join(HERE, '..', 'config',
                                               'isoglide_t3_ballscrew.yaml'))
PATHS = {
    'P1 -> P2': (P1, P2),
    'along Z': ((0.8, 0.9, 1.0), (0.82, 0.88, 0.5)),
    'diagonal': ((0.6, 0.7, 0.6), (0.9, 1.0, 0.9)),
}
ZERO = np.zeros(3)


def motors_only(robot):
    """The robot with its slider force_limit out of the way (1e5 N)."""
    return with_arms(robot, drive={'force_limit': 1e5})


def toppra_robot(robot):
    """TOPP-RA's stand-in: the rotors as slider mass J k^2, the peak torque through the
    worst efficiency as the force limit k eta T_peak, no transmission."""
    drives = robot.transmissions
    arms = {}
    for name, arm, d in zip(('arm_a', 'arm_b', 'arm_c'), robot.arms, drives):
        screw = arm.transmission
        arms[name] = dataclasses.replace(
            arm, slider_mass=arm.slider_mass + screw.rotor_inertia * d.k ** 2,
            transmission=TransmissionParams(),
            drive=DriveParams(force_limit=d.k * screw.efficiency * d.peak,
                              velocity_limit=arm.drive.velocity_limit))
    return dataclasses.replace(robot, **arms)


def worst_torque(robot, move, rate=10000.0):
    """max |T_j| / peak_j over `move` sampled at `rate` [Hz], ends included."""
    t = np.append(np.arange(0.0, move.duration, 1.0 / rate), move.duration)
    q, qd, qdd = move.at(t)
    torque = motor_torques(robot, qd, qdd, drive_forces(robot, q, qd, qdd))
    return float(np.max(np.abs(torque) / np.array([d.peak for d in robot.transmissions])))


def rows(robot):
    """{path: (time_optimal, TOPP-RA)} moves and their planning times."""
    stand_in = toppra_robot(robot)
    out = {}
    for name, (start, goal) in PATHS.items():
        start, goal = np.array(start), np.array(goal)
        ours = plan_time_optimal(robot, start, ZERO, ZERO, goal)
        theirs = ToppraMove(stand_in, start, goal)
        ours_ms = percentiles_ms(lambda: plan_time_optimal(robot, start, ZERO, ZERO, goal),
                                 10, (50,))[0]
        theirs_ms = percentiles_ms(lambda: ToppraMove(stand_in, start, goal), 3, (50,))[0]
        out[name] = (ours, theirs, ours_ms, theirs_ms)
    return out


def main():
    robot = motors_only(BALLSCREW)
    table = rows(robot)
    for name, (ours, theirs, _, _) in table.items():   # the targets, before the figures
        assert worst_torque(robot, ours) <= 1.0, name
        assert ours.duration <= theirs.duration * 1.01, name
    print('time_optimal beside TOPP-RA within the motors\' ratings (ball-screw robot, '
          'peak 3.8 N*m, 1 m/s; TOPP-RA: rotor as slider mass, k eta T_peak as force limit)\n')
    print(f'{"path":<10} {"time_optimal [s]":>16} {"max|T|/peak":>11} {"plan p50 [ms]":>13}   '
          f'{"TOPP-RA [s]":>11} {"max|T|/peak":>11} {"plan p50 [ms]":>13}')
    for name, (ours, theirs, ours_ms, theirs_ms) in table.items():
        print(f'{name:<10} {ours.duration:16.4f} {worst_torque(robot, ours):11.4f} '
              f'{ours_ms:13.1f}   {theirs.duration:11.4f} {worst_torque(robot, theirs):11.4f} '
              f'{theirs_ms:13.1f}')
    print('\nP1 -> P2 with and without the rotor inertia:')
    start, goal = np.array(P1), np.array(P2)
    for label, r in (('rotor 1.0e-4 kg*m^2', robot),
                     ('no rotor inertia', with_arms(robot, transmission={'rotor_inertia': 0.0})),
                     ('the file (force_limit 2000 N)', BALLSCREW)):
        ours = plan_time_optimal(r, start, ZERO, ZERO, goal)
        theirs = ToppraMove(toppra_robot(r), start, goal)
        print(f'  {label:<30} time_optimal {ours.duration:.4f} s, TOPP-RA {theirs.duration:.4f} s')
    default = with_arms(RobotParams(), drive={'force_limit': 300.0})
    move = plan_time_optimal(default, start, ZERO, ZERO, goal)
    print(f'  the default robot at 300 N (direct drives, 2 m/s): {move.duration:.4f} s')


if __name__ == '__main__':
    main()
