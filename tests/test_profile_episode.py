"""scripts/profile_episode.py on a real episode: its timers wrap the calls the loop really makes (it once
crashed silently after the episode was reshaped, and `make bench` runs it), at the rates the loop makes
them, and the causes add up to the loop's own time."""

import importlib.util
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "profile_episode.py"


@pytest.fixture(scope="module")
def profiler():
    spec = importlib.util.spec_from_file_location("profile_episode", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("cpu", [False, True])
def test_profile_splits_a_real_render_free_episode(profiler, cpu):
    p = profiler.profile_episode(frozenset(), 1.0, scene="apartment", seed=0, cpu=cpu)
    assert p["status"] == "timeout" and p["sim_s"] == pytest.approx(1.0)
    calls = p["calls"]
    assert calls["mj_step"] == 600  # one physics step per 1/600 s: every step went through the timer
    assert calls["imu"] == 600 + 200  # accumulated every step, sampled at 200 Hz
    assert calls["fall_check"] == 100 and calls["slam_frame"] == 15 and calls["nav"] == 15
    ms = p["ms_per_sim_s"]
    assert all(v >= 0.0 for k, v in ms.items() if k != "loop_body")
    assert ms["mj_step"] > 0.0 and ms["walker"] > 0.0
    # exclusive times: a nested timed call is not counted twice, so the timed causes fit inside the loop's
    # own time and leave a small rest (the loop's Python), not a negative one
    total = 1e3 * p["loop_clock_s"] / p["sim_s"]
    timed = sum(v for k, v in ms.items() if k != "loop_body")
    assert 0.5 * total < timed < total
    assert -0.05 * total < ms["loop_body"] < 0.3 * total
    assert p["clock"] == ("thread CPU" if cpu else "wall")
