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


from robots import params_of, random_robot, reachable_states  # noqa: E402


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
