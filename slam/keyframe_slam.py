"""The keyframe SLAM shared by `rgbd` and `stereo`: tracking against a local map, keyframes, local
bundle adjustment, landmark culling, relocalization and loop closure. A subclass says where the depth
of a left-image feature comes from (`feature_depths`: the depth image, or the right image) and, for the
dense fallback, a dense depth image of the frame (`dense_depth`: rgbd's depth image; stereo has none).

Per frame (on_frame, one thread, so all of its CPU time is the process's):
1. ORB features on the left image (slam.frontend).
2. Track: predict the pose (the gyro's rotation, the last step's translation), project the local map's
   landmarks (the reference keyframe, its covisible keyframes and the newest ones), match by
   descriptor in a pixel window, refine from the prediction (PnP RANSAC as the fallback), then project
   again at the found pose in a small window and refine (motion only). A step that jumps further than a
   walking head moves in a frame, or turns away from the gyro's rotation by more than
   `max_gyro_dev_deg`, is refused.
3. Where the features fail (a plain wall): point-to-plane ICP of the dense depth against the previous
   frame, held to the prediction (slam.depth_icp); still `tracking`, and a keyframe from that pose as
   soon as the view has features enough (stats["dense_frames"] counts these frames).
4. Keyframe when the tracked landmarks fall or the camera has moved (parallax): features with depth and
   no landmark become landmarks; every `ba_every` keyframes a local bundle adjustment (slam.local_ba)
   and landmark culling; place recognition (slam.place) and, with loop_closure, loop detection.
5. When tracking and the fallback fail: `lost`, the pose dead-reckoned on the gyro and the walking
   velocity; each lost frame tries the local map, then the whole map (place recognition + PnP),
   refused when the pose found is further from the last good one than walking could take it; success
   says `relocalized`. After `reinit_after_s` of loss the system starts again from a new keyframe.
   With reanchor_reinit that restarted map is kept apart (tracking and local BA use its keyframes
   only) until a relocalization against the old map moves it there rigidly, or a loop joins them.
Loop closure: a new keyframe's best place-recognition candidates outside its covisible neighbourhood
are picked in on_frame, and verified (PnP RANSAC, `loop_min_inliers`, then the candidate's local map)
on copies in the worker thread; the answer is applied when the next keyframe is made, so runs are
deterministic. The correction the loop implies must agree with the odometry (at most
`loop_max_corr_m` + `loop_drift_frac` x path walked since the candidate, and `loop_max_corr_deg`): the
scenes repeat posters on purpose, and a poster elsewhere gives a pose metres away; such a candidate
counts in stats["loop_closures_rejected"]. The path since the candidate may cross reinitializations
(a restarted map is off by the dead reckoning, not by drift per metre): each adds loop_reinit_corr_m to
the translation gate, but such a loop is held until loop_reinit_confirm keyframes found the same world
correction (5 cm, 0.5 deg). With loop_exclude_own the loop pose is measured against the candidate's
local map without the loop keyframe's own neighbourhood (placed by the drift the loop is to measure).
With loop_two_view_deg (stereo's) a loop is refused when the pose of the two keyframes alone (the
candidate's own features at their own depths, PnP to the loop keyframe's pixels) turns from it by more
than that.
An accepted loop adds a Cauchy edge to the keyframe pose graph (slam.pose_graph); the optimized
keyframes carry their landmarks with them.
With fuse_loops the loop keyframe's features matched to old landmarks observe them (their own
landmarks merged into the old ones: ORB-SLAM's fusion), so tracking, local BA and a global BA see the
loop in the map itself; with loop_max_depth_rel a loop whose inliers' measured depths disagree with the
loop pose (median relative misfit) is rejected. With smooth_report the reported pose does not jump when
a local BA or a loop moves the map: it catches up by report_catchup_m / _deg a frame (the map pose, and
finish()'s trajectory, are not smoothed).
finish() (with `global_ba`, off in KeyframeSlam's defaults, on in rgbd's and stereo's (MAP_DEFAULTS);
alone, on apartment s1 with fused loops, it raised the final ATE
from 0.051 to 0.071 m, the keyframes' from 0.051 to 0.083 m, whatever its iterations (2-20), landmark
cap, depth sigma (x0.3-x20) or loop edges (none, Cauchy, Gaussian x1 or x5 tighter: worse, 0.096 m):
the landmarks alone, without the gyro that gated the tracking, hold the keyframes less well than
the odometry + loop pose graph does; with the consecutive keyframes' relative poses as factors too,
global_ba_odom_sigmas, it took that map to 0.026 m) runs one bundle adjustment over every keyframe, and returns every frame's pose
relative to its reference keyframe, composed with the keyframe's final pose. `frame_log` holds, per
frame, (index, status, features, landmarks or depth points tracked, how: init, map, dense, lost,
local, place, reinit), to find where a tour loses track.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import ClassVar

import cv2
import numpy as np

from harness.metrics.so3 import nearest_rotation
from harness.types import Estimate, Frame, ImuSample, RigInfo, TrackingStatus, Trajectory
from slam.depth_icp import DepthCloud, align, make_cloud
from slam.frontend import Features, OrbFrontend, match_descriptors, match_in_window
from slam.local_ba import LocalBA
from slam.map import Keyframe, Map
from slam.place import PlaceDatabase, Vocabulary
from slam.pnp import draw_seed, pnp_ransac, pose_sigmas, refine_from_prior, refine_pose, rotation_angle_rad


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector w (rad)."""
    return cv2.Rodrigues(w.reshape(3, 1))[0]


def rigid(T: np.ndarray) -> np.ndarray:
    """T with its rotation block replaced by the nearest rotation (harness.metrics.so3's polar factor)."""
    out = T.copy()
    out[:3, :3] = nearest_rotation(T[:3, :3])
    return out


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def _roundoff_nudge(draw: int, frame_index: int, size: float = 1e-9) -> np.ndarray:
    """A rigid transform of rotation and translation components ~ size (rad, m), drawn from (draw,
    frame_index): a change of the size of floating-point round-off, to see where a replay goes when
    its arithmetic differs in the last bits."""
    xi = np.random.default_rng([draw, frame_index]).normal(0.0, size, 6)
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[:3])
    T[:3, 3] = xi[3:]
    return T


# rgbd's and stereo's settings (not vio's, though it subclasses stereo) beyond KeyframeSlam's own
# defaults, which keep what mono and vio were measured with. Measured on apartment s1 (scenes 0.3.0) rgbd: fusing the loops'
# landmarks took the final ATE from 0.079 to 0.051 m and removed both wrong closures; the smoothed online
# pose took the bad frames from 3.8 to 3.0 %. The depth check of a loop (loop_max_depth_rel) stays off:
# at 0.04 it rejected a loop 3.4 deg off (median misfit 5.8 %; right ones 0-2.5 %), but the odometry
# then drifted 15 deg past a plain wall with no loop to catch it, the 10 deg gate refused the next
# 35 right loops and the final ATE rose to 0.089 m.
# The global BA in finish() with the keyframes' relative poses as factors (global_ba_odom_sigmas): on
# the same tour's saved map, 0.051 -> 0.026 m (rotation 1.7-2.9 mrad and translation 1-2 cm per
# keyframe pair all gave 0.025-0.028 m; without them 0.071 m, see the module docstring).
# Session 7, measured on office s1 (rgbd, scenes 0.3.0), each alone on version 5: a reinitialization
# after 2 s instead of 1 s (the loss is more often relocalized against the old map first) took the
# final ATE from 1.171 to 0.258 m; the depth-scaled ICP gate (ICP answers of 1.0-1.3 cm rms at 1.0
# depth sigmas, 97 % inliers, had been refused by the 1 cm gate) took lost frames from 5.4 to 2.9 %.
# Keeping a reinitialized map apart until it is re-anchored changed nothing there (1.1711 m; no
# relocalization of that tour lands on the old map while a reinitialized one is young) nor on apartment
# (0.0259 m). Holding a loop across reinitializations for 3 agreeing keyframes accepted stereo office's
# closing loop (0.016 m off the truth; the drift gate had refused it and 8 like it). Off: the
# depth-scaled ICP gate (icp_max_rms_sigma): with it beside the options below, rgbd office rose to
# 2.387 m (lost 2.6 %).
MAP_DEFAULTS = {"fuse_loops": True, "smooth_report": True, "global_ba": True, "global_ba_iterations": 10,
                "global_ba_landmarks": 20000, "global_ba_odom_sigmas": (0.003, 0.003, 0.003, 0.01, 0.01, 0.01)}
