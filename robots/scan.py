"""Scan a compiled model for anything that could hold the robot up or move it from outside.

The walker must balance by its own joint torques alone, inside its motors' limits, on a floor with
ordinary friction, under ordinary gravity. `scan_model_for_support` lists every element of a compiled
model (the live episode model, or the model.xml an episode saved, reloaded) that breaks that rule, one
line each, naming the element. It runs on every episode start: a few milliseconds on a furnished scene.

Every bound is a named constant below; units are SI (N m, N m s/rad, kg, m, s).
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots.humanoid import RobotHandle

# --- motors and passive joint terms ---------------------------------------------------------------
MAX_ACTUATED_TORQUE_NM = 400.0  # |gear| x force limit of any actuator: FACTS.md's leg limit, a large humanoid's knee
MAX_JOINT_DAMPING_NMS_PER_RAD = 2.0  # passive damping (joint + actuator damping): a real joint has a few Nms/rad
MAX_JOINT_STIFFNESS_NM_PER_RAD = 0.0  # no springs in the joints: a spring is an unlimited torque
MAX_JOINT_FRICTIONLOSS_NM = 2.0  # dry friction, an unlimited holding torque up to this value
MAX_ARMATURE_KGM2 = 0.2  # reflected rotor inertia; ours is 0.1, a huge one makes a joint as good as locked
MIN_JOINT_RANGE_RAD = 0.5  # a joint limited to a sliver is a locked joint (ours: 1.2 rad at least)

# --- contacts --------------------------------------------------------------------------------------
SLIDING_FRICTION_RANGE = (0.3, 1.5)  # floors and shoes; FACTS.md: 0.6 slipped, MuJoCo's default is 1.0
MAX_TORSIONAL_FRICTION = 0.005  # MuJoCo's default: torsional and rolling friction may be smaller, not larger
MAX_ROLLING_FRICTION = 0.0001
ROBOT_FLOOR_CONDIM = 3  # point contact with sliding friction; 4 and 6 add torsion and rolling resistance
OTHER_CONDIMS = (1, 3)  # scene geoms: frictionless or ordinary (the contact takes the larger condim)
DEFAULT_SOLREF = (0.02, 1.0)  # MuJoCo's defaults; a negative solref sets stiffness and damping directly
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)

# --- physics options -------------------------------------------------------------------------------
PHYSICS_TIMESTEP_S = 1.0 / 600.0  # FACTS.md's physics rate; every sensor rate divides it
TIMESTEP_TOLERANCE_S = 1e-8  # MuJoCo writes the timestep with 6 digits into model.xml (0.00166667)
ALLOWED_INTEGRATORS = (int(mujoco.mjtIntegrator.mjINT_EULER), int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST))
GRAVITY_M_S2 = (0.0, 0.0, -9.81)

# --- body: human ranges ----------------------------------------------------------------------------
ROBOT_MASS_RANGE_KG = (45.0, 110.0)  # adults; ours is 67 kg
MAX_FOOT_MASS_KG = 2.0  # a human foot is about 1.5 % of body mass (1 kg); ours is 0.9 kg
MAX_FOOT_LENGTH_M = 0.30  # sole extents of all collision geoms of a foot body; ours is 0.24 x 0.11 m
MAX_FOOT_WIDTH_M = 0.14
MAX_LEG_MASS_FRACTION = 0.40  # both legs, hips to feet; human legs are ~32 %, ours 27 %: ballast low down
TRUNK_COM_ABOVE_HIPS_M = (0.10, 0.60)  # the trunk's CoM above the hip joints; a human's ~0.3 m, ours 0.29 m
MAX_BODY_INERTIA_KGM2 = 5.0  # any principal inertia of a robot body; our trunk's largest is 1.9
MAX_ROBOT_GEOM_RADIUS_M = 0.40  # bounding radius of a robot collision geom; our torso's is 0.29 m

# --- what is near the robot at the start ------------------------------------------------------------
STATIC_CLEARANCE_M = 0.02  # a static non-floor geom this close to a robot geom props it up
MOVING_CLEARANCE_M = 0.50  # a mocap or jointed non-robot body this close can be pushed against it
HIDDEN_GEOM_GROUP_MIN = 3  # mjvOption shows geom groups 0-2: a collidable geom in 3-5 is never drawn

_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_HFIELD = int(mujoco.mjtGeom.mjGEOM_HFIELD)
_GEOM_WRAPS = (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER))
_USER = (int(mujoco.mjtGain.mjGAIN_USER), int(mujoco.mjtBias.mjBIAS_USER), int(mujoco.mjtDyn.mjDYN_USER))
_JOINT_TRN = (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))


def robot_body_mask(model: mujoco.MjModel, trunk_id: int) -> np.ndarray:
    """Boolean mask over bodies: the trunk and everything below it."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[trunk_id] = True
    for b in range(trunk_id + 1, model.nbody):  # MuJoCo orders bodies parents first
        inside[b] = inside[model.body_parentid[b]]
    return inside


