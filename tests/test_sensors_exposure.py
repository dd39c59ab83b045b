"""Camera auto-exposure with lag and vignetting (harness/sensor_models/exposure.py) and its place in the sensor
noise model: a step from a dim to a bright view over-exposes for a few frames, then settles; the
corners are darker by the vignetting strength; everything is seeded and can be switched off."""

from __future__ import annotations

import numpy as np
import pytest

from harness.sensor_models.exposure import MAX_GAIN, MIN_GAIN, AutoExposure, vignette_gain
from harness.sim.sensors import camera_noise_for
from harness.spec import CameraNoiseConfig
from harness.types import CameraIntrinsics

K = CameraIntrinsics(width=160, height=120, fx=104.0, fy=104.0, cx=79.5, cy=59.5)
NO_NOISE = dict(pixel_noise_std=0.0, exposure_s=0.0, depth_dropout_frac=0.0)


def _centre_means(model, frames):
    out = []
    for img in frames:
        o = model.apply({"left": img}, np.zeros(3))["left"]
        out.append(float(o[50:70, 70:90].mean()))
    return np.array(out)


def test_step_into_a_bright_room_over_exposes_then_settles_and_back_under_exposes():
    cfg = CameraNoiseConfig(**NO_NOISE, vignetting=0.0, auto_exposure_tau_s=0.2)
    model = camera_noise_for(cfg, K, seed=3, camera_rate_hz=15.0)
    dim, bright = np.full((120, 160, 3), 40, np.uint8), np.full((120, 160, 3), 160, np.uint8)
    means = _centre_means(model, [dim] * 15 + [bright] * 30 + [dim] * 30)
    target = model.exposure.target_grey
    assert abs(means[14] - target) < 2.0  # settled in the dim corridor
    assert means[15] > 250.0  # the first bright frame is blown out (the gain was set for the dim view)
    assert means[16] > target + 40  # and the next one still over-exposed: the lag
    assert abs(means[44] - target) < 0.1 * target  # settled after 2 s
    assert means[45] < target - 40  # back into the dim view: under-exposed
    assert abs(means[-1] - target) < 0.1 * target
    assert np.all(np.diff(means[16:45]) <= 1e-6)  # it comes down monotonically, no overshoot


def test_vignetting_darkens_corners_by_its_strength():
    g = vignette_gain(120, 160, 0.25)
    assert g[60, 80] == pytest.approx(1.0, abs=1e-3) and g[0, 0] == pytest.approx(0.75, abs=1e-6)
    cfg = CameraNoiseConfig(**NO_NOISE, vignetting=0.25, auto_exposure_tau_s=0.0)
    model = camera_noise_for(cfg, K, seed=0)
    out = model.apply({"left": np.full((120, 160, 3), 200, np.uint8)}, np.zeros(3))["left"].astype(float)
    assert out[0, 0, 0] / out[60, 80, 0] == pytest.approx(0.75, abs=0.02)
    with pytest.raises(ValueError):
        vignette_gain(10, 10, 1.0)


def test_exposure_is_seeded_and_can_be_switched_off():
    cfg = CameraNoiseConfig()
    a, b, c = (camera_noise_for(cfg, K, seed=s) for s in (5, 5, 6))
    assert a.exposure.target_grey == b.exposure.target_grey and a.exposure.tau_s == b.exposure.tau_s
    assert (a.exposure.target_grey, a.exposure.tau_s) != (c.exposure.target_grey, c.exposure.tau_s)
    img = (np.random.default_rng(0).random((120, 160, 3)) * 255).astype(np.uint8)
    assert np.array_equal(a.apply({"left": img}, np.zeros(3))["left"], b.apply({"left": img}, np.zeros(3))["left"])
    off = camera_noise_for(CameraNoiseConfig(**NO_NOISE, vignetting=0.0, auto_exposure_tau_s=0.0), K, seed=5)
    assert off.exposure is None
    assert np.array_equal(off.apply({"left": img}, np.zeros(3))["left"], img)


def test_stereo_eyes_share_one_exposure_and_depth_is_untouched():
    cfg = CameraNoiseConfig(**NO_NOISE, vignetting=0.0)
    model = camera_noise_for(cfg, K, seed=1)
    img = np.full((120, 160, 3), 70, np.uint8)
    z = np.full((120, 160), 2.0, np.float32)
    out = model.apply({"left": img, "right": img.copy(), "depth": z}, np.zeros(3))
    assert np.array_equal(out["left"], out["right"])
    assert not np.array_equal(out["left"], img)  # the exposure did move the grey level to its target
    assert np.allclose(out["depth"], 2.0, atol=0.02)


def test_gain_stays_within_the_camera_range():
    ae = AutoExposure(0.2, 1 / 15, 0.0, np.random.default_rng(0))
    for level in (0, 1, 255):
        for _ in range(40):
            g = ae.next_gain(np.full((48, 64, 3), level, np.uint8))
            assert MIN_GAIN <= g <= MAX_GAIN


def test_a_frame_applied_in_two_parts_takes_one_exposure_step():
    """Live stereo applies left/depth while GL draws the right eye, then the right eye with the gain
    the left metered: the same images, and the same exposure state, as one apply of the whole frame
    (which is what a sensor-log reader does)."""
    cfg = CameraNoiseConfig(auto_exposure_tau_s=0.2, vignetting=0.25)
    whole, split = (camera_noise_for(cfg, K, seed=7) for _ in range(2))
    rng = np.random.default_rng(1)
    for level in (40, 40, 160, 160, 160):
        frame = {"left": np.clip(rng.normal(level, 20, (120, 160, 3)), 0, 255).astype(np.uint8),
                 "right": np.clip(rng.normal(level, 20, (120, 160, 3)), 0, 255).astype(np.uint8),
                 "depth": np.full((120, 160), 2.0, np.float32)}
        w = whole.apply(frame, np.zeros(3))
        s = split.apply({"left": frame["left"], "depth": frame["depth"]}, np.zeros(3))
        s.update(split.apply({"right": frame["right"]}, np.zeros(3), gain=split.last_gain))
        for key in frame:
            assert np.array_equal(w[key], s[key]), key
        assert whole.last_gain == split.last_gain
