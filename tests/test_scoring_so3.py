"""harness.metrics.so3: the nearest rotation and its angle, as scipy (and so evo) take them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.metrics.so3 import exp_so3, nearest_rotation, rotation_angle


@pytest.mark.parametrize("eps", [0.0, 1e-9, 1e-7, 1e-5, 1e-3])
def test_nearest_rotation_is_the_polar_factor_and_its_angle_is_scipys(eps):
    rng = np.random.default_rng(7)
    # small angles (RPE-like), ordinary ones, and some within 1e-3 rad of a half turn
    axes = rng.normal(size=(600, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate([rng.uniform(1e-4, 1e-2, 200), rng.uniform(0.0, np.pi, 200), np.pi - rng.uniform(0, 1e-3, 200)])
    A = exp_so3(axes * angles[:, None]) + rng.uniform(-eps, eps, (600, 3, 3))
    U, _, Vt = np.linalg.svd(A)
    np.testing.assert_allclose(nearest_rotation(A), U @ Vt, atol=2e-15)
    theirs = Rotation.from_matrix(A).magnitude()
    np.testing.assert_allclose(rotation_angle(A), theirs, rtol=1e-11, atol=1e-15)
    if eps >= 1e-7:  # the angle of the raw trace and skew part would fail this test: the check's power
        skew = np.stack([A[:, 2, 1] - A[:, 1, 2], A[:, 0, 2] - A[:, 2, 0], A[:, 1, 0] - A[:, 0, 1]], axis=1)
        raw = np.arctan2(0.5 * np.linalg.norm(skew, axis=1), 0.5 * (np.trace(A, axis1=1, axis2=2) - 1.0))
        assert np.max(np.abs(raw - theirs) / theirs) > 1e-9


def test_shapes_are_kept():
    R = exp_so3(np.random.default_rng(1).normal(size=(12, 3)))
    assert rotation_angle(R[0]).shape == () and rotation_angle(R).shape == (12,)
    assert rotation_angle(R.reshape(3, 4, 3, 3)).shape == (3, 4)
    assert nearest_rotation(R.reshape(3, 4, 3, 3)).shape == (3, 4, 3, 3)