class _Scan:
    """The masks every check needs, computed once per model."""

    def __init__(self, model: mujoco.MjModel, handle: RobotHandle, trunk: int) -> None:
        m = self.m = model
        self.handle = handle
        self.trunk = trunk
        self.robot_body = robot_body_mask(m, trunk)
        self.robot_geom = self.robot_body[m.geom_bodyid]
        self.robot_jnt = self.robot_body[m.jnt_bodyid]
        collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        rob = self.robot_geom & collides
        self.robot_collider = rob
        # Geoms that can touch the robot: their bits meet a robot geom's (MuJoCo's contype/conaffinity rule).
        rtype = np.bitwise_or.reduce(m.geom_contype[rob]) if rob.any() else 0
        raff = np.bitwise_or.reduce(m.geom_conaffinity[rob]) if rob.any() else 0
        self.touches_robot = ~self.robot_geom & (((m.geom_contype & raff) != 0) | ((m.geom_conaffinity & rtype) != 0))
        floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.floor = floor
        self.foot_bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in handle.foot_bodies.values()]

    def name(self, obj, i: int) -> str:
        return mujoco.mj_id2name(self.m, obj, int(i)) or f"#{int(i)}"

    def geom(self, g: int) -> str:
        return self.name(mujoco.mjtObj.mjOBJ_GEOM, g)

    def body(self, b: int) -> str:
        return self.name(mujoco.mjtObj.mjOBJ_BODY, b)

    def joint(self, j: int) -> str:
        return self.name(mujoco.mjtObj.mjOBJ_JOINT, j)


def scan_model_for_support(model: mujoco.MjModel, handle: RobotHandle) -> list[str]:
    """Violations of "nothing holds it up" in a compiled model, one line each; an empty list means clean.

    Checked: the robot's structure (free-floating trunk, hinges only, no mocap or gravity compensation);
    no equality constraint, tendon, flex or plugin acting on it; every actuator a force-limited,
    ctrl-limited servo on a robot hinge with |gear| x force limit <= MAX_ACTUATED_TORQUE_NM; passive
    damping, stiffness, friction loss, armature and joint ranges within their bounds; contact parameters
    of every geom that can touch the robot (friction, condim, margin/gap, solref/solimp, no adhesion, no
    explicit contact pairs); physics options as MuJoCo's defaults (flags, gravity, no wind or fluid,
    Euler or implicitfast at PHYSICS_TIMESTEP_S); human masses and sizes; nothing invisible, static
    against it or moving near it at the start.
    """
    try:
        trunk = model.body(handle.trunk_body).id
    except KeyError:
        return [f"trunk body {handle.trunk_body!r} not in the model"]
    s = _Scan(model, handle, trunk)
    out: list[str] = []
    for check in (_structure, _constraints, _actuators, _passive_joints, _contacts, _options, _body_ranges,
                  _surroundings):
        out += check(s)
    return out


