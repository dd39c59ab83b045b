"""Head statistics on synthetic trajectories whose answers are known in closed form."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robots.head_stats import head_statistics


def _traj(f_bob=2.0, amp=0.01, yaw_rate=0.3, seconds=10.0, rate=200.0):
    t = np.arange(0.0, seconds, 1.0 / rate)
    p = np.zeros((len(t), 3))
    p[:, 0] = 0.5 * t
    p[:, 2] = 1.6 + amp * np.sin(2 * np.pi * f_bob * t)
    R = Rotation.from_euler("z", (yaw_rate * t)[:, None]).as_matrix().reshape(-1, 3, 3)
    return t, p, R


def test_bob_acceleration_yaw_rate_and_step_frequency():
    t, p, R = _traj()
    td = np.arange(0.5, 10.0, 0.5)  # a touchdown every 0.5 s = 2 Hz
    s = head_statistics(t, p, R, td)
    assert set(s) == {"head_bob_p2p_m", "head_pitch_rate_p95_dps", "head_yaw_rate_p95_dps",
                      "head_vert_acc_p95_g", "step_freq_hz"}
    assert s["head_bob_p2p_m"] == pytest.approx(0.02, rel=0.05)
    # |a| of a 2 Hz, 1 cm sine peaks at 1.58 m/s^2; its 95th percentile is 0.997 of the peak
    assert s["head_vert_acc_p95_g"] == pytest.approx(0.01 * (2 * np.pi * 2.0) ** 2 * 0.997 / 9.81, rel=0.03)
    assert s["head_yaw_rate_p95_dps"] == pytest.approx(np.degrees(0.3), rel=1e-6)
    assert s["head_pitch_rate_p95_dps"] == pytest.approx(0.0, abs=1e-6)
    assert s["step_freq_hz"] == pytest.approx(2.0)


def test_noise_above_10_hz_is_filtered_out_of_the_acceleration():
    t, p, R = _traj(amp=0.0)
    p[:, 2] += 0.0005 * np.sin(2 * np.pi * 40.0 * t)  # 40 Hz jitter: 3.2 m/s^2 raw
    s = head_statistics(t, p, R, [])
    assert s["head_vert_acc_p95_g"] < 0.02
    assert s["step_freq_hz"] == 0.0


def test_bad_input_is_named():
    t, p, R = _traj()
    with pytest.raises(ValueError, match="lengths differ"):
        head_statistics(t[:-1], p, R, [])
    with pytest.raises(ValueError, match="Hz"):
        head_statistics(t[::10], p[::10], R[::10], [])
