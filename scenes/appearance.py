"""Figures about how a scene looks, read from its Plan: which finishes cover its walls, and how often
its pictures and signs repeat (the aliasing it offers place recognition). Pure functions, no MuJoCo."""

from __future__ import annotations

from collections import Counter

from .layout import Plan, Solid

_THIN_M = 0.13  # a wall (or a wall's half, or a coat) is at most this thick (half-extent)
_DECOR_STEMS = ("poster", "sign", "pinup")  # pictures, prints, signs, notices, room numbers


def _finish_of(plan: Plan, material: str) -> str:
    m = plan.materials[material]
    return m.finish or (m.texture or "flat")


def _wall_face_m2(s: Solid, plan: Plan) -> float:
    """Visible wall area of one full-height wall solid, m^2: both faces of a free-standing wall, one
    of an outer wall, a wall's half (split walls: `_lo`/`_hi`) or a coat."""
    long_m = 2.0 * max(s.half[0], s.half[1])
    height_m = s.z_range[1] - s.z_range[0]
    one_face = s.name.startswith(("outer_", "coat")) or s.name.endswith(("_lo", "_hi"))
    return long_m * height_m * (1.0 if one_face else 2.0)


def wall_finish_shares(plan: Plan) -> dict[str, float]:
    """Share of the wall area (0-1) by finish ("paint", "wallpaper", "brick", a texture name, ...).
    Walls are the full-height thin boxes from the floor; a coat (a room's finish on the outer shell)
    takes its area from the outer wall behind it."""
    area: Counter = Counter()
    for s in plan.solids:
        full = s.kind == "box" and s.z_range[0] <= 1e-6 and s.z_range[1] >= plan.wall_height_m - 1e-6
        if not full or min(s.half[0], s.half[1]) > _THIN_M:
            continue
        a = _wall_face_m2(s, plan)
        area[_finish_of(plan, s.material)] += a
        if s.name.startswith("coat"):
            outer = next(o for o in plan.solids if o.name.startswith("outer_"))
            area[_finish_of(plan, outer.material)] -= a
    total = sum(area.values())
    return {k: v / total for k, v in sorted(area.items()) if v > 1e-9} if total > 0 else {}


def decor_repetition(plan: Plan) -> dict:
    """How often pictures and signs repeat: dict(hung, designs, hung_per_design, repeated_frac =
    share of hung items whose design hangs more than once in the scene)."""
    uses = Counter(s.material for s in plan.solids
                   if s.name.startswith(_DECOR_STEMS) and not s.name.startswith("poster_frame"))
    hung = sum(uses.values())
    return {"hung": hung, "designs": len(uses), "hung_per_design": hung / len(uses) if uses else 0.0,
            "repeated_frac": sum(n for n in uses.values() if n > 1) / hung if hung else 0.0}
