"""`vio` (stereo + IMU in a GTSAM fixed-lag smoother, slam/vio.py) on a short recorded walk.

One walk is simulated and recorded once (office seed 1, 12 s, default rig and realism, lossless
images) with `vio` running live; the tests replay it, some with one thing wrong in what the system is
told or fed. The walk's frames from 6 s to 8 s are blanked (both cameras black) in the accuracy tests:
that outage is what the IMU alone must carry, so it is where a wrong extrinsic, a scaled IMU or an
uncompensated time offset shows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.driver import frame_for_streams, rig_for_streams
from harness.episode import Episode
from harness.metrics import alignment
from harness.record import SensorLogReader, time_ordered
from harness.replay import prepare, replay
from harness.spec import EpisodeSpec
from harness.types import CameraCalib, Frame, ImuSample
from slam.vio import VioSlam

DURATION_S = 12.0
BLANK_S = (6.0, 8.0)  # 2 s of black frames
# Measured with vio version 4 (version 3's map, reinitialization at once, the walking velocity while
# blind, the gyro's loop check) on the walk with the blank 2 s: final ATE (m, SE3-aligned) vio 21.6 mm
# (version 3: 20.7); the IMU rotated 5 deg in the extrinsic 190 mm, IMU data x1.02 25.9 mm, a 20 ms
# time offset uncompensated 31.7 mm. Version 5 (the walking velocity turned with the heading while
# blind): vio 21.0 mm, 5 deg 191 mm, x1.02 25.4 mm, 20 ms 31.5 mm. The global BA and the loop-free map hide the x1.02 scale in the
# final trajectory (within 20 % of vio's), so that fault is judged where it shows: the accel bias
# estimate and the IMU-carried outage (below).
ATE_BOUND_M = 0.028  # 30 % above vio, 12 % below the 20 ms offset
# Largest position error (m, after the same alignment) over the blank 2 s and the 0.5 s after it:
# vio 60.7 mm (x1.02: 73.4 mm, 20 ms: 109 mm, 5 deg: 0.82 m; version 3: 57.0, 80.5, 145 mm, 1.54 m;
# version 5: 59.1, 72.5, 108 mm, 0.83 m);
# the status stays "tracking" throughout.
BLANK_ERR_BOUND_M = 0.068
# |accel bias estimate - true bias| (m/s^2) at the walk's last estimate (imu.csv's true bias): vio
# 0.047, x1.02 0.198 (the 2 % of gravity it cannot hide elsewhere), 5 deg 0.82, 20 ms 0.038
ACCEL_BIAS_ERR_BOUND = 0.1
# what each fault breaks, of: "ate" (final ATE), "blank" (the outage's error), "accel_bias"
FAULT_BREAKS = {"extrinsic5": ("ate", "blank", "accel_bias"), "scale102": ("blank", "accel_bias"),
                "offset20": ("ate", "blank")}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    ep = tmp_path_factory.mktemp("rec") / "ep"
    Episode(EpisodeSpec(scene="office", seed=1, duration_s=DURATION_S, slam="vio", record=True), ep,
            record_image_format="png").run()
    return ep


def _rotated_extrinsic(rig, deg: float):
    """rig with every camera's T_imu_cam turned by deg about a tilted axis of the IMU frame (the
    cameras keep their relative pose: only the IMU is told wrong)."""
    R = np.eye(4)
    R[:3, :3] = Rotation.from_rotvec(np.radians(deg) * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)).as_matrix()
    cams = {k: CameraCalib(c.name, c.intrinsics, R @ c.T_imu_cam) for k, c in rig.cameras.items()}
    return dataclasses.replace(rig, cameras=cams)


def _run(recorded, fault: str | None = None, blank=BLANK_S) -> dict:
    """Feed the recorded walk into a new VioSlam, in the replay's order, with one fault: "extrinsic5"
    (told T_imu_cam 5 deg off), "scale102" (gyro and accel x1.02), "offset20" (IMU stamps 20 ms late,
    the system not told); blank: (t0, t1) s of black frames. Returns the final ATE, the largest error
    around the blank, the last accel bias estimate's error, statuses and stats."""
    log = SensorLogReader(recorded)
    system = VioSlam()
    rig = log.rig_nominal if fault != "extrinsic5" else _rotated_extrinsic(log.rig_nominal, 5.0)
    system.reset(rig_for_streams(rig, system.streams))
    t, gt, statuses = [], [], []
    for kind, item, g in time_ordered(log.imu(), log.frames(streams=frozenset({"left", "right"}))):
        if kind == "imu":
            s = item
            if fault == "scale102":
                s = ImuSample(s.t, 1.02 * s.gyro, 1.02 * s.accel)
            elif fault == "offset20":
                s = ImuSample(s.t + 0.02, s.gyro, s.accel)
            system.on_imu(s)
            continue
        f = frame_for_streams(item, system.streams)
        if blank and blank[0] <= f.t < blank[1]:
            f = Frame(f.index, f.t, np.zeros_like(f.left), np.zeros_like(f.right))
        statuses.append(system.on_frame(f).status.value)
        t.append(f.t)
        gt.append(np.asarray(g["T_world_left_optical"]))
    E, G, t = system.finish().matrices(), np.array(gt), np.array(t)
    p_al = alignment.umeyama(E[:, :3, 3], G[:, :3, 3], False).apply(E[:, :3, :3], E[:, :3, 3])[1]
    err = np.linalg.norm(p_al - G[:, :3, 3], axis=1)
    around = (t >= blank[0]) & (t < blank[1] + 0.5) if blank else np.zeros(len(t), bool)
    imu = np.loadtxt(recorded / "imu.csv", delimiter=",", skiprows=1)  # columns 10-12: the true accel bias
    t_b, _, ba = system.stats["bias_estimates"][-1]
    return {"ate_m": float(np.sqrt(np.mean(err ** 2))), "blank_err_m": float(err[around].max()) if around.any() else None,
            "accel_bias_err": float(np.linalg.norm(np.array(ba) - imu[np.argmin(np.abs(imu[:, 0] - t_b)), 10:13])),
            "statuses": statuses, "around": around, "stats": system.stats, "G0": G[0], "t": t}


