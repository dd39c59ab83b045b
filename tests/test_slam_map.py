"""The map-based systems (`rgbd`, `stereo`) and the floor (`seed-vo`) on a short recorded walk.

One walk is simulated and recorded once (office seed 1, 8 s, default rig, its default realism) with
`rgbd` running live; the tests replay it. Each bound below is one a broken system cannot meet: the
depth scaled by 1.05, the principal point told 5 px off, or the answer inverted each exceed it (shown
in test_broken_inputs_fail_the_bound).
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.episode import Episode
from harness.replay import prepare, replay
from harness.spec import EpisodeSpec
from harness.types import CameraCalib, CameraIntrinsics, Frame, ImuNoise, RigInfo
from slam.keyframe_slam import inv_T
from slam.map import Keyframe
from slam.rgbd import RgbdSlam
from slam.stereo import StereoSlam
from slam_faults import FaultySystem

# final ATE bounds on the 8 s walk (about 2.5 m of path), metres. Measured with scenes 0.3.0, sensors
# 0.3.0, rgbd/stereo version 5: rgbd 6.8 mm (broken: depth x1.05 27.4, principal point +5 px 27.8,
# inverted 55.6), stereo 10.8 mm (principal point 34.1, inverted 57.1), seed-vo 0.118 m.
ATE_BOUND_M = {"rgbd": 0.012, "stereo": 0.02, "seed-vo": 0.5}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    ep = tmp_path_factory.mktemp("rec") / "ep"
    Episode(EpisodeSpec(scene="office", seed=1, duration_s=8.0, slam="rgbd", record=True), ep,
            extra_streams=frozenset({"right"}), record_image_format="png").run()
    return ep


def _replay_with(recorded, out, name, wrap=None):
    log, system, source = prepare(recorded, name)
    return replay(recorded, name, out, prepared=(log, wrap(system) if wrap else system, source))["slam"]


@pytest.mark.parametrize("name", ["rgbd", "stereo", "seed-vo"])
def test_tracks_the_walk_within_its_bound(recorded, tmp_path, name):
    s = _replay_with(recorded, tmp_path, name)
    print(name, {k: s[k] for k in ("ate_rmse_m", "ate_online_rmse_m", "rpe_trans_rmse_m", "tracking_lost_frac")})
    assert s["coverage"] == 1.0
    assert 1e-5 < s["ate_rmse_m"] < ATE_BOUND_M[name]  # an estimate, not ground truth, and a good one
    if name != "seed-vo":
        assert s["tracking_lost_frac"] == 0.0 and s["ate_rot_rotalign_rmse_deg"] < 1.0


def test_replay_gives_the_live_run_byte_for_byte_and_is_repeatable(recorded, tmp_path):
    _replay_with(recorded, tmp_path / "a", "rgbd")
    _replay_with(recorded, tmp_path / "b", "rgbd")
    live = (recorded / "est_final.tum").read_bytes()
    assert (tmp_path / "a" / "est_final.tum").read_bytes() == live
    assert (tmp_path / "b" / "est_final.tum").read_bytes() == live


class _Broken(FaultySystem):
    """A system with one thing wrong: depth scaled, principal point told wrong, or its answer inverted."""

    def alter_rig(self, rig):
        if self.how != "principal_point":
            return rig
        left = rig.cameras["left"]
        i = left.intrinsics
        bad = CameraIntrinsics(i.width, i.height, i.fx, i.fy, i.cx + 5.0, i.cy)
        cams = dict(rig.cameras, left=CameraCalib("left", bad, left.T_imu_cam))
        if "right" in cams:
            r = cams["right"]
            cams["right"] = CameraCalib("right", bad, r.T_imu_cam)
        return RigInfo(cams, rig.camera_rate_hz, rig.imu_rate_hz, rig.imu_noise, rig.has_depth,
                       rig.has_right, rig.has_imu, rig.gravity_mps2, rig.depth_range_m)

    def alter_frame(self, f):
        if self.how == "depth_scale" and f.depth is not None:
            return Frame(f.index, f.t, f.left, f.right, f.depth * 1.05)
        return f


@pytest.mark.parametrize("name,how", [("rgbd", "depth_scale"), ("rgbd", "principal_point"), ("rgbd", "inverted"),
                                      ("stereo", "principal_point"), ("stereo", "inverted")])
def test_broken_inputs_fail_the_bound(recorded, tmp_path, name, how):
    s = _replay_with(recorded, tmp_path, name, wrap=lambda sys_: _Broken(sys_, how))
    print(name, how, s["ate_rmse_m"], s["ate_online_rmse_m"])
    assert s["ate_rmse_m"] > ATE_BOUND_M[name]


def _frames(recorded, streams):
    from harness.record import SensorLogReader

    return [f for f, _ in SensorLogReader(recorded).frames(streams=frozenset(streams))]


def test_blank_frames_say_lost_and_the_next_good_frames_relocalized(recorded):
    """The camera covered for one frame, then for 3 s (the walk paused meanwhile: the frames after
    the gap are the recorded ones, later in time): lost while covered, relocalized on the next good
    frame, at the pose ground truth gives it, and tracking from then on."""
    from harness.record import SensorLogReader

    log = SensorLogReader(recorded)
    frames = [(f, gt) for f, gt in log.frames(streams=frozenset({"left", "depth"}))]
    dt = 1.0 / log.rig_nominal.camera_rate_hz
    for blank_frames in (1, 45):  # one frame, then 3 s at 15 Hz
        system = RgbdSlam()
        system.reset(log.rig_nominal)
        statuses, est = [], {}
        for f, _ in frames:
            if f.index == 50:
                for b in range(blank_frames):
                    blank = np.zeros_like(f.left)
                    statuses.append(system.on_frame(Frame(f.index + b, f.t + b * dt, blank, None,
                                                          np.zeros_like(f.depth))).status.value)
            shift = blank_frames if f.index >= 50 else 0
            e = system.on_frame(Frame(f.index + shift, f.t + shift * dt, f.left, None, f.depth))
            statuses.append(e.status.value)
            est[f.index] = e.T_world_cam
        assert statuses[:50] == ["tracking"] * 50
        assert statuses[50:50 + blank_frames] == ["lost"] * blank_frames
        assert statuses[50 + blank_frames] == "relocalized"
        # On scenes 0.2.0 the frame after the relocalization is lost once more and relocalized again
        # (measured: l r l r t ... for both gaps), then it tracks to the end: a weakness to mend (the
        # first track after a relocalization), not hidden here.
        after = statuses[51 + blank_frames:]
        assert after.count("lost") <= 1 and set(after[5:]) == {"tracking"}
        assert 1 <= system.stats["relocalizations"] <= 2
        # the relocalized pose is where the camera is: ground truth relative to frame 0
        G0, G50 = (np.asarray(frames[k][1]["T_world_left_optical"]) for k in (0, 50))
        err = np.linalg.norm((inv_T(G0) @ G50)[:3, 3] - (inv_T(est[0]) @ est[50])[:3, 3])
        assert err < 0.02, err


def _replay_to_best_view(recorded, system):
    """Replay the recorded walk into system; return its keyframe with the most landmarks (the first
    view of this walk faces a plain wall), that keyframe's frame, and the frame's features with their
    depths and right-image columns."""
    from harness.record import SensorLogReader

    log = SensorLogReader(recorded)
    system.reset(log.rig_nominal)
    frames = {}
    for f, _ in log.frames(streams=frozenset({"left", "depth"})):
        system.on_frame(f)
        frames[f.index] = f
    m = system.map
    cand = max(range(len(m.keyframes)), key=lambda i: int(np.sum(m.keyframes[i].lm_ids >= 0)))
    seen = frames[m.keyframes[cand].frame_index]
    feats = system.frontend.extract(seen.left)
    z, ur = system.feature_depths(seen, feats)
    return cand, seen, feats, z, ur


def test_a_repeated_place_far_from_the_odometry_is_rejected_and_the_true_one_accepted(recorded):
    system = RgbdSlam(loop_min_gap_kf=1, loop_max_depth_rel=0.04)  # the depth check on
    cand, seen, feats, z, ur = _replay_to_best_view(recorded, system)
    m = system.map
    # that view again, as a repeated poster would show it: once where the odometry says the camera
    # is (a true revisit), once 2 m away (the same appearance at another place), and once in place but
    # with depths 10 % off what the loop pose puts there (the depth check: a poster at another distance)
    ur_far = feats.uv[:, 0] - system.fxb / (1.1 * z)
    for offset_m, u_right, want in ((2.0, ur, "rejected"), (0.0, ur_far, "rejected"), (0.0, ur, "accepted")):
        T = m.keyframes[cand].T_world_cam.copy()
        T[:3, 3] += [offset_m, 0.0, 0.0]
        kf = Keyframe(len(m.keyframes), seen.index, T, feats, u_right, np.full(len(feats), -1))
        m.add_keyframe(kf)
        before = dict(system.stats)
        assert system.try_loop(kf, cand) == want
        assert system.stats["loop_closures_rejected"] - before["loop_closures_rejected"] == (want == "rejected")
        assert system.stats["loop_closures"] - before["loop_closures"] == (want == "accepted")


def _revisit_at_and_below_gate(recorded, system, gate, measured):
    """A true revisit of this walk's best keyframe tried twice: with the system's gate, then with the
    gate set to half the angle the first try measured (stats loop_checks' `measured`); the verdicts and
    the stats as they stood before the two tries."""
    cand, seen, feats, _, ur = _replay_to_best_view(recorded, system)
    before = dict(system.stats, loop_checks=list(system.stats["loop_checks"]))
    m = system.map
    verdicts = []
    for attempt in ("default", "below"):
        if attempt == "below":
            setattr(system, gate, 0.5 * system.stats["loop_checks"][-1][measured])
        kf = Keyframe(len(m.keyframes), seen.index, m.keyframes[cand].T_world_cam.copy(), feats, ur,
                      np.full(len(feats), -1))
        m.add_keyframe(kf)
        verdicts.append(system.try_loop(kf, cand))
    return verdicts, before


def test_a_loop_whose_inliers_fix_its_rotation_loosely_is_rejected(recorded):
    """rgbd's rotation-std gate (loop_max_sigma_deg, 1 deg): a true revisit of this walk's best
    keyframe is accepted, its inliers' rotation std (stats loop_checks' sigma_deg) under the gate;
    the same loop with the gate set below that std is refused, and counted."""
    system = RgbdSlam(loop_min_gap_kf=1)
    assert system.loop_max_sigma_deg == 1.0
    verdicts, before = _revisit_at_and_below_gate(recorded, system, "loop_max_sigma_deg", "sigma_deg")
    assert verdicts == ["accepted", "rejected"]
    checks = system.stats["loop_checks"][len(before["loop_checks"]):]
    assert [c["verdict"] for c in checks] == verdicts and checks[0]["sigma_deg"] < 1.0
    assert system.stats["loop_closures"] - before["loop_closures"] == 1
    assert system.stats["loop_closures_rejected"] - before["loop_closures_rejected"] == 1


def _rig(has_depth, has_right):
    intr = CameraIntrinsics.from_fovy(320, 240, 60.0)
    cams = {"left": CameraCalib("left", intr, np.eye(4))}
    if has_right:
        T = np.eye(4)
        T[0, 3] = 0.08
        cams["right"] = CameraCalib("right", intr, T)
    return RigInfo(cams, 15.0, 200.0, ImuNoise(), has_depth, has_right, False)


def test_a_missing_stream_is_a_one_line_error_naming_it():
    with pytest.raises(ValueError, match="depth"):
        RgbdSlam().reset(_rig(has_depth=False, has_right=True))
    with pytest.raises(ValueError, match="right"):
        StereoSlam().reset(_rig(has_depth=True, has_right=False))
    img = np.zeros((240, 320, 3), np.uint8)
    rgbd = RgbdSlam()
    rgbd.reset(_rig(True, False))
    with pytest.raises(ValueError, match="depth") as e:
        rgbd.on_frame(Frame(0, 0.0, img, None, None))
    assert "\n" not in str(e.value)
    stereo = StereoSlam()
    stereo.reset(_rig(False, True))
    with pytest.raises(ValueError, match="right"):
        stereo.on_frame(Frame(0, 0.0, img, None, None))


def test_the_motion_prior_turns_with_the_gyro_in_the_camera_frame():
    """While the head turns, the frame-to-frame prediction takes the gyro's rotation, expressed in the
    left optical frame through the rig's T_imu_cam (here a real-looking mount: optical z forward along
    the IMU's x); without IMU samples it keeps the last tracked step."""
    from scipy.spatial.transform import Rotation

    from harness.types import ImuSample

    intr = CameraIntrinsics.from_fovy(320, 240, 60.0)
    T_imu_cam = np.eye(4)
    T_imu_cam[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # optical in body
    rig = RigInfo({"left": CameraCalib("left", intr, T_imu_cam)}, 15.0, 200.0, ImuNoise(), True, False, True)
    system = RgbdSlam()
    system.reset(rig)
    w_imu = np.array([0.1, -0.2, 1.5])  # rad/s, mostly yaw about the body's z (up)
    for k in range(15):  # 70 ms at 200 Hz
        system.on_imu(ImuSample(k / 200.0, w_imu, np.array([0.0, 0.0, 9.81])))
    step = system._predicted_step(14 / 200.0 + system.imu_margin_s)  # the samples' interval, then held
    R_imu = Rotation.from_rotvec(w_imu * (14 / 200.0 + system.imu_margin_s)).as_matrix()
    want = T_imu_cam[:3, :3].T @ R_imu @ T_imu_cam[:3, :3]
    assert np.allclose(step[:3, :3], want, atol=1e-9)
    # a body yaw to the left is, for the optical frame (y down), a rotation about -y
    assert want[0, 2] < 0 and abs(Rotation.from_matrix(want).as_rotvec()[1] + 1.5 * (14 / 200.0 + system.imu_margin_s)) < 1e-2
    assert np.allclose(system._predicted_step(0.3), np.eye(4))  # no samples since: the last step (none yet)


def test_plain_wall_frames_track_on_depth_and_a_blank_depth_is_lost(recorded):
    """Ten frames with no ORB features (the RGB blanked, as on a plain wall) but the depth image intact:
    rgbd keeps tracking on its depth ICP fallback (status tracking, frame_log says dense) and the pose
    after them is where ground truth puts it; with the depth blanked too the same frames are lost.
    This view reaches 8 m, where a fixed 1 cm rms gate (set for a plain wall a metre or two away)
    refused the ICP (rms 1.8 cm measured on such views); the depth-scaled gate (icp_max_rms_sigma,
    off in the defaults) judges the rms in units of each point's depth noise (sigma = coeff x z^2),
    so it passes as it is."""
    from harness.record import SensorLogReader

    log = SensorLogReader(recorded)
    frames = [(f, gt) for f, gt in log.frames(streams=frozenset({"left", "depth"}))]
    wall = range(40, 50)
    for blank_depth in (False, True):
        system = RgbdSlam(icp_max_rms_sigma=1.5, icp_min_inlier_frac=0.8)
        system.reset(log.rig_nominal)
        est = {}
        for f, _ in frames:
            if f.index in wall:
                f = Frame(f.index, f.t, np.zeros_like(f.left), None, np.zeros_like(f.depth) if blank_depth else f.depth)
            est[f.index] = system.on_frame(f)
        via = [v for i, _, _, _, v in system.frame_log if i in wall]
        if blank_depth:
            assert [est[i].status.value for i in wall] == ["lost"] * len(wall)
            continue
        assert [est[i].status.value for i in wall] == ["tracking"] * len(wall) and via == ["dense"] * len(wall)
        assert system.stats["dense_frames"] == len(wall)
        G39, G50 = (np.asarray(frames[k][1]["T_world_left_optical"]) for k in (39, 50))
        E39, E50 = est[39].T_world_cam, est[50].T_world_cam
        err = np.linalg.norm((inv_T(G39) @ G50)[:3, 3] - (inv_T(E39) @ E50)[:3, 3])
        assert err < 0.04, err  # ten frames bridged on depth alone (no IMU fed here: measured 2.6 cm)


def test_a_long_plain_wall_stretch_is_held_to_the_walking_velocity(recorded):
    """Frames 40-69 with their RGB blanked (a plain wall: no ORB features) and their depth intact: rgbd
    tracks them on the depth ICP, which cannot see a slide along this view's dominant plane. Predicted
    by the last step (dense_walk_prior off, rgbd 8), each answer's slide goes into the next prediction;
    predicted by the walking velocity the features measured before the stretch (rgbd's default) it
    does not, and the pose after the stretch is nearer the truth (measured: 0.105 m off with the last
    step, 0.019 m with the walking velocity)."""
    from harness.record import SensorLogReader

    log = SensorLogReader(recorded)
    frames = [(f, gt) for f, gt in log.frames(streams=frozenset({"left", "depth"}))]
    wall = range(40, 70)
    errs = {}
    for walk_prior in (False, True):
        system = RgbdSlam(dense_walk_prior=walk_prior, icp_max_rms_sigma=1.5, icp_min_inlier_frac=0.8)
        system.reset(log.rig_nominal)
        est = {}
        for f, _ in frames:
            if f.index in wall:
                f = Frame(f.index, f.t, np.zeros_like(f.left), None, f.depth)
            est[f.index] = system.on_frame(f)
        assert [v for i, _, _, _, v in system.frame_log if i in wall] == ["dense"] * len(wall)
        G0, G1 = (np.asarray(frames[k][1]["T_world_left_optical"]) for k in (39, 69))
        E0, E1 = est[39].T_world_cam, est[69].T_world_cam
        errs[walk_prior] = float(np.linalg.norm((inv_T(G0) @ G1)[:3, 3] - (inv_T(E0) @ E1)[:3, 3]))
    assert errs[True] < 0.04 and errs[False] > 2 * errs[True], errs


def test_depth_icp_finds_the_step_between_two_recorded_frames(recorded):
    """slam.depth_icp on two real depth frames 3 apart: from a guess 3 cm and 1 deg off, with a loose
    prior, it takes the rotation to within 0.3 deg of ground truth's step and the translation closer
    than the guess (measured 0.12 deg, 2.0 cm: this view's dominant plane leaves a slide along it to
    the prior); with the guess exact and a tight prior it stays within 1 cm (measured 0.6 cm)."""
    from scipy.spatial.transform import Rotation

    from harness.record import SensorLogReader
    from slam.depth_icp import align, make_cloud

    log = SensorLogReader(recorded)
    K = log.rig_nominal.cameras["left"].intrinsics.K
    fr = {f.index: (f.depth, np.asarray(gt["T_world_left_optical"]))
          for f, gt in log.frames(streams=frozenset({"depth"})) if f.index in (60, 63)}
    ref, cur = (make_cloud(fr[i][0], K, log.rig_nominal.depth_range_m, 8) for i in (60, 63))
    G = inv_T(fr[60][1]) @ fr[63][1]
    off = np.eye(4)
    off[:3, :3] = Rotation.from_rotvec([0.0, np.radians(1.0), 0.0]).as_matrix()
    off[:3, 3] = [0.03, 0.0, 0.0]
    for guess, sigmas, max_err_m in ((G @ off, [0.1] * 6, 0.025), (G, [0.005] * 3 + [0.01] * 3, 0.01)):
        res = align(ref, cur, guess, np.array(sigmas))
        E = inv_T(G) @ res.T_ref_cur
        angle = np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
        assert res.n_inliers > 1000 and res.rms_m < 0.03  # a view out to 8 m: 1.5 cm measured
        assert np.linalg.norm(E[:3, 3]) < max_err_m and angle < 0.3, (E[:3, 3], angle)


def test_a_loop_fuses_a_landmark_seen_again_into_the_old_one():
    """Map.merge_landmark: the old landmark takes the new one's observations (and the covisibility they
    give), the new one is erased, a keyframe that already sees the old one keeps that observation only."""
    from slam.frontend import Features
    from slam.map import Map

    m = Map()
    feats = Features(np.zeros((3, 2)), np.zeros(3, int), np.zeros((3, 32), np.uint8))
    kfs = [Keyframe(i, i, np.eye(4), feats, np.full(3, np.nan), np.full(3, -1)) for i in range(3)]
    m.add_keyframe(kfs[0])
    old = m.add_landmarks(kfs[0], np.array([0, 1]), np.zeros((2, 3)))  # kf 0 sees old[0], old[1]
    m.add_keyframe(kfs[1])
    new = m.add_landmarks(kfs[1], np.array([0, 2]), np.ones((2, 3)))  # kf 1 sees new[0], new[1]
    m.add_keyframe(kfs[2])
    m.add_observation(int(new[0]), 2, 1)  # kf 2 sees new[0]
    m.add_observation(int(old[0]), 2, 0)  # and old[0] already
    m.merge_landmark(int(old[0]), int(new[0]))
    assert not m.alive[new[0]] and m.obs[new[0]] == {}
    assert m.obs[old[0]] == {0: 0, 1: 0, 2: 0}  # kf 2's second view of the point is dropped
    assert kfs[1].lm_ids[0] == old[0] and kfs[2].lm_ids[1] == -1
    assert m.pos_world[old[0]].tolist() == [0.0, 0.0, 0.0]  # the old map's position stays
    assert kfs[0].covis == {1: 1, 2: 1} and kfs[1].covis == {0: 1, 2: 1}


def test_a_verified_loop_moves_the_keyframes_by_its_whole_correction():
    """The pose graph of a loop 1.5 m off the odometry (400 keyframes, 12 m): started from the
    odometry, the loop's Cauchy kernel sees 75 sigmas and all but ignores it (measured: 0.12 m of
    the 1.5 m applied); started from the correction spread along the path (loop_init_spread) it
    closes the loop and moves the middle keyframe by half of it."""
    from slam.keyframe_slam import KeyframeSlam
    from slam.pose_graph import optimize_pose_graph

    n = 400
    T_odom = [np.eye(4) for _ in range(n)]
    for k, T in enumerate(T_odom):
        T[0, 3] = 0.03 * k
    T_loop = np.eye(4)
    T_loop[0, 3] = 0.03 * (n - 1) - 1.5  # keyframe n-1 seen from keyframe 0: 1.5 m nearer than tracked
    odom = [(i, i + 1) for i in range(n - 1)]
    plain = optimize_pose_graph(T_odom, odom, [(0, n - 1, T_loop)])
    assert abs(plain[-1][0, 3] - T_odom[-1][0, 3]) < 0.3
    init = KeyframeSlam._spread_loop_correction(T_odom, 0, n - 1, T_loop)
    spread = optimize_pose_graph(T_odom, odom, [(0, n - 1, T_loop)], T_init=init)
    assert abs(spread[-1][0, 3] - T_loop[0, 3]) < 0.01
    assert abs((spread[200][0, 3] - T_odom[200][0, 3]) + 0.75) < 0.02


def test_dead_reckoning_turns_the_walking_velocity_with_the_gyro():
    """While lost on a curving walk the held velocity turns with the gyro's rotation
    (dead_reckon_turn): after a quarter turn it points where the camera's forward axis now does;
    without the option it keeps its world direction."""
    from scipy.spatial.transform import Rotation

    for turn, want in ((True, [-0.02, 0.0, 0.0]), (False, [0.0, 0.0, 0.02])):
        system = RgbdSlam(dead_reckon_turn=turn)
        system._T, system._v_world = np.eye(4), np.array([0.0, 0.0, 0.02])  # 2 cm a frame forward (optical z)
        system._step_pred = np.eye(4)
        system._step_pred[:3, :3] = Rotation.from_rotvec([0.0, -np.pi / 20, 0.0]).as_matrix()  # a turn to the left
        for _ in range(10):
            system._dead_reckon()
        assert np.allclose(system._v_world, want, atol=1e-9)


def test_the_two_view_pose_measures_a_loop_from_the_two_keyframes_alone():
    """KeyframeSlam._two_view_pose: the candidate's features at their own depths (u_right) matched to
    the loop keyframe's pixels give their relative pose; too few matches give none."""
    from slam.frontend import Features

    system = StereoSlam()
    system.reset(_rig(False, True))
    rng = np.random.default_rng(3)
    n = 150
    p_cand = np.c_[rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(1.5, 4.0, n)]
    T_cand_kf = np.eye(4)
    T_cand_kf[:3, :3] = cv2_rodrigues([0.0, np.radians(3.0), 0.0])
    T_cand_kf[:3, 3] = [0.2, 0.0, 0.05]
    p_kf = p_cand @ inv_T(T_cand_kf)[:3, :3].T + inv_T(T_cand_kf)[:3, 3]
    K = system.K
    uv = lambda p: (p[:, :2] / p[:, 2:]) * [K[0, 0], K[1, 1]] + K[:2, 2]
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)  # random words: any two differ by ~128 bits
    cand = Features(uv(p_cand), np.zeros(n, int), desc)
    q = {"feats": Features(uv(p_kf), np.zeros(n, int), desc), "cand_feats": cand,
         "cand_u_right": cand.uv[:, 0] - system.fxb / p_cand[:, 2]}
    T, inliers = system._two_view_pose(q)
    assert inliers == n and np.abs(T - T_cand_kf).max() < 1e-6
    few = {**q, "cand_u_right": np.where(np.arange(n) < 10, q["cand_u_right"], np.nan)}  # 10 with depth
    assert system._two_view_pose(few) == (None, 0)


