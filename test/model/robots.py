"""Random robots and reachable random states from the independent reference geometry
(imported by name as `robots`: a bare `from conftest import` would find another folder's
conftest). Reachability is decided by ``reference.py``, never by the library under test."""

import numpy as np

import reference as ref_model
from isoglide_ros.model.params import RobotParams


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
    from isoglide_ros.model.params import ArmParams, LinkParams, PlatformParams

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
