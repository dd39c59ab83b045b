"""Speed of the walker without rendering: sim seconds per wall second on the flat floor."""

from __future__ import annotations

import time

import mujoco

from harness.physics import PHYSICS_RATE_HZ
from robots.humanoid import RobotModel
from robots.testing import flat_floor_spec
from robots.walker import Walker


def bench_walker(seconds: float = 20.0) -> dict:
    """Walk `seconds` of sim time (start, forward 0.4 m/s, a 0.3 rad/s turn) and time it.

    Returns {"rtf_walker": sim_s / wall_s, "rtf_walker_cpu": sim_s / this process's CPU s (what it would
    be on an idle core), "sim_s", "wall_s", "cpu_s", "falls": 0 or 1}.
    Includes the controller (before_step every physics step) and mj_step; no rendering.
    """
    spec = flat_floor_spec()
    handle = RobotModel().attach_to(spec, 0.0, 0.0, 0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    walker = Walker(model, data, handle)
    walker.reset(data)
    n = int(round(seconds * PHYSICS_RATE_HZ))
    fell = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for i in range(n):
        if i == 600:
            walker.set_command(0.4, 0.0, 0.0)
        elif i == n // 2:
            walker.set_command(0.4, 0.0, 0.3)
        walker.before_step(data)
        mujoco.mj_step(model, data)
        if i % 60 == 0 and walker.fallen(data):
            fell = 1
            break
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    sim = data.time
    return {"rtf_walker": sim / wall, "rtf_walker_cpu": sim / cpu, "sim_s": sim, "wall_s": wall, "cpu_s": cpu,
            "falls": fell}


if __name__ == "__main__":
    print(bench_walker())