_RUNS: dict = {}


def _cached(recorded, fault=None) -> dict:
    """One run per fault for the whole module (each replays the 12 s walk)."""
    if fault not in _RUNS:
        _RUNS[fault] = _run(recorded, fault)
    return _RUNS[fault]


def test_vio_meets_its_bound_and_rides_two_blank_seconds_on_the_imu(recorded):
    r = _cached(recorded)
    print("vio", r["ate_m"], r["blank_err_m"], r["accel_bias_err"])
    assert 1e-5 < r["ate_m"] < ATE_BOUND_M
    # the 2 s of black frames: tracking throughout on the IMU, within the bound, never lost
    during = [s for s, a in zip(r["statuses"], r["around"]) if a]
    assert during.count("tracking") >= len(during) - 1 and "lost" not in r["statuses"]
    assert r["stats"]["imu_only_frames"] >= 29  # 30 blank frames at 15 Hz
    assert r["blank_err_m"] < BLANK_ERR_BOUND_M and r["accel_bias_err"] < ACCEL_BIAS_ERR_BOUND
    # gravity in the system's world (its first camera frame) within 0.5 deg of the truth
    g = np.array(r["stats"]["gravity_world"])
    g_true = r["G0"][:3, :3].T @ np.array([0.0, 0.0, -1.0])
    assert np.degrees(np.arccos(np.clip(g @ g_true / np.linalg.norm(g), -1, 1))) < 0.5
    assert r["stats"]["imu_rejected"] == 0
    assert r["stats"]["inertial_ba_runs"] >= 5  # the map's local BA carried IMU factors


