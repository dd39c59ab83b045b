"""What produced a result: written into every metrics.json so `hsb compare` can refuse a mismatch."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import harness

KEY_PACKAGES = ("mujoco", "numpy", "scipy", "opencv-python-headless", "gtsam", "ompl", "ruckig", "rerun-sdk")


def package_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in KEY_PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def system_version(obj) -> str | None:
    """A SLAM system's or navigator's own `version` (a class attribute it may declare), else None."""
    v = getattr(obj, "version", None)
    return None if v is None else str(v)


def versions(scenes_version: str, walker_version: str, slam: str | None = None, nav: str | None = None) -> dict:
    """versions.* of metrics.json; slam, nav: the SLAM system's and the navigator's own versions."""
    from harness.sim import SENSORS_VERSION

    return {
        "project": harness.__version__,
        "scenes": scenes_version,
        "walker": walker_version,
        "sensors": SENSORS_VERSION,
        "packages": package_versions(),
        "slam": slam,
        "nav": nav,
    }
