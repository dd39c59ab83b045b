"""The worst episodes of a suite run, for `hsb view SUITE_DIR`: ranked by final ATE (largest first),
then the failed episodes that have no ATE; only episodes that have an episode.rrd."""

from __future__ import annotations

import json
from pathlib import Path

RRD_NAME = "episode.rrd"
N_WORST = 4


def worst_episodes(summary: dict) -> list[dict]:
    """summary.json's episodes, worst first: by slam.ate_rmse_m descending; episodes without one
    (a fall in the first metres, an error, tracking lost) follow, failures before the rest."""
    def key(e: dict):
        ate = e.get("metrics", {}).get("slam.ate_rmse_m")
        return (ate is None, -(ate or 0.0), e.get("failure") is None, e["id"])

    return sorted(summary.get("episodes", []), key=key)


def worst_recordings(run_dir: Path, n: int = N_WORST) -> list[Path]:
    """episode.rrd of the n worst episodes of the suite run in run_dir that have one.
    FileNotFoundError when there is no summary.json or no episode has a recording."""
    run_dir = Path(run_dir)
    path = run_dir / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no summary.json (not a finished suite run)")
    found = [run_dir / e["id"] / RRD_NAME for e in worst_episodes(json.loads(path.read_text()))]
    found = [p for p in found if p.is_file()][:n]
    if not found:
        raise FileNotFoundError(f"{run_dir}: no episode of this suite has a recording ({RRD_NAME}); "
                                "run the suite with rerun: true in its defaults")
    return found
