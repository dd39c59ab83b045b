"""The systems built on KeyframeSlam (rgbd, stereo, vio, mono) override its hooks: an override must
take every argument the base method takes, in the same places, since KeyframeSlam calls its hooks
positionally. (A merge once added keyframe_slam's `feat_lm` argument to `_close_loop_edge` while vio
and mono kept the old signature: every loop closure of theirs raised TypeError, and no short test walk
closes a loop, so nothing else caught it.)"""

from __future__ import annotations

import inspect

import pytest

from slam import registry
from slam.keyframe_slam import KeyframeSlam

SYSTEMS = [n for n in ("rgbd", "stereo", "vio", "mono") if n in registry.names()]


def _positional(fn) -> list[inspect.Parameter]:
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return [p for p in inspect.signature(fn).parameters.values() if p.kind in kinds]


def _overrides(cls) -> list[str]:
    """Names of KeyframeSlam's private hooks (called positionally from inside it) that cls or a class
    between them redefines; constructors and the public interface are called with keywords."""
    out = []
    for name, base_fn in inspect.getmembers(KeyframeSlam, inspect.isfunction):
        if not name.startswith("_") or name.startswith("__"):
            continue
        fn = getattr(cls, name, None)
        if fn is not None and fn is not base_fn and inspect.isfunction(fn):
            out.append(name)
    return out


@pytest.mark.parametrize("name", SYSTEMS)
def test_keyframe_slam_overrides_take_the_base_arguments(name):
    cls = registry.factory(name)
    assert issubclass(cls, KeyframeSlam)
    checked = _overrides(cls)
    for meth in checked:
        base, over = _positional(getattr(KeyframeSlam, meth)), _positional(getattr(cls, meth))
        has_varargs = any(p.kind is inspect.Parameter.VAR_POSITIONAL
                          for p in inspect.signature(getattr(cls, meth)).parameters.values())
        assert has_varargs or len(over) >= len(base), f"{cls.__name__}.{meth} takes fewer arguments than KeyframeSlam's"
        for b, o in zip(base, over):
            assert b.name == o.name, f"{cls.__name__}.{meth}: argument {o.name!r} where KeyframeSlam has {b.name!r}"
        for o in over[len(base):]:
            assert o.default is not inspect.Parameter.empty, f"{cls.__name__}.{meth}: extra argument {o.name!r} needs a default"
    if name in ("vio", "mono"):
        assert "_close_loop_edge" in checked  # the hook that broke: the test must look at it
