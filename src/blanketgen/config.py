"""One typed configuration for the whole pipeline, one section per consumer.

Defaults are the dissertation's values (chapter 4) unless a comment says otherwise, so a
run with no config file reproduces the seed's settings. Every field is validated with a
message naming the field and its allowed range; unknown keys are rejected so a misspelt
option in a YAML file is an error, not a silent default.

Sections: ``scene`` (placement), ``cloth`` (the cloth in physical units; ``cloth.backend``
names the solver, ``cloth.blender`` and ``cloth.newton`` hold each solver's own knobs),
``qc`` (when a simulated frame is not kept), ``schedule`` (how work is cut: settling,
segment stride, render chunks, 60 Hz collider), ``render`` (``render.backend``
names the renderer), ``output`` (image size, JPEG quality), ``camera`` (invalid poses).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from blanketgen.plugins import IMPORT_PATH, allowed, registered

# Dotted fields that change speed, not output, and so do not enter the config hash: a run
# may resume on another machine or with other scheduling.
UNHASHED: tuple[str, ...] = (
    "device",
    "render.threads",
    "schedule.chunk_frames",
    "cloth.batch_segments",
    "qc.max_pose2d_offset_px",
)
# Enters the hash. Bump it in every change that alters the output for the same config, and
# say so in CHANGELOG.md: a folder begun under another version is then refused, not mixed.
OUTPUT_VERSION: int = 2


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class SceneConfig(_Strict):
    """Bed and blanket placement (seed 4.3)."""

    bed_gap_m: float = Field(0.02, ge=0.0, le=0.5, description="gap between the farthest body vertex and the bed top")
    bed_size_m: tuple[float, float] = Field((2.2, 1.2), description="bed length x width")
    bed_thickness_m: float = Field(0.3, gt=0.0, le=2.0)
    blanket_size_m: tuple[float, float] = Field((1.9, 1.5), description="blanket length (along the body) x width")
    blanket_offset_m: float = Field(
        0.05, ge=0.0, le=1.0, description="start height above the nearest body vertex, toward the camera"
    )
    blanket_top_margin_m: float = Field(
        0.25, ge=-1.0, le=1.0, description="how far below the head joint the blanket's top edge starts"
    )

    @model_validator(mode="after")
    def _sizes_positive(self) -> SceneConfig:
        for name in ("bed_size_m", "blanket_size_m"):
            value = getattr(self, name)
            if not all(0.1 <= v <= 10.0 for v in value):
                raise ValueError(f"scene.{name} must be two lengths in [0.1, 10] m, got {value}")
        return self


def _registered(kind: str, value: str, group: str) -> str:
    """An entry-point name of ``blanketgen.<group>`` (blanketgen.plugins), or
    ``package.module:Class`` (imported by every worker process)."""
    if value not in registered(group) and not re.fullmatch(IMPORT_PATH, value):
        raise ValueError(f"{kind} {value!r} is not registered; allowed: {allowed(group)}, or package.module:Class")
    return value


class BlenderClothConfig(_Strict):
    """Blender's own cloth solver knobs (``cloth.backend: blender``; blender.settings translates the rest)."""

    quality: int = Field(10, ge=1, le=80, description="cloth solver steps per frame")
    collision_quality: int = Field(
        15,
        ge=1,
        le=80,
        description="collision steps per frame; also sets how fast a body may move "
        "before quality control cuts it (simulate.quality.collider_speed_limit)",
    )
    collision_distance_m: float = Field(
        0.0005,
        gt=0.0,
        le=0.1,
        description="cloth collision distance (distance_min), also "
        "the margin quality control projects blanket vertices out of body and bed by",
    )


class NewtonClothConfig(_Strict):
    """newton VBD's own solver knobs (``cloth.backend: newton``; newton.settings translates the rest)."""

    steps_per_frame: int = Field(
        24, ge=1, le=1000, description="VBD solver steps per video frame (the bodies move every step)"
    )
    max_body_step_m: float = Field(
        0.0025,
        ge=0.0,
        le=0.1,
        description="the furthest any body vertex may move in one solver "
        "step; a segment whose bodies move further takes a whole multiple of steps_per_frame "
        "(0: always steps_per_frame)",
    )
    iterations: int = Field(1, ge=1, le=100, description="VBD iterations per step")
    contact_ke: float = Field(2e5, gt=0.0, le=1e9, description="contact stiffness of body and bed (N/m)")