# rgbd's beyond MAP_DEFAULTS (version 6; see above for office). Not stereo's: with them stereo scored
# worse on all three tours (apartment 0.138 -> 0.226 m, office 0.668 -> 0.827, warehouse 0.856 -> 1.050:
# without a dense fallback the 2 s before a reinitialization are dead reckoned), so stereo stays version 5.
REINIT_DEFAULTS = {"reanchor_reinit": True, "reinit_after_s": 2.0, "loop_reinit_corr_m": 0.75, "loop_reinit_confirm": 3}
# rgbd's (version 7) and stereo's (version 6) beyond those, not vio's (session 8; measured on office s1,
# scenes 0.3.0): a loop verified against the candidate's local map without the loop keyframe's own
# neighbourhood (with it, verification matched the keyframe to its own landmarks: apartment s1 loops
# of 300-700 inliers measured corrections of 1 mm, and accepted ones were up to 5.0 deg off the truth);
# the pose graph started from the loop's correction spread along the path (from the odometry the
# Cauchy kernel all but ignored corrections of many sigmas); the walking velocity turned with the gyro
# while lost (office s1's two long losses were on curving walks: a fixed world velocity put the camera
# 0.44 and 1.22 m off, turned with the true rotation 0.19 and 0.21 m); a loop pose refused when its
# inliers fix its translation to worse than 6 cm (largest std: apartment s2's one wrong closure, the
# next room's sofa and poster seen through a door, 0.32 m off the truth, had 0.134 m; the right ones
# of apartment s1 and s2 0.005-0.047 m, two more of s1 at 0.073 and 0.111 m were 0.10-0.16 m off).
LOOP_DEFAULTS = {"loop_exclude_own": True, "loop_init_spread": True, "dead_reckon_turn": True, "loop_max_sigma_m": 0.06}


