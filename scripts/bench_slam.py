"""The SLAM benchmark table: record each (family, seed) tour once, replay it into every system.

    python scripts/bench_slam.py [--families apartment office] [--seeds 1 2 3] [--duration S]
                                 [--systems seed-vo rgbd_vo rgbd stereo vio] [--recordings DIR] [--out DIR]
                                 [--dynamic N] [--look-around DEG_PER_S] [--jobs N] [--fresh] [--draws K]

Finished work is kept, so a rerun (or the next session) computes only what is missing: recordings
(default rig and realism, `--nav tour`, left + depth + right) are cached under --recordings
(default results/bench_slam/recordings, git-ignored) in a folder keyed by family, seed, the spec's
settings hash and the scene generator's and sensors' versions; each (system, recording) replay is kept
under OUT/<recording>/<system>-<key>/ with its row's metrics in bench.json (written atomically once
done), the key a hash of the system's version, its options and loop-closure switch. `--fresh`
recomputes the replays asked for (the recordings stay); `--jobs N` runs recordings, then replays, in N
parallel processes. Each replay runs in its own process so that its peak RSS and CPU time are its own;
`rgbd`, `stereo` and `mono` run with loop closure on and off. A loop closure is counted wrong
when its relative pose disagrees with ground truth by more than 0.3 m or 5 deg (the issue's rule).
`--draws K` replays each (recording, system) K more times, draw k with the map systems' option
replay_draw = 1000 x episode seed + k (every PnP RANSAC reseeded and each frame's motion prior nudged by
1e-9 rad / m, a round-off-sized change: slam/keyframe_slam.py; draw 0, the default, is today's), and prints mean, std, min and max of their final ATE beside the default
draw's (OUT/bench_slam_draws.json): the replay noise floor a difference between two versions must
clear. A 1e-17 change can move a tour's ATE as far as another draw does.
`vio` adds bg_err / ba_err (|bias estimate - true bias of imu.csv| near t = 30 s; bg_true the true
gyro bias's size) and rot_ate_posyaw_deg (final rotation ATE after a 4-DoF yaw + translation fit of
its trajectory in its gravity-aligned frame).
`mono` is scored after Sim3 alignment: `scale` is the fit's scale (the map's unit in metres; 1 for
the SE3-scored systems) and `scale_drift_pct` the spread of Sim3 scales fitted on the final
trajectory's four quarters (100 x (largest / smallest - 1)). The table goes to stdout and, with every metric, to OUT/bench_slam.json.
On_frame times are wall-clock (harness compute.slam_ms_*); under a loaded machine the CPU figures are
the steadier ones: cpu_p50/p95_ms (on_frame's own thread, rgbd/stereo time it themselves),
cpu_ms_per_frame (compute.slam_cpu_s_per_sim_s / camera rate: process CPU inside on_frame calls) and
cpu_all_s_per_sim_s (on_frame's thread + the local-BA worker thread + finish, per sim-second).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.atomic import write_json_atomic  # noqa: E402

MAP_SYSTEMS = ("rgbd", "stereo", "vio", "mono")  # the ones with a loop-closure switch
WRONG_LOOP_M, WRONG_LOOP_DEG = 0.3, 5.0


def _spec(family: str, seed: int, duration_s: float | None, dynamic: int = 0, look_around_dps: float = 0.0):
    from harness.spec import EpisodeSpec

    return EpisodeSpec(scene=family, seed=seed, record=True, dynamic=dynamic, look_around_dps=look_around_dps,
                       **({"duration_s": duration_s} if duration_s else {}))


def recording_dir(family: str, seed: int, duration_s: float | None, recordings: Path, dynamic: int = 0,
                  look_around_dps: float = 0.0) -> Path:
    """The cache folder of a recording: family, seed, the spec's settings hash, scenes and sensors versions
    (a new scene generator or sensor model makes new data, so a new folder)."""
    import scenes
    from harness.sim import SENSORS_VERSION

    spec = _spec(family, seed, duration_s, dynamic, look_around_dps)
    return recordings / f"{family}-s{seed}-{spec.settings_hash}-scenes{scenes.SCENES_VERSION}-sensors{SENSORS_VERSION}"


def record(family: str, seed: int, duration_s: float | None, recordings: Path, dynamic: int = 0,
           look_around_dps: float = 0.0) -> Path:
    """The recording's folder, recorded here first unless it holds a finished episode."""
    from harness.episode import Episode

    d = recording_dir(family, seed, duration_s, recordings, dynamic, look_around_dps)
    if not (d / "metrics.json").exists():
        print(f"recording {d.name} ...", flush=True)
        Episode(_spec(family, seed, duration_s, dynamic, look_around_dps), d, extra_streams=frozenset({"right"})).run()
    return d