@pytest.mark.parametrize("fault", ["extrinsic5", "scale102", "offset20"])
def test_each_miscalibration_fails_the_bound(recorded, fault):
    r = _cached(recorded, fault)
    print(fault, r["ate_m"], r["blank_err_m"], r["accel_bias_err"])
    figures = {"ate": (r["ate_m"], ATE_BOUND_M), "blank": (r["blank_err_m"], BLANK_ERR_BOUND_M),
               "accel_bias": (r["accel_bias_err"], ACCEL_BIAS_ERR_BOUND)}
    for what in FAULT_BREAKS[fault]:
        value, bound = figures[what]
        assert value > bound, f"{fault}: {what} {value:.4f} within the clean run's bound {bound}"


def test_the_imu_between_keyframes_is_split_exactly_at_the_keyframe():
    """The keyframe-to-keyframe preintegration (the visual-inertial BA's factor) ends at the keyframe's
    own time, with the sample that covers it, and the next one starts there: no sample is held over
    the cut, none counted twice, whatever the frame's 10 ms wait for late samples."""
    import gtsam

    from harness.types import ImuNoise
    from slam.imu_smoother import preintegration_params

    system = VioSlam()
    system._kf_t, system._kf_cut, system._kf_pim, system._kf_imu = None, None, None, {}
    system._kf_params = preintegration_params(ImuNoise(), 9.81, 5.0, n_gravity=np.array([0.0, 9.81, 0.0]))
    system._kf_state = {0: (np.zeros(3), np.zeros(6)), 1: (np.zeros(3), np.zeros(6))}
    bias = gtsam.imuBias.ConstantBias()
    samples = [(0.005 * k, np.array([0.0, 0.0, 0.2 * k]), np.array([0.0, -9.81, 0.0])) for k in range(1, 101)]
    system._kf_cut = (0, 0.0123, bias, True)  # keyframe 0 at 12.3 ms: starts the chain
    for t, w, a in samples[:40]:
        system._keyframe_imu(t, w, a)
    system._kf_cut = (1, 0.2977, bias, True)  # keyframe 1 between the samples at 295 and 300 ms
    for t, w, a in samples[40:]:
        system._keyframe_imu(t, w, a)
    pim = system._kf_imu[1][1]
    assert system._kf_imu[1][0] == 0 and abs(pim.deltaTij() - (0.2977 - 0.0123)) < 1e-12
    assert abs(system._kf_pim.deltaTij() - (0.5 - 0.2977)) < 1e-12  # the next keyframe's, from the cut on
    # the rotation about z is the rate integrated piecewise (each sample over the interval before it)
    rates = {round(t, 6): w[2] for t, w, _ in samples}
    expected = (0.015 - 0.0123) * rates[0.015] + sum(0.005 * rates[round(0.005 * k, 6)] for k in range(4, 60)) \
        + (0.2977 - 0.295) * rates[0.3]
    assert abs(gtsam.Rot3.Logmap(pim.deltaRij())[2] - expected) < 1e-9


def _toy_rig():
    """A stereo + IMU rig (320x240, 8 cm baseline, IMU at the left camera) for tests that need no images."""
    from harness.types import CameraIntrinsics, ImuNoise, RigInfo

    intr = CameraIntrinsics.from_fovy(320, 240, 60.0)
    T = np.eye(4)
    T[0, 3] = 0.08
    return RigInfo({"left": CameraCalib("left", intr, np.eye(4)), "right": CameraCalib("right", intr, T)},
                   15.0, 200.0, ImuNoise(), False, True, True)


