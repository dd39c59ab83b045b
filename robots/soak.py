"""Random-command soak of the walker on a flat floor: falls, distance, command tracking, head statistics.

The maths of the scores (command windows, tracking errors) are pure functions; `run_soak` is the
simulation shell that scripts/soak_walk.py and tests call.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from harness.physics import PHYSICS_RATE_HZ
from robots.head_stats import head_statistics
from robots.humanoid import RobotModel
from robots.torque import TorqueMonitor
from robots.testing import flat_floor_spec
from robots.walker import COMMAND_RANGES, CONTROL_RATE_HZ, CommandRange, Walker

HOLD_RANGE_S = (2.0, 6.0)
SETTLE_S = 1.0  # after the command ramp, before a window's average starts


@dataclass(frozen=True)
class CommandSegment:
    t0: float  # s
    t1: float  # s
    cmd: tuple[float, float, float]  # vx m/s, vy m/s, yaw rate rad/s


def random_commands(seed: int, duration_s: float,
                    accepted: CommandRange = COMMAND_RANGES["steady"]) -> list[CommandSegment]:
    """Commands uniform in `accepted` (a gait's command range), each held 2-6 s, all drawn from `seed`;
    the first 1 s stands."""
    rng = np.random.default_rng(seed)
    (vx_lo, vx_hi), (vy_lo, vy_hi), (wz_lo, wz_hi) = accepted.bounds
    segs = [CommandSegment(0.0, 1.0, (0.0, 0.0, 0.0))]
    t = 1.0
    while t < duration_s:
        hold = float(rng.uniform(*HOLD_RANGE_S))
        cmd = (float(rng.uniform(vx_lo, vx_hi)), float(rng.uniform(vy_lo, vy_hi)), float(rng.uniform(wz_lo, wz_hi)))
        segs.append(CommandSegment(t, min(t + hold, duration_s), cmd))
        t += hold
    return segs


def stop_and_go_commands(seed: int, duration_s: float, accepted: CommandRange | None = None) -> list[CommandSegment]:
    """Walk (vx 0.2-0.5 m/s, yaw rate within +-0.5 rad/s) for 1-4 s, stop for 0.3-3 s, and again, as a
    navigator does at goals and when someone is in its way; all drawn from `seed`; the first 1 s stands.
    Walks are clipped into `accepted` (a gait's command range) when given: no gait's range is smaller."""
    rng = np.random.default_rng([seed, 1])
    segs = [CommandSegment(0.0, 1.0, (0.0, 0.0, 0.0))]
    t, walking = 1.0, True
    while t < duration_s:
        if walking:
            hold = float(rng.uniform(1.0, 4.0))
            cmd = (float(rng.uniform(0.2, 0.5)), 0.0, float(rng.uniform(-0.5, 0.5)))
            if accepted is not None:
                cmd = accepted.clip(*cmd)
        else:
            hold, cmd = float(rng.uniform(0.3, 3.0)), (0.0, 0.0, 0.0)
        segs.append(CommandSegment(t, min(t + hold, duration_s), cmd))
        t += hold
        walking = not walking
    return segs


FULL_RANGE_EDGE_P = 0.35  # chance that a component of a full-range command sits at an end of its range


def full_range_commands(seed: int, duration_s: float,
                        accepted: CommandRange = COMMAND_RANGES["steady"]) -> list[CommandSegment]:
    """Commands over a gait's whole accepted range (`accepted`, from robots.walker.COMMAND_RANGES),
    each held 2-6 s, in any order: each component uniform in its range or, with FULL_RANGE_EDGE_P, at one of
    its ends (full speed straight after backwards and turning, say) or, as often, zero; the first 1 s stands.
    All drawn from `seed`."""
    rng = np.random.default_rng([seed, 2])
    segs = [CommandSegment(0.0, 1.0, (0.0, 0.0, 0.0))]
    t = 1.0
    while t < duration_s:
        hold = float(rng.uniform(*HOLD_RANGE_S))
        cmd = []
        for lo, hi in accepted.bounds:
            u = float(rng.uniform())
            if u < FULL_RANGE_EDGE_P:
                cmd.append(float(lo if rng.uniform() < 0.5 else hi))
            elif u < 2 * FULL_RANGE_EDGE_P:
                cmd.append(0.0)
            else:
                cmd.append(float(rng.uniform(lo, hi)))
        segs.append(CommandSegment(t, min(t + hold, duration_s), tuple(cmd)))
        t += hold
    return segs


COMMAND_SCRIPTS = {"random": random_commands, "stop-and-go": stop_and_go_commands, "full-range": full_range_commands}


def window_velocity(t: np.ndarray, xy: np.ndarray, yaw_unwrapped: np.ndarray) -> tuple[float, float, float]:
    """Mean body-frame velocity (vx, vy m/s) and yaw rate (rad/s) over samples of a trunk path.

    The world-frame velocity between samples is rotated into the heading frame at that time and
    integrated; each mean is the least-squares slope of that integral (of the yaw itself for the rate),
    so the sway and yaw wobble of the last step do not bias a short window the way end points would.
    """
    dt = np.diff(t)
    v_w = np.diff(xy, axis=0) / dt[:, None]
    yaw_mid = 0.5 * (yaw_unwrapped[1:] + yaw_unwrapped[:-1])
    c, s = np.cos(yaw_mid), np.sin(yaw_mid)
    sx = np.concatenate([[0.0], np.cumsum((c * v_w[:, 0] + s * v_w[:, 1]) * dt)])
    sy = np.concatenate([[0.0], np.cumsum((-s * v_w[:, 0] + c * v_w[:, 1]) * dt)])
    tc = t - t.mean()
    den = float(tc @ tc)
    return float(tc @ sx / den), float(tc @ sy / den), float(tc @ yaw_unwrapped / den)


def tracking_errors(windows: list[dict]) -> dict:
    """Scores over command windows [{'cmd': (vx, vy, wz), 'achieved': (vx, vy, wz)}, ...].

    vx_track_err_frac: mean over windows of |vx achieved - vx commanded| / max(|vx commanded|, 0.1 m/s)
    speed_track_err_frac: the same on the planar speed vector, normalised by max(|v commanded|, 0.1 m/s)
    yaw_track_err_rad_s: mean |yaw rate achieved - commanded|; *_max: the worst window.
    """
    if not windows:
        return {"windows": 0, "vx_track_err_frac": float("nan"), "vx_track_err_frac_max": float("nan"),
                "speed_track_err_frac": float("nan"), "speed_track_err_frac_max": float("nan"),
                "yaw_track_err_rad_s": float("nan"), "yaw_track_err_rad_s_max": float("nan"),
                "windows_within_spec_frac": float("nan")}
    c = np.array([w["cmd"] for w in windows])
    a = np.array([w["achieved"] for w in windows])
    vx_err = np.abs(a[:, 0] - c[:, 0]) / np.maximum(np.abs(c[:, 0]), 0.1)
    sp_err = np.linalg.norm(a[:, :2] - c[:, :2], axis=1) / np.maximum(np.linalg.norm(c[:, :2], axis=1), 0.1)
    yaw_err = np.abs(a[:, 2] - c[:, 2])
    ok = (sp_err <= 0.2) & (yaw_err <= 0.1)
    worst = np.argsort(-np.maximum(sp_err / 0.2, yaw_err / 0.1))[:3]
    return {
        "worst_windows": [{"cmd": [round(v, 3) for v in c[i]], "achieved": [round(v, 3) for v in a[i]]}
                          for i in worst],
        "windows": int(len(windows)),
        "vx_track_err_frac": float(vx_err.mean()),
        "vx_track_err_frac_max": float(vx_err.max()),
        "speed_track_err_frac": float(sp_err.mean()),
        "speed_track_err_frac_max": float(sp_err.max()),
        "yaw_track_err_rad_s": float(yaw_err.mean()),
        "yaw_track_err_rad_s_max": float(yaw_err.max()),
        "windows_within_spec_frac": float(ok.mean()),
    }


def run_soak(minutes: float, seed: int, gait: str = "steady", look_around_dps: float | None = None,
             progress=None, commands: str = "random") -> dict:
    """Walk random commands for `minutes` of sim time on a flat floor; re-reset after each fall.

    commands: "random" (random_commands), "stop-and-go" (stop_and_go_commands) or "full-range"
    (full_range_commands).
    look_around_dps: head sweep speed (deg/s); None keeps the gait's own default (90 for aggressive).

    Returns falls, fall_times_s, distance_m, tracking scores (see tracking_errors), the head statistics
    (head_statistics), the joint torques (robots.torque.TorqueMonitor.summary) and rtf (sim s / wall s). `progress(sim_s, total_s)` is called every sim second.
    """
    duration = 60.0 * float(minutes)
    spec = flat_floor_spec(200.0)
    robot = RobotModel()
    handle = robot.attach_to(spec, 0.0, 0.0, 0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    walker = Walker(model, data, handle, gait=gait)
    walker.reset(data)
    if look_around_dps is not None:
        walker.set_look_around(look_around_dps)
    trunk = model.body(handle.trunk_body).id
    head = model.body(handle.head_body).id
    mount = np.array(handle.head_mount_pos)
    if commands not in COMMAND_SCRIPTS:
        raise ValueError(f"unknown command script {commands!r}; valid: {sorted(COMMAND_SCRIPTS)}")
    segs = COMMAND_SCRIPTS[commands](seed, duration, walker.command_range)
    torque = TorqueMonitor(model, handle)
    sub = int(round(PHYSICS_RATE_HZ / CONTROL_RATE_HZ))
    n_samples = int(duration * CONTROL_RATE_HZ) + 1
    ts = np.zeros(n_samples)
    p_head = np.zeros((n_samples, 3))
    R_head = np.zeros((n_samples, 3, 3))
    xy = np.zeros((n_samples, 2))
    yaw = np.zeros(n_samples)
    episode = np.zeros(n_samples, dtype=int)  # increments at every fall so windows never span one
    falls, fall_times, fall_reasons = 0, [], []
    k = 0
    seg_i = 0
    prev_cmd = (0.0, 0.0, 0.0)
    seg_ramp = []
    wall0 = time.perf_counter()
    n_steps = int(round(duration * PHYSICS_RATE_HZ))
    for step in range(n_steps):
        t = data.time
        while seg_i < len(segs) and t >= segs[seg_i].t0 - 1e-9:
            seg_ramp.append(walker.ramp_time_s(prev_cmd, segs[seg_i].cmd))
            walker.set_command(*segs[seg_i].cmd)
            prev_cmd = segs[seg_i].cmd
            seg_i += 1
        if step % sub == 0:
            ts[k] = t
            R = data.xmat[head].reshape(3, 3)
            p_head[k] = data.xpos[head] + R @ mount
            R_head[k] = R
            xy[k] = data.xpos[trunk, :2]
            Rt = data.xmat[trunk]
            yaw[k] = math.atan2(Rt[3], Rt[0])
            episode[k] = falls
            k += 1
            if walker.fallen(data):
                falls += 1
                fall_times.append(float(t))
                fall_reasons.append(walker.fall_reason(data))
                walker.reset(data, x=float(data.xpos[trunk, 0]), y=float(data.xpos[trunk, 1]), yaw=yaw[k - 1])
                walker.set_command(*prev_cmd)
            if progress is not None and step % 600 == 0:
                progress(t, duration)
        walker.before_step(data)
        mujoco.mj_step(model, data)
        torque.sample(data)
    wall = time.perf_counter() - wall0
    ts, p_head, R_head, xy, episode = ts[:k], p_head[:k], R_head[:k], xy[:k], episode[:k]
    yaw_u = np.unwrap(yaw[:k])
    windows = []
    for seg, ramp in zip(segs[1:], seg_ramp[1:]):
        a = seg.t0 + ramp + SETTLE_S
        if seg.t1 - a < 1.0:
            continue
        sel = (ts >= a) & (ts <= seg.t1)
        if sel.sum() < 50 or episode[sel].min() != episode[sel].max():
            continue
        windows.append({"cmd": seg.cmd, "achieved": window_velocity(ts[sel], xy[sel], yaw_u[sel]), "t0": a,
                        "t1": seg.t1})
    # distance walked: the trunk path sampled at 1 Hz (finer sampling would count the sideways sway)
    stride = int(CONTROL_RATE_HZ)
    dist = 0.0
    for e in np.unique(episode):
        pts = xy[episode == e][::stride]
        if len(pts) > 1:
            dist += float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    out = {"minutes": float(minutes), "seed": int(seed), "gait": gait, "commands": commands,
           "look_around_dps": walker.look_around_dps,
           "falls": falls, "fall_times_s": fall_times, "fall_reasons": fall_reasons, "distance_m": dist}
    out.update(tracking_errors(windows))
    out.update(head_statistics(ts, p_head, R_head, walker.touchdown_times))
    out.update(torque.summary())
    out["rtf"] = duration / wall
    out["walker_version"] = robot.version
    return out
