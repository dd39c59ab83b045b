"""A scene as plain data before it becomes MuJoCo: boxes, cylinders, lights and materials.

Family generators (scenes/families/) fill a `Plan`; scenes/build.py turns the same Plan into the MjSpec
and rasterizes it into the free-space map, so the map and the geometry cannot disagree.
All lengths in metres, angles in radians, world z up, floor at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The robot's body occupies this height band above the floor; a geom overlapping it is an obstacle.
BODY_BAND_M = (0.02, 1.9)
DOOR_HEIGHT_M = 2.1
MIN_PASSAGE_M = 1.1  # doors and aisles at least this wide (the requirement)
EPS_M = 0.003  # offset that keeps trim (casings, sills, coats) off the faces it touches: no coplanar faces


@dataclass(frozen=True)
class Solid:
    """One static geom. kind 'box': half = (hx, hy, hz); kind 'cylinder': half = (r, r, hz), yaw unused."""

    name: str
    center: tuple[float, float, float]
    half: tuple[float, float, float]
    material: str
    kind: str = "box"
    yaw: float = 0.0
    face: str = "z"  # world axis whose faces show a uniform (tiled) texture undistorted; see build.py
    # Flat wall decor (posters), at most 2 cm proud of a wall: collides like any geom but is left out
    # of the free map, so texture_density (which sets how many posters hang) never changes the map.
    decor: bool = False

    @property
    def z_range(self) -> tuple[float, float]:
        return self.center[2] - self.half[2], self.center[2] + self.half[2]

    @property
    def is_obstacle(self) -> bool:
        lo, hi = self.z_range
        return not self.decor and hi > BODY_BAND_M[0] and lo < BODY_BAND_M[1]

    def footprint(self) -> tuple[float, float, float, float, float]:
        """(cx, cy, hx, hy, yaw) rectangle covering the solid on the floor plane."""
        return (self.center[0], self.center[1], self.half[0], self.half[1], self.yaw)


@dataclass(frozen=True)
class Light:
    """A light without shadows (shadows cost 5-7x render time). kind: 'directional' or 'point'."""

    pos: tuple[float, float, float]
    dir: tuple[float, float, float]
    diffuse: tuple[float, float, float]
    kind: str = "directional"


@dataclass(frozen=True)
class MaterialDef:
    """texture: key into Plan.textures or None for a flat colour. uniform=True: texture repeats every
    `tile_m` metres on any face (walls, floors); False: stretched once over each face (posters, labels)."""

    texture: str | None
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    uniform: bool = True
    tile_m: float = 1.0
    emission: float = 0.0
    specular: float = 0.1
    finish: str = ""  # what surface it imitates on walls ("paint", "wallpaper", "brick", ...), for the share figures
    # A light-mapped texture (scenes/lighting.py): drawn once over the geom's local-z faces (a 2-D texture,
    # columns along local x, top row at local +y), not tiled and not a cube.
    baked: bool = False


@dataclass
class Plan:
    family: str
    seed: int
    interior: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax of walkable building interior
    wall_height_m: float
    solids: list[Solid] = field(default_factory=list)
    lights: list[Light] = field(default_factory=list)
    materials: dict[str, MaterialDef] = field(default_factory=dict)
    textures: dict[str, np.ndarray] = field(default_factory=dict)
    floor_material: str = "floor"
    ceiling_material: str | None = "ceiling"
    headlight_ambient: float = 0.3
    headlight_diffuse: float = 0.4
    light_figures: dict = field(default_factory=dict)  # what scenes.lighting.bake_light did (figures)

    def add(self, solid: Solid) -> None:
        self.solids.append(solid)

    def box(self, name: str, xy0, xy1, z0: float, z1: float, material: str) -> None:
        """Axis-aligned box from corner xy0 to corner xy1 and heights z0..z1 (any corner order)."""
        (xa, ya), (xb, yb) = xy0, xy1
        x0, x1 = sorted((float(xa), float(xb)))
        y0, y1 = sorted((float(ya), float(yb)))
        half = ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2)
        # Tiled textures look right on the faces across the box's thinnest axis (a wall's two sides,
        # a floor cover's top); the narrow faces get streaks, which hardly show.
        face = "xyz"[int(np.argmin(half))]
        self.add(Solid(name, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), half, material, face=face))

    def unique(self, stem: str) -> str:
        """A solid name not used yet, stem_0, stem_1, ..."""
        used = {s.name for s in self.solids}
        k = 0
        while f"{stem}_{k}" in used:
            k += 1
        return f"{stem}_{k}"


def wall_with_doors(plan: Plan, name: str, a: tuple[float, float], b: tuple[float, float], thickness: float,
                    material: str | tuple[str, str], doors: list[tuple[float, float]] = (),
                    frame_material: str | None = None) -> None:
    """An axis-aligned wall from a to b (its centre line), with door gaps.

    doors: (centre along the wall from a, width) in metres. Each gap gets a lintel above DOOR_HEIGHT_M,
    which lies above the body band so the map sees a clear passage of the door's full width.
    material: one material, or (side with the lower coordinate across the wall, higher side): the wall
    is then two half-thickness boxes, so the rooms either side get their own finish and light level.
    frame_material: door casings (two jambs beside the gap and a head above it, 6 cm wide, 1.5 cm
    proud of each face); they stay outside the gap, so the passage keeps its full width.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    if length <= 0:
        raise ValueError(f"wall {name} has zero length")
    u = (b - a) / length
    if abs(u[0]) > 1e-9 and abs(u[1]) > 1e-9:
        raise ValueError(f"wall {name} must be axis-aligned, got direction {u}")
    n = np.array([-u[1], u[0]])
    cuts = sorted((float(c) - w / 2, float(c) + w / 2) for c, w in doors)
    spans, s = [], 0.0
    for lo, hi in cuts:
        if lo < s - 1e-9 or hi > length + 1e-9:
            raise ValueError(f"door at {lo:.2f}-{hi:.2f} m does not fit wall {name} of {length:.2f} m")
        spans.append((s, lo))
        s = hi
    spans.append((s, length))
    h = plan.wall_height_m
    across = np.abs(n)  # unit vector across the wall (+x or +y)

    def slab(stem: str, lo: float, hi: float, z0: float, z1: float) -> None:
        if isinstance(material, str):
            plan.box(stem, a + u * lo - n * thickness / 2, a + u * hi + n * thickness / 2, z0, z1, material)
            return
        for side, mat in (("lo", material[0]), ("hi", material[1])):
            off = -thickness / 2 if side == "lo" else thickness / 2
            plan.box(f"{stem}_{side}", a + u * lo, a + u * hi + across * off, z0, z1, mat)

    for k, (lo, hi) in enumerate(spans):
        if hi - lo < 1e-3:
            continue
        slab(f"{name}_seg{k}", lo, hi, 0.0, h)
    for k, (lo, hi) in enumerate(cuts):
        slab(f"{name}_lintel{k}", lo, hi, DOOR_HEIGHT_M, h)
        if frame_material is not None:
            # The casing stands EPS_M proud of the reveal and under the lintel: no face coplanar with
            # the wall's, so the depth test never flickers between them (the renderer reorders geoms).
            fw, proud, eps = 0.06, thickness / 2 + 0.015, EPS_M
            for j, (u0, u1) in enumerate(((lo - fw, lo + eps), (hi - eps, hi + fw))):
                plan.box(f"{name}_doorjamb{k}_{j}", a + u * u0 - across * proud, a + u * u1 + across * proud, 0.0, DOOR_HEIGHT_M + fw, frame_material)
            plan.box(f"{name}_doorhead{k}", a + u * lo - across * proud, a + u * hi + across * proud, DOOR_HEIGHT_M - eps, DOOR_HEIGHT_M + fw, frame_material)


@dataclass
class Streams:
    """Separate random streams of one scene, so a knob changes only what it is about: texture_density
    alters textures (texture) and posters (decor) but never walls, furniture or lights (layout)."""

    layout: np.random.Generator
    texture: np.random.Generator
    decor: np.random.Generator
    light: np.random.Generator  # lamp powers, daylight, indirect share (scenes/lighting.py)

    @staticmethod
    def for_scene(family_stream: int, seed: int) -> "Streams":
        return Streams(*(np.random.default_rng([family_stream, seed, k]) for k in (0, 3, 4, 5)))