def test_no_imu_factor_joins_keyframes_across_an_outage_beyond_max_blind_s():
    """A keyframe made after an outage longer than max_blind_s (a reinitialization at the dead-reckoned
    pose) is not joined to the keyframe before by the IMU between them: over seconds the IMU alone
    drifts by metres (office s3, vio 4: that one factor moved such a keyframe 2.1 m off). Its own
    chain starts at its time."""
    import gtsam

    from harness.types import ImuNoise
    from slam.imu_smoother import preintegration_params

    system = VioSlam()
    system.reset(rig_for_streams(_toy_rig(), system.streams))
    system._kf_params = preintegration_params(ImuNoise(), 9.81, 5.0, n_gravity=np.array([0.0, 9.81, 0.0]))
    system.smoother.start(0.0, np.eye(4), np.zeros(3), np.zeros(3), np.zeros(3))
    kf = lambda i, n: dataclasses.make_dataclass("Kf", ["id", "frame_index"])(i, n)  # noqa: E731
    t_imu = iter(0.005 * k for k in range(1, 2000))

    def keyframe(i: int, t_frame: float, lost_since: float | None):
        system._t_frame, system._lost_since = t_frame, lost_since
        system._landmarks_created(kf(i, i), np.zeros(0, int), np.zeros(0, int))
        while system._kf_cut is not None:
            system._keyframe_imu(next(t_imu), np.zeros(3), np.array([0.0, -9.81, 0.0]))

    keyframe(0, 0.1, None)
    keyframe(1, 0.6, None)  # tracked between: joined
    keyframe(2, 4.9, 0.7)  # blind since 0.7 s, 4.2 s > max_blind_s: not joined
    keyframe(3, 5.4, None)
    assert set(system._kf_imu) == {1, 3} and system._kf_imu[3][0] == 2
    assert abs(system._kf_imu[3][1].deltaTij() - 0.5) < 1e-9  # keyframe 3's factor starts at keyframe 2
    system._kf_unlinked = True  # an outage beyond max_blind_s that relocalized (no reinitialization)
    keyframe(4, 9.0, None)
    assert 4 not in system._kf_imu and not system._kf_unlinked
    assert isinstance(system._kf_pim, gtsam.PreintegratedCombinedMeasurements)


def test_the_blind_walking_velocity_turns_with_the_heading():
    """While blind, the walking velocity the smoother is held to is the one vision last saw, turned
    about gravity by the camera's change of heading since (the walk curves with the head)."""
    from slam.keyframe_slam import so3_exp

    system = VioSlam()
    system.reset(rig_for_streams(_toy_rig(), system.streams))
    system.T_nav_world = np.eye(4)
    system.T_nav_world[:3, :3] = so3_exp(np.radians([0.0, 90.0, 0.0]))  # optical z forward -> nav x
    system._v_world = np.array([0.0, 0.0, 0.02])  # 2 cm a frame along the optical axis: 0.3 m/s ahead
    T0 = system._nav_imu(np.eye(4))
    system._seen_heading = system._heading(T0)
    system.smoother.T_nav_imu = T0
    assert np.allclose(system._blind_walk_velocity(), [0.3, 0.0, 0.0], atol=1e-9)
    yaw = np.eye(4)
    yaw[:3, :3] = so3_exp(np.radians([0.0, 0.0, 90.0]))  # turned 90 deg left about gravity (nav z)
    system.smoother.T_nav_imu = yaw @ T0
    assert np.allclose(system._blind_walk_velocity(), [0.0, 0.3, 0.0], atol=1e-9)
    system.blind_walk_turn = False
    assert np.allclose(system._blind_walk_velocity(), [0.3, 0.0, 0.0], atol=1e-9)


class _BadImuLog:
    """The recorded log with NaN and backwards-stamped IMU samples mixed in (every 50th sample is
    followed by a NaN copy and a copy stamped 30 ms earlier)."""

    def __init__(self, log):
        self._log = log
        self.injected = 0

    def __getattr__(self, name):
        return getattr(self._log, name)

    def imu(self):
        for n, (s, g) in enumerate(self._log.imu()):
            yield s, g
            if n % 50 == 25:
                self.injected += 2
                yield ImuSample(s.t, np.full(3, np.nan), s.accel), g
                yield ImuSample(s.t - 0.03, s.gyro, s.accel), g