class ClothConfig(_Strict):
    """The cloth in physical units every backend translates, and each backend's own knobs (dissertation 4.4)."""

    backend: str = Field("blender", description="cloth solver (simulate.registry)")
    grid_quads: int = Field(75, ge=4, le=400, description="quads per side of the simulated blanket")
    collider_thickness_m: float = Field(
        0.015, ge=0.0, le=0.1, description="outer thickness of body and bed colliders (keeps the blanket off the skin)"
    )
    self_collision: bool = Field(
        False, description="each blanket collides with itself (Blender's self collision; newton has none)"
    )
    # Defaults: the Blender values the dissertation's cloth was tuned with, on the default
    # 76 x 76-vertex grid over scene.blanket_size_m (blender.settings turns them back exactly).
    mass_per_area_kg_m2: float = Field(
        20.26666666666667,
        gt=0.0,
        le=1000.0,
        description="the blanket's mass per area of cloth, spread evenly over its vertices",
    )
    stretch_stiffness_n_m: float = Field(
        1e4, ge=0.0, le=1e8, description="membrane stiffness against stretching and compression (N/m)"
    )
    shear_stiffness_n_m: float = Field(
        1e4 / 3,
        ge=0.0,
        le=1e8,
        description="membrane stiffness against shearing (N/m); newton's VBD takes the stretch stiffness for both",
    )
    bend_stiffness_n: float = Field(
        1.0,
        ge=0.0,
        le=1e5,
        description="bending stiffness of a fold: moment per metre of fold "
        "per radian of fold angle (N m / m / rad = N)",
    )
    friction: float = Field(
        0.25, ge=0.0, le=4.0, description="Coulomb friction coefficient of body, bed and props on the cloth"
    )
    air_damping_n_s_m3: float = Field(
        10.133333333333335,
        ge=0.0,
        le=1e4,
        description="air drag on the cloth: force per area per speed (N s/m^3); newton's VBD has none",
    )
    gravity_m_s2: float = Field(
        9.81, ge=0.0, le=50.0, description="gravity magnitude, pointing from the camera toward the bed"
    )
    batch_segments: int = Field(
        1,
        ge=1,
        le=4096,
        description="most segments one simulation task takes: a backend that "
        "batches (newton) steps them as worlds of one model, which fills a GPU (on a CPU it is no "
        "faster); others run them one after the other. The output is the same",
    )
    blender: BlenderClothConfig = BlenderClothConfig()
    newton: NewtonClothConfig = NewtonClothConfig()

    @field_validator("backend")
    @classmethod
    def _backend(cls, value: str) -> str:
        return _registered("cloth.backend", value, "cloth")


class QcConfig(_Strict):
    """Quality control on every simulated frame: the first failing check ends the segment."""

    falloff_distance_m: float = Field(
        0.15, gt=0.0, le=5.0, description="nearest blanket-body distance above which the blanket fell off"
    )
    max_penetration_m: float = Field(
        0.03,
        gt=0.0,
        le=1.0,
        description="deepest blanket vertex inside the body before the segment is cut; shallower ones are projected out",
    )
    max_projected_vertices: int = Field(
        50,
        ge=0,
        le=100000,
        description="blanket vertices per frame that may be projected out of body or bed; more is a solver failure",
    )
    max_stretch: float = Field(
        1.5, gt=1.0, le=100.0, description="99th-percentile grid edge over its rest length before the segment is cut"
    )
    min_blanket_coverage: float = Field(
        0.05,
        ge=0.0,
        le=1.0,
        description="share of the covered person's silhouette under "
        "the blanket below which a frame is not an augmentation (the segment is cut there)",
    )
    max_view_turn_deg: float = Field(
        60.0,
        gt=0.0,
        le=180.0,
        description="turn of the camera's line of sight to the covered "
        "person since the segment's first frame (where the bed was placed facing the camera) "
        "above which the segment ends there and the next starts at once; 180 = never",
    )
    max_pose2d_offset_px: float = Field(
        30.0,
        gt=0.0,
        le=2000.0,
        description="median distance of our projected joints from the "
        "sequence's poses2d (px at a 1920 px longer side) above which the run stops before simulating",
    )


class ScheduleConfig(_Strict):
    """How the work is cut into segments and tasks."""

    settle_frames: int = Field(24, ge=0, le=500, description="frames simulated before the video starts")
    min_segment_stride: int = Field(48, ge=1, le=10000, description="next segment starts at max(end, start + this)")
    use_60hz: bool = Field(True, description="move the collider at 60 Hz from poses_60Hz when the sequence has them")
    chunk_frames: int = Field(
        8, ge=1, le=10000, description="frames per render task (scheduling only: the output does not depend on it)"
    )


class RenderConfig(_Strict):
    """Renderer settings (seed 4.5). The seed used 1000 samples and a 10 s cap on GPUs."""

    backend: str = Field("cycles", description="renderer (render.registry)")
    samples: int = Field(64, ge=1, le=4096)
    time_limit_s: float = Field(10.0, ge=0.0, le=3600.0, description="per-frame cap, 0 = none")
    denoise: bool = False
    subdivision_levels: int = Field(2, ge=0, le=4, description="render-time subdivision of the blanket")
    sheen_weight: float = Field(1.0, ge=0.0, le=1.0)
    specular_ior_level: float = Field(0.16, ge=0.0, le=1.0)
    roughness: float = Field(0.8, ge=0.0, le=1.0)
    sun_strength: float = Field(3.0, ge=0.0, le=100.0)
    world_strength: float = Field(0.6, ge=0.0, le=100.0, description="the uniform grey world's light (render.lighting)")
    threads: int = Field(0, ge=0, le=1024, description="0 = all cores")

    @field_validator("backend")
    @classmethod
    def _backend(cls, value: str) -> str:
        return _registered("render.backend", value, "renderers")


