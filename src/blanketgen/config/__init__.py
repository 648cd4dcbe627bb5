"""One typed configuration for the whole pipeline, one section per consumer.

Defaults are the dissertation's values (chapter 4) unless a comment says otherwise, so a
run with no config file reproduces the dissertation's settings. Every field is validated with a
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
from pydantic import Field, ValidationError, field_validator, model_validator

from blanketgen.config.cloth import BlenderClothConfig, ClothConfig, NewtonClothConfig
from blanketgen.config.sections import (
    CameraConfig,
    OutputConfig,
    QcConfig,
    RenderConfig,
    SceneConfig,
    ScheduleConfig,
    _Strict,
)

# Dotted fields that change speed, not output, and so do not enter the config hash: a run
# may resume on another machine or with other scheduling.
UNHASHED: tuple[str, ...] = (
    "device",
    "render.threads",
    "schedule.chunk_frames",
    "cloth.batch_segments",
    "cloth.newton.cpu_threads",
    "qc.max_pose2d_offset_px",
)
# Enters the hash. Bump it in every change that alters the output for the same config, and
# say so in CHANGELOG.md: a folder begun under another version is then refused, not mixed.
OUTPUT_VERSION: int = 6


class BlanketGenConfig(_Strict):
    """Everything a run needs besides its input and output paths."""

    scene: SceneConfig = SceneConfig()
    cloth: ClothConfig = ClothConfig()
    qc: QcConfig = QcConfig()
    schedule: ScheduleConfig = ScheduleConfig()
    render: RenderConfig = RenderConfig()
    output: OutputConfig = OutputConfig()
    camera: CameraConfig = CameraConfig()
    body_model: Literal["anny", "smpl", "smplx"] = Field(
        "anny", description="the body mesh: anny (built in), SMPL or SMPL-X (your files; SMPL-X for SMPL-X datasets)"
    )
    smpl_dir: Path | None = Field(
        None, description="folder of your SMPL model files (SMPL_NEUTRAL.pkl ...; SMPLX_NEUTRAL.npz ... for smplx)"
    )
    seed: int = Field(
        0, ge=0, le=2**31 - 1, description="the random seed: blanket colours, and synth's subjects and motion"
    )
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
        if self.body_model == "smplx" and self.smpl_dir is None:
            raise ValueError(
                "body_model 'smplx' needs smpl_dir: a folder with your SMPL-X model files (SMPLX_NEUTRAL.npz ...)"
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
    """Read a YAML config; a missing path gives the defaults."""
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


__all__ = [  # the section models are re-exported for the callers that build them
    "OUTPUT_VERSION",
    "UNHASHED",
    "BlanketGenConfig",
    "BlenderClothConfig",
    "CameraConfig",
    "ClothConfig",
    "ConfigError",
    "NewtonClothConfig",
    "OutputConfig",
    "QcConfig",
    "RenderConfig",
    "SceneConfig",
    "ScheduleConfig",
    "load_config",
    "load_config_dict",
]
