"""Simulating segments: pin each one's first covered subject at the origin, place bed and
blankets (runner.scene), run the cloth backend (several segments at once where it batches)
with quality control on every frame (simulate.qc: the first failing check ends the segment
there)."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from blanketgen.annotate.segments import SegmentOutcome
from blanketgen.config import BlanketGenConfig
from blanketgen.runner.context import SequenceContext, collider_samples
from blanketgen.runner.scene import covered_end, segment_scene, sequence_settings, world_bed
from blanketgen.runner.tasks import ALL
from blanketgen.simulate.base import (
    BatchClothSimulator,
    BlanketInit,
    ClothJob,
    ClothSimulator,
    Collider,
    FrameCallback,
)
from blanketgen.simulate.contact import merge
from blanketgen.simulate.qc import FrameQC
from blanketgen.simulate.segments import EndReason

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Simulated:
    """A simulated segment: its outcome, the blankets it kept and the solver's seconds."""

    outcome: SegmentOutcome
    blanket: np.ndarray  # (end - start, M, 3) float32, pinned frame; (end - start, B, M, 3) for --cover all
    seconds: float
    # Per view (runner.views), the first frame it does not show and why: the segment's own
    # end, or earlier where the blanket stops covering the subject in that camera.
    views: tuple[tuple[int, str], ...] = ()


@dataclass
class PreparedSegment:
    """A segment's cloth job with its quality-control callback, before any solver ran; the
    callback keeps the frames that pass, ``outcome`` reads them when the solver is done."""

    job: ClothJob
    on_frame: FrameCallback
    outcome: Callable[[float], Simulated]  # the solver's seconds -> the simulated segment


def prepare_segment(
    ctx: SequenceContext,
    cfg: BlanketGenConfig,
    p: int,
    start: int,
    run_end: int,
    on_chunk: Callable[[int, np.ndarray], None] | None = None,
) -> PreparedSegment:
    """on_chunk(first, blankets) is called each time schedule.chunk_frames more frames have
    passed quality control, so their rendering can start while the cloth goes on."""
    sc = segment_scene(ctx, cfg, p, start, run_end)
    pin = sc.covered[0]
    sub = ctx.substeps
    root = sc.root
    between = ctx.between_samples()
    mid = between[pin]
    root_mid = mid.joints[sc.frames, 0] if mid is not None and world_bed(ctx) is None else root
    colliders = [
        Collider(q, collider_samples(ctx.bodies[q], between[q], sc.frames, root, root_mid), f, ctx.bodies[q].face_parts)
        for q, _, f in sc.bodies
    ]
    plan = sc.plan
    named = [(f"person_{q}", v, f) for q, v, f in sc.bodies]
    qc = sequence_settings(ctx, cfg.qc, "qc")
    ref_K = ctx.views[sc.reference].K if ctx.views else ctx.K  # the camera the bed was placed from
    checks = [
        FrameQC(
            qc,
            qc.projection_margin_m,
            plan,
            [named[k]] + named[:k] + named[k + 1 :],
            K=ref_K,
            cameras=sc.E,
            roots=ctx.bodies[q].joints[sc.frames, 0] - root,
            render_levels=cfg.render.subdivision_levels,
        )
        for k, q in enumerate(sc.covered)
    ]
    # The other views judge coverage on their own (the first covered subject's): a view whose
    # camera stops seeing the blanket over the subject ends its video there, the others go on.
    others = {
        v: FrameQC(qc, qc.projection_margin_m, plan, named, K=view.K, cameras=sc.view_E[v])
        for v, view in enumerate(ctx.views)
        if v != sc.reference
    }
    view_end: dict[int, int] = {}
    resolved: list[np.ndarray] = []  # blankets per kept frame, pushed out of the bodies and the bed where needed

    def on_frame(i: int, blankets: np.ndarray) -> bool:
        kept = []
        for check, b in zip(checks, blankets, strict=True):
            k = check.check(i, b)
            if k is None:
                return False
            kept.append(k)
        for check in checks:
            check.commit()
        for v, other in others.items():
            if v not in view_end and other.coverage(i, kept[0]) < qc.min_blanket_coverage:  # NaN: not in view, kept
                view_end[v] = start + len(resolved)
        resolved.append(np.stack(kept) if p == ALL else kept[0])
        size = cfg.schedule.chunk_frames
        if on_chunk is not None and len(resolved) % size == 0:
            on_chunk(len(resolved) - size, np.stack(resolved[-size:]))
        return True

    def outcome(seconds: float) -> Simulated:
        m = len(resolved)
        shape = (0,) + ((len(sc.covered),) if p == ALL else ()) + plan.blanket_vertices.shape
        blanket = np.stack(resolved) if m else np.zeros(shape, np.float32)
        valid = EndReason.END_OF_VALID_FRAMES
        failed = [c.reason for c in checks if c.reason != valid]
        reason = failed[0] if m < len(sc.frames) and failed else valid
        reasons = {}
        for q, c in zip(sc.covered, checks, strict=True):
            own_end = start + m == covered_end(ctx, [q], start, run_end)
            reasons[str(q)] = c.reason if c.reason != valid else valid if own_end else EndReason.ANOTHER_SUBJECT_ENDED
        result = SegmentOutcome(
            end=start + m,
            reason=reason,
            projected_vertices=sum(c.projected for c in checks),
            max_penetration_mm=round(1000 * max(c.deepest_m for c in checks), 2),
            penetration=merge([c.tally.summary() for c in checks]),
            inside_after_projection=sum(c.inside_after for c in checks),
            covered=tuple(sc.covered),
            reasons=reasons,
            inside_rendered=sum(c.inside_rendered for c in checks),
        )
        views = tuple(
            (view_end[v], EndReason.BLANKET_NOT_OVER_SUBJECT.value) if v in view_end else (result.end, reason.value)
            for v in range(len(ctx.views))
        )
        return Simulated(result, blanket, seconds, views if len(views) > 1 else ())

    inits = tuple(
        BlanketInit(q, rest, plan.blanket_quads, cfg.scene.blanket_size_m)
        for q, rest in zip(sc.covered, sc.blankets, strict=True)
    )
    job = ClothJob(
        tuple(colliders),
        inits,
        plan,
        sequence_settings(ctx, cfg.cloth, "cloth"),
        cfg.schedule.settle_frames,
        ctx.fps,
        substeps=sub,
    )
    return PreparedSegment(job, on_frame, outcome)