# ----------------------------------------------------------------------------------------------------
def _structure(s: _Scan) -> list[str]:
    m, out, trunk = s.m, [], s.trunk
    if m.body_parentid[trunk] != 0:
        out.append(f"trunk {s.body(trunk)!r} is not a child of the world body")
    root_joints = np.flatnonzero(m.jnt_bodyid == trunk)
    if len(root_joints) != 1 or int(m.jnt_type[root_joints[0]]) != _FREE:
        out.append(f"trunk {s.body(trunk)!r} must carry exactly one joint, a free joint; has {len(root_joints)}")
    for j in np.flatnonzero(s.robot_jnt):
        if m.jnt_bodyid[j] != trunk and int(m.jnt_type[j]) != _HINGE:
            out.append(f"robot joint {s.joint(j)!r} is not a hinge (type {int(m.jnt_type[j])})")
    for b in np.flatnonzero(s.robot_body):
        if m.body_mocapid[b] >= 0:
            out.append(f"robot body {s.body(b)!r} is a mocap body")
    for b in np.flatnonzero(m.body_gravcomp != 0):  # anywhere: a floating crutch needs it as much as the robot
        out.append(f"body {s.body(b)!r} has gravcomp {m.body_gravcomp[b]}")
    for j in np.flatnonzero(m.jnt_actgravcomp != 0):
        out.append(f"joint {s.joint(j)!r} has actuator gravity compensation (actuatorgravcomp)")
    return out


def _dof_slice(m, j: int) -> slice:
    a = int(m.jnt_dofadr[j])
    return slice(a, a + {_FREE: 6, _BALL: 3}.get(int(m.jnt_type[j]), 1))


def _constraints(s: _Scan) -> list[str]:
    m, out = s.m, []
    for e in range(m.neq):
        t = int(m.eq_type[e])
        o1, o2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        if t in (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD)):
            if int(m.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE):
                bodies = [m.site_bodyid[o] if o >= 0 else 0 for o in (o1, o2)]
            else:
                bodies = [max(o, 0) for o in (o1, o2)]
            touches = any(s.robot_body[b] for b in bodies)
        elif t == int(mujoco.mjtEq.mjEQ_JOINT):
            touches = any(o >= 0 and s.robot_jnt[o] for o in (o1, o2))
        else:
            touches = True  # tendon / flex / distance constraints: treat any as suspect
        if touches:
            out.append(f"equality constraint {s.name(mujoco.mjtObj.mjOBJ_EQUALITY, e)!r} (type {t}) acts on the robot")
    for t in range(m.ntendon):  # a spatial tendon from a world site is a rope; a fixed one couples joints
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        for w in range(adr, adr + num):
            wt, obj = int(m.wrap_type[w]), int(m.wrap_objid[w])
            on_robot = (wt == int(mujoco.mjtWrap.mjWRAP_JOINT) and s.robot_jnt[obj]) or \
                (wt == int(mujoco.mjtWrap.mjWRAP_SITE) and s.robot_body[m.site_bodyid[obj]]) or \
                (wt in _GEOM_WRAPS and s.robot_geom[obj])  # a sling round a robot geom
            if on_robot:
                out.append(f"tendon {s.name(mujoco.mjtObj.mjOBJ_TENDON, t)!r} acts on the robot")
                break
    if m.nflex:
        out.append(f"the model has {m.nflex} flex object(s): a soft body can carry the robot")
    if m.nplugin:
        out.append(f"the model has {m.nplugin} engine plugin(s): a plugin can apply forces")
    return out


def _actuators(s: _Scan) -> list[str]:
    m, out = s.m, []
    for a in range(m.nu):
        an = s.name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        trn, tid = int(m.actuator_trntype[a]), int(m.actuator_trnid[a, 0])
        if trn not in _JOINT_TRN:  # body (adhesion, the world body's too), site, tendon, slider-crank
            out.append(f"actuator {an!r} has transmission type {trn}: only joint servos on the robot's hinges may act")
            continue
        if not s.robot_jnt[tid]:
            out.append(f"actuator {an!r} drives joint {s.joint(tid)!r}, which is not the robot's")
            continue
        if int(m.jnt_type[tid]) != _HINGE:
            kind = "free" if int(m.jnt_type[tid]) == _FREE else "ball"
            out.append(f"actuator {an!r} drives the {kind} joint {s.joint(tid)!r}")
            continue
        if not m.actuator_forcelimited[a]:
            out.append(f"actuator {an!r} is not force-limited")
        else:
            torque = abs(m.actuator_gear[a, 0]) * np.max(np.abs(m.actuator_forcerange[a]))
            if torque > MAX_ACTUATED_TORQUE_NM:
                out.append(f"actuator {an!r} reaches {torque:g} Nm (|gear| x force limit), over {MAX_ACTUATED_TORQUE_NM:g}")
        if not m.actuator_ctrllimited[a]:
            out.append(f"actuator {an!r} is not ctrl-limited")
        if _USER[0] == int(m.actuator_gaintype[a]) or _USER[1] == int(m.actuator_biastype[a]) or \
                _USER[2] == int(m.actuator_dyntype[a]):
            out.append(f"actuator {an!r} has a user-defined gain, bias or dynamics (a callback decides its force)")
    return out


