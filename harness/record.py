"""The sensor log of an episode: everything the rig produced, with its ground truth, for replay and export.

The log stores the *noise-free* renders plus what re-creates the noise exactly (episode seed, camera
noise settings, each frame's angular rate for motion blur): SensorLogReader.frames() applies the same
CameraNoiseModel with the same per-stream generators in the same order, so replay sees the frames the
live run saw. Why: sensor noise does not compress. A 640x480 noisy depth image is ~340 KB as a PNG,
the noise-free one 5-60 KB (apartment scene: ~55 KB); RGB as JPEG q95 is ~100-140 KB either way. The same log also
replays with other noise settings, or none (frames(camera_noise=...)), without rendering again.

Layout of <episode_dir>/sensors/:
  rig.json     true and nominal RigInfo, streams, counts, seed and camera noise settings; written last,
               at close: its presence marks a complete log
  imu.csv      one row per IMU sample: t, gyro, accel (noisy, as the IMU reported them), then ground
               truth (IMU position, orientation w,x,y,z, velocity in world, true biases, noise-free
               readings, instantaneous rate)
  frames.csv   one row per frame: index, t (camera clock, includes the camera-IMU offset), t_true,
               T_world_left_optical and T_world_imu as tx ty tz qx qy qz qw, omega_cam (rad/s, left
               optical frame), image file names
  left/, right/  <index>.jpg, noise-free RGB as JPEG q95 (default), or <index>.png, lossless
               (image_format="png")
  depth/       <index>.png, noise-free depth on the sensor's 1 mm grid as uint16 millimetres,
               0 = no return (lossless: the re-created depth equals the live depth bit for bit)

RGB as JPEG q95 by default: 1-2 ms to encode instead of 20-30 ms for PNG, several times smaller; the
price is JPEG's ~1-3 grey levels of change before the read noise is re-applied, so replayed RGB differs
slightly from the live run's (every replay of one log is identical). image_format="png" makes replay
equal the live run bit for bit. Floats are written with repr(), so they read back exact. Every file is
written to a temporary name and renamed into place; the CSVs are renamed at close.
"""

from __future__ import annotations

import csv
import heapq
import json
import os
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from harness.atomic import write_json_atomic
from harness.depth_grid import depth_from_mm, depth_to_mm_u16
from harness.spec import CameraNoiseConfig
from harness.types import CameraCalib, CameraIntrinsics, Frame, ImuNoise, ImuSample, RigInfo

LOG_DIR = "sensors"
FORMAT = "hsb-sensor-log"
VERSION = 1

IMU_COLUMNS = (
    ["t", "gx", "gy", "gz", "ax", "ay", "az"]
    + [f"p_{a}" for a in "xyz"] + [f"q_{a}" for a in "wxyz"] + [f"v_{a}" for a in "xyz"]
    + [f"bg_{a}" for a in "xyz"] + [f"ba_{a}" for a in "xyz"]
    + [f"gyro_true_{a}" for a in "xyz"] + [f"accel_true_{a}" for a in "xyz"] + [f"omega_{a}" for a in "xyz"]
)
_POSE = ["tx", "ty", "tz", "qx", "qy", "qz", "qw"]
FRAME_COLUMNS = (
    ["index", "t", "t_true"] + [f"cam_{c}" for c in _POSE] + [f"imu_{c}" for c in _POSE]
    + [f"omega_{a}" for a in "xyz"] + ["left", "right", "depth"]
)


# ------------------------------------------------------------------------------------------------
# RigInfo <-> JSON
# ------------------------------------------------------------------------------------------------
def rig_to_dict(rig: RigInfo) -> dict:
    """A JSON-ready dict of a RigInfo (floats kept exact)."""
    cams = {}
    for key, c in rig.cameras.items():
        K = c.intrinsics
        cams[key] = {
            "name": c.name,
            "intrinsics": {"width": K.width, "height": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy},
            "T_imu_cam": np.asarray(c.T_imu_cam, dtype=float).tolist(),
        }
    n = rig.imu_noise
    return {
        "cameras": cams,
        "camera_rate_hz": rig.camera_rate_hz,
        "imu_rate_hz": rig.imu_rate_hz,
        "imu_noise": {"gyro_noise_density": n.gyro_noise_density, "gyro_random_walk": n.gyro_random_walk,
                      "accel_noise_density": n.accel_noise_density, "accel_random_walk": n.accel_random_walk},
        "has_depth": rig.has_depth, "has_right": rig.has_right, "has_imu": rig.has_imu,
        "gravity_mps2": rig.gravity_mps2,
        "depth_range_m": list(rig.depth_range_m),
    }


