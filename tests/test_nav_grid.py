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
    g.mark_occupied([[2.6, 0.0]])  # a stale obstacle 2.6 m ahead, where the view reaches the floor
    g.mark_occupied([[1.0, 0.6]])  # and a low one nearer, below the view (a bed's edge)
    g.integrate_depth(wall_depth(1.2), K, Pose2D(0.0, 0.0, 0.0), CAM_H)  # someone tall stood 1.2 m ahead
    assert g.occupied[g.world_to_cell([2.6, 0.0])] and g.occupied[g.world_to_cell([1.2, 0.0])]
    for _ in range(12):  # the camera now sees a wall 3.5 m ahead straight through them
        g.integrate_depth(wall_depth(3.5), K, Pose2D(0.0, 0.0, 0.0), CAM_H)
    assert not g.occupied[g.world_to_cell([2.6, 0.0])]
    assert g.logodds[g.world_to_cell([2.6, 0.0])] < 0  # believed free, not merely unknown
    # near, the rays show only that nothing taller than ~0.9 m stands there: the low cell is kept, the
    # tall one (hit up to the top of the view) is cleared
    assert g.occupied[g.world_to_cell([1.0, 0.6])]
    assert not g.occupied[g.world_to_cell([1.2, 0.0])]
    assert g.occupied[g.world_to_cell([3.5, 0.0])]
    assert not g.occupied[g.world_to_cell([2.0, 0.3])]
    # the floor is not an obstacle: nothing between the camera and the wall is occupied
    r, c = g.world_to_cell(np.array([[x, 0.0] for x in np.arange(0.3, 3.4, 0.05)]))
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


def test_a_person_mapped_where_the_floor_was_seen_is_forgotten_once_out_of_view():
    g = OccupancyGrid()
    cam = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(6):  # the floor up to a wall 4 m ahead: seen free
        g.integrate_depth(wall_depth(4.0), K, cam, CAM_H, t=t)
        t += 1 / 15
    assert g.transient_cells == 0 and g.occupied[g.world_to_cell([4.0, 0.0])]
    for _ in range(3):  # someone steps in 3 m ahead, where the floor was seen
        g.integrate_depth(wall_depth(3.0), K, cam, CAM_H, t=t)
        t += 1 / 15
    person = g.world_to_cell([3.0, 0.0])
    assert g.occupied[person] and g.transient_cells > 0 and g.last_transient_t > 0.0
    # planning treats them as gone while they are farther than near_m, the wall stays in either case
    assert not g.inflated_for_planning(np.zeros(2), near_m=2.0)[person] and g.inflated()[person]
    assert g.inflated_for_planning(np.zeros(2), near_m=3.5)[person]
    assert g.inflated_for_planning(np.zeros(2), near_m=2.0)[g.world_to_cell([4.0, 0.0])]
    # the camera turns away (the person out of view) for longer than transient_forget_s
    away = Pose2D(0.0, 0.0, np.pi)
    for _ in range(int(15 * (g.cfg.transient_forget_s + 0.5))):
        g.integrate_depth(wall_depth(4.0), K, away, CAM_H, t=t)
        t += 1 / 15
    assert not g.occupied[person] and g.transient_cells == 0
    assert g.occupied[g.world_to_cell([4.0, 0.0])]  # the wall seen from the start is kept
    assert g.occupied[g.world_to_cell([-4.0, 0.0])]  # and so is the one behind


def test_costmap_clearing_forgets_sensed_cells_far_away_and_keeps_near_and_given_ones():
    g = OccupancyGrid()
    g.mark_occupied([[0.0, 5.0]])  # a given map's cell
    g.integrate_depth(wall_depth(1.5), K, Pose2D(0.0, 0.0, 0.0), CAM_H)  # a wall ahead, near
    g.integrate_depth(wall_depth(3.5), K, Pose2D(0.0, 0.0, np.pi), CAM_H)  # one behind, far
    g.clear_outside(np.zeros(2), 2.5)
    assert g.occupied[g.world_to_cell([1.5, 0.0])] and g.occupied[g.world_to_cell([0.0, 5.0])]
    assert g.logodds[g.world_to_cell([-3.5, 0.0])] == 0.0 and g.logodds[g.world_to_cell([-3.0, 0.0])] == 0.0
    assert g.logodds[g.world_to_cell([-2.0, 0.0])] < 0.0  # seen free, near: kept


def test_known_box_and_inflation_match_a_scan_of_the_whole_grid():
    # the touched box replaces two whole-grid scans per plan (the planner's sampling box, the inflation's
    # extent): after views in several directions, a given cell and a clearing, both give what a scan gives
    g = OccupancyGrid()
    assert g.known_box() is None
    g.mark_occupied([[-6.0, 7.0]])
    for k, yaw in enumerate(np.linspace(0.0, 2 * np.pi, 7)[:-1]):
        g.integrate_depth(wall_depth(2.0 + 0.4 * k), K, Pose2D(0.5 * k, -0.3 * k, yaw), CAM_H, t=0.1 * k)
    g.clear_outside(np.array([1.0, -0.5]), 2.0)  # cells forgotten: the box may be larger than the known part
    rows, cols = np.nonzero(g.logodds != 0)
    lo, hi = g.known_box()
    assert np.allclose(lo, g.cell_to_world(rows.min(), cols.min()))
    assert np.allclose(hi, g.cell_to_world(rows.max(), cols.max()))
    from scipy import ndimage

    full = ndimage.distance_transform_edt(~g.occupied) <= g.cfg.inflation_m / g.cfg.resolution_m
    assert np.array_equal(g.inflated(), full) and g.inflated().any()


def test_decay_keeps_walls_until_a_ray_sees_through_them():
    # after estimate jumps the map is believed less, but three decays in a row (rgbd relocalizing three
    # times in 0.7 s on office s3) must not erase a wall out of view: it stays until a ray crosses it
    g = OccupancyGrid()
    g.integrate_depth(wall_depth(3.0), K, Pose2D(0.0, 0.0, 0.0), CAM_H)  # a wall ahead, once
    for _ in range(6):
        g.integrate_depth(wall_depth(2.0), K, Pose2D(0.0, 0.0, np.pi), CAM_H)  # one behind, well seen
    ahead, behind, floor = g.world_to_cell([3.0, 0.0]), g.world_to_cell([-2.0, 0.0]), g.world_to_cell([-1.0, 0.0])
    assert g.logodds[floor] < g.cfg.free_seen_logodds
    for _ in range(3):
        g.decay(0.3)
    assert g.occupied[ahead] and g.occupied[behind] and g.logodds[behind] <= g.cfg.decayed_occupied_logodds
    assert -0.1 < g.logodds[floor] < 0.0  # the floor's evidence is scaled down as before
    g.integrate_depth(wall_depth(4.0), K, Pose2D(0.0, 0.0, 0.0), CAM_H)  # now seen through: one miss clears it
    assert not g.occupied[ahead] and g.occupied[behind]
