"""Generated trajectories for tests and benchmarks: a walking head camera, and estimates of it.

Pure and seeded: the same arguments give the same arrays. Poses are T_world_cam of the camera's
optical frame (x right, y down, z forward), world z up.
"""

from __future__ import annotations

import numpy as np

from harness.metrics.so3 import exp_so3, matrix_to_quat_xyzw, quat_xyzw_to_matrix, rot_z
from harness.types import Trajectory

# optical frame axes in a z-up, x-forward body: x_opt = -y_body, y_opt = -z_body, z_opt = x_body
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def walk(n: int, rate_hz: float = 15.0, speed_mps: float = 0.5, seed: int = 0, t0: float = 0.0) -> Trajectory:
    """A camera on a walking head: n poses at rate_hz, meandering at speed_mps, with head bob and sway.

    Heading changes smoothly (random turn rate, low-passed); height 1.6 m with a 2 Hz, 8 mm bob;
    head yaw, pitch and roll wobble by a few degrees. Times t0 + k / rate_hz seconds.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    t = t0 + np.arange(n) * dt
    turn = rng.normal(0.0, 0.6, n)
    kernel = np.exp(-0.5 * (np.arange(-30, 31) / 10.0) ** 2)
    turn = np.convolve(turn, kernel / kernel.sum() * 3.0, mode="full")[30 : 30 + n]
    heading = np.cumsum(turn) * dt
    step = speed_mps * dt
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * step, axis=0)
    phase = 2.0 * np.pi * 2.0 * (t - t0)
    z = 1.6 + 0.008 * np.sin(phase)
    p = np.column_stack([xy, z])
    yaw = heading + np.deg2rad(4.0) * np.sin(0.5 * phase)
    pitch = np.deg2rad(3.0) * np.sin(phase + 0.3)
    roll = np.deg2rad(1.5) * np.sin(0.5 * phase + 1.0)
    R_body = rot_z(yaw) @ exp_so3(np.column_stack([np.zeros(n), pitch, np.zeros(n)])) @ exp_so3(
        np.column_stack([roll, np.zeros(n), np.zeros(n)])
    )
    R = R_body @ R_BODY_OPTICAL
    return Trajectory(t, p, matrix_to_quat_xyzw(R))


def perturb(
    gt: Trajectory,
    seed: int = 1,
    noise_m: float = 0.02,
    noise_deg: float = 1.0,
    scale: float = 1.0,
    T_offset: tuple[np.ndarray, np.ndarray] | None = None,
    time_shift_s: float = 0.0,
    drop_frac: float = 0.0,
    jitter_s: float = 0.0,
    drift_m_per_m: float = 0.0,
) -> Trajectory:
    """An 'estimate' of gt: noisy, drifting, in another frame, scaled, re-timed, with poses dropped.

    noise_m, noise_deg: white position (metres) and rotation (degrees, per axis) noise.
    drift_m_per_m: random-walk position drift, metres per metre travelled (sigma).
    T_offset: (R (3,3), t (3,)) applied on the left: the estimate's own world frame.
    scale: multiplies positions after T_offset (monocular scale). time_shift_s: added to every stamp;
    jitter_s: uniform +- jitter added to stamps (kept increasing); drop_frac: share of poses removed.
    """
    rng = np.random.default_rng(seed)
    n = len(gt)
    R = quat_xyzw_to_matrix(gt.quat_xyzw)
    p = gt.xyz.copy()
    if drift_m_per_m:
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        walk_noise = rng.normal(0.0, 1.0, (n - 1, 3)) * (drift_m_per_m * np.sqrt(steps))[:, None]
        p = p + np.vstack([np.zeros(3), np.cumsum(walk_noise, axis=0)])
    p = p + rng.normal(0.0, noise_m, p.shape)
    R = R @ exp_so3(rng.normal(0.0, np.deg2rad(noise_deg), (n, 3)))
    if T_offset is not None:
        Ro, to = T_offset
        R = Ro @ R
        p = p @ Ro.T + to
    p = p * scale
    t = gt.t + time_shift_s
    if jitter_s:
        t = t + rng.uniform(-jitter_s, jitter_s, n)
        t = np.maximum.accumulate(t)
    keep = np.ones(n, bool)
    if drop_frac:
        keep[rng.choice(n, int(drop_frac * n), replace=False)] = False
    return Trajectory(t[keep], p[keep], matrix_to_quat_xyzw(R[keep]))


def random_rigid(seed: int, translation_m: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """A random rotation and a translation of about translation_m metres."""
    rng = np.random.default_rng(seed)
    return exp_so3(rng.normal(0.0, 1.0, (1, 3)))[0], rng.normal(0.0, translation_m, 3)
