"""Joint torque monitor: what the robot's joints really carry, sampled every physics step.

Per robot hinge joint the torque is the actuator's (after gear) plus the passive one (joint damping and
stiffness, from qfrc_passive) plus friction loss (a constraint force in MuJoCo); a motor must supply all
of it, so its peak is judged against that motor's force limit. Call `sample(data)` right after each
mj_step: the step computed actuator_force and qfrc_passive for the state it integrated from.

Units: newton metres (N m); fractions in [0, 1].
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.humanoid import LEG_JOINTS, RobotHandle

_AT_LIMIT_REL = 1e-6  # an actuator force within this share of its limit counts as saturated
BATCH_STEPS = 60  # steps buffered between reductions: two copies per step instead of a dozen ufuncs


def _contiguous(idx: np.ndarray):
    """A slice when the indices run contiguously (cheaper to read every step), else the index array."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


class TorqueMonitor:
    """Peak |actuator + passive + friction-loss| torque per robot joint and leg-actuator saturation."""

    def __init__(self, model: mujoco.MjModel, handle: RobotHandle):
        self.joint_names = tuple(n for s in ("left", "right") for n in handle.leg_joints[s]) + tuple(handle.neck_joints)
        jids = np.array([model.joint(n).id for n in self.joint_names])
        dofs = model.jnt_dofadr[jids]
        self._dofs = _contiguous(dofs)
        self._dof_idx = dofs
        acts = np.array([model.actuator(n).id for n in handle.actuators])
        # the robot's actuators are named after their joints (humanoid.py); map each joint to its servo
        by_joint = {int(model.actuator_trnid[a, 0]): a for a in acts}
        act_of_joint = np.array([by_joint[int(j)] for j in jids])
        gear = model.actuator_gear[act_of_joint, 0]
        self.limit_nm = np.abs(model.actuator_forcerange[act_of_joint, 1] * gear)  # N m at the joint
        leg_suffixes = tuple("_" + j for j in LEG_JOINTS)
        self._leg = np.array([n.endswith(leg_suffixes) for n in self.joint_names])
        self._leg_force_at_limit = self.limit_nm[self._leg] * (1.0 - _AT_LIMIT_REL)
        self._frictionloss = bool(np.any(model.dof_frictionloss[dofs] > 0))
        self._dof_row = {int(d): i for i, d in enumerate(dofs)}
        n = len(jids)
        self.peak_actuator_nm = np.zeros(n)  # per joint, N m
        self.peak_passive_nm = np.zeros(n)
        self.peak_total_nm = np.zeros(n)
        self.saturated_steps = np.zeros(n, dtype=np.int64)  # per joint (leg joints only non-zero)
        self.steps = 0
        self.steps_any_saturated = 0
        self._ring = np.zeros((BATCH_STEPS, 2, n))  # per step: actuator, passive torque per joint, N m
        self._k = 0
        self._data = None

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into `data`'s buffers, made once (a slice of a MjData array follows the data)."""
        self._data = data
        self._act_v = data.qfrc_actuator[self._dofs] if isinstance(self._dofs, slice) else None
        self._pas_v = data.qfrc_passive[self._dofs] if isinstance(self._dofs, slice) else None

    def sample(self, data: mujoco.MjData) -> None:
        """Record one physics step (call after mj_step). Copies the step's torques into a small buffer;
        every BATCH_STEPS steps (and in summary) the buffer is reduced to peaks and saturation counts."""
        if data is not self._data:
            self._flush()
            self._bind(data)
        row = self._ring[self._k]
        if self._act_v is not None:
            np.copyto(row[0], self._act_v)
            np.copyto(row[1], self._pas_v)
        else:
            row[0] = data.qfrc_actuator[self._dofs]
            row[1] = data.qfrc_passive[self._dofs]
        if self._frictionloss:
            row[1] += self._friction_torque(data)
        self._k += 1
        if self._k == BATCH_STEPS:
            self._flush()

    def _flush(self) -> None:
        k = self._k
        if k == 0:
            return
        r = self._ring[:k]
        act, pas = r[:, 0], r[:, 1]
        np.maximum(self.peak_actuator_nm, np.abs(act).max(axis=0), out=self.peak_actuator_nm)
        np.maximum(self.peak_passive_nm, np.abs(pas).max(axis=0), out=self.peak_passive_nm)
        np.maximum(self.peak_total_nm, np.abs(act + pas).max(axis=0), out=self.peak_total_nm)
        # one servo per joint, gear 1: the joint's actuator torque is its servo's (clamped) force
        sat = np.abs(act[:, self._leg]) >= self._leg_force_at_limit
        self.steps += k
        self.steps_any_saturated += int(sat.any(axis=1).sum())
        self.saturated_steps[self._leg] += sat.sum(axis=0)
        self._k = 0

    def _friction_torque(self, data: mujoco.MjData) -> np.ndarray:
        """Friction-loss torque per monitored joint (constraint rows of type frictionloss on our dofs)."""
        out = np.zeros(len(self._dof_idx))
        n = data.nefc
        for r in np.flatnonzero(data.efc_type[:n] == int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)):
            i = self._dof_row.get(int(data.efc_id[r]))
            if i is not None:
                out[i] += data.efc_force[r]
        return out

    def summary(self) -> dict:
        """joint_torque_max_nm (largest |actuator + passive| on any joint, N m), torque_saturation_frac
        (share of sampled steps with some leg actuator at its force limit), and per joint (names without
        the model prefix): peaks (total, actuator, passive), its limit, and its own saturation fraction."""
        self._flush()
        steps = max(self.steps, 1)
        short = [n.split("/")[-1] for n in self.joint_names]
        r = lambda v: round(float(v), 2)  # noqa: E731
        return {
            "joint_torque_max_nm": float(self.peak_total_nm.max()),
            "torque_saturation_frac": self.steps_any_saturated / steps,
            "joint_torque_max_by_joint_nm": {n: r(v) for n, v in zip(short, self.peak_total_nm)},
            "joint_torque_limit_by_joint_nm": {n: r(v) for n, v in zip(short, self.limit_nm)},
            "joint_actuator_torque_max_by_joint_nm": {n: r(v) for n, v in zip(short, self.peak_actuator_nm)},
            "joint_passive_torque_max_by_joint_nm": {n: r(v) for n, v in zip(short, self.peak_passive_nm)},
            "torque_saturation_frac_by_joint": {n: float(c) / steps for n, c, leg
                                                in zip(short, self.saturated_steps, self._leg) if leg},
            "torque_over_limit_nm": float(np.max(self.peak_total_nm - self.limit_nm)),
        }
