"""The MJCF in MuJoCo (the `mujoco` wheel): an engine that shares no code with the
closed-form model, as the paper's ADAMS model was (imported by name by the tests).

- `Sim`: the model of a RobotParams, its state set from full joint states (the passive
  joints from this package's kinematics: the tests check that MuJoCo's constraints then
  hold);
- `constrained_forces`: MuJoCo's inverse dynamics of the closed chain. MuJoCo's recursive
  Newton-Euler (mj_rne) gives the tree's generalized forces tau for (qpos, qvel, qacc);
  the loop constraints' Jacobian J (site Jacobians of the connect pairs, MuJoCo's
  mj_jacSite) gives the motions the loops allow, qvel = G qd_active with J G = 0 and the
  active rows of G the identity; by virtual power the drive forces are G^T tau. Nothing
  of the closed form enters but the state;
- `track`: a move under the drive's PD plus a feedforward, MuJoCo stepping the robot.
"""

import numpy as np

import mujoco
from isoglide_ros.description import describe, full_joint_names, full_positions, mjcf_text
from isoglide_ros.description import full_velocities
from isoglide_ros.model.kinematics import passive_accelerations


def full_accelerations(params, q, qd, qdd):
    """Accelerations of full_joint_names for one state [m/s^2, rad/s^2]."""
    passive = passive_accelerations(params, q, qd, qdd)          # (3, 2)
    third = -(passive[:, 0] + passive[:, 1])
    return np.concatenate([qdd, np.concatenate([passive, third[:, None]], 1).reshape(9)])


class Sim:
    """MuJoCo's model and data of `params` (mjcf_text keywords in `options`)."""

    def __init__(self, params, **options):
        self.params = params
        self.model = mujoco.MjModel.from_xml_string(mjcf_text(describe(params), **options))
        self.data = mujoco.MjData(self.model)
        joints = [self.model.joint(i) for i in range(self.model.njnt)]
        self.names = [j.name for j in joints]
        self.qpos = np.array([self.model.jnt_qposadr[j.id] for j in joints])
        self.dof = np.array([self.model.jnt_dofadr[j.id] for j in joints])
        self.active = np.array([self.model.jnt_dofadr[self.model.joint(n).id]
                                for n in params.joint_names])
        self._order = [full_joint_names(params).index(n) for n in self.names]

    def set_state(self, q, qd=(0.0, 0.0, 0.0), qdd=None):
        """Every joint from the active state (full joint states), then mj_forward; with
        `qdd`, qacc is set after it (mj_forward computes its own, the free motion's)."""
        self.data.qpos[self.qpos] = full_positions(self.params, q)[self._order]
        self.data.qvel[self.dof] = full_velocities(self.params, q, qd)[self._order]
        mujoco.mj_forward(self.model, self.data)
        if qdd is not None:
            self.data.qacc[self.dof] = full_accelerations(self.params, np.asarray(q),
                                                          np.asarray(qd),
                                                          np.asarray(qdd))[self._order]

    def constraint_jacobian(self):
        """d(site1 - site2)/dqvel of every connect constraint, (3 x neq, nv)."""
        m, d = self.model, self.data
        rows = []
        for i in range(m.neq):
            first, second = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, first, None, m.eq_obj1id[i])
            mujoco.mj_jacSite(m, d, second, None, m.eq_obj2id[i])
            rows.append(first - second)
        return np.concatenate(rows)

    def constraint_gaps(self):
        """|site1 - site2| of every connect constraint [m]."""
        m, d = self.model, self.data
        return np.array([np.linalg.norm(d.site_xpos[m.eq_obj1id[i]] - d.site_xpos[
            m.eq_obj2id[i]]) for i in range(m.neq)])

    def allowed_motions(self):
        """G (nv, 3): the joint velocities of unit active velocities that keep J qvel = 0."""
        jac = self.constraint_jacobian()
        passive = np.setdiff1d(np.arange(self.model.nv), self.active)
        g = np.zeros((self.model.nv, 3))
        g[self.active] = np.eye(3)
        g[passive] = -np.linalg.lstsq(jac[:, passive], jac[:, self.active], rcond=None)[0]
        return g

    def constrained_forces(self, q, qd, qdd):
        """MuJoCo's drive forces [N] for the state (q, qd, qdd) (see the module's doc)."""
        self.set_state(q, qd, qdd)
        tau = np.zeros(self.model.nv)
        mujoco.mj_rne(self.model, self.data, 1, tau)
        return self.allowed_motions().T @ tau


def track(params, move, feedforward, kp=2000.0, kd=200.0, **options):
    """Run `move` in MuJoCo under force = feedforward + kp (q* - q) + kd (qd* - qd) on each
    slider, clamped to the force_limit by the actuators, computed every time step from the
    measured sliders; the feedforward (N, 3) on the step grid or None (the PD alone).

    Returns:
        (t (N,), tracking error q* - q (N, 3) [m], the Sim at the end).
    """
    sim = Sim(params, **options)
    dt = sim.model.opt.timestep
    steps = int(round(move.duration / dt))
    t = np.arange(steps + 1) * dt
    q, qd, _ = move.at(t)
    force = np.zeros_like(q) if feedforward is None else feedforward(t, *move.at(t))
    sim.set_state(q[0], qd[0])
    m, d = sim.model, sim.data
    positions = np.array([m.jnt_qposadr[m.joint(n).id] for n in params.joint_names])
    error = np.zeros_like(q)
    for k in range(steps + 1):
        measured, rate = d.qpos[positions], d.qvel[sim.active]
        error[k] = q[k] - measured
        if k < steps:
            d.ctrl[:] = force[k] + kp * (q[k] - measured) + kd * (qd[k] - rate)
            mujoco.mj_step(m, d)
    return t, error, sim
