"""Rooms and their contents, shared by the apartment and office families: palettes, furnishing a room
without blocking its doors, and the connectivity check that keeps every room reachable."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .. import textures as tx
from ..build import build_free_map
from ..free_space import rasterize_boxes
from ..layout import Plan
from .common import Rect, add_flat_material, add_texture_material, overlaps
from .furniture import WALL_ITEMS, Palette, add_item, add_table_with_chairs

# Tours and starts use 0.45 m clearance; rooms must stay connected at it.
PASS_CLEARANCE_M = 0.45


def make_palette(plan: Plan, rng: np.random.Generator, density: float) -> Palette:
    """Register the furniture materials of a scene and return their names."""
    add_texture_material(plan, "wood", tx.wood_planks(rng, density, 256), tile_m=0.8)
    fabrics = [add_texture_material(plan, f"fabric{k}", tx.fabric(rng, density), tile_m=0.5) for k in range(3)]
    # Furniture colours as furniture shops sell them: greys, whites, blacks, muted colours.
    flats = [add_flat_material(plan, f"flat{k}", tx.random_color(rng, sat=(0.05, 0.6), val=(0.2, 0.9))) for k in range(8)]
    add_flat_material(plan, "dark", (0.08, 0.08, 0.09))
    add_flat_material(plan, "light", tx.random_color(rng, sat=(0.0, 0.15), val=(0.8, 0.95)))
    add_flat_material(plan, "metal", (0.55, 0.56, 0.58))
    screens = [add_texture_material(plan, f"screen{k}", tx.poster(rng), uniform=False) for k in range(2)]
    books = [add_texture_material(plan, f"books{k}", tx.book_spines(rng), uniform=False) for k in range(3)]
    add_texture_material(plan, "leaves", tx.foliage(rng), tile_m=0.5)
    pot = tx.random_color(rng, hue_range=(0.03, 0.08), sat=(0.5, 0.7), val=(0.5, 0.75)) if rng.random() < 0.5 else np.array([0.9, 0.9, 0.88])
    add_flat_material(plan, "pot", pot)  # terracotta or glazed white
    return Palette(wood="wood", fabric=fabrics, flats=flats, dark="dark", light="light", metal="metal", screen=screens,
                   books=books, leaves="leaves", pot="pot")


class Blocker:
    """Tracks the plan's occupancy while furniture is added, to refuse items that cut a room off."""

    def __init__(self, plan: Plan):
        self.map = build_free_map(plan)
        self.plan = plan

    def try_block(self, rect: Rect) -> bool:
        """Mark rect occupied if the free space stays connected at PASS_CLEARANCE_M; True if kept."""
        fm = self.map
        trial = fm.free & rasterize_boxes(fm.origin_xy, fm.free.shape, fm.resolution_m, self.plan.interior,
                                          [((rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2, (rect[2] - rect[0]) / 2, (rect[3] - rect[1]) / 2, 0.0)])
        if not connected(trial, fm.resolution_m):
            return False
        fm.free = trial
        fm._clearance = None
        return True


def connected(free: np.ndarray, res: float) -> bool:
    """True when the cells with PASS_CLEARANCE_M clearance form one region, apart from pockets smaller
    than 1 m^2 that together hold under 3 % (behind a bed, beside a wardrobe)."""
    d = (ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1] - 0.5) * res
    trav = free & (d >= PASS_CLEARANCE_M)
    labels, n = ndimage.label(trav, structure=np.ones((3, 3), bool))
    if n <= 1:
        return n == 1
    sizes = np.bincount(labels.ravel())[1:]
    rest = np.sort(sizes)[:-1]
    return bool(rest.max() * res * res < 1.0 and rest.sum() < 0.03 * sizes.sum())


def door_keepouts(doors: list[tuple[str, float, float, float]], depth: float = 1.1) -> list[Rect]:
    """Floor rectangles in front of and behind each door that furniture must leave free.
    doors: (orientation 'h' (wall along x) or 'v' (wall along y), wall line coordinate, centre, width)."""
    out = []
    for orient, line, c, w in doors:
        if orient == "h":
            out.append((c - w / 2 - 0.15, line - depth, c + w / 2 + 0.15, line + depth))
        else:
            out.append((line - depth, c - w / 2 - 0.15, line + depth, c + w / 2 + 0.15))
    return out