def _passive_joints(s: _Scan) -> list[str]:
    m, out = s.m, []
    act_damping = np.zeros(m.njnt)  # an actuator's own damping is passive too (no force limit bounds it)
    act_armature = np.zeros(m.njnt)
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) in _JOINT_TRN:
            j, g2 = int(m.actuator_trnid[a, 0]), m.actuator_gear[a, 0] ** 2
            act_damping[j] += m.actuator_damping[a] * g2
            act_armature[j] += m.actuator_armature[a] * g2
            if np.any(m.actuator_dampingpoly[a] != 0):
                out.append(f"actuator {s.name(mujoco.mjtObj.mjOBJ_ACTUATOR, a)!r} has polynomial damping")
    for j in np.flatnonzero(s.robot_jnt):
        jn, dofs, free = s.joint(j), _dof_slice(m, j), int(m.jnt_type[j]) == _FREE
        cap = 0.0 if free else 1.0  # the free joint gets nothing at all
        damping = float(np.max(m.dof_damping[dofs])) + act_damping[j]
        if damping > cap * MAX_JOINT_DAMPING_NMS_PER_RAD:
            out.append(f"joint {jn!r} has passive damping {damping:g} Nms/rad, over {cap * MAX_JOINT_DAMPING_NMS_PER_RAD:g}")
        if np.any(m.dof_dampingpoly[dofs] != 0) or np.any(m.jnt_stiffnesspoly[j] != 0):
            out.append(f"joint {jn!r} has polynomial damping or stiffness")
        if abs(m.jnt_stiffness[j]) > MAX_JOINT_STIFFNESS_NM_PER_RAD:
            out.append(f"joint {jn!r} has stiffness {m.jnt_stiffness[j]:g} Nm/rad, over {MAX_JOINT_STIFFNESS_NM_PER_RAD:g}")
        frictionloss = float(np.max(m.dof_frictionloss[dofs]))
        if frictionloss > cap * MAX_JOINT_FRICTIONLOSS_NM:
            out.append(f"joint {jn!r} has frictionloss {frictionloss:g} Nm, over {cap * MAX_JOINT_FRICTIONLOSS_NM:g}")
        armature = float(np.max(m.dof_armature[dofs])) + act_armature[j]
        if armature > cap * MAX_ARMATURE_KGM2:
            out.append(f"joint {jn!r} has armature {armature:g} kg m^2, over {cap * MAX_ARMATURE_KGM2:g}")
        if not free:
            lo, hi = m.jnt_range[j]
            if not m.jnt_limited[j] or hi - lo < MIN_JOINT_RANGE_RAD:
                out.append(f"joint {jn!r} has range [{lo:g}, {hi:g}] rad (limited {bool(m.jnt_limited[j])}): "
                           f"at least {MIN_JOINT_RANGE_RAD:g} rad, limited")
            if not _is_default(m.jnt_solref[j], m.jnt_solimp[j]) or m.jnt_margin[j] != 0:
                out.append(f"joint {jn!r} has non-default limit solref/solimp/margin")
        if not all(_is_default(m.dof_solref[d], m.dof_solimp[d]) for d in range(dofs.start, dofs.stop)):
            out.append(f"joint {jn!r} has non-default friction-loss solref/solimp")
    return out


def _is_default(solref, solimp) -> bool:
    return np.array_equal(solref, DEFAULT_SOLREF) and np.array_equal(solimp, DEFAULT_SOLIMP)


