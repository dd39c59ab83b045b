"""`make bench`: speed of one episode (its Python thread and llvmpipe's one raster thread, pinned to one
core as in a suite that runs one episode per core; --two-cores gives them two) and the feature figures per scene family; prints and writes results/bench.json. Figures, not
pass/fail: the targets are printed beside them.

  rtf_walker   walker on a flat floor, no rendering                    (target >= 20x)
  rtf_nocam    the render-free episode (`hsb run`'s default path: physics, walker, torque monitor,
               support watch, IMU, contact checks, oracle SLAM and tour follower; apartment seed 0)
  rtf_rgbd     episode with left RGB + depth at 640x480, 15 Hz, IMU      (target >= 5x)
  rtf_stereo   the same plus right RGB                                   (target >= 4x)
  raster_limit_rgbd / raster_limit_stereo   the RTF that the raster pass alone would allow at 15 Hz:
               the same frames re-drawn after the episode, timing only mjr_render + mjr_readPixels
  rtf_rgbd_of_limit / rtf_stereo_of_limit   rtf / raster_limit                    (target >= 0.8)
  people_cost_rgbd / people_cost_walk       episode time with --dynamic 4 / with --dynamic 0, the same
               episode (rgbd: rendering as rtf_rgbd; walk: no camera)              (target <= 1.10)
  features.<family>.frac_ok  ORB figures on the walking robot's real head-camera frames
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
# llvmpipe rasterizes in one thread of its own: the raster pass is one core's work, as in the targets
os.environ.setdefault("LP_NUM_THREADS", "1")
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def pin_cores(n: int) -> None:
    """Run on the first n cores. An episode is the Python thread plus llvmpipe's raster thread
    (LP_NUM_THREADS=1), which waits for each frame's raster pass."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:n]))
    import cv2

    cv2.setNumThreads(1)


# What mjv_updateScene reads from MjData: with these copied back a frame's scene is drawn again exactly.
_SCENE_STATE = ("xpos", "xmat", "xipos", "ximat", "geom_xpos", "geom_xmat", "site_xpos", "site_xmat",
                "cam_xpos", "cam_xmat", "light_xpos", "light_xdir", "qpos", "time")


def _recording_episode_class():
    """Episode that keeps the scene state of every camera tick (copied before the frame is taken), so
    the raster pass can draw exactly the episode's frames again."""
    from harness.episode import Episode

    class RecordingEpisode(Episode):
        frame_states: list
        main_cpu_s: float = 0.0  # CPU seconds of the loop's own thread (not llvmpipe's)

        def _simulate(self):
            c0 = time.thread_time()
            super()._simulate()
            self.main_cpu_s = time.thread_time() - c0

        def _on_camera_tick(self, d, t, index):
            self.frame_states.append({k: np.copy(getattr(d, k)) for k in _SCENE_STATE})
            return super()._on_camera_tick(d, t, index)

    return RecordingEpisode


def raster_seconds(ep, streams: frozenset[str]) -> tuple[float, float]:
    """(wall s, process CPU s) spent in mjr_render + mjr_readPixels alone (the raster pass and its
    readback, nothing else: no scene update, cull, conversion or noise) to draw the episode's frames
    again with the episode's renderer code, in this process on these cores."""
    import mujoco

    from harness.sim.render import RigRenderer

    spent = [0.0, 0.0]
    real_render, real_read = mujoco.mjr_render, mujoco.mjr_readPixels

    def timed(fn):
        def call(*a):
            t0, c0 = time.perf_counter(), time.process_time()
            fn(*a)
            spent[0] += time.perf_counter() - t0
            spent[1] += time.process_time() - c0  # the raster thread's CPU too
        return call

    data = mujoco.MjData(ep.model)

    def load(state):
        for k, v in state.items():
            if k == "time":
                data.time = float(v)
            else:
                getattr(data, k)[...] = v

    renderer = RigRenderer(ep.model, ep.mount, ep.spec.rig, streams)
    try:
        load(ep.frame_states[0])
        renderer.render(data)  # warm-up (texture upload), not timed
        mujoco.mjr_render, mujoco.mjr_readPixels = timed(real_render), timed(real_read)
        for state in ep.frame_states:
            load(state)
            renderer.render(data)
    finally:
        mujoco.mjr_render, mujoco.mjr_readPixels = real_render, real_read
        renderer.close()
    return spent[0], spent[1]


