"""Furniture as composite boxes: each item fills a floor rectangle and stands with its back to a wall.

Every part lies inside the item's rectangle, so the item's footprint in the free map is that
rectangle (or less). Items carry many small parts (books, handles, monitors) because edges and
corners at different depths are what make a room trackable and give depth methods structure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..layout import Plan, Solid
from .common import Rect

# name -> (along-wall width range, depth range) in metres.
WALL_ITEMS = {
    "bookshelf": ((0.8, 1.6), (0.30, 0.40)),
    "wardrobe": ((1.0, 2.0), (0.55, 0.65)),
    "bed": ((1.4, 1.8), (1.9, 2.1)),
    "sofa": ((1.6, 2.4), (0.80, 0.95)),
    "counter": ((1.8, 3.0), (0.60, 0.65)),
    "desk": ((1.2, 1.6), (1.10, 1.30)),  # includes the chair in front
    "cabinet": ((0.6, 1.4), (0.40, 0.50)),
    "plant": ((0.45, 0.6), (0.45, 0.60)),
    "tv_stand": ((1.2, 1.8), (0.40, 0.50)),
}


@dataclass
class Palette:
    """Material names the furniture draws from (the family registers them)."""

    wood: str
    fabric: list[str]
    flats: list[str]  # strong flat colours: book spines, cushions, handles
    dark: str
    light: str
    metal: str
    screen: list[str]
    books: list[str]  # book-row pictures, one geom per shelf
    leaves: str = "leaves"  # house-plant foliage
    pot: str = "pot"


class _Frame:
    """Local item coordinates: u along the wall (0..width), v away from the wall (0..depth), z up."""

    def __init__(self, rect: Rect, facing: tuple[int, int]):
        self.rect, self.facing = rect, facing
        x0, y0, x1, y1 = rect
        if facing[1] != 0:
            self.width, self.depth = x1 - x0, y1 - y0
        else:
            self.width, self.depth = y1 - y0, x1 - x0

    def box(self, plan: Plan, stem: str, u0, u1, v0, v1, z0, z1, material: str) -> None:
        x0, y0, x1, y1 = self.rect
        fx, fy = self.facing
        if fy == 1:
            a, b = (x0 + u0, y0 + v0), (x0 + u1, y0 + v1)
        elif fy == -1:
            a, b = (x0 + u0, y1 - v0), (x0 + u1, y1 - v1)
        elif fx == 1:
            a, b = (x0 + v0, y0 + u0), (x0 + v1, y0 + u1)
        else:
            a, b = (x1 - v0, y0 + u0), (x1 - v1, y0 + u1)
        plan.box(plan.unique(stem), a, b, z0, z1, material)

    def cyl(self, plan: Plan, stem: str, u, v, r, z0, z1, material: str) -> None:
        x0, y0, x1, y1 = self.rect
        fx, fy = self.facing
        if fy:
            x, y = x0 + u, (y0 + v if fy == 1 else y1 - v)
        else:
            x, y = (x0 + v if fx == 1 else x1 - v), y0 + u
        plan.add(Solid(plan.unique(stem), (x, y, (z0 + z1) / 2), (r, r, (z1 - z0) / 2), material, kind="cylinder"))


def _pick(rng, names):
    return names[int(rng.integers(len(names)))]


def add_item(plan: Plan, rng: np.random.Generator, kind: str, rect: Rect, facing: tuple[int, int], pal: Palette) -> None:
    """Add one wall item of `kind` filling rect, its back on the wall opposite `facing`."""
    f = _Frame(rect, facing)
    W, D = f.width, f.depth
    if kind == "bookshelf":
        H = rng.uniform(1.7, 2.1)
        t = 0.025
        f.box(plan, "shelf", 0, W, 0, 0.01, 0, H, pal.wood)
        f.box(plan, "shelf", 0, t, 0, D, 0, H, pal.wood)
        f.box(plan, "shelf", W - t, W, 0, D, 0, H, pal.wood)
        levels = np.linspace(0.05, H - t, int(rng.integers(4, 7)))
        for z in levels:
            f.box(plan, "shelf", t, W - t, 0, D, z, z + t, pal.wood)
        for z_lo, z_hi in zip(levels[:-1], levels[1:]):
            # One row of books per shelf, drawn by its texture; now and then a box file beside it.
            u_end = W - t - (rng.uniform(0.1, 0.3) if rng.random() < 0.4 else 0.005)
            bh = (z_hi - z_lo - t) * rng.uniform(0.75, 0.95)
            f.box(plan, "books", t + 0.005, u_end, 0.02, D * rng.uniform(0.7, 0.95), z_lo + t, z_lo + t + bh, _pick(rng, pal.books))
            if u_end < W - t - 0.08:
                f.box(plan, "boxfile", u_end + 0.01, W - t - 0.01, 0.02, D * 0.8, z_lo + t, z_lo + t + bh * 0.8, _pick(rng, pal.flats))
    elif kind == "wardrobe":
        H = rng.uniform(1.9, 2.2)
        f.box(plan, "wardrobe", 0, W, 0, D - 0.02, 0, H, pal.wood)
        n = 2 if W < 1.5 else 3
        for k in range(1, n):
            f.box(plan, "wardrobe_gap", k * W / n - 0.005, k * W / n + 0.005, D - 0.02, D - 0.01, 0.05, H - 0.05, pal.dark)
        for k in range(n):
            uc = (k + 0.5) * W / n + (0.1 if k % 2 == 0 else -0.1)
            f.box(plan, "handle", uc - 0.01, uc + 0.01, D - 0.02, D, 0.9, 1.2, pal.metal)
    elif kind == "bed":
        f.box(plan, "bed_base", 0, W, 0, D, 0.0, 0.30, pal.wood)
        f.box(plan, "mattress", 0.03, W - 0.03, 0.05, D - 0.03, 0.30, 0.52, pal.light)
        f.box(plan, "blanket", 0.0, W, 0.55, D, 0.40, 0.56, _pick(rng, pal.fabric))
        f.box(plan, "headboard", 0, W, 0, 0.06, 0, 1.05, pal.wood)
        for k in range(2 if W > 1.3 else 1):
            u0 = 0.1 + k * (W / 2)
            f.box(plan, "pillow", u0, u0 + W / 2 - 0.2, 0.1, 0.5, 0.52, 0.64, _pick(rng, pal.flats))
    elif kind == "sofa":
        fab = _pick(rng, pal.fabric)
        f.box(plan, "sofa_seat", 0.15, W - 0.15, 0.15, D, 0.0, 0.45, fab)
        f.box(plan, "sofa_back", 0.0, W, 0.0, 0.2, 0.0, 0.88, fab)
        f.box(plan, "sofa_arm", 0.0, 0.15, 0.0, D, 0.0, 0.62, fab)
        f.box(plan, "sofa_arm", W - 0.15, W, 0.0, D, 0.0, 0.62, fab)
        n = int(rng.integers(2, 4))
        for k in range(n):
            u = 0.25 + k * (W - 0.5) / n
            f.box(plan, "cushion", u, u + 0.4, 0.2, 0.32, 0.45, 0.85, _pick(rng, pal.flats))
    elif kind == "counter":
        f.box(plan, "counter", 0, W, 0, D - 0.03, 0, 0.86, pal.light)
        f.box(plan, "worktop", 0, W, 0, D, 0.86, 0.90, pal.dark)
        n = max(2, int(W / 0.6))
        for k in range(n):
            u = k * W / n
            f.box(plan, "drawer_gap", u, u + 0.01, D - 0.03, D - 0.02, 0.05, 0.84, pal.dark)
            f.box(plan, "handle", u + 0.1, u + W / n - 0.1, D - 0.03, D - 0.01, 0.75, 0.77, pal.metal)
        f.box(plan, "upper_cab", 0, W, 0, 0.35, 1.45, 2.15, pal.light)
        for k in range(n):
            u = k * W / n
            f.box(plan, "drawer_gap", u, u + 0.01, 0.35, 0.36, 1.47, 2.13, pal.dark)
        f.box(plan, "splashback", 0, W, 0, 0.01, 0.90, 1.45, _pick(rng, pal.screen))
    elif kind == "desk":
        top_d = D * 0.6
        f.box(plan, "desk_top", 0, W, 0, top_d, 0.72, 0.75, pal.wood)
        f.box(plan, "desk_panel", 0.02, W - 0.02, 0.02, 0.05, 0.0, 0.72, pal.metal)  # modesty panel, one geom
        mw = min(0.6, W * 0.45)
        uc = W / 2 + rng.uniform(-0.15, 0.15)
        f.box(plan, "monitor", uc - mw / 2, uc + mw / 2, 0.10, 0.13, 0.90, 1.25, pal.dark)
        f.box(plan, "screen", uc - mw / 2 + 0.02, uc + mw / 2 - 0.02, 0.13, 0.135, 0.92, 1.23, _pick(rng, pal.screen))
        f.box(plan, "monitor_stand", uc - 0.03, uc + 0.03, 0.08, 0.14, 0.75, 0.90, pal.dark)
        f.box(plan, "keyboard", uc - 0.22, uc + 0.22, 0.25, 0.40, 0.75, 0.77, pal.dark)
        for _ in range(int(rng.integers(0, 3))):  # clutter: binders, a mug, papers
            u = rng.uniform(0.05, W - 0.2)
            f.box(plan, "clutter", u, u + rng.uniform(0.05, 0.15), 0.05, 0.2, 0.75, 0.75 + rng.uniform(0.02, 0.3), _pick(rng, pal.flats))
        _chair(f, plan, rng, W / 2, top_d + 0.3, pal)
    elif kind == "cabinet":
        H = rng.uniform(0.7, 1.1)
        f.box(plan, "cabinet", 0, W, 0, D - 0.02, 0, H, pal.wood)
        f.box(plan, "handle", W / 2 - 0.1, W / 2 + 0.1, D - 0.02, D, H - 0.12, H - 0.1, pal.metal)
        for _ in range(int(rng.integers(1, 4))):
            u = rng.uniform(0.05, W - 0.2)
            f.box(plan, "ornament", u, u + 0.12, 0.1, 0.3, H, H + rng.uniform(0.08, 0.35), _pick(rng, pal.flats))
    elif kind == "plant":
        r = min(W, D) / 2
        top = rng.uniform(1.0, 1.6)
        f.cyl(plan, "pot", W / 2, D / 2, r * 0.6, 0.0, 0.35, pal.pot)
        f.cyl(plan, "foliage", W / 2, D / 2, r, 0.35 + 0.4 * (top - 0.35), top - 0.2, pal.leaves)  # the bush
        f.cyl(plan, "foliage", W / 2, D / 2, r * 0.6, 0.35, top, pal.leaves)  # and its stems and crown
    elif kind == "tv_stand":
        f.box(plan, "tv_stand", 0, W, 0, D, 0, 0.5, pal.wood)
        tw = W * 0.8
        f.box(plan, "tv", (W - tw) / 2, (W + tw) / 2, 0.05, 0.10, 0.85, 0.85 + tw * 0.56, pal.dark)
        f.box(plan, "tv_screen", (W - tw) / 2 + 0.03, (W + tw) / 2 - 0.03, 0.10, 0.105, 0.88, 0.82 + tw * 0.56, _pick(rng, pal.screen))
        f.box(plan, "tv_foot", W / 2 - 0.1, W / 2 + 0.1, 0.05, 0.2, 0.5, 0.85, pal.dark)
    else:
        raise ValueError(f"unknown furniture kind {kind!r}; known: {sorted(WALL_ITEMS)}")


def _chair(f: _Frame, plan: Plan, rng, u: float, v: float, pal: Palette) -> None:
    """An office/dining chair centred at local (u, v), back away from the wall."""
    s = 0.22
    fab = _pick(rng, pal.fabric)
    f.box(plan, "chair_seat", u - s, u + s, v - s, v + s, 0.42, 0.48, fab)
    f.box(plan, "chair_back", u - s, u + s, v + s - 0.05, v + s, 0.48, 0.95, fab)
    f.box(plan, "chair_post", u - 0.03, u + 0.03, v - 0.03, v + 0.03, 0.0, 0.42, pal.metal)


def add_table_with_chairs(plan: Plan, rng: np.random.Generator, rect: Rect, pal: Palette) -> None:
    """A free-standing table filling rect (chairs included along its long sides)."""
    f = _Frame(rect, (0, 1))
    W, D = f.width, f.depth
    f.box(plan, "table_top", 0.0, W, 0.45, D - 0.45, 0.72, 0.76, pal.wood)
    for uu in (0.05, W - 0.1):
        for vv in (0.5, D - 0.55):
            f.box(plan, "table_leg", uu, uu + 0.05, vv, vv + 0.05, 0.0, 0.72, pal.wood)
    n = max(1, int((W - 0.2) / 0.6))
    for k in range(n):
        u = 0.1 + (k + 0.5) * (W - 0.2) / n
        for v, back in ((0.22, 0.0), (D - 0.22, D - 0.05)):
            fab = _pick(rng, pal.fabric)
            f.box(plan, "chair_seat", u - 0.2, u + 0.2, v - 0.2, v + 0.2, 0.42, 0.47, fab)
            f.box(plan, "chair_back", u - 0.2, u + 0.2, back, back + 0.05, 0.47, 0.92, fab)
            f.box(plan, "chair_post", u - 0.03, u + 0.03, v - 0.03, v + 0.03, 0.0, 0.42, pal.metal)
    if rng.random() < 0.8:
        f.box(plan, "table_item", W / 2 - 0.15, W / 2 + 0.15, D / 2 - 0.1, D / 2 + 0.1, 0.76, 0.76 + rng.uniform(0.05, 0.3), _pick(rng, pal.flats))
