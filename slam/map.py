"""The map of the map-based systems: keyframes, 3-D landmarks and who sees whom (covisibility).

Landmarks live in growable arrays (positions in the world frame, metres; one representative ORB
descriptor; visible/found counters for culling); each keeps its observations {keyframe id: feature
index}. A keyframe keeps its pose T_world_cam (left optical frame), its features, the landmark id of
each feature (-1 for none) and, per feature, the right-image u coordinate (real stereo, or the virtual
one from depth: u_right = u - fx * b / z), NaN where there is none.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slam.frontend import Features


@dataclass
class Keyframe:
    id: int
    frame_index: int
    T_world_cam: np.ndarray
    feats: Features
    u_right: np.ndarray  # (N,) px, NaN where the feature has no depth / right match
    lm_ids: np.ndarray  # (N,) int, -1 where the feature has no landmark
    bow: np.ndarray | None = None  # place-recognition vector (slam.place), unit length
    covis: dict[int, int] = field(default_factory=dict)  # other keyframe id -> shared landmarks


class Map:
    def __init__(self, capacity: int = 4096):
        self.keyframes: list[Keyframe] = []
        self.pos_world = np.zeros((capacity, 3))
        self.desc = np.zeros((capacity, 32), np.uint8)
        self.alive = np.zeros(capacity, bool)
        self.n_visible = np.zeros(capacity, int)
        self.n_found = np.zeros(capacity, int)
        self.first_kf = np.zeros(capacity, int)
        self.obs: list[dict[int, int]] = []

    @property
    def n_landmarks(self) -> int:
        return len(self.obs)

    def _grow(self, n: int) -> None:
        need = self.n_landmarks + n
        if need <= len(self.alive):
            return
        cap = max(need, 2 * len(self.alive))
        for name in ("pos_world", "desc", "alive", "n_visible", "n_found", "first_kf"):
            old = getattr(self, name)
            new = np.zeros((cap,) + old.shape[1:], old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def add_keyframe(self, kf: Keyframe) -> None:
        """Append kf; its features' landmark ids (already observed landmarks) gain it as an observation
        and the covisibility graph is updated."""
        assert kf.id == len(self.keyframes)
        self.keyframes.append(kf)
        for fi in np.flatnonzero(kf.lm_ids >= 0):
            lm = int(kf.lm_ids[fi])
            for other in self.obs[lm]:
                k = self.keyframes[other]
                k.covis[kf.id] = k.covis.get(kf.id, 0) + 1
                kf.covis[other] = kf.covis.get(other, 0) + 1
            self.obs[lm][kf.id] = int(fi)

    def add_landmarks(self, kf: Keyframe, feat_idx: np.ndarray, p_world: np.ndarray) -> np.ndarray:
        """New landmarks first seen by kf (already added) at its features feat_idx; returns their ids."""
        n = len(feat_idx)
        self._grow(n)
        ids = np.arange(self.n_landmarks, self.n_landmarks + n)
        self.pos_world[ids] = p_world
        self.desc[ids] = kf.feats.desc[feat_idx]
        self.alive[ids] = True
        self.n_visible[ids] = 1
        self.n_found[ids] = 1
        self.first_kf[ids] = kf.id
        for lm, fi in zip(ids, feat_idx):
            self.obs.append({kf.id: int(fi)})
        kf.lm_ids[feat_idx] = ids
        return ids

    def add_observation(self, lm: int, kf_id: int, fi: int) -> None:
        """Landmark lm is also seen by the (already added) keyframe kf_id at its feature fi: the
        observation, the feature's landmark id and the covisibility it gives."""
        kf = self.keyframes[kf_id]
        for other in self.obs[lm]:
            if other != kf_id:
                k = self.keyframes[other]
                k.covis[kf_id] = k.covis.get(kf_id, 0) + 1
                kf.covis[other] = kf.covis.get(other, 0) + 1
        self.obs[lm][kf_id] = int(fi)
        kf.lm_ids[fi] = lm

    def erase_landmark(self, lm: int) -> None:
        self.alive[lm] = False
        kfs = list(self.obs[lm])
        for k in kfs:
            self.keyframes[k].lm_ids[self.obs[lm][k]] = -1
        for i, a in enumerate(kfs):  # the covisibility this landmark gave
            for b in kfs[i + 1:]:
                for x, y in ((a, b), (b, a)):
                    c = self.keyframes[x].covis
                    c[y] = c.get(y, 1) - 1
                    if c[y] <= 0:
                        del c[y]
        self.obs[lm] = {}

    def merge_landmark(self, keep: int, drop: int) -> None:
        """Landmark drop is the same point as keep (a loop closure found it again): keep takes drop's
        observations by keyframes that do not see keep yet, and its visible/found counts; drop is erased.
        keep's position (the older map's) stays."""
        if keep == drop or not self.alive[keep] or not self.alive[drop]:
            return
        moved = [(k, f) for k, f in self.obs[drop].items() if k not in self.obs[keep]]
        self.n_visible[keep] += self.n_visible[drop]
        self.n_found[keep] += self.n_found[drop]
        self.erase_landmark(drop)
        for k, f in moved:
            self.add_observation(keep, k, f)

    def cull(self, current_kf: int, min_found_ratio: float = 0.25, young_kfs: int = 3) -> int:
        """Erase landmarks found in under min_found_ratio of the frames that should have seen them, or
        seen by one keyframe only once young_kfs newer keyframes exist. Returns how many were erased."""
        n = self.n_landmarks
        alive = self.alive[:n]
        ratio = self.n_found[:n] / np.maximum(self.n_visible[:n], 1)
        n_obs = np.fromiter((len(o) for o in self.obs), int, n)
        bad = alive & (((self.n_visible[:n] >= 8) & (ratio < min_found_ratio))
                       | ((current_kf - self.first_kf[:n] >= young_kfs) & (n_obs < 2)))
        for lm in np.flatnonzero(bad):
            self.erase_landmark(int(lm))
        return int(bad.sum())

    def local_keyframes(self, kf_id: int, n_covisible: int = 10, n_recent: int = 5) -> list[int]:
        """kf_id, its n_covisible most covisible keyframes and the n_recent newest ones."""
        kf = self.keyframes[kf_id]
        best = sorted(kf.covis.items(), key=lambda kv: (-kv[1], kv[0]))[:n_covisible]
        ids = {kf_id, *(k for k, _ in best), *range(max(0, len(self.keyframes) - n_recent), len(self.keyframes))}
        return sorted(ids)

    def landmarks_of(self, kf_ids) -> np.ndarray:
        """The alive landmark ids any of kf_ids observes, sorted."""
        parts = [k.lm_ids[k.lm_ids >= 0] for k in (self.keyframes[i] for i in kf_ids)]
        if not parts:
            return np.zeros(0, int)
        ids = np.unique(np.concatenate(parts))
        return ids[self.alive[ids]]
