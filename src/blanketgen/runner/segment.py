"""The two kinds of work in one generated video (a segment):

- ``simulate_segment``: pin the subject at the origin, place bed and blanket, run the cloth
  with quality control on every frame (the first failing check ends the segment there);
- ``render_chunk``: render some of its frames, composite them onto the original photos,
  write the JPEGs and label every subject in them.

Both are pure functions of (sequence context, config, segment start, run end): the scene
plan is recomputed identically by whichever worker runs them.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.annotate.coco import coco_person
from blanketgen.annotate.hybrik import FrameGroundTruth, annotation, image_entry, to_camera
from blanketgen.annotate.labels import label_frame
from blanketgen.annotate.records import FrameRecord
from blanketgen.annotate.reference import ReferenceFrame, load_reference, match_people, reference_file, rescaled, rescaled_camera
from blanketgen.body.base import PosedBodies
from blanketgen.body.joints import coco_from_smpl
from blanketgen.camera import pin_extrinsics, project, world_to_camera
from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_NAME, Pw3dSequence
from blanketgen.render.base import BlanketLook, Renderer, RenderFrame, RenderJob
from blanketgen.runner.context import SequenceContext, collider_samples, load_frame
from blanketgen.scene.placement import ScenePlan, plan_scene, quads_to_triangles
from blanketgen.simulate.base import BlanketInit, ClothJob, ClothSimulator, Collider
from blanketgen.simulate.qc import FrameQC


def video_name(seq: str, subject: int, start: int) -> str:
    return f"{seq}_p{subject}_f{start:05d}"


def segment_rng(seed: int, seq: str, subject: int, start: int, config_hash: str = "") -> np.random.Generator:
    """Deterministic per-video randomness from (seed, sequence, subject, start, config)."""
    return np.random.default_rng([seed, zlib.crc32(seq.encode()), subject, start, int(config_hash[:8] or "0", 16)])


@dataclass
class SegmentScene:
    """The pinned scene of one segment over its candidate frames [start, run_end)."""

    frames: np.ndarray
    verts: np.ndarray  # (T, V, 3) subject p, pinned
    E: np.ndarray  # (T, 4, 4) pinned cameras
    others: list[tuple[np.ndarray, np.ndarray]]  # other subjects, pinned, with faces
    plan: ScenePlan


def segment_scene(ctx: SequenceContext, cfg: BlanketGenConfig, p: int, start: int, run_end: int) -> SegmentScene:
    body = ctx.bodies[p]
    frames = np.arange(start, run_end)
    root = body.joints[frames, 0]
    verts = body.vertices[frames] - root[:, None].astype(np.float32)
    joints = body.joints[frames] - root[:, None]
    E = pin_extrinsics(ctx.tracks[p].extrinsics[frames], root)
    others = [(ctx.bodies[q].vertices[frames] - root[:, None].astype(np.float32), ctx.bodies[q].faces)
              for q in range(len(ctx.bodies)) if q != p]
    return SegmentScene(frames, verts, E, others, plan_scene(verts, joints, E, cfg.scene, cfg.cloth.grid_quads))


@dataclass
class SimOutcome:
    end: int
    reason: str
    projected_vertices: int
    max_penetration_m: float
    blanket: np.ndarray  # (end - start, M, 3) float32, pinned frame
    seconds: float
    penetration: dict  # per collider (person_<q>, bed): simulate.contact.summarize
    inside_after_projection: int


def simulate_segment(ctx: SequenceContext, cfg: BlanketGenConfig, simulator: ClothSimulator, p: int, start: int, run_end: int,
                     on_chunk: Callable[[int, np.ndarray], None] | None = None) -> SimOutcome:
    """on_chunk(first, blanket (k, M, 3)) is called each time schedule.chunk_frames more
    frames have passed quality control, so their rendering can start while the cloth goes on."""
    sc = segment_scene(ctx, cfg, p, start, run_end)
    body = ctx.bodies[p]
    sub = ctx.substeps
    root = body.joints[sc.frames, 0]
    between = ctx.between_samples()
    mid = between[p]
    root_mid = mid.joints[sc.frames, 0] if mid is not None else root
    colliders = [Collider(q, collider_samples(ctx.bodies[q], between[q], sc.frames, root, root_mid), ctx.bodies[q].faces)
                 for q in [p] + [q for q in range(len(ctx.bodies)) if q != p]]
    plan = sc.plan
    bodies = [(f"person_{p}", sc.verts, body.faces)] + [(f"person_{q}", v, f) for q, (v, f) in zip(
        [q for q in range(len(ctx.bodies)) if q != p], sc.others, strict=True)]
    check = FrameQC(cfg.qc, cfg.cloth.collision_distance_m, plan, bodies, K=ctx.K, cameras=sc.E)
    resolved: list[np.ndarray] = []  # blanket per kept frame, pushed out of the bodies and the bed where needed

    def on_frame(i: int, blankets: np.ndarray) -> bool:
        kept = check.check(i, blankets[0])
        if kept is None:
            return False
        resolved.append(kept)
        size = cfg.schedule.chunk_frames
        if on_chunk is not None and len(resolved) % size == 0:
            on_chunk(len(resolved) - size, np.stack(resolved[-size:]))
        return True

    t = time.perf_counter()
    job = ClothJob(tuple(colliders), (BlanketInit(p, plan.blanket_vertices, plan.blanket_quads),), plan, cfg.cloth,
                   cfg.schedule.settle_frames, ctx.fps, substeps=sub)
    simulator.simulate(job, on_frame)
    m = len(resolved)
    blanket = np.stack(resolved) if m else np.zeros((0,) + plan.blanket_vertices.shape, np.float32)
    return SimOutcome(start + m, check.reason if m < len(sc.frames) else "end_of_valid_frames", check.projected,
                      check.deepest_m, blanket, time.perf_counter() - t, check.tally.summary(), check.inside_after)


def _landmarks(body: PosedBodies, f: int) -> np.ndarray:
    """COCO's five face points of frame f: on the mesh when the model has them."""
    return body.face[f] if body.face is not None else coco_from_smpl(body.joints[f])[:5]


