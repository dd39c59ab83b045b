"""The layout an episode.rrd opens with: the 3-D world (scene, robot, trajectories, map) beside the head
camera's RGB and depth, with the error, tracking status and IMU time series below."""

from __future__ import annotations

import rerun.blueprint as rrb

from harness.inspect import entities as E


def episode_blueprint() -> rrb.Blueprint:
    world = rrb.Spatial3DView(name="world (z up)", origin=E.WORLD, contents=["+ $origin/**", f"- {E.CEILING}/**"])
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
        rrb.TimePanel(state="collapsed", play_state="paused"),
        collapse_panels=True,
    )