def replay_one(episode_dir: Path, name: str, loop_closure: bool, out_dir: Path, draw: int = 0) -> dict:
    """Replay in this process (the child of run_replay); returns metrics plus the system's stats.
    draw: the map systems' replay_draw (0: the default draw)."""
    from harness.replay import prepare, replay

    log, system, source = prepare(episode_dir, name, loop_closure=loop_closure or name not in MAP_SYSTEMS,
                                  slam_options=_draw_options(name, draw))
    metrics = replay(episode_dir, name, out_dir, prepared=(log, system, source))
    stats = dict(getattr(system, "stats", {}))
    metrics["slam_stats"] = stats
    # a monocular map's loop translations are in its own unit: the Sim3 fit's scale makes them metres
    metrics["loops_wrong"] = wrong_loops(out_dir, stats.get("loop_closure_pairs", []), metrics["slam"].get("scale") or 1.0)
    metrics["scale_drift_pct"] = scale_drift_pct(out_dir)
    if "bias_estimates" in stats:  # vio
        metrics["vio"] = vio_figures(episode_dir, out_dir, stats)
    write_json_atomic(out_dir / "bench.json", metrics)
    return metrics


def scale_drift_pct(out_dir: Path, n_segments: int = 4) -> float | None:
    """The final trajectory's scale consistency: Sim3 scales fitted on n_segments consecutive parts of
    it (by frame), 100 x (largest / smallest - 1). 0 for a consistent scale, whatever its unit."""
    from harness.formats.tum import read_tum
    from harness.metrics.alignment import umeyama
    from harness.metrics.errors import AlignmentError

    gt, est = read_tum(out_dir / "gt.tum").matrices(), read_tum(out_dir / "est_final.tum").matrices()
    n = min(len(gt), len(est))
    try:
        s = [umeyama(est[a:b, :3, 3], gt[a:b, :3, 3], with_scale=True).scale
             for a, b in zip(np.linspace(0, n, n_segments + 1).astype(int)[:-1], np.linspace(0, n, n_segments + 1).astype(int)[1:])]
    except AlignmentError:
        return None
    return 100.0 * (max(s) / min(s) - 1.0)


def wrong_loops(out_dir: Path, pairs, scale: float = 1.0) -> int:
    """Accepted closures whose measured relative pose (translation times scale: the Sim3 fit's, for a
    monocular system) is off ground truth by > 0.3 m or 5 deg."""
    from harness.formats.tum import read_tum

    if not pairs:
        return 0
    gt = read_tum(out_dir / "gt.tum").matrices()
    wrong = 0
    for i_old, i_new, T_old_new in pairs:
        G = np.linalg.inv(gt[i_old]) @ gt[i_new]
        E = np.linalg.inv(G) @ np.asarray(T_old_new)
        angle = np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
        wrong += int(np.linalg.norm(scale * np.asarray(T_old_new)[:3, 3] - G[:3, 3]) > WRONG_LOOP_M or angle > WRONG_LOOP_DEG)
    return wrong


