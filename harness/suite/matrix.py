"""Suite files: a YAML matrix of scene families x seeds x SLAM systems x navigation modes.

A suite file is loaded with yaml.safe_load only (a tag that would construct a Python object is refused)
and validated with extra="forbid", so a misspelt key is an error, never a silently ignored setting.
Names are checked against the registries at load time, so a suite written for a system that is not
installed fails before anything runs.

    name: smoke
    description: ...
    defaults: {duration_s: 60}          # EpisodeSpec fields for every episode
    matrix:
      - scenes: [apartment, office]
        seeds: [0, 1]                    # or {first: 0, count: 5}
        slam: [oracle, rgbd_vo]
        nav: [tour]
        overrides: {tour_length_m: 10}   # EpisodeSpec fields for this entry (deep-merged)

Seeds: suites score on seeds 0..TRAINING_SEED_MIN-1; seeds >= TRAINING_SEED_MIN are the training range
(anything learned from rendered scenes uses those), and a suite that lists one is refused.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from harness.spec import EpisodeSpec

TRAINING_SEED_MIN = 1000  # seeds >= this are for training (vocabularies, tuning); suites never score on them
_MATRIX_KEYS = {"scene", "seed", "slam", "nav"}
SUITES_DIR = Path(__file__).resolve().parent / "suites"


class SuiteError(ValueError):
    """A suite file or name that cannot be used: one line naming the problem."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SeedRange(_Strict):
    first: int = Field(ge=0)
    count: int = Field(gt=0)


class MatrixEntry(_Strict):
    scenes: list[str] = Field(min_length=1)
    seeds: list[int] | SeedRange
    slam: list[str] = Field(min_length=1)
    nav: list[str] = Field(default_factory=lambda: ["tour"], min_length=1)
    overrides: dict = Field(default_factory=dict, description="EpisodeSpec fields for this entry")

    @field_validator("scenes")
    @classmethod
    def _known_scenes(cls, v: list[str]) -> list[str]:
        import scenes

        return _known("scene", v, scenes.names())

    @field_validator("slam")
    @classmethod
    def _known_slam(cls, v: list[str]) -> list[str]:
        import slam.registry

        return _known("SLAM system", v, slam.registry.names())

    @field_validator("nav")
    @classmethod
    def _known_nav(cls, v: list[str]) -> list[str]:
        import nav.registry

        return _known("navigator", v, nav.registry.names())

    @field_validator("seeds")
    @classmethod
    def _suite_seeds(cls, v):
        seeds = list(range(v.first, v.first + v.count)) if isinstance(v, SeedRange) else list(v)
        if not seeds:
            raise ValueError("no seeds")
        for s in seeds:
            if s < 0:
                raise ValueError(f"seed {s} is negative")
            if s >= TRAINING_SEED_MIN:
                raise ValueError(f"seed {s} is in the training range (>= {TRAINING_SEED_MIN}); "
                                 f"suites score on seeds 0-{TRAINING_SEED_MIN - 1}")
        if len(set(seeds)) != len(seeds):
            raise ValueError("a seed is listed twice")
        return seeds


class SuiteSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    defaults: dict = Field(default_factory=dict, description="EpisodeSpec fields for every episode")
    matrix: list[MatrixEntry] = Field(min_length=1)
    lost_fail_frac: float = Field(0.5, ge=0.0, le=1.0,
                                  description="an episode that reports tracking lost on more than this "
                                              "share of its frames counts as a failure")
    bootstrap_resamples: int = Field(2000, ge=100)
    bootstrap_seed: int = Field(0, ge=0)

    def episodes(self) -> list[EpisodeSpec]:
        """Every episode of the matrix, in file order; SuiteError on an invalid override or a duplicate."""
        out: list[EpisodeSpec] = []
        seen: set[tuple] = set()
        for i, entry in enumerate(self.matrix):
            owned = sorted(_MATRIX_KEYS & (set(self.defaults) | set(entry.overrides)))
            if owned:  # the matrix axes say these; a default or override would fork the pairing by episode
                raise SuiteError(f"suite {self.name}: matrix[{i}]: {owned[0]} is a matrix axis, "
                                 f"not an override (use scenes/seeds/slam/nav)")
            for scene in entry.scenes:
                for seed in entry.seeds:
                    for system in entry.slam:
                        for nav in entry.nav:
                            fields = _deep_merge(_deep_merge(self.defaults, entry.overrides),
                                                 {"scene": scene, "seed": seed, "slam": system, "nav": nav})
                            spec = _episode_spec(fields, f"matrix[{i}]")
                            key = (scene, seed, system, nav)
                            if key in seen:
                                raise SuiteError(f"suite {self.name}: episode {scene} seed {seed} {system} {nav} "
                                                 f"appears twice (matrix[{i}])")
                            seen.add(key)
                            out.append(spec)
        return out

    def digest(self) -> str:
        """8 hex digits over the validated suite: a resumed run must be the same suite."""
        return hashlib.sha1(json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()[:8]


def _known(what: str, values: list[str], valid: list[str]) -> list[str]:
    for v in values:
        if v not in valid:
            raise ValueError(f"unknown {what} {v!r}; valid: {', '.join(valid)}")
    return values


def _deep_merge(base: dict, top: dict) -> dict:
    out = dict(base)
    for k, v in top.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _episode_spec(fields: dict, where: str) -> EpisodeSpec:
    try:
        return EpisodeSpec.model_validate(fields)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "spec"
        raise SuiteError(f"{where}: invalid episode setting {loc}: {err['msg']}") from None


def suite_names() -> list[str]:
    """The suites shipped with the project (harness/suite/suites/*.yaml), sorted."""
    return sorted(p.stem for p in SUITES_DIR.glob("*.yaml"))


def resolve(name_or_file: str | Path) -> Path:
    """A shipped suite's name, or a path to a suite YAML file."""
    p = Path(name_or_file)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise SuiteError(f"suite file not found: {p}")
        return p
    shipped = SUITES_DIR / f"{name_or_file}.yaml"
    if not shipped.is_file():
        raise SuiteError(f"unknown suite {str(name_or_file)!r}; valid: {', '.join(suite_names())} "
                         f"(or a path to a suite .yaml file)")
    return shipped


def load_suite(name_or_file: str | Path) -> SuiteSpec:
    """Load and validate a suite; SuiteError (one line) on anything wrong, before anything is written."""
    import yaml

    path = resolve(name_or_file)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:  # includes a !!python/object tag, which safe_load refuses
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SuiteError(f"{where}: not a safe suite YAML: {problem}") from None
    if not isinstance(data, dict):
        raise SuiteError(f"{path}: expected a mapping with name and matrix, got {type(data).__name__}")
    try:
        suite = SuiteSpec.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "suite"
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        raise SuiteError(f"{path}: {loc}: {msg}") from None
    suite.episodes()  # every override validated now, not when the episode runs
    return suite
