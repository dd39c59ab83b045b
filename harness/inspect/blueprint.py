"""The layout an episode.rrd opens with: the 3-D world (scene, robot, trajectories, map, the navigator's
grid and plan) beside the head camera's RGB and depth, with the error, tracking status and IMU time
series below. The time cursor follows the data as the viewer reads the file, so it opens on the end of
the episode (whole trajectories, the final map); the time panel scrubs back."""

from __future__ import annotations

import rerun.blueprint as rrb

from harness.inspect import entities as E


def episode_blueprint(play_state: str = "following", eye: rrb.EyeControls3D | None = None) -> rrb.Blueprint:
    """play_state: "following" (the cursor on the newest data read), "paused" or "playing"; eye: where
    the 3-D view looks from (default: the viewer fits the whole scene)."""
    # the ceiling hides the rooms; the depth image as a 3-D point cloud hides the scene (and is slow to
    # draw on a software rasterizer): the depth panel shows it
    world = rrb.Spatial3DView(name="world (z up)", origin=E.WORLD,
                              contents=["+ $origin/**", f"- {E.CEILING}/**", f"- {E.CAMERA_DEPTH}"], eye_controls=eye)
    camera = rrb.Vertical(
        rrb.Spatial2DView(name="head camera RGB", origin=E.CAMERA, contents=[E.CAMERA_RGB]),
        rrb.Spatial2DView(name="depth (mm)", origin=E.CAMERA, contents=[E.CAMERA_DEPTH]),
    )
    plots = rrb.Horizontal(
        rrb.TimeSeriesView(name="online error", origin=E.ERROR),
        rrb.TimeSeriesView(name="tracking status (0 tracking, 1 lost, 2 relocalized)", origin=E.STATUS),
        rrb.TimeSeriesView(name="gyro (rad/s)", origin=E.IMU_GYRO),
        rrb.TimeSeriesView(name="accel (m/s^2)", origin=E.IMU_ACCEL),
    )
    info = rrb.Tabs(rrb.TextDocumentView(name="metrics", origin=E.METRICS),
                    rrb.TextLogView(name="events", origin=E.EVENTS))
    return rrb.Blueprint(
        rrb.Vertical(rrb.Horizontal(world, camera, column_shares=[3, 1]), rrb.Horizontal(plots, info, column_shares=[4, 1]),
                     row_shares=[3, 1]),
        rrb.TimePanel(state="collapsed", play_state=play_state),
        collapse_panels=True,
    )


def eye_behind(xy, yaw: float, tracking_entity: str | None = None) -> rrb.EyeControls3D:
    """A view of the floor around world xy (m) from 4 m behind heading yaw (rad) and 6 m up, over the
    walls, so the rooms, the robot and the maps on the floor show; it follows tracking_entity if given."""
    import math

    x, y = float(xy[0]), float(xy[1])
    return rrb.EyeControls3D(position=[x - 4.0 * math.cos(yaw), y - 4.0 * math.sin(yaw), 6.0], look_target=[x, y, 0.0],
                             eye_up=[0.0, 0.0, 1.0], tracking_entity=tracking_entity)
