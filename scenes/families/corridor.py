"""`corridor`: a ring corridor (1.8-2.3 m wide, 45-65 m round, straights of 20-26 m) with plain walls, a uniform floor,
closed doors and very few posters: deliberately poor in texture and hard for visual tracking.

The ring gives tours a loop to close; its core is a walled block, filled below the walls' top so the
map marks it as solid (it is never visible)."""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, Plan
from .common import add_flat_material, add_texture_material, add_tinted_material, decorate_walls, paint_colour
from .common import hang_on_wall, poster_pool, standard_lights, window

OUTER_T, WALL_T = 0.2, 0.15
TEXTURE_SCALE = 0.5  # the corridor's surfaces carry half the usual marks
LEVEL = (0.75, 1.0)  # each straight's light level: lamps and daylight differ along a ring
END_WINDOW_P = 0.6  # share of the ring's corridor ends with a window
EXIT_EVERY = 3  # an identical exit sign over every 3rd door: repeated signs alias, as in real corridors


def generate(streams: Streams, seed: int, density: float) -> Plan:
    rng, trng, drng = streams.layout, streams.texture, streams.decor
    L, Wd = float(rng.uniform(20.0, 26.0)), float(rng.uniform(7.0, 10.0))
    cw = float(rng.uniform(1.8, 2.3))
    plan = Plan("corridor", seed, (0.0, 0.0, L, Wd), wall_height_m=float(rng.uniform(2.5, 2.8)))
    # Fresh paint and sheet vinyl: both nearly plain (the paint texture, the vinyl a darker tint of it).
    d = TEXTURE_SCALE * density
    base = paint_colour(trng, white_share=0.6)
    plan.textures["paint"] = tx.paint(trng, d)
    straights = {k: add_tinted_material(plan, f"wall_{k}", "paint", base * float(trng.uniform(*LEVEL)), 3.0, "paint") for k in "snwe"}
    add_tinted_material(plan, "wall", "paint", base, 3.0, "paint")
    add_tinted_material(plan, "floor", "paint", tx.random_color(trng, sat=(0.05, 0.3), val=(0.45, 0.65)), 3.0, specular=0.3)
    add_texture_material(plan, "ceiling", tx.paint(trng, 0.5 * d), tile_m=3.0, emission=0.3)
    add_texture_material(plan, "door", tx.wood_planks(trng, d, 256), tile_m=1.0)
    add_flat_material(plan, "frame", base * 0.8)
    add_texture_material(plan, "window", tx.window_view(trng), uniform=False, emission=1.0)
    add_texture_material(plan, "exit", tx.text_sign(trng, "EXIT", bg=(20, 150, 60), ink=(245, 245, 245)), uniform=False, emission=0.6)
    add_flat_material(plan, "lamp", (1.0, 1.0, 0.97), emission=0.7)
    add_flat_material(plan, "red", (0.75, 0.08, 0.06))
    posters = poster_pool(plan, trng, 2)

    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (L + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, Wd), (L + OUTER_T, Wd + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, Wd)), ("outer_e", (L, 0.0), (L + OUTER_T, Wd))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, straights[name[-1]])
    cx0, cy0, cx1, cy1 = cw, cw, L - cw, Wd - cw
    h = plan.wall_height_m
    for name, a, b in (("core_s", (cx0, cy0), (cx1, cy0 + WALL_T)), ("core_n", (cx0, cy1 - WALL_T), (cx1, cy1)),
                       ("core_w", (cx0, cy0), (cx0 + WALL_T, cy1)), ("core_e", (cx1 - WALL_T, cy0), (cx1, cy1))):
        plan.box(name, a, b, 0.0, h, straights[name[-1]])
    plan.box("core_fill", (cx0 + WALL_T, cy0 + WALL_T), (cx1 - WALL_T, cy1 - WALL_T), 0.0, 1.0, "wall")

    # Closed doors every 5-12 m on both sides: a flush panel with a frame and a handle.
    faces = [("s", 0.0, 1), ("n", Wd, -1), ("cs", cy0, -1), ("cn", cy1, 1)]
    n_door = 0
    for tag, y_face, sgn in faces:
        lo, hi = (0.0, L) if tag in ("s", "n") else (cx0, cx1)
        x = lo + float(rng.uniform(2.0, 6.0))
        while x < hi - 2.0:
            dw = 0.9
            y_in = y_face + sgn * 0.02
            plan.box(plan.unique("doorframe"), (x - 0.06, y_face), (x + dw + 0.06, y_in), 0.0, 2.1, "frame")
            plan.box(plan.unique("door"), (x, y_in), (x + dw, y_in + sgn * 0.015), 0.0, 2.03, "door")
            plan.box(plan.unique("handle"), (x + dw - 0.15, y_in), (x + dw - 0.05, y_in + sgn * 0.06), 1.0, 1.04, "frame")
            # A room number beside every door (unique), an exit sign over some (identical).
            number = add_texture_material(plan, f"number{n_door}", tx.text_sign(trng, f"{1 + n_door // 9}{n_door % 9 + 1:02d}"), uniform=False)
            hang_on_wall(plan, trng, "poster_number", (x + dw + 0.25, y_face), (0, sgn), (0.16, 0.16), 1.55, number)
            if n_door % EXIT_EVERY == 0:
                hang_on_wall(plan, trng, "poster_exit", (x + dw / 2, y_face), (0, sgn), (0.36, 0.18), 2.3, "exit")
            n_door += 1
            if rng.random() < 0.3:
                plan.box(plan.unique("extinguisher"), (x + dw + 0.4, y_face), (x + dw + 0.6, y_face + sgn * 0.18), 0.4, 0.95, "red")
            x += float(rng.uniform(5.0, 12.0))
    # Most straights end in a window on the outer wall at the corner ahead, as corridors do; the
    # others end in a blank wall.
    ends = [((0.0, cw / 2), (1, 0)), ((L, cw / 2), (-1, 0)), ((0.0, Wd - cw / 2), (1, 0)), ((L, Wd - cw / 2), (-1, 0)),
            ((cw / 2, 0.0), (0, 1)), ((cw / 2, Wd), (0, -1)), ((L - cw / 2, 0.0), (0, 1)), ((L - cw / 2, Wd), (0, -1))]
    for xy, normal in ends:
        if rng.random() < END_WINDOW_P:
            window(plan, rng, xy, normal, float(rng.uniform(0.8, min(1.4, cw - 0.3))), 0.9, min(2.2, h - 0.3), "window", "frame")
    for room in ((0.0, 0.0, L, cy0), (0.0, cy1, L, Wd)):
        decorate_walls(plan, drng, room, posters, density, [], per_m=0.04)
    spacing = float(rng.uniform(4.0, 7.0))
    for x in np.arange(2.0, L - 1.0, spacing):
        for y in (cw / 2, Wd - cw / 2):
            plan.box(plan.unique("lamp"), (x - 0.6, y - 0.15), (x + 0.6, y + 0.15), h - 0.03, h, "lamp")
    # The short straights too (scenes 0.3.0: with light that falls off, a straight without lamps is dark)
    for y in np.arange(cw + 1.5, Wd - cw - 0.5, spacing):
        for x in (cw / 2, L - cw / 2):
            plan.box(plan.unique("lamp"), (x - 0.15, y - 0.6), (x + 0.15, y + 0.6), h - 0.03, h, "lamp")
    standard_lights(plan, rng, brightness=1.0)
    plan.headlight_ambient = float(rng.uniform(0.35, 0.45))
    plan.headlight_diffuse = float(rng.uniform(0.3, 0.4))
    return plan
