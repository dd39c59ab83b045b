"""Light that falls off: ceiling lamps and windows baked into the walls' and floors' textures (a light map).

Why baked: the renderer's fixed-function lights are lit per vertex and OpenGL has GL_MAX_LIGHTS = 8 of
them (llvmpipe, measured; MuJoCo's headlight is one); a point light makes every box face be drawn subdivided (numquads, see
harness/sim/render.py) and an apartment has a dozen lamps and windows. Baked into textures, fall-off
costs nothing per frame: each wall face and floor cover gets its own texture, its tiled finish
resampled over the face and multiplied by the light reaching it.

The light model (arbitrary units; only ratios matter):

    lamp   E = P * (LAMP_UP + (1 - LAMP_UP) * max(0, cos from straight down)) * cos_surface / (d^2 + s^2)
    window E = P * A * max(0, cos from the window's normal) * cos_surface / (d^2 + A)   (sampled at 3 points)
    gain     = clip(A_ind + (1 - A_ind) * sum(E) / E_ref, GAIN_MIN, 1)

where walls (full-height boxes) block light in plan view (doors let it through), E_ref is the
REF_PERCENTILE of sum(E) over the floor covers' samples (all samples where there are none), and A_ind is the indirect share (light
bounced off walls and ceiling, the same everywhere). The gain multiplies the material's colour, which
already holds the room's light level (the families' LIGHT_LEVEL ranges), so rooms differ twice: by
level and by the lamps and windows they have. Seeded from the scene's light stream: lamp powers (some
lamps off), daylight and the indirect share. Pure numpy/OpenCV, no MuJoCo.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from .layout import Plan, Solid

SAMPLE_M = 0.25  # light is computed on a grid this fine on each face, then smoothly upsampled
OFFSET_M = 0.03  # samples sit this far in front of the face (off the wall's own footprint)
LAMP_UP = 0.25  # share of a ceiling lamp's output that goes sideways (diffusers light the upper walls)
LAMP_SOFT_M = 0.3  # a lamp is not a point: softens 1/d^2 under it
LAMP_POWER = (0.6, 1.3)  # per lamp, times sqrt(area / 0.36 m^2): seeded, so rooms differ
LAMP_OFF_P = 0.12  # share of lamps switched off: a room lit only by its window and doors
WINDOW_POWER = 2.0  # per m^2 of window at daylight 1 (about twice a lamp at 1-2 m)
DAYLIGHT = (0.5, 1.5)  # overcast to sunny, per scene
INDIRECT = (0.25, 0.4)  # indirect share of the light, per scene
GAIN_MIN = 0.2
REF_PERCENTILE = 85.0
# Baked texture resolution (px per metre): at most the tile's own, capped so textures stay small. Plain
# paint has no detail to lose (its own is 85 px/m); floors carry the grain ORB finds.
WALL_PX_PER_M = 128
FLOOR_PX_PER_M = 128
MAX_SIDE_PX = 4096
MAX_FACE_TEXELS = 1.5e6  # the largest faces trade resolution for size (texture upload, PNG writing)
LAMP_MATERIAL = "lamp"  # the families' emissive fixtures; solids of it named lamp*/panel* are ceiling lamps


@dataclass(frozen=True)
class Source:
    """One light source: kind 'lamp' (ceiling, shining down) or 'window' (area, shining along normal)."""

    kind: str
    pos: np.ndarray  # (3,) world metres
    power: float
    normal: np.ndarray | None = None  # window: (3,) unit vector into the room
    area_m2: float = 0.0
    width_axis: np.ndarray | None = None  # window: (3,) unit vector along its width
    width_m: float = 0.0


@dataclass(frozen=True)
class Face:
    """A baked surface: the solid, the texture axes in world coordinates, and the faces that light it."""

    solid: Solid
    u_axis: int  # world axis along texture columns (left to right)
    v_axis: int  # world axis along texture rows (top row = highest coordinate)
    normals: tuple[np.ndarray, ...]  # unit normals of the visible big faces (1 or 2)


def _is_wall(s: Solid, plan: Plan) -> bool:
    """A wall piece that reaches the ceiling (full walls, lintels, coats), thin, with a tiled finish."""
    if s.kind != "box" or s.face not in ("x", "y") or s.center[2] + s.half[2] < plan.wall_height_m - 0.01:
        return False
    m = plan.materials[s.material]
    return m.texture is not None and m.uniform and min(s.half[0], s.half[1]) <= 0.13


def _is_floor_cover(s: Solid, plan: Plan) -> bool:
    m = plan.materials[s.material]
    return s.kind == "box" and s.face == "z" and s.name.startswith("floorcover") and m.texture is not None and m.uniform


def _blockers(plan: Plan) -> np.ndarray:
    """(B, 4) xmin, ymin, xmax, ymax of what blocks light in plan view: full-height walls, solid fills."""
    rects = []
    for s in plan.solids:
        full = s.kind == "box" and not s.decor and s.center[2] - s.half[2] <= 0.01 and (
            s.center[2] + s.half[2] >= plan.wall_height_m - 0.01 or "fill" in s.name)
        if full:
            rects.append((s.center[0] - s.half[0], s.center[1] - s.half[1], s.center[0] + s.half[0], s.center[1] + s.half[1]))
    return np.asarray(rects, float).reshape(-1, 4)


def _inside(xy: np.ndarray, rects: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(N, B) True where point n lies inside rect b (grown by margin)."""
    x, y = xy[:, 0:1], xy[:, 1:2]
    return ((x > rects[None, :, 0] - margin) & (x < rects[None, :, 2] + margin)
            & (y > rects[None, :, 1] - margin) & (y < rects[None, :, 3] + margin))


