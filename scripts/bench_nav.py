"""Point-goal navigation benchmark: `--nav ompl` over scene families x seeds x planners (x SLAM systems).

Each episode runs in its own process (OMPL is seeded once per process, so one process per episode keeps
a seed's plans reproducible) and prints one JSON line; the parent prints per (planner, SLAM) rows:
success, SPL, planning time p50/p95, commands inside the walker's range, commanded and head yaw rate
p95, falls and collisions. Goals come from the pointnav task (harness/tasks/pointnav.py), which also scores success and SPL.

    python scripts/bench_nav.py --scenes apartment office warehouse --seeds 0 1 --goals 2 --slam oracle

`--offline` compares the planners without walking: on each scene's free-space map (the ground truth,
inflated as the navigator inflates its own map) it plans the pointnav legs (start -> goal 0 -> goal 1 ...,
sampled as the task samples them from the scene's start) with every planner named, in one process, and
prints per planner: legs planned, the planned length against the scoring's geodesic (an SPL of the plan
alone), and planning time p50/p95. It says how the planners compare, not how an episode goes.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def run_one(scene: str, seed: int, goals: int, slam: str, planner: str, dynamic: int, out: Path,
            nav_options: dict | None = None) -> dict:
    """One episode; its scores as a flat dict (JSON-ready). nav_options: the spec's (the ompl navigator's
    `tuning`, e.g. {"tuning": {"scan_rad": 0.0}}). The navigator's poses (t, x, y, yaw, status)
    go to nav_poses.csv in the episode folder."""
    from harness.episode import Episode, EpisodeError
    from harness.spec import EpisodeSpec
    from robots.walker import COMMAND_RANGES

    spec = EpisodeSpec(scene=scene, seed=seed, slam=slam, nav="ompl", goals=goals, planner=planner,
                       dynamic=dynamic, success_radius_m=0.36, duration_s=600.0, nav_options=nav_options or {})
    ep = Episode(spec, out / f"{scene}-s{seed}-{slam}-{planner}-d{dynamic}")
    accepted = COMMAND_RANGES[spec.gait]  # what the walker's soaks proved for this gait
    VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S = accepted.vx_mps, accepted.vy_mps, accepted.yaw_rate_rad_s
    t0 = time.perf_counter()
    try:
        m = ep.run()
    except EpisodeError as exc:
        return {"scene": scene, "seed": seed, "slam": slam, "planner": planner, "dynamic": dynamic,
                "status": "error", "error": str(exc), "nav_options": nav_options or {}}
    nav = ep.nav
    with open(ep.dir / "nav_poses.csv", "w") as f:
        f.write("t,x,y,yaw,status\n")
        f.writelines(f"{t:.4f},{x:.4f},{y:.4f},{yaw:.4f},{st}\n" for t, x, y, yaw, st in getattr(nav, "poses", []))
    if m["status"] == "fell" and hasattr(nav, "snapshot"):  # what it saw and planned when it fell
        np.savez_compressed(ep.dir / "nav_at_fall.npz", **nav.snapshot())
    log = getattr(ep.slam.system, "frame_log", None)  # keyframe systems: per frame status, features, how tracked
    if log:
        (ep.dir / "slam_frames.jsonl").write_text("".join(json.dumps(list(map(_plain, r))) + "\n" for r in log))
    cmd = np.array(nav.commands).reshape(-1, 4)
    inside = ((cmd[:, 1] >= VX_RANGE_MPS[0]) & (cmd[:, 1] <= VX_RANGE_MPS[1]) & (np.abs(cmd[:, 2]) <= VY_RANGE_MPS[1])
              & (np.abs(cmd[:, 3]) <= YAW_RATE_RANGE_RAD_S[1]))
    return {
        "scene": scene, "seed": seed, "slam": slam, "planner": planner, "dynamic": dynamic,
        "status": m["status"], "wall_s": time.perf_counter() - t0, "sim_s": m["episode"]["duration_s"],
        "success": m["nav"]["success"], "spl": m["nav"]["spl"], "goals_reached": m["nav"]["goals_reached"],
        "goals_total": m["nav"]["goals_total"], "plan_ms": list(map(float, nav.plan_ms)),
        "map_ms": list(map(float, nav.map_ms)), "cmd_inside_frac": float(inside.mean()) if len(cmd) else 1.0,
        "cmd_yaw_abs": list(map(float, np.abs(cmd[:, 3]))),
        "head_yaw_rate_p95_rad_s": float(np.deg2rad(m["robot"]["head_yaw_rate_p95_dps"])),
        "falls": m["robot"]["falls"], "collisions": m["robot"]["collisions"],
        "people_collisions": _people_collisions(ep), "legs": _legs(ep),
        "ate_online_m": m["slam"].get("ate_online_rmse_m"), "lost_frac": m["slam"].get("tracking_lost_frac"),
        "bad_frames_frac": m["slam"].get("bad_frames_frac"), "nav_options": nav_options or {},
    }


def _plain(v):
    return v.item() if hasattr(v, "item") else v


def _people_collisions(ep) -> int:
    """Collision events (robot.collisions counts them) whose obstacle is one of the scene's people."""
    people = tuple(f"{name}/" for name in ep.scene.dynamic_body_names)
    events = [json.loads(ln) for ln in (ep.dir / "events.jsonl").read_text().splitlines()]
    return sum(1 for e in events if e["type"] == "collision" and people and e["obstacle_geom"].startswith(people))


