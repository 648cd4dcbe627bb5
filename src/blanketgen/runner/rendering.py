"""Rendering one chunk of a segment's frames: the blanket layer over holdout bodies and
bed, composited onto the original photos, written as JPEGs, and every usable subject
labelled (visibility, masks, HybrIK and COCO annotations; HybrIK's own annotations when
``--reference-json`` is given)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.annotate.coco import coco_person
from blanketgen.annotate.hybrik import FrameGroundTruth, annotation, dataset_joints, image_entry, to_camera
from blanketgen.annotate.labels import label_frame
from blanketgen.annotate.records import FrameRecord
from blanketgen.annotate.reference import (
    ReferenceFrame,
    load_reference,
    match_people,
    reference_file,
    rescaled,
    rescaled_camera,
)
from blanketgen.body.base import PosedBodies
from blanketgen.body.joints import coco_from_smpl
from blanketgen.camera import project_distorted, world_to_camera
from blanketgen.composite import to_layer, write_augmented, write_layer
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_NAME
from blanketgen.datasets.sequence import Sequence
from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.render.base import BlanketLook, Renderer, RenderFrame, RenderJob
from blanketgen.runner.context import SequenceContext, smpl_poses
from blanketgen.runner.frames import load_frame
from blanketgen.runner.output import layers_dir, video_name
from blanketgen.runner.scene import blanket_colors, segment_scene, sequence_settings
from blanketgen.runner.tasks import ALL
from blanketgen.runner.views import View


def _landmarks(body: PosedBodies, f: int) -> np.ndarray:
    """COCO's five face points of frame f: on the mesh when the model has them."""
    return body.face[f] if body.face is not None else coco_from_smpl(body.joints[f])[:5]


def _dataset_joints(seq: Sequence, q: int, f: int) -> np.ndarray | None:
    """Subject q's own joints of frame f (3DPW's jointPositions), None where the dataset has none."""
    joints = seq.subjects[q].joints_world
    return None if joints is None else np.asarray(joints[f], dtype=np.float64).reshape(-1, 3)


def reference_frame(cfg: BlanketGenConfig, seq: Sequence, f: int) -> ReferenceFrame | None:
    if cfg.reference_json is None:
        return None
    return load_reference(reference_file(cfg.reference_json, seq.split, (seq.split,))).get((seq.name, int(f)))


def approximated_fields(ctx: SequenceContext) -> list[str]:
    """The HybrIK fields ours only approximate, where no reference annotation replaced them:
    anny's mesh gives the bbox, h36m_joints come from HybrIK's regressor only when the
    body is SMPL and J_regressor_h36m.npy was given, and an SMPL-X subject has no SMPL fit."""
    fields = [] if all(bd.h36m is not None for bd in ctx.bodies) else ["h36m_joints"]
    fields += ["bbox", "smpl_param.shape"] if ctx.body_model != "smpl" else []
    # SMPL-X subjects: smpl_param holds their first 22 joints and betas, not an SMPL fit.
    return fields + (["smpl_param"] if any(sb.model == "smplx" for sb in ctx.seq.subjects) else [])