def _contacts(s: _Scan) -> list[str]:
    m, out = s.m, []
    for p in range(m.npair):
        out.append(f"explicit contact pair {s.name(mujoco.mjtObj.mjOBJ_PAIR, p)!r} "
                   f"({s.geom(m.pair_geom1[p])!r}, {s.geom(m.pair_geom2[p])!r}): pairs override geom contact settings")
    for g in np.flatnonzero(m.geom_adhesion != 0):
        out.append(f"geom {s.geom(g)!r} has adhesion {m.geom_adhesion[g]:g}")
    for g in np.flatnonzero(np.any(m.geom_surfacevel != 0, axis=1)):
        out.append(f"geom {s.geom(g)!r} has a surface velocity (a conveyor)")
    if s.floor < 0:
        out.append("no geom named 'floor'")
    # vectorised over the geoms that can touch the robot: a furnished scene has hundreds
    cand = s.robot_collider | s.touches_robot
    slide, torsion, roll = m.geom_friction.T
    own = s.robot_collider.copy()  # the robot's geoms and the floor
    if s.floor >= 0:
        own[s.floor] = True
    checks = (
        (~((SLIDING_FRICTION_RANGE[0] <= slide) & (slide <= SLIDING_FRICTION_RANGE[1])),
         lambda g: f"has sliding friction {slide[g]:g}, outside {SLIDING_FRICTION_RANGE}"),
        ((torsion > MAX_TORSIONAL_FRICTION) | (roll > MAX_ROLLING_FRICTION),
         lambda g: f"has torsional/rolling friction {torsion[g]:g}/{roll[g]:g}, over "
                   f"{MAX_TORSIONAL_FRICTION:g}/{MAX_ROLLING_FRICTION:g}"),
        (own & (m.geom_condim != ROBOT_FLOOR_CONDIM),
         lambda g: f"has condim {m.geom_condim[g]}, not {ROBOT_FLOOR_CONDIM}"),
        (~own & ~np.isin(m.geom_condim, OTHER_CONDIMS),
         lambda g: f"has condim {m.geom_condim[g]}, not one of {OTHER_CONDIMS}"),
        ((m.geom_margin != 0) | (m.geom_gap != 0),
         lambda g: f"has margin/gap {m.geom_margin[g]:g}/{m.geom_gap[g]:g}, not 0"),
        (np.any(m.geom_solref != DEFAULT_SOLREF, axis=1) | np.any(m.geom_solimp != DEFAULT_SOLIMP, axis=1),
         lambda g: f"has solref {m.geom_solref[g].tolist()} / solimp {m.geom_solimp[g].tolist()}, not MuJoCo's defaults"),
    )
    for bad, say in checks:
        for g in np.flatnonzero(cand & bad):
            out.append(f"geom {s.geom(g)!r} {say(g)}")
    return out


def _options(s: _Scan) -> list[str]:
    o, out, ref = s.m.opt, [], mujoco.MjOption()
    if abs(o.timestep - PHYSICS_TIMESTEP_S) > TIMESTEP_TOLERANCE_S:
        out.append(f"timestep is {o.timestep:g} s, not {PHYSICS_TIMESTEP_S:g} s")
    if int(o.integrator) not in ALLOWED_INTEGRATORS:
        out.append(f"integrator is {mujoco.mjtIntegrator(o.integrator).name}, not Euler or implicitfast")
    if o.disableflags != ref.disableflags:  # gravity, contact, limits, clamped ctrl, ... all on
        off = _flag_names(mujoco.mjtDisableBit, o.disableflags)
        out.append(f"disableflags is {o.disableflags} ({', '.join(off)}), not MuJoCo's default {ref.disableflags}")
    if o.enableflags != ref.enableflags:  # mjENBL_OVERRIDE replaces every contact's margin, solref and friction
        on = _flag_names(mujoco.mjtEnableBit, o.enableflags)
        out.append(f"enableflags is {o.enableflags} ({', '.join(on)}), not MuJoCo's default {ref.enableflags}")
    if o.disableactuator != ref.disableactuator:
        out.append(f"disableactuator is {o.disableactuator}, not {ref.disableactuator}")
    for field in ("impratio", "noslip_iterations"):  # both make friction grip harder than the geoms say
        if getattr(o, field) != getattr(ref, field):
            out.append(f"option {field} is {getattr(o, field)}, not MuJoCo's default {getattr(ref, field)}")
    if not np.allclose(o.gravity, GRAVITY_M_S2):
        out.append(f"gravity is {o.gravity.tolist()}, not {list(GRAVITY_M_S2)}")
    if np.any(o.wind != 0):
        out.append(f"option wind is {o.wind.tolist()}")
    if o.density != 0 or o.viscosity != 0:
        out.append(f"option density/viscosity are {o.density}/{o.viscosity} (fluid forces)")
    return out


