"""The hsb humanoid: a 1.75 m, ~67 kg biped built in code with MjSpec.

Kinematic layout (chosen so that the leg has a closed-form inverse kinematics, see walker/ik.py):
hip yaw (z), hip roll (x), hip pitch (y) axes meet at the hip centre; knee pitch (y); ankle pitch (y)
and ankle roll (x) axes meet at the ankle point. With every joint at zero the leg is straight and
vertical. The trunk (pelvis, torso and rigid arms) is one body carrying a free joint; the neck has yaw
then pitch and carries the head. Actuators are position servos on internal joints only.

Units: metres, kilograms, radians, newton metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

# Geometry (metres). Heights are for the zero (straight-leg) pose.
THIGH_M = 0.40  # hip centre to knee axis
SHANK_M = 0.40  # knee axis to ankle point
ANKLE_HEIGHT_M = 0.07  # ankle point above the sole
HIP_HALF_WIDTH_M = 0.09  # hip centre lateral offset from the pelvis origin
HIP_DROP_M = 0.08  # hip centre below the pelvis origin
FOOT_HALF_SIZE_M = (0.12, 0.055, 0.02)  # box half sizes: 0.24 x 0.11 x 0.04 m
FOOT_X_OFFSET_M = 0.025  # foot box centre ahead of the ankle point
NECK_HEIGHT_M = 0.58  # neck yaw axis above the pelvis origin
HEAD_CENTRE_M = (0.0, 0.0, 0.12)  # head body origin above the neck pitch axis... see _add_head
EYE_OFFSET_M = (0.09, 0.0, 0.02)  # centre between the eyes in the head frame (+x forward)
STAND_PELVIS_Z_M = ANKLE_HEIGHT_M + THIGH_M + SHANK_M + HIP_DROP_M  # 0.95 m with straight legs
WALK_PELVIS_Z_M = 0.90  # trunk height standing and walking (knees bent, the IK's nominal height)

LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
NECK_JOINTS = ("neck_yaw", "neck_pitch")
SIDES = ("left", "right")

# Servo settings. Stiff leg servos mattered (FACTS.md: kp ~8000). The servo's velocity term is the
# position actuator's kv, so the actuator's force limit bounds the whole servo torque kp*err - kv*qdot
# (it used to be joint damping of 60 Nms/rad, outside every force limit: 300-500 Nm peaks on a knee).
# The integrator is implicitfast (set by attach_to): it treats kv implicitly, as Euler did the joint damping.
_LEG_KP = 20000.0  # Nm/rad; 8000 let the hip and ankle roll sag ~1 deg under load and the walk diverged sideways
# Passive joint damping of a geared joint's own friction (a few Nms/rad on real humanoids); the same on
# every robot joint. No joint stiffness, no friction loss.
PASSIVE_DAMPING_NMS = 1.0
_JOINT_SPEC = {
    # name: (axis, range rad, force limit Nm, servo kv Nms/rad, armature kg m^2)
    "hip_yaw": ((0, 0, 1), (-0.8, 0.8), 200.0, 60.0, 0.1),
    "hip_roll": ((1, 0, 0), (-0.6, 0.6), 400.0, 60.0, 0.1),
    "hip_pitch": ((0, 1, 0), (-1.8, 0.9), 400.0, 60.0, 0.1),
    "knee": ((0, 1, 0), (-0.05, 2.4), 400.0, 60.0, 0.1),
    "ankle_pitch": ((0, 1, 0), (-1.0, 1.0), 200.0, 40.0, 0.1),
    "ankle_roll": ((1, 0, 0), (-0.6, 0.6), 200.0, 40.0, 0.1),
}
_NECK_SPEC = {
    # name: (axis, range rad, force limit Nm, servo kv Nms/rad, armature kg m^2, servo kp Nm/rad)
    "neck_yaw": ((0, 0, 1), (-1.6, 1.6), 40.0, 4.0, 0.02, 300.0),
    "neck_pitch": ((0, 1, 0), (-0.8, 0.8), 40.0, 4.0, 0.02, 300.0),
}
# implicitfast: implicit in the actuators' velocity gains. Euler takes kv explicitly; it still walked 30 s
# of random commands in each gait (dt * kv / armature = 0.67 at the ankles, below its limit of 2), but
# implicitfast keeps the velocity term stable whatever the joint's inertia.
INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

# Contact bits: robot geoms collide with the scene (bit 0) but not with each other.
_ROBOT_CONTYPE = 2
_ROBOT_CONAFFINITY = 1

ROBOT_PREFIX = "robot/"


@dataclass(frozen=True)
class RobotHandle:
    """Plain names of the attached robot's parts, resolved by name after compile."""

    prefix: str
    head_body: str
    head_mount_pos: tuple[float, float, float]
    trunk_body: str
    foot_geoms: tuple[str, ...]
    standing_height_m: float
    root_joint: str
    leg_joints: dict  # side -> tuple of 6 full joint names in LEG_JOINTS order
    neck_joints: tuple[str, ...]
    actuators: tuple[str, ...]  # full actuator names in the order the walker writes ctrl
    foot_bodies: dict  # side -> full body name of the foot


