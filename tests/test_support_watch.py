"""The in-episode support watch: forces applied from outside, a model changed mid-run, and the robot
resting on something other than its feet (a mocap crutch, a person pinned against it, a prop under a
foot), with real MuJoCo physics and the real walker."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import robots
from harness.episode import Episode
from harness.spec import EpisodeSpec
from robots.scan import scan_model_for_support
from robots.support_watch import DIGEST_EVERY_CALLS, LOAD_BEARING_N, RESTING_LIMIT_S, SupportWatch, physics_digest
from robots.testing import flat_floor_spec
from robots.walker import Walker

INJECT_AT_S = 1.0


def spec(**kw) -> EpisodeSpec:
    base = dict(scene="corridor", seed=0, duration_s=2.5, rig={"camera": {"width": 160, "height": 120}})
    base.update(kw)
    return EpisodeSpec.model_validate(base)


def events(d: Path) -> list[dict]:
    return [json.loads(line) for line in (d / "events.jsonl").read_text().splitlines()]


class Tampering(Episode):
    """An episode whose camera tick runs `tamper(episode, data, t)` from INJECT_AT_S on."""

    tamper = None

    def _on_camera_tick(self, d, t, index):
        cmd = super()._on_camera_tick(d, t, index)
        if t >= INJECT_AT_S:
            type(self).tamper(self, d, t)
        return cmd


def _push_trunk(ep, d, t):
    d.xfrc_applied[ep.trunk_id, 2] = 300.0  # an invisible hand lifting the trunk by 300 N


def _push_dof(ep, d, t):
    d.qfrc_applied[ep.model.jnt_dofadr[ep.model.joint(ep.handle.prefix + "left_knee").id]] = 150.0


def _grip_floor(ep, d, t):
    ep.model.geom_friction[ep.model.geom("floor").id, 0] = 1.2  # inside the scan's bounds: only the digest sees it


def test_clean_episode_reports_ok(tmp_path):
    m = Episode(spec(), tmp_path / "ep").run()
    assert m["status"] == "timeout" and m["robot"]["support_check"] == "ok"
    assert not any(e["type"] == "support_violation" for e in events(tmp_path / "ep"))


@pytest.mark.parametrize("tamper, reason", [
    (_push_trunk, "xfrc_applied is non-zero on body 'robot/trunk'"),
    (_push_dof, "qfrc_applied is non-zero on dof"),
])
def test_an_applied_force_mid_episode_ends_it_as_an_error(tmp_path, tamper, reason):
    cls = type("T", (Tampering,), {"tamper": tamper})
    m = cls(spec(), tmp_path / "ep").run()
    assert m["status"] == "error" and m["robot"]["support_check"].startswith(reason), m["robot"]
    # caught at the first 100 Hz contact-check tick after the camera tick that set it
    assert INJECT_AT_S <= m["episode"]["duration_s"] <= INJECT_AT_S + 0.1
    assert [e["reason"] for e in events(tmp_path / "ep") if e["type"] == "support_violation"] == [m["robot"]["support_check"]]


def test_a_model_parameter_changed_mid_episode_is_an_error(tmp_path):
    cls = type("T", (Tampering,), {"tamper": _grip_floor})
    m = cls(spec(), tmp_path / "ep").run()
    assert m["status"] == "error" and "physics parameters changed" in m["robot"]["support_check"]
    # the digest is compared once a simulated second (and at the end)
    assert INJECT_AT_S < m["episode"]["duration_s"] <= INJECT_AT_S + 1.0 + 1e-9


def _pin_person_to_the_trunk(ep, d, t):
    """Hold person 0 against the trunk's back from now on (after the people's own update)."""
    if getattr(ep, "_pinned", False):
        return
    ep._pinned = True
    update = ep.scene.update_dynamic
    person = ep.model.body("scene/person_0").mocapid[0]

    def pinned(m, d, t, others_xy=None):
        update(m, d, t, others_xy)
        R = d.xmat[ep.trunk_id].reshape(3, 3)
        back = -R[:2, 0] / np.linalg.norm(R[:2, 0])
        # person capsule radius 0.22 m, torso box half depth 0.11 m: 1 cm of overlap
        d.mocap_pos[person, :2] = d.xpos[ep.trunk_id, :2] + back * (0.11 + 0.22 - 0.01)

    ep.scene.update_dynamic = pinned


def test_a_person_pinned_against_the_trunk_is_logged_and_is_a_fall(tmp_path):
    cls = type("T", (Tampering,), {"tamper": _pin_person_to_the_trunk})
    m = cls(spec(dynamic=1, duration_s=4.0), tmp_path / "ep").run()
    ev = events(tmp_path / "ep")
    assert m["status"] == "fell", m["status"]
    fall = next(e for e in ev if e["type"] == "fall")
    assert "robot body 'robot/trunk' rested on 'scene/person_0/body'" in fall["reason"], fall
    person = [e for e in ev if e["type"] in ("contact", "contact_end") and e["other_geom"] == "scene/person_0/body"]
    assert person[0]["type"] == "contact" and person[0]["t"] >= INJECT_AT_S
    # the contact that made the fall: one robot geom against the person for longer than the limit
    last = max((e for e in person if e["type"] == "contact_end"), key=lambda e: e["duration_s"])
    assert last["duration_s"] > RESTING_LIMIT_S and last["robot_geom"].startswith("robot/")


# --- the watch on a flat floor with the walker standing -----------------------------------------------
def _standing(extra) -> tuple:
    """(model, data, handle, walker) of the robot on a flat floor, with extra(spec, trunk_xyz) added."""
    s = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(s, 0.0, 0.0, 0.0)
    extra(s, np.array([0.0, 0.0, 0.95]))
    m = s.compile()
    d = mujoco.MjData(m)
    walker = Walker(m, d, handle, gait="steady")
    walker.reset(d)
    mujoco.mj_forward(m, d)
    return m, d, handle, walker


def _run(m, d, walker, watch, seconds, before_tick=None) -> tuple[str, float]:
    """Step the standing walker; call the watch at 100 Hz; return (fall reason or '', sim time)."""
    for k in range(1, int(round(seconds * 600)) + 1):
        walker.before_step(d)
        mujoco.mj_step(m, d)
        if k % 6 == 0:
            if before_tick:
                before_tick(d.time)
            reason = watch.contact_fall(d, d.time)
            if reason:
                return reason, d.time
    return "", d.time


def _add_crutch(s, p):
    # a mocap post under the pelvis, between the thighs, its top 5 mm above the pelvis's underside as the
    # walker stands (pelvis at 0.90 m, half height 0.07 m): it carries the whole robot (~660 N)
    top = 0.835
    b = s.worldbody.add_body(name="crutch", mocap=True, pos=[p[0], p[1], 0.0])
    b.add_geom(name="crutch_post", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.015, top / 2], pos=[0, 0, top / 2])


def test_a_mocap_crutch_on_the_trunk_is_refused_by_the_scan_and_is_a_fall_in_the_watch():
    m, d, handle, walker = _standing(_add_crutch)
    assert any("geom 'crutch_post' of body 'crutch'" in v for v in scan_model_for_support(m, handle))
    log = []
    watch = SupportWatch(m, handle, lambda t, kind, **f: log.append((t, kind, f)))
    crutch = m.body("crutch").mocapid[0]
    home = d.mocap_pos[crutch].copy()
    force = np.zeros(6)

    def move(t):  # under the pelvis for 0.3 s, lowered 0.2 m for 0.2 s, then under it for good
        d.mocap_pos[crutch] = home if (t < 0.3 or t >= 0.5) else home - [0.0, 0.0, 0.2]

    reason, t_fall = _run(m, d, walker, watch, 2.0, before_tick=move)
    assert reason.startswith("robot body 'robot/trunk' rested on 'crutch_post'"), reason
    assert 0.5 + RESTING_LIMIT_S < t_fall <= 0.5 + RESTING_LIMIT_S + 0.03
    assert walker.fall_reason(d) == ""  # the walker's own check sees a robot standing tall
    carried = sum(mujoco.mj_contactForce(m, d, i, force) or force[0] for i in range(d.ncon)
                  if "crutch_post" in (m.geom(int(d.contact.geom1[i])).name, m.geom(int(d.contact.geom2[i])).name))
    assert carried > 0.5 * 9.81 * np.sum(m.body_mass)  # it really holds the robot up
    kinds = [(k, f.get("other_geom"), f.get("duration_s")) for _, k, f in log]
    assert kinds[0][:2] == ("contact", "crutch_post")
    first_end = next(x for x in kinds if x[0] == "contact_end")
    assert first_end[1] == "crutch_post" and first_end[2] == pytest.approx(0.3, abs=0.011)


def _add_plate_under_the_left_foot(s, p):
    # a 1 cm plate the left sole stands on (its top at the floor's height): a foot on a prop, not the floor
    s.worldbody.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.1, 0.005],
                         pos=[p[0] + 0.025, p[1] + 0.09, -0.005])


def test_a_foot_carried_by_a_prop_is_a_fall_after_the_limit():
    m, d, handle, walker = _standing(_add_plate_under_the_left_foot)
    log = []
    watch = SupportWatch(m, handle, lambda t, kind, **f: log.append((t, kind, f)))
    reason, t_fall = _run(m, d, walker, watch, 2.0)
    assert "robot body 'robot/left_foot' rested on 'plate'" in reason, reason
    assert RESTING_LIMIT_S < t_fall <= RESTING_LIMIT_S + 0.05
    force = np.zeros(6)
    loads = [abs(mujoco.mj_contactForce(m, d, i, force) or force[0]) for i in range(d.ncon)
             if "plate" in (m.geom(int(d.contact.geom1[i])).name, m.geom(int(d.contact.geom2[i])).name)]
    assert sum(loads) > LOAD_BEARING_N


def test_callbacks_and_the_digest():
    m, d, handle, walker = _standing(lambda s, p: None)
    watch = SupportWatch(m, handle, lambda *a, **k: None)
    assert watch.support_violation(d) == ""
    m.geom_friction[m.geom("floor").id, 0] = 1.1  # caught by the digest within DIGEST_EVERY_CALLS calls
    seen = [watch.support_violation(d) for _ in range(DIGEST_EVERY_CALLS)]
    assert sum(v.startswith("the model's physics parameters changed") for v in seen) == 1
    m.geom_friction[m.geom("floor").id, 0] = 1.0
    mujoco.set_mjcb_control(lambda model, data: None)
    try:
        assert watch.support_violation(d) == "MuJoCo callback(s) installed: mjcb_control"
    finally:
        mujoco.set_mjcb_control(None)
    before = physics_digest(m)
    m.light_castshadow[:] = 0  # what the renderer changes is not physics
    assert physics_digest(m) == before and watch.finish(0.0) == ""
    m.body_mass[m.body(handle.head_body).id] += 1.0
    assert physics_digest(m) != before and "physics parameters changed" in watch.finish(0.0)
