"""The walking controller: footsteps -> ZMP preview -> leg IK -> position servo targets.

Runs its heavy part at CONTROL_RATE_HZ (100 Hz) and, on the physics steps in between, ramps the servo
targets linearly towards the next tick's (holding them for a whole tick gave accelerometer spikes).
It only ever writes data.ctrl; the only qpos write is reset().

Loop of one control tick (all in the world frame, SI units):
1. read the measured trunk orientation, CoM and feet;
2. rate-limit the command (speed changes while turning were the prototype's falls);
3. step timing: at each touchdown the plan is re-anchored to the feet as measured;
4. reference ZMP over the next 1.6 s from the planned footsteps, minus the swing leg's own share of the
   ZMP (the LIPM leaves it out); one preview-control step moves the planned CoM; the swing-foot target is
   shifted by the capture-point error (measured minus planned divergent component of motion);
5. pelvis from the planned CoM; both legs by closed-form IK from a pelvis orientation that takes in
   most of the measured trunk tilt (so the feet stay flat on the floor instead of tipping with the
   trunk); neck by gaze stabilization plus the look-around sweep.

What mattered (measured on random-command soaks, see scripts/soak_walk.py): leg servos of 20000 Nm/rad
(8000 sagged and the walk diverged sideways), the swing-leg ZMP term (without it: falls at 0.5 m/s),
a 1 s double support to start from standing, preview gains whose tail is folded into the last sample
(preview.py: truncated, the law reacted to the distance from the world origin), the foot-flat IK (the
human gait fell without it), and heading feedback that compares the stance foot with the reference of its
own touchdown (else turns over-ran by 8 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from harness.physics import GRAVITY_MPS2 as G, PHYSICS_RATE_HZ  # defined once, for the harness too
from robots import humanoid as H
from robots.walker.command_range import COMMAND_RANGES, CommandRange
from robots.walker.footsteps import LEFT, RIGHT, foot_from_body, plan_steps, wrap
from robots.walker.ik import leg_ik, rot_x, rot_y, rot_z
from robots.walker.preview import preview_gains, preview_step

CONTROL_RATE_HZ = 100.0
SUBSTEPS = int(round(PHYSICS_RATE_HZ / CONTROL_RATE_HZ))


@dataclass(frozen=True)
class GaitProfile:
    """Timing and shape of one gait. Times in s, lengths in m, rates per s."""

    t_single: float = 0.35  # single support
    t_double: float = 0.10  # double support
    step_height: float = 0.05
    pelvis_z: float = H.WALK_PELVIS_Z_M  # nominal pelvis height
    bob_amp: float = 0.0  # pelvis height modulation amplitude (0 = constant height)
    half_width: float = 0.10  # lateral distance of each foot from the body centre line
    acc_v: float = 0.4  # command rate limits: m/s^2 for vx, vy
    acc_w: float = 0.8  # rad/s^2
    look_around_dps: float = 0.0  # default sweep speed
    # Share of the measured trunk roll/pitch that the leg IK takes as the pelvis orientation: the feet
    # are then commanded (nearly) flat on the floor when the trunk rolls instead of tipping onto an edge
    # with it, and the trunk attitude turns compliant. Without it the human and aggressive gaits fell
    # within 20-90 s of random commands, and the steady gait stood its trunk stiffer (tilt < 2 deg) but
    # shook the head twice as hard (vertical acceleration p95 0.33 g against 0.18 g). 1.0 leaves no
    # attitude stiffness and diverges at once.
    foot_flat_gain: float = 0.8


GAITS: dict[str, GaitProfile] = {
    "steady": GaitProfile(),
    # Body height modulated with the step like a person's (highest at mid-stance), 1.8 Hz steps; a
    # 0.12 s double support fell once in 8 random-command minutes where 0.15 s did not.
    "human": GaitProfile(t_single=0.40, t_double=0.15, bob_amp=0.02, step_height=0.06),
    # Brisker steps (2.4 Hz), twice the command accelerations, and the head sweeping at 90 deg/s. Its IK
    # takes more of the measured trunk tilt (foot_flat_gain 0.9: feet flatter on the floor, the trunk's
    # attitude more compliant): at 0.8, turning at full speed (0.6 m/s with 0.28-0.6 rad/s either way)
    # rolled the trunk outward at ~6 deg/s for 2 s with no motor at its limit until it tipped
    # (full-range seeds 0 and 3 at 115 s and 207 s), and stop-and-go seed 0 fell at 172 s (0.49 m/s and
    # -0.31 rad/s 0.6 s after a stop). Full-range seeds 0-5 x 4 min: 0.7 fell 12 times, 0.8 twice, 0.85
    # and 0.9 never; stop-and-go seeds 0-3 x 3 min: 0.85 once, 0.9 never.
    "aggressive": GaitProfile(t_single=0.32, t_double=0.10, acc_v=0.8, acc_w=1.5, look_around_dps=90.0,
                              foot_flat_gain=0.9),
}

# Step limits in the stance foot's frame. Turning 0.6 rad/s with 0.52 s steps needs 0.31 rad between
# the feet at every step, toe-in included (a 0.175 rad toe-in limit left turns 0.13 rad/s short).
_STEP_LIMITS = dict(min_width_m=0.13, max_width_m=0.36, max_forward_m=0.36, max_backward_m=0.24,
                    max_splay_rad=0.45, max_toe_in_rad=0.35)
_START_DS_S = 1.0  # first double support when starting from standing (0.45-0.6 s tipped it over)
_STOP_DS_S = 0.35  # ZMP back to the middle when stopping
# Once stopped, stand at least this long before stepping off again: restarting while the ZMP was still
# moving to the middle (0.01-0.12 s after the stop) fell about once per 2.5 min of stop-and-go walking.
_MIN_STAND_S = 0.6
_ZMP_FWD_M = 0.02  # reference ZMP ahead of the ankle point (the foot's centre is 2.5 cm ahead)
_ZMP_IN_M = 0.01  # and a little inboard, which trims the sideways sway
_LAND_DEPTH_M = 0.003  # swing foot lands this far into the floor so both feet carry load
_CP_GAIN = 0.3  # capture-point step adjustment
_CP_LIMIT_M = 0.10
_LOOK_AMP_RAD = math.radians(50.0)
_OFFSET_GAIN = 0.0  # low-pass of the measured pelvis-CoM offset per tick (0: keep the standing one)
_SWING_ZMP_GAIN = 0.0032  # s^2: ZMP shift per m/s^2 of swing-foot acceleration (see _zmp_reference)
_HEADING_ERR_MAX = 0.15  # rad of heading error the heading hold keeps (and pays back)
# s: trunk tilt rate subtracted from the tilt the IK takes in, to damp the rocking that the compliant
# attitude allows (human gait: worst tilt over 8 random-command runs 11 -> 8 deg). Sharp limit:
# 0.02 still held, 0.025-0.03 made the loop (10-20 ms of delay) unstable within seconds.
_ATT_DAMP = 0.01
_REPLAN_EVERY = 2  # control ticks between full rebuilds of the reference ZMP
_RAMP_J = np.arange(1, SUBSTEPS + 1, dtype=np.float64)[:, None]  # substep j of a tick's joint-target ramp
_SWING_SPAN = (0.05, 0.85)  # the swing foot moves horizontally from 5 % to 90 % of single support


def _yaw_of(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _rate_limit(x: float, target: float, step: float) -> float:
    return x + min(max(target - x, -step), step)


def _smooth(s: float) -> float:
    """Minimum-jerk 0 -> 1 on s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class Walker:
    """Balance-controlled walking of the hsb humanoid from (vx, vy, yaw_rate) commands."""

    gaits: tuple[str, ...] = tuple(GAITS)

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, handle: H.RobotHandle, gait: str = "steady"):
        if gait not in GAITS:
            raise ValueError(f"unknown gait {gait!r}; valid gaits: {', '.join(GAITS)}")
        if abs(model.opt.timestep - 1.0 / PHYSICS_RATE_HZ) > 1e-12:
            raise ValueError(f"walker needs the physics timestep 1/{PHYSICS_RATE_HZ:g} s, model has "
                             f"{model.opt.timestep:g} s")
        self.model, self.handle = model, handle
        self.gait = GAITS[gait]
        self.command_range: CommandRange = COMMAND_RANGES[gait]  # what set_command clips to
        m = model
        self._trunk = m.body(handle.trunk_body).id
        self._foot_body = [m.body(handle.foot_bodies["left"]).id, m.body(handle.foot_bodies["right"]).id]
        self._act = np.array([m.actuator(n).id for n in handle.actuators])
        # attach() keeps the robot's actuators contiguous: a slice write is cheaper than fancy indexing
        contiguous = np.array_equal(self._act, np.arange(self._act[0], self._act[0] + len(self._act)))
        self._act_slice = slice(int(self._act[0]), int(self._act[-1]) + 1) if contiguous else self._act
        self._root_qadr = m.jnt_qposadr[m.joint(handle.root_joint).id]
        self._root_dof = int(m.jnt_dofadr[m.joint(handle.root_joint).id])
        self._leg_qadr = [np.array([m.jnt_qposadr[m.joint(n).id] for n in handle.leg_joints[s]]) for s in H.SIDES]
        self._neck_qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in handle.neck_joints])
        self._ctrl_lo = m.actuator_ctrlrange[self._act, 0].copy()
        self._ctrl_hi = m.actuator_ctrlrange[self._act, 1].copy()
        self._init_fall_masks(handle)
        q0 = m.qpos0[self._root_qadr:self._root_qadr + 7]
        self._home = (float(q0[0]), float(q0[1]), 2.0 * math.atan2(q0[6], q0[3]))
        self._stand_height = handle.standing_height_m
        self.command_target = (0.0, 0.0, 0.0)
        self.neck_target = (0.0, 0.0)
        self.look_around_dps = self.gait.look_around_dps
        self._scratch = mujoco.MjData(m)
        self._zc = self._standing_com_height()
        self._pg = preview_gains(1.0 / CONTROL_RATE_HZ, self._zc)
        # dt * (1 .. N): the preview's tick offsets (s), made once (the reference adds its phase to them)
        self._preview_dt_steps = (1.0 / CONTROL_RATE_HZ) * np.arange(1, len(self._pg.G_d) + 1)
        self._omega0 = math.sqrt(G / self._zc)
        self._touchdowns: list[float] = []
        self._ready = False

    # ------------------------------------------------------------------ public API
    @property
    def touchdown_times(self) -> list[float]:
        """Sim times (s) of foot touchdowns since the first reset."""
        return list(self._touchdowns)

    @property
    def command_filtered(self) -> tuple[float, float, float]:
        """The rate-limited command the gait is following now (vx m/s, vy m/s, yaw rate rad/s)."""
        return tuple(self._cmd)

    @property
    def standing_height_m(self) -> float:
        return self._stand_height

    def ramp_time_s(self, old: tuple[float, float, float], new: tuple[float, float, float]) -> float:
        """Time (s) the command rate limits take to go from `old` to `new`."""
        g = self.gait
        return max(abs(new[0] - old[0]) / g.acc_v, abs(new[1] - old[1]) / g.acc_v, abs(new[2] - old[2]) / g.acc_w)

    def set_command(self, vx: float, vy: float, yaw_rate: float) -> None:
        """Body-frame walking velocity: vx forward, vy left (m/s), yaw_rate counter-clockwise (rad/s),
        each clipped to this gait's accepted range (`command_range`, from COMMAND_RANGES)."""
        vals = (float(vx), float(vy), float(yaw_rate))
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"walk command must be finite, got {vals}")
        self.command_target = self.command_range.clip(*vals)

    def set_neck_target(self, yaw_rad: float, pitch_rad: float) -> None:
        """Head direction relative to the trunk's walking heading (rad); gaze stabilization holds it."""
        self.neck_target = (float(yaw_rad), float(pitch_rad))

    def set_look_around(self, deg_per_s: float) -> None:
        """Sweep the head left-right at this speed (deg/s, at most 90); 0 = off."""
        if not (0.0 <= deg_per_s <= 90.0):
            raise ValueError(f"look-around speed must be in [0, 90] deg/s, got {deg_per_s}")
        self.look_around_dps = float(deg_per_s)

    def reset(self, data: mujoco.MjData, x: float | None = None, y: float | None = None,
              yaw: float | None = None) -> None:
        """Put the robot in its standing pose at (x, y, yaw) (default: where it was placed), at rest.

        This is the only write to qpos/qvel the walker makes.
        """
        hx, hy, hyaw = self._home
        x = hx if x is None else float(x)
        y = hy if y is None else float(y)
        yaw = hyaw if yaw is None else float(yaw)
        g = self.gait
        body = np.array([x, y, yaw])
        self._feet = [foot_from_body(body, LEFT, g.half_width), foot_from_body(body, RIGHT, g.half_width)]
        self._foot_z = [0.0, 0.0]
        q_legs = self._ik(np.array([x, y, g.pelvis_z]), rot_z(yaw), self._feet, [0.0, 0.0])
        a = self._root_qadr
        data.qpos[a:a + 3] = [x, y, g.pelvis_z]
        data.qpos[a + 3:a + 7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        for s in (LEFT, RIGHT):
            data.qpos[self._leg_qadr[s]] = q_legs[s]
        data.qpos[self._neck_qadr] = 0.0
        data.qvel[self._robot_dofs] = 0.0  # only the robot's: the scene may have moving parts of its own
        mujoco.mj_forward(self.model, data)
        com = data.subtree_com[self._trunk]
        p_pel = data.xpos[self._trunk]
        c, s = math.cos(yaw), math.sin(yaw)
        d = p_pel[:2] - com[:2]
        self._pel_off_body = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        self._com_prev = com[:2].copy()
        self._com_vel = np.zeros(2)
        self._x = np.zeros((3, 2))
        self._x[0] = com[:2]
        self._err = np.zeros(2)
        self._cmd = [0.0, 0.0, 0.0]
        self._heading_ref = yaw
        self._mode = "stand"
        self._stand_t = 10.0  # long since stopping: ZMP held at the middle
        self._stand_from = self._mid_zmp()
        self._stance = RIGHT
        self._phase_t = 0.0
        self._ds_len = g.t_double
        self._zmp_prev = self._mid_zmp()
        self._swing_start = self._feet[LEFT].copy()
        self._swing_target = self._feet[LEFT].copy()
        self._final_step = False
        self._gaze_yaw = yaw
        self._bob_env = 0.0
        self._bob_phase = 0.0
        self._look_phase = 0.0
        self._look_pos = 0.0
        self._look_vel = 0.0
        self._look_dir = 1.0
        self._q_to = self._clip(np.concatenate([q_legs[LEFT], q_legs[RIGHT], [0.0, 0.0]]))
        self._q_from = self._q_to.copy()
        data.ctrl[self._act] = self._q_to
        self._sub = 0
        self._ticks = 0
        self._replan = True
        self._ready = True

    def before_step(self, data: mujoco.MjData) -> None:
        """Called once before every mj_step (600 Hz). Writes data.ctrl only."""
        if not self._ready:
            raise RuntimeError("Walker.reset(data) must be called before before_step()")
        if self._sub == 0:
            self._q_from = self._q_to
            self._q_to = self._tick(data)
            self._dq = (self._q_to - self._q_from) * (1.0 / SUBSTEPS)
            # the tick's SUBSTEPS ramp rows at once: q_from + dq * j, the same float operations per row
            self._q_ramp = self._q_from + self._dq * _RAMP_J
        data.ctrl[self._act_slice] = self._q_ramp[self._sub]
        self._sub += 1
        if self._sub == SUBSTEPS:
            self._sub = 0

    def fallen(self, data: mujoco.MjData) -> bool:
        """True if a non-foot robot geom touches the static scene, the trunk is below 60 % of its standing
        height, or the trunk is tilted more than 45 degrees."""
        return bool(self.fall_reason(data))

    def fall_reason(self, data: mujoco.MjData) -> str:
        """'' when standing; otherwise what makes it a fall."""
        z = data.xpos[self._trunk, 2]
        if z < 0.6 * self._stand_height:
            return f"trunk height {z:.2f} m below 60% of {self._stand_height:.2f} m"
        if data.xmat[self._trunk, 8] < math.cos(math.radians(45.0)):
            return "trunk tilted more than 45 deg"
        n = data.ncon
        if n:
            g = data.contact.geom[:n]
            g1, g2 = g[:, 0], g[:, 1]
            bad = (self._robot_body_geom[g1] & self._scene_geom[g2]) | (self._robot_body_geom[g2] & self._scene_geom[g1])
            if bad.any():
                i = int(np.argmax(bad))
                return (f"contact between {self.model.geom(int(g1[i])).name!r} and "
                        f"{self.model.geom(int(g2[i])).name!r}")
        return ""

    # ------------------------------------------------------------------ setup helpers
    def _init_fall_masks(self, handle: H.RobotHandle) -> None:
        m = self.model
        in_robot = np.zeros(m.nbody, dtype=bool)
        for b in range(m.nbody):
            r = b
            while r != 0 and r != self._trunk:
                r = m.body_parentid[r]
            in_robot[b] = r == self._trunk
        geom_in_robot = in_robot[m.geom_bodyid]
        self._robot_dofs = np.flatnonzero(in_robot[m.dof_bodyid])
        feet = np.zeros(m.ngeom, dtype=bool)
        for n in handle.foot_geoms:
            feet[m.geom(n).id] = True
        self._robot_body_geom = geom_in_robot & ~feet
        # The static scene (world-body geoms: floor, walls, furniture). A moving person who bumps the
        # robot is a collision that the harness counts; it is a fall only if it knocks the robot over.
        self._scene_geom = ~geom_in_robot & (m.geom_bodyid == 0)

    def _standing_com_height(self) -> float:
        """CoM height (m) of the compiled model in the nominal walking pose (not a hand-made guess)."""
        d = self._scratch
        g = self.gait
        body = np.zeros(3)
        feet = [foot_from_body(body, LEFT, g.half_width), foot_from_body(body, RIGHT, g.half_width)]
        q_legs = self._ik(np.array([0.0, 0.0, g.pelvis_z]), np.eye(3), feet, [0.0, 0.0])
        d.qpos[:] = self.model.qpos0
        a = self._root_qadr
        d.qpos[a:a + 7] = [0, 0, g.pelvis_z, 1, 0, 0, 0]
        for s in (LEFT, RIGHT):
            d.qpos[self._leg_qadr[s]] = q_legs[s]
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        return float(d.subtree_com[self._trunk, 2])

    def _clip(self, q: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(q, self._ctrl_lo), self._ctrl_hi)

    # ------------------------------------------------------------------ maths helpers
    def _ik(self, p_pelvis, R_pelvis, feet, foot_z) -> list[np.ndarray]:
        out = []
        for s, sgn in ((LEFT, 1.0), (RIGHT, -1.0)):
            p_hip = p_pelvis + R_pelvis @ np.array([0.0, sgn * H.HIP_HALF_WIDTH_M, -H.HIP_DROP_M])
            f = feet[s]
            p_ankle = np.array([f[0], f[1], foot_z[s] + H.ANKLE_HEIGHT_M])
            out.append(leg_ik(p_hip, R_pelvis, p_ankle, rot_z(f[2]), H.THIGH_M, H.SHANK_M))
        return out

    def _zmp_of(self, foot: np.ndarray, side: int) -> np.ndarray:
        c, s = math.cos(foot[2]), math.sin(foot[2])
        inward = -_ZMP_IN_M if side == LEFT else _ZMP_IN_M
        return np.array([foot[0] + c * _ZMP_FWD_M - s * inward, foot[1] + s * _ZMP_FWD_M + c * inward])

    def _mid_zmp(self) -> np.ndarray:
        return 0.5 * (self._feet[LEFT][:2] + self._feet[RIGHT][:2])

    def _cmd_is_zero(self, cmd) -> bool:
        return abs(cmd[0]) < 0.02 and abs(cmd[1]) < 0.02 and abs(cmd[2]) < 0.03

    def _measured_foot(self, data, side: int) -> np.ndarray:
        b = self._foot_body[side]
        R = data.xmat[b].reshape(3, 3)
        p = data.xpos[b] - R[:, 2] * H.ANKLE_HEIGHT_M
        return np.array([p[0], p[1], _yaw_of(R)])

    # ------------------------------------------------------------------ the control tick
    def _tick(self, data: mujoco.MjData) -> np.ndarray:
        g = self.gait
        dt = 1.0 / CONTROL_RATE_HZ
        t = float(data.time)
        # 1. measurements
        R_trunk = data.xmat[self._trunk].reshape(3, 3)
        com = data.subtree_com[self._trunk, :2]
        self._com_vel = 0.6 * self._com_vel + 0.4 * (com - self._com_prev) / dt
        self._com_prev = com.copy()
        yaw_tr = _yaw_of(R_trunk)
        c, s = math.cos(yaw_tr), math.sin(yaw_tr)
        if _OFFSET_GAIN > 0.0:
            d = data.xpos[self._trunk, :2] - com
            off_now = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
            self._pel_off_body += _OFFSET_GAIN * (off_now - self._pel_off_body)

        # 2. command rate limits
        tgt = self.command_target
        self._cmd[0] = _rate_limit(self._cmd[0], tgt[0], g.acc_v * dt)
        self._cmd[1] = _rate_limit(self._cmd[1], tgt[1], g.acc_v * dt)
        self._cmd[2] = _rate_limit(self._cmd[2], tgt[2], g.acc_w * dt)
        cmd = tuple(self._cmd)
        if self._mode == "walk" and (self._ds_len == g.t_double or self._phase_t >= self._ds_len):
            self._heading_ref = wrap(self._heading_ref + cmd[2] * dt)
        else:  # not stepping (standing, or the first double support): nothing to turn with yet
            self._heading_ref = self._feet[LEFT][2] + 0.5 * wrap(self._feet[RIGHT][2] - self._feet[LEFT][2])

        # 3. step timing and mode changes
        if self._mode == "stand":
            self._stand_t += dt
            if not self._cmd_is_zero(tgt) and self._stand_t >= _MIN_STAND_S:
                self._start_walking(tgt)
        else:
            self._phase_t += dt
            if self._phase_t >= self._ds_len + g.t_single - 1e-9:
                self._touchdown(data, t, cmd)
        # 4. plan: swing target with capture-point adjustment, reference ZMP, preview step
        # The swing target and the reference are rebuilt at 50 Hz (and at every touchdown or start/stop);
        # on the ticks in between the previous reference is shifted by a tick (differs by < 1 mm).
        self._ticks += 1
        if self._replan or self._ticks % _REPLAN_EVERY == 0:
            if self._mode == "walk":
                self._update_swing_target(cmd)
            self._ref = self._zmp_reference(cmd)
            self._replan = False
        else:
            self._ref = np.concatenate([self._ref[1:], self._ref[-1:]])
        p_ref = self._ref
        self._x, self._err, _ = preview_step(self._pg, self._x, self._err, p_ref)

        # 5. pelvis, feet, IK
        feet = [self._feet[LEFT], self._feet[RIGHT]]
        foot_z = list(self._foot_z)
        tau = self._phase_t
        if self._mode == "walk":
            sw = 1 - self._stance
            if tau < self._ds_len:
                # double support: the foot that just landed stops pressing into the floor
                foot_z[self._stance] = -_LAND_DEPTH_M * (1.0 - tau / self._ds_len) if self._landed_deep else 0.0
            else:
                u = (tau - self._ds_len) / g.t_single
                sh = _smooth((u - _SWING_SPAN[0]) / _SWING_SPAN[1])
                a0, a1 = self._swing_start, self._swing_target
                yaw = a0[2] + wrap(a1[2] - a0[2]) * sh
                feet[sw] = np.array([a0[0] + (a1[0] - a0[0]) * sh, a0[1] + (a1[1] - a0[1]) * sh, yaw])
                foot_z[sw] = g.step_height * 0.5 * (1.0 - math.cos(2.0 * math.pi * u)) - _LAND_DEPTH_M * _smooth(u)
        yaw_pel = feet[LEFT][2] + 0.5 * wrap(feet[RIGHT][2] - feet[LEFT][2])
        cp, sp = math.cos(yaw_pel), math.sin(yaw_pel)
        o = self._pel_off_body
        p_pel = np.array([self._x[0, 0] + cp * o[0] - sp * o[1], self._x[0, 1] + sp * o[0] + cp * o[1],
                          g.pelvis_z + self._bob(dt)])
        roll_m = math.atan2(R_trunk[2, 1], R_trunk[2, 2])
        pitch_m = math.asin(max(-1.0, min(1.0, -R_trunk[2, 0])))
        if _ATT_DAMP > 0.0:
            # trunk roll/pitch rates (yaw frame) damp the compliant attitude's rocking
            w_world = R_trunk @ data.qvel[self._root_dof + 3:self._root_dof + 6]
            cy, sy = math.cos(yaw_tr), math.sin(yaw_tr)
            roll_rate = cy * w_world[0] + sy * w_world[1]
            pitch_rate = -sy * w_world[0] + cy * w_world[1]
            roll_m -= _ATT_DAMP * roll_rate
            pitch_m -= _ATT_DAMP * pitch_rate
        R_pel = rot_z(yaw_pel) @ rot_y(g.foot_flat_gain * pitch_m) @ rot_x(g.foot_flat_gain * roll_m)
        q_legs = self._ik(p_pel, R_pel, feet, foot_z)
        q_neck = self._neck(data, R_trunk, yaw_pel, dt)
        return self._clip(np.concatenate([q_legs[LEFT], q_legs[RIGHT], q_neck]))

    def _bob(self, dt: float) -> float:
        """Pelvis height offset (m) of gaits that move the body like a person's: highest at mid single
        support, lowest in double support. The phase runs on the nominal step period so it is continuous
        across touchdowns; an envelope fades it in once stepping has begun and out when standing."""
        g = self.gait
        if g.bob_amp == 0.0:
            return 0.0
        stepping = self._mode == "walk" and (self._ds_len == g.t_double or self._phase_t >= self._ds_len)
        self._bob_env = _rate_limit(self._bob_env, 1.0 if stepping else 0.0, 2.0 * dt)
        if self._mode == "walk":
            T = g.t_double + g.t_single
            self._bob_phase = 2.0 * math.pi * (self._phase_t - self._ds_len - 0.5 * g.t_single) / T
        return self._bob_env * g.bob_amp * math.cos(self._bob_phase)

    def _start_walking(self, tgt) -> None:
        # Step first with the foot on the side we are going to (sideways or turning).
        lead_left = tgt[1] > 0.02 or (abs(tgt[1]) <= 0.02 and tgt[2] > 0.03)
        self._stance = RIGHT if lead_left or (abs(tgt[1]) <= 0.02 and abs(tgt[2]) <= 0.03) else LEFT
        self._mode = "walk"
        self._replan = True
        self._phase_t = 0.0
        self._ds_len = _START_DS_S
        self._zmp_prev = self._current_stand_zmp()
        sw = 1 - self._stance
        self._swing_start = self._feet[sw].copy()
        self._landed_deep = False
        self._final_step = False

    def _current_stand_zmp(self) -> np.ndarray:
        a = min(self._stand_t / _STOP_DS_S, 1.0)
        return self._stand_from + (self._mid_zmp() - self._stand_from) * a

    def _touchdown(self, data, t: float, cmd) -> None:
        g = self.gait
        self._touchdowns.append(t)
        self._replan = True
        sw = 1 - self._stance
        # Re-anchor: the plan takes the feet where they really are.
        self._feet[sw] = self._measured_foot(data, sw)
        self._feet[self._stance] = self._measured_foot(data, self._stance)
        old_stance = self._stance
        self._zmp_prev = self._zmp_of(self._feet[old_stance], old_stance)
        if self._final_step and self._cmd_is_zero(self.command_target) and self._cmd_is_zero(cmd):
            self._mode = "stand"
            self._stand_t = 0.0
            self._stand_from = self._zmp_prev
            self._foot_z = [0.0, 0.0]
            return
        self._stance = sw
        self._phase_t = 0.0
        self._ds_len = g.t_double
        self._landed_deep = True
        self._swing_start = self._feet[old_stance].copy()
        self._final_step = False

    def _plan(self, cmd, n: int):
        g = self.gait
        st = self._feet[self._stance]
        # The stance foot was placed at its touchdown, so compare it with the reference heading of
        # that moment (the reference has turned on since; comparing with it now would over-turn).
        since_td = self._phase_t if self._ds_len == g.t_double else 0.0
        href_td = self._heading_ref - cmd[2] * since_td
        herr = wrap(href_td - st[2])
        if abs(herr) > _HEADING_ERR_MAX:
            # Far off (a turn rate the feet could not follow, a reset): drag the reference along rather
            # than paying the error back later as a yaw rate the command never asked for.
            self._heading_ref = wrap(self._heading_ref + math.copysign(_HEADING_ERR_MAX, herr) - herr)
            herr = math.copysign(_HEADING_ERR_MAX, herr)
        return plan_steps(st, self._stance, cmd, n, g.t_double + g.t_single, g.half_width,
                          heading_err_rad=herr, **_STEP_LIMITS)

    def _update_swing_target(self, cmd) -> None:
        g = self.gait
        tau = self._phase_t
        u = (tau - self._ds_len) / g.t_single
        if u > 0.75:
            return  # late in the swing the target stays put
        zero = self._cmd_is_zero(cmd) and self._cmd_is_zero(self.command_target)
        steps = self._plan((0.0, 0.0, 0.0) if zero else cmd, 1)
        target = steps[0][0]
        # capture point: where the measured divergent component of motion runs ahead of the plan
        e = (self._com_prev - self._x[0]) + (self._com_vel - self._x[1]) / self._omega0
        e = np.minimum(np.maximum(_CP_GAIN * e, -_CP_LIMIT_M), _CP_LIMIT_M)  # np.clip, without its wrapper's cost
        target = target.copy()
        target[:2] += e
        self._swing_target = target
        self._final_step = zero

    def _zmp_reference(self, cmd) -> np.ndarray:
        """Reference ZMP (N,2) at the next N control ticks (piecewise linear through the footsteps),
        less the swing legs' share of the ZMP."""
        g = self.gait
        n = len(self._pg.G_d)
        dt = 1.0 / CONTROL_RATE_HZ
        if self._mode == "stand":
            tq = self._stand_t + self._preview_dt_steps
            a = np.minimum(tq / _STOP_DS_S, 1.0)[:, None]
            return self._stand_from + (self._mid_zmp() - self._stand_from) * a
        T = g.t_double + g.t_single
        st = self._feet[self._stance]
        z_st = self._zmp_of(st, self._stance)
        t_end = self._ds_len + g.t_single  # end of the current step, from its start
        tb = [0.0, self._ds_len, t_end]
        pb = [self._zmp_prev, z_st, z_st]
        horizon_end = self._phase_t + n * dt
        swings = [(self._swing_start, self._swing_target, self._ds_len)]
        if self._final_step:
            tb.append(t_end + _STOP_DS_S)
            pb.append(0.5 * (z_st + self._zmp_of(self._swing_target, 1 - self._stance)))
        else:
            # only the steps that begin inside the preview horizon
            k = max(1, int(math.ceil((horizon_end - t_end) / T)))
            steps = [(self._swing_target, 1 - self._stance)]
            if k > 1:
                steps += plan_steps(self._swing_target, 1 - self._stance, cmd, k - 1, T, g.half_width,
                                    **_STEP_LIMITS)
            tcur = t_end
            prev = st
            for j, (f, sd) in enumerate(steps):
                z = self._zmp_of(f, sd)
                tb += [tcur + g.t_double, tcur + T]
                pb += [z, z]
                if j + 1 < len(steps):  # the foot leaving f's predecessor swings to the step after f
                    swings.append((prev, steps[j + 1][0], tcur + g.t_double))
                prev = f
                tcur += T
        tb = np.asarray(tb)
        pb = np.asarray(pb)
        tq = self._phase_t + self._preview_dt_steps
        ref = np.empty((n, 2))
        ref[:, 0] = np.interp(tq, tb, pb[:, 0])
        ref[:, 1] = np.interp(tq, tb, pb[:, 1])
        # The LIPM leaves out the swing leg: accelerating it forward below the CoM moves the real ZMP
        # forward by about K * a_foot (K = sum m_i (z_c - z_i) share_i / (M g), ~3 mm per m/s^2 here).
        # Plan the CoM against the reference minus that, so the whole body meets the reference.
        span = _SWING_SPAN[1] * g.t_single
        for a0, a1, t_a in swings:
            t0 = t_a + _SWING_SPAN[0] * g.t_single
            lo = max(0, int(math.ceil((t0 - self._phase_t) / dt)) - 1)
            hi = min(n, int((t0 + span - self._phase_t) / dt))
            if hi <= lo:
                continue
            v = np.minimum(np.maximum((tq[lo:hi] - t0) / span, 0.0), 1.0)  # np.clip, without its wrapper's cost
            acc = (60.0 * v - 180.0 * v * v + 120.0 * v * v * v) * (_SWING_ZMP_GAIN / (span * span))
            ref[lo:hi, 0] -= acc * (a1[0] - a0[0])
            ref[lo:hi, 1] -= acc * (a1[1] - a0[1])
        return ref

    # ------------------------------------------------------------------ neck
    def _neck(self, data, R_trunk, yaw_heading, dt) -> np.ndarray:
        """Neck (yaw, pitch) targets: hold the gaze on the smoothed walking heading, against the trunk's
        yaw wobble and pitch, plus the user's target and the look-around sweep."""
        # the gaze heading follows the feet's mean heading through a low-pass (0.3 s)
        self._gaze_yaw = wrap(self._gaze_yaw + (dt / 0.3) * wrap(yaw_heading - self._gaze_yaw))
        look = self._look(dt)
        yaw_trunk = _yaw_of(R_trunk)
        pitch_trunk = math.asin(max(-1.0, min(1.0, -R_trunk[2, 0])))
        q_yaw = wrap(self._gaze_yaw + self.neck_target[0] + look - yaw_trunk)
        q_pitch = self.neck_target[1] - pitch_trunk
        return np.array([q_yaw, q_pitch])

    def _look(self, dt: float) -> float:
        """Look-around yaw offset (rad): a triangle sweep of +-50 deg at the set speed, its corners
        rounded by a critically damped second-order filter (12 rad/s) so the neck sees finite accelerations."""
        speed = math.radians(self.look_around_dps)
        if speed > 0.0:
            self._look_phase += self._look_dir * speed * dt
            if abs(self._look_phase) >= _LOOK_AMP_RAD:
                self._look_phase = math.copysign(_LOOK_AMP_RAD, self._look_phase)
                self._look_dir = -self._look_dir
        else:
            self._look_phase += max(-dt, min(dt, -self._look_phase))  # drift back to centre at 57 deg/s
        w = 12.0
        acc = w * w * (self._look_phase - self._look_pos) - 2.0 * w * self._look_vel
        self._look_vel += acc * dt
        self._look_pos += self._look_vel * dt
        return self._look_pos
