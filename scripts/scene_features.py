"""ORB feature figures of scene families along a tour, seen by a kinematic head camera (for tuning).

The camera moves along a seeded tour at 1.55 m height and 0.45 m/s, 15 Hz, 640x480, fovy 60 deg, with a
walking head's bob (16 mm peak to peak at 2 Hz) and yaw wobble (10 deg peak to peak at 1 Hz), the rig's
auto-exposure with its lag and vignetting (harness/sensor_models/exposure.py, the rig's defaults; --no-exposure
for the raw render), plus 2 grey levels of pixel noise. "grey" is the raw render's mean grey level
(the light in the scene, before exposure): its p10/p90 across frames is the contrast between places. The benchmark later measures the walking robot's real frames with the same
scenes.features functions.

    MUJOCO_GL=egl .venv/bin/python scripts/scene_features.py --family apartment --seed 0 --frames 120
    MUJOCO_GL=egl .venv/bin/python scripts/scene_features.py --family all --seed 0 1 2 --json out.json
    MUJOCO_GL=egl .venv/bin/python scripts/scene_features.py --render-cost --family all --seed 0 1 --frames 60

--render-cost draws the same head poses through the harness's own renderer (harness/sim/render.py: left
RGB + depth in one pass, culled and sorted, llvmpipe on one raster thread) and prints CPU ms per frame
per family, its ratio to the mean over the families of that run, geoms drawn, and texture sizes: the
figures behind "family X renders slower" (wall-clock speed on a shared VM drifts up to 2x; CPU time
of this process, raster thread included, drifts less, and families are interleaved frame by frame).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe rasterizes on one thread, as bench_all measures

import cv2  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import scenes  # noqa: E402
from harness.atomic import write_json_atomic  # noqa: E402
from harness.sensor_models.exposure import AutoExposure  # noqa: E402
from harness.spec import CameraNoiseConfig  # noqa: E402
from scenes.appearance import decor_repetition, wall_finish_shares  # noqa: E402
from scenes.features import TEXTURELESS_RMS_GRAD, frame_feature_stats, summarize_feature_stats, textureless_fraction  # noqa: E402

HEIGHT_M, SPEED_MPS, RATE_HZ = 1.55, 0.45, 15.0
WIDTH, HEIGHT, FOVY = 640, 480, 60.0
PITCH_DOWN_RAD = np.deg2rad(5.0)
MAX_YAW_RATE = 0.6


def head_poses(tour: np.ndarray, n: int, start_s: float, t0: float = 0.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """n camera (pos (3,), quat wxyz) poses at RATE_HZ from arc length start_s along the tour.
    Heading looks 0.6 m ahead along the path, rate-limited to MAX_YAW_RATE, plus walking wobble."""
    seg = np.linalg.norm(np.diff(tour, axis=0), axis=1)
    acc = np.concatenate([[0.0], np.cumsum(seg)])

    def at(s):
        s = np.clip(s, 0, acc[-1])
        return np.array([np.interp(s, acc, tour[:, 0]), np.interp(s, acc, tour[:, 1])])

    out, yaw = [], None
    dt = 1.0 / RATE_HZ
    for k in range(n):
        t = t0 + k * dt
        s = start_s + SPEED_MPS * k * dt
        p, ahead = at(s), at(s + 0.6)
        want = float(np.arctan2(*(ahead - p)[::-1])) if np.linalg.norm(ahead - p) > 1e-6 else (yaw or 0.0)
        if yaw is None:
            yaw = want
        err = (want - yaw + np.pi) % (2 * np.pi) - np.pi
        yaw += float(np.clip(err, -MAX_YAW_RATE * dt, MAX_YAW_RATE * dt))
        wob_yaw = np.deg2rad(5.0) * np.sin(2 * np.pi * 1.0 * t)
        pitch = PITCH_DOWN_RAD + np.deg2rad(1.0) * np.sin(2 * np.pi * 2.0 * t + 0.5)
        z = HEIGHT_M + 0.008 * np.sin(2 * np.pi * 2.0 * t)
        psi = yaw + wob_yaw
        q_yaw = np.array([np.cos(psi / 2), 0, 0, np.sin(psi / 2)])
        q_pitch = np.array([np.cos(pitch / 2), 0, np.sin(pitch / 2), 0])
        q = np.empty(4)
        mujoco.mju_mulQuat(q, q_yaw, q_pitch)
        out.append((np.array([p[0], p[1], z]), q))
    return out


def measure(family: str, seed: int, frames: int, segments: int, density: float, tour_m: float,
            asset_dir: pathlib.Path, save_dir: pathlib.Path | None, exposure: bool = True) -> dict:
    t_gen = time.perf_counter()
    scene = scenes.generate(family, seed, asset_dir, texture_density=density)
    cam_body = scene.spec.worldbody.add_body(name="featcam", mocap=True, pos=[0, 0, HEIGHT_M])
    # Camera looks along the body's +x, image up = body +z.
    cam_body.add_camera(name="featcam", fovy=FOVY, xyaxes=[0, -1, 0, 0, 0, 1])
    model = scene.spec.compile()
    gen_s = time.perf_counter() - t_gen
    data = mujoco.MjData(model)
    mid = int(model.body("featcam").mocapid[0])
    rng = np.random.default_rng([seed, 99])
    tour = scene.sample_tour(tour_m, rng)
    total = float(np.linalg.norm(np.diff(tour, axis=0), axis=1).sum())
    per = max(2, frames // segments)
    starts = np.linspace(0.0, max(total - per * SPEED_MPS / RATE_HZ, 0.0), segments)
    noise_rng = np.random.default_rng([seed, 7])
    stats, render_s = [], []
    with mujoco.Renderer(model, HEIGHT, WIDTH) as renderer:
        cam = CameraNoiseConfig()
        for si, s0 in enumerate(starts):
            seq = []
            prev = None
            ae = AutoExposure(cam.auto_exposure_tau_s, 1.0 / RATE_HZ, cam.vignetting, np.random.default_rng([seed, 11, si])) if exposure else None
            for k, (pos, quat) in enumerate(head_poses(tour, per, float(s0), t0=si * 3.1)):
                data.mocap_pos[mid], data.mocap_quat[mid] = pos, quat
                mujoco.mj_forward(model, data)
                t = time.perf_counter()
                renderer.update_scene(data, camera="featcam")
                rgb = renderer.render()
                render_s.append(time.perf_counter() - t)
                grey_raw = float(rgb.mean())
                if ae is not None:
                    g = ae.next_gain(rgb)
                    rgb = np.clip(rgb * (g * ae.vignette_map(rgb.shape)), 0, 255).astype(np.uint8)
                clean = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
                gray = np.clip(clean.astype(np.float32) + noise_rng.normal(0.0, 2.0, clean.shape), 0, 255).astype(np.uint8)
                seq.append(frame_feature_stats(prev, gray) | {"textureless": textureless_fraction(clean), "grey": grey_raw})
                if save_dir is not None and k == per // 2:
                    save_dir.mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(save_dir / f"{family}_s{seed}_seg{si}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                prev = gray
            stats.extend(seq[1:] if len(stats) else seq)  # each segment's first frame has no predecessor
    summary = summarize_feature_stats(stats)
    summary["per_frame"] = stats[1:]
    summary["wall_finish"] = wall_finish_shares(scene.plan)
    summary["decor"] = decor_repetition(scene.plan)
    summary.update(family=family, seed=seed, tour_m=round(total, 1), gen_s=round(gen_s, 2),
                   render_ms_p50=round(1000 * float(np.median(render_s)), 1), ngeom=int(model.ngeom))
    return summary


def _rig_scene(family: str, seed: int, density: float, tour_m: float, asset_dir: pathlib.Path):
    """(model, data, mocap id, RigRenderer for left + depth, tour) of a scene with the harness's rig
    mounted on a mocap head (looking along its +x, as head_poses' featcam)."""
    from harness.sim.render import RigRenderer
    from harness.sim.rig import mount_rig
    from harness.spec import RigConfig

    scene = scenes.generate(family, seed, asset_dir, texture_density=density)
    scene.spec.worldbody.add_body(name="benchhead", mocap=True, pos=[0, 0, HEIGHT_M])
    rig = RigConfig(camera={"width": WIDTH, "height": HEIGHT, "fovy_deg": FOVY})
    mount = mount_rig(scene.spec, "benchhead", (0.0, 0.0, 0.0), rig)
    model = scene.spec.compile()
    data = mujoco.MjData(model)
    renderer = RigRenderer(model, mount, rig, frozenset({"left", "depth"}))
    tour = scene.sample_tour(tour_m, np.random.default_rng([seed, 99]))
    return model, data, int(model.body("benchhead").mocapid[0]), renderer, tour


def texture_figures(model: mujoco.MjModel) -> dict:
    """Texture count, the largest side (px) and the total megatexels (cube textures count 6 faces)."""
    if model.ntex == 0:
        return {"textures": 0, "tex_max_px": 0, "tex_mtexels": 0.0}
    faces = np.where(model.tex_type == mujoco.mjtTexture.mjTEXTURE_CUBE, 6, 1)
    return {"textures": int(model.ntex), "tex_max_px": int(max(model.tex_width.max(), model.tex_height.max())),
            "tex_mtexels": float((model.tex_width * model.tex_height * faces).sum() / 1e6)}


def render_cost(families: list[str], seeds: list[int], frames: int, density: float, tour_m: float,
                asset_dir: pathlib.Path) -> dict:
    """CPU ms per left + depth frame through RigRenderer, per family (frames of all seeds pooled), with
    the families' frames interleaved one by one so that host load falls on all of them alike."""
    rigs = {(f, s): _rig_scene(f, s, density, tour_m, asset_dir) for f in families for s in seeds}
    poses = {}
    for key, (model, data, mid, renderer, tour) in rigs.items():
        total = float(np.linalg.norm(np.diff(tour, axis=0), axis=1).sum())
        # frames spread over the whole tour (every room), not one stretch of it
        step = max(total - 1.0, 0.0) / max(frames - 1, 1)
        poses[key] = [head_poses(tour, 1, k * step, t0=k * 0.37)[0] for k in range(frames)]
        data.mocap_pos[mid], data.mocap_quat[mid] = poses[key][0]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        renderer.render(data)  # warm-up: the first frame uploads textures
    cpu = {k: [] for k in rigs}
    drawn = {k: [] for k in rigs}
    for i in range(frames):
        for key, (model, data, mid, renderer, _) in rigs.items():
            data.mocap_pos[mid], data.mocap_quat[mid] = poses[key][i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            c0 = time.process_time()
            renderer.render(data)
            cpu[key].append(time.process_time() - c0)
            drawn[key].append(renderer.geoms_drawn)
    out = {}
    for fam in families:
        keys = [(fam, s) for s in seeds]
        ms = 1000.0 * np.concatenate([cpu[k] for k in keys])
        out[fam] = {"cpu_ms_mean": float(ms.mean()), "cpu_ms_p50": float(np.median(ms)),
                    "geoms_drawn_p50": float(np.median(np.concatenate([drawn[k] for k in keys]))),
                    "ngeom_mean": float(np.mean([rigs[k][0].ngeom for k in keys])),
                    **{n: float(np.mean([texture_figures(rigs[k][0])[n] for k in keys])) for n in ("textures", "tex_max_px", "tex_mtexels")}}
    ref = float(np.mean([v["cpu_ms_mean"] for v in out.values()]))
    for v in out.values():
        v["ratio_to_mean"] = v["cpu_ms_mean"] / ref
    for _, _, _, renderer, _ in rigs.values():
        renderer.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="all", help=f"one of {scenes.names()} or 'all'")
    ap.add_argument("--seed", type=int, nargs="+", default=[0])
    ap.add_argument("--frames", type=int, default=120, help="frames per scene, split over --segments")
    ap.add_argument("--segments", type=int, default=4, help="stretches of consecutive frames spread along the tour")
    ap.add_argument("--texture-density", type=float, default=1.0)
    ap.add_argument("--tour-length", type=float, default=60.0)
    ap.add_argument("--save-frames", type=pathlib.Path, default=None, help="folder for one sample frame per segment")
    ap.add_argument("--json", type=pathlib.Path, default=None)
    ap.add_argument("--no-exposure", action="store_true", help="measure the raw render (no auto-exposure, no vignetting)")
    ap.add_argument("--render-cost", action="store_true", help="only time the harness renderer per family (see above)")
    a = ap.parse_args(argv)
    if a.family != "all" and a.family not in scenes.names():
        ap.error(f"unknown family {a.family!r}; valid: {', '.join(scenes.names())} or all")
    fams = scenes.names() if a.family == "all" else [a.family]
    if a.render_cost:
        with tempfile.TemporaryDirectory() as tmp:
            cost = render_cost(fams, a.seed, a.frames, a.texture_density, a.tour_length, pathlib.Path(tmp))
        print(f"render cost, left RGB + depth {WIDTH}x{HEIGHT} through harness/sim/render.py, seeds {a.seed}, {a.frames} frames each "
              f"(CPU ms of this process per frame; ratio to the mean of these families, same run):")
        for fam, v in cost.items():
            print(f"  {fam:10s} cpu {v['cpu_ms_mean']:.1f} ms mean ({v['cpu_ms_p50']:.1f} p50)  ratio {v['ratio_to_mean']:.2f}  "
                  f"geoms drawn p50 {v['geoms_drawn_p50']:.0f} of {v['ngeom_mean']:.0f}  textures {v['textures']:.0f} "
                  f"(max {v['tex_max_px']:.0f} px, {v['tex_mtexels']:.2f} Mtexels)")
        if a.json:
            write_json_atomic(a.json, {"render_cost": cost})
        return 0
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for fam in fams:
            for seed in a.seed:
                r = measure(fam, seed, a.frames, a.segments, a.texture_density, a.tour_length, pathlib.Path(tmp), a.save_frames,
                            exposure=not a.no_exposure)
                results.append(r)
                print(f"{fam:10s} seed {seed:3d}  frac_ok {r['frac_ok']:.3f}  (kp {r['frac_keypoints']:.2f} cells {r['frac_cells']:.2f} "
                      f"inl {r['frac_inliers']:.2f})  p5: kp {r['keypoints_p5']:.0f} cells {r['cells_p5']:.0f} inl {r['inliers_p5']:.0f}  "
                      f"render {r['render_ms_p50']} ms  gen {r['gen_s']} s  ngeom {r['ngeom']}  tour {r['tour_m']} m", flush=True)
    print(f"per family (frames of all seeds pooled; textureless = 16x16 patches with RMS gradient < {TEXTURELESS_RMS_GRAD} grey level/px, noise-free render):")
    pooled = {}
    for fam in fams:
        rs = [r for r in results if r["family"] == fam]
        frames_all = [d for r in rs for d in r.pop("per_frame")]
        p = summarize_feature_stats([{}] + frames_all)  # [{}]: no first frame to drop again
        grey = np.array([d["grey"] for d in frames_all])
        p |= {"grey_p10": float(np.percentile(grey, 10)), "grey_p50": float(np.median(grey)), "grey_p90": float(np.percentile(grey, 90))}
        pooled[fam] = p | {"render_ms_p50": float(np.median([r["render_ms_p50"] for r in rs])), "ngeom_mean": float(np.mean([r["ngeom"] for r in rs]))}
        print(f"  {fam:10s} keypoints p5/p50/p95 {p['keypoints_p5']:.0f}/{p['keypoints_p50']:.0f}/{p['keypoints_p95']:.0f}  "
              f"frames < 300 kp {p['frac_below_300']:.3f}  textureless area {p['textureless_mean']:.3f}  frac_ok {p['frac_ok']:.3f}  "
              f"render p50 {pooled[fam]['render_ms_p50']:.1f} ms  ngeom {pooled[fam]['ngeom_mean']:.0f}  ({p['frames']} frames, {len(rs)} seeds)")
        print(f"  {'':10s} raw render grey p10/p50/p90 {p['grey_p10']:.0f}/{p['grey_p50']:.0f}/{p['grey_p90']:.0f} "
              f"(p10/p90 = {p['grey_p10'] / p['grey_p90']:.2f}: the dim places against the bright ones)")
        finishes = sorted({k for r in rs for k in r["wall_finish"]})
        pooled[fam]["wall_finish"] = {k: float(np.mean([r["wall_finish"].get(k, 0.0) for r in rs])) for k in finishes}
        pooled[fam]["decor"] = {k: float(np.mean([r["decor"][k] for r in rs])) for k in rs[0]["decor"]}
        d = pooled[fam]["decor"]
        print(f"  {'':10s} wall area by finish (mean over seeds): " + ", ".join(f"{k} {v:.0%}" for k, v in pooled[fam]["wall_finish"].items())
              + f"; pictures/signs: {d['hung']:.0f} hung, {d['designs']:.1f} designs, {d['hung_per_design']:.1f} per design, "
              f"{d['repeated_frac']:.0%} of them repeated")
    if a.json:
        write_json_atomic(a.json, {"per_seed": results, "per_family": pooled})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