def simulate_together(segments: list[PreparedSegment], simulator: ClothSimulator) -> list[Simulated]:
    """Several segments in as few calls as a backend that batches them allows (each a world
    of one model; the same bytes as alone), else one after the other. Segments that cannot
    share a model with a group's first (the backend's ``batch_conflict``: newton's walking
    people take more solver steps than slow ones) form groups of their own. A batch's wall
    time is shared equally among its segments in the stage times."""
    if len(segments) == 1 or not isinstance(simulator, BatchClothSimulator):
        if len(segments) > 1:
            log.info("simulating %d segments one after the other: the backend does not batch", len(segments))
        return [_alone(s, simulator) for s in segments]
    groups: list[list[int]] = []
    why = ""
    for k, seg in enumerate(segments):
        for g in groups:
            conflict = simulator.batch_conflict([segments[g[0]].job, seg.job])
            if conflict is None:
                g.append(k)
                break
            why = why or conflict
        else:
            groups.append([k])
    if len(groups) > 1:
        log.info("simulating %d segments in %d batches (%s)", len(segments), len(groups), why)
    out: list[Simulated | None] = [None] * len(segments)
    for g in groups:
        if len(g) == 1:
            out[g[0]] = _alone(segments[g[0]], simulator)
            continue
        t = time.perf_counter()
        simulator.simulate_batch([segments[k].job for k in g], [segments[k].on_frame for k in g])
        share = (time.perf_counter() - t) / len(g)
        log.info("simulated %d segments together in %.1f s", len(g), share * len(g))
        for k in g:
            out[k] = segments[k].outcome(share)
    assert all(o is not None for o in out)  # every segment is in exactly one group
    return [o for o in out if o is not None]


def _alone(seg: PreparedSegment, simulator: ClothSimulator) -> Simulated:
    t = time.perf_counter()
    simulator.simulate(seg.job, seg.on_frame)
    return seg.outcome(time.perf_counter() - t)