def vio_figures(episode_dir: Path, out_dir: Path, stats: dict, at_s: float = 30.0) -> dict:
    """vio's bias estimate errors against the true biases of imu.csv at the estimate nearest at_s
    (gyro rad/s, accel m/s^2, norms of the difference, and the true norms) and the final trajectory's
    rotation ATE (deg) after a 4-DoF posyaw fit, the trajectory taken into its gravity-aligned nav frame."""
    from harness.formats.tum import read_tum
    from harness.metrics import alignment, trajectory
    from harness.metrics.association import associate

    out = {}
    est_b = stats.get("bias_estimates") or []
    if est_b:
        t_b, bg, ba = min(est_b, key=lambda e: abs(e[0] - at_s))
        imu = np.loadtxt(episode_dir / "imu.csv", delimiter=",", skiprows=1)
        k = int(np.argmin(np.abs(imu[:, 0] - t_b)))
        out.update(bias_t_s=t_b, bg_err=float(np.linalg.norm(np.array(bg) - imu[k, 7:10])),
                   bg_true=float(np.linalg.norm(imu[k, 7:10])),
                   ba_err=float(np.linalg.norm(np.array(ba) - imu[k, 10:13])),
                   ba_true=float(np.linalg.norm(imu[k, 10:13])))
    if stats.get("R_nav_world") is not None:
        gt, est = read_tum(out_dir / "gt.tum"), read_tum(out_dir / "est_final.tum")
        i_g, i_e = associate(gt.t, est.t, 0.01)
        G, E = gt.matrices()[i_g], est.matrices()[i_e]
        R_nw = np.array(stats["R_nav_world"])
        R_e, p_e = R_nw @ E[:, :3, :3], E[:, :3, 3] @ R_nw.T
        R_al, _ = alignment.posyaw(p_e, G[:, :3, 3]).apply(R_e, p_e)
        out["rot_ate_posyaw_deg"] = float(np.sqrt(np.mean(trajectory.ape_rotation_deg(G[:, :3, :3], R_al) ** 2)))
    return out


def draw_of(seed: int, k: int) -> int:
    """replay_draw of the k-th extra draw (k >= 1) of an episode with this seed."""
    return 1000 * seed + k


def _draw_options(name: str, draw: int) -> dict:
    if draw and name not in MAP_SYSTEMS:
        raise ValueError(f"--draws: {name} has no replay_draw option (only {', '.join(MAP_SYSTEMS)})")
    return {"replay_draw": draw} if draw else {}


def system_key(name: str, loop_closure: bool, draw: int = 0) -> str:
    """8 hex digits naming what a replay's result depends on besides the recording: the system's
    version, its options (as it reports them in `options`, else none; replay_draw among them for a
    draw other than 0) and the loop-closure switch."""
    import hashlib

    import slam.registry
    from harness.versions import system_version

    system = slam.registry.create(name, **_draw_options(name, draw),
                                  **({} if loop_closure or name not in MAP_SYSTEMS else {"loop_closure": False}))
    what = {"system": name, "version": system_version(system), "options": getattr(system, "options", {}),
            "loop_closure": loop_closure}
    return hashlib.sha1(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:8]


def tag_of(name: str, loop_closure: bool) -> str:
    return f"{name}{'' if loop_closure or name not in MAP_SYSTEMS else '-nolc'}"


def replay_dir(episode_dir: Path, name: str, loop_closure: bool, out: Path, draw: int = 0) -> Path:
    drawn = f"-draw{draw}" if draw else ""
    return out / episode_dir.name / f"{tag_of(name, loop_closure)}{drawn}-{system_key(name, loop_closure, draw)}"


def run_replay(episode_dir: Path, name: str, loop_closure: bool, out: Path, fresh: bool = False, draw: int = 0) -> dict:
    """The replay's metrics: from its cached bench.json (unless fresh), else computed in a child process."""
    import shutil

    out_dir = replay_dir(episode_dir, name, loop_closure, out, draw)
    if fresh and out_dir.exists():
        shutil.rmtree(out_dir)
    if not (out_dir / "bench.json").exists():
        if out_dir.exists():  # a replay stopped half-way: start it again
            shutil.rmtree(out_dir)
        cmd = [sys.executable, __file__, "--one", str(episode_dir), name, str(int(loop_closure)), str(out_dir), str(draw)]
        subprocess.run(cmd, check=True)
    m = json.loads((out_dir / "bench.json").read_text())
    m["tag"] = tag_of(name, loop_closure)
    return m


# the targets for the map-based systems (the last three for rgbd only): name, column, bound
TARGETS = [("ate", "ate_pct", 0.05), ("lost", "lost_pct", 2.0), ("bad", "bad_pct", 2.0), ("drift", "drift_pct", 0.5),
           ("wrong-loop", "loops_wrong", 0)]
TARGETS_RGBD = [("p50", "cpu_p50_ms", 20.0), ("p95", "cpu_p95_ms", 40.0), ("cpu", "cpu_all_s_per_sim_s", 0.5)]
# issue 14's for vio, in place of the lost/bad bounds above; misses() adds "bias": the gyro bias error
# at 30 s over 20 % of the true bias or 0.001 rad/s, whichever is larger
TARGETS_VIO = [("lost", "lost_pct", 1.0), ("bad", "bad_pct", 1.0), ("p50", "cpu_p50_ms", 30.0),
               ("cpu", "cpu_all_s_per_sim_s", 0.7)]


