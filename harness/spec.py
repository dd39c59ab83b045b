"""Typed episode configuration: one place for defaults, validated at the edge, written beside results.

An EpisodeSpec is what `hsb run` flags or a --config YAML file describe; spec.yaml in an episode
folder is this model dumped, and reloading it re-runs the same episode bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from harness.physics import PHYSICS_RATE_HZ  # noqa: F401 - re-exported: callers import it from here
from harness.types import ImuNoise


def _registered(name: str, names: list[str], what: str) -> str:
    """name if a registry holds it; else ValueError naming the valid ones."""
    if name not in names:
        raise ValueError(f"unknown {what} {name!r}; valid: {', '.join(names)}")
    return name


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class CameraConfig(_Strict):
    width: int = Field(640, gt=0, le=4096)
    height: int = Field(480, gt=0, le=4096)
    fovy_deg: float = Field(60.0, gt=10.0, lt=170.0)
    rate_hz: float = Field(15.0, gt=0.0, description="frames per second; must divide the physics rate")
    stereo_baseline_m: float = Field(0.08, ge=0.05, le=0.12)


class CameraNoiseConfig(_Strict):
    """Image realism; all on by default with modest values."""

    pixel_noise_std: float = Field(2.0, ge=0.0, description="Gaussian read noise, 8-bit grey levels")
    exposure_s: float = Field(0.008, ge=0.0, description="exposure time for motion blur; 0 = off")
    blur_samples: int = Field(3, ge=1, le=16, description="sub-frames averaged across the exposure")
    depth_noise_coeff: float = Field(
        0.0012, ge=0.0, description="structured-light depth sigma = coeff * z^2 (m, z in m)"
    )
    depth_min_m: float = Field(0.2, gt=0.0)
    depth_max_m: float = Field(8.0, gt=0.0)
    depth_dropout_frac: float = Field(0.002, ge=0.0, le=1.0)
    auto_exposure_tau_s: float = Field(
        0.2, ge=0.0, le=5.0, description="auto-exposure lag time constant, s (seeded +-40 %); 0 = fixed exposure"
    )
    vignetting: float = Field(0.25, ge=0.0, lt=1.0, description="corner brightness loss of the lens (0 = off)")


_IMU_NOISE = ImuNoise()  # the one place the default IMU noise figures live (harness/types.py)


class ImuConfig(_Strict):
    rate_hz: float = Field(200.0, gt=0.0)
    gyro_noise_density: float = Field(_IMU_NOISE.gyro_noise_density, ge=0.0)
    gyro_random_walk: float = Field(_IMU_NOISE.gyro_random_walk, ge=0.0)
    accel_noise_density: float = Field(_IMU_NOISE.accel_noise_density, ge=0.0)
    accel_random_walk: float = Field(_IMU_NOISE.accel_random_walk, ge=0.0)
    initial_gyro_bias_std: float = Field(1.0e-3, ge=0.0, description="rad/s, drawn per episode")
    initial_accel_bias_std: float = Field(2.0e-2, ge=0.0, description="m/s^2, drawn per episode")


class CalibrationErrorConfig(_Strict):
    """What reset(rig) is told versus the truth the renderer uses: the size of each error, its direction
    drawn from the episode seed (harness.sim.rig.nominal_rig_info). Defaults: a factory-calibrated
    head, as README "Sensor realism" sources them; all zero (harness.sim.rig.ideal_rig) = perfect."""

    focal_error_frac: float = Field(0.002, ge=0.0, le=0.2, description="fx, fy each off by this fraction")
    principal_point_error_px: float = Field(0.7, ge=0.0, le=50.0)
    extrinsic_rot_error_deg: float = Field(0.07, ge=0.0, le=10.0, description="left camera vs IMU")
    extrinsic_trans_error_m: float = Field(0.001, ge=0.0, le=0.1, description="left camera vs IMU")
    stereo_rot_error_deg: float = Field(0.03, ge=0.0, le=10.0, description="right camera vs left")
    stereo_trans_error_m: float = Field(0.0002, ge=0.0, le=0.1, description="right camera vs left")
    camera_imu_time_offset_s: float = Field(
        0.002, ge=-0.1, le=0.1, description="camera timestamps = true time + offset"
    )


class RigConfig(_Strict):
    camera: CameraConfig = CameraConfig()
    camera_noise: CameraNoiseConfig = CameraNoiseConfig()
    imu: ImuConfig = ImuConfig()
    calibration_error: CalibrationErrorConfig = CalibrationErrorConfig()

    @model_validator(mode="after")
    def _rates_divide_physics(self) -> "RigConfig":
        for what, rate in (("camera rate", self.camera.rate_hz), ("IMU rate", self.imu.rate_hz)):
            ratio = PHYSICS_RATE_HZ / rate
            if abs(ratio - round(ratio)) > 1e-9:
                raise ValueError(
                    f"{what} {rate:g} Hz does not divide the physics rate {PHYSICS_RATE_HZ:g} Hz "
                    f"(use e.g. 15, 30, 100, 200, 300 Hz)"
                )
        return self


# Settings that change only what is written, never the simulated data or the scores.
_OUTPUT_ONLY_FIELDS = {"record", "rerun"}
_HASHED_WHEN_SET = {"slam_options", "nav_options"}


class EpisodeSpec(_Strict):
    scene: str = "apartment"
    seed: int = Field(0, ge=0)
    robot: str = "hsb_humanoid"
    slam: str = "oracle"
    loop_closure: bool = True
    slam_options: dict[str, Any] = Field(default_factory=dict, description="the SLAM system's constructor "
                                         "options (checked against its signature before the run)")
    nav: str = "tour"
    nav_options: dict[str, Any] = Field(default_factory=dict, description="the navigator's constructor options")
    tour_length_m: float = Field(60.0, gt=0.0)
    goals: int = Field(3, ge=1)
    success_radius_m: float = Field(0.36, gt=0.0, description="Habitat PointNav challenge's 0.36 m")
    planner: str = Field("rrtconnect", description="OMPL planner of --nav ompl (nav/planner.py PLANNERS)")
    dynamic: int = Field(0, ge=0, description="people-like moving obstacles")
    gait: str = "steady"
    look_around_dps: float = Field(0.0, ge=0.0, le=90.0)
    texture_density: float = Field(1.0, ge=0.0, le=4.0)
    duration_s: float = Field(600.0, gt=0.0, description="cap on sim time; a tour ends earlier")
    record: bool = False
    rerun: bool = False
    rig: RigConfig = RigConfig()

    @field_validator("scene", "robot", "slam", "nav", "gait", "planner")
    @classmethod
    def _not_empty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be empty")
        return v

    @field_validator("slam")
    @classmethod
    def _known_slam(cls, v: str) -> str:
        import slam.registry  # names only: no system is imported

        return _registered(v, slam.registry.names(), "SLAM system")

    @field_validator("planner")
    @classmethod
    def _known_planner(cls, v: str) -> str:
        from nav.planner import PLANNERS  # a name table: OMPL itself is imported only to plan

        if v.lower() not in PLANNERS:
            raise ValueError(f"unknown planner {v!r}; valid: {', '.join(PLANNERS)}")
        return v.lower()

    @field_validator("nav")
    @classmethod
    def _known_nav(cls, v: str) -> str:
        import nav.registry

        return _registered(v, nav.registry.names(), "navigator")

    @property
    def episode_id(self) -> str:
        """<scene>-s<seed>-<slam>-<nav>-<hash>: the hash covers every other setting that changes the
        data or the scores (gait, people, look-around, rig, durations, ...), so two runs that differ
        anywhere but in what is written (record, rerun) never share a folder."""
        return f"{self.scene}-s{self.seed}-{self.slam}-{self.nav}-{self.settings_hash}"

    def nav_constructor_options(self) -> dict:
        """Constructor options of the navigator: the spec's planner and seed where its constructor takes
        them (the ompl navigator), overridden by nav_options."""
        import nav.registry
        from harness.options import constructor_params

        params = constructor_params(nav.registry.factory(self.nav))
        given = {k: v for k, v in (("planner", self.planner), ("seed", self.seed)) if k in params}
        return {**given, **self.nav_options}

    def slam_constructor_options(self) -> dict:
        """Constructor options of the SLAM system: slam_options, and loop_closure=False for --no-loop-closure."""
        return {**self.slam_options, **({} if self.loop_closure else {"loop_closure": False})}

    @property
    def settings_hash(self) -> str:
        """8 hex digits of SHA-1 over the spec's data-changing fields as canonical JSON. Option mappings
        are hashed only when set, so that a spec that sets none keeps the id it had before they existed."""
        import hashlib
        import json

        unset = {k for k in _HASHED_WHEN_SET if not getattr(self, k)}
        fields = self.model_dump(mode="json", exclude=_OUTPUT_ONLY_FIELDS | unset)
        return hashlib.sha1(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:8]

    def to_yaml(self) -> str:
        import yaml

        return yaml.safe_dump(self.model_dump(mode="json"), sort_keys=False)

    @staticmethod
    def from_yaml_file(path: Path) -> "EpisodeSpec":
        import yaml

        text = Path(path).read_text()
        data = yaml.safe_load(text) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping of episode settings, got {type(data).__name__}")
        return EpisodeSpec.model_validate(data)
