"""`make bench`: speed on one core and the feature figures per scene family; prints and writes
results/bench.json. Figures, not pass/fail: the targets are printed beside them.

  rtf_walker   walker on a flat floor, no rendering                    (target >= 20x)
  rtf_rgbd     episode with left RGB + depth at 640x480, 15 Hz, IMU      (target >= 5x)
  rtf_stereo   the same plus right RGB                                   (target >= 4x)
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

os.environ.setdefault("MUJOCO_GL", "egl")
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def pin_one_core() -> None:
    """The figures are per core: suites run one episode per core."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import cv2

    cv2.setNumThreads(1)


def episode_rtf(streams: frozenset[str], sim_seconds: float, scene: str = "apartment", seed: int = 0,
                repeats: int = 3, camera: tuple[int, int] = (640, 480)) -> dict:
    """Real-time factor of the episode loop (physics, walker, IMU, rendering and noise of `streams`):
    the median of `repeats` runs (this VM's timings vary by 10-15 % from run to run)."""
    from harness.episode import Episode
    from harness.spec import EpisodeSpec

    runs = []
    for _ in range(max(1, repeats)):
        spec = EpisodeSpec(scene=scene, seed=seed, duration_s=sim_seconds, tour_length_m=200.0,
                           rig={"camera": {"width": camera[0], "height": camera[1]}})
        with tempfile.TemporaryDirectory(prefix="hsb-bench-") as tmp:
            ep = Episode(spec, Path(tmp) / "ep", extra_streams=streams)
            m = ep.run()
        runs.append({"rtf": ep.log.sim_time_s / ep.log.loop_wall_s, "sim_s": ep.log.sim_time_s,
                     "rtf_cpu": ep.log.sim_time_s / ep.log.loop_cpu_s,
                     "render_ms_p50": m["compute"]["render_ms_p50"], "status": m["status"]})
    runs.sort(key=lambda r: r["rtf"])
    out = dict(runs[len(runs) // 2])
    out["rtf_runs"] = [round(r["rtf"], 3) for r in runs]
    # sim seconds per CPU second of the process: what the episode costs, less the VM's noise (other
    # guests' load shows in wall-clock time, not in this process's CPU time)
    out["rtf_cpu_runs"] = sorted(round(r["rtf_cpu"], 3) for r in runs)
    out["rtf_cpu_median"] = out["rtf_cpu_runs"][len(runs) // 2]
    return out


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
    ap.add_argument("--camera", default="640x480", help="WIDTHxHEIGHT of the RTF episodes (the targets are for 640x480)")
    ap.add_argument("--all-cores", action="store_true", help="do not pin to one core (the targets are per core)")
    ap.add_argument("--skip-features", action="store_true")
    args = ap.parse_args()
    try:
        camera = tuple(int(v) for v in args.camera.lower().split("x"))
        assert len(camera) == 2 and min(camera) > 0
    except (ValueError, AssertionError):
        ap.error(f"--camera must be WIDTHxHEIGHT, e.g. 640x480, got {args.camera!r}")
    if not args.all_cores:
        pin_one_core()

    import scenes
    from robots.bench import bench_walker

    results: dict = {"measured_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                     "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
                     "camera": list(camera)}
    results["rtf_walker"] = bench_walker(args.sim_seconds)["rtf_walker"]
    print(f"rtf_walker  {results['rtf_walker']:6.1f}x   (target >= 20x)", flush=True)
    rgbd = episode_rtf(frozenset({"left", "depth"}), args.sim_seconds, repeats=args.repeats, camera=camera)
    results["rtf_rgbd"] = rgbd["rtf"]
    print(f"rtf_rgbd    {rgbd['rtf']:6.1f}x   (target >= 5x; render+noise {rgbd['render_ms_p50']:.1f} ms p50;"
          f" per CPU second {rgbd['rtf_cpu_median']:.1f}x)", flush=True)
    stereo = episode_rtf(frozenset({"left", "depth", "right"}), args.sim_seconds, repeats=args.repeats, camera=camera)
    results["rtf_stereo"] = stereo["rtf"]
    print(f"rtf_stereo  {stereo['rtf']:6.1f}x   (target >= 4x; render+noise {stereo['render_ms_p50']:.1f} ms p50;"
          f" per CPU second {stereo['rtf_cpu_median']:.1f}x)", flush=True)
    results["episode_status"] = {"rgbd": rgbd["status"], "stereo": stereo["status"]}
    results["rtf_runs"] = {"rgbd": rgbd["rtf_runs"], "stereo": stereo["rtf_runs"]}
    results["rtf_cpu_runs"] = {"rgbd": rgbd["rtf_cpu_runs"], "stereo": stereo["rtf_cpu_runs"]}
    results["render_ms_p50"] = {"rgbd": rgbd["render_ms_p50"], "stereo": stereo["render_ms_p50"]}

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
