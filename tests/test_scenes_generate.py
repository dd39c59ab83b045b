"""Scene families: they generate and compile, are deterministic, and their free map matches the geometry."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

import scenes
from scenes.layout import BODY_BAND_M, MIN_PASSAGE_M

FAMILIES = ["apartment", "corridor", "office", "warehouse"]


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Each family at seed 0 with its compiled model, generated once for the module."""
    out = {}
    for fam in FAMILIES:
        d = tmp_path_factory.mktemp(fam)
        sc = scenes.generate(fam, 0, d)
        out[fam] = (sc, sc.spec.compile(), d)
    return out


def test_names_lists_the_four_families():
    assert scenes.names() == FAMILIES


def test_unknown_family_error_names_the_valid_ones(tmp_path):
    with pytest.raises(ValueError) as e:
        scenes.generate("castle", 0, tmp_path)
    for fam in FAMILIES:
        assert fam in str(e.value)


@pytest.mark.parametrize("kwargs", [{"texture_density": 5.0}, {"texture_density": -0.1}, {"dynamic": -1}, {"seed": -3}])
def test_bad_arguments_are_refused(tmp_path, kwargs):
    args = {"family": "office", "seed": 0, "asset_dir": tmp_path} | kwargs
    with pytest.raises(ValueError):
        scenes.generate(**args)


@pytest.mark.parametrize("fam", FAMILIES)
def test_family_compiles_with_speed_settings_and_named_geoms(generated, fam):
    sc, model, asset_dir = generated[fam]
    assert sc.family == fam and sc.seed == 0
    assert model.opt.timestep == pytest.approx(1.0 / 600.0)
    assert model.vis.global_.offwidth >= 1280 and model.vis.global_.offheight >= 960
    assert model.vis.quality.offsamples == 0
    assert model.nlight >= 1 and not model.light_castshadow.any()
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert "floor" in names
    assert all(n == "floor" or n.startswith("scene/") for n in names), "every static geom is floor or scene/*"
    # Everything that stands up collides; only what lies flat on the floor (covers, paint) is visual.
    top = model.geom_pos[:, 2] + model.geom_size[:, 2]
    flat = (top <= 0.02) & (np.arange(model.ngeom) != model.geom("floor").id)
    assert (model.geom_contype[~flat] == 1).all() and (model.geom_conaffinity[~flat] == 1).all()
    assert (model.geom_contype[flat] == 0).all() and (model.geom_conaffinity[flat] == 0).all()
    # Textures are PNG files in asset_dir, referenced by bare name, and reopen from a saved model.
    assert sc.spec.compiler.texturedir == str(asset_dir)
    pngs = list(asset_dir.glob("*.png"))
    assert model.ntex >= 5 and len(pngs) >= model.ntex
    xml = sc.spec.to_xml()
    reopened = mujoco.MjModel.from_xml_string(xml)
    assert reopened.ntex == model.ntex and reopened.ngeom == model.ngeom


@pytest.mark.parametrize("fam", FAMILIES)
def test_same_seed_same_scene_other_seed_other_layout(generated, fam, tmp_path):
    sc0, _, d0 = generated[fam]
    again = scenes.generate(fam, 0, d0)  # same asset folder: the XML names the same texturedir
    assert again.spec.to_xml() == sc0.spec.to_xml()
    assert np.array_equal(again.free_map.free, sc0.free_map.free)
    assert again.start == sc0.start
    other = scenes.generate(fam, 1, tmp_path)
    assert other.free_map.free.shape != sc0.free_map.free.shape or not np.array_equal(other.free_map.free, sc0.free_map.free)


