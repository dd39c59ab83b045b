"""`corridor`: a ring corridor (1.8-2.3 m wide, 45-65 m round, straights of 20-26 m) with plain walls, a uniform floor,
closed doors and very few posters: deliberately poor in texture and hard for visual tracking.

The ring gives tours a loop to close; its core is a walled block, filled below the walls' top so the
map marks it as solid (it is never visible)."""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, Plan
from .common import add_flat_material, add_texture_material, decorate_walls, poster_pool, standard_lights

OUTER_T, WALL_T = 0.2, 0.15
TEXTURE_SCALE = 0.5  # the corridor's surfaces carry half the usual marks...
TEXTURE_CONTRAST = 0.45  # ...at under half their contrast


def generate(streams: Streams, seed: int, density: float) -> Plan:
    rng, trng, drng = streams.layout, streams.texture, streams.decor
    L, Wd = float(rng.uniform(20.0, 26.0)), float(rng.uniform(7.0, 10.0))
    cw = float(rng.uniform(1.8, 2.3))
    plan = Plan("corridor", seed, (0.0, 0.0, L, Wd), wall_height_m=float(rng.uniform(2.5, 2.8)))
    # Fresh paint and sealed linoleum: the same generator as other families' plaster, with a
    # fraction of its marks at a fraction of their contrast.
    d, c = TEXTURE_SCALE * density, TEXTURE_CONTRAST
    base = tx.random_color(trng, sat=(0.02, 0.15), val=(0.75, 0.88))
    add_texture_material(plan, "wall", tx.plaster(trng, d, base=base, contrast=c), tile_m=2.0)
    add_texture_material(plan, "floor", tx.plaster(trng, d, base=tx.random_color(trng, sat=(0.05, 0.25), val=(0.45, 0.65)), contrast=c), tile_m=2.0)
    add_texture_material(plan, "ceiling", tx.plaster(trng, 0.5 * d, base=np.array([0.92, 0.92, 0.92]), contrast=c), tile_m=2.0)
    add_texture_material(plan, "door", tx.wood_planks(trng, d, 256), tile_m=1.0)
    add_flat_material(plan, "frame", base * 0.8)
    add_flat_material(plan, "lamp", (1.0, 1.0, 0.97), emission=0.7)
    add_flat_material(plan, "red", (0.75, 0.08, 0.06))
    posters = poster_pool(plan, trng, 2)

    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (L + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, Wd), (L + OUTER_T, Wd + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, Wd)), ("outer_e", (L, 0.0), (L + OUTER_T, Wd))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, "wall")
    cx0, cy0, cx1, cy1 = cw, cw, L - cw, Wd - cw
    h = plan.wall_height_m
    for name, a, b in (("core_s", (cx0, cy0), (cx1, cy0 + WALL_T)), ("core_n", (cx0, cy1 - WALL_T), (cx1, cy1)),
                       ("core_w", (cx0, cy0), (cx0 + WALL_T, cy1)), ("core_e", (cx1 - WALL_T, cy0), (cx1, cy1))):
        plan.box(name, a, b, 0.0, h, "wall")
    plan.box("core_fill", (cx0 + WALL_T, cy0 + WALL_T), (cx1 - WALL_T, cy1 - WALL_T), 0.0, 1.0, "wall")

    # Closed doors every 5-12 m on both sides: a flush panel with a frame and a handle.
    faces = [("s", 0.0, 1), ("n", Wd, -1), ("cs", cy0, -1), ("cn", cy1, 1)]
    for tag, y_face, sgn in faces:
        lo, hi = (0.0, L) if tag in ("s", "n") else (cx0, cx1)
        x = lo + float(rng.uniform(2.0, 6.0))
        while x < hi - 2.0:
            dw = 0.9
            y_in = y_face + sgn * 0.02
            plan.box(plan.unique("doorframe"), (x - 0.06, y_face), (x + dw + 0.06, y_in), 0.0, 2.1, "frame")
            plan.box(plan.unique("door"), (x, y_in), (x + dw, y_in + sgn * 0.015), 0.0, 2.03, "door")
            plan.box(plan.unique("handle"), (x + dw - 0.15, y_in), (x + dw - 0.05, y_in + sgn * 0.06), 1.0, 1.04, "frame")
            if rng.random() < 0.3:
                plan.box(plan.unique("extinguisher"), (x + dw + 0.4, y_face), (x + dw + 0.6, y_face + sgn * 0.18), 0.4, 0.95, "red")
            x += float(rng.uniform(5.0, 12.0))
    for room in ((0.0, 0.0, L, cy0), (0.0, cy1, L, Wd)):
        decorate_walls(plan, drng, room, posters, density, [], per_m=0.04)
    for x in np.arange(2.0, L - 1.0, float(rng.uniform(4.0, 7.0))):
        for y in (cw / 2, Wd - cw / 2):
            plan.box(plan.unique("lamp"), (x - 0.6, y - 0.15), (x + 0.6, y + 0.15), h - 0.03, h, "lamp")
    standard_lights(plan, rng, brightness=1.0)
    plan.headlight_ambient = float(rng.uniform(0.35, 0.45))
    plan.headlight_diffuse = float(rng.uniform(0.3, 0.4))
    return plan
