"""Walk a tour in every scene family and report falls and collisions (the walker issue's tour check).

  .venv/bin/python scripts/check_tours.py --minutes 3 --seeds 0 1 [--gait human] [--json]

Each episode runs as `hsb run` would (oracle SLAM, `--nav tour`) with its duration capped at the given
minutes and a tour long enough to fill them; prints one line per episode and a total.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--families", nargs="+", default=None)
    ap.add_argument("--gait", default="steady")
    ap.add_argument("--look-around", type=float, default=0.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    import scenes
    from harness.episode import Episode, EpisodeError
    from harness.spec import EpisodeSpec

    families = args.families or scenes.names()
    rows = []
    for family in families:
        for seed in args.seeds:
            # 0.45 m/s for the whole time, plus margin: the cap, not the tour, ends the episode
            spec = EpisodeSpec(scene=family, seed=seed, gait=args.gait, look_around_dps=args.look_around,
                               duration_s=60.0 * args.minutes, tour_length_m=0.5 * 60.0 * args.minutes)
            with tempfile.TemporaryDirectory(prefix="hsb-tour-") as tmp:
                try:
                    m = Episode(spec, Path(tmp) / "ep").run()
                except EpisodeError as exc:
                    rows.append({"family": family, "seed": seed, "status": "error", "error": str(exc)})
                    print(f"{family:<10} seed {seed}: error {exc}", flush=True)
                    continue
                events = [json.loads(l) for l in (Path(tmp) / "ep" / "events.jsonl").read_text().splitlines()]
            row = {"family": family, "seed": seed, "status": m["status"], "sim_s": m["episode"]["duration_s"],
                   "falls": m["robot"]["falls"], "collisions": m["robot"]["collisions"],
                   "distance_m": m["robot"]["distance_m"], "rtf": m["compute"]["rtf"],
                   "joint_torque_max_nm": m["robot"]["joint_torque_max_nm"],
                   "torque_saturation_frac": m["robot"]["torque_saturation_frac"],
                   "joint_torque_max_by_joint_nm": m["robot"]["joint_torque_max_by_joint_nm"],
                   "collision_geoms": [e.get("obstacle_geom") for e in events if e["type"] == "collision"],
                   "fall": next((e for e in events if e["type"] == "fall"), None)}
            rows.append(row)
            if not args.json:
                print(f"{family:<10} seed {seed}: {row['status']:<8} {row['sim_s']:6.1f} s  {row['distance_m']:6.1f} m  "
                      f"falls {row['falls']}  collisions {row['collisions']} {row['collision_geoms'] or ''}  "
                      f"torque max {row['joint_torque_max_nm']:.0f} N m  sat {100 * row['torque_saturation_frac']:.3f}%  "
                      f"rtf {row['rtf']:.1f} {row['fall'] or ''}", flush=True)
    total = {"episodes": len(rows), "falls": sum(r.get("falls", 0) or 0 for r in rows),
             "collisions": sum(r.get("collisions", 0) or 0 for r in rows),
             "errors": sum(r["status"] == "error" for r in rows),
             "sim_s": sum(r.get("sim_s", 0.0) for r in rows),
             "joint_torque_max_nm": max((r.get("joint_torque_max_nm", 0.0) for r in rows), default=0.0),
             "torque_saturation_frac_max": max((r.get("torque_saturation_frac", 0.0) for r in rows), default=0.0)}
    if args.json:
        print(json.dumps({"total": total, "episodes": rows}))
    else:
        print(f"total: {total['episodes']} episodes, {total['sim_s'] / 60:.1f} sim-min, falls {total['falls']}, "
              f"collisions {total['collisions']}, errors {total['errors']}, joint torque max "
              f"{total['joint_torque_max_nm']:.0f} N m, saturation max {100 * total['torque_saturation_frac_max']:.3f}%")
    return 0 if total["falls"] == total["collisions"] == total["errors"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