def test_bad_imu_samples_are_rejected_counted_and_change_nothing(recorded, tmp_path):
    """NaN and backwards-stamped samples in the log: counted in metrics.json (slam.imu_rejected) and
    dropped before they touch anything, so the replay still gives the live run's trajectories byte for
    byte (the live run and the replay are two runs of one seed: determinism too)."""
    log, system, source = prepare(recorded, "vio")
    bad = _BadImuLog(log)
    m = replay(recorded, "vio", tmp_path, prepared=(bad, system, source))
    assert m["status"] == "ok" and bad.injected > 0 and m["slam"]["imu_rejected"] == bad.injected
    for name in ("est_final.tum", "est_online.tum"):
        assert (tmp_path / name).read_bytes() == (recorded / name).read_bytes(), name


def test_vio_without_the_imu_stream_is_a_one_line_error():
    from harness.types import CameraIntrinsics, ImuNoise, RigInfo

    intr = CameraIntrinsics.from_fovy(320, 240, 60.0)
    T = np.eye(4)
    T[0, 3] = 0.08
    rig = RigInfo({"left": CameraCalib("left", intr, np.eye(4)), "right": CameraCalib("right", intr, T)},
                  15.0, 200.0, ImuNoise(), False, True, False)
    with pytest.raises(ValueError, match="imu stream"):
        VioSlam().reset(rig)


def test_a_tracked_step_must_land_near_the_imu_prediction():
    """Once the smoother predicts the 6-DoF step, a tracked pose more than imu_pred_dev_m (10 cm) from
    it, or turned more than 2 deg from it, is refused (warehouse s1: vio v2 checked no step and took
    10-22 cm one-frame jumps into its map until it broke)."""
    from slam.keyframe_slam import so3_exp

    system = VioSlam()
    T_last = np.eye(4)
    system._step_pred = np.eye(4)
    system._step_pred[:3, 3] = [0.0, 0.0, 0.03]  # 3 cm forward
    system._gyro_step, system._imu_step = True, True

    def step(dx_m: float, turn_deg: float = 0.0) -> np.ndarray:
        T = system._step_pred.copy()
        T[0, 3] += dx_m
        T[:3, :3] = so3_exp(np.radians([0.0, turn_deg, 0.0]))
        return T

    assert system._agrees_with_gyro(step(0.05), T_last)
    assert not system._agrees_with_gyro(step(0.12), T_last)
    assert not system._agrees_with_gyro(step(0.0, turn_deg=3.0), T_last)  # the gyro's 2 deg
    system._gyro_step = False  # no IMU samples came with this frame: nothing to check against
    assert system._agrees_with_gyro(step(0.12), T_last)


def test_vio_takes_its_own_map_defaults():
    """vio declares its map settings (StereoSlam.map_defaults): stereo's loop fusion and global BA,
    not its smoothed report; landmarks to 8 m. An option given still wins."""
    from slam.keyframe_slam import MAP_DEFAULTS
    from slam.stereo import StereoSlam

    vio, stereo = VioSlam(), StereoSlam()
    assert vio.global_ba and vio.fuse_loops and not vio.smooth_report and vio.max_depth_m == 8.0
    assert stereo.smooth_report and stereo.max_depth_m == 6.0
    assert StereoSlam.map_defaults.items() >= MAP_DEFAULTS.items()  # stereo: MAP_DEFAULTS and its own on top
    # stereo's version-6 loop settings (LOOP_DEFAULTS) are not vio's: vio 4 was measured without them
    assert stereo.loop_exclude_own and not vio.loop_exclude_own and not vio.loop_init_spread
    assert not VioSlam(global_ba=False).global_ba
    # version 4: a lost frame starts a new keyframe at once at the IMU's pose (stereo waits 1 s)
    assert vio.reinit_after_s == 0.0 and stereo.reinit_after_s == 1.0 and vio.loop_reinit_corr_m == 0.5
    # version 9: stereo 7's two-view loop gate
    assert vio.loop_two_view_deg == stereo.loop_two_view_deg == 2.5


