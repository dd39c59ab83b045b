"""Readers of recorded datasets for `hsb replay`, with the sensor log's reading interface
(rig_nominal, streams, imu(), frames()), so a system sees a dataset exactly as it sees a live episode.

EuRoC / ASL (`--format euroc`): a folder holding mav0/ (or mav0 itself) with cam0 (left), optionally
cam1 (right), imu0 and state_groundtruth_estimate0, each with data.csv and sensor.yaml, as EuRoC and
`hsb export --format euroc` write them. Times become seconds from the dataset's first sample (the
offset is kept in `t0_ns`). Grey images are given as 3-channel RGB (Frame's type); images with
radial-tangential distortion are undistorted to the same pinhole K, since RigInfo describes an ideal
pinhole. Ground truth of a frame: the pose of state_groundtruth_estimate0's frame S interpolated at the
frame time (SLERP), composed as T_world_cam0 = T_world_S * T_BS(S)^-1 * T_BS(cam0) with the T_BS of
both sensor.yaml files (EuRoC's cam0 T_BS is far from identity); frames outside the ground truth's time
span get none. A folder that `hsb export` wrote also holds cam0/groundtruth_T_world_optical.csv, the
scored camera's exact pose per image stamp, which is used instead when present.
"""

from __future__ import annotations

import csv
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np
import yaml
from scipy.spatial.transform import Rotation, Slerp

from harness.types import CameraCalib, CameraIntrinsics, Frame, ImuNoise, ImuSample, RigInfo


# Not part of EuRoC's layout: the exact ground truth of the scored camera (see export_euroc).
CAM_GROUND_TRUTH = "groundtruth_T_world_optical.csv"
CAM_GROUND_TRUTH_HEADER = ("#timestamp [ns] (of the image),p_WC_x [m],p_WC_y [m],p_WC_z [m],"
                           "q_WC_w [],q_WC_x [],q_WC_y [],q_WC_z []  (true pose of cam0's optical frame)")


class DatasetError(ValueError):
    """A dataset folder that cannot be read, with the file and the reason."""


def _rows(path: Path) -> list[list[str]]:
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise DatasetError(f"{path}: no data rows")
    return rows


def _yaml(path: Path) -> dict:
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    try:
        # EuRoC's files start with a %YAML directive that PyYAML's safe loader rejects in 1.0 form
        text = "\n".join(line for line in path.read_text().splitlines() if not line.startswith("%YAML"))
        return yaml.safe_load(text) or {}
    except yaml.YAMLError as exc:
        raise DatasetError(f"{path}: not valid YAML ({exc})") from None


def _T_BS(d: dict, path: Path) -> np.ndarray:
    try:
        T = np.array(d["T_BS"]["data"], dtype=float).reshape(4, 4)
    except (KeyError, ValueError, TypeError):
        raise DatasetError(f"{path}: no 4x4 T_BS") from None
    return T


def interpolate_poses(t_src: np.ndarray, T_src: np.ndarray, t_query: np.ndarray) -> list[np.ndarray | None]:
    """Poses (4x4) at t_query, SLERP on rotation and linear on translation between the source poses;
    None outside [t_src[0], t_src[-1]]."""
    slerp = Slerp(t_src, Rotation.from_matrix(T_src[:, :3, :3]))
    out: list[np.ndarray | None] = []
    inside = (t_query >= t_src[0]) & (t_query <= t_src[-1])
    R = slerp(np.clip(t_query, t_src[0], t_src[-1])).as_matrix()
    p = np.stack([np.interp(t_query, t_src, T_src[:, k, 3]) for k in range(3)], axis=1)
    for i, ok in enumerate(inside):
        if not ok:
            out.append(None)
            continue
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R[i], p[i]
        out.append(T)
    return out


