"""Cost of inverse_dynamics: one (3,) state [us/call] and a batch of 1e6 states [states/s],
beside two baselines in the same run.

- textbook: the paper followed literally, vectorized over the batch: angles by acos/atan2,
  the matrices M_j, V_j, G_j and J_qj (eq. 12-19) built as (N, 3, 3) arrays, einsum.
- one pass: isoglide_ros's own arithmetic over the whole batch at once, without the
  cache-sized chunks (what chunking buys).
All are checked against each other before anything is timed.

    make bench            # or: PYTHONPATH=. .venv/bin/python bench/bench_dynamics.py
"""

import argparse
import timeit

import numpy as np

from isoglide_ros.model.arm import ARM_AXES
from isoglide_ros.model import dynamics
from isoglide_ros.model.dynamics import inverse_dynamics
from isoglide_ros.model.paper import P1
from isoglide_ros.model.params import RobotParams


def textbook_inverse_dynamics(params, q, qd, qdd):
    """Eq. 6-21 as written (errata fixed), vectorized over (N, 3) states: the baseline."""
    q, qd, qdd = (np.atleast_2d(a) for a in (q, qd, qdd))
    g = np.asarray(params.gravity)
    forces = params.platform.mass * (qdd - g)
    for (e, u, w), arm in zip(ARM_AXES, params.arms):
        l2, l3 = arm.link2.length, arm.link3.length
        m1, m2, m3 = arm.slider_mass, arm.link2.mass, arm.link3.mass
        c2, c3, j2, j3 = arm.link2.com, arm.link3.com, arm.link2.inertia, arm.link3.inertia
        l4 = params.platform.offsets
        ru = q[:, u] - l4[u] + arm.joint_offset[0] - arm.rail_offset[0]
        rw = q[:, w] - l4[w] + arm.joint_offset[1] - arm.rail_offset[1]
        phi2 = arm.elbow * np.arccos((ru**2 + rw**2 - l2**2 - l3**2) / (2 * l2 * l3))
        phi1 = np.arctan2(rw, ru) - np.arctan2(l3 * np.sin(phi2), l2 + l3 * np.cos(phi2))
        s2, p12 = np.sin(phi2), phi1 + phi2
        n = len(q)
        jac = np.zeros((n, 3, 3))                                   # J_qj, eq. 19
        jac[:, 0, e] = 1.0
        jac[:, 1, u] = np.cos(p12) / (l2 * s2)
        jac[:, 1, w] = np.sin(p12) / (l2 * s2)
        jac[:, 2, u] = -(l2 * np.cos(phi1) + l3 * np.cos(p12)) / (l2 * l3 * s2)
        jac[:, 2, w] = -(l2 * np.sin(phi1) + l3 * np.sin(p12)) / (l2 * l3 * s2)
        rates = np.einsum('nij,nj->ni', jac, qd)
        d1, d2 = rates[:, 1], rates[:, 2]
        # d/dt(J_2R) phi_dot, moved to the right-hand side
        bias = np.zeros((n, 3))
        bias[:, u] = l2 * np.cos(phi1) * d1**2 + l3 * np.cos(p12) * (d1 + d2)**2
        bias[:, w] = l2 * np.sin(phi1) * d1**2 + l3 * np.sin(p12) * (d1 + d2)**2
        accs = np.einsum('nij,nj->ni', jac, qdd + bias)
        accs[:, 0] = qdd[:, e]
        hc, hs = m3 * l2 * c3 * np.cos(phi2), m3 * l2 * c3 * s2
        mass = np.zeros((n, 3, 3))                                  # M_j, eq. 12
        mass[:, 0, 0] = m1 + m2 + m3
        mass[:, 1, 1] = j2 + j3 + m2 * c2**2 + m3 * (l2**2 + c3**2) + 2 * hc
        mass[:, 1, 2] = mass[:, 2, 1] = j3 + m3 * c3**2 + hc
        mass[:, 2, 2] = j3 + m3 * c3**2
        cor = np.zeros((n, 3, 3))                                   # V_j, eq. 13
        cor[:, 1, 1] = -2 * hs * d2
        cor[:, 1, 2] = -hs * d2
        cor[:, 2, 1] = hs * d1
        grav = np.zeros((n, 3))                                     # G_j = dP/dx
        dd1 = np.stack([-np.sin(phi1), np.cos(phi1)], -1)
        dd12 = np.stack([-np.sin(p12), np.cos(p12)], -1)
        g_in = np.array([g[u], g[w]])
        grav[:, 0] = -(m1 + m2 + m3) * g[e]
        grav[:, 2] = -m3 * c3 * dd12 @ g_in
        grav[:, 1] = -(m2 * c2 + m3 * l2) * dd1 @ g_in + grav[:, 2]
        arm_forces = (np.einsum('nij,nj->ni', mass, accs)
                      + np.einsum('nij,nj->ni', cor, rates) + grav)
        forces += np.einsum('nji,nj->ni', jac, arm_forces)          # J_qj^T, eq. 17
    return forces