def cv2_rodrigues(w):
    import cv2

    return cv2.Rodrigues(np.asarray(w, float).reshape(3, 1))[0]


def test_a_loop_whose_two_view_pose_turns_away_from_it_is_rejected(recorded):
    """The two-view gate (stereo's loop_two_view_deg, 2.5 deg; here on rgbd): a true revisit of this
    walk's best keyframe is accepted, its two-view pose within a fraction of a degree of the map's
    loop pose (stats loop_checks' two_view_deg); with the gate set below that angle it is refused."""
    assert StereoSlam().loop_two_view_deg == 2.5 and not np.isfinite(RgbdSlam().loop_two_view_deg)
    system = RgbdSlam(loop_min_gap_kf=1, loop_two_view_deg=2.5)
    verdicts, _ = _revisit_at_and_below_gate(recorded, system, "loop_two_view_deg", "two_view_deg")
    assert verdicts == ["accepted", "rejected"]
    check = system.stats["loop_checks"][-2]
    assert check["two_view_inliers"] >= 25 and 0.0 < check["two_view_deg"] < 0.5


def test_a_loop_whose_two_views_cannot_be_checked_is_refused_when_the_check_is_required(recorded):
    """loop_two_view_required (off everywhere): a true revisit whose two views share too few inliers
    for the two-view check (here: a minimum no view can meet) is accepted without the option and
    refused with it."""
    for required, want in ((False, "accepted"), (True, "rejected")):
        system = RgbdSlam(loop_min_gap_kf=1, loop_two_view_deg=2.5, loop_two_view_min_inliers=10**6,
                          loop_two_view_required=required)
        cand, seen, feats, _, ur = _replay_to_best_view(recorded, system)
        m = system.map
        kf = Keyframe(len(m.keyframes), seen.index, m.keyframes[cand].T_world_cam.copy(), feats, ur,
                      np.full(len(feats), -1))
        m.add_keyframe(kf)
        assert system.try_loop(kf, cand) == want