class EurocReader:
    def __init__(self, root):
        root = Path(root)
        mav = root / "mav0" if (root / "mav0").is_dir() else root
        if not (mav / "cam0").is_dir():
            raise DatasetError(f"{root}: not an EuRoC folder (no mav0/cam0)")
        self.dir = mav
        cams = {"left": "cam0"} | ({"right": "cam1"} if (mav / "cam1" / "data.csv").is_file() else {})
        has_imu = (mav / "imu0" / "data.csv").is_file()
        imu_yaml = _yaml(mav / "imu0" / "sensor.yaml") if has_imu else {}
        T_B_imu = _T_BS(imu_yaml, mav / "imu0" / "sensor.yaml") if has_imu else np.eye(4)
        calibs, self._undistort = {}, {}
        for key, c in cams.items():
            path = mav / c / "sensor.yaml"
            y = _yaml(path)
            try:
                fu, fv, cu, cv = (float(v) for v in y["intrinsics"])
                w, h = (int(v) for v in y["resolution"])
            except (KeyError, ValueError, TypeError):
                raise DatasetError(f"{path}: needs intrinsics [fu, fv, cu, cv] and resolution [w, h]") from None
            K = CameraIntrinsics(w, h, fu, fv, cu, cv)
            T_imu_cam = np.linalg.inv(T_B_imu) @ _T_BS(y, path)
            calibs[key] = CameraCalib(key, K, T_imu_cam)
            dist = np.array(y.get("distortion_coefficients", [0, 0, 0, 0]), dtype=float)
            if np.any(dist != 0.0):
                self._undistort[key] = cv2.initUndistortRectifyMap(K.K, dist, None, K.K, (w, h), cv2.CV_16SC2)
            if key == "left":
                camera_rate_hz = float(y.get("rate_hz", 20.0))
        d = ImuNoise()  # EuRoC's ADIS16448 figures where the file gives none
        noise = ImuNoise(
            gyro_noise_density=float(imu_yaml.get("gyroscope_noise_density", d.gyro_noise_density)),
            gyro_random_walk=float(imu_yaml.get("gyroscope_random_walk", d.gyro_random_walk)),
            accel_noise_density=float(imu_yaml.get("accelerometer_noise_density", d.accel_noise_density)),
            accel_random_walk=float(imu_yaml.get("accelerometer_random_walk", d.accel_random_walk)),
        )
        self.rig_nominal = RigInfo(cameras=calibs, camera_rate_hz=camera_rate_hz,
                                   imu_rate_hz=float(imu_yaml.get("rate_hz", 200.0)), imu_noise=noise,
                                   has_depth=False, has_right="right" in cams, has_imu=has_imu)
        self.streams = frozenset(cams) | ({"imu"} if has_imu else set())
        self.meta = {"streams": sorted(self.streams)}
        self._cams = cams
        self._cam_rows = {key: _rows(mav / c / "data.csv") for key, c in cams.items()}
        self._imu_rows = _rows(mav / "imu0" / "data.csv") if has_imu else []
        firsts = [int(self._cam_rows["left"][0][0])] + ([int(self._imu_rows[0][0])] if self._imu_rows else [])
        self.t0_ns = min(firsts)
        gt_dir = mav / "state_groundtruth_estimate0"
        self._gt = self._read_gt(gt_dir / "data.csv")
        # cam0 in the ground-truth sensor's frame S: T_S_cam0 = T_BS(S)^-1 T_BS(cam0)
        T_B_S = _T_BS(_yaml(gt_dir / "sensor.yaml"), gt_dir / "sensor.yaml") if (gt_dir / "sensor.yaml").is_file() else np.eye(4)
        self.T_gt_cam = np.linalg.inv(T_B_S) @ _T_BS(_yaml(mav / "cam0" / "sensor.yaml"), mav / "cam0" / "sensor.yaml")
        self._cam_gt = self._read_cam_gt(mav / "cam0" / CAM_GROUND_TRUTH)

    def _t(self, ns: str) -> float:
        return (int(ns) - self.t0_ns) * 1e-9

    def _read_gt(self, path: Path):
        if not path.is_file():
            return None
        rows = _rows(path)
        try:
            v = np.array([[float(x) for x in r[:8]] for r in rows])
        except ValueError as exc:
            raise DatasetError(f"{path}: {exc}") from None
        t = np.array([self._t(r[0]) for r in rows])  # from the text: float64 ns would lose precision
        T = np.repeat(np.eye(4)[None], len(v), axis=0)
        T[:, :3, :3] = Rotation.from_quat(v[:, [5, 6, 7, 4]]).as_matrix()  # file: w x y z
        T[:, :3, 3] = v[:, 1:4]
        return t, T

    @staticmethod
    def _read_cam_gt(path: Path) -> dict[int, np.ndarray] | None:
        """{image stamp ns: T_world_cam0} from an hsb export's exact camera ground truth, or None."""
        if not path.is_file():
            return None
        out = {}
        for r in _rows(path):
            try:
                v = [float(x) for x in r[1:8]]
                T = np.eye(4)
                T[:3, :3] = Rotation.from_quat([v[4], v[5], v[6], v[3]]).as_matrix()  # file: w x y z
                T[:3, 3] = v[:3]
                out[int(r[0])] = T
            except (ValueError, IndexError) as exc:
                raise DatasetError(f"{path}: {exc}") from None
        return out

    def imu(self) -> Iterator[tuple[ImuSample, None]]:
        for r in self._imu_rows:
            try:
                g = np.array([float(x) for x in r[1:4]])
                a = np.array([float(x) for x in r[4:7]])
            except ValueError as exc:
                raise DatasetError(f"{self.dir / 'imu0' / 'data.csv'}: {exc}") from None
            yield ImuSample(self._t(r[0]), g, a), None

    def _image(self, key: str, name: str) -> np.ndarray:
        path = self.dir / self._cams[key] / "data" / name.strip()
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise DatasetError(f"{path}: missing or unreadable image")
        if key in self._undistort:
            img = cv2.remap(img, *self._undistort[key], cv2.INTER_LINEAR)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)  # grey files come back as 3 equal channels

    def frames(self, load_images: bool = True, streams: frozenset[str] | None = None) -> Iterator[tuple[Frame, dict]]:
        left = self._cam_rows["left"]
        right = {r[0]: r[1] for r in self._cam_rows.get("right", [])}
        t = np.array([self._t(r[0]) for r in left])
        gts = [None] * len(t)
        if self._cam_gt is not None:
            gts = [self._cam_gt.get(int(r[0])) for r in left]
        elif self._gt is not None:
            gts = [None if T is None else T @ self.T_gt_cam for T in interpolate_poses(*self._gt, t)]
        want = {"left", "right"} if streams is None else set(streams)
        for i, r in enumerate(left):
            imgs = {}
            if load_images and "left" in want:
                imgs["left"] = self._image("left", r[1])
            if load_images and "right" in want and r[0] in right:
                imgs["right"] = self._image("right", right[r[0]])
            gt = {"t_true": float(t[i]), "T_world_left_optical": gts[i]}
            yield Frame(i, float(t[i]), imgs.get("left"), imgs.get("right"), None), gt


