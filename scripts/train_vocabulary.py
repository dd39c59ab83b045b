"""Train the place-recognition vocabulary of slam/place.py on frames of TRAINING seeds only.

Walks each scene family on training seeds (>= 1000; suites score on seeds < 1000) with the default rig,
takes the ORB descriptors (slam.frontend.OrbFrontend, as the systems extract them) of every
`--every`-th left frame, clusters them into `--words` binary words by k-majority (assign each
descriptor to its nearest word by Hamming distance, then set each bit of a word to the majority of its
members; a seeded random start), and writes the words and their idf weights to slam/data/orb_vocab.npz.

    python scripts/train_vocabulary.py [--seeds 1000 1001] [--duration 30] [--words 1000]
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from harness.atomic import write_bytes_atomic  # noqa: E402
from harness.episode import Episode  # noqa: E402
from harness.spec import EpisodeSpec  # noqa: E402
from slam.frontend import OrbFrontend  # noqa: E402
from slam.place import VOCAB_PATH  # noqa: E402

TRAINING_SEED_MIN = 1000


def collect(families: list[str], seeds: list[int], duration_s: float, every: int) -> list[np.ndarray]:
    """ORB descriptors per sampled frame, from tour walks of each family x training seed."""
    front = OrbFrontend()
    images: list[np.ndarray] = []

    def hook(frame):
        if frame.index % every == 0 and frame.left is not None:
            images.append(front.extract(frame.left).desc)

    for family in families:
        for seed in seeds:
            t0 = time.perf_counter()
            spec = EpisodeSpec(scene=family, seed=seed, duration_s=duration_s)
            with tempfile.TemporaryDirectory() as tmp:
                Episode(spec, Path(tmp) / "ep", extra_streams=frozenset({"left"}), frame_hook=hook).run()
            print(f"{family} seed {seed}: {len(images)} images so far ({time.perf_counter() - t0:.0f} s)", flush=True)
    return images


def k_majority(desc: np.ndarray, k: int, iterations: int, seed: int = 0) -> np.ndarray:
    """k binary words (k,32) uint8 clustering desc (N,32) by Hamming distance."""
    rng = np.random.default_rng(seed)
    words = desc[rng.choice(len(desc), k, replace=False)].copy()
    bits = np.unpackbits(desc, axis=1)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    for it in range(iterations):
        assign = np.array([m.trainIdx for m in matcher.match(desc, words)])
        counts = np.bincount(assign, minlength=k)
        sums = np.zeros((k, 256))
        np.add.at(sums, assign, bits)
        filled = counts > 0
        words[filled] = np.packbits(sums[filled] * 2 > counts[filled, None], axis=1)
        # an empty word restarts at a random descriptor so that all k stay in use
        words[~filled] = desc[rng.choice(len(desc), int((~filled).sum()), replace=False)]
        print(f"k-majority iteration {it + 1}/{iterations}: {int((~filled).sum())} empty words", flush=True)
    return words


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="+", default=["apartment", "office", "warehouse", "corridor"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1000])
    ap.add_argument("--duration", type=float, default=30.0, help="sim seconds of walking per seed")
    ap.add_argument("--every", type=int, default=5, help="take every N-th frame")
    ap.add_argument("--words", type=int, default=1000)
    ap.add_argument("--iterations", type=int, default=12)
    ap.add_argument("--max-descriptors", type=int, default=150_000)
    ap.add_argument("--out", type=Path, default=VOCAB_PATH)
    a = ap.parse_args(argv)
    if min(a.seeds) < TRAINING_SEED_MIN:
        print(f"train_vocabulary: seed {min(a.seeds)} is a test seed; use seeds >= {TRAINING_SEED_MIN}",
              file=sys.stderr)
        return 2
    images = collect(a.families, a.seeds, a.duration, a.every)
    desc = np.concatenate(images)
    rng = np.random.default_rng(1)
    if len(desc) > a.max_descriptors:
        desc = desc[rng.choice(len(desc), a.max_descriptors, replace=False)]
    words = k_majority(desc, a.words, a.iterations)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    # idf: log(images / images containing the word), over the sampled training images
    df = np.zeros(len(words))
    for d in images:
        df[np.unique([m.trainIdx for m in matcher.match(d, words)])] += 1
    idf = np.log(len(images) / np.maximum(df, 1.0))
    buf = io.BytesIO()
    np.savez_compressed(buf, words=words, idf=idf.astype(np.float32), seeds=np.array(a.seeds),
                        families=np.array(a.families))
    write_bytes_atomic(a.out, buf.getvalue())
    print(f"wrote {a.out}: {len(words)} words from {len(desc)} descriptors of {len(images)} images "
          f"({a.out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