def episode_rtf(streams: frozenset[str], sim_seconds: float, scene: str = "apartment", seed: int = 0,
                repeats: int = 3, camera: tuple[int, int] = (640, 480), dynamic: int = 0,
                raster: bool = True) -> dict:
    """Real-time factor of the episode loop (physics, walker, IMU, rendering and noise of `streams`):
    the median of `repeats` runs (this VM's timings vary by 10-15 % from run to run). With raster and
    camera streams, each run's frames are drawn again after it (raster_seconds): "raster_limit" is
    sim_s / raster_s, the RTF the raster pass alone would allow, and "rtf_of_limit" = rtf / raster_limit
    (medians over the runs, each ratio taken within its run)."""
    from harness.spec import EpisodeSpec

    Recording = _recording_episode_class()
    runs = []
    for _ in range(max(1, repeats)):
        spec = EpisodeSpec(scene=scene, seed=seed, duration_s=sim_seconds, tour_length_m=200.0, dynamic=dynamic,
                           rig={"camera": {"width": camera[0], "height": camera[1]}})
        with tempfile.TemporaryDirectory(prefix="hsb-bench-") as tmp:
            ep = Recording(spec, Path(tmp) / "ep", extra_streams=streams)
            ep.frame_states = []
            m = ep.run()
            run = {"rtf": ep.trace.sim_time_s / ep.trace.loop_wall_s, "sim_s": ep.trace.sim_time_s,
                   "wall_s": ep.trace.loop_wall_s, "rtf_cpu": ep.trace.sim_time_s / ep.trace.loop_cpu_s,
                   "render_ms_p50": m["compute"]["render_ms_p50"], "status": m["status"]}
            if raster and streams and ep.frame_states:
                r_s, r_cpu = raster_seconds(ep, streams)
                run["raster_ms_per_frame"] = 1e3 * r_s / len(ep.frame_states)
                run["raster_limit"] = ep.trace.sim_time_s / r_s
                run["rtf_of_limit"] = run["rtf"] / run["raster_limit"]
                # The same in CPU time, which other guests' load moves far less than wall time: the
                # raster's share of all the episode's CPU (the ratio on one idle core), and the bound
                # with two idle cores, raster / the busier of the episode's two threads.
                run["of_limit_cpu_one_core"] = r_cpu / ep.trace.loop_cpu_s
                raster_thread = max(ep.trace.loop_cpu_s - ep.main_cpu_s, 1e-9)
                run["of_limit_cpu_two_cores"] = r_cpu / max(ep.main_cpu_s, raster_thread)
                run["cpu_ms_per_sim_s"] = {"raster_pass": 1e3 * r_cpu / ep.trace.sim_time_s,
                                           "episode": 1e3 * ep.trace.loop_cpu_s / ep.trace.sim_time_s,
                                           "episode_main_thread": 1e3 * ep.main_cpu_s / ep.trace.sim_time_s}
        runs.append(run)

    def median(key):
        vals = sorted(r[key] for r in runs)
        return vals[len(vals) // 2]

    runs.sort(key=lambda r: r["rtf"])
    out = dict(runs[len(runs) // 2])
    out["rtf_runs"] = [round(r["rtf"], 3) for r in runs]
    # sim seconds per CPU second of the process: what the episode costs, less the VM's noise (other
    # guests' load shows in wall-clock time, not in this process's CPU time)
    out["rtf_cpu_runs"] = sorted(round(r["rtf_cpu"], 3) for r in runs)
    out["rtf_cpu_median"] = out["rtf_cpu_runs"][len(runs) // 2]
    if "raster_limit" in runs[0]:
        out["raster_limit"] = median("raster_limit")
        out["rtf_of_limit"] = median("rtf_of_limit")
        out["raster_ms_per_frame"] = median("raster_ms_per_frame")
        out["rtf_of_limit_runs"] = sorted(round(r["rtf_of_limit"], 3) for r in runs)
        out["of_limit_cpu_one_core"] = median("of_limit_cpu_one_core")
        out["of_limit_cpu_two_cores"] = median("of_limit_cpu_two_cores")
    return out


def people_cost(streams: frozenset[str], sim_seconds: float, repeats: int, camera, scene: str = "office",
                seed: int = 0, people: int = 4) -> dict:
    """Loop time of the same episode with `people` people / with none, in pairs run alternately (which
    of the two goes first alternates too, so a load that drifts through the run does not favour one):
    median, mean and max of the per-pair ratios, in wall time and in this process's CPU time (which
    other guests' load moves far less)."""
    ratios, cpu_ratios = [], []
    for i in range(max(1, repeats)):
        order = (0, people) if i % 2 == 0 else (people, 0)
        r = {n: episode_rtf(streams, sim_seconds, scene, seed, 1, camera, dynamic=n, raster=False) for n in order}
        # per sim second, as the two may end at different times (a tour done, a fall)
        ratios.append(r[0]["rtf"] / r[people]["rtf"])
        cpu_ratios.append(r[0]["rtf_cpu_median"] / r[people]["rtf_cpu_median"])

    def figures(vals: list[float], name: str) -> dict:
        vals = sorted(vals)
        return {name: vals[len(vals) // 2], f"{name}_mean": float(np.mean(vals)), f"{name}_max": vals[-1],
                f"{name}_runs": [round(v, 3) for v in vals]}

    return {**figures(ratios, "ratio"), **figures(cpu_ratios, "cpu_ratio"), "scene": scene, "seed": seed,
            "people": people}


def family_features(family: str, seeds: list[int], sim_seconds: float) -> dict:
    """ORB figures over the left frames of a walking tour per seed."""
    import cv2

    from harness.episode import Episode
    from harness.spec import EpisodeSpec
    from scenes.features import frame_feature_stats, summarize_feature_stats

    stats: list[dict] = []
    for seed in seeds:
        prev: list = [None]

        def hook(frame, prev=prev):
            gray = cv2.cvtColor(frame.left, cv2.COLOR_RGB2GRAY)
            if prev[0] is not None:
                stats.append(frame_feature_stats(prev[0], gray))
            prev[0] = gray

        spec = EpisodeSpec(scene=family, seed=seed, duration_s=sim_seconds, tour_length_m=200.0)
        with tempfile.TemporaryDirectory(prefix="hsb-bench-") as tmp:
            Episode(spec, Path(tmp) / "ep", extra_streams=frozenset({"left"}), frame_hook=hook).run()
    return summarize_feature_stats(stats)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-seconds", type=float, default=20.0, help="sim time per RTF measurement")
    ap.add_argument("--feature-seconds", type=float, default=40.0, help="sim time per family and seed")
    ap.add_argument("--feature-seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench.json")
    ap.add_argument("--repeats", type=int, default=3, help="episode RTF runs per figure (median reported)")
    ap.add_argument("--people-repeats", type=int, default=5, help="alternated pairs per people_cost figure")
    ap.add_argument("--camera", default="640x480", help="WIDTHxHEIGHT of the RTF episodes (the targets are for 640x480)")
    ap.add_argument("--all-cores", action="store_true", help="do not pin to cores")
    cores = ap.add_mutually_exclusive_group()
    cores.add_argument("--one-core", action="store_true", help="pin the episode and its raster thread to one core (default)")
    cores.add_argument("--two-cores", action="store_true", help="give the episode and its raster thread two cores")
    ap.add_argument("--skip-features", action="store_true")
    ap.add_argument("--skip-people", action="store_true")
    ap.add_argument("--skip-walker", action="store_true")
    args = ap.parse_args()
    try:
        camera = tuple(int(v) for v in args.camera.lower().split("x"))
        assert len(camera) == 2 and min(camera) > 0
    except (ValueError, AssertionError):
        ap.error(f"--camera must be WIDTHxHEIGHT, e.g. 640x480, got {args.camera!r}")
    if not args.all_cores:
        pin_cores(2 if args.two_cores else 1)

    import scenes
    from robots.bench import bench_walker

    results: dict = {"measured_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                     "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
                     "camera": list(camera)}
    if not args.skip_walker:
        results["rtf_walker"] = bench_walker(args.sim_seconds)["rtf_walker"]
        print(f"rtf_walker  {results['rtf_walker']:6.1f}x   (target >= 20x)", flush=True)
    nocam = episode_rtf(frozenset(), args.sim_seconds, repeats=args.repeats, camera=camera, raster=False)
    results["rtf_nocam"] = nocam["rtf"]
    results.setdefault("rtf_runs", {})["nocam"] = nocam["rtf_runs"]
    print(f"rtf_nocam   {nocam['rtf']:6.1f}x   (render-free episode; per CPU second {nocam['rtf_cpu_median']:.1f}x)", flush=True)
    rgbd = episode_rtf(frozenset({"left", "depth"}), args.sim_seconds, repeats=args.repeats, camera=camera)
    results["rtf_rgbd"] = rgbd["rtf"]
    print(f"rtf_rgbd    {rgbd['rtf']:6.1f}x   (target >= 5x; render+noise {rgbd['render_ms_p50']:.1f} ms p50;"
          f" per CPU second {rgbd['rtf_cpu_median']:.1f}x)", flush=True)
    stereo = episode_rtf(frozenset({"left", "depth", "right"}), args.sim_seconds, repeats=args.repeats, camera=camera)
    results["rtf_stereo"] = stereo["rtf"]
    print(f"rtf_stereo  {stereo['rtf']:6.1f}x   (target >= 4x; render+noise {stereo['render_ms_p50']:.1f} ms p50;"
          f" per CPU second {stereo['rtf_cpu_median']:.1f}x)", flush=True)
    results["episode_status"] = {"rgbd": rgbd["status"], "stereo": stereo["status"]}
    results["rtf_runs"].update({"rgbd": rgbd["rtf_runs"], "stereo": stereo["rtf_runs"]})
    results["rtf_cpu_runs"] = {"rgbd": rgbd["rtf_cpu_runs"], "stereo": stereo["rtf_cpu_runs"]}
    results["render_ms_p50"] = {"rgbd": rgbd["render_ms_p50"], "stereo": stereo["render_ms_p50"]}
    for name, r in (("rgbd", rgbd), ("stereo", stereo)):
        results[f"raster_limit_{name}"] = r["raster_limit"]
        results[f"rtf_{name}_of_limit"] = r["rtf_of_limit"]
        results.setdefault("raster_ms_per_frame", {})[name] = r["raster_ms_per_frame"]
        results.setdefault("rtf_of_limit_runs", {})[name] = r["rtf_of_limit_runs"]
        results[f"rtf_{name}_of_limit_cpu"] = {"one_core": r["of_limit_cpu_one_core"],
                                               "two_cores_bound": r["of_limit_cpu_two_cores"],
                                               "cpu_ms_per_sim_s": r["cpu_ms_per_sim_s"]}
        c = r["cpu_ms_per_sim_s"]
        print(f"raster_limit_{name:<6} {r['raster_limit']:6.1f}x   (raster alone {r['raster_ms_per_frame']:.1f} ms a frame)"
              f"   rtf_{name}_of_limit {r['rtf_of_limit']:.2f}   (target >= 0.8; runs {r['rtf_of_limit_runs']})\n"
              f"   in CPU time: raster / episode {r['of_limit_cpu_one_core']:.2f} (one core), raster / busier thread"
              f" {r['of_limit_cpu_two_cores']:.2f} (two idle cores); CPU ms per sim s: raster pass {c['raster_pass']:.0f},"
              f" episode {c['episode']:.0f} of which its Python thread {c['episode_main_thread']:.0f}", flush=True)

    if not args.skip_people:
        for name, streams in (("rgbd", frozenset({"left", "depth"})), ("walk", frozenset())):
            p = people_cost(streams, args.sim_seconds, args.people_repeats, camera)
            results[f"people_cost_{name}"] = p
            print(f"people_cost_{name:<5} {p['ratio']:.3f}   (episode time with {p['people']} people / none, "
                  f"{p['scene']} seed {p['seed']}, {len(p['ratio_runs'])} alternated pairs; target <= 1.10; wall: mean "
                  f"{p['ratio_mean']:.3f} max {p['ratio_max']:.3f} runs {p['ratio_runs']}; CPU: median {p['cpu_ratio']:.3f}"
                  f" mean {p['cpu_ratio_mean']:.3f} max {p['cpu_ratio_max']:.3f} runs {p['cpu_ratio_runs']})", flush=True)

    if not args.skip_features:
        results["features"] = {}
        for family in scenes.names():
            f = family_features(family, args.feature_seeds, args.feature_seconds)
            results["features"][family] = f
            target = "(hard by design)" if family == "corridor" else "(target >= 0.95)"
            print(f"features.{family:<10} frac_ok {f['frac_ok']:.3f} {target}  keypoints p5 {f['keypoints_p5']:.0f}"
                  f"  cells p5 {f['cells_p5']:.0f}  inliers p5 {f['inliers_p5']:.0f}", flush=True)

    args.out.parent.mkdir(parents=True, exist_ok=True)
    from harness.atomic import write_json_atomic

    write_json_atomic(args.out, results)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