def render_chunk(
    ctx: SequenceContext,
    cfg: BlanketGenConfig,
    renderer: Renderer,
    p: int,
    start: int,
    run_end: int,
    blanket: np.ndarray,
    chunk: tuple[int, int],
    video_dir: Path,
    view: int = 0,
) -> tuple[list[FrameRecord], dict[str, float]]:
    """Render frames chunk = [a, b) (indices into the segment), composite, write JPEGs into
    video_dir, and return one record per frame: the image entry and every usable subject's
    HybrIK and COCO annotations (ids are given when the jsons are assembled).

    ``blanket``: (T, M, 3), or (T, B, M, 3) with one blanket per covered subject; ``view``:
    the camera of the scene (runner.views) the frames are of."""
    vw = ctx.views[view] if ctx.views else View(ctx.seq, ctx.K, ctx.lens, ctx.tracks)
    seq, K = vw.seq, vw.K
    sc = segment_scene(ctx, cfg, p, start, run_end)
    E = sc.view_E[view] if sc.view_E else sc.E
    blankets = blanket if blanket.ndim == 4 else blanket[:, None]
    synthetic = seq.scene is not None and seq.scene.synthetic
    colors = blanket_colors(  # the scene's first view names the blanket: one colour in every camera
        cfg, ctx.seq.name, p, start, len(sc.covered), seq.scene.blanket_color if seq.scene is not None else None
    )
    a, b = chunk
    looks = tuple(BlanketLook(q, sc.plan.blanket_quads, c) for q, c in zip(sc.covered, colors, strict=True))
    settings = sequence_settings(ctx, cfg.render, "render")
    lens = vw.lens
    # A distorting lens: the pinhole is rendered on the canvas that holds every output
    # pixel's ray, then warped into the frame's distorted image (lens.LensWarp).
    job = RenderJob(
        K if lens is None else lens.canvas, [f for _, _, f in sc.bodies], sc.plan, looks, settings, "blanket"
    )
    frames = [RenderFrame(E[i], [v[i] for _, v, _ in sc.bodies], list(blankets[i])) for i in range(a, b)]
    seconds = {"render": 0.0, "composite": 0.0, "labels": 0.0}
    t = time.perf_counter()
    renders = list(renderer.render(job, frames))  # the blanket layer: its alpha is what the labels read
    if lens is not None:
        renders = [lens.warp_rgba(r) for r in renders]
    # A synthetic recording's frame is the whole scene rendered, blanket shadows and all,
    # not the layer composited onto its twin.
    scenes = list(renderer.render(replace(job, mode="scene"), frames)) if synthetic else None
    if scenes is not None and lens is not None:
        scenes = [lens.warp_rgba(r) for r in scenes]
    seconds["render"] = time.perf_counter() - t

    t = time.perf_counter()
    layer_dir = layers_dir(video_dir)
    if cfg.output.layers and scenes is None:
        layer_dir.mkdir(parents=True, exist_ok=True)
    for k, rgba in enumerate(renders):
        f = start + a + k
        image_name = IMAGE_NAME.format(f)
        if scenes is not None:
            image = (np.clip(scenes[k][..., :3], 0.0, 1.0) * 255.0).round().astype(np.uint8)
            Image.fromarray(image).save(video_dir / image_name, quality=cfg.output.jpeg_quality)
            continue
        layer = to_layer(rgba)  # the frame is made from what a layer PNG stores, written or not
        if cfg.output.layers:
            write_layer(layer, layer_dir / Path(image_name).with_suffix(".png"))
        write_augmented(load_frame(seq, f, (K.width, K.height)), layer, video_dir / image_name, cfg.output.jpeg_quality)
    seconds["composite"] = time.perf_counter() - t

    t = time.perf_counter()
    tri = quads_to_triangles(sc.plan.blanket_quads)
    m = blankets.shape[2]
    triangles = np.concatenate([tri + k * m for k in range(blankets.shape[1])])  # every blanket as one mesh
    name = video_name(seq.name, p, start)
    pin = sc.covered[0]
    depth_maps = getattr(renderer, "depth_maps", None)  # a renderer that draws the labels' depth maps faster than numpy
    records = [
        _frame_record(
            ctx,
            vw,
            cfg,
            sc.covered if p == ALL else None,
            pin,
            start,
            a + k,
            rgba,
            blankets[a + k].reshape(-1, 3),
            E[a + k],
            triangles,
            name,
            depth_maps,
        )
        for k, rgba in enumerate(renders)
    ]
    seconds["labels"] = time.perf_counter() - t
    return records, seconds