def _legs(ep) -> list[dict]:
    """Per goal: shortest (geodesic) and walked path (m), their ratio, end distance, stopped, why a goal
    failed (the navigator's last nav_goal_failed reason, or out of time), the estimate's error at the
    leg's end (|estimated - true| base position, m: what the navigator believed against where it stood)
    and the failure's class (`_failure_class`), read back from events.jsonl and the navigator's poses."""
    task = ep.task
    events = [json.loads(ln) for ln in (ep.dir / "events.jsonl").read_text().splitlines()]
    gave_up = {e["goal"]: e["reason"] for e in events if e["type"] == "nav_goal_failed"}
    ends = [e["t"] for e in events if e["type"] == "goal"]
    plans = [sum(1 for e in events if e["type"] == "nav_plan" and lo <= e["t"] < hi)
             for lo, hi in zip([0.0] + ends, ends)]
    poses = np.array([p[:4] for p in getattr(ep.nav, "poses", [])]).reshape(-1, 4)
    fell = any(e["type"] == "fall" for e in events)
    out = []
    for i in range(len(task.goals_world)):
        ok = bool(task.stopped[i] and task.end_dist_m[i] < task.success_radius_m)
        why = "" if ok else gave_up.get(i, "out of time" if not task.stopped[i] else
                                        f"stopped {task.end_dist_m[i]:.2f} m from the goal")
        est_err = est_goal = float("nan")
        if len(poses) and np.isfinite(task.end_xy[i, 0]):
            t_end = ends[i] if i < len(ends) else poses[-1, 0]
            k = min(int(np.searchsorted(poses[:, 0], t_end, side="right")) - 1, len(poses) - 1)
            est_err = float(np.linalg.norm(poses[k, 1:3] - task.end_xy[i]))
            est_goal = float(np.linalg.norm(poses[k, 1:3] - task.nav_task.goals[i]))
        out.append({"shortest_m": float(task.shortest_m[i]), "path_m": float(task.path_m[i]),
                    "ratio": float(task.path_m[i] / task.shortest_m[i]),
                    "end_m": float(task.end_dist_m[i]) if np.isfinite(task.end_dist_m[i]) else None,  # never started
                    "success": ok, "plans": plans[i] if i < len(plans) else 0, "why": why,
                    "est_err_m": est_err if np.isfinite(est_err) else None,  # JSON has no NaN
                    "est_goal_m": est_goal if np.isfinite(est_goal) else None,
                    "class": "" if ok else _failure_class(i, task, gave_up, fell and i == len(ends), est_err,
                                                          task.success_radius_m)})
    return out


