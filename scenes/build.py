"""Turn a Plan into MuJoCo (an MjSpec with textures written as PNG files) and into its free-space map.

Naming: the floor geom is "floor"; every other static geom is "scene/<name>" in the world body, so the
harness tells scene from robot in contacts by the "scene/" prefix (or the name "floor"). Geoms keep
MuJoCo's default contype/conaffinity (1/1), so the robot collides with them.
"""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np

from .free_space import FreeSpaceMap, rasterize_boxes
from .layout import BODY_BAND_M, Plan
from .textures import write_png

MAP_RESOLUTION_M = 0.05
MAP_MARGIN_M = 0.25
PHYSICS_TIMESTEP_S = 1.0 / 600.0


def texture_file_name(plan: Plan, key: str) -> str:
    """Bare PNG name of a texture, unique per family and seed so scenes can share an asset folder."""
    return f"{plan.family}_s{plan.seed}_{key}.png"


def build_spec(plan: Plan, asset_dir: pathlib.Path) -> mujoco.MjSpec:
    """MjSpec of the scene (no robot). Writes plan.textures into asset_dir as PNG files."""
    asset_dir = pathlib.Path(asset_dir)
    asset_dir.mkdir(parents=True, exist_ok=True)
    spec = mujoco.MjSpec()
    spec.modelname = f"{plan.family}_s{plan.seed}"
    spec.compiler.texturedir = str(asset_dir)
    spec.option.timestep = PHYSICS_TIMESTEP_S
    _visual_for_speed(spec, plan)

    # MuJoCo maps a 2-D texture by projecting along the geom's local z axis (tiled in metres with
    # texuniform); a cube texture with one image and texuniform off is stretched once over every face.
    # Tiled surfaces use the first, pictures (posters, screens, labels) the second.
    # Baked light maps (scenes/lighting.py) are 2-D textures drawn once over the local-z faces.
    stretched = {m.texture for m in plan.materials.values() if m.texture is not None and not m.uniform and not m.baked}
    tiled = {m.texture for m in plan.materials.values() if m.texture is not None and m.uniform}
    if stretched & tiled:
        raise ValueError(f"textures {sorted(stretched & tiled)} are used both tiled and stretched; give each use its own texture")
    for key, img in plan.textures.items():
        fname = texture_file_name(plan, key)
        if key in stretched and img.shape[0] != img.shape[1]:
            raise ValueError(f"texture {key} is stretched over faces (a cube texture) and must be square, got {img.shape[:2]}")
        write_png(asset_dir / fname, img)
        kind = mujoco.mjtTexture.mjTEXTURE_CUBE if key in stretched else mujoco.mjtTexture.mjTEXTURE_2D
        spec.add_texture(name=f"tex_{key}", type=kind, file=fname)
    for name, m in plan.materials.items():
        mat = spec.add_material(name=name)
        mat.rgba = list(m.rgba)
        mat.specular = m.specular
        mat.shininess = 0.2
        mat.reflectance = 0.0  # reflections need extra render passes
        mat.emission = m.emission
        if m.texture is not None:
            if m.texture not in plan.textures:
                raise ValueError(f"material {name} names texture {m.texture}, which the plan does not hold")
            mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"tex_{m.texture}"
            mat.texuniform = m.uniform
            # With texuniform, texrepeat 1 spans 2 m (measured), so the repeat is 2 / tile size.
            mat.texrepeat = [2.0 / m.tile_m, 2.0 / m.tile_m] if m.uniform else [1.0, 1.0]

    xmin, ymin, xmax, ymax = plan.interior
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    hx, hy = (xmax - xmin) / 2 + 1.0, (ymax - ymin) / 2 + 1.0
    wb = spec.worldbody
    # size[2] is only the grid of the plane's drawing: coarse, as per-vertex lighting is flat (render.py)
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[cx, cy, 0.0], size=[hx, hy, 2.0],
                material=plan.floor_material)
    if plan.ceiling_material is not None:
        wb.add_geom(name="scene/ceiling", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[cx, cy, plan.wall_height_m + 0.05],
                    size=[hx, hy, 0.05], material=plan.ceiling_material)
    for s in plan.solids:
        if s.material not in plan.materials:
            raise ValueError(f"solid {s.name} uses material {s.material}, which the plan does not define")
        g = wb.add_geom(name=f"scene/{s.name}", pos=list(s.center), material=s.material)
        if s.z_range[1] <= BODY_BAND_M[0]:
            # Floor covers and lane paint are painted on the floor: seen, not felt, so a foot neither trips
            # on a 4 mm edge nor counts touching them as a collision.
            g.contype = 0
            g.conaffinity = 0
        if s.kind == "box":
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            hx, hy, hz = s.half
            if s.face != "z" and s.yaw:
                raise ValueError(f"solid {s.name}: a yawed box must keep face 'z', got {s.face!r}")
            if s.face == "z":
                g.size = [hx, hy, hz]
                if s.yaw:
                    g.quat = [np.cos(s.yaw / 2), 0.0, 0.0, np.sin(s.yaw / 2)]
            elif s.face == "y":  # local x, y, z -> world x, z, -y
                g.size, g.quat = [hx, hz, hy], [np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0]
            elif s.face == "x":  # local x, y, z -> world y, z, x
                g.size, g.quat = [hy, hz, hx], [0.5, 0.5, 0.5, 0.5]
            else:
                raise ValueError(f"solid {s.name} has face {s.face!r}; expected 'x', 'y' or 'z'")
        elif s.kind == "cylinder":
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = [s.half[0], s.half[2], 0.0]
        else:
            raise ValueError(f"solid {s.name} has unknown kind {s.kind!r} (box or cylinder)")
    for k, li in enumerate(plan.lights):
        light = wb.add_light(name=f"scene/light_{k}", pos=list(li.pos), dir=list(li.dir), diffuse=list(li.diffuse))
        light.type = (mujoco.mjtLightType.mjLIGHT_DIRECTIONAL if li.kind == "directional" else mujoco.mjtLightType.mjLIGHT_POINT)
        light.castshadow = False
        light.specular = [0.05, 0.05, 0.05]
        light.ambient = [0.0, 0.0, 0.0]
        if li.kind == "point":
            light.attenuation = [1.0, 0.0, 0.0]
    return spec


