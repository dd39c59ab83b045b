"""Where an episode's time goes: milliseconds of wall time per simulated second, split by cause.

Runs one real episode (the same code as `hsb run`), with a timer around every hot call of the sim loop
(physics step, walker, torque monitor, support watch, IMU, contact checks, people, scene update, cull,
raster, readback, depth conversion, blur, exposure and read noise, depth noise, SLAM, navigation), and
prints a table. Times are exclusive: a call's own time, less the timed calls inside it; "loop body" is
the rest of the loop (its own Python, the logs), with the timers' own cost estimated and shown apart.

The raster pass is timed to its end (glFinish after each mjr_render): on one core the raster thread
and the Python thread take turns, so without it the raster's time would land in whatever call runs
next. Pinned to one core by default, as `make bench` measures (--all-cores to leave it be).

  .venv/bin/python scripts/profile_episode.py --streams left,depth --sim-seconds 10
  .venv/bin/python scripts/profile_episode.py --streams none --scene office --dynamic 4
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
os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe rasterizes in one thread: the one-core figure
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class SplitTimer:
    """Exclusive wall time per label: a wrapped call's time less the wrapped calls it made."""

    def __init__(self, clock=time.perf_counter) -> None:
        self.clock = clock  # perf_counter: wall time; thread_time: this thread's CPU time
        self.total: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[float] = []  # time spent in children, per open call
        self._undo: list = []

    def wrap(self, owner, name: str, label: str, after=None) -> None:
        """Replace owner.name (a module function, a class's function or an instance's bound method)
        by a timed call; after(): run inside the timing once the call returns (glFinish)."""
        orig = getattr(owner, name)
        clock, stack, total, calls = self.clock, self._stack, self.total, self.calls
        total.setdefault(label, 0.0)
        calls.setdefault(label, 0)

        def timed(*args, **kwargs):
            stack.append(0.0)
            t0 = clock()
            try:
                out = orig(*args, **kwargs)
                if after is not None:
                    after()
                return out
            finally:
                dt = clock() - t0
                child = stack.pop()
                total[label] += dt - child
                calls[label] += 1
                if stack:
                    stack[-1] += dt

        had_own = isinstance(owner, type) and name in owner.__dict__ or name in getattr(owner, "__dict__", {})
        self._undo.append((owner, name, orig if had_own else None, had_own))
        setattr(owner, name, timed)

    def restore(self) -> None:
        for owner, name, orig, had_own in reversed(self._undo):
            if had_own:
                setattr(owner, name, orig)
            else:
                delattr(owner, name)  # an instance attribute shadowing its class's method
        self._undo.clear()

    @staticmethod
    def overhead_s_per_call(clock=time.perf_counter) -> float:
        """Seconds a timed call costs beyond the untimed one (measured on a no-op)."""
        class Probe:
            def noop(self):
                return None

        p, n = Probe(), 20000
        t0 = clock()
        for _ in range(n):
            p.noop()
        plain = clock() - t0
        t = SplitTimer(clock)
        t.wrap(p, "noop", "probe")
        t0 = clock()
        for _ in range(n):
            p.noop()
        timed = clock() - t0
        return max(0.0, (timed - plain) / n)


# label -> what it holds, in the order of the table
CAUSES = {
    "mj_step": "mujoco.mj_step (physics, implicitfast, 600 Hz)",
    "walker": "Walker.before_step + set_command (controller, 600 Hz)",
    "fall_check": "Walker.fall_reason (100 Hz)",
    "torque_monitor": "TorqueMonitor.sample (600 Hz)",
    "support_watch": "SupportWatch.support_violation + contact_fall (100 Hz)",
    "collision_check": "episode._obstacle_contact (100 Hz)",
    "imu": "SensorSuite.on_physics_step (600 Hz) + sample_imu (200 Hz) + ImuModel",
    "slam_imu": "slam.on_imu (200 Hz)",
    "people": "scene.update_dynamic (100 Hz)",
    "frame_gt": "SensorSuite.begin_frame: frame ground truth (15 Hz)",
    "scene_update": "mjv_updateScene (+ mjv_updateCamera)",
    "cull": "GeomBuffer.cull_and_sort",
    "raster": "mjr_render to its end (glFinish)",
    "readback": "mjr_readPixels",
    "flip_copy": "RigRenderer.collect's own work (flipped copies)",
    "depth_to_m": "depth_buffer_to_metres",
    "blur": "CameraNoiseModel._blur",
    "exposure_meter": "AutoExposure.next_gain",
    "rgb_noise": "CameraNoiseModel._rgb own work (exposure x vignette, read noise)",
    "depth_noise": "CameraNoiseModel._depth (1 mm grid, noise, range, dropouts)",
    "noise_other": "CameraNoiseModel.apply + finish_frame own work",
    "slam_frame": "slam.on_frame",
    "nav": "Episode._navigate (nav.step, pose)",
    "frame_log": "Episode._on_camera_tick own work (logs, observers)",
}


