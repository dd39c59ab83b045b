"""`apartment`: a flat of 4-9 rooms split by binary space partition, doors between them, furniture.

Every split wall gets one door, so the partition tree makes every room reachable; later walls keep
clear of earlier doors so no wall ends inside a doorway.
"""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, MIN_PASSAGE_M, Plan, wall_with_doors
from .common import add_texture_material, decorate_walls, poster_pool, standard_lights
from .common import add_flat_material
from .rooms import Blocker, ceiling_fixtures, door_keepouts, floor_patch, furnish_room, make_palette, skirting

MIN_ROOM_M = 3.0
WALL_T = 0.1
OUTER_T = 0.2


def _split(rng, region, doors, wall_t):
    """Try to split region with a wall; returns (axis 'v'|'h', coordinate) or None."""
    x0, y0, x1, y1 = region
    w, h = x1 - x0, y1 - y0
    options = []
    if w >= 2 * MIN_ROOM_M + wall_t:
        options.append("v")
    if h >= 2 * MIN_ROOM_M + wall_t:
        options.append("h")
    if not options:
        return None
    # Prefer cutting the long side, as architects do, but not always.
    axis = max(options, key=lambda a: (w if a == "v" else h) * rng.uniform(0.7, 1.3))
    lo, hi = (x0, x1) if axis == "v" else (y0, y1)
    for _ in range(20):
        c = rng.uniform(lo + MIN_ROOM_M, hi - MIN_ROOM_M)
        # A new wall must not end in an existing doorway on the walls it meets.
        bad = False
        for orient, line, dc, dw in doors:
            if axis == "v" and orient == "h" and (abs(line - y0) < 0.2 or abs(line - y1) < 0.2) and abs(dc - c) < dw / 2 + wall_t + 0.3:
                bad = True
            if axis == "h" and orient == "v" and (abs(line - x0) < 0.2 or abs(line - x1) < 0.2) and abs(dc - c) < dw / 2 + wall_t + 0.3:
                bad = True
        if not bad:
            return axis, float(c)
    return None


def generate(streams: Streams, seed: int, density: float) -> Plan:
    rng, trng, drng = streams.layout, streams.texture, streams.decor
    W, D = float(rng.uniform(10.0, 14.0)), float(rng.uniform(8.0, 11.0))
    plan = Plan("apartment", seed, (0.0, 0.0, W, D), wall_height_m=float(rng.uniform(2.5, 2.8)))
    plasters = [add_texture_material(plan, f"plaster{k}", tx.plaster(trng, density), tile_m=1.5) for k in range(3)]
    add_texture_material(plan, "floor", tx.wood_planks(trng, density), tile_m=1.6)
    add_texture_material(plan, "ceiling", tx.plaster(trng, 0.6 * density, base=np.array([0.93, 0.93, 0.92])), tile_m=1.5)
    add_texture_material(plan, "tiles", tx.tiles(trng, density), tile_m=1.2)
    add_texture_material(plan, "carpet", tx.carpet(trng, density), tile_m=2.0)
    add_texture_material(plan, "rug", tx.carpet(trng, density), tile_m=1.2)
    pal = make_palette(plan, trng, density)
    posters = poster_pool(plan, trng, int(rng.integers(4, 8)))
    add_flat_material(plan, "lamp", (1.0, 0.97, 0.9), emission=0.8)

    # Outer shell, outside the interior rectangle.
    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (W + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, D), (W + OUTER_T, D + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, D)), ("outer_e", (W, 0.0), (W + OUTER_T, D))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, plasters[0])

    regions, rooms, doors = [(0.0, 0.0, W, D)], [], []
    k = 0
    while regions:
        r = regions.pop(0)
        area = (r[2] - r[0]) * (r[3] - r[1])
        cut = _split(rng, r, doors, WALL_T) if area > rng.uniform(12.0, 22.0) else None
        if cut is None:
            rooms.append(r)
            continue
        axis, c = cut
        x0, y0, x1, y1 = r
        lo, hi = (y0, y1) if axis == "v" else (x0, x1)
        dw = float(rng.uniform(MIN_PASSAGE_M + 0.1, 1.4))
        dc = float(rng.uniform(lo + 0.35 + dw / 2, hi - 0.35 - dw / 2))
        a, b = ((c, y0), (c, y1)) if axis == "v" else ((x0, c), (x1, c))
        wall_with_doors(plan, f"wall{k}", a, b, WALL_T, plasters[int(rng.integers(len(plasters)))], [(dc - lo, dw)])
        doors.append((axis, c, dc, dw))
        k += 1
        if axis == "v":
            regions += [(x0, y0, c, y1), (c, y0, x1, y1)]
        else:
            regions += [(x0, y0, x1, c), (x0, c, x1, y1)]

    keep = door_keepouts(doors)
    blocker = Blocker(plan)
    # Rooms shrink by half an interior wall on every side that is not the outer shell.
    inner = [(x0 + (WALL_T / 2 if x0 > 0 else 0), y0 + (WALL_T / 2 if y0 > 0 else 0),
              x1 - (WALL_T / 2 if x1 < W else 0), y1 - (WALL_T / 2 if y1 < D else 0)) for x0, y0, x1, y1 in rooms]
    order = np.argsort([-(r[2] - r[0]) * (r[3] - r[1]) for r in inner])
    for rank, i in enumerate(order):
        room = inner[i]
        area = (room[2] - room[0]) * (room[3] - room[1])
        if rank == 0:
            kinds, table, cover = ["sofa", "tv_stand", "bookshelf", "plant", "cabinet"], area > 14.0, "rug"
        elif area < 9.0:
            kinds, table, cover = ["cabinet", "counter", "plant"], False, "tiles"
        elif rank == 1:
            kinds, table, cover = ["counter", "cabinet", "plant"], area > 12.0, "tiles"
        else:
            kinds, table, cover = ["bed", "wardrobe", "desk", "bookshelf"], False, "carpet"
        if cover == "rug":
            floor_patch(plan, room, "rug", inset=min(room[2] - room[0], room[3] - room[1]) * 0.25)
        else:
            floor_patch(plan, room, cover)
        skirting(plan, room, "dark", keep)
        ceiling_fixtures(plan, rng, room, "lamp", "light" if rng.random() < 0.5 else "wood")
        furnish_room(plan, rng, room, kinds, pal, keep, blocker, table)
        decorate_walls(plan, drng, room, posters, density, keep, per_m=0.45)

    standard_lights(plan, rng, brightness=1.0)
    plan.headlight_ambient = float(rng.uniform(0.42, 0.52))
    plan.headlight_diffuse = float(rng.uniform(0.35, 0.45))
    return plan
