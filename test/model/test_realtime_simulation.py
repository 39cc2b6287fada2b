"""The simulator against a clock, as a drive buffers its setpoints: commands act at their
stamps, late and superseded ones are counted, a bad step stops it braked."""

import numpy as np

from isoglide_ros.model.dynamics import gravity_forces
from isoglide_ros.model.kinematics import passive_angles
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams
from isoglide_ros.sim.realtime import RealTimeSimulation
from isoglide_ros.sim.simulator import Command, Drive, Simulator

PARAMS = RobotParams()
T0 = 1_700_000_000_000_000_000   # ns
MS = 1_000_000
DELAY, TICK = 20 * MS, 2 * MS    # the node's defaults: 20 ms behind, joint_states at 500 Hz


def simulation(drive=None):
    drive = Drive() if drive is None else drive
    return RealTimeSimulation(Simulator(PARAMS, drive, P1, rate=2000.0), DELAY, TICK)


def holding_command():
    return Command(tuple(P1), (0.0,) * 3, tuple(gravity_forces(PARAMS, np.array(P1))))


def test_braked_at_rest_until_the_first_command_is_due():
    sim = simulation()
    stamp, (q, qd, force) = sim.measured(T0)
    assert stamp == T0 - DELAY and q == tuple(P1) and qd == force == (0.0,) * 3
    sim.command(T0 + 10 * MS, T0, holding_command())
    sim.advance(T0 + 25 * MS)                 # simulated time T0 + 5 ms: not due yet
    assert sim.start is None
    sim.advance(T0 + 31 * MS)                 # T0 + 11 ms: due, brakes released at its stamp
    assert sim.start == T0 + 10 * MS
    assert sim.now() == T0 + 11 * MS          # 2 steps of 0.5 ms


def test_a_command_acts_at_its_stamp_though_it_arrives_late_by_less_than_the_delay():
    sim = simulation()
    sim.command(T0, T0, holding_command())
    sim.advance(T0 + DELAY)
    push = Command(tuple(P1), (0.0,) * 3, tuple(gravity_forces(PARAMS, np.array(P1)) + 10.0))
    sim.command(T0 + 5 * MS, T0 + 15 * MS, push)   # 10 ms in flight, acts at T0 + 5 ms
    sim.advance(T0 + 40 * MS)
    assert sim.counts['late_commands'] == 0
    assert sim.command_in_force == push
    # a command whose stamp the simulation has passed acts late, and is counted
    sim.command(T0 + 10 * MS, T0 + 40 * MS, holding_command())
    assert sim.counts['late_commands'] == 1


def test_commands_due_within_one_step_supersede_each_other():
    sim = simulation()
    sim.command(T0, T0, holding_command())
    sim.advance(T0 + DELAY + MS)
    for k in range(5):                         # five due at the same instant
        sim.command(T0 + 2 * MS, T0 + 2 * MS, holding_command())
    sim.advance(T0 + DELAY + 3 * MS)
    assert sim.counts['superseded_commands'] == 4


def test_a_step_out_of_the_workspace_stops_it_braked_at_its_last_good_pose():
    sim = simulation(Drive(kp=(0.0,) * 3, kd=(0.0,) * 3))
    sim.command(T0, T0, Command(tuple(P1), (0.0,) * 3, (0.0,) * 3))   # no force: it falls
    now = T0 + DELAY
    while not sim.fault and now < T0 + 10**10:
        now += TICK
        sim.advance(now)
    assert 'refused the step' in sim.fault
    stamp, (q, qd, force) = sim.measured(now)
    passive_angles(PARAMS, np.array(q))       # a good pose
    assert qd == force == (0.0,) * 3
    steps = sim.counts['steps']
    sim.advance(now + 100 * MS)
    assert sim.counts['steps'] == steps       # stopped until reset
    sim.reset(Simulator(PARAMS, Drive(), P1, rate=2000.0))
    assert not sim.fault and sim.start is None


def test_far_behind_it_slips_rather_than_races():
    sim = simulation()
    sim.command(T0, T0, holding_command())
    sim.advance(T0 + DELAY)
    warning = sim.advance(T0 + DELAY + 3 * 10**9)   # a 3 s stall
    assert 'skipped' in warning and sim.counts['slipped_steps'] == 2 * 2000