def visible(points_xy: np.ndarray, source_xy: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """(N,) True where the plan-view segment from each point to the source crosses no rect (rects that
    hold the point or the source itself do not count: a sample at a wall's end, a window on its wall)."""
    if len(rects) == 0:
        return np.ones(len(points_xy), bool)
    r = rects + np.array([1e-3, 1e-3, -1e-3, -1e-3])  # touching is not crossing
    d = source_xy[None, :] - points_xy  # (N, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        tmin = np.full((len(points_xy), len(r)), -np.inf)
        tmax = np.full((len(points_xy), len(r)), np.inf)
        for k, (lo, hi) in enumerate(((0, 2), (1, 3))):
            dk = d[:, k:k + 1]
            pk = points_xy[:, k:k + 1]
            t1 = (r[None, :, lo] - pk) / dk
            t2 = (r[None, :, hi] - pk) / dk
            par = np.abs(dk) < 1e-12  # parallel to this slab: inside it or never
            inside_slab = (pk > r[None, :, lo]) & (pk < r[None, :, hi])
            a = np.where(par, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
            b = np.where(par, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
            tmin, tmax = np.maximum(tmin, a), np.minimum(tmax, b)
    hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin <= 1.0)
    hit &= ~_inside(points_xy, r) & ~_inside(source_xy[None, :], r)
    return ~hit.any(axis=1)


def irradiance(points: np.ndarray, normals: np.ndarray, sources: list[Source], rects: np.ndarray,
               chunks: list[slice] | None = None) -> np.ndarray:
    """(N,) light reaching surface points (N, 3) with unit normals (N, 3), in the units of the module doc.
    chunks: slices of points that lie close together (one face each); the occlusion test of a chunk
    only looks at the rects near it and the source, which is what keeps this fast."""
    total = np.zeros(len(points))
    chunks = chunks or [slice(0, len(points))]
    lo_hi = [(points[c, :2].min(axis=0), points[c, :2].max(axis=0)) for c in chunks]
    for src in sources:
        if src.power <= 0.0:
            continue
        if src.kind == "lamp":
            emitters = [(src.pos, src.power)]
        else:  # an area: three points across its width, a third of the power each
            emitters = [(src.pos + f * src.width_m * src.width_axis, src.power / 3.0) for f in (-1 / 3, 0.0, 1 / 3)]
        for pos, power in emitters:
            rel = pos[None, :] - points
            d2 = np.einsum("ij,ij->i", rel, rel)
            d = np.sqrt(d2)
            cos_surface = np.clip(np.einsum("ij,ij->i", rel, normals) / d, 0.0, 1.0)
            if src.kind == "lamp":
                cos_emit = np.clip((pos[2] - points[:, 2]) / d, 0.0, 1.0)
                e = power * (LAMP_UP + (1.0 - LAMP_UP) * cos_emit) * cos_surface / (d2 + LAMP_SOFT_M**2)
            else:
                cos_emit = np.clip(-(rel @ src.normal) / d, 0.0, 1.0)
                e = power * src.area_m2 * cos_emit * cos_surface / (d2 + src.area_m2)
            for c, (lo, hi) in zip(chunks, lo_hi):
                lit = e[c] > 0.0
                if not lit.any():
                    continue
                # only rects that meet the box around the chunk and the source can lie between them
                blo, bhi = np.minimum(lo, pos[:2]), np.maximum(hi, pos[:2])
                near = rects[(rects[:, 0] <= bhi[0]) & (rects[:, 2] >= blo[0]) & (rects[:, 1] <= bhi[1]) & (rects[:, 3] >= blo[1])]
                ec = e[c]
                ec[lit] *= visible(points[c][lit, :2], pos[:2], near)
                total[c] += ec
    return total


def light_sources(plan: Plan, rng: np.random.Generator) -> list[Source]:
    """The plan's ceiling lamps and windows as light sources, powers drawn from rng (the light stream)."""
    xmin, ymin, xmax, ymax = plan.interior
    centre = np.array([(xmin + xmax) / 2, (ymin + ymax) / 2])
    daylight = float(rng.uniform(*DAYLIGHT))
    out = []
    for s in plan.solids:
        c = np.asarray(s.center, float)
        if s.material == LAMP_MATERIAL and s.name.startswith(("lamp_", "panel_")):
            area = 4.0 * s.half[0] * s.half[1]
            on = rng.random() >= LAMP_OFF_P
            power = float(rng.uniform(*LAMP_POWER)) * np.sqrt(area / 0.36) * on
            out.append(Source("lamp", c - np.array([0.0, 0.0, s.half[2]]), power))
        elif s.name.startswith("window_") and s.kind == "box":
            # A window pane on a wall: thin across the wall; its normal points into the building.
            thin = int(np.argmin(s.half[:2]))
            along = 1 - thin
            n = np.zeros(3)
            n[thin] = 1.0 if centre[thin] > c[thin] else -1.0
            w = np.zeros(3)
            w[along] = 1.0
            width, height = 2.0 * s.half[along], 2.0 * s.half[2]
            out.append(Source("window", c + 0.05 * n, WINDOW_POWER * daylight, normal=n, area_m2=width * height,
                              width_axis=w, width_m=width))
    return out


def _faces(plan: Plan, rects: np.ndarray) -> list[Face]:
    """Every bakeable surface with the big faces of it that a camera can see: a face is hidden when just
    in front of it lies outside the building, another wall, a solid fill or a coat (the 5 mm lining that
    carries a room's finish on the outer shell)."""
    xmin, ymin, xmax, ymax = plan.interior
    coats = [s for s in plan.solids if s.name.startswith("coat")]
    rects = np.concatenate([rects, np.asarray([(s.center[0] - s.half[0], s.center[1] - s.half[1], s.center[0] + s.half[0],
                                               s.center[1] + s.half[1]) for s in coats], float).reshape(-1, 4)])
    out = []
    for s in plan.solids:
        if _is_wall(s, plan):
            thin = 0 if s.face == "x" else 1
            normals = []
            for sign in (1.0, -1.0):
                p = np.asarray(s.center[:2], float).copy()
                p[thin] += sign * (s.half[thin] + 0.002)  # inside a coat or a wall's other half, if any
                outside = not (xmin - 1e-6 <= p[0] <= xmax + 1e-6 and ymin - 1e-6 <= p[1] <= ymax + 1e-6)
                if not outside and not _inside(p[None, :], rects).any():
                    n = np.zeros(3)
                    n[thin] = sign
                    normals.append(n)
            if normals:
                out.append(Face(s, u_axis=1 - thin, v_axis=2, normals=tuple(normals)))
        elif _is_floor_cover(s, plan):
            out.append(Face(s, u_axis=0, v_axis=1, normals=(np.array([0.0, 0.0, 1.0]),)))
    return out


def _sample_grid(face: Face, normal: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
    """(rows * cols, 3) sample points in front of one big face (rows top first, as texture rows), shape."""
    s = face.solid
    c, h = np.asarray(s.center, float), np.asarray(s.half, float)
    nu = max(2, int(np.ceil(2 * h[face.u_axis] / SAMPLE_M)))
    nv = max(2, int(np.ceil(2 * h[face.v_axis] / SAMPLE_M)))
    u = c[face.u_axis] - h[face.u_axis] + (np.arange(nu) + 0.5) * 2 * h[face.u_axis] / nu
    v = c[face.v_axis] + h[face.v_axis] - (np.arange(nv) + 0.5) * 2 * h[face.v_axis] / nv
    pts = np.empty((nv, nu, 3))
    pts[..., face.u_axis] = u[None, :]
    pts[..., face.v_axis] = v[:, None]
    axis = int(np.argmax(np.abs(normal)))
    pts[..., axis] = c[axis] + normal[axis] * (h[axis] + OFFSET_M)
    return pts.reshape(-1, 3), (nv, nu)


def _bake_px_per_m(tile: np.ndarray, tile_m: float, size_m: tuple[float, float], px_per_m: float) -> float:
    """Resolution of a face's baked texture: the tile's own, at most px_per_m, lower where the face is
    so big that it would exceed MAX_SIDE_PX or MAX_FACE_TEXELS (a warehouse's 30 x 7 m walls)."""
    return float(min(px_per_m, tile.shape[1] / tile_m, MAX_SIDE_PX / max(size_m),
                     np.sqrt(MAX_FACE_TEXELS / (size_m[0] * size_m[1]))))


def _resample_tile(tile: np.ndarray, tile_m: float, size_m: tuple[float, float], ppm: float) -> np.ndarray:
    """The tiled finish as one image over a face of size_m (width, height) metres, at ppm px per metre."""
    w_px = max(4, int(round(size_m[0] * ppm)))
    h_px = max(4, int(round(size_m[1] * ppm)))
    t_px = max(2, int(round(tile_m * ppm)))
    small = cv2.resize(tile, (t_px, t_px), interpolation=cv2.INTER_AREA)
    reps = (int(np.ceil(h_px / t_px)), int(np.ceil(w_px / t_px)), 1)
    return np.tile(small, reps)[:h_px, :w_px]


def bake_light(plan: Plan, rng: np.random.Generator) -> dict:
    """Give every wall face and floor cover of the plan its own texture with the light falling on it
    (in place: new textures and materials "lit_<solid>", the solids re-pointed to them). Returns
    figures: {"sources", "lamps_off", "faces", "gain_p5", "gain_p50", "gain_p95", "mtexels",
    "floor_gain": {floor cover name: mean gain}} (gains of all baked texels' light, 0-1)."""
    rects = _blockers(plan)
    sources = light_sources(plan, rng)
    indirect = float(rng.uniform(*INDIRECT))
    faces = []
    for f in _faces(plan, rects):
        m = plan.materials[f.solid.material]
        size_m = (2 * f.solid.half[f.u_axis], 2 * f.solid.half[f.v_axis])
        ppm = _bake_px_per_m(plan.textures[m.texture], m.tile_m, size_m, FLOOR_PX_PER_M if f.v_axis == 1 else WALL_PX_PER_M)
        faces.append((f, size_m, ppm))
    pts, nrm, parts = [], [], []
    for i, (f, _, _) in enumerate(faces):
        for n in f.normals:
            p, shape = _sample_grid(f, n)
            pts.append(p)
            nrm.append(np.broadcast_to(n, p.shape))
            parts.append((i, shape, len(p)))
    bounds = np.cumsum([0] + [len(p) for p in pts])
    chunks = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
    e_all = irradiance(np.concatenate(pts), np.concatenate(nrm), sources, rects, chunks) if pts else np.zeros(0)
    per_face: list[list[np.ndarray]] = [[] for _ in faces]
    k = 0
    for i, shape, n in parts:
        per_face[i].append(e_all[k:k + n].reshape(shape))
        k += n
    # Both big faces of a free-standing wall show the same texels: they share the mean light.
    grids = [np.mean(g, axis=0) for g in per_face]
    if not grids:
        return {"sources": len(sources), "lamps_off": 0, "faces": 0, "gain_p5": 1.0, "gain_p50": 1.0, "gain_p95": 1.0, "mtexels": 0.0,
                "floor_gain": {}}
    # The reference is the floors' light where there are floor covers: ceiling lamps put hot spots on
    # the walls just beside them, which would otherwise set the scale and leave the floors dim.
    floors = [g.ravel() for (f, _, _), g in zip(faces, grids) if f.v_axis == 1]
    e_ref = float(np.percentile(np.concatenate(floors or [g.ravel() for g in grids]), REF_PERCENTILE))
    e_ref = e_ref if e_ref > 0 else 1.0
    by_name = {s.name: i for i, s in enumerate(plan.solids)}
    gains, texels, floor_gain = [], 0, {}
    for (f, size_m, ppm), grid in zip(faces, grids):
        gain = np.clip(indirect + (1.0 - indirect) * grid / e_ref, GAIN_MIN, 1.0).astype(np.float32)
        gains.append(gain.ravel())
        s = f.solid
        if f.v_axis == 1:
            floor_gain[s.name] = float(gain.mean())
        m = plan.materials[s.material]
        img = _resample_tile(plan.textures[m.texture], m.tile_m, size_m, ppm)
        g = cv2.resize(gain, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
        key = f"lit_{s.name}"
        plan.textures[key] = cv2.multiply(img, cv2.merge([g, g, g]), dtype=cv2.CV_8U)  # rounds and saturates
        plan.materials[key] = dataclasses.replace(m, texture=key, uniform=False, baked=True, finish=m.finish or m.texture)
        plan.solids[by_name[s.name]] = dataclasses.replace(s, material=key)
        texels += img.shape[0] * img.shape[1]
    _drop_unused(plan)
    allg = np.concatenate(gains)
    return {"sources": len(sources), "lamps_off": sum(1 for s in sources if s.kind == "lamp" and s.power == 0.0),
            "faces": len(faces), "gain_p5": float(np.percentile(allg, 5)), "gain_p50": float(np.median(allg)),
            "gain_p95": float(np.percentile(allg, 95)), "mtexels": texels / 1e6, "floor_gain": floor_gain}


def _drop_unused(plan: Plan) -> None:
    """Forget the materials and textures no solid, floor or ceiling uses any more (the tiled finishes
    the baked ones replaced): a texture left in the plan would still be written and uploaded."""
    used = {s.material for s in plan.solids} | {plan.floor_material, plan.ceiling_material}
    for name in [m for m in plan.materials if m not in used]:
        del plan.materials[name]
    keep = {m.texture for m in plan.materials.values() if m.texture is not None}
    for key in [k for k in plan.textures if k not in keep]:
        del plan.textures[key]


__all__ = ["Source", "bake_light", "irradiance", "light_sources", "visible"]
