"""Place recognition by a flat bag of binary words: the vocabulary (ORB descriptor centroids trained by
scripts/train_vocabulary.py on frames of training seeds >= 1000 only, shipped as slam/data/orb_vocab.npz)
turns an image's descriptors into a unit-length tf-idf vector; the database scores keyframes by
cosine similarity (a dot product of the stored vectors).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

VOCAB_PATH = Path(__file__).resolve().parent / "data" / "orb_vocab.npz"


class Vocabulary:
    """words (W,32) uint8 packed binary centroids; idf (W,) log(N_images / N_images with the word)."""

    def __init__(self, words: np.ndarray, idf: np.ndarray):
        self.words, self.idf = words, idf.astype(np.float32)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    @staticmethod
    def load(path: Path = VOCAB_PATH) -> "Vocabulary":
        if not Path(path).is_file():
            raise FileNotFoundError(f"no place-recognition vocabulary at {path} (make it with "
                                    "scripts/train_vocabulary.py)")
        with np.load(path) as z:
            return Vocabulary(z["words"], z["idf"])

    def __len__(self) -> int:
        return len(self.words)

    def word_ids(self, desc: np.ndarray) -> np.ndarray:
        """The nearest word (Hamming) of each descriptor (N,32) -> (N,) int."""
        if len(desc) == 0:
            return np.zeros(0, int)
        return np.array([m.trainIdx for m in self._matcher.match(desc, self.words)], dtype=int)

    def bow(self, desc: np.ndarray) -> np.ndarray:
        """Unit tf-idf vector (W,) float32 of one image's descriptors (zeros for none)."""
        v = np.bincount(self.word_ids(desc), minlength=len(self.words)).astype(np.float32) * self.idf
        n = float(np.linalg.norm(v))
        return v / n if n > 0 else v


class PlaceDatabase:
    """Keyframe bag-of-words vectors; query() ranks them by cosine similarity."""

    def __init__(self, n_words: int):
        self._vecs = np.zeros((64, n_words), np.float32)
        self._ids: list[int] = []

    def add(self, kf_id: int, vec: np.ndarray) -> None:
        if len(self._ids) == len(self._vecs):
            self._vecs = np.concatenate([self._vecs, np.zeros_like(self._vecs)])
        self._vecs[len(self._ids)] = vec
        self._ids.append(kf_id)

    def scores(self, vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(keyframe ids, similarity in [0, 1]) of every stored keyframe."""
        n = len(self._ids)
        return np.array(self._ids, int), self._vecs[:n] @ vec

    def query(self, vec: np.ndarray, top: int, exclude=frozenset(), min_score: float = 0.0) -> list[tuple[int, float]]:
        """The `top` best keyframes not in exclude with a score >= min_score, best first (ties: older)."""
        ids, s = self.scores(vec)
        order = np.lexsort((ids, -s))
        out = []
        for i in order:
            if s[i] < min_score or len(out) == top:
                break
            if int(ids[i]) not in exclude:
                out.append((int(ids[i]), float(s[i])))
        return out
