"""Whole-process timing of `hsb eval --align se3` against `evo_ape -a`, TUM and KITTI inputs.

Generates a 4,500-pose (KITTI-size: start-up dominates) and a 100,000-pose (the algorithms dominate)
walking-camera trajectory with a noisy, drifting estimate in another world frame, runs each command
N times (default 5) as a fresh process, and reports the median wall time and the ratio ours / evo's
(target: at most 0.5). Writes results/bench_eval.json.

    .venv/bin/python scripts/bench_eval.py [--runs 5] [--sizes 4500 100000] [--out results/bench_eval.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from harness.formats.kitti import write_kitti  # noqa: E402
from harness.formats.tum import write_tum  # noqa: E402
from harness.metrics import synthetic as syn  # noqa: E402


def make_files(folder: Path, n: int) -> dict[str, tuple[Path, Path]]:
    gt = syn.walk(n, rate_hz=15.0, seed=1)
    est = syn.perturb(gt, seed=2, noise_m=0.02, noise_deg=0.5, T_offset=syn.random_rigid(3), drift_m_per_m=0.01)
    files = {}
    for fmt, writer, ext in (("tum", write_tum, "tum"), ("kitti", write_kitti, "txt")):
        g, e = folder / f"gt_{n}.{ext}", folder / f"est_{n}.{ext}"
        writer(g, gt)
        writer(e, est)
        files[fmt] = (g, e)
    return files


def time_runs(cmd: list[str], runs: int) -> list[float]:
    """Wall seconds of each run of cmd as a fresh process (stdout discarded); fails loudly on error."""
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        out.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    return out


def hsb_works(hsb: Path) -> bool:
    """Whether the installed `hsb` script dispatches `eval` to us (the lead's cli.py may not yet)."""
    if not hsb.exists():
        return False
    r = subprocess.run([str(hsb), "eval", "--help"], capture_output=True, text=True)
    return r.returncode == 0 and "--t-max-diff" in r.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[4500, 100_000])
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench_eval.json")
    args = ap.parse_args()

    bindir = Path(sys.executable).parent
    evo_ape = shutil.which("evo_ape", path=str(bindir)) or shutil.which("evo_ape")
    if evo_ape is None:
        raise SystemExit("evo_ape not found: pip install evo (the test extra)")
    hsb = bindir / "hsb"
    use_hsb = hsb_works(hsb)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            files = make_files(Path(tmp), n)
            for fmt, (gt, est) in files.items():
                fmt_flags = ["--format", "kitti"] if fmt == "kitti" else []
                cmds = {
                    "python -m harness.eval_cli": [sys.executable, "-m", "harness.eval_cli", str(gt), str(est),
                                                   "--align", "se3", *fmt_flags],
                    "evo_ape -a": [evo_ape, fmt, "-a", str(gt), str(est)],
                }
                if use_hsb:
                    cmds["hsb eval"] = [str(hsb), "eval", str(gt), str(est), "--align", "se3", *fmt_flags]
                row = {"poses": n, "format": fmt}
                for name, cmd in cmds.items():
                    times = time_runs(cmd, args.runs)
                    row[name] = {"median_s": statistics.median(times), "runs_s": times}
                evo_s = row["evo_ape -a"]["median_s"]
                line = f"{n:>7} poses {fmt:<5}  evo_ape -a {evo_s:7.3f} s"
                for name in cmds:
                    if name != "evo_ape -a":
                        row[name]["ratio_to_evo"] = row[name]["median_s"] / evo_s
                        line += f"   {name} {row[name]['median_s']:7.3f} s (x{row[name]['ratio_to_evo']:.2f})"
                results.append(row)
                print(line, flush=True)
    ratios = [v["ratio_to_evo"] for row in results for v in row.values() if isinstance(v, dict) and "ratio_to_evo" in v]
    report = {
        "what": "whole-process wall time, median of runs; ratio = ours / evo_ape -a (target <= 0.5)",
        "runs": args.runs,
        "python": sys.version.split()[0],
        "machine": platform.platform(),
        "hsb_script_timed": use_hsb,
        "results": results,
        "worst_ratio": max(ratios),
        "target_met": max(ratios) <= 0.5,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"worst ratio {report['worst_ratio']:.2f}; target (<= 0.5 x evo) met: {report['target_met']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