def test_the_walking_velocity_holds_the_imu_alone_through_an_outage():
    """While no frame is tracked, the smoother's horizontal velocity is held softly to the walking
    velocity vision last saw (ImuSmoother.add's v_walk_nav): an accel error the bias estimate did not catch (here an
    unknown 0.3 m/s^2, a 1.7 deg tilt's worth) no longer runs the pose away quadratically."""
    from harness.types import ImuNoise
    from slam.imu_smoother import ImuSmoother

    def run(v_walk):
        sm = ImuSmoother(ImuNoise(), 9.81, noise_scale=5.0, vertical_speed_sigma_mps=0.05, accel_bias_sigma_mps2=0.3)
        v0 = np.array([0.5, 0.0, 0.0])
        sm.start(0.0, np.eye(4), v0, np.zeros(3), np.zeros(3))
        t = 0.0
        for _ in range(30):  # 2 s of frames at 15 Hz, the IMU alone
            pim = sm.preintegration()
            for _ in range(13):
                pim.integrateMeasurement(np.array([0.3, 0.0, 9.81]), np.zeros(3), 1 / 195.0)
            t += pim.deltaTij()
            sm.add(t, pim, None, v_walk)
        return abs(sm.T_nav_imu[0, 3] - 0.5 * t), np.linalg.norm(sm.v_nav - v0)

    err_free, dv_free = run(None)
    err_held, dv_held = run(np.array([0.5, 0.0, 0.0]))
    print("position error m: IMU alone", err_free, "held to the walking velocity", err_held)
    assert err_free > 0.4 and dv_free > 0.4  # 0.3 m/s^2 over 2 s: 0.6 m, 0.6 m/s
    assert err_held < 0.1 * err_free and dv_held < 0.05


def test_a_loop_whose_rotation_disagrees_with_the_gyro_is_rejected(monkeypatch):
    """A verified loop's rotation between its keyframes is checked against the gyro's, integrated
    between their frames: off by more than loop_gyro_max_deg + loop_gyro_deg_per_s x the time
    between them, it is refused (an aliased place), however the map's own rotation drifted."""
    from slam.keyframe_slam import so3_exp
    from slam.stereo import StereoSlam

    system = VioSlam()
    system.T_imu_cam = np.eye(4)
    system.T_imu_cam[:3, :3] = so3_exp(np.radians([90.0, 0.0, 0.0]))
    R_gyro = so3_exp(np.radians([0.0, 0.0, 40.0]))  # the IMU turned 40 deg between the keyframes, in 20 s

    def outcome(off_deg):
        T_cand_kf = np.eye(4)  # the loop's camera rotation: the gyro's, off by off_deg about x
        R_imu = R_gyro @ so3_exp(np.radians([off_deg, 0.0, 0.0]))
        T_cand_kf[:3, :3] = system.T_imu_cam[:3, :3].T @ R_imu @ system.T_imu_cam[:3, :3]
        return [(5, 1, "accepted", T_cand_kf, {"T_cand_kf": T_cand_kf.tolist(), "feat_lm": np.zeros(3)})]

    q = {"kf": 5, "cand": 1, "gyro": (R_gyro, 20.0)}
    for off_deg, verdict in ((2.4, "accepted"), (2.8, "rejected"), (6.0, "rejected")):  # bound 2 + 0.03 x 20 s
        monkeypatch.setattr(StereoSlam, "_verify_loops", lambda self, queries, o=off_deg: outcome(o))
        (_, _, got, T, info), = system._verify_loops([q])
        assert got == verdict and abs(info["gyro_dev_deg"] - off_deg) < 1e-6, (off_deg, got, info)
        assert (T is None) == (verdict == "rejected")
    monkeypatch.setattr(StereoSlam, "_verify_loops", lambda self, queries: outcome(6.0))
    assert system._verify_loops([{**q, "gyro": None}])[0][2] == "accepted"  # no gyro between them: no check