def _flag_names(enum, flags: int) -> list[str]:
    return [n for n, v in enum.__members__.items() if not n.startswith(("mjNDISABLE", "mjNENABLE")) and flags & int(v)]


def _body_ranges(s: _Scan) -> list[str]:
    m, out, trunk = s.m, [], s.trunk
    centre, half = _local_boxes(m)
    total = float(np.sum(m.body_mass[s.robot_body]))
    if not ROBOT_MASS_RANGE_KG[0] <= total <= ROBOT_MASS_RANGE_KG[1]:
        out.append(f"robot mass is {total:g} kg, outside {ROBOT_MASS_RANGE_KG} kg")
    for b in np.flatnonzero(s.robot_body):
        if np.max(m.body_inertia[b]) > MAX_BODY_INERTIA_KGM2:
            out.append(f"robot body {s.body(b)!r} has inertia {m.body_inertia[b].tolist()} kg m^2, "
                       f"over {MAX_BODY_INERTIA_KGM2:g}")
    for g in np.flatnonzero(s.robot_collider):
        if int(m.geom_type[g]) in (_PLANE, _HFIELD):
            out.append(f"robot geom {s.geom(g)!r} is a plane or height field")
        elif m.geom_bodyid[g] not in s.foot_bodies:
            radius = float(np.linalg.norm(half[g]))
            if radius > MAX_ROBOT_GEOM_RADIUS_M:
                out.append(f"robot geom {s.geom(g)!r} has bounding radius {radius:.3g} m, over {MAX_ROBOT_GEOM_RADIUS_M:g}")
    for side, fb in zip(s.handle.foot_bodies, s.foot_bodies):
        if fb < 0:
            out.append(f"foot body of the {side} side is not in the model")
            continue
        foot_mass = _subtree_mass(m, fb)
        if foot_mass > MAX_FOOT_MASS_KG:
            out.append(f"foot {s.body(fb)!r} weighs {foot_mass:g} kg, over {MAX_FOOT_MASS_KG:g}")
        extent = np.sort(_collision_extent_in_body(m, fb, s.robot_collider, centre, half))[::-1]
        if extent[0] > MAX_FOOT_LENGTH_M or extent[1] > MAX_FOOT_WIDTH_M:
            out.append(f"foot {s.body(fb)!r} spans {extent[0]:.3g} x {extent[1]:.3g} m, over "
                       f"{MAX_FOOT_LENGTH_M:g} x {MAX_FOOT_WIDTH_M:g}")
    children = np.flatnonzero((m.body_parentid == trunk) & s.robot_body)
    leg_roots = [b for b in children if any(_is_ancestor(m, b, fb) for fb in s.foot_bodies if fb >= 0)]
    if leg_roots:
        legs = float(sum(_subtree_mass(m, b) for b in leg_roots))
        if legs > MAX_LEG_MASS_FRACTION * total:
            out.append(f"the legs weigh {legs:g} kg, over {MAX_LEG_MASS_FRACTION:.0%} of the robot's {total:g} kg")
        hips_z = float(np.mean(m.body_pos[leg_roots, 2]))
        com_above = float(m.body_ipos[trunk, 2]) - hips_z  # the trunk frame is upright at attach
        if not TRUNK_COM_ABOVE_HIPS_M[0] <= com_above <= TRUNK_COM_ABOVE_HIPS_M[1]:
            out.append(f"trunk {s.body(trunk)!r} has its centre of mass {com_above:.3g} m above the hips, "
                       f"outside {TRUNK_COM_ABOVE_HIPS_M} m")
    return out


def _is_ancestor(m, a: int, b: int) -> bool:
    while b > 0:
        if b == a:
            return True
        b = m.body_parentid[b]
    return False


def _subtree_mass(m, body: int) -> float:
    return float(sum(m.body_mass[b] for b in range(body, m.nbody) if _is_ancestor(m, body, b)))


