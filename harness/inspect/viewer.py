"""`hsb view EPISODE_DIR | SUITE_DIR | FILE.rrd`: opens recordings in the rerun viewer, a process of
its own (spawned; hsb returns at once). Without a display it says so, and --web serves the web viewer
on localhost instead (blocking until interrupted)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from harness.inspect.worst import RRD_NAME, worst_recordings


class ViewError(Exception):
    """Nothing to open, or nowhere to open it: one line for the user."""


def recordings_of(target: Path) -> list[Path]:
    """The .rrd files `hsb view target` opens: the file itself, an episode folder's episode.rrd, or
    the worst episodes of a suite run folder (harness.inspect.worst)."""
    target = Path(target)
    if not target.exists():
        raise ViewError(f"{target}: no such file or folder")
    if target.is_file():
        if target.suffix != ".rrd":
            raise ViewError(f"{target}: not a rerun recording (.rrd)")
        return [target]
    if (target / RRD_NAME).is_file():
        return [target / RRD_NAME]
    if (target / "summary.json").is_file():
        try:
            return worst_recordings(target)
        except FileNotFoundError as exc:
            raise ViewError(str(exc)) from None
    if (target / "spec.yaml").is_file():
        raise ViewError(f"{target}: no recording ({RRD_NAME}) in this episode folder; run the episode with --rerun")
    raise ViewError(f"{target}: no recording here: neither an episode folder with {RRD_NAME} nor a suite run with "
                    "summary.json")


def rerun_executable() -> str:
    """The rerun CLI of this environment (installed beside the Python that runs hsb)."""
    local = Path(sys.executable).with_name("rerun")
    exe = str(local) if local.is_file() else shutil.which("rerun")
    if not exe:
        raise ViewError("the rerun viewer is not installed (pip install rerun-sdk)")
    return exe


def has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(target: Path, web: bool = False, port: int = 9090) -> list[Path]:
    """Open target's recordings; returns them. web=True: serve the web viewer on 127.0.0.1:port."""
    files = recordings_of(target)
    exe = rerun_executable()
    if web:
        print(f"serving the rerun web viewer on http://127.0.0.1:{port} (Ctrl-C to stop)", file=sys.stderr)
        subprocess.run([exe, "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port),
                        *map(str, files)], check=False)
        return files
    if not has_display():
        raise ViewError(f"no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset); use "
                        f"`hsb view {target} --web` and open http://127.0.0.1:9090, or copy the .rrd to a desktop")
    subprocess.Popen([exe, *map(str, files)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                     stderr=subprocess.DEVNULL, start_new_session=True)
    return files
