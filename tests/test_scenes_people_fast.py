"""The people's plain-walk path (no agent near: no checks, one numpy pass for everyone) moves them
exactly as the full per-person step does."""

import mujoco
import numpy as np

import scenes
from scenes.dynamic import Walkers


def _track(walkers: Walkers, model, data, agent_xy, steps: int) -> tuple[np.ndarray, int]:
    """Mocap poses (steps, people, 7) at 100 Hz, and how many updates found someone yielding."""
    out = np.empty((steps, model.nmocap, 7))
    yielding = 0
    for k in range(1, steps + 1):
        walkers.update(model, data, k * 0.01, agent_xy(k))
        out[k - 1, :, :3] = data.mocap_pos
        out[k - 1, :, 3:] = data.mocap_quat
        yielding += any(w > 0 for w in walkers._waited) or any(a is not None for a in walkers._aside_to)
    return out, yielding


def test_plain_walk_equals_the_full_step_bit_for_bit_while_an_agent_crosses_the_people(tmp_path, monkeypatch):
    scene = scenes.generate("office", 5, tmp_path / "s", dynamic=4)
    model = scene.spec.compile()
    routes = scene._walkers.routes
    # an agent that stands on person 0's route where they will be at 3 s: they meet it, wait, step aside
    # or turn round (the full step); the others, and everyone once it has gone at 20 s, walk plainly
    blocker = routes[0].pose_at(3.0)[0][None, :] + 0.05

    def agent(k):
        return blocker if k * 0.01 < 20.0 else None

    fast_calls = []
    real_plain = Walkers._plain_step

    def counted(self, k, dt):
        out = real_plain(self, k, dt)
        fast_calls.append(out is not None)
        return out

    monkeypatch.setattr(Walkers, "_plain_step", counted)
    fast, yielding = _track(Walkers(routes, scene.free_map), model, mujoco.MjData(model), agent, 3000)
    monkeypatch.setattr(Walkers, "_plain_walkers", lambda self, dt, others: np.zeros(len(self.routes), bool))
    full, _ = _track(Walkers(routes, scene.free_map), model, mujoco.MjData(model), agent, 3000)

    assert np.array_equal(fast, full)  # positions and orientations, every update, every person
    assert np.any(fast != fast[0])  # they walked
    n_updates = 3000 * len(routes)
    assert 0.5 * n_updates < sum(fast_calls) < n_updates  # most moves took the plain path, not all
    assert yielding > 50  # someone waited or stood aside for the agent: the full step's rules ran