def test_a_smoother_step_gtsam_cannot_solve_restarts_the_smoother(recorded, monkeypatch):
    """iSAM2 raises gtsam's IndeterminateLinearSystemException (a RuntimeError in Python) on an
    ill-conditioned step; vio starts its smoother again at the visual pose and goes on answering
    every frame, counted in stats.smoother_failures (an episode in the loop crashed on it)."""
    from slam.imu_smoother import ImuSmoother

    real_add, calls = ImuSmoother.add, {"n": 0}

    def add(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 60:  # one step, well after initialization (4 s into the walk)
            raise RuntimeError("\nIndeterminate linear system detected while working near variable\n"
                               "8646911284551353678 (Symbol: x60).")
        return real_add(self, *a, **kw)

    monkeypatch.setattr(ImuSmoother, "add", add)
    out = _run(recorded, blank=None)
    assert calls["n"] > 60
    assert out["stats"]["smoother_failures"] == 1
    assert len(out["statuses"]) == len(out["t"]) and out["statuses"][-1] == "tracking"
    assert out["ate_m"] < ATE_BOUND_M  # and the walk stays within vio's accuracy bound


def test_a_restart_from_a_non_rigid_pose_starts_the_smoother_at_a_rotation(recorded):
    """A restart's pose is stored by the smoother and the next blind step is taken relative to it, so
    a non-rigid pose grew restart by restart (office s5 in the loop: det(R) 1 + 2e-11 to 36.5 in 4.5 s,
    then the smoother could not start). The smoother keeps the nearest rotation, so the step it
    predicts is rigid whatever the pose it was given."""
    system = VioSlam()
    system.reset(rig_for_streams(SensorLogReader(recorded).rig_nominal, system.streams))
    R = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    system._T = np.eye(4)
    system._T[:3, :3] = (1 + 1e-6) * R
    system._T[:3, 3] = [1.0, 2.0, 0.5]
    system._restart(1.0)
    T0 = system.smoother.T_nav_imu
    np.testing.assert_allclose(T0, system._nav_imu(system._T), atol=1e-5)
    pim = system.smoother.preintegration()
    pim.integrateMeasurement(np.array([0.0, 0.0, 9.81]), np.array([0.3, -0.2, 0.1]), 0.1)
    T1, _ = system.smoother.predict(pim)
    for T in (T0, T1, np.linalg.inv(T0) @ T1):
        assert abs(np.linalg.det(T[:3, :3]) - 1.0) < 1e-12


def test_a_local_ba_answer_that_slides_a_keyframe_too_far_is_not_applied(monkeypatch):
    """A local BA answer that moves a keyframe more than ba_max_move_m is dropped and counted
    (corridor s3: windows of keyframes seen down the corridor slid 1-1.8 m as a block in one solve);
    a smaller move is applied as stereo applies it."""
    from types import SimpleNamespace

    from slam.stereo import StereoSlam

    applied = []
    monkeypatch.setattr(StereoSlam, "_apply_ba", lambda self, res: applied.append(res))
    system = VioSlam()
    system.stats = {"ba_refused": 0, "ba_thread_cpu_s": 0.0}
    system.map = SimpleNamespace(keyframes=[SimpleNamespace(T_world_cam=np.eye(4)) for _ in range(2)])
    for dx, refused in ((0.2, False), (0.8, True)):
        T = np.eye(4)
        T[:3, 3] = [dx, 0.0, 0.0]
        res = SimpleNamespace(poses={0: np.eye(4), 1: T}, extra=None, cpu_s=0.01)
        system._apply_ba(res)
        assert (applied[-1] is res) != refused
    assert system.stats["ba_refused"] == 1 and len(applied) == 1
