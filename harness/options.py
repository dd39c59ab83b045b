"""Constructor options of pluggable parts (SLAM systems, navigators): their constructor's signature decides."""

from __future__ import annotations

import inspect


def constructor_params(factory) -> set[str]:
    """Names of the keyword options a class or factory takes."""
    return {k for k in inspect.signature(factory).parameters if k != "self"}


def check_constructor_options(factory, what: str, options: dict) -> None:
    """ValueError naming the first option that `factory` (a `what`, e.g. "SLAM system 'rgbd'") does not
    take; a constructor taking **kwargs accepts any."""
    params = inspect.signature(factory).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    unknown = sorted(set(options) - set(params))
    if unknown:
        valid = ", ".join(k for k in params if k != "self") or "none"
        raise ValueError(f"{what} has no option {unknown[0]!r}; its options: {valid}")