def rig_from_dict(d: dict) -> RigInfo:
    cams = {
        key: CameraCalib(c["name"], CameraIntrinsics(**c["intrinsics"]), np.array(c["T_imu_cam"], dtype=float))
        for key, c in d["cameras"].items()
    }
    return RigInfo(
        cameras=cams, camera_rate_hz=d["camera_rate_hz"], imu_rate_hz=d["imu_rate_hz"],
        imu_noise=ImuNoise(**d["imu_noise"]), has_depth=d["has_depth"], has_right=d["has_right"],
        has_imu=d["has_imu"], gravity_mps2=d["gravity_mps2"], depth_range_m=tuple(d["depth_range_m"]),
    )


def pose_to_tum(T: np.ndarray) -> list[float]:
    """4x4 -> [tx, ty, tz, qx, qy, qz, qw]."""
    q = Rotation.from_matrix(np.asarray(T)[:3, :3]).as_quat()
    return [float(x) for x in np.asarray(T)[:3, 3]] + [float(x) for x in q]


def pose_from_tum(v) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(np.asarray(v[3:7], dtype=float)).as_matrix()
    T[:3, 3] = np.asarray(v[:3], dtype=float)
    return T


# Noise-free depth is smooth: zlib level 3 makes a 640x480 frame 5-60 KB in ~10 ms (level 6: 30 %
# smaller, twice the time; level 1: 35 % larger, 20 % faster).
_DEPTH_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 3]


def _atomic_write_image(path: Path, img: np.ndarray, params: list[int]) -> None:
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)  # keep the suffix: it picks the codec
    if not cv2.imwrite(str(tmp), img, params):
        raise OSError(f"could not write image {tmp}")
    os.replace(tmp, path)


def _f(x) -> str:
    return repr(float(x))