def _failure_class(i: int, task, gave_up: dict, fell: bool, est_err_m: float, radius_m: float) -> str:
    """Why goal i failed, one word: fall; slam (the navigator stopped where its estimate said the goal
    was, the estimate off by more than the radius); nav (it gave the goal up, or stopped elsewhere);
    timeout (out of time; the estimate's error then is in the leg's est_err_m, but a late loss of
    tracking does not make a leg that wandered for its whole budget a SLAM failure)."""
    if fell:
        return "fall"
    if i in gave_up:
        return "nav"
    if task.stopped[i]:
        return "slam" if est_err_m > radius_m else "nav"
    return "timeout"


def offline(scenes_: list[str], seeds: list[int], goals: int, planners: list[str], out: Path) -> str:
    """The planners on the known maps (see the module docstring); the table as text."""
    import scenes
    from harness.tasks import RNG_GOALS
    from harness.metrics.navigation import path_length_m
    from harness.tasks.pointnav import geodesic_m, sample_goals
    from nav.grid import GridConfig
    from nav.planner import GridPlanner, PlannerConfig, path_is_free, seed_ompl

    seed_ompl(seeds[0])
    res = {p: {"ok": 0, "legs": 0, "spl": [], "ms": []} for p in planners}
    for scene in scenes_:
        for seed in seeds:
            print(f"offline: {scene} s{seed}", file=sys.stderr, flush=True)  # long work shows progress
            sc = scenes.generate(scene, seed, asset_dir=out / "assets" / f"{scene}-s{seed}")
            fm = sc.free_map
            blocked = ~fm.free | (fm.clearance_map() < GridConfig().inflation_m)
            start = np.asarray(sc.start[:2], dtype=float)
            stops = [start, *sample_goals(fm, start, goals, np.random.default_rng([seed, RNG_GOALS]))]
            for a, b in zip(stops[:-1], stops[1:]):
                geo = geodesic_m(fm, a, b)
                for name in planners:
                    r = GridPlanner(PlannerConfig(name=name)).plan(blocked, fm.origin_xy, fm.resolution_m, a, b)
                    cell = res[name]
                    cell["legs"] += 1
                    cell["ms"].append(r.plan_ms)
                    ok = r.path_xy is not None and path_is_free(blocked, fm.origin_xy, fm.resolution_m, r.path_xy)
                    length = path_length_m(r.path_xy) if ok else np.inf
                    cell["ok"] += ok
                    cell["spl"].append(geo / max(length, geo) if ok else 0.0)
    lines = ["planner          legs  planned  plan SPL  plan p50/p95 ms   (offline: known maps, no walking)"]
    for name in planners:
        c = res[name]
        p50, p95 = np.percentile(c["ms"], [50, 95])
        lines.append(f"{name:<15} {c['legs']:>5}  {c['ok'] / max(c['legs'], 1):>7.0%}  {np.mean(c['spl']):>8.3f}  "
                     f"{p50:>7.1f} / {p95:>6.1f}")
    return "\n".join(lines)


