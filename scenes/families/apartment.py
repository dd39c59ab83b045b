"""`apartment`: a flat of 4-9 rooms split by binary space partition, doors between them, furniture.

Every split wall gets one door, so the partition tree makes every room reachable; later walls keep
clear of earlier doors so no wall ends inside a doorway.
"""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, MIN_PASSAGE_M, Plan, wall_with_doors
from .common import add_flat_material, add_texture_material, add_tinted_material, decorate_walls, paint_colour
from .common import poster_pool, standard_lights, window
from .rooms import Blocker, ceiling_fixtures, door_keepouts, floor_patch, furnish_room, make_palette, skirting

MIN_ROOM_M = 3.0
# Wall finishes of a room (by draw; shares of wall area are printed by scripts/scene_features.py):
# painted plaster in most rooms, as in most flats; wallpaper in some; an exposed-brick room rarely.
FINISH_P = {"paint": 0.75, "wallpaper": 0.18, "brick": 0.07}
LIGHT_LEVEL = (0.62, 1.0)  # a room's brightness relative to the brightest: halls dim, sunny rooms bright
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
    plan.textures["paint"] = tx.paint(trng, density)
    add_tinted_material(plan, "paint", "paint", (0.93, 0.93, 0.91), 3.0, "paint")
    add_texture_material(plan, "floor", tx.wood_planks(trng, density), tile_m=1.6)
    # Ceilings face away from the (downward) lights: a little emission stands in for the light they
    # get back from the floor and walls, so they read white rather than grey.
    add_texture_material(plan, "ceiling", tx.paint(trng, 0.5 * density), tile_m=3.0, emission=0.3)
    add_texture_material(plan, "tiles", tx.tiles(trng, density), tile_m=1.2)
    add_texture_material(plan, "carpet", tx.carpet(trng, density), tile_m=2.0)
    add_texture_material(plan, "rug", tx.carpet(trng, density, motif=True), tile_m=1.2)
    add_texture_material(plan, "brick", tx.brick(trng, density), tile_m=0.6)
    add_texture_material(plan, "window", tx.window_view(trng), uniform=False, emission=1.0)
    pal = make_palette(plan, trng, density)
    posters = poster_pool(plan, trng, int(rng.integers(4, 8)), landscapes=0.5)
    add_flat_material(plan, "lamp", (1.0, 0.97, 0.9), emission=0.8)
    add_flat_material(plan, "casing", (0.92, 0.92, 0.9))
    finishes: list[tuple[str, float]] = []

    def new_finish() -> tuple[str, float]:
        """A room's wall material and light level, drawn from the texture stream (appearance only)."""
        k, level = len(finishes), float(trng.uniform(*LIGHT_LEVEL))
        kind = str(trng.choice(list(FINISH_P), p=list(FINISH_P.values())))
        if kind == "paint":
            name = add_tinted_material(plan, f"wall{k}", "paint", paint_colour(trng) * level, 3.0, "paint")
        elif kind == "wallpaper":
            add_texture_material(plan, f"wallpaper{k}", tx.wallpaper(trng, density), tile_m=0.8)
            name = add_tinted_material(plan, f"wall{k}", f"wallpaper{k}", (level,) * 3, 0.8, "wallpaper")
        else:
            name = add_tinted_material(plan, f"wall{k}", "brick", (level,) * 3, 0.6, "brick")
        finishes.append((name, level))
        return finishes[-1]

    # Outer shell, outside the interior rectangle.
    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (W + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, D), (W + OUTER_T, D + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, D)), ("outer_e", (W, 0.0), (W + OUTER_T, D))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, "paint")

    regions, rooms, doors = [((0.0, 0.0, W, D), new_finish())], [], []
    k = 0
    while regions:
        r, fin = regions.pop(0)
        area = (r[2] - r[0]) * (r[3] - r[1])
        cut = _split(rng, r, doors, WALL_T) if area > rng.uniform(12.0, 22.0) else None
        if cut is None:
            rooms.append((r, fin))
            continue
        # One side keeps the region's finish half the time (an open-plan flat painted alike).
        fin_lo = fin if trng.random() < 0.5 else new_finish()
        fin_hi = new_finish()
        axis, c = cut
        x0, y0, x1, y1 = r
        lo, hi = (y0, y1) if axis == "v" else (x0, x1)
        dw = float(rng.uniform(MIN_PASSAGE_M + 0.1, 1.4))
        dc = float(rng.uniform(lo + 0.35 + dw / 2, hi - 0.35 - dw / 2))
        a, b = ((c, y0), (c, y1)) if axis == "v" else ((x0, c), (x1, c))
        wall_with_doors(plan, f"wall{k}", a, b, WALL_T, (fin_lo[0], fin_hi[0]), [(dc - lo, dw)], frame_material="casing")
        doors.append((axis, c, dc, dw))
        k += 1
        if axis == "v":
            regions += [((x0, y0, c, y1), fin_lo), ((c, y0, x1, y1), fin_hi)]
        else:
            regions += [((x0, y0, x1, c), fin_lo), ((x0, c, x1, y1), fin_hi)]

    keep = door_keepouts(doors)
    blocker = Blocker(plan)
    # Rooms shrink by half an interior wall on every side that is not the outer shell.
    inner = [(x0 + (WALL_T / 2 if x0 > 0 else 0), y0 + (WALL_T / 2 if y0 > 0 else 0),
              x1 - (WALL_T / 2 if x1 < W else 0), y1 - (WALL_T / 2 if y1 < D else 0)) for (x0, y0, x1, y1), _ in rooms]
    order = np.argsort([-(r[2] - r[0]) * (r[3] - r[1]) for r in inner])
    for rank, i in enumerate(order):
        room = inner[i]
        level = rooms[i][1][1]
        area = (room[2] - room[0]) * (room[3] - room[1])
        if rank == 0:
            kinds, table, cover = ["sofa", "tv_stand", "bookshelf", "plant", "cabinet"], area > 14.0, "rug"
        elif area < 9.0:
            kinds, table, cover = ["cabinet", "counter", "plant"], False, "tiles"
        elif rank == 1:
            kinds, table, cover = ["counter", "cabinet", "plant"], area > 12.0, "tiles"
        else:
            kinds, table, cover = ["bed", "wardrobe", "desk", "bookshelf"], False, "carpet"
        lit = add_tinted_material(plan, f"{cover}_room{rank}", cover, (level,) * 3, plan.materials[cover].tile_m)
        if cover == "rug":
            floor_patch(plan, room, lit, inset=min(room[2] - room[0], room[3] - room[1]) * 0.25)
        else:
            floor_patch(plan, room, lit)
        windows = _windows(plan, rng, room, W, D)  # layout stream: sills are obstacles, windows keep furniture off
        skirting(plan, room, "casing" if trng.random() < 0.6 else "dark", keep)
        ceiling_fixtures(plan, rng, room, "lamp", "light" if rng.random() < 0.5 else "wood")
        furnish_room(plan, rng, room, kinds, pal, keep + windows, blocker, table)
        decorate_walls(plan, drng, room, posters, density, keep + windows, per_m=0.3, frame="dark")

    # The outer shell is one material: line each room's outer faces with its own finish (a 5 mm
    # coat, flat wall decor like posters) so the room's colour and light level hold on all four walls.
    for i, room in enumerate(inner):
        _line_outer_faces(plan, room, rooms[i][1][0], W, D)
    standard_lights(plan, rng, brightness=1.0)
    plan.headlight_ambient = float(rng.uniform(0.42, 0.52))
    plan.headlight_diffuse = float(rng.uniform(0.35, 0.45))
    return plan


