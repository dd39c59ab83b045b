"""Pieces every family uses: the material palette, wall decor (posters), lights, furniture placement."""

from __future__ import annotations

import numpy as np

from .. import textures as tx
from ..layout import EPS_M, Light, MaterialDef, Plan, Solid

Rect = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax


def add_texture_material(plan: Plan, name: str, img: np.ndarray, tile_m: float = 1.0, uniform: bool = True,
                         rgba=(1.0, 1.0, 1.0, 1.0), emission: float = 0.0, finish: str = "") -> str:
    plan.textures[name] = img
    plan.materials[name] = MaterialDef(texture=name, rgba=tuple(rgba), uniform=uniform, tile_m=tile_m, emission=emission,
                                       finish=finish)
    return name


def add_flat_material(plan: Plan, name: str, rgb, emission: float = 0.0) -> str:
    plan.materials[name] = MaterialDef(texture=None, rgba=(float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0), emission=emission)
    return name


def poster_pool(plan: Plan, rng: np.random.Generator, n: int, landscapes: float = 0.0) -> list[str]:
    """n poster materials; hung many times each, so the scene repeats them (aliasing on purpose).
    A fraction `landscapes` of them are framed landscape prints instead of graphic posters; their
    material names start with "print" (decorate_walls hangs those in a frame)."""
    names = []
    for k in range(n):
        if rng.random() < landscapes:
            names.append(add_texture_material(plan, f"print{k}", tx.landscape(rng), uniform=False))
        else:
            names.append(add_texture_material(plan, f"poster{k}", tx.poster(rng), uniform=False))
    return names


def add_tinted_material(plan: Plan, name: str, texture: str, rgb, tile_m: float, finish: str = "",
                        specular: float = 0.1) -> str:
    """A material over an existing texture of the plan, multiplied by rgb (colour x light level)."""
    if texture not in plan.textures:
        raise ValueError(f"material {name}: texture {texture} is not in the plan")
    plan.materials[name] = MaterialDef(texture=texture, rgba=(float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0),
                                       tile_m=tile_m, finish=finish, specular=specular)
    return name


def paint_colour(rng: np.random.Generator, white_share: float = 0.8) -> np.ndarray:
    """A wall paint colour: mostly whites and off-whites, otherwise a pale colour (RGB 0-1)."""
    if rng.random() < white_share:
        return tx.random_color(rng, hue_range=(0.05, 0.17), sat=(0.0, 0.08), val=(0.88, 0.98))
    return tx.random_color(rng, sat=(0.06, 0.22), val=(0.75, 0.92))


def window(plan: Plan, rng: np.random.Generator, wall_xy: tuple[float, float], normal: tuple[int, int],
           width: float, z0: float, z1: float, material: str, sill: str) -> None:
    """A bright window on a wall face (a flat emissive panel showing the view, decor like a poster) with
    a sill under it. The brightest thing in a room: the camera's auto-exposure reacts to it."""
    hang_on_wall(plan, rng, "window", wall_xy, normal, (width, z1 - z0), (z0 + z1) / 2, material)
    nx, ny = normal
    x, y = wall_xy
    if nx:
        a, b = (x, y - width / 2 - 0.05), (x + nx * 0.06, y + width / 2 + 0.05)
    else:
        a, b = (x - width / 2 - 0.05, y), (x + width / 2 + 0.05, y + ny * 0.06)
    plan.box(plan.unique("sill"), a, b, z0 - 0.04, z0 - EPS_M, sill)  # off the window's bottom face


def overlaps(a: Rect, b: Rect, margin: float = 0.0) -> bool:
    return a[0] < b[2] + margin and b[0] < a[2] + margin and a[1] < b[3] + margin and b[1] < a[3] + margin


def hang_on_wall(plan: Plan, rng: np.random.Generator, stem: str, wall_xy: tuple[float, float], normal: tuple[int, int],
                 size_wh: tuple[float, float], z_center: float, material: str, decor: bool = True) -> None:
    """A thin panel (poster, board, frame) on a wall face. wall_xy: point on the wall face; normal:
    the axis direction pointing into the room ((1,0), (-1,0), (0,1), (0,-1))."""
    w, h = size_wh
    t = 0.01
    nx, ny = normal
    cx = wall_xy[0] + nx * t
    cy = wall_xy[1] + ny * t
    half = (t, w / 2, h / 2) if nx else (w / 2, t, h / 2)
    plan.add(Solid(plan.unique(stem), (cx, cy, z_center), half, material, decor=decor))


def framed(plan: Plan, rng: np.random.Generator, wall_xy, normal, size_wh, z_center: float, material: str,
           frame: str) -> None:
    """A picture in a 3 cm frame: the frame a flat panel behind it, 5 mm shallower than the picture."""
    w, h = size_wh
    nx, ny = normal
    t = 0.0075
    half = (t, w / 2 + 0.03, h / 2 + 0.03) if nx else (w / 2 + 0.03, t, h / 2 + 0.03)
    c = (wall_xy[0] + nx * t, wall_xy[1] + ny * t, z_center)
    plan.add(Solid(plan.unique("poster_frame"), c, half, frame, decor=True))
    hang_on_wall(plan, rng, "poster", wall_xy, normal, (w, h), z_center, material)


