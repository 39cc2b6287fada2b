"""TOPP-RA (the `toppra` package) on the straight joint-space path: the reference of the
time_optimal generator, for the tests and bench/bench_time_optimal.py (toppra is a test and
bench dependency only).

The drive-force constraint is toppra's second-order linear constraint built from the robot
model along the path, a(s) s_ddot + b(s) s_dot^2 + c(s) within +-force_limit (a, b, c from
one batch of inverse_dynamics, as toppra's JointTorqueConstraint would get them state by
state), friction-free or with Coulomb friction as toppra models it (coulomb sign(q_dot));
the velocity limits are toppra's JointVelocityConstraint. Discretization `Interpolation`
(the constraints at both ends of each grid segment); the output parametrizer is a choice:
toppra's default `ParametrizeSpline` (a cubic spline through the grid's states) or
`ParametrizeConstAccel` (s_ddot constant on each segment, the discretized solution itself).
"""

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint.linear_constraint import LinearConstraint, canlinear_colloc_to_interpolate

from isoglide_ros.model.dynamics import inverse_dynamics

toppra.setup_logging('WARNING')


class DriveForceConstraint(LinearConstraint):
    """|F_j| <= force_limit_j on a toppra path, F from the isoglide_ros model."""

    def __init__(self, params):
        super().__init__()
        self.params = params
        self.dof = 3
        self.identical = True
        self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)

    def compute_constraint_params(self, path, gridpoints):
        q, ps, pss = path(gridpoints), path(gridpoints, 1), path(gridpoints, 2)
        n, zero = len(q), np.zeros_like(q)
        forces = inverse_dynamics(self.params, np.vstack([q, q, q]), np.vstack([zero, zero, ps]),
                                  np.vstack([zero, ps, pss]))
        c = forces[:n].copy()
        a, b = forces[n:2 * n] - c, forces[2 * n:] - c
        coulomb = np.array(self.params.friction_constants[0])
        c += coulomb * np.sign(ps)
        limit = np.array(self.params.force_limits)
        F = np.vstack([np.eye(3), -np.eye(3)])
        g = np.concatenate([limit, limit])
        return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints,
                                               identical=True)


class ToppraMove:
    """A TOPP-RA move P -> Q from rest to rest: .duration [s], .at(t) -> (q, qd, qdd)."""

    def __init__(self, params, start, goal, segments=1000, parametrizer='ParametrizeConstAccel'):
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        path = toppra.SplineInterpolator([0.0, 1.0], np.vstack([start, goal]))
        velocity = np.array(params.velocity_limits)
        constraints = [toppra.constraint.JointVelocityConstraint(
            np.stack([-velocity, velocity], axis=1)), DriveForceConstraint(params)]
        algorithm = toppra.algorithm.TOPPRA(constraints, path,
                                            gridpoints=np.linspace(0.0, 1.0, segments + 1),
                                            solver_wrapper='seidel', parametrizer=parametrizer)
        self._trajectory = algorithm.compute_trajectory(0.0, 0.0)
        if self._trajectory is None:
            raise RuntimeError(f'toppra found no parameterization of {start} -> {goal}')
        self.duration = float(self._trajectory.duration)
        self.goal = goal

    def at(self, t):
        """(q, qd, qdd) at times t [s] (N,), each (N, 3); after the end the goal at rest."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        q, qd, qdd = (np.array(self._trajectory(t, order)) for order in (0, 1, 2))
        end = t >= self.duration
        q[end], qd[end], qdd[end] = self.goal, 0.0, 0.0
        return q, qd, qdd
