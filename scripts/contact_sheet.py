"""Contact sheets of the scene families: a grid of head-camera frames, one row per seed, so anyone can
judge whether the scenes look like buildings.

Frames are 640x480 renders of the kinematic head camera of scripts/scene_features.py (1.55 m high,
5 deg down, looking along a seeded tour), taken at evenly spaced points of the tour, scaled down to
`--thumb` width and written as one JPEG per family (docs/scenes_<family>.jpg by default). The
camera's exposure and vignetting (harness/sensor_models/exposure.py) are applied as the rig applies them, the
exposure settled on each shot (the auto-exposure's first frame, a mid target grey); no noise, no blur.

    MUJOCO_GL=egl .venv/bin/python scripts/contact_sheet.py                # all families, seeds 0 1 2
    MUJOCO_GL=egl .venv/bin/python scripts/contact_sheet.py --family office --seeds 3 4 5 --out /tmp/sheets
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))
import scenes  # noqa: E402
from harness.atomic import write_bytes_atomic  # noqa: E402
from harness.sensor_models.exposure import TARGET_GREY, AutoExposure, vignette_gain  # noqa: E402
from scene_features import FOVY, HEIGHT, HEIGHT_M, RATE_HZ, SPEED_MPS, WIDTH, head_poses  # noqa: E402

VIGNETTE_STRENGTH = 0.25  # the rig's default (CameraNoiseConfig.vignetting)


def family_frames(family: str, seed: int, n: int, asset_dir: pathlib.Path) -> list[np.ndarray]:
    """n RGB 640x480 frames (uint8) along a seeded 60 m tour of (family, seed)."""
    scene = scenes.generate(family, seed, asset_dir)
    body = scene.spec.worldbody.add_body(name="sheetcam", mocap=True, pos=[0, 0, HEIGHT_M])
    body.add_camera(name="sheetcam", fovy=FOVY, xyaxes=[0, -1, 0, 0, 0, 1])
    model = scene.spec.compile()
    data = mujoco.MjData(model)
    mid = int(model.body("sheetcam").mocapid[0])
    tour = scene.sample_tour(60.0, np.random.default_rng([seed, 99]))
    total = float(np.linalg.norm(np.diff(tour, axis=0), axis=1).sum())
    warm = 8  # a few frames of settled heading before each shot
    gain = vignette_gain(HEIGHT, WIDTH, VIGNETTE_STRENGTH)[..., None]
    # Shots at distinct places: tours often come back along the way they went.
    shots: list[tuple[np.ndarray, np.ndarray]] = []
    for s0 in np.linspace(0.04 * total, 0.96 * total, 6 * n):
        pose = head_poses(tour, warm, max(float(s0) - warm * SPEED_MPS / RATE_HZ, 0.0))[-1]
        if all(np.linalg.norm(pose[0][:2] - p[:2]) > 1.5 for p, _ in shots):
            shots.append(pose)
    shots = [shots[int(i)] for i in np.linspace(0, len(shots) - 1, min(n, len(shots)))]
    out = []
    with mujoco.Renderer(model, HEIGHT, WIDTH) as renderer:
        for pos, quat in shots:
            data.mocap_pos[mid], data.mocap_quat[mid] = pos, quat
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="sheetcam")
            img = renderer.render()
            exposure = AutoExposure(0.0, 1.0 / RATE_HZ, VIGNETTE_STRENGTH, np.random.default_rng(0))
            exposure.target_grey = float(np.mean(TARGET_GREY))
            out.append(np.clip(img * (exposure.next_gain(img) * gain), 0, 255).astype(np.uint8))
    return out


def contact_sheet(rows: list[tuple[str, list[np.ndarray]]], thumb_w: int) -> np.ndarray:
    """RGB sheet: one row of thumbnails per (label, frames), label drawn on each row's first thumbnail."""
    thumb_h = thumb_w * HEIGHT // WIDTH
    lines = []
    for label, frames in rows:
        thumbs = [cv2.resize(f, (thumb_w, thumb_h), interpolation=cv2.INTER_AREA) for f in frames]
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        cv2.rectangle(thumbs[0], (0, 0), (tw + 10, th + 10), (0, 0, 0), -1)
        cv2.putText(thumbs[0], label, (5, th + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        lines.append(np.concatenate([np.pad(t, ((1, 1), (1, 1), (0, 0))) for t in thumbs], axis=1))
    return np.concatenate(lines, axis=0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="all", help=f"one of {scenes.names()} or 'all'")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--frames", type=int, default=4, help="frames per seed (one row)")
    ap.add_argument("--thumb", type=int, default=240, help="thumbnail width, px")
    ap.add_argument("--quality", type=int, default=82, help="JPEG quality")
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "docs")
    a = ap.parse_args(argv)
    if a.family != "all" and a.family not in scenes.names():
        ap.error(f"unknown family {a.family!r}; valid: {', '.join(scenes.names())} or all")
    if a.frames < 1 or not 32 <= a.thumb <= WIDTH:
        ap.error(f"--frames must be >= 1 and --thumb in 32..{WIDTH}")
    a.out.mkdir(parents=True, exist_ok=True)
    for fam in scenes.names() if a.family == "all" else [a.family]:
        with tempfile.TemporaryDirectory() as tmp:
            rows = [(f"{fam} seed {s}", family_frames(fam, s, a.frames, pathlib.Path(tmp))) for s in a.seeds]
        sheet = contact_sheet(rows, a.thumb)
        ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, a.quality])
        if not ok:
            raise OSError(f"could not encode the {fam} contact sheet")
        path = a.out / f"scenes_{fam}.jpg"
        write_bytes_atomic(path, jpg.tobytes())
        print(f"{path}  {sheet.shape[1]}x{sheet.shape[0]}  {len(jpg) / 1024:.0f} KB", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
