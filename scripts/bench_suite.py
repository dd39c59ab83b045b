"""Suite executors' speed: an 8-episode suite with 1 and 2 local workers, and with Ray (2 workers).

    .venv/bin/python scripts/bench_suite.py [--nightly] [--out results/bench_suite]

Prints, for each configuration, the time from the executor's start to the last finished episode
(execute_wall_s; Ray's cluster start is timed apart, executor_start_s) and the throughput in episodes per
minute; then the 2-vs-1 worker speed-up (target >= 1.8x on 2 idle cores) and Ray's throughput relative to
the local pool at the same worker count (target within 10 %), with and without Ray's start-up. The
configurations run one after another in the same call, so the ratios are comparable even when the
machine's speed drifts between hours; the load average is printed beside them. --nightly also times
the nightly suite (local, 2 workers). Writes the figures to OUT/bench_suite.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH_SUITE = """\
name: bench8
description: 8 short oracle episodes (4 families x 2 seeds, 6 m tours) for timing the executors.
defaults: {tour_length_m: 6.0, duration_s: 25.0}
matrix:
  - scenes: [apartment, corridor, office, warehouse]
    seeds: [10, 11]
    slam: [oracle]
    nav: [tour]
"""


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run(suite: str, executor: str, workers: int, out: Path) -> dict:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OPENBLAS_NUM_THREADS="1")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "harness.cli", "suite", suite, "--executor", executor,
                        "--workers", str(workers), "--out", str(out)], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    total = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"bench_suite: {executor} x{workers} failed: {r.stderr.strip().splitlines()[-1:]}")
    summary = json.loads(((out / "latest").resolve() / "summary.json").read_text())
    run_info = summary["run"]
    n = summary["n_episodes"]
    return {"executor": executor, "workers": workers, "episodes": n, "counts": summary["counts"],
            "command_wall_s": total, "executor_start_s": run_info["executor_start_s"],
            "execute_wall_s": run_info["execute_wall_s"],
            "episodes_per_min": 60.0 * n / run_info["execute_wall_s"],
            "episodes_per_min_with_start": 60.0 * n / (run_info["execute_wall_s"] + run_info["executor_start_s"]),
            "load_after": load()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nightly", action="store_true", help="also time the nightly suite (local, 2 workers)")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench_suite")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        suite = Path(tmp) / "bench8.yaml"
        suite.write_text(BENCH_SUITE)
        print(f"load average before: {load()}  ({os.cpu_count()} cores)")
        rows = []
        for executor, workers in (("local", 1), ("local", 2), ("ray", 2)):
            row = run(str(suite), executor, workers, Path(tmp) / f"{executor}{workers}")
            rows.append(row)
            print(f"{executor:5s} x{workers}: {row['execute_wall_s']:6.1f} s for {row['episodes']} episodes "
                  f"({row['episodes_per_min']:.1f}/min; executor start {row['executor_start_s']:.1f} s; "
                  f"statuses {row['counts']}); load {row['load_after']}", flush=True)
    local1, local2, ray2 = rows
    result = {
        "rows": rows,
        "speedup_2_vs_1_local": local1["execute_wall_s"] / local2["execute_wall_s"],
        "ray_vs_local_throughput": ray2["episodes_per_min"] / local2["episodes_per_min"],
        "ray_vs_local_throughput_with_start": ray2["episodes_per_min_with_start"] / local2["episodes_per_min_with_start"],
    }
    print(f"2 vs 1 local workers: {result['speedup_2_vs_1_local']:.2f}x (target >= 1.8x on 2 idle cores)")
    print(f"Ray vs local throughput (2 workers): {result['ray_vs_local_throughput']:.2f} "
          f"(with Ray's start-up: {result['ray_vs_local_throughput_with_start']:.2f}; target within 10 %)")
    if args.nightly:
        with tempfile.TemporaryDirectory() as tmp:
            row = run("nightly", "local", 2, Path(tmp))
        result["nightly"] = row
        print(f"nightly (local x2): {row['command_wall_s'] / 60:.1f} min for {row['episodes']} episodes "
              f"(statuses {row['counts']}); load {row['load_after']}")
    (out / "bench_suite.json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