def _frame_record(
    ctx: SequenceContext,
    vw: View,
    cfg: BlanketGenConfig,
    all_covered: list[int] | None,
    pin: int,
    start: int,
    i: int,
    rgba: np.ndarray,
    blanket: np.ndarray,
    E: np.ndarray,
    triangles: np.ndarray,
    name: str,
    depth_maps: Callable | None = None,
) -> FrameRecord:
    """One frame's image entry and labels; ``all_covered``: the subjects of a --cover all video."""
    seq, K, lens, tracks = vw.seq, vw.K, vw.lens, vw.tracks
    covered = all_covered or [pin]
    f = start + i
    cam = tracks[pin].extrinsics[f]
    dist = lens.dist if lens is not None else None
    bodies = [(world_to_camera(bd.vertices[f], cam), bd.faces, bd.face_parts) for bd in ctx.bodies]
    labels = label_frame(
        K,
        bodies,
        [world_to_camera(bd.joints[f], cam) for bd in ctx.bodies],
        [world_to_camera(_landmarks(bd, f), cam) for bd in ctx.bodies],
        rgba[..., 3],
        world_to_camera(blanket, E),
        triangles,
        depths=(
            depth_maps(K if lens is None else lens.canvas, [(v, fc) for v, fc, _ in bodies])
            if depth_maps is not None
            else None
        ),
        lens=lens,
    )
    covs = [labels[q].coverage for q in covered if not np.isnan(labels[q].coverage)]
    cov = float(np.mean(covs)) if covs else float("nan")
    hybrik, coco = [], []
    ref = reference_frame(cfg, seq, f)
    usable = [q for q in range(len(ctx.bodies)) if tracks[q].usable[f]]  # the others' poses are not registered here
    matched = (
        match_people(
            ref, {q: world_to_camera(ctx.bodies[q].joints[f], cam) for q in usable}, f"sequence {seq.name} frame {f}"
        )
        if ref is not None
        else {}
    )
    for q in usable:
        bd, lab = ctx.bodies[q], labels[q]
        gt = to_camera(
            K,
            cam,
            FrameGroundTruth(
                person_id=q,
                pose=smpl_poses(seq.subjects[q])[f],
                betas=seq.subjects[q].betas,
                trans=seq.subjects[q].trans[f],
                gender=seq.subjects[q].gender,
                joints_world=bd.joints[f],
                root_rest=ctx.root_rest[q],
                vertices_world=bd.vertices[f],
                h36m_world=bd.h36m[f] if bd.h36m is not None else None,
                dataset_joints_world=_dataset_joints(seq, q, f),
            ),
            dist,
        )
        ann = annotation(gt, lab)
        if cfg.reference_json is not None:  # HybrIK's own annotation of this person, where it has one
            ann = (
                {**ann, **rescaled(matched[q], ref.image, K.width, K.height), "reference": True}
                if q in matched and ref
                else {**ann, "reference": False}
            )
            ann["area"] = ann["bbox"][2] * ann["bbox"][3]
        hybrik.append(ann)
        coco.append(
            coco_person(
                lab,
                gt.joints_img[:, :2],
                project_distorted(world_to_camera(_landmarks(bd, f), cam), K, dist),
                gt.bbox,
                person_id=q,
                video=name,
                source_frame=f,
                **dataset_joints(gt),
            )
        )
    extra: dict = {"covered": covered} if all_covered else {}
    if seq.scene is not None and seq.scene.synthetic:  # a synthetic recording's protocol facts, on every image
        extra["protocol"] = dict(seq.scene.protocol)
    image = image_entry(
        f"{name}/{IMAGE_NAME.format(f)}",
        f"{seq.split}/{seq.name}",
        K,
        source_sequence=seq.name,
        source_frame=int(f),
        video=name,
        camera_interpolated=bool(tracks[pin].interpolated[f]),
        blanket_coverage=None if np.isnan(cov) else round(cov, 4),
        **extra,
    )
    if ref is not None:
        image["cam_param"] = rescaled_camera(ref.image, K.width, K.height)
    approximated = approximated_fields(ctx) if len(matched) < len(usable) else []
    return FrameRecord(image, hybrik, coco, None if np.isnan(cov) else float(cov), approximated)