def misses(r: dict) -> str:
    """The targets a map-based row misses ("ok" for none, "-" for the floor systems, not held to them)."""
    name = r["system"].removesuffix("-nolc")
    if name not in MAP_SYSTEMS:
        return "-"
    targets = TARGETS + (TARGETS_RGBD if name == "rgbd" else [])
    if name == "vio":
        targets = [t for t in targets if t[0] not in ("lost", "bad")] + TARGETS_VIO
    out = [n for n, c, bound in targets if r.get(c) is None or not r[c] <= bound]
    if name == "vio" and not (r.get("bg_err") is not None and r["bg_err"] <= max(0.2 * r["bg_true"], 0.001)):
        out.append("bias")
    return " ".join(out) or "ok"


def _pct(frac: float | None) -> float | None:
    return None if frac is None else 100 * frac


def row(m: dict, family: str, seed: int) -> dict:
    s, c, st = m["slam"], m["compute"], m.get("slam_stats", {})
    path = float(m["robot"].get("distance_m") or np.nan)
    rate = 15.0
    ate, online = s.get("ate_rmse_m"), s.get("ate_online_rmse_m")
    return {
        "family": family, "seed": seed, "system": m["tag"], "path_m": path,
        "ate_m": ate, "ate_pct": 100 * ate / path if ate is not None else None,
        "online_ate_m": online, "online_ate_pct": 100 * online / path if online is not None else None,
        "rpe_m_per_m": s.get("rpe_trans_rmse_m"), "drift_pct": s.get("drift_pct"),
        # a system lost on (nearly) every frame has no ATE and no bad-frame fraction: its row says so ("-")
        "lost_pct": _pct(s.get("tracking_lost_frac")), "bad_pct": _pct(s.get("bad_frames_frac")),
        "loops": st.get("loop_closures"), "loops_rejected": st.get("loop_closures_rejected"),
        "loops_wrong": m.get("loops_wrong"),
        "scale": s.get("scale"), "scale_drift_pct": m.get("scale_drift_pct"),
        "ms_p50": c["slam_ms_p50"], "ms_p95": c["slam_ms_p95"],
        "cpu_ms_per_frame": 1e3 * c["slam_cpu_s_per_sim_s"] / rate,
        "cpu_s_per_sim_s": c["slam_cpu_s_per_sim_s"], "rss_mb": c["peak_rss_mb"],
        **thread_cpu(st, m),
        "dense_frames": st.get("dense_frames"),
        **{k: m.get("vio", {}).get(k) for k in ("bg_err", "bg_true", "ba_err", "rot_ate_posyaw_deg")},
    }


def thread_cpu(st: dict, m: dict) -> dict:
    """For the map-based systems, which time themselves: on_frame's own-thread CPU p50/p95 (ms; on a
    loaded host steadier than wall time) and CPU s per sim-s of all threads (on_frame's thread plus
    the local-BA worker, whose CPU the harness's per-call process_time misses between calls)."""
    per_frame = st.get("on_frame_cpu_ms")
    if not per_frame:
        return {"cpu_p50_ms": None, "cpu_p95_ms": None, "cpu_all_s_per_sim_s": None}
    sim_s = float(m["episode"].get("duration_s") or len(per_frame) / 15.0)
    return {"cpu_p50_ms": float(np.percentile(per_frame, 50)), "cpu_p95_ms": float(np.percentile(per_frame, 95)),
            "cpu_all_s_per_sim_s": (st["on_frame_cpu_s"] + st.get("ba_thread_cpu_s", 0.0)
                                    + (m["compute"].get("slam_finish_s") or 0.0)) / sim_s}


