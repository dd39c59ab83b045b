"""`mono` (the left camera alone, scored after Sim3 alignment) on a short recorded walk, its two-view
initialization on real frames, and its Sim3 pose graph against the SE3 one on a loop drifting in scale.

One walk is simulated once (apartment seed 1, 12 s, about 3.9 m, default rig and realism) with `mono`
running live and the left images logged losslessly; the tests replay it. The ATE bound is one that a
broken system cannot meet: frames delivered out of order (each odd frame shows the image of two frames
before) or the answer inverted (T_cam_world for T_world_cam) exceed it (test_broken_inputs_fail_the_bound).
The principal point told 5 px off does not: on this walk (mono 1) it gave 45.4 mm against 44.0 mm, which
Sim3 alignment and BA absorb at this length, so it is not among them. The loop-closure tests build a
drifting map in a real MonoSlam and close it through its own code; the Sim3 graph alone is tested too.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.episode import Episode
from harness.metrics.alignment import umeyama
from harness.record import SensorLogReader
from harness.replay import prepare, replay
from harness.spec import EpisodeSpec
from harness.types import Frame
from slam.frontend import OrbFrontend, match_in_window
from slam.keyframe_slam import inv_T
from slam.mono_init import initialize_two_view
from slam.mono_sim3 import optimize_sim3_graph, sim3_scale
from slam.pose_graph import optimize_pose_graph
from slam_faults import FaultySystem

# Sim3 final ATE bound on the 12 s walk (3.85 m of path), metres. Measured with scenes 0.3.0, sensors as
# committed (lossless log): mono 3 36.2 mm (mono 2 29.1 mm, 0.75 % of the path; mono 1 44.0 mm); frames
# out of order 146 mm, the answer inverted 373 mm (mono 2: 123 and 352 mm).
ATE_BOUND_M = 0.07
# rotation_between on the walk's frames 3 apart (frames 30-90): measured median 0.333, max 0.874 deg
ROT_ERR_DEG = 1.2


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    ep = tmp_path_factory.mktemp("rec") / "ep"
    m = Episode(EpisodeSpec(scene="apartment", seed=1, duration_s=12.0, slam="mono", record=True), ep,
                record_image_format="png").run()
    assert m["slam"]["align"] == "sim3"  # a left-camera-only system: scored Sim3
    return ep


def _replay_with(recorded, out, wrap=None):
    log, system, source = prepare(recorded, "mono")
    return replay(recorded, "mono", out, prepared=(log, wrap(system) if wrap else system, source))


def test_tracks_the_walk_within_its_bound_after_sim3_alignment(recorded, tmp_path):
    m = _replay_with(recorded, tmp_path)
    s = m["slam"]
    print({k: s[k] for k in ("ate_rmse_m", "scale", "ate_online_rmse_m", "tracking_lost_frac", "bad_frames_frac")})
    assert s["align"] == "sim3" and s["coverage"] == 1.0
    assert 1e-5 < s["ate_rmse_m"] < ATE_BOUND_M  # an estimate, not ground truth, and a good one
    assert s["scale"] != pytest.approx(1.0, abs=0.05)  # the map has its own unit: the fit had to scale it
    assert s["ate_rot_rotalign_rmse_deg"] < 2.0
    # lost only until the two-view initialization (about half a second of walking), then tracking
    assert 0.0 < s["tracking_lost_frac"] < 0.1


def test_every_frame_is_answered_lost_until_initialized(recorded):
    from slam.mono import MonoSlam

    log = SensorLogReader(recorded)
    system = MonoSlam()
    system.reset(log.rig_nominal)
    statuses = [system.on_frame(f).status.value for f, _ in log.frames(streams=frozenset({"left"}))][:40]
    first = statuses.index("tracking")
    assert 2 <= first <= 15 and set(statuses[:first]) == {"lost"}
    init = system.stats["initializations"][0]
    assert init["frame"] == first and init["points"] >= 100 and init["median_parallax_deg"] >= 1.0


def test_replay_gives_the_live_run_byte_for_byte_and_is_repeatable(recorded, tmp_path):
    _replay_with(recorded, tmp_path / "a")
    _replay_with(recorded, tmp_path / "b")
    live = (recorded / "est_final.tum").read_bytes()
    assert (tmp_path / "a" / "est_final.tum").read_bytes() == live
    assert (tmp_path / "b" / "est_final.tum").read_bytes() == live
    assert (tmp_path / "a" / "est_online.tum").read_bytes() == (recorded / "est_online.tum").read_bytes()


class _Broken(FaultySystem):
    """mono with one thing wrong: the frames out of order, or its answer inverted."""

    def __init__(self, inner, how):
        super().__init__(inner, how)
        self._older: list[np.ndarray] = []

    def alter_frame(self, f):
        if self.how == "out_of_order":
            self._older = (self._older + [f.left])[-3:]
            if f.index % 2 == 1 and len(self._older) == 3:
                f = Frame(f.index, f.t, self._older[0], f.right, f.depth)
        return f


@pytest.mark.parametrize("how", ["out_of_order", "inverted"])
def test_broken_inputs_fail_the_bound(recorded, tmp_path, how):
    s = _replay_with(recorded, tmp_path, wrap=lambda sys_: _Broken(sys_, how))["slam"]
    print(how, s["ate_rmse_m"], s["tracking_lost_frac"])
    assert s["ate_rmse_m"] > ATE_BOUND_M


def test_two_view_initialization_finds_the_true_motion_and_refuses_no_parallax(recorded):
    """Against the first frame, a frame within the first second of walking initializes (the first one
    to pass the parallax checks), with the decomposition that ground truth has (the other hypotheses
    are about 180 deg away in rotation or translation direction); the same frame twice (no parallax,
    pixels shifted 0.3 px) initializes nothing. Measured: frame 6, 5 cm of baseline, 223 points,
    median parallax 1.35 deg; the two-view motion is coarse (0.84 deg rotation error on a 0.67 deg
    rotation, 16 deg translation-direction error): the first BA and tracking refine it."""
    log = SensorLogReader(recorded)
    frames = [(f, gt) for f, gt in log.frames(streams=frozenset({"left"}))][:16]
    K = log.rig_nominal.cameras["left"].intrinsics.K
    fe = OrbFrontend(1000)
    f0, g0 = frames[0]
    a = fe.extract(f0.left)
    for f1, g1 in frames[1:]:
        b = fe.extract(f1.left)
        pi, fi = match_in_window(b, a.uv, a.desc, 80.0, ratio=0.9, k_nearest=20)
        tv = initialize_two_view(a.uv[pi], b.uv[fi], K, fe.scale ** b.octave[fi])
        if tv is not None:
            break
    assert tv is not None and len(tv.good) >= 100 and np.median(tv.parallax_deg) >= 1.0
    G = inv_T(np.asarray(g1["T_world_left_optical"])) @ np.asarray(g0["T_world_left_optical"])  # true T_c1_c0
    dR = G[:3, :3].T @ tv.T_c1_c0[:3, :3]
    rot_err_deg = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    t_true = G[:3, 3] / np.linalg.norm(G[:3, 3])
    dir_err_deg = np.degrees(np.arccos(np.clip(t_true @ tv.T_c1_c0[:3, 3], -1, 1)))
    print(tv.model, rot_err_deg, dir_err_deg, len(tv.good))
    assert rot_err_deg < 1.5 and dir_err_deg < 25.0
    c = fe.extract(f1.left)
    pj, fj = match_in_window(c, b.uv, b.desc, 80.0, ratio=0.9, k_nearest=20)
    assert initialize_two_view(b.uv[pj], c.uv[fj] + 0.3, K, fe.scale ** c.octave[fj]) is None


def _shrinking_chain(gt, drift_per_kf):
    """The estimate of true poses gt chained from their relative poses, whose translation shrinks by
    drift_per_kf a keyframe (a monocular map's scale drift); returns it and each keyframe's unit."""
    est, units = [gt[0]], [1.0]
    for k in range(1, len(gt)):
        rel = inv_T(gt[k - 1]) @ gt[k]
        units.append(units[-1] * (1 - drift_per_kf))
        rel[:3, 3] *= units[-1]
        est.append(est[-1] @ rel)
    return est, units


def _drifting_loop(n: int = 40, drift_per_kf: float = 0.01):
    """Keyframes on a 4 m circle (ground truth, camera looking inward) and their estimate, chained from
    relative poses whose translation shrinks by drift_per_kf a keyframe (a monocular map's scale
    drift), plus the loop's measured Sim3 from the first keyframe to the last."""
    def pose(a):
        T = np.eye(4)
        c, s = np.cos(a), np.sin(a)
        T[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        T[:3, 3] = [2 * np.sin(a), 0, -2 * np.cos(a)]
        return T

    gt = [pose(2 * np.pi * k / n * 0.95) for k in range(n)]
    est, units = _shrinking_chain(gt, drift_per_kf)
    S_loop = inv_T(gt[0]) @ gt[-1]  # true relative pose; the last keyframe's unit is units[-1] of kf 0's
    S_loop[:3, :3] /= units[-1]
    return gt, est, S_loop


def _segment_scale_ratio(p_gt, p_est):
    """Sim3 scale fitted on the second half over that of the first: 1 is a consistent scale."""
    h = len(p_gt) // 2
    s1 = umeyama(p_est[:h], p_gt[:h], with_scale=True).scale
    s2 = umeyama(p_est[h:], p_gt[h:], with_scale=True).scale
    return s2 / s1


def test_the_sim3_pose_graph_recovers_scale_consistency_after_a_loop_closure():
    """A loop of 40 keyframes whose scale shrinks 1 % a keyframe: before the closure the second half's
    scale is 1.22x the first's. The Sim3 graph brings it within 3 % (and the loop's end onto its
    start); the SE3 graph with the same loop (scale dropped) can only bend the path: scale stays off."""
    gt, est, S_loop = _drifting_loop()
    p_gt = np.array([T[:3, 3] for T in gt])
    p_est = np.array([T[:3, 3] for T in est])
    before = _segment_scale_ratio(p_gt, p_est)
    edges = [(i, i + 1) for i in range(len(est) - 1)]
    S_new = optimize_sim3_graph(est, edges, [(0, len(est) - 1, S_loop)])
    after_sim3 = _segment_scale_ratio(p_gt, np.array([S[:3, 3] for S in S_new]))
    T_loop_se3 = S_loop.copy()
    T_loop_se3[:3, :3] /= sim3_scale(S_loop)
    T_se3 = optimize_pose_graph(est, edges, [(0, len(est) - 1, T_loop_se3)])
    after_se3 = _segment_scale_ratio(p_gt, np.array([T[:3, 3] for T in T_se3]))
    print(f"second-half / first-half scale: before {before:.3f}, Sim3 graph {after_sim3:.3f}, SE3 graph {after_se3:.3f}")
    assert before > 1.15
    assert abs(after_sim3 - 1) < 0.03
    assert abs(after_se3 - 1) > 0.1

    def ate(p):
        a = umeyama(p, p_gt, with_scale=True)
        return np.sqrt((((a.scale * p @ a.R.T + a.t) - p_gt) ** 2).sum(1).mean())

    assert ate(np.array([S[:3, 3] for S in S_new])) < 0.3 * ate(p_est)


def _wall_loop(system, n=40, drift_per_kf=0.01, seed=0):
    """A map in `system` as a drifting monocular run would leave it: n keyframes on a 2 m circle
    looking out at a textured cylindrical wall (5 m radius, points with unique random descriptors),
    each keyframe's landmarks the wall points it sees in its own map unit, which shrinks by
    drift_per_kf a keyframe (positions chained from true relative poses so scaled). One frame per
    keyframe. Returns the true keyframe poses and the estimated ones."""
    from slam.frontend import Features
    from slam.map import Keyframe

    rng = np.random.default_rng(seed)
    a_pts = rng.uniform(0, 2 * np.pi, 6000)
    P = np.stack([5 * np.sin(a_pts), rng.uniform(-1.5, 1.5, 6000), -5 * np.cos(a_pts)], 1)
    desc = rng.integers(0, 256, (len(P), 32), dtype=np.uint8)

    def pose(a):  # optical z out along the radius, y down the world's y axis
        T = np.eye(4)
        z, y = np.array([np.sin(a), 0, -np.cos(a)]), np.array([0.0, 1.0, 0.0])
        T[:3, :3] = np.stack([np.cross(y, z), y, z], 1)
        T[:3, 3] = 2 * z
        return T

    gt = [pose(2 * np.pi * k / n * 0.95) for k in range(n)]
    est, units = _shrinking_chain(gt, drift_per_kf)
    K, (w, h) = system.K, system.size
    m = system.map
    for k in range(n):
        p_cam = P @ inv_T(gt[k])[:3, :3].T + inv_T(gt[k])[:3, 3]
        uv = p_cam[:, :2] / p_cam[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
        vis = np.flatnonzero((p_cam[:, 2] > 0.5) & (uv[:, 0] > 0) & (uv[:, 0] < w) & (uv[:, 1] > 0) & (uv[:, 1] < h))
        feats = Features(uv[vis], np.zeros(len(vis), int), desc[vis])
        kf = Keyframe(k, k, est[k].copy(), feats, np.full(len(vis), np.nan), np.full(len(vis), -1))
        m.add_keyframe(kf)
        p_world = (units[k] * p_cam[vis]) @ est[k][:3, :3].T + est[k][:3, 3]
        m.add_landmarks(kf, np.arange(len(vis)), p_world)
        system._frame_refs.append((float(k), k, np.eye(4)))
    system._ref_kf, system._T = n - 1, est[-1].copy()
    return gt, est


def test_mono_loop_closure_recovers_scale_consistency(recorded):
    """Through mono's own loop closure (verification, the scale measured from the landmarks the loop
    keyframe sees in both maps, the Sim3 pose graph, landmarks and frames moved with their keyframes):
    on a loop whose map unit shrinks 1 % a keyframe the second half's Sim3 scale is 1.22x the first's
    before the closure and within 3 % after it, the loop's measured scale is the true 1/0.99^39, and the
    finished trajectory is what finish() returns. keyframe_slam's SE3 closure of the same loop leaves
    the scale drift (the bug this catches: a mono closure that is not scale-aware)."""
    from slam.keyframe_slam import KeyframeSlam
    from slam.mono import MonoSlam

    rig = SensorLogReader(recorded).rig_nominal
    ratios = {}
    for how in ("mono", "se3"):
        system = MonoSlam(loop_max_corr_m=3.0, ba_background=False)
        system.reset(rig)
        gt, est = _wall_loop(system)
        p_gt = np.array([T[:3, 3] for T in gt])
        before = _segment_scale_ratio(p_gt, np.array([T[:3, 3] for T in est]))
        if how == "mono":
            assert system.try_loop(system.map.keyframes[-1], 0) == "accepted"
            measured = system.stats["loop_scale"][0]
            assert measured["pairs"] >= 100 and measured["scale"] == pytest.approx(1 / 0.99 ** 39, rel=0.01)
        else:
            T_loop = system.map.keyframes[0].T_world_cam @ inv_T(gt[0]) @ gt[-1]
            KeyframeSlam._close_loop_edge(system, len(gt) - 1, 0, inv_T(system.map.keyframes[0].T_world_cam) @ T_loop)
        traj = system.finish().matrices()
        ratios[how] = _segment_scale_ratio(p_gt, traj[:, :3, 3])
    print(f"second-half / first-half scale: before {before:.3f}, mono closure {ratios['mono']:.3f}, SE3 {ratios['se3']:.3f}")
    assert before > 1.15
    assert abs(ratios["mono"] - 1) < 0.03
    assert abs(ratios["se3"] - 1) > 0.1


def test_a_restart_from_a_keyframe_without_landmarks_keeps_a_finite_unit(recorded):
    """Culling can leave the reference keyframe with no landmark; a restart then takes its unit from
    the newest keyframe that has some (a NaN unit made every later pose NaN: apartment s1 frame 1264)."""
    from slam.mono import MonoSlam

    system = MonoSlam(ba_background=False)
    system.reset(SensorLogReader(recorded).rig_nominal)
    _wall_loop(system, n=6)
    m = system.map
    expected = system._median_depth(4)
    for lm in m.landmarks_of([5]):
        m.erase_landmark(int(lm))
    assert not np.isfinite(system._median_depth(5))
    assert system._map_unit() == pytest.approx(expected) and np.isfinite(expected)


def test_rotation_between_frames_follows_the_head_where_nothing_triangulates(recorded):
    """While lost, mono turns with the rotation of the features matched to the previous frame
    (slam.mono_init.rotation_between): on the walk's frames, each frame against the one 3 frames
    before (the walk's translation of those 0.2 s left in as the error it makes), within ROT_ERR_DEG
    of the true rotation and closer to it than holding the pose; random second-view pixels give no
    answer."""
    from slam.mono_init import rotation_between

    log = SensorLogReader(recorded)
    frames = [(f, gt) for f, gt in log.frames(streams=frozenset({"left"}))][30:90:3]
    K = log.rig_nominal.cameras["left"].intrinsics.K
    fe = OrbFrontend(1000)
    errs, turns = [], []
    for (f0, g0), (f1, g1) in zip(frames[:-1], frames[1:]):
        a, b = fe.extract(f0.left), fe.extract(f1.left)
        pi, fi = match_in_window(b, a.uv, a.desc, 60.0)
        R, inl = rotation_between(a.uv[pi], b.uv[fi], K)
        G = inv_T(np.asarray(g1["T_world_left_optical"])) @ np.asarray(g0["T_world_left_optical"])  # true T_c1_c0
        dR = G[:3, :3].T @ R
        errs.append(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
        turns.append(np.degrees(np.arccos(np.clip((np.trace(G[:3, :3]) - 1) / 2, -1, 1))))
    print("rotation error deg: median %.3f max %.3f; true rotation median %.3f" % (np.median(errs), np.max(errs), np.median(turns)))
    assert np.max(errs) < ROT_ERR_DEG
    assert np.median(errs) < 0.5 * np.median(turns)  # better than holding the pose (version 3's answer)
    rng = np.random.default_rng(0)
    assert rotation_between(a.uv[pi], rng.uniform(0, 300, (len(pi), 2)), K) is None
