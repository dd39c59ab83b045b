"""The visible geometry of a compiled MuJoCo model as plain arrays, for drawing it in a viewer.

Geoms are grouped by the body that carries them: bodies welded to the world (walls, furniture, the
floor) in world coordinates, every moving body (the robot's links, people) in its own body frame so a
viewer moves it with the body's pose. Colours are the geom's or its material's RGBA times the mean
colour of the material's texture, so plain-painted walls and textured floors keep their tone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

# Drawn as their own primitives; heightfields (none in our scenes) are left out.
PRIMITIVES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}
# An infinite plane (size 0) is drawn as a square of this half size, metres.
INFINITE_PLANE_HALF_M = 30.0


@dataclass
class GeomSet:
    """Geoms of one kind: centres (N,3) m and orientations (N,4) x,y,z,w in the parent frame (the world
    for static geoms, the body frame otherwise); size (N,3) m as MuJoCo's geom_size; rgba (N,4) uint8;
    mesh ids (N,) for kind "mesh", -1 otherwise."""

    kind: str
    center: list = field(default_factory=list)
    quat_xyzw: list = field(default_factory=list)
    size: list = field(default_factory=list)
    rgba: list = field(default_factory=list)
    mesh_id: list = field(default_factory=list)


def _texture_mean_rgb(model: mujoco.MjModel) -> np.ndarray:
    """(ntex, 3) mean colour in [0, 1] of each texture (white where it has no colour channels)."""
    out = np.ones((model.ntex, 3))
    for t in range(model.ntex):
        n, w, h = int(model.tex_nchannel[t]), int(model.tex_width[t]), int(model.tex_height[t])
        if n < 3:
            continue
        a = int(model.tex_adr[t])
        px = np.asarray(model.tex_data[a: a + w * h * n]).reshape(-1, n)[:, :3]
        out[t] = px.mean(axis=0) / 255.0
    return out


def geom_rgba(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom, 4) uint8 display colour of every geom."""
    tex_rgb = _texture_mean_rgb(model)
    rgba = np.array(model.geom_rgba, dtype=float)
    for g in np.flatnonzero(model.geom_matid >= 0):
        m = int(model.geom_matid[g])
        c = np.array(model.mat_rgba[m], dtype=float)
        tex = np.atleast_1d(model.mat_texid[m])
        tex = tex[tex >= 0]
        if len(tex):
            c[:3] *= tex_rgb[int(tex[0])]
        rgba[g] = c
    return np.clip(np.rint(rgba * 255), 0, 255).astype(np.uint8)


def _quat_xyzw_of(mat9: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(mat9, dtype=float).reshape(9))
    return np.array([q[1], q[2], q[3], q[0]])


def is_static_body(model: mujoco.MjModel, body: int) -> bool:
    """Welded to the world: never moves."""
    return int(model.body_weldid[body]) == 0


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """Ids of the bodies that move and carry a visible geom (robot links, people)."""
    visible = _visible(model)
    bodies = set(int(b) for b in model.geom_bodyid[visible])
    return sorted(b for b in bodies if not is_static_body(model, b))


def _visible(model: mujoco.MjModel) -> np.ndarray:
    # Alpha 0 marks collision-only geoms; groups 3-5 are hidden in MuJoCo's own viewer by default.
    return np.flatnonzero((model.geom_rgba[:, 3] > 0) & (model.geom_group < 3)
                          & np.isin(model.geom_type, list(PRIMITIVES)))


def static_geoms(model: mujoco.MjModel, data: mujoco.MjData, name_has: str | None = None,
                 name_lacks: str | None = None, rgba: np.ndarray | None = None) -> dict[str, GeomSet]:
    """Visible geoms of world-welded bodies in world coordinates (data after mj_forward), by kind;
    only those whose name contains name_has / does not contain name_lacks, when given. rgba:
    geom_rgba(model), passed by a caller that collects many sets (it averages every texture)."""
    def wanted(g: int) -> bool:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        return ((name_has is None or name_has in name) and (name_lacks is None or name_lacks not in name)
                and is_static_body(model, int(model.geom_bodyid[g])))

    return _collect(model, [g for g in _visible(model) if wanted(int(g))],
                    lambda g: (data.geom_xpos[g], _quat_xyzw_of(data.geom_xmat[g])), rgba)


def body_geoms(model: mujoco.MjModel, body: int, rgba: np.ndarray | None = None) -> dict[str, GeomSet]:
    """Visible geoms of one body in its body frame, by kind (rgba: as for static_geoms)."""
    def local(g):
        w, x, y, z = model.geom_quat[g]
        return model.geom_pos[g], np.array([x, y, z, w])

    return _collect(model, [g for g in _visible(model) if int(model.geom_bodyid[g]) == body], local, rgba)


def _collect(model, geoms, pose_of, rgba: np.ndarray | None = None) -> dict[str, GeomSet]:
    rgba = geom_rgba(model) if rgba is None else rgba
    sets: dict[str, GeomSet] = {}
    for g in geoms:
        kind = PRIMITIVES[int(model.geom_type[g])]
        s = sets.setdefault(kind, GeomSet(kind))
        p, q = pose_of(g)
        size = np.array(model.geom_size[g], dtype=float)
        if kind == "plane":
            size = np.where(size[:2] > 0, size[:2], INFINITE_PLANE_HALF_M).tolist() + [0.0]
        s.center.append(np.array(p, dtype=float))
        s.quat_xyzw.append(np.array(q, dtype=float))
        s.size.append(np.asarray(size, dtype=float))
        s.rgba.append(rgba[g])
        s.mesh_id.append(int(model.geom_dataid[g]) if kind == "mesh" else -1)
    return sets


def mesh_arrays(model: mujoco.MjModel, mesh: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V,3) m in the mesh frame, triangles (F,3) int) of one mesh."""
    va, vn = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    fa, fn = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    return np.array(model.mesh_vert[va: va + vn]), np.array(model.mesh_face[fa: fa + fn])