COLUMNS = [("family", "{}"), ("seed", "{}"), ("system", "{}"), ("path_m", "{:.1f}"), ("ate_m", "{:.4f}"),
           ("ate_pct", "{:.3f}"), ("online_ate_m", "{:.3f}"), ("online_ate_pct", "{:.2f}"),
           ("rpe_m_per_m", "{:.4f}"), ("drift_pct", "{:.2f}"), ("lost_pct", "{:.1f}"), ("bad_pct", "{:.1f}"),
           ("loops", "{}"), ("loops_rejected", "{}"), ("loops_wrong", "{}"), ("scale", "{:.3f}"), ("scale_drift_pct", "{:.1f}"),
           ("ms_p50", "{:.0f}"), ("ms_p95", "{:.0f}"), ("cpu_p50_ms", "{:.0f}"), ("cpu_p95_ms", "{:.0f}"), ("cpu_ms_per_frame", "{:.1f}"),
           ("cpu_s_per_sim_s", "{:.2f}"), ("cpu_all_s_per_sim_s", "{:.2f}"), ("rss_mb", "{:.0f}"),
           ("dense_frames", "{}"), ("bg_err", "{:.5f}"), ("bg_true", "{:.5f}"), ("ba_err", "{:.3f}"),
           ("rot_ate_posyaw_deg", "{:.2f}"), ("misses", "{}")]


