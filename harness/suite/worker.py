"""One suite episode in its own process: `python -m harness.suite.worker EPISODE_DIR`.

Reads EPISODE_DIR/spec.yaml, runs the episode into EPISODE_DIR and exits 0 once metrics.json is written
(a crash inside the episode is a recorded error episode, still exit 0). Any other exit means the process
died before it could record anything; the executor then records the error for it.

A fresh process per episode keeps per-process state out of the results: OMPL's global RNG seeding,
peak-RSS accounting, renderer contexts, module-level caches.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

INTERRUPTED = 130  # exit code of an episode stopped by Ctrl-C


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when the suite that started it dies (a killed suite must not
    leave episodes that finish later and race with a resumed run)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def main(argv: list[str]) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if len(argv) != 1:
        print("usage: python -m harness.suite.worker EPISODE_DIR", file=sys.stderr)
        return 2
    _die_with_parent()
    episode_dir = Path(argv[0])
    if os.getppid() == 1:  # the parent died between fork and prctl
        return 3
    from harness.episode import Episode, EpisodeError
    from harness.spec import EpisodeSpec

    spec = EpisodeSpec.from_yaml_file(episode_dir / "spec.yaml")
    try:
        Episode(spec, episode_dir).run()
    except EpisodeError:
        pass  # recorded: metrics.json says error, events.jsonl holds the traceback
    except KeyboardInterrupt:  # Ctrl-C on the suite: unfinished, not an error; --resume reruns it
        return INTERRUPTED
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
