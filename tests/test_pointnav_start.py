"""A point-goal episode whose start lies inside an obstacle is a clear error before any simulation:
`hsb run` exits non-zero with a line per problem naming what the robot stands in (the support scan's
refusal), and the pointnav task refuses such a start on its own (a start off the free-space map)."""

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from harness import cli
from harness.episode import planar_pose
from harness.tasks.pointnav import PointNavTask


def test_a_start_inside_an_obstacle_is_a_one_line_error_and_a_non_zero_exit(tmp_path, monkeypatch, capsys):
    import scenes

    real_generate = scenes.generate

    def start_in_furniture(*args, **kwargs):
        scene = real_generate(*args, **kwargs)
        fm = scene.free_map
        # the not-free cell deepest inside an obstacle, among those that free cells surround (furniture,
        # not the space outside the walls)
        inside = ndimage.binary_fill_holes(fm.free) & ~fm.free
        depth = ndimage.distance_transform_edt(inside)
        xy = fm.cell_to_world(np.array(np.unravel_index(int(np.argmax(depth)), depth.shape)))
        return dataclasses.replace(scene, start=(float(xy[0]), float(xy[1]), scene.start[2]))

    monkeypatch.setattr(scenes, "generate", start_in_furniture)
    scene = scenes.generate("apartment", 0, asset_dir=tmp_path / "probe")
    with pytest.raises(ValueError, match=r"the start \[.*\] m \(world\) is inside an obstacle"):
        PointNavTask(scene.free_map, planar_pose(scene.start[0], scene.start[1], scene.start[2]), 1, 0.36,
                     np.random.default_rng(0))
    rc = cli.main(["run", "--scene", "apartment", "--seed", "0", "--nav", "ompl", "--goals", "1",
                   "--duration", "5", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert all(line.startswith("hsb: error:") for line in err) and "support scan refused" in err[0]
    assert any("m from the robot at the start" in line and "scene/" in line for line in err[1:])
    metrics = next(tmp_path.glob("*/*/metrics.json")).read_text()
    assert '"error"' in metrics  # the episode folder says so too