def decorate_walls(plan: Plan, rng: np.random.Generator, room: Rect, posters: list[str], density: float,
                   keepout: list[Rect], per_m: float = 0.35, z_range=(1.2, 1.8), frame: str | None = None) -> None:
    """Posters along a room's four wall faces, about per_m * density per metre of wall, away from doors.

    The posters come from a shared pool, so the same print hangs in several rooms. Landscape prints
    (pool names "print*") hang in a frame of material `frame` when one is given."""
    if not posters or density <= 0:
        return
    x0, y0, x1, y1 = room
    faces = [((x0, None), (1, 0), (y0, y1)), ((x1, None), (-1, 0), (y0, y1)),
             ((None, y0), (0, 1), (x0, x1)), ((None, y1), (0, -1), (x0, x1))]
    for fixed, normal, (a, b) in faces:
        length = b - a
        n = int(rng.poisson(per_m * density * length))
        placed: list[tuple[float, float]] = []
        for _ in range(n):
            w = rng.uniform(0.4, 0.9)
            h = w * rng.uniform(1.1, 1.5)
            if length < w + 0.4:
                break
            c = rng.uniform(a + 0.2 + w / 2, b - 0.2 - w / 2)
            if any(abs(c - pc) < (w + pw) / 2 + 0.1 for pc, pw in placed):
                continue
            px, py = (fixed[0], c) if fixed[0] is not None else (c, fixed[1])
            foot = (px - w / 2, py - w / 2, px + w / 2, py + w / 2)
            if any(overlaps(foot, k) for k in keepout):
                continue
            zc = float(np.clip(rng.uniform(*z_range), h / 2 + 0.9, plan.wall_height_m - h / 2 - 0.05))
            design = posters[int(rng.integers(len(posters)))]
            if design.startswith("print") and frame is not None:
                framed(plan, rng, (px, py), normal, (w, w * 0.8), zc, design, frame)
            else:
                hang_on_wall(plan, rng, "poster", (px, py), normal, (w, h), zc, design)
            placed.append((c, w))


def ceiling_lights(plan: Plan, rng: np.random.Generator, area: Rect, spacing: float, material: str) -> None:
    """Bright panels on the ceiling: light fixtures are what a camera tilting up sees as corners."""
    x0, y0, x1, y1 = area
    nx = max(1, int((x1 - x0) // spacing))
    ny = max(1, int((y1 - y0) // spacing))
    z = plan.wall_height_m - 0.02
    for i in range(nx):
        for j in range(ny):
            cx = x0 + (i + 0.5) * (x1 - x0) / nx
            cy = y0 + (j + 0.5) * (y1 - y0) / ny
            plan.add(Solid(plan.unique("lamp"), (cx, cy, z), (0.3, 0.3, 0.02), material))


def standard_lights(plan: Plan, rng: np.random.Generator, brightness: float = 1.0) -> None:
    """Seeded, shadowless lighting: two directional lights from above at random angles and tints,
    plus the headlight the plan already sets. Intensities vary by seed (+-20 %)."""
    xmin, ymin, xmax, ymax = plan.interior
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    for _ in range(2):
        az = rng.uniform(0, 2 * np.pi)
        # Fairly low: steep light leaves walls dark, and walls carry most of the texture.
        el = rng.uniform(np.deg2rad(25), np.deg2rad(50))
        d = (float(np.cos(az) * np.cos(el)), float(np.sin(az) * np.cos(el)), float(-np.sin(el)))
        warm = rng.uniform(-0.06, 0.06)
        lvl = brightness * rng.uniform(0.30, 0.42)
        plan.lights.append(Light((cx, cy, plan.wall_height_m), d, (lvl * (1 + warm), lvl, lvl * (1 - warm))))



def ceiling_clutter(plan: Plan, rng: np.random.Generator, area: Rect, per_m2: float, dark: str, light: str) -> None:
    """Air vents, sprinkler heads and detectors on a suspended ceiling, about per_m2 items per m^2
    (aligned to 0.6 m tiles): what the top of a head camera's image sees in offices."""
    x0, y0, x1, y1 = area
    h = plan.wall_height_m
    n = int(rng.poisson(per_m2 * (x1 - x0) * (y1 - y0)))
    for _ in range(n):
        cx = x0 + 0.3 + 0.6 * int(rng.integers(0, max(1, int((x1 - x0 - 0.3) / 0.6))))
        cy = y0 + 0.3 + 0.6 * int(rng.integers(0, max(1, int((y1 - y0 - 0.3) / 0.6))))
        kind = rng.random()
        if kind < 0.4:  # a square diffuser: dark frame, light core
            plan.box(plan.unique("vent"), (cx - 0.28, cy - 0.28), (cx + 0.28, cy + 0.28), h - 0.02, h, dark)
            plan.box(plan.unique("vent_core"), (cx - 0.16, cy - 0.16), (cx + 0.16, cy + 0.16), h - 0.035, h - 0.02, light)
        else:  # sprinkler head or detector
            r = 0.03 if kind < 0.8 else 0.06
            plan.box(plan.unique("sprinkler"), (cx - r, cy - r), (cx + r, cy + r), h - 0.05, h, dark)
