"""Scan a compiled model for anything that could hold the robot up or move it from outside.

The walker must balance by its own joint torques alone. `scan_model_for_support` lists every element
of a compiled model (for example the model.xml an episode saved, reloaded) that breaks that rule.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.humanoid import RobotHandle


def _robot_bodies(model: mujoco.MjModel, trunk_id: int) -> np.ndarray:
    """Boolean mask over bodies: the trunk and everything below it."""
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        r = b
        while r not in (0, trunk_id):
            r = model.body_parentid[r]
        inside[b] = r == trunk_id
    return inside


def scan_model_for_support(model: mujoco.MjModel, handle: RobotHandle) -> list[str]:
    """Violations of "nothing holds it up" in a compiled model; an empty list means clean.

    Checked: the trunk is a free-floating root (a free joint, parent = world); no equality constraint
    (weld, connect, joint, tendon, ...) touches a robot body or joint; no mocap body is or carries a
    robot body; no gravity compensation on robot bodies; every actuator acts on a hinge or slide joint
    inside the robot (none on the free joint, on sites, bodies, tendons reaching outside, or with adhesion
    gain); no damping, armature, friction loss or stiffness on the free joint; no adhesion or surface
    velocity on robot geoms; no external wind or fluid (density/viscosity) moving bodies.
    """
    out: list[str] = []
    name = lambda obj, i: mujoco.mj_id2name(model, obj, i) or f"#{i}"  # noqa: E731
    try:
        trunk = model.body(handle.trunk_body).id
    except KeyError:
        return [f"trunk body {handle.trunk_body!r} not in the model"]
    robot = _robot_bodies(model, trunk)
    if model.body_parentid[trunk] != 0:
        out.append(f"trunk {handle.trunk_body!r} is not a child of the world body")
    if model.body_mocapid[trunk] >= 0:
        out.append(f"trunk {handle.trunk_body!r} is a mocap body")
    root_joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == trunk]
    free = [j for j in root_joints if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    if len(free) != 1 or len(root_joints) != 1:
        out.append(f"trunk must carry exactly one joint, a free joint; has {len(root_joints)} joint(s), "
                   f"{len(free)} free")
    robot_dofs = np.zeros(model.nv, dtype=bool)
    for j in range(model.njnt):
        if robot[model.jnt_bodyid[j]]:
            a = model.jnt_dofadr[j]
            n = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3}.get(int(model.jnt_type[j]), 1)
            robot_dofs[a:a + n] = True
    for j in free:
        a = model.jnt_dofadr[j]
        for what, arr in (("damping", model.dof_damping), ("armature", model.dof_armature),
                          ("frictionloss", model.dof_frictionloss)):
            if np.any(arr[a:a + 6] != 0):
                out.append(f"free joint {name(mujoco.mjtObj.mjOBJ_JOINT, j)!r} has {what} {arr[a:a + 6].tolist()}")
        if model.jnt_stiffness[j] != 0:
            out.append(f"free joint {name(mujoco.mjtObj.mjOBJ_JOINT, j)!r} has stiffness {model.jnt_stiffness[j]}")
    if hasattr(model, "dof_dampingpoly"):
        for j in free:
            a = model.jnt_dofadr[j]
            if np.any(model.dof_dampingpoly[a:a + 6] != 0):
                out.append(f"free joint {name(mujoco.mjtObj.mjOBJ_JOINT, j)!r} has polynomial damping")
    # equality constraints touching the robot
    for e in range(model.neq):
        t = int(model.eq_type[e])
        o1, o2 = model.eq_obj1id[e], model.eq_obj2id[e]
        touches = False
        if t in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD)):
            if int(model.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE):
                b1 = model.site_bodyid[o1] if o1 >= 0 else 0
                b2 = model.site_bodyid[o2] if o2 >= 0 else 0
            else:
                b1, b2 = max(o1, 0), max(o2, 0)
            touches = robot[b1] or robot[b2]
        elif t == int(mujoco.mjtEq.mjEQ_JOINT):
            touches = any(o >= 0 and robot[model.jnt_bodyid[o]] for o in (o1, o2))
        else:
            touches = True  # tendon / flex / distance constraints: treat any as suspect
        if touches:
            out.append(f"equality constraint {name(mujoco.mjtObj.mjOBJ_EQUALITY, e)!r} (type {int(t)}) acts on the robot")
    # mocap bodies inside the robot
    for b in np.flatnonzero(robot):
        if model.body_mocapid[b] >= 0:
            out.append(f"robot body {name(mujoco.mjtObj.mjOBJ_BODY, b)!r} is a mocap body")
        if model.body_gravcomp[b] != 0:
            out.append(f"robot body {name(mujoco.mjtObj.mjOBJ_BODY, b)!r} has gravcomp {model.body_gravcomp[b]}")
    if np.any(model.jnt_actgravcomp[[j for j in range(model.njnt) if robot[model.jnt_bodyid[j]]]] != 0):
        out.append("a robot joint has actuator gravity compensation (actuatorgravcomp)")
    # actuators
    for a in range(model.nu):
        an = name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        trn = int(model.actuator_trntype[a])  # ints: numpy ints and MuJoCo enums do not mix in `in`
        tid = int(model.actuator_trnid[a, 0])
        if trn in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            jt = int(model.jnt_type[tid])
            if robot[model.jnt_bodyid[tid]] and jt in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)):
                out.append(f"actuator {an!r} drives the {'free' if jt == int(mujoco.mjtJoint.mjJNT_FREE) else 'ball'} "
                           f"joint {name(mujoco.mjtObj.mjOBJ_JOINT, tid)!r}")
        elif trn == int(mujoco.mjtTrn.mjTRN_BODY):
            if robot[tid]:
                out.append(f"actuator {an!r} acts on robot body {name(mujoco.mjtObj.mjOBJ_BODY, tid)!r} (adhesion)")
        elif trn in (int(mujoco.mjtTrn.mjTRN_SITE), int(mujoco.mjtTrn.mjTRN_SLIDERCRANK)):
            if robot[model.site_bodyid[tid]]:
                out.append(f"actuator {an!r} pushes robot site {name(mujoco.mjtObj.mjOBJ_SITE, tid)!r}")
        elif trn == int(mujoco.mjtTrn.mjTRN_TENDON):
            out.append(f"actuator {an!r} drives tendon {name(mujoco.mjtObj.mjOBJ_TENDON, tid)!r} (not allowed on the robot)")
    # geoms
    robot_geoms = np.flatnonzero(robot[model.geom_bodyid])
    if hasattr(model, "geom_adhesion"):
        for g in robot_geoms:
            if model.geom_adhesion[g] != 0:
                out.append(f"robot geom {name(mujoco.mjtObj.mjOBJ_GEOM, g)!r} has adhesion")
    for g in range(model.ngeom):
        if hasattr(model, "geom_surfacevel") and np.any(model.geom_surfacevel[g] != 0):
            out.append(f"geom {name(mujoco.mjtObj.mjOBJ_GEOM, g)!r} has a surface velocity (a conveyor)")
    if np.any(model.opt.wind != 0):
        out.append(f"option wind is {model.opt.wind.tolist()}")
    if model.opt.density != 0 or model.opt.viscosity != 0:
        out.append(f"option density/viscosity are {model.opt.density}/{model.opt.viscosity} (fluid forces)")
    if not np.allclose(model.opt.gravity, [0.0, 0.0, -9.81]):
        out.append(f"gravity is {model.opt.gravity.tolist()}, not MuJoCo's default (0, 0, -9.81)")
    return out