def median_seconds(call, number, repeat):
    return float(np.median(timeit.repeat(call, number=number, repeat=repeat))) / number


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--batch', type=int, default=1_000_000, help='states in the batch')
    args = parser.parse_args()
    params = RobotParams()
    rng = np.random.default_rng(0)
    n = args.batch
    q = np.asarray(P1) + rng.uniform(-0.15, 0.15, (n, 3))   # m, inside the workspace
    qd = rng.uniform(-1.0, 1.0, (n, 3))                      # m/s
    qdd = rng.uniform(-5.0, 5.0, (n, 3))                     # m/s^2
    ours = inverse_dynamics(params, q, qd, qdd)
    base = textbook_inverse_dynamics(params, q, qd, qdd)
    assert np.allclose(ours, base, rtol=0, atol=1e-9 * np.abs(base).max()), 'results differ'
    one = (q[0], qd[0], qdd[0])
    assert np.allclose(inverse_dynamics(params, *one), base[0], atol=1e-9)

    one_pass = dynamics.batch_forces(params, q, qd, qdd, True, chunk=n)
    assert np.allclose(one_pass, ours, rtol=0, atol=1e-12 * np.abs(ours).max())

    rows = []
    t_one = median_seconds(lambda: inverse_dynamics(params, *one), 2000, 15)
    t_one_base = median_seconds(lambda: textbook_inverse_dynamics(params, *one), 300, 15)
    rows.append(('one state, shape (3,)', f'{t_one * 1e6:.2f} us/call',
                 f'{t_one_base * 1e6:.2f} us/call', t_one_base / t_one))
    t_batch = median_seconds(lambda: inverse_dynamics(params, q, qd, qdd), 1, 7)
    t_batch_base = median_seconds(lambda: textbook_inverse_dynamics(params, q, qd, qdd), 1, 3)
    rows.append((f'batch of {n:.0e} states', f'{n / t_batch:.3g} states/s',
                 f'{n / t_batch_base:.3g} states/s', t_batch_base / t_batch))
    t_pass = median_seconds(lambda: dynamics.batch_forces(params, q, qd, qdd, True, chunk=n), 1, 5)
    rows.append(('batch, one pass', f'{n / t_batch:.3g} states/s', f'{n / t_pass:.3g} states/s',
                 t_pass / t_batch))
    print(f'inverse_dynamics, default robot, median of repeats ({np.__name__} {np.__version__})')
    print(f'{"case":<24} {"isoglide_ros":>18} {"baseline":>18} {"speed-up":>9}')
    for case, mine, theirs, ratio in rows:
        print(f'{case:<24} {mine:>18} {theirs:>18} {ratio:8.1f}x')
    print('baselines: textbook numpy (rows 1-2), the same arithmetic unchunked (row 3)')
    print('targets: <= 10 us for one state, >= 3e6 states/s in batch')


if __name__ == '__main__':
    main()
