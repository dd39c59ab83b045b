"""`office`: a floor with a corridor, a row of closed offices and meeting rooms off it (doors), and an
open-plan area of cubicle clusters separated by aisles at least 1.4 m wide."""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import Streams, MIN_PASSAGE_M, Plan, wall_with_doors
from .common import add_flat_material, add_texture_material, add_tinted_material, ceiling_clutter, decorate_walls
from .common import paint_colour, poster_pool, standard_lights, window
from .furniture import add_item
from .rooms import Blocker, ceiling_fixtures, connected, door_keepouts, furnish_room, make_palette, skirting

OUTER_T, WALL_T = 0.2, 0.1
POD_W, POD_D, PARTITION_H = 2.0, 1.8, 1.3
AISLE_MIN = 1.4
# Light levels (relative brightness) by space: the inner corridor has no windows and fewer lamps.
LEVEL_CORRIDOR, LEVEL_ROOM, LEVEL_OPEN = (0.6, 0.75), (0.85, 1.0), (0.9, 1.0)


def _cubicles(plan: Plan, rng: np.random.Generator, area, pal, partition: str, posters: list[str]) -> None:
    """Clusters of cubicle pods in back-to-back rows filling `area`, aisles between them."""
    x0, y0, x1, y1 = area
    margin = 1.4
    aisle = float(rng.uniform(AISLE_MIN, 1.9))
    block_d = 2 * POD_D
    nb = int((y1 - y0 - 2 * margin + aisle) // (block_d + aisle))
    per_cluster = int(rng.integers(2, 5))
    cross = float(rng.uniform(1.5, 2.2))
    cluster_w = per_cluster * POD_W
    nc = int((x1 - x0 - 2 * margin + cross) // (cluster_w + cross))
    if nb < 1 or nc < 1:
        return
    used_y = nb * block_d + (nb - 1) * aisle
    by0 = y0 + (y1 - y0 - used_y) / 2
    used_x = nc * cluster_w + (nc - 1) * cross
    bx0 = x0 + (x1 - x0 - used_x) / 2
    t = 0.05
    for b in range(nb):
        yb = by0 + b * (block_d + aisle)
        ymid = yb + POD_D
        for c in range(nc):
            xc = bx0 + c * (cluster_w + cross)
            plan.box(plan.unique("partition"), (xc, ymid - t / 2), (xc + cluster_w, ymid + t / 2), 0.0, PARTITION_H, partition)
            for k in range(per_cluster + 1):
                xs = xc + k * POD_W
                plan.box(plan.unique("partition"), (xs - t / 2, ymid - 1.2), (xs + t / 2, ymid + 1.2), 0.0, PARTITION_H, partition)
            # A sign on the cluster's end: the same few signs recur across the floor.
            plan.box(plan.unique("sign"), (xc - 0.04, ymid - 0.3), (xc - 0.03, ymid + 0.3), 0.7, 1.25, posters[int(rng.integers(len(posters)))])
            for k in range(per_cluster):
                px = xc + k * POD_W
                for side in (-1, 1):
                    if rng.random() < 0.1:
                        continue  # an empty desk space
                    w = POD_W - 0.3
                    if side < 0:
                        rect = (px + 0.15, ymid - t / 2 - 1.25, px + 0.15 + w, ymid - t / 2 - 0.01)
                        facing = (0, -1)
                    else:
                        rect = (px + 0.15, ymid + t / 2 + 0.01, px + 0.15 + w, ymid + t / 2 + 1.25)
                        facing = (0, 1)
                    add_item(plan, rng, "desk", rect, facing, pal)
                    if rng.random() < 0.5:  # a pinned sheet or calendar on the partition
                        u = rng.uniform(px + 0.3, px + POD_W - 0.6)
                        yy = ymid + side * (t / 2 + 0.005)
                        plan.box(plan.unique("pinup"), (u, yy - 0.004), (u + 0.3, yy + 0.004), 0.85, 1.25, posters[int(rng.integers(len(posters)))])


def generate(streams: Streams, seed: int, density: float) -> Plan:
    rng, trng, drng = streams.layout, streams.texture, streams.decor
    W, D = float(rng.uniform(16.0, 24.0)), float(rng.uniform(13.0, 17.0))
    plan = Plan("office", seed, (0.0, 0.0, W, D), wall_height_m=float(rng.uniform(2.7, 3.0)))
    # Offices are painted, nearly all of them white or grey; meeting rooms sometimes get a colour.
    plan.textures["plaster0"] = tx.paint(trng, density)
    white = paint_colour(trng, white_share=1.0)
    walls = [add_tinted_material(plan, "plaster0", "plaster0", white, 3.0, "paint"),
             add_tinted_material(plan, "plaster1", "plaster0", white * float(trng.uniform(*LEVEL_CORRIDOR)), 3.0, "paint")]
    open_wall = add_tinted_material(plan, "plaster_open", "plaster0", white * float(trng.uniform(*LEVEL_OPEN)), 3.0, "paint")
    # Contract carpet: greys and dull blues, greens and browns.
    add_texture_material(plan, "floor", tx.carpet(trng, density, sat=(0.03, 0.3), val=(0.3, 0.55)), tile_m=2.0)
    add_texture_material(plan, "ceiling", tx.ceiling_tiles(trng, density), tile_m=1.2, emission=0.25)
    add_texture_material(plan, "partition", tx.fabric(trng, density, 256), tile_m=0.6)
    add_texture_material(plan, "roomfloor", tx.carpet(trng, density, sat=(0.03, 0.3), val=(0.3, 0.55)), tile_m=2.0)
    add_texture_material(plan, "window", tx.window_view(trng), uniform=False, emission=1.0)
    add_flat_material(plan, "casing", (0.8, 0.8, 0.8))
    add_flat_material(plan, "lamp", (1.0, 1.0, 0.97), emission=0.8)
    pal = make_palette(plan, trng, density)
    posters = poster_pool(plan, trng, int(rng.integers(3, 6)), landscapes=0.4)
    room_walls = []
    for k in range(12):  # one material per possible room (at most 8 fit), drawn up front
        colour = paint_colour(trng, white_share=0.75) * float(trng.uniform(*LEVEL_ROOM))
        room_walls.append(add_tinted_material(plan, f"plaster_room{k}", "plaster0", colour, 3.0, "paint"))

    for name, a, b in (("outer_s", (-OUTER_T, -OUTER_T), (W + OUTER_T, 0.0)), ("outer_n", (-OUTER_T, D), (W + OUTER_T, D + OUTER_T)),
                       ("outer_w", (-OUTER_T, 0.0), (0.0, D)), ("outer_e", (W, 0.0), (W + OUTER_T, D))):
        plan.box(name, a, b, 0.0, plan.wall_height_m, walls[0])

    room_depth = float(rng.uniform(3.5, 4.8))
    cw = float(rng.uniform(1.8, 2.4))
    y_rooms = D - room_depth  # wall line between corridor and rooms
    y_open = y_rooms - cw  # line between corridor and open plan (wide openings, no doors)

    # Rooms along the north: widths 3-4.5 m, one door each onto the corridor.
    xs = [0.0]
    while W - xs[-1] > 7.5:
        xs.append(xs[-1] + float(rng.uniform(3.0, 4.5)))
    xs.append(W)
    doors, door_specs = [], []
    for i, (a, b) in enumerate(zip(xs[:-1], xs[1:])):
        dw = float(rng.uniform(MIN_PASSAGE_M + 0.1, 1.4))
        lo = a + (WALL_T if i else 0.0) + 0.3 + dw / 2
        hi = b - WALL_T - 0.3 - dw / 2
        dc = float(rng.uniform(lo, hi))
        door_specs.append((dc, dw))
        doors.append(("h", y_rooms, dc, dw))
    # Walls are two-sided: the corridor's side dim, each room's side in the room's own paint.
    n_rooms = len(xs) - 1
    if n_rooms > len(room_walls):
        raise RuntimeError(f"office seed {seed}: {n_rooms} rooms but {len(room_walls)} room materials (a generator bug)")
    for i, ((a, b), (dc, dw)) in enumerate(zip(zip(xs[:-1], xs[1:]), door_specs)):
        wall_with_doors(plan, f"corridor_n{i}", (a, y_rooms), (b, y_rooms), WALL_T, (walls[1], room_walls[i]), [(dc - a, dw)],
                        frame_material="casing")
    for i, x in enumerate(xs[1:-1]):
        wall_with_doors(plan, f"office_wall{i}", (x, y_rooms), (x, D), WALL_T, (room_walls[i], room_walls[i + 1]))
    # The open plan opens onto the corridor through 2-3 wide gaps.
    n_gap = int(rng.integers(2, 4))
    gaps = [((k + 0.5) * W / n_gap, float(rng.uniform(1.8, 2.6))) for k in range(n_gap)]
    wall_with_doors(plan, "corridor_s", (0.0, y_open), (W, y_open), WALL_T, (open_wall, walls[1]), gaps)
    doors += [("h", y_open, c, w) for c, w in gaps]

    keep = door_keepouts(doors)
    _cubicles(plan, rng, (0.0, 0.0, W, y_open - WALL_T / 2), pal, "partition", posters)
    blocker = Blocker(plan)
    for i, (a, b) in enumerate(zip(xs[:-1], xs[1:])):
        room = (a + (WALL_T / 2 if i else 0.0), y_rooms + WALL_T / 2, b - (WALL_T / 2 if b < W else 0.0), D)
        plan.box(plan.unique("floorcover"), room[:2], room[2:], 0.0, 0.004, "roomfloor")
        if rng.random() < 0.35:
            kinds, table = ["cabinet", "bookshelf", "plant"], True  # meeting room
        else:
            kinds, table = ["desk", "desk", "bookshelf", "cabinet", "plant"], False
        wins = []
        if room[2] - room[0] > 2.2:  # a window in the outer wall of every room
            ww = float(rng.uniform(1.2, min(2.4, room[2] - room[0] - 0.8)))  # layout: the sill is an obstacle
            wc = float(rng.uniform(room[0] + 0.4 + ww / 2, room[2] - 0.4 - ww / 2))
            window(plan, rng, (wc, D), (0, -1), ww, 0.9, min(2.3, plan.wall_height_m - 0.3), "window", "casing")
            wins.append((wc - ww / 2, D - 0.35, wc + ww / 2, D))
        furnish_room(plan, rng, room, kinds, pal, keep + wins, blocker, table)
        skirting(plan, room, "dark", keep)
        ceiling_fixtures(plan, rng, room, "lamp", "light")
        decorate_walls(plan, drng, room, posters, density, keep + wins, per_m=0.3, frame="dark")
    corridor = (0.0, y_open + WALL_T / 2, W, y_rooms - WALL_T / 2)
    decorate_walls(plan, drng, corridor, posters, density, keep, per_m=0.3)
    ceiling_fixtures(plan, rng, corridor, "lamp", "light")
    # Light panels over the open plan, in the grid of the ceiling tiles.
    for x in np.arange(1.8, W - 1.0, 3.6):
        for y in np.arange(1.8, y_open - 0.8, 3.6):
            plan.box(plan.unique("panel"), (x - 0.3, y - 0.6), (x + 0.3, y + 0.6), plan.wall_height_m - 0.02, plan.wall_height_m, "lamp")
    # A ribbon of windows along the open plan's outer wall (south), 1.8 m wide every 3 m.
    wins = []
    for x in np.arange(1.2, W - 2.5, 3.0):
        window(plan, rng, (x + 0.9, 0.0), (0, 1), 1.8, 0.9, min(2.3, plan.wall_height_m - 0.3), "window", "casing")
        wins.append((x, 0.0, x + 1.8, 0.35))
    decorate_walls(plan, drng, (0.0, 0.0, W, y_open - WALL_T / 2), posters, density, keep + wins, per_m=0.2, frame="dark")
    ceiling_clutter(plan, rng, (0.0, 0.0, W, D), 0.35, "light", "metal")  # white diffuser frames, grey slots
    standard_lights(plan, rng, brightness=1.05)
    plan.headlight_ambient = float(rng.uniform(0.42, 0.52))
    plan.headlight_diffuse = float(rng.uniform(0.35, 0.45))
    if not connected(Blocker(plan).map.free, 0.05):
        raise RuntimeError(f"office seed {seed}: generated layout is not connected (a generator bug)")
    return plan
