"""The occupancy grid: rays clear what they pass, hits mark what they end on, inflation keeps doors open."""

import numpy as np

from harness.types import CameraIntrinsics, Pose2D
from nav.grid import GridConfig, OccupancyGrid

K = CameraIntrinsics.from_fovy(640, 480, 60.0)
CAM_H = 1.5  # m above the floor


def wall_depth(dist_m: float) -> np.ndarray:
    """Planar depth of a camera at CAM_H, level, facing a wall dist_m ahead: the wall above the floor
    line, the floor below it (planar z of a floor pixel is CAM_H * fy / (v - cy))."""
    v = np.arange(K.height, dtype=np.float64)[:, None] * np.ones((1, K.width))
    z_floor = np.where(v > K.cy, CAM_H * K.fy / np.maximum(v - K.cy, 1e-9), np.inf)
    return np.minimum(z_floor, dist_m).astype(np.float32)


def test_ray_through_a_cell_clears_it_and_the_hit_cell_is_occupied():
    g = OccupancyGrid()
    g.mark_occupied([[1.5, 0.0]])  # a stale obstacle 1.5 m ahead (a person who has walked away)
    assert g.occupied[g.world_to_cell([1.5, 0.0])]
    for _ in range(12):  # the camera now sees a wall 3 m ahead straight through that cell
        g.integrate_depth(wall_depth(3.0), K, Pose2D(0.0, 0.0, 0.0), CAM_H)
    assert not g.occupied[g.world_to_cell([1.5, 0.0])]
    assert g.logodds[g.world_to_cell([1.5, 0.0])] < 0  # believed free, not merely unknown
    assert g.occupied[g.world_to_cell([3.0, 0.0])]
    assert not g.occupied[g.world_to_cell([2.0, 0.3])]
    # the floor is not an obstacle: nothing between the camera and the wall is occupied
    r, c = g.world_to_cell(np.array([[x, 0.0] for x in np.arange(0.3, 2.9, 0.05)]))
    assert not g.occupied[r, c].any()


def test_pose_rotates_the_hits_into_the_start_frame():
    g = OccupancyGrid()
    g.integrate_depth(wall_depth(2.0), K, Pose2D(1.0, 1.0, np.pi / 2), CAM_H)  # facing +y
    assert g.occupied[g.world_to_cell([1.0, 3.0])]
    assert not g.occupied[g.world_to_cell([3.0, 1.0])]


def test_inflation_blocks_near_walls_and_keeps_a_1_1_m_door_open():
    g = OccupancyGrid()
    res = g.cfg.resolution_m
    # A wall along x = 2 m with a 1.1 m door between y = -0.55 and y = +0.55 (its jambs' faces).
    ys = np.arange(-4.0, 4.0 + 1e-9, res / 2)
    wall = np.array([[2.0, y] for y in ys if abs(y) > 0.55 + res / 2])
    g.mark_occupied(wall)
    blocked = g.inflated()
    inflation = GridConfig().inflation_m
    assert g.blocked_at(np.array([2.0, 1.0]))  # in front of the wall, less than the radius away
    assert g.blocked_at(np.array([2.0 - inflation + 2 * res, 2.0]))
    assert not g.blocked_at(np.array([2.0 - inflation - 2 * res, 2.0]))
    # the door's centre line stays passable
    r, c = g.world_to_cell(np.array([[x, 0.0] for x in np.arange(1.0, 3.0, res)]))
    assert not blocked[r, c].any()