def _install(timer: SplitTimer, ep) -> None:
    """Wrap the calls of a built episode (after _make_systems) and the MuJoCo calls it makes. A call
    this tree does not have is skipped (the script also profiles older checkouts, for A/B splits)."""
    import importlib

    import mujoco

    import harness.episode as episode_mod
    import harness.sim.render as render_mod

    def optional(module: str, name: str):
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            return None

    SupportWatch, TorqueMonitor = optional("robots.support_watch", "SupportWatch"), optional("robots.torque", "TorqueMonitor")
    real_wrap = timer.wrap

    def wrap(owner, name, label, after=None):
        if owner is not None and hasattr(owner, name):
            real_wrap(owner, name, label, after)

    timer.wrap = wrap
    timer.wrap(mujoco, "mj_step", "mj_step")
    timer.wrap(ep.walker, "before_step", "walker")
    timer.wrap(ep.walker, "set_command", "walker")
    timer.wrap(ep.walker, "fall_reason", "fall_check")
    timer.wrap(TorqueMonitor, "sample", "torque_monitor")
    timer.wrap(SupportWatch, "support_violation", "support_watch")
    timer.wrap(SupportWatch, "contact_fall", "support_watch")
    timer.wrap(episode_mod, "_obstacle_contact", "collision_check")
    timer.wrap(ep.sensors, "on_physics_step", "imu")
    timer.wrap(ep.sensors, "sample_imu", "imu")
    timer.wrap(ep.slam, "on_imu", "slam_imu")
    timer.wrap(ep.scene, "update_dynamic", "people")
    timer.wrap(ep.sensors, "begin_frame", "frame_gt")
    timer.wrap(ep.sensors, "finish_frame", "noise_other")
    timer.wrap(ep.sensors, "capture_frame", "noise_other")
    timer.wrap(ep.sensors.noise, "apply", "noise_other")
    timer.wrap(ep.sensors.noise, "_blur", "blur")
    timer.wrap(ep.sensors.noise, "_rgb", "rgb_noise")
    timer.wrap(ep.sensors.noise, "_depth", "depth_noise")
    if getattr(ep.sensors.noise, "exposure", None) is not None:
        timer.wrap(ep.sensors.noise.exposure, "next_gain", "exposure_meter")
    timer.wrap(ep.slam, "on_frame", "slam_frame")
    timer.wrap(ep, "_navigate", "nav")
    timer.wrap(ep, "_on_camera_tick", "frame_log")
    r = ep.sensors.renderer
    if r is not None:
        from OpenGL import GL

        timer.wrap(mujoco, "mjv_updateScene", "scene_update")
        timer.wrap(mujoco, "mjv_updateCamera", "scene_update")
        timer.wrap(r._geoms, "cull_and_sort", "cull")
        timer.wrap(mujoco, "mjr_render", "raster", after=GL.glFinish)
        timer.wrap(mujoco, "mjr_readPixels", "readback")
        timer.wrap(render_mod, "depth_buffer_to_metres", "depth_to_m")
        timer.wrap(r, "submit", "flip_copy")
        timer.wrap(r, "collect", "flip_copy")
        timer.wrap(r, "render", "flip_copy")
    timer.wrap = real_wrap


