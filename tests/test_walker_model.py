"""The hsb humanoid model: size, limits, closed-form leg IK against MuJoCo (the support scan: test_scan_loopholes.py)."""

import mujoco
import numpy as np
import pytest

import robots
from robots import humanoid as H
from robots.testing import flat_floor_spec
from robots.walker import Walker
from robots.walker.ik import leg_ik


def _scene():
    spec = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(spec, 1.0, -2.0, 0.5)
    return spec, handle


def test_registry_names_and_unknown_robot():
    assert robots.names() == ["hsb_humanoid"]
    with pytest.raises(ValueError, match="hsb_humanoid"):
        robots.get("atlas")


def test_model_is_human_sized_with_real_limits():
    spec, handle = _scene()
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    trunk = m.body(handle.trunk_body).id
    mass = m.body_subtreemass[trunk]
    assert 50.0 <= mass <= 80.0
    top = max(d.geom_xpos[g, 2] + m.geom_rbound[g] for g in range(m.ngeom) if m.geom_bodyid[g] != 0)
    assert 1.5 <= top <= 1.8, f"height {top:.2f} m"
    for g in handle.foot_geoms:
        size = m.geom_size[m.geom(g).id]
        assert 2 * size[0] <= 0.28 and 2 * size[1] <= 0.12
    legs = [m.actuator(n).id for n in handle.actuators if "neck" not in n]
    assert np.all(m.actuator_forcerange[legs, 1] <= 400.0)
    assert np.all(m.actuator_gainprm[legs, 0] >= 8000.0)
    assert m.opt.timestep == pytest.approx(1.0 / 600.0)
    # the head body looks forward (+x of the trunk's yaw, which attach_to set to 0.5 rad)
    R_head = d.xmat[m.body(handle.head_body).id].reshape(3, 3)
    assert R_head[:, 0] @ np.array([np.cos(0.5), np.sin(0.5), 0.0]) > 0.99
    assert R_head[2, 2] > 0.99


def test_leg_ik_matches_mujoco_forward_kinematics():
    m = H.RobotModel().build_spec().compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    names = [f"left_{j}" for j in H.LEG_JOINTS]
    for _ in range(50):
        q = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.4), rng.uniform(-1.0, 0.5),
                      rng.uniform(0.1, 1.5), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)])
        quat = rng.normal(size=4)
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        for v, n in zip(q, names):
            d.qpos[m.jnt_qposadr[m.joint(n).id]] = v
        mujoco.mj_kinematics(m, d)
        p_hip = d.xpos[m.body("left_hip").id]
        R_pel = d.xmat[m.body("trunk").id].reshape(3, 3)
        p_ankle = d.xpos[m.body("left_foot").id]
        R_foot = d.xmat[m.body("left_foot").id].reshape(3, 3)
        np.testing.assert_allclose(leg_ik(p_hip, R_pel, p_ankle, R_foot, H.THIGH_M, H.SHANK_M), q, atol=1e-9)


def test_walker_rejects_unknown_gait_and_lists_the_valid_ones():
    spec, handle = _scene()
    m = spec.compile()
    with pytest.raises(ValueError, match="steady.*human"):
        Walker(m, mujoco.MjData(m), handle, gait="moonwalk")


def test_preview_law_depends_on_the_reference_not_on_where_the_robot_is():
    # Shifting the CoM state and the whole reference by the same offset must not change the jerk.
    from robots.walker.preview import preview_gains, preview_step

    g = preview_gains(0.01, 0.92)
    x = np.array([[0.05, -0.02], [0.3, 0.1], [0.5, -0.4]])
    ref = np.stack([np.linspace(0.0, 0.4, len(g.G_d)), 0.1 * np.sin(np.linspace(0, 6, len(g.G_d)))], axis=1)
    off = np.array([18.0, -25.0])
    x1, _, _ = preview_step(g, x, np.zeros(2), ref)
    x_shift = x.copy()
    x_shift[0] += off
    x2, _, _ = preview_step(g, x_shift, np.zeros(2), ref + off)
    np.testing.assert_allclose(x2[1:], x1[1:], atol=1e-6)
    np.testing.assert_allclose(x2[0] - off, x1[0], atol=1e-9)
