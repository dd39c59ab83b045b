"""Scenes look like buildings: plain painted walls dominate where buildings have them, finishes differ
in texture the way real ones do, and pictures and signs repeat (aliasing on purpose)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import scenes
from scenes import textures as tx
from scenes.appearance import decor_repetition, wall_finish_shares
from scenes.features import PATCH_PX, TEXTURELESS_RMS_GRAD, textureless_fraction


def test_textureless_fraction_counts_flat_patches_only():
    flat = np.full((64, 64), 120, np.uint8)
    assert textureless_fraction(flat) == 1.0
    checker = ((np.indices((64, 64)).sum(axis=0) // 4) % 2 * 200).astype(np.uint8)
    assert textureless_fraction(checker) == 0.0
    # A ramp just under / over the threshold (central-difference gradient = slope in levels per px).
    x = np.arange(64, dtype=np.float32)[None, :].repeat(64, axis=0)
    assert textureless_fraction((0.8 * TEXTURELESS_RMS_GRAD * x).astype(np.uint8)) == 1.0
    half = flat.copy()
    half[:, 48:] = checker[:, 48:]  # patch columns 0, 1 flat; 2 sees the edge at column 48; 3 textured
    assert textureless_fraction(half) == pytest.approx(0.5)
    assert textureless_fraction((1.5 * TEXTURELESS_RMS_GRAD * x).astype(np.uint8)) == 0.0
    with pytest.raises(ValueError):
        textureless_fraction(np.zeros((PATCH_PX - 1, 64), np.uint8))


def _grey(img):
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def test_paint_is_nearly_textureless_and_brick_wallpaper_tiles_are_not():
    rng = np.random.default_rng(0)
    paint = textureless_fraction(_grey(tx.paint(rng, 1.0)))
    brick = textureless_fraction(_grey(tx.brick(rng, 1.0)))
    paper = textureless_fraction(_grey(tx.wallpaper(rng, 1.0)))
    tiles = textureless_fraction(_grey(tx.tiles(rng, 1.0)))
    assert paint > 0.9, paint
    assert brick < 0.5 and paper < 0.8 and tiles < 0.8, (brick, paper, tiles)


@pytest.mark.parametrize("fam,paint_min", [("office", 0.95), ("corridor", 0.95), ("apartment", 0.5)])
def test_painted_walls_are_the_common_finish(tmp_path, fam, paint_min):
    """Mean over seeds 0-3 of the painted share of wall area; the warehouse is clad in metal instead."""
    shares = [wall_finish_shares(scenes.generate(fam, s, tmp_path).plan) for s in range(4)]
    for sh in shares:
        assert sum(sh.values()) == pytest.approx(1.0)
    assert np.mean([sh.get("paint", 0.0) for sh in shares]) >= paint_min
    if fam == "apartment":  # other finishes do occur across seeds
        assert any(set(sh) - {"paint"} for sh in shares)


def test_warehouse_walls_are_metal_cladding(tmp_path):
    assert wall_finish_shares(scenes.generate("warehouse", 0, tmp_path).plan) == {"metal cladding": 1.0}


@pytest.mark.parametrize("fam", ["apartment", "office", "warehouse"])
def test_pictures_and_signs_repeat(tmp_path, fam):
    rep = decor_repetition(scenes.generate(fam, 1, tmp_path).plan)
    assert rep["hung"] >= 8 and rep["hung_per_design"] >= 2.0 and rep["repeated_frac"] >= 0.5, rep


def test_corridor_doors_carry_unique_numbers_and_identical_exit_signs(tmp_path):
    plan = scenes.generate("corridor", 0, tmp_path).plan
    numbers = [s.material for s in plan.solids if s.name.startswith("poster_number")]
    exits = [s.material for s in plan.solids if s.name.startswith("poster_exit")]
    doors = [s for s in plan.solids if s.name.startswith("door_")]
    assert len(numbers) == len(doors) >= 6 and len(set(numbers)) == len(numbers)
    assert len(exits) >= 2 and len(set(exits)) == 1


def test_rooms_differ_in_light_level(tmp_path):
    """Room floors and walls carry their room's light level: the apartment's rooms are not all equally bright."""
    plan = scenes.generate("apartment", 0, tmp_path).plan
    levels = [plan.materials[s.material].rgba[0] for s in plan.solids if s.name.startswith("floorcover")]
    assert len(levels) >= 4 and max(levels) - min(levels) > 0.1, levels


def test_windows_are_emissive_and_off_the_free_map(tmp_path):
    sc = scenes.generate("office", 0, tmp_path)
    wins = [s for s in sc.plan.solids if s.name.startswith("window")]
    assert len(wins) >= 3
    assert all(s.decor and sc.plan.materials[s.material].emission >= 0.9 for s in wins)