def profile_episode(streams: frozenset[str], sim_seconds: float, scene: str = "apartment", seed: int = 0,
                    dynamic: int = 0, camera: tuple[int, int] = (640, 480), slam: str = "oracle",
                    cpu: bool = False) -> dict:
    """Run one episode with the split timers; returns {"sim_s", "loop_wall_s", "rtf", "status",
    "frames", "ms_per_sim_s": {label: ms}, "calls": {label: n}, "timer_overhead_ms_per_sim_s", "clock"}.
    cpu: time the loop's own thread in CPU time (time.thread_time) instead of wall time: what other
    guests' load moves far less; llvmpipe's raster thread is then not counted (the raster row shows only
    the wait's own CPU), so use it for render-free loops or for the split of the Python thread."""
    from harness.episode import Episode
    from harness.spec import EpisodeSpec

    clock = time.thread_time if cpu else time.perf_counter
    timer = SplitTimer(clock)
    per_call = SplitTimer.overhead_s_per_call(clock)

    class ProfiledEpisode(Episode):
        loop_clock_s = 0.0  # the loop's time on the timers' clock

        def _make_systems(self):
            super()._make_systems()
            _install(timer, self)

        def _simulate(self):
            c0 = clock()
            super()._simulate()
            self.loop_clock_s = clock() - c0

    spec = EpisodeSpec(scene=scene, seed=seed, duration_s=sim_seconds, tour_length_m=200.0, dynamic=dynamic,
                       slam=slam, rig={"camera": {"width": camera[0], "height": camera[1]}})
    with tempfile.TemporaryDirectory(prefix="hsb-profile-") as tmp:
        ep = ProfiledEpisode(spec, Path(tmp) / "ep", extra_streams=streams)
        try:
            metrics = ep.run()
        finally:
            timer.restore()
    lg = ep.trace
    sim = lg.sim_time_s
    n_calls = sum(timer.calls.values())
    overhead = n_calls * per_call
    ms = {k: 1e3 * v / sim for k, v in timer.total.items()}
    ms["loop_body"] = 1e3 * (ep.loop_clock_s - sum(timer.total.values()) - overhead) / sim
    return {"sim_s": sim, "loop_wall_s": lg.loop_wall_s, "loop_clock_s": ep.loop_clock_s, "rtf": sim / lg.loop_wall_s,
            "status": metrics["status"], "frames": len(lg.gt_T_world_cam), "ms_per_sim_s": ms,
            "calls": dict(timer.calls), "clock": "thread CPU" if cpu else "wall",
            "timer_overhead_ms_per_sim_s": 1e3 * overhead / sim, "timer_overhead_us_per_call": 1e6 * per_call}


def print_table(p: dict, title: str) -> None:
    ms = p["ms_per_sim_s"]
    total = 1e3 * p["loop_clock_s"] / p["sim_s"]
    print(f"\n{title}: {p['sim_s']:.1f} sim s, {p['frames']} frames, status {p['status']}, rtf {p['rtf']:.2f} "
          f"(with timers: {total:.1f} ms of {p['clock']} per sim s; timers cost ~{p['timer_overhead_ms_per_sim_s']:.1f} ms"
          f" of it, {p['timer_overhead_us_per_call']:.2f} us a call)")
    print(f"  {'cause':<16} {'ms/sim s':>9} {'share':>6} {'calls/sim s':>11}  what")
    rows = [(k, ms.get(k, 0.0)) for k in CAUSES] + [("loop_body", ms["loop_body"])]
    for k, v in rows:
        if k != "loop_body" and p["calls"].get(k, 0) == 0:
            continue
        calls = p["calls"].get(k, 0) / p["sim_s"]
        what = CAUSES.get(k, "the loop's own Python (logs, rate tests), timers excluded")
        print(f"  {k:<16} {v:9.2f} {100 * v / total:5.1f}% {calls:11.0f}  {what}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--streams", default="left,depth", help="camera streams, comma-separated, or 'none'")
    ap.add_argument("--scene", default="apartment")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dynamic", type=int, default=0, help="people in the scene")
    ap.add_argument("--slam", default="oracle")
    ap.add_argument("--sim-seconds", type=float, default=10.0)
    ap.add_argument("--camera", default="640x480")
    ap.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    ap.add_argument("--cpu", action="store_true", help="time the loop's thread in CPU time, not wall time "
                    "(robust to other load; leaves llvmpipe's raster thread out)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()
    streams = frozenset() if args.streams in ("", "none") else frozenset(args.streams.split(","))
    try:
        camera = tuple(int(v) for v in args.camera.lower().split("x"))
        if len(camera) != 2 or min(camera) <= 0:
            raise ValueError
    except ValueError:
        ap.error(f"--camera must be WIDTHxHEIGHT, e.g. 640x480, got {args.camera!r}")
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import cv2

    cv2.setNumThreads(1)
    p = profile_episode(streams, args.sim_seconds, args.scene, args.seed, args.dynamic, camera, args.slam, args.cpu)
    print_table(p, f"{args.scene} seed {args.seed}, streams {'+'.join(sorted(streams)) or 'none'}, "
                   f"{args.dynamic} people, slam {args.slam}")
    if args.json:
        from harness.atomic import write_json_atomic

        write_json_atomic(args.json, p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
