"""Soak the walker under random commands: falls, distance, command tracking and head statistics.

    python scripts/soak_walk.py --minutes 12 --seed 0 [--gait steady|human|aggressive] [--look-around 60]
                                [--stop-and-go | --full-range] [--json]
    python scripts/soak_walk.py --minutes 12 --seeds 0 1 2 3 4 --gait aggressive --full-range

Commands: uniform in the gait's accepted range (robots.walker.COMMAND_RANGES), a new one every 2-6 s, all
drawn from the seed; with --stop-and-go, walks of 1-4 s (vx 0.2-0.5, yaw rate +-0.5) and stops of 0.3-3 s
in turn; with --full-range, commands over the gait's whole accepted range, a third of the components at
an end of their range, in any order. Minutes are sim minutes. A fall is counted, the robot re-reset where
it lay, and the soak goes on. Also prints the largest |actuator + passive| joint torque and how often a
leg actuator sat at its force limit. With --seeds, one soak per seed, one line each and a totals line
(falls summed; tracking, torque and saturation the worst seed's).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robots.soak import run_soak  # noqa: E402
from robots.walker import GAITS  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=12.0, help="sim minutes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="several seeds, one soak each, and totals")
    ap.add_argument("--gait", default="steady", choices=list(GAITS))
    ap.add_argument("--look-around", type=float, default=None,
                    help="head sweep speed, deg/s (0-90); default: the gait's own (0, or 90 for aggressive)")
    ap.add_argument("--stop-and-go", action="store_true", help="alternate walks and stops (as a navigator does)")
    ap.add_argument("--full-range", action="store_true",
                    help="commands over the walker's whole accepted range, ends included, in any order")
    ap.add_argument("--json", action="store_true", help="print one JSON object only")
    a = ap.parse_args(argv)
    if a.minutes <= 0:
        ap.error("--minutes must be > 0")
    if a.stop_and_go and a.full_range:
        ap.error("--stop-and-go and --full-range exclude each other")
    if a.look_around is not None and not 0.0 <= a.look_around <= 90.0:
        ap.error("--look-around must be within 0-90 deg/s")

    if a.seeds is not None:
        return _several(a)

    def progress(t, total):
        if not a.json and int(t) % 60 == 0:
            print(f"  sim {t / 60:.0f}/{total / 60:.1f} min", file=sys.stderr, flush=True)

    r = run_soak(a.minutes, a.seed, gait=a.gait, look_around_dps=a.look_around, progress=progress,
                 commands=_commands(a))
    if a.json:
        print(json.dumps(r))
    else:
        print(f"seed {r['seed']} gait {r['gait']} look-around {r['look_around_dps']:g} deg/s, {r['minutes']:g} sim min")
        print(f"falls {r['falls']} {r['fall_times_s']}  distance {r['distance_m']:.1f} m  rtf {r['rtf']:.1f}x")
        print(f"tracking over {r['windows']} windows: vx err {r['vx_track_err_frac']:.3f} (max "
              f"{r['vx_track_err_frac_max']:.3f}), speed err {r['speed_track_err_frac']:.3f} (max "
              f"{r['speed_track_err_frac_max']:.3f}), yaw err {r['yaw_track_err_rad_s']:.3f} rad/s (max "
              f"{r['yaw_track_err_rad_s_max']:.3f}); within spec {100 * r['windows_within_spec_frac']:.0f}%")
        print(f"head: bob {r['head_bob_p2p_m'] * 1000:.1f} mm p2p, pitch rate p95 {r['head_pitch_rate_p95_dps']:.1f} "
              f"deg/s, yaw rate p95 {r['head_yaw_rate_p95_dps']:.1f} deg/s, vert acc p95 "
              f"{r['head_vert_acc_p95_g']:.2f} g, step freq {r['step_freq_hz']:.2f} Hz")
        print(f"joint torque max {r['joint_torque_max_nm']:.1f} N m (actuator + passive), leg actuators at their "
              f"limit {100 * r['torque_saturation_frac']:.3f}% of physics steps")
        lim = r["joint_torque_limit_by_joint_nm"]
        sat = r["torque_saturation_frac_by_joint"]
        print("  per joint: " + ", ".join(f"{n} {v:.0f}/{lim[n]:.0f}" + (f" sat {100 * sat[n]:.3f}%" if sat.get(n) else "")
                                        for n, v in r["joint_torque_max_by_joint_nm"].items()))
        for t, why in zip(r["fall_times_s"], r["fall_reasons"]):
            print(f"  fall at {t:.1f} s: {why}")
    return 0


def _commands(a) -> str:
    return "stop-and-go" if a.stop_and_go else "full-range" if a.full_range else "random"


def _several(a) -> int:
    """One soak per seed of --seeds: a line each (or a JSON object each with --json) and the totals."""
    rows = []
    for seed in a.seeds:
        r = run_soak(a.minutes, seed, gait=a.gait, look_around_dps=a.look_around, commands=_commands(a))
        rows.append(r)
        if a.json:
            print(json.dumps(r), flush=True)
        else:
            print(f"seed {seed}: falls {r['falls']} {[round(t, 1) for t in r['fall_times_s']]}  "
                  f"{r['distance_m']:.0f} m  speed err {r['speed_track_err_frac']:.3f} (max "
                  f"{r['speed_track_err_frac_max']:.3f})  yaw err {r['yaw_track_err_rad_s']:.3f} rad/s (max "
                  f"{r['yaw_track_err_rad_s_max']:.3f})  within spec {100 * r['windows_within_spec_frac']:.0f}%  "
                  f"torque max {r['joint_torque_max_nm']:.0f} N m  sat {100 * r['torque_saturation_frac']:.4f}%  "
                  f"rtf {r['rtf']:.1f}", flush=True)
    if not a.json:
        worst_joint = max(rows, key=lambda r: r["joint_torque_max_nm"])["joint_torque_max_by_joint_nm"]
        print(f"total {a.gait} {_commands(a)} seeds {a.seeds[0]}-{a.seeds[-1]} x {a.minutes:g} min: falls "
              f"{sum(r['falls'] for r in rows)}, distance {sum(r['distance_m'] for r in rows):.0f} m, speed err "
              f"mean {sum(r['speed_track_err_frac'] for r in rows) / len(rows):.3f} worst "
              f"{max(r['speed_track_err_frac_max'] for r in rows):.3f}, yaw err mean "
              f"{sum(r['yaw_track_err_rad_s'] for r in rows) / len(rows):.3f} worst "
              f"{max(r['yaw_track_err_rad_s_max'] for r in rows):.3f} rad/s, windows within spec "
              f"{100 * min(r['windows_within_spec_frac'] for r in rows):.0f}% (worst seed), torque max "
              f"{max(r['joint_torque_max_nm'] for r in rows):.0f} N m, saturation max "
              f"{100 * max(r['torque_saturation_frac'] for r in rows):.4f}%")
        print("  peak per joint (worst seed): " + ", ".join(f"{n} {v:.0f}" for n, v in worst_joint.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
