"""Through a real episode: a SLAM system that answers less from finish() never scores better, and what
it left out is counted (slam.coverage, slam.final_filled_frac) beside its lost fraction."""

from __future__ import annotations

import numpy as np
import pytest

import slam.registry
from harness.episode import Episode
from harness.spec import EpisodeSpec
from harness.types import Estimate, TrackingStatus, Trajectory
from slam.oracle import OracleSlam


class DriftingOracle(OracleSlam):
    """Ground truth with a yaw drift of 0.05 deg per frame about the start (a VO-like error), every
    tenth frame reported lost; finish() answers only its first `keep` poses (None: all)."""

    name = "drifting_oracle"
    keep: int | None = None

    def on_frame(self, frame):
        est = super().on_frame(frame)
        a = np.deg2rad(0.05) * frame.index
        D = np.eye(4)
        D[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]  # about the camera's y (down)
        self._T[-1] = D @ est.T_world_cam
        status = TrackingStatus.LOST if frame.index % 10 == 9 else TrackingStatus.TRACKING
        return Estimate(self._T[-1], status)

    def finish(self) -> Trajectory:
        full = super().finish()
        k = len(full) if self.keep is None else self.keep
        return Trajectory(full.t[:k], full.xyz[:k], full.quat_xyzw[:k])


def run_with_keep(keep, tmp_path, monkeypatch) -> dict:
    cls = type("Keep", (DriftingOracle,), {"keep": keep})
    real_create = slam.registry.create
    monkeypatch.setattr(slam.registry, "create", lambda name, **kw: cls() if name == "oracle" else real_create(name, **kw))
    spec = EpisodeSpec(scene="apartment", seed=3, tour_length_m=6.0, duration_s=12.0)
    return Episode(spec, tmp_path / f"keep-{keep}").run()["slam"]


def test_answering_fewer_final_poses_or_none_never_scores_better(tmp_path, monkeypatch):
    full = run_with_keep(None, tmp_path, monkeypatch)
    assert full["ate_rmse_m"] > 0.02 and full["final_filled_frac"] == 0.0 and full["coverage"] == 1.0
    assert full["tracking_lost_frac"] == pytest.approx(0.1, abs=0.01)
    for keep in (20, 0):
        short = run_with_keep(keep, tmp_path, monkeypatch)
        # the left-out frames are scored with the same online poses: the score equals the full answer's
        assert short["ate_rmse_m"] == pytest.approx(full["ate_rmse_m"], rel=1e-9)
        assert short["final_filled_frac"] == pytest.approx(1.0 - short["coverage"]) and short["final_filled_frac"] > 0.85
        assert short["tracking_lost_frac"] == full["tracking_lost_frac"]