def reference_frame(cfg: BlanketGenConfig, seq: Pw3dSequence, f: int) -> ReferenceFrame | None:
    if cfg.reference_json is None:
        return None
    return load_reference(reference_file(cfg.reference_json, seq.split, (seq.split,))).get((seq.name, int(f)))


def approximated_fields(ctx: SequenceContext) -> list[str]:
    """The HybrIK fields ours only approximate, where no reference annotation replaced them:
    anny's mesh gives the bbox, and h36m_joints come from HybrIK's regressor only when the
    body is SMPL and J_regressor_h36m.npy was given."""
    fields = [] if all(bd.h36m is not None for bd in ctx.bodies) else ["h36m_joints"]
    return fields + (["bbox", "smpl_param.shape"] if ctx.body_model != "smpl" else [])


def render_chunk(ctx: SequenceContext, cfg: BlanketGenConfig, renderer: Renderer, p: int, start: int, run_end: int,
                 blanket: np.ndarray, chunk: tuple[int, int], video_dir: Path,
                 color: tuple[float, float, float]) -> tuple[list[FrameRecord], dict[str, float]]:
    """Render frames chunk = [a, b) (indices into the segment), composite, write JPEGs into
    video_dir, and return one record per frame: the image entry and every usable subject's
    HybrIK and COCO annotations (ids are given when the jsons are assembled)."""
    seq, K = ctx.seq, ctx.K
    sc = segment_scene(ctx, cfg, p, start, run_end)
    a, b = chunk
    job = RenderJob(K, [ctx.bodies[p].faces] + [f for _, f in sc.others], sc.plan, (BlanketLook(p, sc.plan.blanket_quads, color),),
                    cfg.render, "blanket")
    frames = [RenderFrame(sc.E[i], [sc.verts[i]] + [o[i] for o, _ in sc.others], [blanket[i]]) for i in range(a, b)]
    seconds = {"render": 0.0, "composite": 0.0, "labels": 0.0}
    t = time.perf_counter()
    renders = list(renderer.render(job, frames))
    seconds["render"] = time.perf_counter() - t

    t = time.perf_counter()
    for k, rgba in enumerate(renders):
        f = start + a + k
        photo = load_frame(seq, f, (K.width, K.height))
        Image.fromarray(alpha_over(photo, rgba)).save(video_dir / IMAGE_NAME.format(f), quality=cfg.output.jpeg_quality)
    seconds["composite"] = time.perf_counter() - t

    t = time.perf_counter()
    triangles = quads_to_triangles(sc.plan.blanket_quads)
    name = video_name(seq.name, p, start)
    records: list[FrameRecord] = []
    for k, rgba in enumerate(renders):
        i, f = a + k, start + a + k
        cam = ctx.tracks[p].extrinsics[f]
        labels = label_frame(K, [(world_to_camera(bd.vertices[f], cam), bd.faces, bd.face_parts) for bd in ctx.bodies],
                             [world_to_camera(bd.joints[f], cam) for bd in ctx.bodies],
                             [world_to_camera(_landmarks(bd, f), cam) for bd in ctx.bodies],
                             rgba[..., 3], world_to_camera(blanket[i], sc.E[i]), triangles)
        cov = labels[p].coverage
        hybrik, coco = [], []
        ref = reference_frame(cfg, seq, f)
        usable = [q for q in range(len(ctx.bodies)) if ctx.tracks[q].usable[f]]  # the others' poses are not registered here
        matched = match_people(ref, {q: world_to_camera(ctx.bodies[q].joints[f], cam) for q in usable},
                               f"sequence {seq.name} frame {f}") if ref is not None else {}
        for q in usable:
            bd = ctx.bodies[q]
            lab = labels[q]
            gt = to_camera(K, cam, FrameGroundTruth(
                person_id=q, pose=seq.poses[q][f], betas=seq.betas[q], trans=seq.trans[q][f], gender=seq.genders[q],
                joints_world=bd.joints[f], root_rest=ctx.root_rest[q], vertices_world=bd.vertices[f],
                h36m_world=bd.h36m[f] if bd.h36m is not None else None))
            ann = annotation(gt, lab)
            if cfg.reference_json is not None:  # HybrIK's own annotation of this person, where it has one
                ann = {**ann, **rescaled(matched[q], ref.image, K.width, K.height), "reference": True} if q in matched and ref \
                    else {**ann, "reference": False}
                ann["area"] = ann["bbox"][2] * ann["bbox"][3]
            hybrik.append(ann)
            coco.append(coco_person(lab, gt.joints_img[:, :2], project(world_to_camera(_landmarks(bd, f), cam), K),
                                    gt.bbox, person_id=q, video=name, source_frame=f))
        image = image_entry(f"{name}/{IMAGE_NAME.format(f)}", f"{seq.split}/{seq.name}", K,
                            source_sequence=seq.name, source_frame=int(f), video=name,
                            camera_interpolated=bool(ctx.tracks[p].interpolated[f]),
                            blanket_coverage=None if np.isnan(cov) else round(cov, 4))
        if ref is not None:
            image["cam_param"] = rescaled_camera(ref.image, K.width, K.height)
        approximated = approximated_fields(ctx) if len(matched) < len(usable) else []
        records.append(FrameRecord(image, hybrik, coco, None if np.isnan(cov) else float(cov), approximated))
    seconds["labels"] = time.perf_counter() - t
    return records, seconds