def _windows(plan: Plan, rng, room, W: float, D: float) -> list:
    """Windows on the room's outer walls (75 % of them), 1.0-1.8 m wide, sill at 0.9 m. Returns their
    floor keep-outs (0.35 m deep), so tall furniture does not stand in front of them."""
    x0, y0, x1, y1 = room
    keep = []
    h = plan.wall_height_m
    for on_shell, fixed, normal, (a, b) in ((y0 <= 0.0, (None, 0.0), (0, 1), (x0, x1)), (y1 >= D, (None, D), (0, -1), (x0, x1)),
                                            (x0 <= 0.0, (0.0, None), (1, 0), (y0, y1)), (x1 >= W, (W, None), (-1, 0), (y0, y1))):
        if not on_shell or rng.random() > 0.75 or b - a < 1.8:
            continue
        w = float(rng.uniform(1.0, min(1.8, b - a - 0.8)))
        c = float(rng.uniform(a + 0.4 + w / 2, b - 0.4 - w / 2))
        xy = (fixed[0], c) if fixed[0] is not None else (c, fixed[1])
        window(plan, rng, xy, normal, w, 0.9, min(2.2, h - 0.3), "window", "casing")
        if normal[0]:
            keep.append((min(xy[0], xy[0] + normal[0] * 0.35), c - w / 2, max(xy[0], xy[0] + normal[0] * 0.35), c + w / 2))
        else:
            keep.append((c - w / 2, min(xy[1], xy[1] + normal[1] * 0.35), c + w / 2, max(xy[1], xy[1] + normal[1] * 0.35)))
    return keep


def _line_outer_faces(plan: Plan, room, material: str, W: float, D: float) -> None:
    """A 5 mm coat of `material` on the room's faces of the outer shell (decor: not in the free map)."""
    from ..layout import Solid

    from ..layout import EPS_M

    # Short of the room's corners and the ceiling by EPS_M: no face coplanar with a wall's or the ceiling's.
    x0, y0, x1, y1 = room[0] + EPS_M, room[1] + EPS_M, room[2] - EPS_M, room[3] - EPS_M
    h, t = plan.wall_height_m - EPS_M, 0.0025
    for on_shell, c, half in ((y0 <= EPS_M, ((x0 + x1) / 2, t, h / 2), ((x1 - x0) / 2, t, h / 2)),
                              (y1 >= D - EPS_M, ((x0 + x1) / 2, D - t, h / 2), ((x1 - x0) / 2, t, h / 2)),
                              (x0 <= EPS_M, (t, (y0 + y1) / 2, h / 2), (t, (y1 - y0) / 2, h / 2)),
                              (x1 >= W - EPS_M, (W - t, (y0 + y1) / 2, h / 2), (t, (y1 - y0) / 2, h / 2))):
        if on_shell:
            plan.add(Solid(plan.unique("coat"), c, half, material, face="xyz"[int(np.argmin(half))], decor=True))