def _table(rows: list[dict]) -> str:
    keys = sorted({(r["planner"], r["slam"], r["dynamic"]) for r in rows})
    variants = {json.dumps(r.get("nav_options") or {}, sort_keys=True) for r in rows if r["status"] != "error"}
    if len(variants) > 1:
        sys.exit("bench_nav --table: rows of different --nav-options; print them apart")
    lines = ["planner         slam    dyn  episodes  goals  success  SPL    plan p50/p95 ms  map p95 ms  "
             "cmd inside  cmd yaw p95  head yaw p95  falls  collisions  people  errors  failed goals by class"]
    for planner, slam, dyn in keys:
        rs = [r for r in rows if (r["planner"], r["slam"], r["dynamic"]) == (planner, slam, dyn)]
        ok = [r for r in rs if r["status"] != "error"]
        reached = sum(r["goals_reached"] for r in ok)
        total = sum(r["goals_total"] for r in ok)
        plan = np.concatenate([r["plan_ms"] for r in ok]) if ok else np.zeros(0)
        maps = np.concatenate([r["map_ms"] for r in ok]) if ok else np.zeros(0)
        yaw = np.concatenate([r["cmd_yaw_abs"] for r in ok]) if ok else np.zeros(0)
        # SPL per goal is what Habitat averages; an episode's spl is the mean over its goals
        spl = np.average([r["spl"] for r in ok], weights=[r["goals_total"] for r in ok]) if ok else float("nan")
        pct = (lambda a, q: float(np.percentile(a, q)) if len(a) else float("nan"))
        lines.append(
            f"{planner:<15} {slam:<7} {dyn:>3}  {len(rs):>8}  {total:>5}  {reached / max(total, 1):>6.0%}  {spl:>5.2f}  "
            f"{pct(plan, 50):>6.1f} / {pct(plan, 95):>5.1f}  {pct(maps, 95):>10.1f}  "
            f"{np.mean([r['cmd_inside_frac'] for r in ok]) if ok else float('nan'):>10.3f}  {pct(yaw, 95):>11.2f}  "
            f"{max([r['head_yaw_rate_p95_rad_s'] for r in ok], default=float('nan')):>12.2f}  "
            f"{sum(r['falls'] for r in ok):>5}  {sum(r['collisions'] for r in ok):>10}  "
            f"{sum(r.get('people_collisions', 0) for r in ok):>6}  {len(rs) - len(ok):>6}  {_classes(ok)}")
    return "\n".join(lines)


def _classes(rows: list[dict]) -> str:
    """Failed goals counted by class (_failure_class), e.g. "slam 2, timeout 1"; "-" for none."""
    from collections import Counter

    n = Counter(leg.get("class") or "?" for r in rows for leg in r.get("legs", []) if not leg["success"])
    return ", ".join(f"{k} {v}" for k, v in sorted(n.items())) or "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["apartment", "office", "warehouse"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    ap.add_argument("--goals", type=int, default=2)
    ap.add_argument("--slam", nargs="+", default=["oracle"])
    ap.add_argument("--planners", nargs="+", default=["rrtconnect"])
    ap.add_argument("--dynamic", type=int, default=0)
    ap.add_argument("--nav-options", type=json.loads, default={},
                    help='the spec\'s nav_options as JSON, e.g. \'{"tuning": {"give_way_m": 1.2}}\'')
    ap.add_argument("--jobs", type=int, default=1, help="episodes run at once, one process each (rows keep the job order)")
    ap.add_argument("--out", type=Path, default=Path("results/runs/bench_nav"))
    ap.add_argument("--table", type=Path, nargs="+",
                    help="print the table of bench_nav.json files (finished or running benches), rows pooled")
    ap.add_argument("--offline", action="store_true", help="compare the planners on the known maps, no walking")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: scene,seed,slam,planner: run it, print JSON
    args = ap.parse_args()
    from nav.planner import PLANNERS

    if args.table:
        rows = []
        for path in args.table:
            if not path.is_file():
                sys.exit(f"bench_nav: no such file {path}")
            rows += json.loads(path.read_text())
        print(_table(rows))
        return

    for p in args.planners:
        if p not in PLANNERS:
            sys.exit(f"bench_nav: unknown planner {p!r}; valid: {', '.join(PLANNERS)}")
    if args.offline:
        print(offline(args.scenes, args.seeds, args.goals, args.planners, args.out))
        return
    import slam.registry

    for name in args.slam:  # any registered system (vio once it is registered), else a one-line error
        if name not in slam.registry.names():
            sys.exit(f"bench_nav: unknown SLAM system {name!r}; registered: {', '.join(slam.registry.names())}")
    if args.one:
        scene, seed, slam, planner = args.one.split(",")
        print("RESULT " + json.dumps(run_one(scene, int(seed), args.goals, slam, planner, args.dynamic, args.out,
                                             args.nav_options)))
        return
    from harness.atomic import write_json_atomic

    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(s, seed, slam, p) for p in args.planners for slam in args.slam for s in args.scenes for seed in args.seeds]
    rows: list[dict | None] = [None] * len(jobs)
    running: dict[int, tuple] = {}  # job index -> (process, (stdout file, stderr file))
    todo = list(range(len(jobs)))
    while todo or running:
        while todo and len(running) < max(args.jobs, 1):
            i = todo.pop(0)
            scene, seed, slam, planner = jobs[i]
            cmd = [sys.executable, __file__, "--one", f"{scene},{seed},{slam},{planner}", "--goals", str(args.goals),
                   "--dynamic", str(args.dynamic), "--out", str(args.out), "--nav-options", json.dumps(args.nav_options)]
            # output to files, not pipes: a child's progress on stderr would fill a pipe nobody reads yet
            outs = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
            running[i] = (subprocess.Popen(cmd, stdout=outs[0], stderr=outs[1], text=True), outs)
        done = next((i for i, (p, _) in running.items() if p.poll() is not None), None)
        if done is None:
            time.sleep(1.0)
            continue
        _, outs = running.pop(done)
        for f in outs:
            f.seek(0)
        stdout, stderr = (f.read() for f in outs)
        for f in outs:
            f.close()
        rows[done] = _row(jobs[done], stdout, stderr, args)
        write_json_atomic(args.out / "bench_nav.json", [r for r in rows if r is not None])  # a stopped bench keeps its rows
        _print_row(sum(r is not None for r in rows), len(jobs), rows[done])
    rows = [r for r in rows if r is not None]
    print(_table(rows))