class SensorLogWriter:
    """Writes <episode_dir>/sensors/. streams: those recorded (images absent from a frame are skipped).
    image_format: "jpg" (q95, default) or "png" (lossless) for left/right RGB."""

    def __init__(self, episode_dir, rig_true: RigInfo, rig_nominal: RigInfo, streams: frozenset[str],
                 image_format: str = "jpg"):
        if image_format not in ("png", "jpg"):
            raise ValueError(f"image_format must be 'png' or 'jpg', got {image_format!r}")
        self.dir = Path(episode_dir) / LOG_DIR
        self.dir.mkdir(parents=True, exist_ok=True)
        if (self.dir / "rig.json").exists():
            raise FileExistsError(f"{self.dir} already holds a finished sensor log; use a fresh episode folder")
        self.rig_true, self.rig_nominal = rig_true, rig_nominal
        self.streams = frozenset(streams)
        self.image_format = image_format
        self._img_params = [cv2.IMWRITE_PNG_COMPRESSION, 1] if image_format == "png" else [cv2.IMWRITE_JPEG_QUALITY, 95]
        self._imu_f = open(self.dir / "imu.csv.partial", "w", newline="")
        self._frames_f = open(self.dir / "frames.csv.partial", "w", newline="")
        self._imu_f.write(",".join(IMU_COLUMNS) + "\n")
        self._frames_f.write(",".join(FRAME_COLUMNS) + "\n")
        self.n_imu = 0
        self.n_frames = 0
        self._noise_key = None
        self._closed = False

    def write_imu(self, sample: ImuSample, gt: dict) -> None:
        """One IMU sample and its ground truth (SensorSuite.sample_imu's dict)."""
        vals = [sample.t, *sample.gyro, *sample.accel, *gt["p"], *gt["q_wxyz"], *gt["v"], *gt["bg"], *gt["ba"],
                *gt["gyro_true"], *gt["accel_true"], *gt["omega"]]
        self._imu_f.write(",".join(_f(v) for v in vals) + "\n")
        self.n_imu += 1

    def write_frame(self, frame: Frame, gt: dict) -> None:
        """One frame and its ground truth (SensorSuite.capture_frame's dict, which carries the
        noise-free renders in gt["clean"], the blur rate gt["omega_cam"] and gt["noise_key"]).
        Every captured frame must be written, in order (index 0, 1, 2, ...): the reader re-creates the
        noise of frame k by drawing the noise of frames 0..k-1 first."""
        if frame.index != self.n_frames:
            raise ValueError(f"SensorLogWriter: frame index {frame.index} written after {self.n_frames} frames; "
                             "record every captured frame, in order, from index 0")
        missing = [k for k in ("clean", "omega_cam", "noise_key") if k not in gt]
        if missing:
            raise ValueError(f"SensorLogWriter.write_frame: ground truth lacks {missing}; pass the dict that "
                             "SensorSuite.capture_frame returned")
        if self._noise_key is None:
            self._noise_key = gt["noise_key"]
        elif gt["noise_key"] != self._noise_key:
            raise ValueError("SensorLogWriter: frames of one log must share one seed and camera noise setting")
        clean = gt["clean"]
        names = {}
        for key in ("left", "right"):
            if getattr(frame, key) is not None:
                (self.dir / key).mkdir(exist_ok=True)
                name = f"{key}/{frame.index:06d}.{self.image_format}"
                _atomic_write_image(self.dir / name, cv2.cvtColor(clean[key], cv2.COLOR_RGB2BGR), self._img_params)
                names[key] = name
        if frame.depth is not None:
            (self.dir / "depth").mkdir(exist_ok=True)
            name = f"depth/{frame.index:06d}.png"
            _atomic_write_image(self.dir / name, depth_to_mm_u16(clean["depth"]), _DEPTH_PNG)
            names["depth"] = name
        row = [str(int(frame.index)), _f(frame.t), _f(gt["t_true"])]
        row += [_f(v) for v in pose_to_tum(gt["T_world_left_optical"])]
        row += [_f(v) for v in pose_to_tum(gt["T_world_imu"])]
        row += [_f(v) for v in gt["omega_cam"]]
        row += [names.get("left", ""), names.get("right", ""), names.get("depth", "")]
        self._frames_f.write(",".join(row) + "\n")
        self.n_frames += 1

    def close(self) -> None:
        """Finalize: rename the CSVs into place, then write rig.json (the completion mark)."""
        if self._closed:
            return
        for f, name in ((self._imu_f, "imu.csv"), (self._frames_f, "frames.csv")):
            f.close()
            os.replace(self.dir / (name + ".partial"), self.dir / name)
        meta = {
            "format": FORMAT, "version": VERSION, "streams": sorted(self.streams),
            "image_format": self.image_format, "n_imu": self.n_imu, "n_frames": self.n_frames,
            "depth_unit_m": 0.001,
            "noise": self._noise_key,  # None when no frame was written
            "rig_true": rig_to_dict(self.rig_true), "rig_nominal": rig_to_dict(self.rig_nominal),
        }
        write_json_atomic(self.dir / "rig.json", meta)
        self._closed = True

    def __enter__(self) -> "SensorLogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def time_ordered(imu, frames) -> Iterator[tuple[str, object, dict | None]]:
    """Merge (ImuSample, gt) and (Frame, gt) iterables, each in time order, into ("imu" | "frame", item,
    gt) in time order, as a SLAM system is fed: on a tie the IMU sample comes first."""
    a = ((s.t, 0, n, "imu", s, g) for n, (s, g) in enumerate(imu))
    b = ((f.t, 1, n, "frame", f, g) for n, (f, g) in enumerate(frames))
    for _, _, _, kind, item, gt in heapq.merge(a, b, key=lambda e: e[:3]):
        yield kind, item, gt


def has_sensor_log(episode_dir) -> bool:
    return (Path(episode_dir) / LOG_DIR / "rig.json").is_file()


