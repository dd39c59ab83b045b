"""slam.pnp's motion-only refinement with the gyro's rotation as a prior (refine_with_rotation_prior).

A view of one wall a few metres off, seen through a narrow field: the pixels fix the pose only up to a
turn traded for a slide, so a pose 0.5 deg and 2 cm off fits them almost as well as the truth (measured
on office s1: tracked frames off by that trade frame after frame). The gyro's rotation settles it."""

from __future__ import annotations

import cv2
import numpy as np

from slam.pnp import refine_pose, refine_with_rotation_prior, rotation_angle_rad

K = np.array([[554.3, 0.0, 320.0], [0.0, 554.3, 240.0], [0.0, 0.0, 1.0]])


def _wall_view(seed: int = 0, n: int = 60, half_w: float = 0.6, depth_m: tuple = (2.5, 2.5)):
    """T_cam_world of a camera 2.5 m before a 2 half_w x 1.5 half_w m patch of a wall (or, with a
    depth range, a room's worth of points), the points and their pixels with 0.7 px noise."""
    rng = np.random.default_rng(seed)
    p_world = np.c_[rng.uniform(-half_w, half_w, n), rng.uniform(-0.75 * half_w, 0.75 * half_w, n),
                    rng.uniform(*depth_m, n)]
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
    T[:3, 3] = [0.03, -0.01, 0.02]
    p = p_world @ T[:3, :3].T + T[:3, 3]
    uv = np.c_[K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2], K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]]
    return T, p_world, uv + rng.normal(0.0, 0.7, uv.shape)


def _traded(T: np.ndarray, deg: float = 0.5) -> np.ndarray:
    """T turned by deg about the camera's y axis and slid along x so that the wall's centre stays put."""
    D = np.eye(4)
    D[:3, :3] = cv2.Rodrigues(np.array([0.0, np.radians(deg), 0.0]))[0]
    D[:3, 3] = D[:3, :3] @ np.array([0.0, 0.0, -2.5]) + np.array([0.0, 0.0, 2.5])
    return D @ T


def test_the_gyro_prior_settles_the_turn_the_pixels_trade_for_a_slide():
    T_true, p_world, uv = _wall_view()
    sigma = np.ones(len(uv))
    start = _traded(T_true)
    pixels_only, _ = refine_pose(start, p_world, uv, sigma, K)
    with_gyro = refine_with_rotation_prior(start, p_world, uv, sigma, K, T_true[:3, :3], np.radians(0.02))

    def rot_err(T):
        return np.degrees(rotation_angle_rad(T[:3, :3] @ T_true[:3, :3].T))

    def centre_err(T):
        return np.linalg.norm(T[:3, :3].T @ T[:3, 3] - T_true[:3, :3].T @ T_true[:3, 3])

    # the pixels alone leave much of the trade in place; the gyro's rotation takes it out, and the
    # camera centre follows (measured from 0.5 deg, 2.2 cm off: 0.93 deg, 4.2 cm alone; 0.009 deg,
    # 0.7 mm with the prior)
    assert rot_err(pixels_only) > 0.3 and centre_err(pixels_only) > 0.02
    assert rot_err(with_gyro) < 0.02 and centre_err(with_gyro) < 0.002


def test_a_loose_prior_leaves_a_well_seen_pose_to_the_pixels():
    """Where the points spread across the view and in depth, a prior a degree off with a sigma of
    5 deg barely moves the answer from the pixels' own."""
    T_true, p_world, uv = _wall_view(seed=1, n=200, half_w=2.0, depth_m=(2.0, 6.0))
    sigma = np.ones(len(uv))
    pixels_only, _ = refine_pose(T_true, p_world, uv, sigma, K)
    R_wrong = cv2.Rodrigues(np.array([0.0, np.radians(1.0), 0.0]))[0] @ T_true[:3, :3]
    loose = refine_with_rotation_prior(T_true, p_world, uv, sigma, K, R_wrong, np.radians(5.0))
    assert np.degrees(rotation_angle_rad(loose[:3, :3] @ pixels_only[:3, :3].T)) < 0.05
