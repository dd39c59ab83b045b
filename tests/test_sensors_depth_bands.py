"""Depth noise runs over bands of rows for speed; its values are those of the sensor model computed
on the whole frame at once (1 mm grid, sigma = coeff * z^2 noise, range limits, dropouts), bit for bit."""

import numpy as np

from harness.depth_grid import depth_on_mm_grid
from harness.sensor_models.camera import CameraNoiseModel, NoisePool
from harness.spec import CameraNoiseConfig
from harness.types import CameraIntrinsics


def _whole_frame_depth(z, cfg, rng):
    """The model on the whole frame, drawing from rng as the model does: the pool, its window offset,
    the dropout pixels."""
    zg = depth_on_mm_grid(z)
    n = NoisePool(rng, zg.size, CameraNoiseModel.POOL_SPARE_FRAMES * zg.size).window(zg.shape)
    n_drop = int(round(cfg.depth_dropout_frac * zg.size))
    drop = rng.integers(0, zg.size, n_drop)
    zn = zg + zg * zg * np.float32(cfg.depth_noise_coeff) * n
    zn = np.where((zn >= cfg.depth_min_m) & (zn <= cfg.depth_max_m), zn, np.float32(0.0)).astype(np.float32)
    zn.reshape(-1)[drop] = 0.0
    return zn


def test_banded_depth_noise_equals_the_whole_frame_model_bit_for_bit():
    h, w = 2 * CameraNoiseModel.BAND_ROWS + 7, 90  # a last band that is not full
    cfg = CameraNoiseConfig(depth_dropout_frac=0.01)
    z = np.random.default_rng(3).uniform(0.05, 9.5, (h, w)).astype(np.float32)
    z[:5] = 0.0  # no return
    z[10, :20] = np.nan
    K = CameraIntrinsics.from_fovy(w, h, 60.0)
    model = CameraNoiseModel(cfg, K, *(np.random.default_rng([7, i]) for i in (1, 2, 3)))
    banded = model.apply({"depth": z}, np.zeros(3))["depth"]
    expected = _whole_frame_depth(z, cfg, np.random.default_rng([7, 3]))
    assert banded.dtype == np.float32 and banded.shape == (h, w)
    assert np.array_equal(banded.view(np.uint32), expected.view(np.uint32))  # bits, signed zeros included
    assert 0.3 < np.mean(banded > 0) < 0.95  # in range, out of range and dropouts all occur
