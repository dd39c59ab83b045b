"""The support scan on real episode models: each way to hold the robot up, injected into a compiled
episode model (apartment with people, robot and sensor rig, built as harness/episode.py builds it),
is caught by name; the clean model passes, in every scene family and reloaded from its saved XML."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

import robots
import scenes
from harness.sim.rig import mount_rig
from harness.spec import PHYSICS_RATE_HZ, EpisodeSpec
from robots import scan
from robots.scan import scan_model_for_support

def episode_spec(tmp_path, family="apartment", seed=0, dynamic=2) -> tuple[mujoco.MjSpec, robots.RobotHandle]:
    """The MjSpec of an episode, built as harness/episode.py builds it."""
    es = EpisodeSpec(scene=family, seed=seed, dynamic=dynamic)
    scene = scenes.generate(family, seed, asset_dir=tmp_path / "assets", texture_density=es.texture_density,
                            dynamic=dynamic)
    x0, y0, yaw0 = scene.start
    handle = robots.get(es.robot).attach_to(scene.spec, x0, y0, yaw0)
    mount_rig(scene.spec, handle.head_body, handle.head_mount_pos, es.rig)
    scene.spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
    return scene.spec, handle


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    spec, handle = episode_spec(tmp_path_factory.mktemp("scan"))
    return spec, handle, spec.compile()


def _trunk_pos(model, handle) -> np.ndarray:
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    return d.xpos[model.body(handle.trunk_body).id].copy()


# --- loopholes injected by editing the compiled MjModel ---------------------------------------------
def _gid(m, n):
    return m.geom(n).id


def _act(m, h, joint="left_knee"):
    return m.actuator(h.prefix + joint).id


def _dof(m, h, joint="left_knee"):
    return m.jnt_dofadr[m.joint(h.prefix + joint).id]


def _first_scene_geom(m) -> int:
    return next(g for g in range(m.ngeom) if (m.geom(g).name or "").startswith("scene/"))


def _make_invisible(m, g: int) -> None:
    m.geom_matid[g] = -1  # drawn in its own rgba, now fully transparent
    m.geom_rgba[g, 3] = 0.0


MODEL_LOOPHOLES = {
    # name: (edit(m, handle), a text the violation line must hold)
    "gravity_disabled": (lambda m, h: setattr(m.opt, "disableflags", m.opt.disableflags | int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)),
                         "mjDSBL_GRAVITY"),
    "contact_disabled": (lambda m, h: setattr(m.opt, "disableflags", int(mujoco.mjtDisableBit.mjDSBL_CONTACT)),
                         "mjDSBL_CONTACT"),
    "override_with_margin": (lambda m, h: (setattr(m.opt, "enableflags", int(mujoco.mjtEnableBit.mjENBL_OVERRIDE)),
                                           setattr(m.opt, "o_margin", 0.1)), "mjENBL_OVERRIDE"),
    "gravity_weakened": (lambda m, h: m.opt.gravity.__setitem__(2, -3.0), "gravity is"),
    "wind": (lambda m, h: m.opt.wind.__setitem__(0, 5.0), "wind"),
    "timestep_changed": (lambda m, h: setattr(m.opt, "timestep", 1.0 / 300.0), "timestep is 0.00333333 s"),
    "integrator_rk4": (lambda m, h: setattr(m.opt, "integrator", int(mujoco.mjtIntegrator.mjINT_RK4)), "integrator is mjINT_RK4"),
    "impratio": (lambda m, h: setattr(m.opt, "impratio", 10.0), "impratio"),
    "noslip": (lambda m, h: setattr(m.opt, "noslip_iterations", 10), "noslip_iterations"),
    "floor_friction_100": (lambda m, h: m.geom_friction.__setitem__((_gid(m, "floor"), 0), 100.0),
                           "'floor' has sliding friction 100"),
    "foot_condim6_rolling": (lambda m, h: (m.geom_condim.__setitem__(_gid(m, h.foot_geoms[0]), 6),
                                           m.geom_friction.__setitem__(_gid(m, h.foot_geoms[0]), [1.0, 0.5, 0.5])),
                             f"'{'robot/left_foot_geom'}' has condim 6"),
    "foot_rolling_friction": (lambda m, h: m.geom_friction.__setitem__(_gid(m, h.foot_geoms[1]), [1.0, 0.005, 0.3]),
                              "'robot/right_foot_geom' has torsional/rolling friction"),
    "foot_margin": (lambda m, h: m.geom_margin.__setitem__(_gid(m, h.foot_geoms[0]), 0.05),
                    "'robot/left_foot_geom' has margin/gap 0.05/0"),
    "negative_solref": (lambda m, h: m.geom_solref.__setitem__(_gid(m, "floor"), [-1e5, -100.0]), "'floor' has solref"),
    "foot_solimp": (lambda m, h: m.geom_solimp.__setitem__((_gid(m, h.foot_geoms[0]), 0), 0.99), "'robot/left_foot_geom' has solref"),
    "geom_adhesion": (lambda m, h: m.geom_adhesion.__setitem__(_gid(m, h.foot_geoms[0]), 50.0), "has adhesion"),
    "floor_conveyor": (lambda m, h: m.geom_surfacevel.__setitem__((_gid(m, "floor"), 0), 0.5), "surface velocity"),
    "actuator_gear_100": (lambda m, h: m.actuator_gear.__setitem__((_act(m, h), 0), 100.0),
                          "'robot/left_knee' reaches 40000 Nm"),
    "forcerange_1e6": (lambda m, h: m.actuator_forcerange.__setitem__(_act(m, h), [-1e6, 1e6]),
                       "'robot/left_knee' reaches 1e+06 Nm"),
    "forcelimited_off": (lambda m, h: m.actuator_forcelimited.__setitem__(_act(m, h, "right_hip_pitch"), 0),
                         "'robot/right_hip_pitch' is not force-limited"),
    "ctrllimited_off": (lambda m, h: m.actuator_ctrllimited.__setitem__(_act(m, h, "right_ankle_roll"), 0),
                        "'robot/right_ankle_roll' is not ctrl-limited"),
    "leg_stiffness_1e4": (lambda m, h: m.jnt_stiffness.__setitem__(m.joint(h.prefix + "left_knee").id, 1e4),
                          "'robot/left_knee' has stiffness 10000"),
    "leg_frictionloss_2000": (lambda m, h: m.dof_frictionloss.__setitem__(_dof(m, h, "right_knee"), 2000.0),
                              "'robot/right_knee' has frictionloss 2000"),
    "leg_damping_1e5": (lambda m, h: m.dof_damping.__setitem__(_dof(m, h, "left_hip_roll"), 1e5),
                        "'robot/left_hip_roll' has passive damping 100000"),
    "actuator_damping": (lambda m, h: m.actuator_damping.__setitem__(_act(m, h, "left_ankle_pitch"), 50.0),
                         "'robot/left_ankle_pitch' has passive damping 51"),
    "leg_armature": (lambda m, h: m.dof_armature.__setitem__(_dof(m, h, "left_ankle_roll"), 100.0),
                     "'robot/left_ankle_roll' has armature 100"),
    "locked_knee": (lambda m, h: m.jnt_range.__setitem__(m.joint(h.prefix + "left_knee").id, [0.3, 0.31]),
                    "'robot/left_knee' has range"),
    "stiff_joint_limit": (lambda m, h: m.jnt_solref.__setitem__(m.joint(h.prefix + "left_knee").id, [-1e6, -10]),
                          "'robot/left_knee' has non-default limit"),
    "free_joint_damping": (lambda m, h: m.dof_damping.__setitem__(m.jnt_dofadr[m.joint(h.root_joint).id], 5.0),
                           "'robot/root' has passive damping 5 Nms/rad, over 0"),
    "gravcomp": (lambda m, h: m.body_gravcomp.__setitem__(m.body(h.head_body).id, 1.0), "'robot/head' has gravcomp"),
    "one_metre_foot": (lambda m, h: m.geom_size.__setitem__(_gid(m, h.foot_geoms[0]), [0.5, 0.055, 0.02]),
                       "foot 'robot/left_foot' spans 1 x"),
    "thirty_kg_feet": (lambda m, h: m.body_mass.__setitem__([m.body(b).id for b in h.foot_bodies.values()], 30.0),
                       "foot 'robot/left_foot' weighs 30"),
    "heavy_shanks": (lambda m, h: m.body_mass.__setitem__(m.body(h.prefix + "left_shank").id, 20.0), "the legs weigh"),
    "trunk_com_on_the_ground": (lambda m, h: m.body_ipos.__setitem__((m.body(h.trunk_body).id, 2), -0.9),
                                "trunk 'robot/trunk' has its centre of mass -0.82 m above the hips"),
    "trunk_inertia": (lambda m, h: m.body_inertia.__setitem__(m.body(h.trunk_body).id, [100.0, 100.0, 100.0]),
                      "'robot/trunk' has inertia"),
    "robot_mass": (lambda m, h: m.body_mass.__setitem__(m.body(h.trunk_body).id, 300.0), "robot mass is"),
    "wide_pelvis": (lambda m, h: m.geom_size.__setitem__(_gid(m, h.prefix + "pelvis"), [0.6, 0.6, 0.07]),
                    "'robot/pelvis' has bounding radius"),
    "user_gain_actuator": (lambda m, h: m.actuator_gaintype.__setitem__(_act(m, h), int(mujoco.mjtGain.mjGAIN_USER)),
                           "'robot/left_knee' has a user-defined gain"),
    "invisible_wall": (lambda m, h: _make_invisible(m, _first_scene_geom(m)), "can touch the robot but is invisible"),
}


@pytest.mark.parametrize("name", sorted(MODEL_LOOPHOLES))
def test_scan_catches_a_model_edit(built, name):
    spec, handle, clean = built
    m = copy.copy(clean)
    edit, expected = MODEL_LOOPHOLES[name]
    edit(m, handle)
    found = scan_model_for_support(m, handle)
    assert any(expected in v for v in found), f"{name}: {found}"
    assert all("\n" not in v for v in found)


# --- loopholes injected through MjSpec (new elements) ----------------------------------------------
def _pair(spec, h, p):
    spec.add_pair(name="glue", geomname1="floor", geomname2=h.foot_geoms[0])


def _weld(spec, h, p):
    eq = spec.add_equality(name="hold")
    eq.type = mujoco.mjtEq.mjEQ_WELD
    eq.objtype = mujoco.mjtObj.mjOBJ_BODY
    eq.name1 = h.trunk_body


def _world_adhesion(spec, h, p):
    a = spec.add_actuator(name="suction", target="world", trntype=mujoco.mjtTrn.mjTRN_BODY)
    a.set_to_adhesion(gain=100.0)
    a.ctrlrange = [0, 1]


def _free_joint_motor(spec, h, p):
    a = spec.add_actuator(name="lift", target=h.root_joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.gear = [0, 0, 1, 0, 0, 0]


def _crutch(spec, h, p):
    # a mocap pole at the robot's back, its top pressed against the torso
    b = spec.worldbody.add_body(name="crutch", mocap=True, pos=[p[0], p[1], 0.0])
    b.add_geom(name="crutch_pole", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.03, 0, 0],
               fromto=[0, 0, 0.05, 0, 0, p[2] + 0.25])


def _static_prop(spec, h, p, alpha=1.0):
    g = spec.worldbody.add_geom(name="stool", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.08, 0.08, 0.3],
                                pos=[p[0], p[1], p[2] - 0.08 - 0.07 - 0.3])  # its top under the pelvis
    g.rgba = [0.5, 0.5, 0.5, alpha]


def _piston(spec, h, p):
    # a slide-jointed block beside the robot, driven by a motor: a hand that can push it
    b = spec.worldbody.add_body(name="piston", pos=[p[0], p[1] + 0.45, p[2]])
    b.add_joint(name="piston_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    b.add_geom(name="piston_head", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], mass=1.0)
    a = spec.add_actuator(name="push", target="piston_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.ctrlrange, a.ctrllimited = [-1, 1], mujoco.mjtLimited.mjLIMITED_TRUE
    a.forcerange, a.forcelimited = [-50, 50], mujoco.mjtLimited.mjLIMITED_TRUE


def _tendon_spring(spec, h, p):
    spec.worldbody.add_site(name="hook", pos=[p[0], p[1], p[2] + 1.5])
    spec.body(h.trunk_body).add_site(name="harness_site", pos=[0, 0, 0.5])
    t = spec.add_tendon(name="bungee", stiffness=[5000.0, 0, 0])
    t.wrap_site("hook")
    t.wrap_site("harness_site")


def _sling(spec, h, p):
    # a tendon from a ceiling hook, round the head, to a second hook: it wraps a robot geom
    for name, dx in (("hook_a", -0.5), ("hook_b", 0.5)):
        spec.worldbody.add_site(name=name, pos=[p[0] + dx, p[1], p[2] + 1.2])
    t = spec.add_tendon(name="sling", range=[0.0, 1.5], limited=mujoco.mjtLimited.mjLIMITED_TRUE)
    t.wrap_site("hook_a")
    t.wrap_geom(h.prefix + "head_geom", "")
    t.wrap_site("hook_b")


def _hidden_group_prop(spec, h, p):
    g = spec.worldbody.add_geom(name="ghost_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1],
                                pos=[p[0] + 3.0, p[1], 0.1])
    g.group = 4


def _second_plane(spec, h, p):
    spec.worldbody.add_geom(name="false_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1],
                            pos=[p[0], p[1], 0.3])


def _floating_crutch(spec, h, p):
    # a free body held up by gravity compensation, wedged under the arm
    b = spec.worldbody.add_body(name="float", pos=[p[0], p[1] + 0.3, p[2] + 0.2], gravcomp=1.0)
    b.add_freejoint(name="float_free")
    b.add_geom(name="float_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05], mass=1.0)


def _actuator_gravcomp(spec, h, p):
    spec.joint(h.prefix + "left_knee").actgravcomp = True


SPEC_LOOPHOLES = {
    "explicit_contact_pair": (_pair, "explicit contact pair 'glue'"),
    "weld_to_world": (_weld, "equality constraint 'hold'"),
    "world_body_adhesion": (_world_adhesion, "actuator 'suction' has transmission type"),
    "free_joint_motor": (_free_joint_motor, "actuator 'lift' drives the free joint 'robot/root'"),
    "mocap_crutch_on_the_trunk": (_crutch, "moving (mocap or jointed) geom 'crutch_pole' of body 'crutch'"),
    "invisible_static_prop": (lambda s, h, p: _static_prop(s, h, p, alpha=0.0), "geom 'stool' can touch the robot but is invisible"),
    "static_prop_under_the_pelvis": (_static_prop, "static geom 'stool' of body 'world' is 0 m from the robot"),
    "motorised_piston": (_piston, "actuator 'push' drives joint 'piston_slide', which is not the robot's"),
    "piston_beside_the_robot": (_piston, "moving (mocap or jointed) geom 'piston_head'"),
    "tendon_spring_from_the_ceiling": (_tendon_spring, "tendon 'bungee' acts on the robot"),
    "sling_round_the_head": (_sling, "tendon 'sling' acts on the robot"),
    "hidden_group_geom": (_hidden_group_prop, "geom 'ghost_box' can touch the robot but is invisible"),
    "second_plane": (_second_plane, "geom 'false_floor' is a second plane"),
    "gravcomp_floating_crutch": (_floating_crutch, "body 'float' has gravcomp 1"),
    "actuator_gravcomp": (_actuator_gravcomp, "'robot/left_knee' has actuator gravity compensation"),
}


@pytest.mark.parametrize("name", sorted(SPEC_LOOPHOLES))
def test_scan_catches_an_added_element(built, name):
    base, handle, clean = built
    spec = base.copy()
    add, expected = SPEC_LOOPHOLES[name]
    add(spec, handle, _trunk_pos(clean, handle))
    found = scan_model_for_support(spec.compile(), handle)
    assert any(expected in v for v in found), f"{name}: {found}"


def test_the_crutch_really_touches_the_trunk(built):
    """The crutch of the test above is a real support: at the start its pole is in contact with the torso."""
    base, handle, clean = built
    spec = base.copy()
    _crutch(spec, handle, _trunk_pos(clean, handle))
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pairs = {(m.geom(int(a)).name, m.geom(int(b)).name) for a, b in d.contact.geom[: d.ncon]}
    assert any("crutch_pole" in p and any(n.startswith(handle.prefix) for n in p) for p in pairs), pairs


# --- clean models pass ------------------------------------------------------------------------------
def test_clean_episode_model_and_its_saved_xml_pass(built):
    spec, handle, clean = built
    assert scan_model_for_support(clean, handle) == []
    assert scan_model_for_support(mujoco.MjModel.from_xml_string(spec.to_xml()), handle) == []


@pytest.mark.parametrize("family", ["apartment", "office", "corridor", "warehouse"])
def test_clean_model_passes_in_every_family_with_people(tmp_path, family):
    spec, handle = episode_spec(tmp_path, family, seed=1, dynamic=4)
    assert scan_model_for_support(spec.compile(), handle) == []


def test_todays_robot_passes_unchanged(tmp_path):
    es = EpisodeSpec(scene="apartment", seed=0)
    scene = scenes.generate("apartment", 0, asset_dir=tmp_path / "assets", texture_density=es.texture_density)
    handle = robots.get(es.robot).attach_to(scene.spec, *scene.start)
    mount_rig(scene.spec, handle.head_body, handle.head_mount_pos, es.rig)
    scene.spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
    assert scan_model_for_support(scene.spec.compile(), handle) == []


# --- hsb run refuses before the first step ---------------------------------------------------------
def test_hsb_run_refuses_a_flagged_model_one_line_per_violation(tmp_path, monkeypatch, capsys):
    """The product path: with the torque bound lowered to 100 Nm, the 12 leg servos (200-400 Nm) are
    violations; `hsb run` prints one error line per violation,
    exits 1, steps nothing, and metrics.json lists the same violations."""
    import json

    from harness.cli import main

    monkeypatch.setattr(scan, "MAX_ACTUATED_TORQUE_NM", 100.0)
    rc = main(["run", "--scene", "corridor", "--duration", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert all(line.startswith("hsb: error: ") for line in err) and "support scan refused" in err[0]
    assert len([line for line in err if "reaches" in line]) == 12, err
    assert "hsb: error: actuator 'robot/left_knee' reaches 400 Nm (|gear| x force limit), over 100" in err
    episode = next((tmp_path / "latest").iterdir())
    metrics = json.loads((episode / "metrics.json").read_text())
    assert metrics["status"] == "error" and metrics["episode"]["duration_s"] == 0.0
    listed = metrics["robot"]["support_check"].split("; ")
    assert [line.removeprefix("hsb: error: ") for line in err[1:]] == listed
