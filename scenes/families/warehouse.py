"""`warehouse`: a tall hall with back-to-back pallet racks in repetitive rows, aisles 1.8-2.6 m, a
cross aisle and a perimeter aisle; cartons with a few repeated label designs (aliasing on purpose),
aisle signs, floor markings, pallets along the walls."""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, Plan
from .common import add_flat_material, add_texture_material, decorate_walls, poster_pool, standard_lights

OUTER_T = 0.25
RACK_D = 1.0  # one rack's depth; racks stand back to back in pairs


def generate(streams: Streams, seed: int, density: float) -> Plan:
    rng, trng, drng = streams.layout, streams.texture, streams.decor
    W, D = float(rng.uniform(24.0, 32.0)), float(rng.uniform(16.0, 22.0))
    plan = Plan("warehouse", seed, (0.0, 0.0, W, D), wall_height_m=float(rng.uniform(6.0, 7.5)))
    wall_rgb = tx.random_color(trng, sat=(0.05, 0.3), val=(0.6, 0.85))
    del wall_rgb
    add_texture_material(plan, "wall", tx.metal_panels(trng, density), tile_m=2.0, finish="metal cladding")
    add_texture_material(plan, "floor", tx.concrete(trng, density), tile_m=1.5)
    add_texture_material(plan, "ceiling", tx.metal_panels(trng, 0.5 * density), tile_m=3.0, emission=0.2)
    add_texture_material(plan, "pallet", tx.wood_planks(trng, density, 256), tile_m=0.6)
    upright_rgb = tx.random_color(trng, hue_range=(0.55, 0.7), sat=(0.6, 0.9), val=(0.3, 0.6))
    beam_rgb = tx.random_color(trng, hue_range=(0.04, 0.12), sat=(0.8, 1.0), val=(0.8, 1.0))
    add_texture_material(plan, "upright", tx.painted_metal(trng, density, upright_rgb), tile_m=0.5)
    add_texture_material(plan, "beam", tx.painted_metal(trng, density, beam_rgb), tile_m=0.5)
    add_flat_material(plan, "deck", (0.45, 0.45, 0.47))
    add_flat_material(plan, "lamp", (1.0, 1.0, 0.95), emission=0.9)
    add_flat_material(plan, "lane", (0.95, 0.8, 0.1))
    add_flat_material(plan, "wrap", (0.85, 0.87, 0.9))
    n_labels = int(rng.integers(3, 6))
    cartons = [add_texture_material(plan, f"carton{k}", tx.cardboard(trng, density), uniform=False) for k in range(n_labels)]

    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (W + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, D), (W + OUTER_T, D + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, D)), ("outer_e", (W, 0.0), (W + OUTER_T, D))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, "wall")

    perim = float(rng.uniform(2.4, 3.0))
    aisle = float(rng.uniform(1.8, 2.6))
    cross = float(rng.uniform(2.6, 3.4))
    seg_len = float(rng.uniform(2.4, 2.8))  # every bay in the hall has this length: repetition
    levels = int(rng.integers(3, 5))
    rack_h = float(min(plan.wall_height_m - 1.0, rng.uniform(4.0, 5.2)))
    pair_d = 2 * RACK_D
    n_pairs = int((D - 2 * perim + aisle) // (pair_d + aisle))
    used = n_pairs * pair_d + (n_pairs - 1) * aisle
    y_first = (D - used) / 2
    x_mid = W / 2 + float(rng.uniform(-2.0, 2.0))
    blocks = [(perim, x_mid - cross / 2), (x_mid + cross / 2, W - perim)]

    signs = {}
    for p in range(n_pairs):
        yb = y_first + p * (pair_d + aisle)
        for bi, (bx0, bx1) in enumerate(blocks):
            n_seg = int((bx1 - bx0) // seg_len)
            if n_seg < 1:
                continue
            x_start = bx1 - n_seg * seg_len if bi == 0 else bx0  # racks meet the cross aisle flush
            # Frames (posts and braces) at every bay boundary, spanning both racks of the pair.
            for s in range(n_seg + 1):
                _frame(plan, x_start + s * seg_len - (0.09 if s == n_seg else 0.0), yb, pair_d, rack_h)
            for side in (0, 1):
                y0 = yb + side * RACK_D
                for s in range(n_seg):
                    _bay(plan, rng, x_start + s * seg_len, y0, seg_len, RACK_D, rack_h, levels, cartons, front=-1 if side == 0 else 1)
            # Aisle signs at the rack ends facing the cross aisle: one design per row, on both blocks.
            if p not in signs:
                signs[p] = add_texture_material(plan, f"sign{p}", tx.poster(trng, 160, 160), uniform=False)
            xe = x_start + n_seg * seg_len if bi == 0 else x_start
            dx = 0.02 if bi == 0 else -0.02
            plan.box(plan.unique("sign"), (xe, yb + 0.3), (xe + dx, yb + pair_d - 0.3), 1.6, 2.4, signs[p])

    # Floor markings: lane lines along the aisles (4 mm paint, below the body band).
    for p in range(n_pairs + 1):
        y = y_first + p * (pair_d + aisle) - aisle / 2
        if 0.5 < y < D - 0.5:
            plan.box(plan.unique("lane"), (0.8, y - 0.05), (W - 0.8, y + 0.05), 0.0, 0.003, "lane")
    for x in (x_mid - cross / 2 + 0.2, x_mid + cross / 2 - 0.2):
        plan.box(plan.unique("lane"), (x - 0.05, 0.8), (x + 0.05, D - 0.8), 0.0, 0.003, "lane")
    # Pallet stacks along the long walls, in the perimeter aisle but leaving >= 1.5 m of it free.
    for y_wall, sgn in ((0.0, 1), (D, -1)):
        x = float(rng.uniform(1.0, 3.0))
        while x < W - 2.5:
            if abs(x - x_mid) > cross:
                h = float(rng.uniform(0.3, 1.6))
                y0 = y_wall + sgn * 0.1
                y1 = y_wall + sgn * 1.0
                plan.box(plan.unique("pallet"), (x, y0), (x + 1.2, y1), 0.0, 0.15, "pallet")
                plan.box(plan.unique("load"), (x + 0.05, y0 + sgn * 0.05), (x + 1.15, y1 - sgn * 0.05), 0.15, 0.15 + h,
                         cartons[int(rng.integers(len(cartons)))] if rng.random() < 0.6 else "wrap")
            x += float(rng.uniform(1.6, 4.0))
    # Rows of high bay lamps and windows strips high on the walls.
    for x in np.arange(3.0, W - 1.0, 6.0):
        for y in np.arange(2.5, D - 1.0, 5.0):
            plan.box(plan.unique("lamp"), (x - 0.6, y - 0.25), (x + 0.6, y + 0.25), plan.wall_height_m - 0.6, plan.wall_height_m - 0.5, "lamp")
    for x in np.arange(2.0, W - 2.0, 4.0):
        for y_face, d in ((0.0, 0.01), (D, -0.01)):
            plan.box(plan.unique("window"), (x, y_face), (x + 2.5, y_face + d), plan.wall_height_m - 2.0, plan.wall_height_m - 1.0, "lamp")
    # Safety signs and electrical boxes along the walls; the same few signs recur round the hall.
    safety = poster_pool(plan, trng, 3)
    decorate_walls(plan, drng, (0.0, 0.0, W, D), safety, density, [], per_m=0.15, z_range=(1.3, 2.2))
    for _ in range(int(rng.integers(4, 9))):
        side = int(rng.integers(4))
        u = float(rng.uniform(1.5, (W if side < 2 else D) - 1.5))
        wdt, hgt, dep = float(rng.uniform(0.3, 0.8)), float(rng.uniform(0.4, 0.9)), 0.2
        z0 = float(rng.uniform(0.9, 1.4))
        if side == 0:
            a, b = (u, 0.0), (u + wdt, dep)
        elif side == 1:
            a, b = (u, D - dep), (u + wdt, D)
        elif side == 2:
            a, b = (0.0, u), (dep, u + wdt)
        else:
            a, b = (W - dep, u), (W, u + wdt)
        plan.box(plan.unique("ebox"), a, b, z0, z0 + hgt, "upright" if rng.random() < 0.5 else "deck")
    standard_lights(plan, rng, brightness=1.15)
    plan.headlight_ambient = float(rng.uniform(0.42, 0.52))
    plan.headlight_diffuse = float(rng.uniform(0.35, 0.45))
    return plan


def _frame(plan: Plan, x: float, y0: float, depth: float, height: float) -> None:
    """A rack frame at x: front, middle and back posts (the pair's two racks share it) joined by
    braces, see-through as real racks are."""
    u = 0.09
    for ya in (y0, y0 + depth / 2 - u / 2, y0 + depth - u):
        plan.box(plan.unique("upright"), (x, ya), (x + u, ya + u), 0.0, height, "upright")
    for zb in (0.35, height * 0.5):
        plan.box(plan.unique("brace"), (x + 0.02, y0 + u), (x + u - 0.02, y0 + depth - u), zb, zb + 0.05, "upright")


def _bay(plan: Plan, rng, x0: float, y0: float, length: float, depth: float, height: float, levels: int,
         cartons: list[str], front: int) -> None:
    """One rack bay between two frames: a beam-and-deck slab per level, cartons or wrapped loads on them.
    front = -1 when the bay faces -y (its aisle side), +1 when it faces +y."""
    u = 0.09
    y1 = y0 + depth
    zs = np.linspace(0.15, height - 0.3, levels)
    for z in zs:
        # Beams and deck as one slab: one geom per level instead of two (software rendering pays
        # per geom), its painted front face reading as the beam.
        plan.box(plan.unique("beam"), (x0 + u, y0), (x0 + length - u, y1), z - 0.12, z, "beam")
    for z_lo, z_hi in zip(zs, list(zs[1:]) + [height + 0.6]):
        xc = x0 + u + 0.05
        while xc < x0 + length - u - 0.45:
            w = float(rng.uniform(0.6, 1.2))
            if xc + w > x0 + length - u - 0.05:
                break
            if rng.random() < 0.8:
                h = float(rng.uniform(0.3, min(1.0, z_hi - z_lo - 0.2)))
                inset = float(rng.uniform(0.0, 0.15))
                ya, yb = (y0 + 0.08 + inset, y1 - 0.1) if front < 0 else (y0 + 0.1, y1 - 0.08 - inset)
                mat = cartons[int(rng.integers(len(cartons)))] if rng.random() < 0.75 else "wrap"
                plan.box(plan.unique("carton"), (xc, ya), (xc + w, yb), z_lo, z_lo + h, mat)
            xc += w + float(rng.uniform(0.03, 0.2))
