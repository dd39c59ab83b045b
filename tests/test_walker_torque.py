"""Every newton-metre on a robot joint counts against its motor: passive terms small, servo torque bounded."""

import mujoco
import numpy as np
import pytest

import robots
from robots import humanoid as H
from robots.testing import flat_floor_spec
from robots.torque import TorqueMonitor
from robots.walker import Walker


def _compiled():
    spec = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(spec, 0.0, 0.0, 0.0)
    return spec.compile(), handle


def test_robot_joints_have_small_passive_terms_and_servos_carry_the_velocity_gain():
    m, handle = _compiled()
    names = [n for s in H.SIDES for n in handle.leg_joints[s]] + list(handle.neck_joints)
    assert len(names) == 14
    for n in names:
        j = m.joint(n).id
        dof = m.jnt_dofadr[j]
        assert m.dof_damping[dof] <= 2.0, n
        assert m.jnt_stiffness[j] == 0.0, n
        assert m.dof_frictionloss[dof] <= 2.0, n
    assert np.all(m.dof_dampingpoly == 0.0) if hasattr(m, "dof_dampingpoly") else True
    # the servo's velocity term sits in the actuator (biasprm = [0, -kp, -kv]) and is treated implicitly
    for n in handle.actuators:
        a = m.actuator(n).id
        assert m.actuator_biasprm[a, 2] < 0.0, n
        assert m.actuator_forcelimited[a] and m.actuator_gear[a, 0] == 1.0, n
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.timestep == pytest.approx(1.0 / 600.0)


def test_monitor_reads_the_servo_law_and_sees_a_saturated_knee():
    """The monitor's torque equals clamp(kp*(ctrl - q) - kv*qdot) - b*qdot worked out by hand, and a knee
    target far from the knee clamps its servo at the 400 N m limit and counts as saturated."""
    m, handle = _compiled()
    d = mujoco.MjData(m)
    w = Walker(m, d, handle)
    w.reset(d)
    mon = TorqueMonitor(m, handle)
    knee = m.actuator(handle.prefix + "left_knee").id
    jk = m.joint(handle.prefix + "left_knee").id
    d.ctrl[knee] = d.qpos[m.jnt_qposadr[jk]] + 0.5  # 20000 Nm/rad * 0.5 rad = 10 kNm demanded
    hip = m.actuator(handle.prefix + "left_hip_yaw").id
    jh = m.joint(handle.prefix + "left_hip_yaw").id
    d.qvel[m.jnt_dofadr[jh]] = 0.4
    q_h, qd_h, ctrl_h = d.qpos[m.jnt_qposadr[jh]], 0.4, d.ctrl[hip]
    mujoco.mj_step(m, d)
    mon.sample(d)
    s = mon.summary()
    kp, kv = m.actuator_gainprm[hip, 0], -m.actuator_biasprm[hip, 2]
    lim = m.actuator_forcerange[hip, 1]
    by_hand = float(np.clip(kp * (ctrl_h - q_h) - kv * qd_h, -lim, lim)) - m.dof_damping[m.jnt_dofadr[jh]] * qd_h
    i_h = mon.joint_names.index(handle.prefix + "left_hip_yaw")
    assert mon.peak_total_nm[i_h] == pytest.approx(abs(by_hand), rel=1e-6)
    i_k = mon.joint_names.index(handle.prefix + "left_knee")
    assert mon.peak_actuator_nm[i_k] == pytest.approx(400.0)
    assert s["torque_saturation_frac"] == 1.0
    assert s["torque_saturation_frac_by_joint"]["left_knee"] == 1.0
    assert s["torque_saturation_frac_by_joint"]["left_hip_pitch"] == 0.0


def test_a_short_walk_stays_within_every_motor_limit():
    """Start, walk 0.5 m/s, turn, walk back: actuator + passive torque on each joint stays under its motor's
    limit at every physics step, and the monitor saw real load (a knee carries > 50 N m)."""
    m, handle = _compiled()
    d = mujoco.MjData(m)
    w = Walker(m, d, handle, gait="steady")
    w.reset(d)
    mon = TorqueMonitor(m, handle)
    script = [(1.0, (0.5, 0.0, 0.0)), (4.0, (0.4, 0.0, 0.6)), (7.0, (-0.2, 0.1, 0.0)), (10.0, (0.0, 0.0, 0.0))]
    for step in range(int(12.0 * 600)):
        while script and d.time >= script[0][0]:
            w.set_command(*script.pop(0)[1])
        w.before_step(d)
        mujoco.mj_step(m, d)
        mon.sample(d)
        if step % 60 == 0:
            assert not w.fallen(d), w.fall_reason(d)
    s = mon.summary()
    assert mon.steps == 7200
    over = {n: (s["joint_torque_max_by_joint_nm"][n], lim) for n, lim in s["joint_torque_limit_by_joint_nm"].items()
            if s["joint_torque_max_by_joint_nm"][n] > lim}
    assert not over, over
    assert s["joint_torque_max_nm"] < 400.0
    assert s["joint_torque_max_by_joint_nm"]["left_knee"] > 50.0
    # passive torque is the small joint damping only: at most 2 Nms/rad times the joint speeds reached
    assert max(s["joint_passive_torque_max_by_joint_nm"].values()) < 20.0


def test_episode_metrics_carry_the_joint_torques(tmp_path):
    """metrics.json of an episode has robot.joint_torque_max_nm (the max of its per-joint peaks, within the
    motors' limits) and robot.torque_saturation_frac, sampled every physics step."""
    import json

    from harness.episode import Episode
    from harness.spec import EpisodeSpec

    spec = EpisodeSpec.model_validate(dict(scene="apartment", seed=3, tour_length_m=3.0, duration_s=6.0,
                                           rig={"camera": {"width": 160, "height": 120}}))
    Episode(spec, tmp_path / "ep").run()
    r = json.loads((tmp_path / "ep" / "metrics.json").read_text())["robot"]
    per_joint = r["joint_torque_max_by_joint_nm"]
    assert len(per_joint) == 14 and r["joint_torque_max_nm"] == pytest.approx(max(per_joint.values()), abs=0.01)
    assert 50.0 < r["joint_torque_max_nm"] < 400.0
    assert all(v <= r["joint_torque_limit_by_joint_nm"][n] for n, v in per_joint.items())
    assert 0.0 <= r["torque_saturation_frac"] <= 1.0
