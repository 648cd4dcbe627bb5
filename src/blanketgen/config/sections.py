"""The sections of the configuration other than ``cloth``, and the shared strict base."""

from __future__ import annotations

import re

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from blanketgen.plugins import IMPORT_PATH, allowed, registered


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class SceneConfig(_Strict):
    """Bed and blanket placement (dissertation 4.3)."""

    bed_gap_m: float = Field(0.02, ge=0.0, le=0.5, description="gap between the farthest body vertex and the bed top")
    bed_size_m: tuple[float, float] = Field((2.2, 1.2), description="bed length x width")
    bed_thickness_m: float = Field(0.3, gt=0.0, le=2.0, description="height of the bed cuboid below its top")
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
    projection_margin_m: float = Field(
        0.0005, gt=0.0, le=0.1, description="how far outside the body or bed a blanket vertex found inside is put"
    )
    collision_steps: int = Field(
        15,
        ge=1,
        le=1000,
        description="collision checks per body sample that the speed limit assumes: a body faster than "
        "cloth.collider_thickness_m x this x the sample rate ends the segment (body_too_fast), on every backend",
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
    """Renderer settings (dissertation 4.5). The dissertation used 1000 samples and a 10 s cap on GPUs."""

    backend: str = Field("raster", description="renderer (render.registry): raster (OpenGL) or cycles (Blender)")
    samples: int = Field(64, ge=1, le=4096, description="Cycles samples per pixel")
    time_limit_s: float = Field(10.0, ge=0.0, le=3600.0, description="per-frame cap, 0 = none")
    denoise: bool = Field(False, description="run Cycles' denoiser on the blanket render")
    subdivision_levels: int = Field(2, ge=0, le=4, description="render-time subdivision of the blanket")
    raster_cell_px: float = Field(
        10.0,
        ge=0.0,
        le=1000.0,
        description="raster backend: subdivide each blanket only until its cells' median edge on screen is "
        "at most this many pixels (at least 1 level, at most subdivision_levels); 0 = always subdivision_levels",
    )
    sheen_weight: float = Field(1.0, ge=0.0, le=1.0, description="the blanket material's sheen (Principled BSDF)")
    specular_ior_level: float = Field(
        0.16, ge=0.0, le=1.0, description="the blanket material's specular level (Principled BSDF)"
    )
    roughness: float = Field(0.8, ge=0.0, le=1.0, description="the blanket material's roughness (Principled BSDF)")
    sun_strength: float = Field(3.0, ge=0.0, le=100.0, description="the sun light's strength (render.lighting)")
    world_strength: float = Field(0.6, ge=0.0, le=100.0, description="the uniform grey world's light (render.lighting)")
    threads: int = Field(0, ge=0, le=1024, description="0 = all cores")

    @field_validator("backend")
    @classmethod
    def _backend(cls, value: str) -> str:
        return _registered("render.backend", value, "renderers")


class OutputConfig(_Strict):
    """What the written frames look like."""

    size: tuple[int, int] | None = Field(None, description="output width x height; None = the original size")
    jpeg_quality: int = Field(95, ge=1, le=100, description="quality of the written JPEG frames")
    layers: bool = Field(
        False,
        description="also write each frame's blanket as a straight-alpha RGBA PNG under OUT/layers/ "
        "(bodies and bed held out), which `blanketgen composite` turns back into the frames",
    )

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