def _local_boxes(m) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half size), each (ngeom, 3) m, of a box round each geom in its own frame, from geom_size
    for primitives (an edited MjModel keeps its compile-time geom_aabb and geom_rbound) and from
    geom_aabb for meshes and height fields."""
    size, t = m.geom_size, m.geom_type
    half = m.geom_aabb[:, 3:].copy()
    centre = m.geom_aabb[:, :3].copy()
    prim = np.isin(t, list(_PRIMITIVE_HALF))
    centre[prim] = 0.0
    for gt, fn in _PRIMITIVE_HALF.items():
        sel = t == gt
        if sel.any():
            half[sel] = fn(size[sel])
    return centre, half


_PRIMITIVE_HALF = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): lambda s: np.repeat(s[:, :1], 3, axis=1),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): lambda s: np.stack([s[:, 0], s[:, 0], s[:, 1] + s[:, 0]], axis=1),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): lambda s: np.stack([s[:, 0], s[:, 0], s[:, 1]], axis=1),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): lambda s: s.copy(),
    int(mujoco.mjtGeom.mjGEOM_BOX): lambda s: s.copy(),
}


def _collision_extent_in_body(m, body: int, colliders: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Size (3,) m of the box in the body frame that holds the collision geoms of `body`."""
    pts = []
    for g in np.flatnonzero((m.geom_bodyid == body) & colliders):
        c, h = centre[g], half[g]
        corners = c + h * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        pts.append(m.geom_pos[g] + corners @ R.reshape(3, 3).T)
    if not pts:
        return np.zeros(3)
    pts = np.concatenate(pts)
    return pts.max(axis=0) - pts.min(axis=0)


def _surroundings(s: _Scan) -> list[str]:
    """Invisible collidable geoms anywhere; static geoms against the robot and moving bodies near it at the
    start pose (the model's qpos0, where attach_to put the robot)."""
    m, out = s.m, []
    rgba_alpha = m.geom_rgba[:, 3].copy()
    textured = m.geom_matid >= 0  # a geom with a material is drawn in the material's colour
    rgba_alpha[textured] = m.mat_rgba[m.geom_matid[textured], 3]
    for g in np.flatnonzero(s.touches_robot & ((rgba_alpha == 0) | (m.geom_group >= HIDDEN_GEOM_GROUP_MIN))):
        out.append(f"geom {s.geom(g)!r} can touch the robot but is invisible (alpha 0 or hidden group {m.geom_group[g]})")
    for g in np.flatnonzero(s.touches_robot & (m.geom_type == _PLANE)):
        if g != s.floor:
            out.append(f"geom {s.geom(g)!r} is a second plane besides the floor")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    centre, half = _local_boxes(m)
    lo_r, hi_r = _world_aabbs(d, np.flatnonzero(s.robot_collider), centre, half)
    if not len(lo_r):
        return out
    lo_r, hi_r = lo_r.min(axis=0), hi_r.max(axis=0)  # one box round the whole standing robot
    body_moves = (m.body_mocapid >= 0) | (m.body_weldid != 0)  # mocap, or jointed (not welded to the world)
    others = np.flatnonzero(s.touches_robot & (m.geom_type != _PLANE))
    lo_o, hi_o = _world_aabbs(d, others, centre, half)
    gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo_r - hi_o, lo_o - hi_r)), axis=1)
    for g, dist in zip(others, gap):
        moving = bool(body_moves[m.geom_bodyid[g]])
        if dist <= (MOVING_CLEARANCE_M if moving else STATIC_CLEARANCE_M):
            what = "moving (mocap or jointed)" if moving else "static"
            out.append(f"{what} geom {s.geom(g)!r} of body {s.body(m.geom_bodyid[g])!r} is {dist:.3g} m from the "
                       "robot at the start")
    return out


def _world_aabbs(d, geoms: np.ndarray, centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-frame axis-aligned boxes (lo, hi), each (N, 3) m, of the given geoms at the state in d."""
    R = d.geom_xmat[geoms].reshape(-1, 3, 3)
    c = d.geom_xpos[geoms] + np.einsum("nij,nj->ni", R, centre[geoms])
    h = np.einsum("nij,nj->ni", np.abs(R), half[geoms])
    return c - h, c + h


class SupportViolation(ValueError):
    """A model the scan refused; `violations` holds its lines, str() is one line per violation."""

    def __init__(self, violations: list[str]) -> None:
        self.violations = list(violations)
        super().__init__(f"the support scan refused the model, {len(self.violations)} violation(s) follow\n"
                         + "\n".join(self.violations))
