"""One generated video (a segment) as a scene: who is covered, where everyone is, where the
bed and the blankets go. The two kinds of work on it are ``runner.simulation`` (the cloth
with quality control on every frame) and ``runner.rendering`` (render, composite, label).

``--cover each`` (the dissertation's): a segment covers one subject, ``p``; the others are
colliders left uncovered. ``--cover all``: ``p`` is ``ALL`` and every subject with a
usable pose at the segment's first frame lies under its own blanket; the segment's frames
end where any covered subject's usable run ends.

Everything here is a pure function of (sequence context, config, subject, start, run
end): each worker recomputes the same scene.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from blanketgen.camera import pin_extrinsics
from blanketgen.config import BlanketGenConfig, ClothConfig, QcConfig, RenderConfig
from blanketgen.datasets.pw3d import DatasetError
from blanketgen.runner.context import SequenceContext, smpl_poses
from blanketgen.runner.tasks import ALL
from blanketgen.runner.views import View, front_view
from blanketgen.scene.placement import Frame3, ScenePlan, plan_on_bed, plan_scene, plan_scene_all
from blanketgen.scene.props import Prop, pillow


def segment_rng(seed: int, seq: str, subject: int, start: int, config_hash: str = "") -> np.random.Generator:
    """Deterministic per-video randomness from (seed, sequence, subject, start, config)."""
    tag = subject if subject >= 0 else 2**32 - 1  # --cover all: a tag no subject index has
    return np.random.default_rng([seed, zlib.crc32(seq.encode()), tag, start, int(config_hash[:8] or "0", 16)])


Section = TypeVar("Section", ClothConfig, QcConfig, RenderConfig)


def sequence_settings(ctx: SequenceContext, section: Section, name: str) -> Section:
    """A config section as this sequence uses it: the run's, with a synthetic sequence's own
    values over them (its scene's ``cloth``, ``qc`` or ``render``: a blanket preset, BIP
    half's coverage floor, the lighting)."""
    own = ctx.seq.scene.section(name) if ctx.seq.scene is not None else None
    if not own:
        return section
    try:
        return type(section).model_validate({**section.model_dump(), **own})
    except ValidationError as err:
        raise DatasetError(
            f"{ctx.seq.path}: blanketgen_scene['{name}'] is not a valid {name} section ({err.errors()[0]['msg']})"
        ) from None


def frames_hash(cfg: BlanketGenConfig) -> str:
    """The config hash less output.layers, which adds files but does not change the frames."""
    return cfg.model_copy(update={"output": cfg.output.model_copy(update={"layers": False})}).config_hash()


def blanket_colors(
    cfg: BlanketGenConfig,
    seq: str,
    subject: int,
    start: int,
    count: int,
    preset: tuple[float, float, float] | None = None,
) -> list[tuple[float, float, float]]:
    """Base colours, uniform in RGB per blanket (dissertation 4.5), fixed by the seed and the video;
    a synthetic sequence's blanket preset (``preset``, its RGB) when it has one."""
    if preset is not None:
        return [(float(preset[0]), float(preset[1]), float(preset[2]))] * count
    rng = segment_rng(cfg.seed, seq, subject, start, frames_hash(cfg))
    return [(float(r), float(g), float(b)) for r, g, b in rng.uniform(0.0, 1.0, (count, 3))]


def usable(ctx: SequenceContext, q: int) -> np.ndarray:
    """Frames subject q can be simulated in: a usable camera, not moving too fast."""
    return ctx.tracks[q].usable & ~ctx.fast[q]


def covered_subjects(ctx: SequenceContext, p: int, start: int) -> list[int]:
    return [p] if p != ALL else [q for q in range(len(ctx.bodies)) if usable(ctx, q)[start]]


def covered_end(ctx: SequenceContext, covered: list[int], start: int, run_end: int) -> int:
    """The first frame from ``start`` at which some covered subject is no longer usable."""
    end = run_end
    for q in covered:
        off = np.where(~usable(ctx, q)[start:run_end])[0]
        if len(off):
            end = min(end, start + int(off[0]))
    return end


@dataclass
class SegmentScene:
    """The pinned scene of one segment over its candidate frames [start, end)."""

    frames: np.ndarray
    covered: list[int]  # subjects under a blanket; the first is pinned at the origin
    bodies: list[tuple[int, np.ndarray, np.ndarray]]  # every subject: (q, pinned (T, V, 3), faces), covered first
    E: np.ndarray  # (T, 4, 4) pinned cameras
    plan: ScenePlan
    blankets: list[np.ndarray]  # rest grid per covered subject
    root: np.ndarray  # (T, 3) the world point each frame is pinned at (pinned = world - root)
    # Every view's pinned cameras (T, 4, 4), by view; E is the reference view's, the one the
    # bed was placed from (runner.views.front_view; the only view of most sequences).
    view_E: list[np.ndarray] = field(default_factory=list)
    reference: int = 0

    @property
    def verts(self) -> np.ndarray:
        return self.bodies[0][1]


def segment_scene(ctx: SequenceContext, cfg: BlanketGenConfig, p: int, start: int, run_end: int) -> SegmentScene:
    covered = covered_subjects(ctx, p, start)
    if not covered:
        raise ValueError(f"{ctx.seq.name} frame {start}: no subject to cover")
    end = covered_end(ctx, covered, start, run_end) if p == ALL else run_end
    frames = np.arange(start, end)
    pin = covered[0]
    bed = world_bed(ctx)
    props = world_props(ctx)
    # The subject's pelvis each frame; with a bed of its own (a synthetic scene) the first
    # frame's, so that the bed, fixed in the world, stays fixed in the pinned frame too.
    root = (
        ctx.bodies[pin].joints[frames, 0]
        if bed is None
        else np.repeat(ctx.bodies[pin].joints[frames[:1], 0], len(frames), 0)
    )
    views = ctx.views or [View(ctx.seq, ctx.K, ctx.lens, ctx.tracks)]
    ref = reference_view(ctx, pin, start)
    view_E = [pin_extrinsics(v.tracks[pin].extrinsics[frames], root) for v in views]
    E = view_E[ref]
    order = covered + [q for q in range(len(ctx.bodies)) if q not in covered]
    bodies = [
        (q, ctx.bodies[q].vertices[frames] - root[:, None].astype(np.float32), ctx.bodies[q].faces) for q in order
    ]
    joints = {q: ctx.bodies[q].joints[frames] - root[:, None] for q in covered}
    bip = ctx.seq.scene.bip if ctx.seq.scene is not None and ctx.seq.scene.bip is not None else "full"
    if bed is not None and p != ALL:
        frame, size, thickness = bed
        plan = plan_on_bed(
            bodies[0][1],
            joints[p],
            Frame3(frame.origin - root[0], frame.axes),
            size,
            thickness,
            cfg.scene,
            cfg.cloth.grid_quads,
            bip,
        )
        plan = replace(plan, props=tuple(prop.shifted(-root[0]) for prop in props))
        return SegmentScene(frames, covered, bodies, E, plan, [plan.blanket_vertices], root, view_E, ref)
    if p != ALL:
        plan = plan_scene(bodies[0][1], joints[p], E, cfg.scene, cfg.cloth.grid_quads, bip)
        return SegmentScene(frames, covered, bodies, E, plan, [plan.blanket_vertices], root, view_E, ref)
    plan, grids = plan_scene_all(
        [(bodies[k][1], joints[q]) for k, q in enumerate(covered)], E, cfg.scene, cfg.cloth.grid_quads
    )
    return SegmentScene(frames, covered, bodies, E, plan, grids, root, view_E, ref)


def reference_view(ctx: SequenceContext, q: int, start: int) -> int:
    """The view the bed of subject q's segment from ``start`` is placed from: the camera that
    sees the subject most squarely from the front at that frame (SMPL's body faces +Z at
    rest); the sequence's own camera when it has no other."""
    if len(ctx.views) <= 1:
        return 0
    forward = Rotation.from_rotvec(smpl_poses(ctx.seq.subjects[q])[start, :3]).apply([0.0, 0.0, 1.0])
    return front_view(ctx.views, q, start, ctx.bodies[q].joints[start, 0], forward)


def world_props(ctx: SequenceContext) -> list[Prop]:
    """A synthetic sequence's furniture on its bed, in world coordinates: its scene's pillow,
    oriented by its bed."""
    scene = ctx.seq.scene
    if scene is None or scene.pillow is None or scene.bed is None:
        return []
    spec, bed = scene.pillow, scene.bed
    return [
        pillow(
            np.asarray(spec.centre, float),
            np.asarray(bed.head_axis, dtype=np.float64),
            -np.asarray(bed.down, dtype=np.float64),
            spec.size,
        )
    ]


def world_bed(ctx: SequenceContext) -> tuple[Frame3, tuple[float, float], float] | None:
    """A synthetic sequence's own bed (its scene's ``bed``, in world coordinates), or None:
    the bed is then placed under the body (scene.placement.plan_scene)."""
    bed = ctx.seq.scene.bed if ctx.seq.scene is not None else None
    if bed is None:
        return None
    u, n = np.asarray(bed.head_axis, dtype=np.float64), np.asarray(bed.down, dtype=np.float64)
    return Frame3(np.asarray(bed.centre, dtype=np.float64), np.stack([u, np.cross(n, u), n])), bed.size, bed.thickness