def _box(body: mujoco.MjsBody, name: str, half, pos, mass: float, rgba) -> mujoco.MjsGeom:
    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(pos), mass=mass)
    g.rgba = list(rgba)
    g.contype = _ROBOT_CONTYPE
    g.conaffinity = _ROBOT_CONAFFINITY
    return g


def _capsule(body, name, fromto, radius, mass, rgba) -> mujoco.MjsGeom:
    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=list(fromto), mass=mass)
    g.size = [radius, 0, 0]
    g.rgba = list(rgba)
    g.contype = _ROBOT_CONTYPE
    g.conaffinity = _ROBOT_CONAFFINITY
    return g


class RobotModel:
    """The hsb humanoid. `version` changes whenever the model or the walking controller changes."""

    name = "hsb_humanoid"
    version = "0.3.1"  # 0.3.1: per-gait command ranges; aggressive foot_flat_gain 0.9

    def build_spec(self) -> mujoco.MjSpec:
        """The robot alone: root body 'trunk' with a free joint, standing on z = 0 with straight legs."""
        spec = mujoco.MjSpec()
        spec.modelname = self.name
        spec.option.timestep = 1.0 / 600.0
        spec.option.integrator = INTEGRATOR
        spec.compiler.degree = False  # every angle here is in radians
        skin, cloth, dark = (0.85, 0.7, 0.6, 1), (0.2, 0.35, 0.6, 1), (0.15, 0.15, 0.15, 1)

        trunk = spec.worldbody.add_body(name="trunk", pos=[0, 0, STAND_PELVIS_Z_M])
        trunk.add_freejoint(name="root")
        _box(trunk, "pelvis", (0.10, 0.14, 0.07), (0, 0, 0), 12.0, cloth)
        _box(trunk, "torso", (0.11, 0.16, 0.22), (0, 0, 0.30), 25.0, cloth)
        for side, s in (("left", 1), ("right", -1)):
            _capsule(trunk, f"{side}_arm", (0, s * 0.21, 0.46, 0, s * 0.22, 0.0), 0.04, 3.0, skin)
        trunk.add_site(name="imu_trunk", pos=[0, 0, 0.3])

        neck = trunk.add_body(name="neck", pos=[0, 0, NECK_HEIGHT_M])
        self._joint(neck, "neck_yaw", _NECK_SPEC["neck_yaw"])
        _capsule(neck, "neck_link", (0, 0, 0, 0, 0, 0.06), 0.04, 1.0, skin)
        head = neck.add_body(name="head", pos=[0, 0, 0.08])
        self._joint(head, "neck_pitch", _NECK_SPEC["neck_pitch"])
        g = head.add_geom(name="head_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], pos=[0, 0, 0.06],
                          mass=5.0)
        g.rgba = list(skin)
        g.contype, g.conaffinity = _ROBOT_CONTYPE, _ROBOT_CONAFFINITY
        head.add_site(name="eyes", pos=list(EYE_OFFSET_M))

        for side, s in (("left", 1), ("right", -1)):
            parent = trunk
            hip = parent.add_body(name=f"{side}_hip", pos=[0, s * HIP_HALF_WIDTH_M, -HIP_DROP_M])
            self._joint(hip, f"{side}_hip_yaw", _JOINT_SPEC["hip_yaw"])
            hip.add_geom(name=f"{side}_hip_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0],
                         mass=0.3, contype=0, conaffinity=0, rgba=list(dark))
            hip2 = hip.add_body(name=f"{side}_hip2", pos=[0, 0, 0])
            self._joint(hip2, f"{side}_hip_roll", _JOINT_SPEC["hip_roll"])
            hip2.add_geom(name=f"{side}_hip2_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.04, 0, 0],
                          mass=0.3, contype=0, conaffinity=0, rgba=list(dark))
            thigh = hip2.add_body(name=f"{side}_thigh", pos=[0, 0, 0])
            self._joint(thigh, f"{side}_hip_pitch", _JOINT_SPEC["hip_pitch"])
            _capsule(thigh, f"{side}_thigh_geom", (0, 0, -0.05, 0, 0, -THIGH_M + 0.05), 0.065, 5.0, cloth)
            shank = thigh.add_body(name=f"{side}_shank", pos=[0, 0, -THIGH_M])
            self._joint(shank, f"{side}_knee", _JOINT_SPEC["knee"])
            _capsule(shank, f"{side}_shank_geom", (0, 0, -0.04, 0, 0, -SHANK_M + 0.06), 0.05, 2.5, cloth)
            ankle = shank.add_body(name=f"{side}_ankle", pos=[0, 0, -SHANK_M])
            self._joint(ankle, f"{side}_ankle_pitch", _JOINT_SPEC["ankle_pitch"])
            ankle.add_geom(name=f"{side}_ankle_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.03, 0, 0],
                           mass=0.2, contype=0, conaffinity=0, rgba=list(dark))
            foot = ankle.add_body(name=f"{side}_foot", pos=[0, 0, 0])
            self._joint(foot, f"{side}_ankle_roll", _JOINT_SPEC["ankle_roll"])
            hx, hy, hz = FOOT_HALF_SIZE_M
            _box(foot, f"{side}_foot_geom", (hx, hy, hz), (FOOT_X_OFFSET_M, 0, -ANKLE_HEIGHT_M + hz), 0.9, dark)
            foot.add_site(name=f"{side}_sole", pos=[0, 0, -ANKLE_HEIGHT_M])

        for side in SIDES:
            for j in LEG_JOINTS:
                axis, rng, flim, kv, _ = _JOINT_SPEC[j]
                self._servo(spec, f"{side}_{j}", _LEG_KP, kv, rng, flim)
        for j in NECK_JOINTS:
            axis, rng, flim, kv, _, kp = _NECK_SPEC[j]
            self._servo(spec, j, kp, kv, rng, flim)
        return spec

    @staticmethod
    def _joint(body, name, prm) -> None:
        axis, rng, _flim, _kv, armature = prm[:5]
        j = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis))
        j.range = list(rng)
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = [PASSIVE_DAMPING_NMS, 0.0, 0.0]  # mujoco 4: linear term first, then polynomial terms
        j.stiffness = [0.0, 0.0, 0.0]
        j.frictionloss = 0.0
        j.armature = armature

    @staticmethod
    def _servo(spec, joint, kp, kv, rng, flim) -> None:
        """Position servo: force = clamp(kp * (ctrl - q) - kv * qdot, +-flim) N m (gear 1)."""
        a = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=kp, kv=kv)
        a.ctrlrange = list(rng)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-flim, flim]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    def handle(self, prefix: str) -> RobotHandle:
        """Names of the parts once the robot is attached with `prefix` (no compile needed)."""
        p = prefix
        acts = tuple(p + f"{s}_{j}" for s in SIDES for j in LEG_JOINTS) + tuple(p + j for j in NECK_JOINTS)
        return RobotHandle(
            prefix=p,
            head_body=p + "head",
            head_mount_pos=tuple(float(v) for v in EYE_OFFSET_M),
            trunk_body=p + "trunk",
            foot_geoms=tuple(p + f"{s}_foot_geom" for s in SIDES),
            standing_height_m=float(WALK_PELVIS_Z_M),
            root_joint=p + "root",
            leg_joints={s: tuple(p + f"{s}_{j}" for j in LEG_JOINTS) for s in SIDES},
            neck_joints=tuple(p + j for j in NECK_JOINTS),
            actuators=acts,
            foot_bodies={s: p + f"{s}_foot" for s in SIDES},
        )

    def attach_to(self, scene_spec: mujoco.MjSpec, x: float, y: float, yaw: float,
                  prefix: str = ROBOT_PREFIX) -> RobotHandle:
        """Add the robot into `scene_spec` standing at (x, y) m facing `yaw` rad (about world z).

        Also sets the scene's integrator to INTEGRATOR: the servos' velocity gains need it.
        """
        scene_spec.option.integrator = INTEGRATOR
        child = self.build_spec()
        frame = scene_spec.worldbody.add_frame(pos=[float(x), float(y), 0.0],
                                               quat=[float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))])
        scene_spec.attach(child, prefix=prefix, frame=frame)
        return self.handle(prefix)
