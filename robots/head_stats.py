"""Head motion statistics of a walk (pure maths): what the head camera and IMU go through."""

from __future__ import annotations

import numpy as np
import scipy.signal

from harness.physics import GRAVITY_MPS2 as G


def _so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (N,3) of rotation matrices (N,3,3)."""
    cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    ang = np.arccos(cos)
    v = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    s = np.sin(ang)
    k = np.where(s > 1e-9, ang / (2.0 * np.where(s > 1e-9, s, 1.0)), 0.5)
    return v * k[:, None]


def head_statistics(t: np.ndarray, p_world_head: np.ndarray, R_world_head: np.ndarray,
                    touchdown_times) -> dict:
    """Head statistics of a uniformly sampled head trajectory (sample rate >= 25 Hz).

    t (N,) s; p_world_head (N,3) m; R_world_head (N,3,3); touchdown_times: foot touchdowns (s).
    Returns
      head_bob_p2p_m: vertical head position with its 1 s moving average removed, 99th minus 1st percentile
      head_pitch_rate_p95_dps: 95th percentile of |angular rate about the head's own y (pitch) axis|
      head_yaw_rate_p95_dps: 95th percentile of |angular rate about world z|
      head_vert_acc_p95_g: 95th percentile of |vertical acceleration| of the head position (kinematic,
        so gravity is not in it), low-passed at 10 Hz, in g
      step_freq_hz: touchdowns per second over the walking intervals (gaps under 1.5 s), 0 if none
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p_world_head, dtype=float).reshape(-1, 3)
    R = np.asarray(R_world_head, dtype=float).reshape(-1, 3, 3)
    if not (len(t) == len(p) == len(R)):
        raise ValueError(f"head trajectory lengths differ: t {len(t)}, p {len(p)}, R {len(R)}")
    if len(t) < 30:
        raise ValueError(f"head trajectory too short for statistics: {len(t)} samples (need >= 30)")
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if fs < 25.0:
        raise ValueError(f"head trajectory sampled at {fs:.1f} Hz; need >= 25 Hz for the 10 Hz low-pass")
    z = p[:, 2]
    win = max(1, int(round(1.0 / dt)))
    trend = np.convolve(np.pad(z, (win // 2, win - 1 - win // 2), mode="edge"), np.ones(win) / win, mode="valid")
    zd = z - trend
    bob = float(np.percentile(zd, 99) - np.percentile(zd, 1))
    # vertical acceleration: second difference of position, then a zero-phase 10 Hz low-pass
    acc = np.gradient(np.gradient(z, t), t)
    b, a = scipy.signal.butter(2, 10.0, fs=fs)
    acc_lp = scipy.signal.filtfilt(b, a, acc)
    # angular rates from consecutive orientations: body-frame rotation vector per interval
    dR = np.einsum("nji,njk->nik", R[:-1], R[1:])  # R_k^T R_{k+1}
    w_body = _so3_log(dR) / np.diff(t)[:, None]
    w_world = np.einsum("nij,nj->ni", R[:-1], w_body)
    pitch_rate = np.degrees(np.abs(w_body[:, 1]))
    yaw_rate = np.degrees(np.abs(w_world[:, 2]))
    td = np.asarray(sorted(touchdown_times), dtype=float)
    gaps = np.diff(td) if len(td) > 1 else np.zeros(0)
    gaps = gaps[gaps < 1.5]
    step_freq = float(1.0 / np.mean(gaps)) if len(gaps) else 0.0
    return {
        "head_bob_p2p_m": bob,
        "head_pitch_rate_p95_dps": float(np.percentile(pitch_rate, 95)),
        "head_yaw_rate_p95_dps": float(np.percentile(yaw_rate, 95)),
        "head_vert_acc_p95_g": float(np.percentile(np.abs(acc_lp), 95) / G),
        "step_freq_hz": step_freq,
    }
