"""What the support checks cost beside what they guard, measured in the same run: the start-of-episode
scan and the physics digest against building the episode model, and the 100 Hz watch against the
physics step it rides on (walker standing in the scene, people walking).

    .venv/bin/python scripts/bench_support.py [--families apartment office corridor warehouse] [--seconds 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import robots
import scenes
from harness.sim.rig import mount_rig
from harness.spec import PHYSICS_RATE_HZ, EpisodeSpec
from robots import scan
from robots.support_watch import SupportWatch, physics_digest
from robots.walker import Walker

CHECK_EVERY_STEPS = 6  # the episode's contact-check tick (100 Hz)


def build(family: str, seed: int, dynamic: int, asset_dir: Path):
    es = EpisodeSpec(scene=family, seed=seed, dynamic=dynamic)
    scene = scenes.generate(family, seed, asset_dir=asset_dir, texture_density=es.texture_density, dynamic=dynamic)
    handle = robots.get(es.robot).attach_to(scene.spec, *scene.start)
    mount_rig(scene.spec, handle.head_body, handle.head_mount_pos, es.rig)
    scene.spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
    return scene, handle, scene.spec.compile()


def median_s(fn, n: int) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["apartment", "office", "corridor", "warehouse"])
    ap.add_argument("--seconds", type=float, default=5.0, help="sim seconds of standing per family")
    args = ap.parse_args()
    scan.MAX_JOINT_DAMPING_NMS_PER_RAD = float("inf")  # time the checks, whatever today's robot carries
    print(f"{'family':10s} {'geoms':>5s} {'build_ms':>8s} {'scan_ms':>7s} {'scan/build':>10s} {'digest_ms':>9s} "
          f"{'step_us':>7s} {'watch_us/tick':>13s} {'watch/physics':>13s}")
    for family in args.families:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            scene, handle, m = build(family, 0, 4, Path(tmp))
            build_s = time.perf_counter() - t0
        scan_s = median_s(lambda: scan.scan_model_for_support(m, handle), 7)
        digest_s = median_s(lambda: physics_digest(m), 7)
        d = mujoco.MjData(m)
        walker = Walker(m, d, handle, gait="steady")
        walker.reset(d)
        mujoco.mj_forward(m, d)
        watch = SupportWatch(m, handle, lambda *a, **k: None)
        trunk = m.body(handle.trunk_body).id
        step_s = watch_s = 0.0
        steps = int(args.seconds * PHYSICS_RATE_HZ)
        for k in range(1, steps + 1):
            t0 = time.perf_counter()
            scene.update_dynamic(m, d, d.time, d.xpos[trunk][None, :2])
            walker.before_step(d)
            mujoco.mj_step(m, d)
            step_s += time.perf_counter() - t0
            if k % CHECK_EVERY_STEPS == 0:
                t0 = time.perf_counter()
                watch.support_violation(d)
                watch.contact_fall(d, d.time)
                watch_s += time.perf_counter() - t0
        ticks = steps // CHECK_EVERY_STEPS
        print(f"{family:10s} {m.ngeom:5d} {1e3 * build_s:8.0f} {1e3 * scan_s:7.1f} {scan_s / build_s:10.4f} "
              f"{1e3 * digest_s:9.2f} {1e6 * step_s / steps:7.0f} {1e6 * watch_s / ticks:13.1f} "
              f"{watch_s / step_s:13.4f}")


if __name__ == "__main__":
    main()