def table(rows: list[dict]) -> str:
    def fmt(v, f):
        return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f.format(v)

    lines = ["| " + " | ".join(c for c, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt({**r, "misses": misses(r)}.get(c), f) for c, f in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def draw_summary(rows: list[dict]) -> list[dict]:
    """Per (family, seed, system): the default draw's final ATE (m) beside the mean, std (ddof 1), min
    and max over the extra draws' (rows with "draw" k >= 1; a draw with no ATE counts in n_failed)."""
    groups: dict[tuple, dict] = {}
    for r in rows:
        g = groups.setdefault((r["family"], r["seed"], r["system"]), {"default": None, "draws": [], "failed": 0})
        if not r.get("draw"):
            g["default"] = r["ate_m"]
        elif r["ate_m"] is None:
            g["failed"] += 1
        else:
            g["draws"].append(r["ate_m"])
    out = []
    for (family, seed, system), g in groups.items():
        a = np.array(g["draws"], float)
        out.append({"family": family, "seed": seed, "system": system, "ate_default_m": g["default"],
                    "draws": len(a) + g["failed"], "n_failed": g["failed"],
                    "ate_mean_m": float(a.mean()) if len(a) else None,
                    "ate_std_m": float(a.std(ddof=1)) if len(a) > 1 else None,
                    "ate_min_m": float(a.min()) if len(a) else None, "ate_max_m": float(a.max()) if len(a) else None})
    return out


DRAW_COLUMNS = [("family", "{}"), ("seed", "{}"), ("system", "{}"), ("ate_default_m", "{:.4f}"), ("draws", "{}"),
                ("ate_mean_m", "{:.4f}"), ("ate_std_m", "{:.4f}"), ("ate_min_m", "{:.4f}"), ("ate_max_m", "{:.4f}"),
                ("n_failed", "{}")]


def draw_table(summary: list[dict]) -> str:
    def fmt(v, f):
        return "-" if v is None else f.format(v)

    lines = ["| " + " | ".join(c for c, _ in DRAW_COLUMNS) + " |", "|" + "---|" * len(DRAW_COLUMNS)]
    return "\n".join(lines + ["| " + " | ".join(fmt(r.get(c), f) for c, f in DRAW_COLUMNS) + " |" for r in summary])


def _parallel(fn, tasks: list[tuple], jobs: int) -> list:
    """fn(*task) for every task, in up to `jobs` threads (each runs a child process); the results in
    task order, an exception in place of a task that failed."""
    from concurrent.futures import ThreadPoolExecutor

    def safe(task):
        try:
            return fn(*task)
        except Exception as exc:  # a failed child: reported, the others go on
            return exc

    with ThreadPoolExecutor(max(1, jobs)) as pool:
        return list(pool.map(safe, tasks))


def _record_in_child(family, seed, duration_s, recordings, dynamic, look_around_dps) -> Path:
    d = recording_dir(family, seed, duration_s, recordings, dynamic, look_around_dps)
    if not (d / "metrics.json").exists():
        cmd = [sys.executable, __file__, "--record-one", family, str(seed), str(duration_s or 0), str(recordings),
               str(dynamic), str(look_around_dps)]
        subprocess.run(cmd, check=True)
    return d


def check_args(a) -> None:
    """ValueError naming the first unknown family or system."""
    import scenes
    import slam.registry

    for f in a.families:
        if f not in scenes.names():
            raise ValueError(f"unknown scene family {f!r}; valid: {', '.join(scenes.names())}")
    for n in a.systems:
        if n not in slam.registry.names():
            raise ValueError(f"unknown SLAM system {n!r}; valid: {', '.join(slam.registry.names())}")
    if a.jobs < 1:
        raise ValueError(f"--jobs must be at least 1 (got {a.jobs})")
    if a.draws < 0:
        raise ValueError(f"--draws must be 0 or more (got {a.draws})")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--one"]:
        episode_dir, name, lc, out_dir = argv[1:5]
        replay_one(Path(episode_dir), name, bool(int(lc)), Path(out_dir), int(argv[5]) if len(argv) > 5 else 0)
        return 0
    if argv[:1] == ["--record-one"]:
        family, seed, duration_s, recordings, dynamic, look = argv[1:7]
        record(family, int(seed), float(duration_s) or None, Path(recordings), int(dynamic), float(look))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["apartment", "office", "warehouse", "corridor"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    ap.add_argument("--duration", type=float, default=None, help="cap on sim s (default: the whole 60 m tour)")
    ap.add_argument("--systems", nargs="+", default=["seed-vo", "rgbd_vo", "rgbd", "stereo"])
    ap.add_argument("--no-lc-runs", action="store_true", help="skip the loop-closure-off replays")
    ap.add_argument("--dynamic", type=int, default=0, help="people crossing the view (the harness's --dynamic)")
    ap.add_argument("--look-around", type=float, default=0.0, help="head look-around speed, deg/s")
    ap.add_argument("--recordings", type=Path, default=ROOT / "results" / "bench_slam" / "recordings")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench_slam")
    ap.add_argument("--jobs", type=int, default=1, help="recordings and replays run in N parallel processes")
    ap.add_argument("--fresh", action="store_true", help="recompute the replays even where a finished one is kept")
    ap.add_argument("--draws", type=int, default=0,
                    help="replay each (recording, map system) K more times, each draw another RANSAC seed and "
                         "round-off: the noise floor")
    ap.add_argument("--resume", action="store_true", default=True,
                    help="reuse kept recordings and replays (the default; --fresh turns it off for replays)")
    a = ap.parse_args(argv)
    try:
        check_args(a)
    except ValueError as exc:
        print(f"bench_slam: {exc}", file=sys.stderr)
        return 2
    label = (f" dyn{a.dynamic}" if a.dynamic else "") + (f" look{a.look_around:g}" if a.look_around else "")
    tours = [(f, s) for f in a.families for s in a.seeds]
    eps = _parallel(_record_in_child if a.jobs > 1 else record,
                    [(f, s, a.duration, a.recordings, a.dynamic, a.look_around) for f, s in tours], a.jobs)
    tasks = [(ep, name, lc, f, s, draw) for (f, s), ep in zip(tours, eps) if not isinstance(ep, Exception)
             for name in a.systems
             for lc in ((True, False) if name in MAP_SYSTEMS and not a.no_lc_runs else (True,))
             for draw in [0] + ([draw_of(s, k) for k in range(1, a.draws + 1)] if name in MAP_SYSTEMS else [])]
    failed = [f"recording {f} s{s}: {ep}" for (f, s), ep in zip(tours, eps) if isinstance(ep, Exception)]
    done: dict[int, dict] = {}
    lock = threading.Lock()

    def one(i, ep, name, lc, family, seed, draw):
        r = row(run_replay(ep, name, lc, a.out, fresh=a.fresh, draw=draw), family + label, seed)
        r["draw"] = draw
        with lock:
            done[i] = r
            print(table([r]).splitlines()[-1], flush=True)
            write_json_atomic(a.out / "bench_slam.json", [done[k] for k in sorted(done)])  # what is done, if stopped early
        return r

    results = _parallel(one, [(i, *t) for i, t in enumerate(tasks)], a.jobs)
    failed += [f"{t[1]}{'' if t[2] else ' (no loop closure)'}{f' draw {t[5]}' if t[5] else ''} on {t[0].name}: {r}"
               for t, r in zip(tasks, results) if isinstance(r, Exception)]
    rows = [done[k] for k in sorted(done)]
    print(table([r for r in rows if not r["draw"]]))
    write_json_atomic(a.out / "bench_slam.json", rows)
    if a.draws:
        summary = draw_summary(rows)
        print(draw_table(summary))
        write_json_atomic(a.out / "bench_slam_draws.json", summary)
    for f in failed:
        print(f"bench_slam: failed: {f}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