def test_textures_are_identical_bytes_for_the_same_seed(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    scenes.generate("apartment", 3, a)
    scenes.generate("apartment", 3, b)
    files = sorted(p.name for p in a.glob("*.png"))
    assert files == sorted(p.name for p in b.glob("*.png")) and files
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def _geom_boxes(model, data):
    """(center xy, half extents xy in world, z range) of every scene box geom in the body band."""
    out = []
    for i in range(model.ngeom):
        g = model.geom(i)
        if not g.name.startswith("scene/") or int(model.geom_type[i]) not in (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            continue
        R = data.geom_xmat[i].reshape(3, 3)
        size = model.geom_size[i].copy()
        if int(model.geom_type[i]) == int(mujoco.mjtGeom.mjGEOM_CYLINDER):
            size = np.array([size[0], size[0], size[1]])
        ext = np.abs(R) @ size  # world-axis half extents of the (axis-aligned) box
        c = data.geom_xpos[i]
        if c[2] + ext[2] > BODY_BAND_M[0] and c[2] - ext[2] < BODY_BAND_M[1]:
            out.append((c[:2], ext[:2], g.name))
    return out


@pytest.mark.parametrize("fam", FAMILIES)
def test_free_map_marks_every_body_band_geom_as_not_free(generated, fam):
    """Read from the compiled model (not the plan): every point under a wall/furniture geom is not free."""
    sc, model, _ = generated[fam]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    boxes = _geom_boxes(model, data)
    assert len(boxes) > 20
    rng = np.random.default_rng(0)
    decor = {f"scene/{s.name}" for s in sc.plan.solids if s.decor}
    # only flat wall decor is left out: posters and their frames, windows, the coat of a room's finish
    assert all(n.startswith(("scene/poster", "scene/window", "scene/coat")) for n in decor)
    for c, ext, name in boxes:
        if name in decor:
            continue
        pts = c + (rng.uniform(-1, 1, size=(20, 2)) * ext)
        assert not sc.free_map.is_free(pts).any(), f"{name} stands on free cells"


@pytest.mark.parametrize("fam", FAMILIES)
def test_free_cells_have_the_clearance_the_map_claims(generated, fam):
    """Rays from free cells at three heights hit nothing nearer than the map's clearance (less a cell)."""
    sc, model, _ = generated[fam]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fm = sc.free_map
    clr = fm.clearance_map()
    cells = np.argwhere(fm.free & (clr >= 0.3))
    rng = np.random.default_rng(1)
    geomid = np.zeros(1, np.int32)
    for r, c in cells[rng.choice(len(cells), size=25, replace=False)]:
        xy = fm.cell_to_world(np.array([r, c]))
        for z in (0.1, 1.0, 1.7):
            for a in np.linspace(0, 2 * np.pi, 12, endpoint=False):
                d = mujoco.mj_ray(model, data, np.array([xy[0], xy[1], z]), np.array([np.cos(a), np.sin(a), 0.0]), None, 1, -1, geomid)
                assert d < 0 or d >= clr[r, c] - fm.resolution_m - 1e-6, (fam, xy, z, a, d, clr[r, c])


@pytest.mark.parametrize("fam", FAMILIES)
def test_start_has_clearance_and_reaches_most_free_space(generated, fam):
    sc, _, _ = generated[fam]
    fm = sc.free_map
    x, y, yaw = sc.start
    assert fm.is_free((x, y), 0.6)
    reach = fm.reachable_mask((x, y), 0.45)
    assert reach.sum() >= 0.95 * fm.traversable(0.45).sum()
    # Passages >= 1.1 m: nearly all the space reachable at 0.45 m clearance stays reachable when
    # the robot needs half of 1.1 m (less one cell of rasterization) on each side.
    wide = fm.reachable_mask((x, y), MIN_PASSAGE_M / 2 - fm.resolution_m)
    grown = __import__("scipy.ndimage", fromlist=["x"]).binary_dilation(wide, iterations=3)
    assert (grown & reach).sum() >= 0.9 * reach.sum()


@pytest.mark.parametrize("fam", ["apartment", "office"])
def test_doors_are_at_least_1_1_m_wide_and_free(generated, fam):
    sc, _, _ = generated[fam]
    lintels = [s for s in sc.plan.solids if "lintel" in s.name]
    assert lintels
    for s in lintels:
        width = 2 * max(s.half[0], s.half[1])
        assert width >= MIN_PASSAGE_M - 1e-9, s.name
        # The door gap's centre line (under the lintel) is free over its width less a cell each side.
        along = np.array([1.0, 0.0]) if s.half[0] > s.half[1] else np.array([0.0, 1.0])
        c = np.array(s.center[:2])
        ts = np.linspace(-width / 2 + 0.06, width / 2 - 0.06, 30)
        assert sc.free_map.is_free(c + ts[:, None] * along).all(), s.name


def test_texture_density_changes_detail_not_layout(tmp_path):
    lo = scenes.generate("office", 2, tmp_path / "lo", texture_density=0.0)
    hi = scenes.generate("office", 2, tmp_path / "hi", texture_density=3.0)
    assert np.array_equal(lo.free_map.free, hi.free_map.free) and lo.start == hi.start
    rng = np.random.default_rng(0)
    assert np.array_equal(lo.sample_tour(20.0, rng), hi.sample_tour(20.0, np.random.default_rng(0)))
    layout = lambda sc: [(s.name, s.center, s.half) for s in sc.plan.solids if not s.decor]  # noqa: E731
    assert layout(lo) == layout(hi)
    n_post = lambda sc: sum(s.name.startswith("poster") for s in sc.plan.solids)  # noqa: E731
    assert n_post(lo) == 0 and n_post(hi) > 5
    # Texture images differ in detail: the high-density plaster has far more local contrast (the walls'
    # light-mapped textures: the same light, over plaster of a different detail).
    lap = lambda im: float(np.abs(np.diff(im.astype(float), axis=1)).mean())  # noqa: E731
    key = "lit_outer_n"
    assert lo.plan.materials[key].finish == "paint"
    assert lap(hi.plan.textures[key]) > 2 * lap(lo.plan.textures[key])
