"""What `--rerun` costs: the same episode without and with the recording, alternated in one process
(A B B A ...) so the VM's drifting speed hits both alike; prints the wall and CPU time ratios and the
recording's size per minute of episode.

    python scripts/bench_rerun.py --slam rgbd --scene apartment --seed 1 --duration 30 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from harness.episode import Episode
from harness.spec import EpisodeSpec


def run_once(spec: EpisodeSpec, out: Path) -> dict:
    w0, c0 = time.perf_counter(), time.process_time()
    metrics = Episode(spec, out).run()
    # process CPU includes llvmpipe's raster thread; rerun's own writer thread counts here too
    return {"wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0,
            "sim_s": metrics["episode"]["duration_s"], "status": metrics["status"],
            "ate_m": metrics["slam"].get("ate_rmse_m"),
            "rrd_mb": (out / "episode.rrd").stat().st_size / 1e6 if (out / "episode.rrd").exists() else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slam", default="rgbd")  # the target: <= 15 % on an rgbd episode
    ap.add_argument("--scene", default="apartment")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=30.0, help="sim seconds per episode")
    ap.add_argument("--repeats", type=int, default=3, help="pairs (without, with)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    a = ap.parse_args()
    base = EpisodeSpec(scene=a.scene, seed=a.seed, slam=a.slam, duration_s=a.duration)
    rows = {"off": [], "on": []}
    with tempfile.TemporaryDirectory(prefix="hsb-bench-rerun-") as tmp:
        for i in range(a.repeats):
            for mode in (("off", "on") if i % 2 == 0 else ("on", "off")):  # A B B A: drift hits both alike
                spec = base.model_copy(update={"rerun": mode == "on"})
                r = run_once(spec, Path(tmp) / f"{mode}{i}")
                rows[mode].append(r)
                print(f"  {mode:3s} #{i}: wall {r['wall_s']:.1f} s, cpu {r['cpu_s']:.1f} s, sim {r['sim_s']:.1f} s, "
                      f"status {r['status']}" + (f", episode.rrd {r['rrd_mb']:.1f} MB" if r["rrd_mb"] else ""), flush=True)
    tot = {m: {k: sum(r[k] for r in rows[m]) for k in ("wall_s", "cpu_s", "sim_s")} for m in rows}
    mb = sum(r["rrd_mb"] for r in rows["on"])
    out = {
        "slam": a.slam, "scene": a.scene, "seed": a.seed, "duration_s": a.duration, "repeats": a.repeats,
        "rerun_wall_ratio": tot["on"]["wall_s"] / tot["off"]["wall_s"],
        "rerun_cpu_ratio": tot["on"]["cpu_s"] / tot["off"]["cpu_s"],
        "rrd_mb_per_min": mb / (tot["on"]["sim_s"] / 60.0),
    }
    # the recording is output only: the walk, the sensor data and the scores must not change
    out["same_scores"] = len({r["ate_m"] for r in rows["off"] + rows["on"]}) == 1
    print(f"same ATE with and without: {'yes' if out['same_scores'] else 'NO'} ({rows['on'][0]['ate_m']})")
    print(f"--rerun wall time x{out['rerun_wall_ratio']:.3f}, CPU time x{out['rerun_cpu_ratio']:.3f} (target <= 1.15); "
          f"episode.rrd {out['rrd_mb_per_min']:.1f} MB per minute of episode")
    if a.json:
        a.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