def furnish_room(plan: Plan, rng: np.random.Generator, room: Rect, kinds: list[str], pal: Palette,
                 keepout: list[Rect], blocker: Blocker, center_table: bool) -> list[Rect]:
    """Place wall items of the given kinds (each tried a few times) and optionally a central table.

    Returns the rectangles used. Items never overlap each other or a door keepout and never
    disconnect the free space (checked on the map as they go)."""
    x0, y0, x1, y1 = room
    used: list[Rect] = []
    for kind in kinds:
        (wmin, wmax), (dmin, dmax) = WALL_ITEMS[kind]
        for _ in range(8):
            w, d = rng.uniform(wmin, wmax), rng.uniform(dmin, dmax)
            side = int(rng.integers(4))
            gap = 0.01
            if side in (0, 1):  # walls along x: bottom (facing +y) or top (facing -y)
                if x1 - x0 < w + 0.1:
                    continue
                u = rng.uniform(x0 + gap, x1 - gap - w)
                rect = (u, y0 + gap, u + w, y0 + gap + d) if side == 0 else (u, y1 - gap - d, u + w, y1 - gap)
                facing = (0, 1) if side == 0 else (0, -1)
            else:
                if y1 - y0 < w + 0.1:
                    continue
                u = rng.uniform(y0 + gap, y1 - gap - w)
                rect = (x0 + gap, u, x0 + gap + d, u + w) if side == 2 else (x1 - gap - d, u, x1 - gap, u + w)
                facing = (1, 0) if side == 2 else (-1, 0)
            if rect[2] > x1 or rect[3] > y1 or rect[0] < x0 or rect[1] < y0:
                continue
            if any(overlaps(rect, r, 0.05) for r in used) or any(overlaps(rect, k) for k in keepout):
                continue
            if not blocker.try_block(rect):
                continue
            add_item(plan, rng, kind, rect, facing, pal)
            used.append(rect)
            break
    if center_table:
        w, d = rng.uniform(1.0, 1.8), rng.uniform(1.7, 2.0)  # depth includes chairs on both sides
        if rng.random() < 0.5:
            w, d = d, w
        cx, cy = (x0 + x1) / 2 + rng.uniform(-0.3, 0.3), (y0 + y1) / 2 + rng.uniform(-0.3, 0.3)
        rect = (cx - w / 2, cy - d / 2, cx + w / 2, cy + d / 2)
        inside = rect[0] > x0 + 1.2 and rect[2] < x1 - 1.2 and rect[1] > y0 + 1.2 and rect[3] < y1 - 1.2
        if inside and not any(overlaps(rect, r, 0.9) for r in used) and not any(overlaps(rect, k) for k in keepout):
            if blocker.try_block(rect):
                add_table_with_chairs(plan, rng, rect, pal)
                used.append(rect)
    return used


def floor_patch(plan: Plan, room: Rect, material: str, inset: float = 0.0) -> None:
    """A floor covering (tiles, carpet, rug) 4 mm thick: below the body band, so not an obstacle."""
    x0, y0, x1, y1 = room
    plan.box(plan.unique("floorcover"), (x0 + inset, y0 + inset), (x1 - inset, y1 - inset), 0.0, 0.004, material)


def skirting(plan: Plan, room: Rect, material: str, keepout: list[Rect]) -> None:
    """Skirting boards along the room's walls (a dark strip where wall meets floor), broken at doors."""
    x0, y0, x1, y1 = room
    t, h = 0.015, 0.08
    segs = [((x0, y0), (x1, y0 + t)), ((x0, y1 - t), (x1, y1)), ((x0, y0), (x0 + t, y1)), ((x1 - t, y0), (x1, y1))]
    for a, b in segs:
        if any(overlaps((a[0], a[1], b[0], b[1]), k) for k in keepout):
            continue
        plan.box(plan.unique("skirting"), a, b, 0.0, h, material)




def ceiling_fixtures(plan: Plan, rng: np.random.Generator, room: Rect, lamp_material: str, trim_material: str) -> None:
    """A ceiling lamp (or two in long rooms), a smoke detector and a cornice strip round the room top:
    the corners a camera sees when the ceiling fills the top of its image."""
    x0, y0, x1, y1 = room
    h = plan.wall_height_m
    n = 2 if max(x1 - x0, y1 - y0) > 4.5 else 1
    for k in range(n):
        if x1 - x0 >= y1 - y0:
            cx, cy = x0 + (k + 0.5) * (x1 - x0) / n, (y0 + y1) / 2
        else:
            cx, cy = (x0 + x1) / 2, y0 + (k + 0.5) * (y1 - y0) / n
        r = rng.uniform(0.15, 0.3)
        plan.box(plan.unique("lamp"), (cx - r, cy - r), (cx + r, cy + r), h - 0.06, h, lamp_material)
        plan.box(plan.unique("lamp_rim"), (cx - r - 0.03, cy - r - 0.03), (cx + r + 0.03, cy + r + 0.03), h - 0.03, h, trim_material)
    sx, sy = rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5)
    plan.box(plan.unique("detector"), (sx - 0.06, sy - 0.06), (sx + 0.06, sy + 0.06), h - 0.04, h, trim_material)
    t, dz = 0.03, 0.07
    for a, b in (((x0, y0), (x1, y0 + t)), ((x0, y1 - t), (x1, y1)), ((x0, y0), (x0 + t, y1)), ((x1 - t, y0), (x1, y1))):
        plan.box(plan.unique("cornice"), a, b, h - dz, h, trim_material)