class OutputConfig(_Strict):
    """What the written frames look like."""

    size: tuple[int, int] | None = Field(None, description="output width x height; None = the original size")
    jpeg_quality: int = Field(95, ge=1, le=100)

    @field_validator("size")
    @classmethod
    def _size(cls, value: tuple[int, int] | None) -> tuple[int, int] | None:
        if value is not None and not all(16 <= v <= 8192 for v in value):
            raise ValueError(f"output.size must be width x height in [16, 8192] px, got {value}")
        return value


class CameraConfig(_Strict):
    """Invalid camera poses (3DPW's campose_valid)."""

    max_gap_frames: int = Field(
        6, ge=0, le=300, description="longest run of invalid poses filled by interpolation; longer runs cut the video"
    )


class BlanketGenConfig(_Strict):
    """Everything a run needs besides its input and output paths."""

    scene: SceneConfig = SceneConfig()
    cloth: ClothConfig = ClothConfig()
    qc: QcConfig = QcConfig()
    schedule: ScheduleConfig = ScheduleConfig()
    render: RenderConfig = RenderConfig()
    output: OutputConfig = OutputConfig()
    camera: CameraConfig = CameraConfig()
    body_model: Literal["anny", "smpl"] = "anny"
    smpl_dir: Path | None = None
    seed: int = Field(0, ge=0, le=2**31 - 1)
    max_frames: int | None = Field(None, ge=1, description="cap on original frames per sequence")
    device: str = Field("cpu", description="where backends that can use a GPU run: cpu, cuda or cuda:N")
    cover: Literal["each", "all"] = Field(
        "each",
        description="each: a video per subject, the others uncovered; all: every "
        "subject with a usable pose under its own blanket in one video",
    )
    reference_json: Path | None = Field(
        None, description="HybrIK's 3DPW json folder (or one file): annotations copied from it"
    )

    @field_validator("device")
    @classmethod
    def _device(cls, value: str) -> str:
        if not re.fullmatch(r"cpu|cuda(:\d+)?", value):
            raise ValueError(f"device must be cpu, cuda or cuda:N (a GPU index), got {value!r}")
        return value

    @model_validator(mode="after")
    def _check(self) -> BlanketGenConfig:
        if self.body_model == "smpl" and self.smpl_dir is None:
            raise ValueError(
                "body_model 'smpl' needs smpl_dir: a folder with your SMPL model files (SMPL_NEUTRAL.pkl ...)"
            )
        return self

    def canonical(self) -> dict:
        """What the hash covers and segments.json records: every field at every value, less
        UNHASHED, plus the OUTPUT_VERSION."""
        data = self.model_dump(mode="json")
        for key in UNHASHED:
            *parents, leaf = key.split(".")
            node = data
            for p in parents:
                node = node[p]
            del node[leaf]
        return {**data, "output_version": OUTPUT_VERSION}

    def config_hash(self) -> str:
        """Names the tasks and seeds the blanket colours: equal for equal output."""
        return hashlib.sha256(json.dumps(self.canonical(), sort_keys=True).encode()).hexdigest()

    def with_overrides(self, **overrides: object) -> BlanketGenConfig:
        """A copy with dotted overrides (``{"render.samples": 8}``), validated again; None
        values are left out, so CLI options that were not given change nothing."""
        data = self.model_dump()
        for key, value in overrides.items():
            if value is None:
                continue
            node = data
            *parents, leaf = key.split(".")
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = value
        return load_config_dict(data)


class ConfigError(ValueError):
    """A configuration value outside its allowed range, with the field named."""


def _format_errors(err: ValidationError, source: str) -> str:
    lines = [f"invalid configuration ({source}):"]
    for e in err.errors():
        field = ".".join(str(p) for p in e["loc"]) or "<root>"
        lines.append(f"  {field}: {e['msg']} (got {e.get('input')!r})")
    return "\n".join(lines)


def load_config_dict(data: dict, source: str = "overrides") -> BlanketGenConfig:
    """Validate a nested dict."""
    try:
        return BlanketGenConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_errors(err, source)) from None


def load_config(path: Path | None) -> BlanketGenConfig:
    """Read a YAML config; a missing path gives the seed's defaults."""
    if path is None:
        return BlanketGenConfig()
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"cannot read config {path}: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config {path} must hold a mapping at the top level")
    return load_config_dict(data, source=str(path))