class KeyframeSlam:
    name = "keyframe-slam"
    streams: frozenset[str] = frozenset({"left"})
    oracle = False
    version = "1"
    has_loop_closure = True  # the harness passes loop_closure=False for --no-loop-closure

    # a system's settings beyond the defaults of __init__ below (rgbd, stereo, vio and mono each declare
    # theirs); its own __init__ passes {**self.map_defaults, **options} up, so an explicit option wins
    map_defaults: ClassVar[dict] = {}

    def __init__(self, loop_closure: bool = True, n_features: int = 1000, min_tracked: int = 30,
                 window_px: float = 15.0, refine_window_px: float = 4.0, max_depth_m: float = 6.0,
                 kf_tracked_frac: float = 0.6, kf_min_tracked: int = 120, kf_dist_m: float = 0.3,
                 kf_angle_deg: float = 12.0, max_new_landmarks: int = 1000, ba_window: int = 5, ba_every: int = 3, ba_iterations: int = 4,
                 max_step_m: float = 0.3, max_step_deg: float = 25.0, walk_speed_mps: float = 1.5,
                 reinit_after_s: float = 1.0, loop_min_inliers: int = 40, loop_max_corr_m: float = 0.3,
                 loop_drift_frac: float = 0.03, loop_max_corr_deg: float = 10.0, loop_min_gap_kf: int = 20,
                 ba_background: bool = True, imu_margin_s: float = 0.01, dense_kf_after: int = 3,
                 max_gyro_dev_deg: float = 2.0, max_pred_dev_m: float = 0.1, dense_fallback: bool = True,
                 icp_stride: int = 8, icp_min_inliers: int = 400, icp_max_rms_m: float = 0.01,
                 icp_prior_sigmas: tuple[float, ...] = (0.005, 0.005, 0.005, 0.01, 0.01, 0.01),
                 icp_depth_sigma_coeff: float = 0.0015, global_ba: bool = False, global_ba_iterations: int = 8,
                 global_ba_landmarks: int = 8000, loop_drift_deg_per_m: float = 0.0,
                 loop_max_depth_rel: float = float("inf"), fuse_loops: bool = False, smooth_report: bool = False,
                 report_catchup_m: float = 0.004, report_catchup_deg: float = 0.15,
                 global_ba_loop_sigma_scale: float = 1.0, global_ba_loop_robust: bool = True,
                 global_ba_odom_sigmas: tuple[float, ...] | None = None, reanchor_reinit: bool = False,
                 icp_max_rms_sigma: float | None = None, icp_min_inlier_frac: float = 0.0,
                 loop_reinit_corr_m: float = 0.0, loop_reinit_confirm: int = 3, loop_exclude_own: bool = False,
                 dead_reckon_turn: bool = False, loop_init_spread: bool = False,
                 loop_max_sigma_m: float = float("inf"), loop_max_sigma_deg: float = float("inf"),
                 replay_draw: int = 0, loop_two_view_deg: float = float("inf"), loop_two_view_min_inliers: int = 25,
                 dense_walk_prior: bool = False, loop_two_view_required: bool = False):
        self.options = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        # options added since the bench's kept replays, listed only where they change something, so that
        # those replays' keys (scripts/bench_slam.py: version + options) stay valid for every system
        if replay_draw == 0:
            del self.options["replay_draw"]
        if not np.isfinite(loop_two_view_deg):
            del self.options["loop_two_view_deg"], self.options["loop_two_view_min_inliers"]
        if not dense_walk_prior:
            del self.options["dense_walk_prior"]
        if not loop_two_view_required:
            del self.options["loop_two_view_required"]
        self.options["icp_prior_sigmas"] = list(icp_prior_sigmas)
        self.loop_closure = loop_closure
        self.min_tracked, self.window_px, self.refine_window_px = min_tracked, window_px, refine_window_px
        self.max_depth_m = max_depth_m
        self.kf_tracked_frac, self.kf_min_tracked = kf_tracked_frac, kf_min_tracked
        self.kf_dist_m, self.kf_angle_rad = kf_dist_m, np.radians(kf_angle_deg)
        self.max_new_landmarks = max_new_landmarks
        self.ba_window, self.ba_every, self.ba_iterations = ba_window, ba_every, ba_iterations
        self.max_step_m, self.max_step_rad = max_step_m, np.radians(max_step_deg)
        self.walk_speed_mps, self.reinit_after_s = walk_speed_mps, reinit_after_s
        self.loop_min_inliers, self.loop_max_corr_m = loop_min_inliers, loop_max_corr_m
        self.loop_drift_frac, self.loop_max_corr_rad = loop_drift_frac, np.radians(loop_max_corr_deg)
        self.loop_drift_rad_per_m = np.radians(loop_drift_deg_per_m)
        self.loop_max_depth_rel = loop_max_depth_rel  # median relative depth misfit of a loop's inliers
        self.fuse_loops = fuse_loops
        # the reported (online) pose does not jump when the map moves under it (a local BA's answer, a
        # loop closure): it catches up with the map's pose by at most these per frame
        self.smooth_report = smooth_report
        self.report_catchup_m, self.report_catchup_rad = report_catchup_m, np.radians(report_catchup_deg)
        self.loop_min_gap_kf = loop_min_gap_kf
        self.ba_background = ba_background
        self.imu_margin_s = imu_margin_s  # > any camera-IMU time offset
        self.dense_kf_after = dense_kf_after  # frames tracked densely before a keyframe is tried
        # a tracked step whose rotation leaves the gyro's by more than this is a wrong PnP answer
        # (measured on apartment s1, scenes 0.3.0: 4-24 deg jumps with 75-95 "inliers" after a plain
        # wall, while the gyro's rotation is good to a few tenths of a degree a frame)
        self.max_gyro_dev_rad = np.radians(max_gyro_dev_deg)
        self.max_pred_dev_m = max_pred_dev_m  # a walking head's step departs from constant velocity by ~1 cm
        self.dense_fallback, self.icp_stride = dense_fallback, icp_stride
        # the dense fallback's translation predicted by the walking velocity the features last measured
        # (held, turned with the gyro), not by the last step: a plain wall leaves ICP a direction it
        # cannot see, where the last-step prediction fed each answer's error into the next
        self.dense_walk_prior = dense_walk_prior
        self.icp_min_inliers, self.icp_max_rms_m = icp_min_inliers, icp_max_rms_m
        # per frame, rotation (rad) then translation (m): the gyro's rotation is good to a fraction of
        # a degree a frame, the walking velocity's translation to about a centimetre
        self.icp_prior_sigmas = np.asarray(icp_prior_sigmas, float)
        self.icp_depth_sigma_coeff = icp_depth_sigma_coeff  # depth sigma = coeff * z^2 (m)
        self.icp_max_rms_sigma, self.icp_min_inlier_frac = icp_max_rms_sigma, icp_min_inlier_frac
        self.global_ba, self.global_ba_iterations = global_ba, global_ba_iterations
        self.global_ba_landmarks = global_ba_landmarks
        self.global_ba_loop_sigma_scale, self.global_ba_loop_robust = global_ba_loop_sigma_scale, global_ba_loop_robust
        # per consecutive keyframe pair, rotation (rad) then translation (m): the global BA keeps the
        # relative poses that tracking (gyro-gated) and the pose graph gave them, within these
        self.global_ba_odom_sigmas = None if global_ba_odom_sigmas is None else np.asarray(global_ba_odom_sigmas, float)
        if global_ba_odom_sigmas is not None:
            self.options["global_ba_odom_sigmas"] = list(global_ba_odom_sigmas)
        # a relocalization against the map from before a reinitialization moves the keyframes made
        # since (and their landmarks) rigidly into that map (_reanchor_segment)
        self.reanchor_reinit = reanchor_reinit
        self.loop_exclude_own = loop_exclude_own
        self.dead_reckon_turn = dead_reckon_turn
        self.loop_init_spread = loop_init_spread
        # a loop pose whose inliers fix its translation (largest std, m) or rotation (deg) less well
        # than these is refused
        self.loop_max_sigma_m, self.loop_max_sigma_deg = loop_max_sigma_m, loop_max_sigma_deg
        # a loop pose refused when the two-view pose (the candidate keyframe's own features at their own
        # depths, PnP to the loop keyframe's pixels; with at least loop_two_view_min_inliers) turns away
        # from it by more than loop_two_view_deg (_two_view_pose)
        self.loop_two_view_deg, self.loop_two_view_min_inliers = loop_two_view_deg, loop_two_view_min_inliers
        # and with loop_two_view_required, refused when the two views share too few inliers to check it
        # (off everywhere: on stereo 7, session 11, --look-around 60 0.0682 -> 0.0603 m with its one wrong
        # loop refused, apartment s1 0.1015 -> 0.0594 m; not measured on the other tours yet)
        self.loop_two_view_required = loop_two_view_required
        # the drift gate's allowance per reinitialization on the path since the candidate (a
        # reinitialized map starts from the dead-reckoned pose), and how many loops must agree on it
        self.loop_reinit_corr_m, self.loop_reinit_confirm = loop_reinit_corr_m, loop_reinit_confirm
        # another draw of the same replay (scripts/bench_slam.py --draws measures the spread): 0 the
        # default; k reseeds every PnP RANSAC (slam.pnp.draw_seed) and nudges each frame's motion prior
        # by a round-off-sized 1e-9 rad / 1e-9 m (_roundoff_nudge). The RANSAC seed alone moved nothing:
        # OpenCV refits the pose on the consensus set, so a draw that finds the same inliers gives the
        # same pose to the bit (office s1 rgbd, draw 1001: est_final.tum identical to draw 0's)
        self.replay_draw = replay_draw
        self.frontend = OrbFrontend(n_features)
        self.vocab = Vocabulary.load()

    # --------------------------------------------------------------------------------- contract
    def reset(self, rig: RigInfo) -> None:
        self._check_rig(rig)
        intr = rig.cameras["left"].intrinsics
        self.K = intr.K
        self.size = (intr.width, intr.height)
        self.depth_range = rig.depth_range_m
        self.baseline_m = self._baseline(rig)
        self.fxb = self.K[0, 0] * self.baseline_m
        self.map = Map()
        self._ba_pool = ThreadPoolExecutor(1, thread_name_prefix="local-ba") if self.ba_background else None
        self._ba_job = None
        self._loop_job = None  # a loop verification in the worker, applied at the next keyframe
        self.db = PlaceDatabase(len(self.vocab))
        self.ba = LocalBA(self.K, self.baseline_m, self.frontend.scale, self._disparity_sigma_px(),
                          iterations=self.ba_iterations)
        self.sigma_of_octave = self.frontend.scale ** np.arange(16)
        self.R_imu_cam = rig.cameras["left"].T_imu_cam[:3, :3].copy()
        self._t_imu: float | None = None  # time up to which the gyro's rotation has been taken
        self._imu_buf: list[tuple[float, np.ndarray]] = []  # (t, gyro rad/s) not integrated yet
        self._T = np.eye(4)  # T_world_cam of the last frame
        self._O = np.eye(4)  # reported pose = self._T @ self._O (smooth_report: a correction not caught up yet)
        self._velocity = np.eye(4)  # T_prev_cam^-1 T_cam of the last tracked step
        self._v_world = np.zeros(3)  # smoothed camera displacement per frame, world frame (m)
        self._ref_kf = -1
        self._segment_kf: int | None = None  # first keyframe of the map restarted by the last reinitialization
        self._reinit_kfs: list[int] = []  # every reinitialization's first keyframe
        self._held_loops: list[tuple[int, np.ndarray]] = []  # (keyframe's frame, world correction) held
        self._lost_since: float | None = None
        self._frames_dense = 0  # frames in a row tracked by dense_track
        self._gyro_step = False  # the last prediction's rotation came from the gyro
        self._prev_frame: Frame | None = None  # the dense fallback's reference frame, and its cloud
        self._prev_cloud: DepthCloud | None = None
        self._cur_cloud: DepthCloud | None = None
        self._t_last_good = 0.0
        self._frames_since_kf = 0
        self._kf_since_ba = 0
        self._tracked_at_kf = 0
        self._loop_edges: list[tuple[int, int, np.ndarray]] = []
        self._last_loop_kf = -10**9
        self._frame_refs: list[tuple[float, int, np.ndarray]] = []  # (t, ref keyframe, T_kf_cam)
        # per frame (frame index, status, ORB features, landmarks tracked, how the pose was found:
        # init, map, wide, dense, lost, local, place, reinit): where a tour loses track and why
        self.frame_log: list[tuple[int, str, int, int, str]] = []
        self._n_tracked, self._via = 0, ""
        self.stats = {"loop_closures": 0, "loop_closures_rejected": 0, "loop_candidates_unverified": 0,
                      "relocalizations": 0, "reinitializations": 0, "keyframes": 0, "landmarks": 0, "dense_frames": 0,
                      "local_ba_runs": 0, "loop_closure_pairs": [], "ba_thread_cpu_s": 0.0,
                      "on_frame_cpu_s": 0.0, "on_frame_cpu_ms": [], "loop_checks": [], "loop_fused_landmarks": 0,
                      "reanchored_segments": 0}

    def on_imu(self, sample: ImuSample) -> None:
        # kept until a frame comes at least imu_margin_s after it: a live run delivers a frame (stamped
        # with the camera's time offset) before IMU samples a few ms older than its stamp, a replay in
        # stamp order, and both must see the same samples (same seed, same trajectory)
        self._imu_buf.append((float(sample.t), np.asarray(sample.gyro, float).copy()))

    def on_frame(self, frame: Frame) -> Estimate:
        if frame.left is None:
            raise ValueError(f"{self.name}: frame {frame.index} has no left image")
        c0 = time.thread_time()  # this thread's CPU: a BA worker's is counted apart (ba_thread_cpu_s)
        est = self._on_frame(frame)
        cpu = time.thread_time() - c0
        self.stats["on_frame_cpu_s"] += cpu
        self.stats["on_frame_cpu_ms"].append(round(1e3 * cpu, 3))
        return est

    def _on_frame(self, frame: Frame) -> Estimate:
        feats = self.frontend.extract(frame.left)
        self._step_pred = self._predicted_step(frame.t)
        if self.replay_draw:
            self._step_pred = self._step_pred @ _roundoff_nudge(self.replay_draw, frame.index)
        self._n_tracked, self._via = 0, "lost"
        if self._ref_kf < 0:
            status = self._initialize(frame, feats)
        elif self._lost_since is None:
            status = self._track_and_map(frame, feats)
        else:
            status = self._recover(frame, feats)
        self._frame_done(frame)
        ref = max(self._ref_kf, 0)
        T_kf = self.map.keyframes[ref].T_world_cam if self.map.keyframes else np.eye(4)
        self._frame_refs.append((frame.t, ref, inv_T(T_kf) @ self._T))
        self.frame_log.append((frame.index, status.value, len(feats), self._n_tracked, self._via))
        if not self.smooth_report:
            return Estimate(self._T.copy(), status)
        self._catch_up()
        return Estimate(self._T @ self._O, status)

    def _absorb_correction(self, T_before: np.ndarray) -> None:
        """The map moved the current pose from T_before to self._T: with smooth_report the reported
        pose stays where it was and catches up over the next frames (_catch_up)."""
        if self.smooth_report:
            self._O = inv_T(self._T) @ T_before @ self._O

    def _catch_up(self) -> None:
        """Shrink the reported pose's offset from the map's by report_catchup_m / _deg (one frame's)."""
        t = self._O[:3, 3]
        n = np.linalg.norm(t)
        w = cv2.Rodrigues(self._O[:3, :3])[0].ravel()
        a = np.linalg.norm(w)
        O = np.eye(4)
        O[:3, 3] = t * (1 - self.report_catchup_m / n) if n > self.report_catchup_m else 0.0
        O[:3, :3] = so3_exp(w * (1 - self.report_catchup_rad / a)) if a > self.report_catchup_rad else np.eye(3)
        self._O = O

    def finish(self) -> Trajectory:
        self._join_ba()
        self._join_loop()
        if self._ba_pool is not None:
            self._ba_pool.shutdown()
            self._ba_pool = None
        if self.global_ba and len(self.map.keyframes) >= 3:
            self._global_ba()
        kfs = self.map.keyframes
        T = [(kfs[r].T_world_cam if kfs else np.eye(4)) @ T_kc for _, r, T_kc in self._frame_refs]
        self.stats["keyframes"] = len(kfs)
        self.stats["landmarks"] = int(self.map.alive[: self.map.n_landmarks].sum())
        return Trajectory.from_matrices(np.array([t for t, _, _ in self._frame_refs]), np.array(T).reshape(-1, 4, 4))

    # ------------------------------------------------------------------------- subclass hooks
    def _check_rig(self, rig: RigInfo) -> None:
        pass

    def _baseline(self, rig: RigInfo) -> float:
        raise NotImplementedError

    def _disparity_sigma_px(self) -> float:
        """Sigma (px) of a feature's disparity u - u_right (after reset: self.fxb is known)."""
        raise NotImplementedError

    def feature_depths(self, frame: Frame, feats: Features) -> tuple[np.ndarray, np.ndarray]:
        """(z (N,) metres, u_right (N,) px) of the left features, NaN where unknown."""
        raise NotImplementedError

    def dense_depth(self, frame: Frame) -> np.ndarray | None:
        """A planar z-depth image (m, 0 = none) of the left camera for dense_track, or None."""
        return None

    # ------------------------------------------------------------------------- dense fallback
    def _cloud_of(self, frame: Frame) -> DepthCloud | None:
        z = self.dense_depth(frame)
        return None if z is None else make_cloud(z, self.K, self.depth_range, self.icp_stride)

    def dense_track(self, frame: Frame, T_pred: np.ndarray) -> np.ndarray | None:
        """T_world_cam of this frame where the features failed: point-to-plane ICP of its dense depth
        against the previous frame's (slam.depth_icp), from and held to the prediction T_pred (the
        gyro's rotation, the walking velocity); accepted with at least icp_min_inliers points within icp_max_rms_m rms of the surface (or the
        depth-scaled gate, _icp_refusal). None without dense depth or when ICP fails too."""
        if not self.dense_fallback or self._prev_frame is None:
            return None
        if self._prev_cloud is None:
            self._prev_cloud = self._cloud_of(self._prev_frame)
        self._cur_cloud = self._cloud_of(frame)
        if self._prev_cloud is None or self._cur_cloud is None:
            return None
        T_prev = self._T  # the previous frame's pose: its cloud's
        res = align(self._prev_cloud, self._cur_cloud, inv_T(T_prev) @ T_pred, self.icp_prior_sigmas,
                    depth_sigma_coeff=self.icp_depth_sigma_coeff)
        why = self._icp_refusal(res)
        T = None if res is None else T_prev @ res.T_ref_cur
        if why is None and not (np.isfinite(T).all() and self._plausible_step(T, T_prev, 1)
                                and self._agrees_with_gyro(T, T_prev)):
            why = "step"
        if why is not None:
            # (frame, why, inliers, rms m, rms in depth sigmas, inlier fraction): where the fallback fails
            self.stats.setdefault("dense_refused", []).append(
                (frame.index, why) + (() if res is None else (res.n_inliers, round(res.rms_m, 4),
                                                              round(res.rms_sigma, 3), round(res.inlier_frac, 3))))
            return None
        self._n_tracked = res.n_inliers
        # kept a rotation: inv_T's transpose is the inverse of a rotation only, and a dense stretch
        # composes each pose with its own inverse (the ICP's guess is T_prev^-1 T_pred), so a round-off
        # error in det(R) tripled a frame there, and each local BA's answer squared it again (measured
        # on office s1: det 1 + 1.7e-6 at frame 1128 in a dense stretch, 14.6 by frame 1464, then,
        # with the velocity turned by R R^T while lost, non-finite poses at frame 1504)
        return rigid(T)

    def _icp_refusal(self, res) -> str | None:
        """Why an ICP answer is refused (None: accepted): no answer, too few inliers, or too far from
        the surface: rms over icp_max_rms_m, or with icp_max_rms_sigma set, rms over that many depth
        sigmas (coeff x z^2, so a far wall's noisier depth is judged by its own noise) or fewer than
        icp_min_inlier_frac of the associated points within 2.5 sigma."""
        if res is None:
            return "none"
        if res.n_inliers < self.icp_min_inliers:
            return "inliers"
        if self.icp_max_rms_sigma is None:
            return "rms" if res.rms_m > self.icp_max_rms_m else None
        if res.rms_sigma > self.icp_max_rms_sigma or res.inlier_frac < self.icp_min_inlier_frac:
            return "rms_sigma"
        return None

    def _frame_done(self, frame: Frame) -> None:
        """End of on_frame: this frame is the next one's dense reference (its cloud made only if used)."""
        self._prev_frame, self._prev_cloud, self._cur_cloud = frame, self._cur_cloud, None

    def _landmarks_created(self, kf: Keyframe, feat_idx: np.ndarray, lm_ids: np.ndarray) -> None:
        """Called when keyframe kf made landmarks lm_ids at its features feat_idx, before loop
        detection and local BA (mono adds the other keyframe of each triangulated pair here)."""

    # ------------------------------------------------------------------------------- internals
    def _initialize(self, frame: Frame, feats: Features) -> TrackingStatus:
        if self._new_keyframe(frame, feats, np.full(len(feats), -1), min_new=50) is None:
            return TrackingStatus.LOST
        self._via = "init"
        return TrackingStatus.TRACKING

    def _predicted_step(self, t_frame: float) -> np.ndarray:
        """T_prev_cam^-1 T_cam expected for the frame at t_frame: the last step's translation and, where
        gyro samples came since the last frame, their rotation (else the last step's). Each sample
        holds over the interval since the one before it; those within imu_margin_s of the frame wait
        for the next one, and the newest used is held on to t_frame."""
        step = self._velocity.copy()
        n = sum(1 for t, _ in self._imu_buf if t <= t_frame - self.imu_margin_s)
        if n:
            dR = np.eye(3)
            for t, w in self._imu_buf[:n]:
                if self._t_imu is not None and t > self._t_imu:
                    dR = dR @ so3_exp(w * (t - self._t_imu))
                self._t_imu = t if self._t_imu is None else max(t, self._t_imu)
            if t_frame > self._t_imu:
                dR = dR @ so3_exp(self._imu_buf[n - 1][1] * (t_frame - self._t_imu))
                self._t_imu = t_frame
            del self._imu_buf[:n]
            step[:3, :3] = self.R_imu_cam.T @ dR @ self.R_imu_cam
        self._gyro_step = bool(n)
        return step

    def _track_and_map(self, frame: Frame, feats: Features) -> TrackingStatus:
        T_pred = self._T @ self._step_pred
        res = self._track_local_map(feats, T_pred, self._ref_kf, self.window_px, T_last=self._T)
        if res is None:
            res = self._track_local_map(feats, self._T, self._ref_kf, 3 * self.window_px, T_last=self._T)
        if res is None or not self._plausible_step(res[0], self._T, 1):
            T_dense = self.dense_track(frame, self._walk_prediction(T_pred) if self.dense_walk_prior else T_pred)
            if T_dense is not None:
                return self._track_dense(frame, feats, T_dense)
            self._lost_since = frame.t
            self._t_last_good = self._frame_refs[-1][0] if self._frame_refs else frame.t
            self._dead_reckon()
            return TrackingStatus.LOST
        self._frames_dense = 0
        self._n_tracked, self._via = res[2], "map"
        self._accept(res[0])
        self._maybe_keyframe(frame, feats, res[1])
        return TrackingStatus.TRACKING

    def _track_dense(self, frame: Frame, feats: Features, T_dense: np.ndarray) -> TrackingStatus:
        """The features failed, the depth did not (dense_track found T_dense): track on, and start a
        keyframe from this pose as soon as the view has enough features for one (a new part of the room)."""
        self._via = "dense"
        self.stats["dense_frames"] += 1
        self._accept(T_dense, walk=not self.dense_walk_prior)
        self._frames_dense += 1
        if self._frames_dense >= self.dense_kf_after:
            if self._new_keyframe(frame, feats, np.full(len(feats), -1), min_new=self.min_tracked + 20) is not None:
                self._frames_dense = 0
        return TrackingStatus.TRACKING

    def _recover(self, frame: Frame, feats: Features) -> TrackingStatus:
        self._dead_reckon()
        self._gyro_step = False  # the held pose has taken the gyro's rotation: no step to check
        # the local map at the held pose first (a short loss: a blurred or covered frame), then the
        # whole map by place recognition
        res = self._track_local_map(feats, self._T, self._ref_kf, 3 * self.window_px, T_last=self._T)
        self._via = "local"
        if res is None:
            res = self._relocalize(frame, feats)
            self._via = "place"
        if res is not None:
            self._n_tracked = res[2]
            self.stats["relocalizations"] += 1
            self._lost_since = None
            self._velocity = np.eye(4)
            T_held, self._T = self._T, res[0]
            self._frames_since_kf = 0
            if self.reanchor_reinit:
                self._reanchor_segment(T_held)
            return TrackingStatus.RELOCALIZED
        if frame.t - self._lost_since >= self.reinit_after_s:
            # start again at the held pose: a new keyframe that the pose graph links to the last one
            kf_id = self._new_keyframe(frame, feats, np.full(len(feats), -1), min_new=50)
            if kf_id is not None:
                self._segment_kf = kf_id
                self._reinit_kfs.append(kf_id)
                self.stats["reinitializations"] += 1
                self._via = "reinit"
                self._lost_since = None
                self._velocity = np.eye(4)
        return TrackingStatus.LOST

    def _local_map_keyframes(self, ref_kf: int) -> list[int]:
        """The keyframes whose landmarks tracking against ref_kf projects: Map.local_keyframes, and
        with reanchor_reinit, while a reinitialized map is not yet anchored to the old one, only those
        of ref_kf's side (the two disagree by the dead reckoning's error: tracking both at once bends
        the pose between them)."""
        ids = self.map.local_keyframes(ref_kf)
        s = self._segment_kf
        if not self.reanchor_reinit or s is None:
            return ids
        return [k for k in ids if (k >= s) == (ref_kf >= s)]

    def _reanchor_segment(self, T_held: np.ndarray) -> None:
        """A relocalization (now self._T, at self._ref_kf) against the map from before the last
        reinitialization: the keyframes made since it, and their landmarks, were placed from the
        dead-reckoned pose T_held and are moved by the same rigid correction (self._T T_held^-1), so
        that the local map is one map again. Measured on office s1 (scenes 0.3.0): a reinitialization
        0.15 m / 2.7 deg off, relocalized 3 frames later against the old map; tracking the two maps
        at once then turned the camera 13 deg off the truth in 65 frames."""
        s = self._segment_kf
        if s is None or self._ref_kf >= s:
            return
        self._segment_kf = None
        self._join_ba()  # a local BA of the segment lands before the segment moves
        C = self._T @ inv_T(T_held)  # world correction: where the old map puts what the segment held
        m = self.map
        for k in m.keyframes[s:]:
            k.T_world_cam = C @ k.T_world_cam
        n = m.n_landmarks
        sel = np.flatnonzero(m.first_kf[:n] >= s)
        m.pos_world[sel] = m.pos_world[sel] @ C[:3, :3].T + C[:3, 3]
        self.stats["reanchored_segments"] += 1

    def _dead_reckon(self) -> None:
        """While blind: the gyro's rotation (as the motion prior has it) and the smoothed walking
        velocity, so that a reinitialization starts near the truth. Measured on apartment s1 (a turn
        to a plain wall, 17 frames lost): the last step's translation extrapolated put the camera
        0.7 m off, the gyro held the rotation within 2.6 deg."""
        T = self._T.copy()
        T[:3, :3] = self._T[:3, :3] @ self._step_pred[:3, :3]
        if self.dead_reckon_turn:
            # a walk that curves turns the head with it: the velocity turns with the gyro's rotation
            self._v_world = T[:3, :3] @ self._T[:3, :3].T @ self._v_world
        T[:3, 3] = self._T[:3, 3] + self._v_world
        self._T = T

    def _walk_prediction(self, T_pred: np.ndarray) -> np.ndarray:
        """T_pred (the gyro's rotation) moved by the smoothed walking velocity instead of the last step."""
        T = T_pred.copy()
        T[:3, 3] = self._T[:3, 3] + self._v_world
        return T

    def _accept(self, T_world_cam: np.ndarray, walk: bool = True) -> None:
        # world-frame displacement per frame, averaged over about 10 frames (a walking pace, not
        # one step's jitter); not walk (dense_walk_prior's dense frames): held, turned as the head turns
        if walk:
            self._v_world += 0.1 * ((T_world_cam[:3, 3] - self._T[:3, 3]) - self._v_world)
        elif self.dead_reckon_turn:
            self._v_world = T_world_cam[:3, :3] @ self._T[:3, :3].T @ self._v_world
        self._velocity = inv_T(self._T) @ T_world_cam
        self._T = T_world_cam
        self._frames_since_kf += 1

    def _plausible_step(self, T_new: np.ndarray, T_old: np.ndarray, frames: float) -> bool:
        step = inv_T(T_old) @ T_new
        return (np.linalg.norm(step[:3, 3]) <= self.max_step_m * frames
                and rotation_angle_rad(step[:3, :3]) <= self.max_step_rad * frames)

    def _agrees_with_gyro(self, T_new: np.ndarray, T_last: np.ndarray) -> bool:
        """The step T_last -> T_new turns as the gyro says (within max_gyro_dev_deg) and moves within
        max_pred_dev_m of the predicted step; true without gyro (nothing to check against)."""
        if not self._gyro_step:
            return True
        dev = inv_T(self._step_pred) @ inv_T(T_last) @ T_new
        return (rotation_angle_rad(dev[:3, :3]) <= self.max_gyro_dev_rad
                and np.linalg.norm(dev[:3, 3]) <= self.max_pred_dev_m)

    def _project(self, T_world_cam: np.ndarray, lms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """uv (M,2) of landmarks lms at pose T_world_cam and a mask of those inside the image, ahead."""
        return self._project_points(T_world_cam, self.map.pos_world[lms])

    def _project_points(self, T_world_cam: np.ndarray, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """uv (M,2) of world points p_world (M,3) at pose T_world_cam and a mask of those inside the
        image, ahead."""
        T_cw = inv_T(T_world_cam)
        p = p_world @ T_cw[:3, :3].T + T_cw[:3, 3]
        z = p[:, 2]
        zs = np.where(z > 1e-3, z, 1.0)
        uv = np.stack([self.K[0, 0] * p[:, 0] / zs + self.K[0, 2], self.K[1, 1] * p[:, 1] / zs + self.K[1, 2]], 1)
        w, h = self.size
        ok = (z > 0.1) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        return uv, ok

    def _match_and_refine(self, feats: Features, lms: np.ndarray, T_world_cam: np.ndarray, radius: float,
                          ransac: bool, prior: bool = False):
        """(T_world_cam, feature -> landmark ids (N,), n inliers, landmarks in view) or None. ransac: PnP
        RANSAC on the matches; prior: refinement from T_world_cam with loose gates first (tracking);
        neither: the final tight refinement."""
        res = self._match_and_refine_points(feats, self.map.pos_world[lms], self.map.desc[lms], T_world_cam,
                                            radius, ransac, prior)
        if res is None:
            return None
        T, feat_pt, n, in_view = res
        return T, np.where(feat_pt >= 0, lms[np.maximum(feat_pt, 0)], -1), n, lms[in_view]

    def _match_and_refine_points(self, feats: Features, p_world: np.ndarray, desc: np.ndarray,
                                 T_world_cam: np.ndarray, radius: float, ransac: bool, prior: bool = False):
        """_match_and_refine on points given as arrays (p_world (M,3), desc (M,32)), touching no map
        (a loop verification in the worker thread): (T_world_cam, feature -> point index (N,) or -1,
        n inliers, indices of the points in view) or None."""
        uv_pred, vis = self._project_points(T_world_cam, p_world)
        cand = np.flatnonzero(vis)
        pi, fi = match_in_window(feats, uv_pred[vis], desc[cand], radius)
        if len(pi) < self.min_tracked:
            return None
        p, uv = p_world[cand[pi]], feats.uv[fi]
        sigma = self.sigma_of_octave[feats.octave[fi]]
        if ransac:
            res = pnp_ransac(p, uv, sigma, self.K, self.min_tracked, seed=draw_seed(self.replay_draw, uv))
            if res is None:
                return None
            T_cw, inl = res
        elif prior:
            T_cw, inl = refine_from_prior(inv_T(T_world_cam), p, uv, sigma, self.K)
        else:
            T_cw, inl = refine_pose(inv_T(T_world_cam), p, uv, sigma, self.K)
        if inl.sum() < self.min_tracked:
            return None
        feat_pt = np.full(len(feats), -1)
        feat_pt[fi[inl]] = cand[pi[inl]]
        return inv_T(T_cw), feat_pt, int(inl.sum()), cand

    def _track_local_map(self, feats: Features, T_guess: np.ndarray, ref_kf: int, radius: float,
                         T_last: np.ndarray | None = None):
        """Pose and feature -> landmark ids against the local map of ref_kf, or None. With T_last
        (tracking: T_guess is a prediction from it) the pose is refined from the prediction first and
        PnP RANSAC is the fallback; either answer must be a plausible step from T_last."""
        lms = self.map.landmarks_of(self._local_map_keyframes(ref_kf))
        first = None
        def plausible(res):
            return T_last is None or (self._plausible_step(res[0], T_last, 1) and self._agrees_with_gyro(res[0], T_last))

        if T_last is not None:
            first = self._match_and_refine(feats, lms, T_guess, radius, ransac=False, prior=True)
            if first is not None and not plausible(first):
                first = None
        if first is None:
            first = self._match_and_refine(feats, lms, T_guess, radius, ransac=True)
            if first is not None and not plausible(first):
                first = None
        if first is None:
            return None
        second = self._match_and_refine(feats, lms, first[0], self.refine_window_px, ransac=False)
        best = second if second is not None and second[2] >= first[2] and plausible(second) else first
        T, feat_lm, n, cand = best
        self.map.n_visible[cand] += 1
        self.map.n_found[feat_lm[feat_lm >= 0]] += 1
        return T, feat_lm, n

    def _maybe_keyframe(self, frame: Frame, feats: Features, feat_lm: np.ndarray) -> None:
        n = int((feat_lm >= 0).sum())
        step = inv_T(self.map.keyframes[self._ref_kf].T_world_cam) @ self._T
        need = (n < self.kf_tracked_frac * self._tracked_at_kf or n < self.kf_min_tracked
                or np.linalg.norm(step[:3, 3]) > self.kf_dist_m or rotation_angle_rad(step[:3, :3]) > self.kf_angle_rad)
        if need and (self._frames_since_kf >= 2 or n < 2 * self.min_tracked):
            self._new_keyframe(frame, feats, feat_lm)

    def _new_keyframe(self, frame: Frame, feats: Features, feat_lm: np.ndarray, min_new: int = 0) -> int | None:
        z, u_right = self.feature_depths(frame, feats)
        new = np.flatnonzero((feat_lm < 0) & np.isfinite(z) & (z > self.depth_range[0]) & (z < self.max_depth_m))
        if len(new) < min_new:
            return None
        self._join_ba()  # the last keyframe's BA lands here, before this keyframe builds on the map
        self._join_loop()  # and its loop verification (a closure moves self._T with the map)
        feat_lm = feat_lm.copy()
        feat_lm[(feat_lm >= 0) & ~self.map.alive[np.maximum(feat_lm, 0)]] = -1  # culled meanwhile
        new = new[np.argsort(z[new], kind="stable")[: self.max_new_landmarks]]  # the nearest: best depth
        m = self.map
        kf = Keyframe(len(m.keyframes), frame.index, self._T.copy(), feats, u_right, feat_lm.copy())
        kf.bow = self.vocab.bow(feats.desc)
        m.add_keyframe(kf)
        uv = feats.uv[new]
        p_cam = np.stack([(uv[:, 0] - self.K[0, 2]) * z[new] / self.K[0, 0],
                          (uv[:, 1] - self.K[1, 2]) * z[new] / self.K[1, 1], z[new]], 1)
        ids = m.add_landmarks(kf, new, p_cam @ kf.T_world_cam[:3, :3].T + kf.T_world_cam[:3, 3])
        self._landmarks_created(kf, new, ids)
        self._ref_kf = kf.id
        self._frames_since_kf = 0
        self._tracked_at_kf = max(int((feat_lm >= 0).sum()), len(new))
        if self.loop_closure:
            self._detect_loop(kf)
        self.db.add(kf.id, kf.bow)
        self._kf_since_ba += 1
        if self._kf_since_ba >= self.ba_every and len(m.keyframes) >= 2:
            self._local_ba()
        return kf.id

    def _local_ba(self) -> None:
        """Start a local BA of the newest keyframes. In the background (ba_background) its answer is
        applied at the next keyframe (or loop closure, or finish), waiting for it there if need be:
        the same points whatever the thread's speed, so the same seed gives the same trajectory."""
        m = self.map
        window = list(range(max(0, len(m.keyframes) - self.ba_window), len(m.keyframes)))
        if self.reanchor_reinit and self._segment_kf is not None:
            # a reinitialized map not yet anchored shares no landmark with the old one: alone in the
            # window (its oldest keyframe fixed), else nothing would hold it in place
            window = [k for k in window if k >= self._segment_kf] or window
        problem = self._ba_problem(window)
        self._kf_since_ba = 0
        self.stats["local_ba_runs"] += 1
        if self._ba_pool is None:
            self._apply_ba(self.ba.solve(problem))
        else:
            self._ba_job = self._ba_pool.submit(self.ba.solve, problem)

    def _ba_problem(self, window: list[int]):
        """The local BA's snapshot of keyframes `window` (a subclass adds its own factors: vio's IMU)."""
        return self.ba.snapshot(self.map, window)

    def _global_ba(self) -> None:
        """One bundle adjustment of every keyframe (keyframe 0 fixed) and the global_ba_landmarks most
        observed landmarks: after the pose graph has bent the keyframes into place, the landmarks and
        poses are made consistent again (frames move with their reference keyframes)."""
        from dataclasses import replace

        from slam.pose_graph import LOOP_SIGMAS

        ba = LocalBA(self.K, self.baseline_m, self.frontend.scale, self._disparity_sigma_px(),
                     iterations=self.global_ba_iterations)
        pb = ba.snapshot(self.map, list(range(len(self.map.keyframes))), 0, self.global_ba_landmarks)
        # the loops' relative poses too (Cauchy): the landmarks alone hold a loop only where they were fused
        between = [(i, j, T, LOOP_SIGMAS * self.global_ba_loop_sigma_scale, self.global_ba_loop_robust)
                   for i, j, T in self._loop_edges]
        if self.global_ba_odom_sigmas is not None:
            kfs = self.map.keyframes
            between += [(i, i + 1, inv_T(kfs[i].T_world_cam) @ kfs[i + 1].T_world_cam, self.global_ba_odom_sigmas, False)
                        for i in range(len(kfs) - 1)]
        pb = replace(pb, between=tuple(between))
        res = ba.solve(pb)
        ba.apply(self.map, res)
        self.stats["global_ba_cpu_s"] = res.cpu_s

    def _join_ba(self) -> None:
        """Apply the local BA in flight, if any (waits for it)."""
        if self._ba_job is not None:
            job, self._ba_job = self._ba_job, None
            self._apply_ba(job.result())

    def _apply_ba(self, res) -> None:
        m = self.map
        T_ref_before = m.keyframes[self._ref_kf].T_world_cam.copy()
        self.ba.apply(m, res)
        m.cull(len(m.keyframes) - 1)
        # the current pose was tracked against the map before the solve: move it with its keyframe
        T_cur_before = self._T
        self._T = m.keyframes[self._ref_kf].T_world_cam @ inv_T(T_ref_before) @ self._T
        self._absorb_correction(T_cur_before)
        self.stats["ba_thread_cpu_s"] += res.cpu_s

    # ------------------------------------------------------------------ relocalization and loops
    def _verify_against(self, feats: Features, cand_kf: int, min_inliers: int):
        """PnP of feats against keyframe cand_kf's landmarks, confirmed by tracking its local map:
        (T_world_cam, feat_lm, n) or None. The candidate's own landmarks only, and a loose ratio test:
        against a whole neighbourhood the ratio test drowns in look-alike descriptors."""
        kf = self.map.keyframes[cand_kf]
        lms = kf.lm_ids[kf.lm_ids >= 0]
        lms = lms[self.map.alive[lms]]
        fi, li = match_descriptors(feats.desc, self.map.desc[lms], ratio=0.9, max_hamming=80)
        if len(fi) < min_inliers // 2:
            return None
        res = pnp_ransac(self.map.pos_world[lms[li]], feats.uv[fi], self.sigma_of_octave[feats.octave[fi]],
                         self.K, min_inliers // 2, iterations=300, seed=draw_seed(self.replay_draw, feats.uv[fi]))
        if res is None:
            return None
        tracked = self._track_local_map(feats, inv_T(res[0]), cand_kf, self.refine_window_px)
        if tracked is None or tracked[2] < min_inliers:
            return None
        return tracked

    def _relocalize(self, frame: Frame, feats: Features):
        if len(feats) < self.min_tracked:
            return None
        bow = self.vocab.bow(feats.desc)
        reach = self.max_step_m + self.walk_speed_mps * (frame.t - self._t_last_good)
        for kf_id, _ in self.db.query(bow, top=3, min_score=0.01):
            res = self._verify_against(feats, kf_id, self.min_tracked + 20)
            if res is None:
                continue
            if np.linalg.norm(res[0][:3, 3] - self._T[:3, 3]) > reach:
                continue  # somewhere walking could not have taken us: an aliased place
            self._ref_kf = kf_id
            return res
        return None

    def _detect_loop(self, kf: Keyframe) -> None:
        """Loop detection for a new keyframe: its place-recognition candidates are picked here, their
        geometric verification (PnP, the costly part) runs on copies in the worker thread
        (ba_background) and its answer is applied when the next keyframe is made (or at finish): the
        same point whatever the thread's speed, so runs stay deterministic; without the worker it is
        applied at once."""
        m = self.map
        if kf.id - self._last_loop_kf < 5:
            return
        near = set(m.local_keyframes(kf.id, 30, self.loop_min_gap_kf))
        neighbours = [k for k in kf.covis if k in near]
        # ORB-SLAM's threshold: a candidate must look at least as alike as the least alike neighbour
        min_score = min((float(m.keyframes[k].bow @ kf.bow) for k in neighbours), default=0.05)
        cands = [c for c, _ in self.db.query(kf.bow, top=2, exclude=near, min_score=max(min_score, 0.05))
                 if c <= kf.id - self.loop_min_gap_kf]
        if not cands:
            return
        queries = [self._loop_query(kf, c) for c in cands]
        if self._ba_pool is None:
            self._apply_loop_outcomes(self._verify_loops(queries))
        else:
            self._loop_job = self._ba_pool.submit(self._verify_loops, queries)

    def _join_loop(self) -> None:
        """Apply the loop verification in flight, if any (waits for it)."""
        if self._loop_job is not None:
            job, self._loop_job = self._loop_job, None
            self._apply_loop_outcomes(job.result())

    def _loop_query(self, kf: Keyframe, cand: int) -> dict:
        """What verifying candidate keyframe cand for kf reads, copied out of the map: kf's features and
        pose, the candidate's pose and its own landmarks, its local map's landmarks, and the path
        walked between them (m)."""
        m = self.map
        own = m.keyframes[cand].lm_ids
        own = own[own >= 0]
        own = own[m.alive[own]]
        local_kfs = m.local_keyframes(cand)
        if self.loop_exclude_own:
            # not kf's own neighbourhood (what a loop candidate may not be): placed by the drift the
            # loop is to measure, its landmarks match kf where kf already is and pull the loop pose there
            own_kfs = set(m.local_keyframes(kf.id, 30, self.loop_min_gap_kf))
            local_kfs = [k for k in local_kfs if k not in own_kfs]
        local = m.landmarks_of(local_kfs)
        p = np.array([k.T_world_cam[:3, 3] for k in m.keyframes[cand: kf.id + 1]])
        return {"kf": kf.id, "cand": cand, "feats": kf.feats, "T_kf": kf.T_world_cam.copy(),
                "T_cand": m.keyframes[cand].T_world_cam.copy(),
                "own_p": m.pos_world[own].copy(), "own_desc": m.desc[own].copy(),
                "local_p": m.pos_world[local].copy(), "local_desc": m.desc[local].copy(), "local_ids": local,
                "u_right": kf.u_right.copy(), "kf_frame": kf.frame_index, "cand_frame": m.keyframes[cand].frame_index,
                "cand_feats": m.keyframes[cand].feats, "cand_u_right": m.keyframes[cand].u_right.copy(),
                "walked_m": float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0,
                "reinits": sum(1 for r in self._reinit_kfs if cand < r <= kf.id)}

    def _loop_gate(self, corr: np.ndarray, walked_m: float, reinits: int = 0) -> bool:
        """Whether the correction corr (T_kf_now^-1 T_kf_loop) that a loop implies is one the odometry
        could have drifted: translation within loop_max_corr_m + loop_drift_frac x walked, rotation
        within loop_max_corr_deg + loop_drift_deg_per_m x walked (the gyro-held rotation drifts little:
        a repeated poster seen from a wrong place turns the correction by degrees)."""
        return bool(np.linalg.norm(corr[:3, 3]) <= (self.loop_max_corr_m + self.loop_drift_frac * walked_m
                                                    + self.loop_reinit_corr_m * reinits)
                    and rotation_angle_rad(corr[:3, :3]) <= self.loop_max_corr_rad + self.loop_drift_rad_per_m * walked_m)

    def _depth_agreement(self, q: dict, T_loop: np.ndarray, feat_pt: np.ndarray) -> float:
        """Median |z_measured - z_loop| / z over the loop's inliers that have their own depth (the
        keyframe's depth image or stereo pair): z_loop is the old landmark's depth at the loop pose.
        A right loop agrees to the depth noise (a few %); NaN without depths to compare."""
        fi = np.flatnonzero(feat_pt >= 0)
        disp = q["feats"].uv[fi, 0] - q["u_right"][fi]
        ok = np.isfinite(disp) & (disp > 0)
        if ok.sum() < 10:
            return float("nan")
        z_meas = self.fxb / disp[ok]
        T_cw = inv_T(T_loop)
        z_loop = q["local_p"][feat_pt[fi[ok]]] @ T_cw[2, :3] + T_cw[2, 3]
        return float(np.median(np.abs(z_meas - z_loop) / z_meas))

    def _two_view_pose(self, q: dict) -> tuple[np.ndarray | None, int]:
        """T_cand_kf from the two keyframes alone: the candidate's features with a depth of their own
        (its depth image or stereo pair, in its camera frame) matched by descriptor to the loop
        keyframe's, PnP RANSAC; (None, 0) with fewer than loop_two_view_min_inliers. Free of the map,
        so a check on the map's loop pose: on stereo office s3 (session 10) the accepted loops 2-5 deg
        off the truth, with rotation stds of 0.4-0.6 deg, were 2.2-4.7 deg from this pose, which was
        0.4-1.5 deg off; right loops 0.1-1.3 deg from it."""
        cf = q["cand_feats"]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = self.fxb / (cf.uv[:, 0] - q["cand_u_right"])
        has_z = np.flatnonzero(np.isfinite(z) & (z > 0))
        fi, ci = match_descriptors(q["feats"].desc, cf.desc[has_z], ratio=0.9, max_hamming=80)
        need = self.loop_two_view_min_inliers
        if len(fi) < need:
            return None, 0
        ci = has_z[ci]
        p_cand = (np.c_[cf.uv[ci], np.ones(len(ci))] @ np.linalg.inv(self.K).T) * z[ci, None]
        res = pnp_ransac(p_cand, q["feats"].uv[fi], self.sigma_of_octave[q["feats"].octave[fi]], self.K, need,
                         iterations=300, seed=draw_seed(self.replay_draw, q["feats"].uv[fi]))
        return (None, 0) if res is None else (inv_T(res[0]), int(res[1].sum()))

    def _verify_loops(self, queries: list[dict]) -> list[tuple]:
        """Verify candidates in order until one is accepted (touches no shared state: safe in the
        worker). Each outcome: (kf, cand, "accepted" | "rejected" | "unverified", T_cand_kf or None,
        what the check saw: a dict with inliers, corr_m, corr_deg, walked_m, depth_rel, and for an
        accepted loop feat_lm, the old landmark id matched by each of kf's features or -1)."""
        out = []
        for q in queries:
            found = self._verify_points_detail(q["feats"], q["own_p"], q["own_desc"], q["local_p"], q["local_desc"],
                                               self.loop_min_inliers)
            if found is None:
                out.append((q["kf"], q["cand"], "unverified", None, {}))
                continue
            T_loop, n_inl, feat_pt = found
            corr = inv_T(q["T_kf"]) @ T_loop  # where the old map puts this keyframe, from where it is
            depth_rel = self._depth_agreement(q, T_loop, feat_pt)
            fi = np.flatnonzero(feat_pt >= 0)
            sig_rot, sig_m = pose_sigmas(inv_T(T_loop), q["local_p"][feat_pt[fi]],
                                         self.sigma_of_octave[q["feats"].octave[fi]], self.K)
            sig_deg = float(np.degrees(sig_rot))
            T_cand_kf = inv_T(q["T_cand"]) @ T_loop
            info = {"kf_frame": q["kf_frame"], "cand_frame": q["cand_frame"], "inliers": n_inl,
                    "corr_m": float(np.linalg.norm(corr[:3, 3])),
                    "corr_deg": float(np.degrees(rotation_angle_rad(corr[:3, :3]))), "walked_m": q["walked_m"],
                    "depth_rel": depth_rel if np.isfinite(depth_rel) else None,
                    "sigma_m": sig_m, "sigma_deg": sig_deg,
                    "T_cand_kf": T_cand_kf.tolist()}
            two_view_deg = 0.0
            if np.isfinite(self.loop_two_view_deg):
                T2, n2 = self._two_view_pose(q)
                if T2 is not None:
                    two_view_deg = float(np.degrees(rotation_angle_rad(T2[:3, :3].T @ T_cand_kf[:3, :3])))
                    info.update(two_view_inliers=n2, two_view_deg=two_view_deg)
                elif self.loop_two_view_required:
                    two_view_deg = float("inf")
            if (depth_rel > self.loop_max_depth_rel or sig_m > self.loop_max_sigma_m
                    or sig_deg > self.loop_max_sigma_deg or two_view_deg > self.loop_two_view_deg
                    or not self._loop_gate(corr, q["walked_m"], q.get("reinits", 0))):
                out.append((q["kf"], q["cand"], "rejected", None, info))  # an aliased place (a repeated poster)
                continue
            info["feat_lm"] = np.where(feat_pt >= 0, q["local_ids"][np.maximum(feat_pt, 0)], -1)
            if not self._loop_gate(corr, q["walked_m"]):
                # within the drift gate only thanks to the reinitializations crossed: held until
                # loop_reinit_confirm keyframes have found the same correction (_apply_loop_outcomes)
                info["C_world"] = T_loop @ inv_T(q["T_kf"])
                out.append((q["kf"], q["cand"], "held", T_cand_kf, info))
                continue
            out.append((q["kf"], q["cand"], "accepted", T_cand_kf, info))
            break
        return out

    def _apply_loop_outcomes(self, outcomes) -> str | None:
        """Count the outcomes and close the accepted loop; returns the last outcome's verdict."""
        verdict = None
        for kf_id, cand, verdict, T_cand_kf, *rest in outcomes:
            info = rest[0] if rest else {}
            if verdict == "held":
                verdict = self._confirm_held_loop(info)
            if verdict != "unverified":
                self.stats["loop_checks"].append({"verdict": verdict, **{k: v for k, v in info.items()
                                                                          if k not in ("feat_lm", "C_world")}})
            if verdict == "unverified":
                self.stats["loop_candidates_unverified"] += 1
            elif verdict == "rejected":
                self.stats["loop_closures_rejected"] += 1
            else:
                self._close_loop_edge(kf_id, cand, T_cand_kf, feat_lm=info.get("feat_lm"))
        return verdict

    def _confirm_held_loop(self, info: dict) -> str:
        """A loop beyond the drift gate but within its reinitialization allowance: "accepted" once
        loop_reinit_confirm loops held so far (this one included) found the same world correction
        (within 5 cm and 0.5 deg: a drifted map is off by one rigid move; a repeated poster seen from
        elsewhere agrees too, so this holds only after a reinitialization, where the dead reckoning's
        error is not bounded by the drift per metre), else "rejected" (and kept for the next)."""
        C, kf = info["C_world"], info["kf_frame"]
        same = {k for k, H in self._held_loops if np.linalg.norm(H[:3, 3] - C[:3, 3]) <= 0.05
                and rotation_angle_rad(H[:3, :3].T @ C[:3, :3]) <= np.radians(0.5)} | {kf}
        self._held_loops.append((kf, C))
        return "accepted" if len(same) >= self.loop_reinit_confirm else "rejected"

    def _verify_points(self, feats: Features, own_p: np.ndarray, own_desc: np.ndarray, local_p: np.ndarray,
                       local_desc: np.ndarray, min_inliers: int) -> np.ndarray | None:
        """T_world_cam of feats from a candidate keyframe's own landmarks (brute-force matches with a
        loose ratio test, PnP RANSAC), confirmed by the candidate's local map (at least min_inliers
        after a tight window match and refinement), or None."""
        found = self._verify_points_detail(feats, own_p, own_desc, local_p, local_desc, min_inliers)
        return None if found is None else found[0]

    def _verify_points_detail(self, feats: Features, own_p: np.ndarray, own_desc: np.ndarray, local_p: np.ndarray,
                              local_desc: np.ndarray, min_inliers: int):
        """_verify_points with what it found: (T_world_cam, inliers, feature -> local point index or -1)."""
        fi, li = match_descriptors(feats.desc, own_desc, ratio=0.9, max_hamming=80)
        if len(fi) < min_inliers // 2:
            return None
        res = pnp_ransac(own_p[li], feats.uv[fi], self.sigma_of_octave[feats.octave[fi]], self.K,
                         min_inliers // 2, iterations=300, seed=draw_seed(self.replay_draw, feats.uv[fi]))
        if res is None:
            return None
        first = self._match_and_refine_points(feats, local_p, local_desc, inv_T(res[0]), self.refine_window_px,
                                              ransac=True)
        if first is None:
            return None
        second = self._match_and_refine_points(feats, local_p, local_desc, first[0], self.refine_window_px,
                                               ransac=False)
        best = second if second is not None and second[2] >= first[2] else first
        return (best[0], best[2], best[1]) if best[2] >= min_inliers else None

    def try_loop(self, kf: Keyframe, cand: int) -> str:
        """Verify loop candidate keyframe cand for keyframe kf now, in this thread; close the loop when
        it holds. Returns "accepted", "rejected" (verified by PnP but inconsistent with the odometry:
        an aliased place) or "unverified" (too few PnP inliers)."""
        return self._apply_loop_outcomes(self._verify_loops([self._loop_query(kf, cand)]))

    def _fuse(self, kf_id: int, feat_lm: np.ndarray) -> int:
        """Keyframe kf_id's features matched to old landmarks feat_lm (-1: none) observe them: a feature
        without a landmark gains the observation, one with a landmark of its own has it merged into the
        old one (ORB-SLAM's loop fusion). Returns the number of landmarks fused."""
        m, kf, n = self.map, self.map.keyframes[kf_id], 0
        for fi in np.flatnonzero(feat_lm >= 0):
            old, cur = int(feat_lm[fi]), int(kf.lm_ids[fi])
            if old >= m.n_landmarks or not m.alive[old] or old == cur or kf_id in m.obs[old]:
                continue
            if cur < 0:
                m.add_observation(old, kf_id, int(fi))
            else:
                m.merge_landmark(old, cur)
            n += 1
        return n

    @staticmethod
    def _spread_loop_correction(T_world_kf: list[np.ndarray], cand: int, kf_id: int, T_cand_kf: np.ndarray) -> list[np.ndarray]:
        """The pose graph's starting point for a loop cand -> kf_id: the world correction that puts
        kf_id where the loop measured it, applied in full to kf_id and those after it and in part (the
        fraction of the path walked since cand, along the SE3 geodesic) to the keyframes between. From
        the uncorrected poses, the loop's Cauchy kernel sees a residual of many sigmas and all but
        ignores it (a 1.5 m correction over 400 keyframes was applied as 0.12 m)."""
        import gtsam

        C = T_world_kf[cand] @ T_cand_kf @ inv_T(T_world_kf[kf_id])
        xi = gtsam.Pose3.Logmap(gtsam.Pose3(C))
        p = np.array([T[:3, 3] for T in T_world_kf[cand: kf_id + 1]])
        walked = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
        frac = walked / walked[-1] if walked[-1] > 0 else np.ones(len(walked))
        out = [T.copy() for T in T_world_kf]
        for k in range(cand + 1, len(T_world_kf)):
            a = frac[k - cand] if k <= kf_id else 1.0
            out[k] = gtsam.Pose3.Expmap(a * xi).matrix() @ T_world_kf[k]
        return out

    def _close_loop(self, kf: Keyframe, cand: int, T_world_cam_loop: np.ndarray) -> None:
        """Close the loop kf -> cand where the old map puts kf at T_world_cam_loop."""
        self._close_loop_edge(kf.id, cand, inv_T(self.map.keyframes[cand].T_world_cam) @ T_world_cam_loop)

    def _close_loop_edge(self, kf_id: int, cand: int, T_cand_kf: np.ndarray, feat_lm: np.ndarray | None = None) -> None:
        """Add the loop edge cand -> kf_id (measured T_cand_kf), optimize the pose graph, move the
        landmarks with their first keyframe and the current pose with its reference keyframe; with
        feat_lm (kf_id's features -> the old landmarks the loop matched) and fuse_loops, those landmarks
        are fused with kf_id's own, so the map (its later tracking, local and global BA) holds the loop."""
        from slam.pose_graph import optimize_pose_graph

        self._join_ba()
        m = self.map
        T_cur_before = self._T.copy()
        T_old = [k.T_world_cam.copy() for k in m.keyframes]
        self._loop_edges.append((cand, kf_id, T_cand_kf))
        odom = [(i, i + 1) for i in range(len(T_old) - 1)]
        odom += [(i, j) for i, k in enumerate(m.keyframes) for j, w in k.covis.items() if j > i + 1 and w >= 100]
        T_init = self._spread_loop_correction(T_old, cand, kf_id, T_cand_kf) if self.loop_init_spread else T_old
        T_new = optimize_pose_graph(T_old, odom, self._loop_edges, T_init=T_init)
        n = m.n_landmarks
        first = m.first_kf[:n]
        delta = np.array([T_new[i] @ inv_T(T_old[i]) for i in range(len(T_old))])  # world correction per kf
        D = delta[first]
        m.pos_world[:n] = np.einsum("nij,nj->ni", D[:, :3, :3], m.pos_world[:n]) + D[:, :3, 3]
        for k, T in zip(m.keyframes, T_new):
            k.T_world_cam = T
        self._T = delta[self._ref_kf] @ self._T
        self._absorb_correction(T_cur_before)
        if feat_lm is not None and self.fuse_loops:
            self.stats["loop_fused_landmarks"] += self._fuse(kf_id, feat_lm)
        self._last_loop_kf = kf_id
        if self._segment_kf is not None and cand < self._segment_kf <= kf_id:
            self._segment_kf = None  # the pose graph has placed the reinitialized map in the old one
        self.stats["loop_closures"] += 1
        # (older frame, newer frame, measured T_old_new) so that a benchmark can judge it against truth
        self.stats["loop_closure_pairs"].append((m.keyframes[cand].frame_index, m.keyframes[kf_id].frame_index,
                                                 T_cand_kf.tolist()))
