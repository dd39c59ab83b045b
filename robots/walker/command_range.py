"""The walk commands each gait accepts: one table, read by the walker (which clips to it), the soak
scripts (which draw from it) and anyone who needs to know how fast a gait may be driven.

A range is proven by the full-range soak (robots/soak.py `full_range_commands`: every component anywhere
in its range or at either end, held 2-6 s, in any order), render-free on a flat floor.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CommandRange:
    """Accepted (low, high) of each walk command component: vx, vy in m/s (body frame, x forward,
    y left), yaw rate in rad/s (counter-clockwise)."""

    vx_mps: tuple[float, float] = (-0.2, 0.6)
    vy_mps: tuple[float, float] = (-0.1, 0.1)
    yaw_rate_rad_s: tuple[float, float] = (-0.6, 0.6)

    def __post_init__(self):
        for name in ("vx_mps", "vy_mps", "yaw_rate_rad_s"):
            lo, hi = getattr(self, name)
            if not lo <= 0.0 <= hi:
                raise ValueError(f"command range {name} must contain 0 (standing), got ({lo}, {hi})")

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """((vx lo, hi), (vy lo, hi), (yaw rate lo, hi)), in command order."""
        return (self.vx_mps, self.vy_mps, self.yaw_rate_rad_s)

    def clip(self, vx: float, vy: float, yaw_rate: float) -> tuple[float, float, float]:
        """The command with each component clipped into its range."""
        return tuple(min(max(float(v), lo), hi) for v, (lo, hi) in zip((vx, vy, yaw_rate), self.bounds))


COMMAND_RANGES: dict[str, CommandRange] = {
    # Each row proven by the full-range soak (scripts/soak_walk.py --full-range, robot 0.3.1): seeds 0-9 x
    # 12 min of every gait, 0 falls (the aggressive one after its foot_flat_gain went to 0.9; at 0.8
    # seeds 0 and 3 fell at 115 s and 207 s). The earlier common range (vx to 0.7, vy +-0.2, yaw rate
    # +-0.8) fell twice in 3 min.
    "steady": CommandRange(),
    "human": CommandRange(),
    "aggressive": CommandRange(),
}
