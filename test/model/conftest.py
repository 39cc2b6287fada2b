"""Random robots and reachable random states for the model tests (numpy and pytest only).

Everything is drawn from a fixed seed.  Reachability is decided by the independent reference
geometry (``reference.py``), never by the library under test: a state is returned only if
every arm reaches its platform joint and |sin phi2| exceeds the robot's singularity margin
by ``clearance``.

Fixtures:
  rng             numpy Generator, fixed seed, fresh per test.
  make_robot      make_robot(rng) -> RefRobot, a random robot (see `random_robot`).
  make_states     make_states(rng, ref, n, clearance=0.05) -> q (n, 3) [m].
  to_params       to_params(ref) -> isoglide_ros.model.params.RobotParams of the same robot.
  robot_cases     list of Case(ref, params, q, qd, qdd) for many random robots (session).
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference as ref_model  # noqa: E402

SEED = 20240611
N_ROBOTS = 30
N_STATES = 12   # per robot: 360 random states in all


def random_robot(rng, gravity=None):
    """A random robot: masses, lengths (l2 != l3), CoMs anywhere on [0, l] (ends
    included), inertias (some 0), rail and joint offsets, elbows, margin, gravity vector."""
    def com(length):
        r = rng.random()
        if r < 0.1:
            return 0.0
        if r < 0.2:
            return length
        return float(rng.uniform(0.0, length))

    def inertia():
        return 0.0 if rng.random() < 0.15 else float(rng.uniform(0.0, 0.6))

    arms = []
    for _ in range(3):
        l2 = float(rng.uniform(0.3, 1.0))
        l3 = float(rng.uniform(0.3, 1.0))
        arms.append(ref_model.RefArm(
            m1=float(rng.uniform(0.05, 5.0)),
            l2=l2, m2=float(rng.uniform(0.1, 10.0)), c2=com(l2), i2=inertia(),
            l3=l3, m3=float(rng.uniform(0.1, 10.0)), c3=com(l3), i3=inertia(),
            rail=tuple(float(x) for x in rng.uniform(-0.3, 0.3, 2)),
            joint=tuple(float(x) for x in rng.uniform(-0.3, 0.3, 2)),
            elbow=int(rng.choice([-1, 1]))))
    if gravity is None:
        d = rng.normal(size=3)
        gravity = d / np.linalg.norm(d) * rng.uniform(0.0, 20.0)
    return ref_model.RefRobot(
        gravity=tuple(float(x) for x in gravity),
        m4=float(rng.uniform(0.1, 20.0)),
        l4=tuple(float(x) for x in rng.uniform(-0.3, 0.5, 3)),
        arms=tuple(arms),
        margin=float(rng.uniform(0.02, 0.3)))


def reachable_states(rng, ref, n, clearance=0.05):
    """n joint positions q [m] where every arm has |sin phi2| > margin + clearance."""
    reach = max(a.l2 + a.l3 for a in ref.arms) + 0.7
    out = []
    count = 0
    while count < n:
        E = rng.uniform(-reach, reach, (4000, 3))
        q = E + np.asarray(ref.l4)
        ok_reach, s = ref_model.arm_status(ref, q)
        with np.errstate(invalid='ignore'):
            ok = np.all(ok_reach > 0, axis=1) & np.all(np.abs(s) > ref.margin + clearance, axis=1)
        out.append(q[ok])
        count += int(ok.sum())
    return np.concatenate(out)[:n]


def params_of(ref):
    """The library's RobotParams for a RefRobot, built with the public constructors."""
    from isoglide_ros.model.params import ArmParams, LinkParams, PlatformParams, RobotParams

    def arm(a):
        return ArmParams(slider_mass=a.m1,
                         link2=LinkParams(length=a.l2, mass=a.m2, com=a.c2, inertia=a.i2),
                         link3=LinkParams(length=a.l3, mass=a.m3, com=a.c3, inertia=a.i3),
                         rail_offset=tuple(a.rail), joint_offset=tuple(a.joint),
                         elbow=a.elbow)
    return RobotParams(gravity=tuple(ref.gravity),
                       platform=PlatformParams(mass=ref.m4, offsets=tuple(ref.l4)),
                       arm_a=arm(ref.arms[0]), arm_b=arm(ref.arms[1]), arm_c=arm(ref.arms[2]),
                       singularity_margin=ref.margin)


@dataclass
class Case:
    ref: ref_model.RefRobot
    params: object
    q: np.ndarray     # (n, 3) m
    qd: np.ndarray    # (n, 3) m/s
    qdd: np.ndarray   # (n, 3) m/s^2


@pytest.fixture
def rng():
    return np.random.default_rng(SEED)


@pytest.fixture
def make_robot():
    return random_robot


@pytest.fixture
def make_states():
    return reachable_states


@pytest.fixture
def to_params():
    return params_of


@pytest.fixture(scope='session')
def robot_cases():
    """N_ROBOTS random robots (the first with the default gravity) with N_STATES states each."""
    rng = np.random.default_rng(SEED + 1)
    cases = []
    for k in range(N_ROBOTS):
        ref = random_robot(rng, gravity=(0.0, 0.0, -9.81) if k == 0 else None)
        q = reachable_states(rng, ref, N_STATES)
        qd = rng.uniform(-1.0, 1.0, q.shape)      # m/s
        qdd = rng.uniform(-5.0, 5.0, q.shape)     # m/s^2
        cases.append(Case(ref, params_of(ref), q, qd, qdd))
    return cases