def _visual_for_speed(spec: mujoco.MjSpec, plan: Plan) -> None:
    """FACTS.md: shadows and multisampling cost most of the render time; ORB needs bright scenes."""
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 0
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.global_.fovy = 60.0
    spec.visual.headlight.ambient = [plan.headlight_ambient] * 3
    spec.visual.headlight.diffuse = [plan.headlight_diffuse] * 3
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.map.znear = 0.01  # fraction of the model extent: about 0.1-0.3 m in our buildings
    spec.visual.map.zfar = 4.0


def build_free_map(plan: Plan) -> FreeSpaceMap:
    """5 cm occupancy grid of the plan: interior minus the footprints of every body-band solid."""
    xmin, ymin, xmax, ymax = plan.interior
    res = MAP_RESOLUTION_M
    # Snap the origin to the resolution so equal plans give equal grids, whatever the float noise.
    ox = np.floor((xmin - MAP_MARGIN_M) / res) * res + res / 2
    oy = np.floor((ymin - MAP_MARGIN_M) / res) * res + res / 2
    w = int(np.ceil((xmax + MAP_MARGIN_M - ox) / res)) + 1
    h = int(np.ceil((ymax + MAP_MARGIN_M - oy) / res)) + 1
    origin = np.array([ox, oy])
    feet = [s.footprint() for s in plan.solids if s.is_obstacle]
    free = rasterize_boxes(origin, (h, w), res, plan.interior, feet)
    return FreeSpaceMap(resolution_m=res, origin_xy=origin, free=free)