# TUM RGB-D's published calibration of its Kinects (fx, fy, cx, cy; distortion k1, k2, p1, p2, k3), by
# the "freiburgN" in a sequence's name; freiburg3 images are already undistorted.
TUM_CALIBRATIONS = {
    "freiburg1": ((517.3, 516.5, 318.6, 255.3), (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "freiburg2": ((520.9, 521.0, 325.1, 249.7), (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "freiburg3": ((535.4, 539.2, 320.1, 247.6), (0.0, 0.0, 0.0, 0.0, 0.0)),
}
TUM_DEPTH_SCALE = 5000.0
TUM_MAX_DIFF_S = 0.02  # TUM's associate.py default: an RGB image and a depth map within 20 ms pair up


def _stamped_lines(path: Path, t0: Decimal | None = None) -> list[tuple[float, list[str], str]]:
    """(time s, the other columns, the stamp's text) of each data line; with t0, the time is stamp - t0
    computed on the decimal text (TUM's 1.3e9 s stamps as float64 would keep only 0.2 us)."""
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            stamp = Decimal(parts[0])
            if not stamp.is_finite():
                raise InvalidOperation
            out.append((float(stamp - t0) if t0 is not None else float(stamp), parts[1:], parts[0]))
        except InvalidOperation:
            raise DatasetError(f"{path}:{n}: the first column is not a timestamp") from None
    if not out:
        raise DatasetError(f"{path}: no data lines")
    return out


class TumRgbdReader:
    """TUM RGB-D (`--format tum-rgbd`): rgb.txt, depth.txt (paired one-to-one with the RGB images within
    20 ms, closest first, as TUM's associate.py does; unpaired images are skipped), groundtruth.txt (the colour camera's optical
    frame), intrinsics from camera.yaml (what `hsb export --format tum-rgbd` writes) or TUM's published
    ones by the freiburgN in the folder name (fr1/fr2 images and depth undistorted to the pinhole). No
    IMU: TUM's accelerometer has no gyro and no known frame. Times are seconds from the first image."""

    def __init__(self, root):
        root = Path(root)
        if not (root / "rgb.txt").is_file():
            raise DatasetError(f"{root}: not a TUM RGB-D folder (no rgb.txt)")
        self.dir = root
        cam_yaml = root / "camera.yaml"
        dist = np.zeros(5)
        if cam_yaml.is_file():
            c = _yaml(cam_yaml)
            try:
                K = CameraIntrinsics(int(c["width"]), int(c["height"]), float(c["fx"]), float(c["fy"]),
                                     float(c["cx"]), float(c["cy"]))
            except (KeyError, ValueError, TypeError):
                raise DatasetError(f"{cam_yaml}: needs fx, fy, cx, cy, width, height") from None
            self.depth_scale = float(c.get("depth_scale", TUM_DEPTH_SCALE))
        else:
            which = [k for k in TUM_CALIBRATIONS if k in root.resolve().name]
            if not which:
                raise DatasetError(f"{root}: no camera.yaml and no freiburg1/2/3 in the folder name to take "
                                   "TUM's calibration from")
            (fx, fy, cx, cy), d = TUM_CALIBRATIONS[which[0]]
            K, dist, self.depth_scale = CameraIntrinsics(640, 480, fx, fy, cx, cy), np.array(d), TUM_DEPTH_SCALE
        self._undistort = (cv2.initUndistortRectifyMap(K.K, dist, None, K.K, (K.width, K.height), cv2.CV_16SC2)
                           if np.any(dist != 0.0) else None)
        # every stamp is read relative to rgb.txt's first one, exactly (on the decimal text)
        t_ref = Decimal(_stamped_lines(root / "rgb.txt")[0][2])
        rgb = _stamped_lines(root / "rgb.txt", t_ref)
        depth = _stamped_lines(root / "depth.txt", t_ref) if (root / "depth.txt").is_file() else None
        self._pairs = self._associate(rgb, depth)
        if not self._pairs:
            raise DatasetError(f"{root}: no RGB image has a depth map within {TUM_MAX_DIFF_S * 1e3:.0f} ms")
        first = self._pairs[0][0]  # times are from the first paired image
        self._pairs = [(t - first, r, d) for t, r, d in self._pairs]
        self.t0 = float(t_ref) + first
        self.t0_ns = int(round(self.t0 * 1e9))
        rate = (len(self._pairs) - 1) / max(self._pairs[-1][0], 1e-9) if len(self._pairs) > 1 else 30.0
        has_depth = depth is not None
        self.rig_nominal = RigInfo(cameras={"left": CameraCalib("left", K, np.eye(4))}, camera_rate_hz=float(rate),
                                   imu_rate_hz=0.0, imu_noise=ImuNoise(), has_depth=has_depth, has_right=False,
                                   has_imu=False)
        self.streams = frozenset({"left"} | ({"depth"} if has_depth else set()))
        self.meta = {"streams": sorted(self.streams)}
        self._gt = None
        if (root / "groundtruth.txt").is_file():
            rows = _stamped_lines(root / "groundtruth.txt", t_ref)
            try:
                v = np.array([[float(x) for x in r[:7]] for _, r, _ in rows])
            except ValueError as exc:
                raise DatasetError(f"{root / 'groundtruth.txt'}: {exc}") from None
            T = np.repeat(np.eye(4)[None], len(v), axis=0)
            T[:, :3, :3] = Rotation.from_quat(v[:, 3:7]).as_matrix()  # qx qy qz qw
            T[:, :3, 3] = v[:, :3]
            self._gt = (np.array([t for t, _, _ in rows]) - first, T)

    @staticmethod
    def _associate(rgb, depth) -> list[tuple[float, str, str | None]]:
        """(t, rgb file, depth file) pairs by TUM's associate.py rule: every (rgb, depth) pair closer
        than TUM_MAX_DIFF_S is a candidate; the closest candidates are taken first and each image is
        used at most once (one-to-one); rgb images left without a depth map are skipped. In rgb order."""
        if depth is None:
            return [(t, r[0], None) for t, r, _ in rgb]
        td = np.array([t for t, _, _ in depth])
        order = np.argsort(td, kind="stable")
        td_sorted = td[order]
        candidates = []  # (|difference|, rgb index, depth index), depth maps within the window only
        for a, (t, _, _) in enumerate(rgb):
            lo, hi = np.searchsorted(td_sorted, [t - TUM_MAX_DIFF_S, t + TUM_MAX_DIFF_S])
            for b in order[lo:hi]:
                d = abs(t - td[b])
                if d < TUM_MAX_DIFF_S:  # associate.py: abs(a - b) < max_difference
                    candidates.append((d, a, int(b)))
        candidates.sort()  # closest first; ties in file order
        used_rgb, used_depth, match = set(), set(), {}
        for _, a, b in candidates:
            if a not in used_rgb and b not in used_depth:
                used_rgb.add(a)
                used_depth.add(b)
                match[a] = b
        return [(rgb[a][0], rgb[a][1][0], depth[match[a]][1][0]) for a in sorted(match)]

    def imu(self) -> Iterator[tuple[ImuSample, None]]:
        return iter(())

    def _read(self, name: str, flags: int) -> np.ndarray:
        path = self.dir / name
        img = cv2.imread(str(path), flags)
        if img is None:
            raise DatasetError(f"{path}: missing or unreadable image")
        return img

    def frames(self, load_images: bool = True, streams: frozenset[str] | None = None) -> Iterator[tuple[Frame, dict]]:
        t = np.array([p[0] for p in self._pairs])
        gts = [None] * len(t) if self._gt is None else interpolate_poses(*self._gt, t)
        want = {"left", "depth"} if streams is None else set(streams)
        for i, (_, rgb_name, depth_name) in enumerate(self._pairs):
            left = depth = None
            if load_images and "left" in want:
                left = self._read(rgb_name, cv2.IMREAD_COLOR)
                if self._undistort is not None:
                    left = cv2.remap(left, *self._undistort, cv2.INTER_LINEAR)
                left = cv2.cvtColor(left, cv2.COLOR_BGR2RGB)
            if load_images and "depth" in want and depth_name is not None:
                raw = self._read(depth_name, cv2.IMREAD_UNCHANGED)
                if self._undistort is not None:  # registered to the RGB image: the same map, no blending
                    raw = cv2.remap(raw, *self._undistort, cv2.INTER_NEAREST)
                depth = raw.astype(np.float32) / np.float32(self.depth_scale)
            yield Frame(i, float(t[i]), left, None, depth), {"t_true": float(t[i]), "T_world_left_optical": gts[i]}
