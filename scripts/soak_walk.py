"""Soak the walker under random commands: falls, distance, command tracking and head statistics.

    python scripts/soak_walk.py --minutes 12 --seed 0 [--gait steady|human|aggressive] [--look-around 60]
                                [--stop-and-go] [--json]

Commands: vx in [-0.2, 0.6] m/s, vy in [-0.1, 0.1] m/s, yaw rate in [-0.6, 0.6] rad/s, a new one every
2-6 s, all drawn from --seed; with --stop-and-go, walks of 1-4 s (vx 0.2-0.5, yaw rate +-0.5) and stops
of 0.3-3 s in turn. Minutes are sim minutes. A fall is counted, the robot re-reset where it
lay, and the soak goes on.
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
    ap.add_argument("--gait", default="steady", choices=list(GAITS))
    ap.add_argument("--look-around", type=float, default=None,
                    help="head sweep speed, deg/s (0-90); default: the gait's own (0, or 90 for aggressive)")
    ap.add_argument("--stop-and-go", action="store_true", help="alternate walks and stops (as a navigator does)")
    ap.add_argument("--json", action="store_true", help="print one JSON object only")
    a = ap.parse_args(argv)
    if a.minutes <= 0:
        ap.error("--minutes must be > 0")
    if a.look_around is not None and not 0.0 <= a.look_around <= 90.0:
        ap.error("--look-around must be within 0-90 deg/s")

    def progress(t, total):
        if not a.json and int(t) % 60 == 0:
            print(f"  sim {t / 60:.0f}/{total / 60:.1f} min", file=sys.stderr, flush=True)

    r = run_soak(a.minutes, a.seed, gait=a.gait, look_around_dps=a.look_around, progress=progress,
                 commands="stop-and-go" if a.stop_and_go else "random")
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
        for t, why in zip(r["fall_times_s"], r["fall_reasons"]):
            print(f"  fall at {t:.1f} s: {why}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