def _row(job: tuple, stdout: str, stderr: str, args) -> dict:
    """The episode's JSON line (RESULT ...), or an error row with its last line of stderr."""
    scene, seed, slam, planner = job
    line = next((ln for ln in stdout.splitlines() if ln.startswith("RESULT ")), None)
    if line is None:
        return {"scene": scene, "seed": seed, "slam": slam, "planner": planner, "dynamic": args.dynamic,
                "status": "error", "error": (stderr.strip().splitlines() or ["no output"])[-1],
                "nav_options": args.nav_options}
    return json.loads(line[len("RESULT "):])


def _print_row(i: int, n: int, row: dict) -> None:
    print(f"[{i}/{n}] {row['scene']} s{row['seed']} {row['slam']} {row['planner']}: {row['status']} "
          f"goals {row.get('goals_reached', 0)}/{row.get('goals_total', '?')} spl {row.get('spl', float('nan')):.2f} "
          f"falls {row.get('falls')} collisions {row.get('collisions')} sim {row.get('sim_s', 0):.0f} s "
          f"wall {row.get('wall_s', 0):.0f} s {row.get('error', '')}", flush=True)
    for k, leg in enumerate(row.get("legs", [])):
        nan = (lambda v: float("nan") if v is None else v)  # noqa: E731 (null in the JSON)
        print(f"    goal {k}: shortest {leg['shortest_m']:.1f} m  walked {leg['path_m']:.1f} m  ratio {leg['ratio']:.2f}  "
              f"end {nan(leg['end_m']):.2f} m  est err {nan(leg.get('est_err_m')):.2f} m  plans {leg['plans']}  "
              f"{'ok' if leg['success'] else 'FAILED (' + leg.get('class', '') + '): ' + leg['why']}", flush=True)
    if row.get("ate_online_m") is not None:
        print(f"    slam: online ATE {row['ate_online_m']:.3f} m  lost {row['lost_frac']:.1%}  "
              f"bad frames {row['bad_frames_frac']:.1%}", flush=True)


if __name__ == "__main__":
    main()