class SensorLogReader:
    """Reads a finished sensor log. imu() and frames() iterate in recorded order; events() merges them
    by timestamp (an IMU sample before a frame of the same time), as a replay feeds a SLAM system."""

    def __init__(self, episode_dir):
        self.dir = Path(episode_dir) / LOG_DIR
        meta_path = self.dir / "rig.json"
        if not meta_path.is_file():
            partial = (self.dir / "imu.csv.partial").exists()
            raise FileNotFoundError(
                f"no finished sensor log in {self.dir}: "
                + ("the recording was never closed (the run stopped early)" if partial
                   else "the episode was not run with --record")
            )
        meta = json.loads(meta_path.read_text())
        if meta.get("format") != FORMAT or meta.get("version") != VERSION:
            raise ValueError(f"{meta_path}: not a {FORMAT} v{VERSION} file (found {meta.get('format')} "
                             f"v{meta.get('version')})")
        self.meta = meta
        self.streams = frozenset(meta["streams"])
        self.rig_true = rig_from_dict(meta["rig_true"])
        self.rig_nominal = rig_from_dict(meta["rig_nominal"])

    @property
    def n_frames(self) -> int:
        return int(self.meta["n_frames"])

    @property
    def n_imu(self) -> int:
        return int(self.meta["n_imu"])

    def imu(self) -> Iterator[tuple[ImuSample, dict]]:
        """(ImuSample, gt) with gt keys p, q_wxyz, v, bg, ba, gyro_true, accel_true, omega (numpy arrays)."""
        with open(self.dir / "imu.csv", newline="") as f:
            reader = csv.reader(f)
            header = next(reader)
            if header != IMU_COLUMNS:
                raise ValueError(f"{self.dir / 'imu.csv'}: unexpected columns {header[:8]}...")
            for row in reader:
                v = np.array([float(x) for x in row])
                gt = {"t": v[0], "p": v[7:10], "q_wxyz": v[10:14], "v": v[14:17], "bg": v[17:20], "ba": v[20:23],
                      "gyro_true": v[23:26], "accel_true": v[26:29], "omega": v[29:32]}
                yield ImuSample(float(v[0]), v[1:4], v[4:7]), gt

    def _frame_rows(self) -> Iterator[dict]:
        with open(self.dir / "frames.csv", newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != FRAME_COLUMNS:
                raise ValueError(f"{self.dir / 'frames.csv'}: unexpected columns {reader.fieldnames}")
            yield from reader

    def _load_rgb(self, name: str) -> np.ndarray | None:
        if not name:
            return None
        img = cv2.imread(str(self.dir / name), cv2.IMREAD_COLOR)
        if img is None:
            raise FileNotFoundError(f"sensor log image missing or unreadable: {self.dir / name}")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def load_depth_mm(self, name: str) -> np.ndarray:
        img = cv2.imread(str(self.dir / name), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16:
            raise FileNotFoundError(f"sensor log depth image missing or not 16-bit: {self.dir / name}")
        return img

    def frames(self, load_images: bool = True, noise: bool = True,
               camera_noise: CameraNoiseConfig | None = None,
               streams: frozenset[str] | None = None) -> Iterator[tuple[Frame, dict]]:
        """(Frame, gt) in order; gt: t_true, T_world_left_optical, T_world_imu, omega_cam, file names.

        noise=True re-creates the live run's noisy frames (same seed, same settings, same draw order);
        camera_noise overrides the recorded settings (e.g. CameraNoiseConfig(pixel_noise_std=0) for an
        ablation); noise=False gives the noise-free renders. Depth is float32 metres, 0 = no return.
        streams: load only these of {"left", "right", "depth"} (None: all recorded); each stream has its
        own noise generator, so leaving one out changes none of the others."""
        model = None
        if load_images and noise and self.meta.get("noise") is not None:
            from harness.sensor_models.camera import camera_noise_for

            # Logs from before sensors 0.3.0 had no exposure model: replay them without one.
            recorded = {"auto_exposure_tau_s": 0.0, "vignetting": 0.0} | self.meta["noise"]["camera_noise"]
            cfg = camera_noise or CameraNoiseConfig.model_validate(recorded)
            model = camera_noise_for(cfg, self.rig_true.cameras["left"].intrinsics, int(self.meta["noise"]["seed"]),
                                     self.rig_true.camera_rate_hz)
        for r in self._frame_rows():
            omega = np.array([float(r[f"omega_{a}"]) for a in "xyz"])
            gt = {
                "t_true": float(r["t_true"]),
                "T_world_left_optical": pose_from_tum([float(r[f"cam_{c}"]) for c in _POSE]),
                "T_world_imu": pose_from_tum([float(r[f"imu_{c}"]) for c in _POSE]),
                "omega_cam": omega,
                "files": {k: r[k] for k in ("left", "right", "depth") if r[k]},
            }
            images = {}
            if load_images:
                for key in ("left", "right"):
                    if r[key] and (streams is None or key in streams):
                        images[key] = self._load_rgb(r[key])
                if r["depth"] and (streams is None or "depth" in streams):
                    images["depth"] = depth_from_mm(self.load_depth_mm(r["depth"]))
                if model is not None:
                    images = model.apply(images, omega)
            gt["T_world_cam"] = gt["T_world_left_optical"]
            yield Frame(int(r["index"]), float(r["t"]), images.get("left"), images.get("right"),
                        images.get("depth")), gt

    def events(self) -> Iterator[tuple[str, object]]:
        """("imu", ImuSample) and ("frame", Frame) in time order; ties put the IMU sample first."""
        for kind, item, _ in time_ordered(self.imu(), self.frames()):
            yield kind, item
