"""The augmentation job: every sequence -> generated videos -> a drop-in 3DPW root.

Per subject and per run of frames with a valid camera: pose the body, pin it at the
origin, place bed and blanket, simulate (stopping when the blanket falls off), render,
composite onto the original frames, write JPEGs and ground truth. Segments follow the
seed's restart rule with its overlap bug fixed (simulate.segments).
"""

from __future__ import annotations

import logging
import os
import shutil
import time
import zlib
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.annotate.hybrik import FrameGroundTruth, HybrikJson, write_json_atomic
from blanketgen.body.base import BodyModel, PosedBodies, make_body_model
from blanketgen.annotate.coco import CocoKeypointsJson, coco_view
from blanketgen.annotate.labels import label_frame
from blanketgen.body.joints import coco_from_smpl
from blanketgen.camera import Intrinsics, interpolate_gaps, pin_extrinsics, project, world_to_camera
from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_NAME, DatasetError, Pw3dSequence, list_sequences, read_sequence
from blanketgen.render.base import RenderFrame, RenderJob
from blanketgen.runner.report import build_report
from blanketgen.scene.placement import plan_scene, quads_to_triangles
from blanketgen.simulate.base import ClothJob
from blanketgen.simulate.quality import collider_speed_limit, max_body_speed, resolve_box, resolve_penetration, stretch_ratio
from blanketgen.simulate.segments import Segment, nearest_distance, next_start

log = logging.getLogger(__name__)


@dataclass
class StageTimes:
    """Wall seconds per stage, and frames through each, for the run report."""

    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    frames: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, stage: str, seconds: float, frames: int) -> None:
        self.seconds[stage] += seconds
        self.frames[stage] += frames

    def per_frame(self) -> dict[str, float]:
        return {k: self.seconds[k] / max(1, self.frames[k]) for k in self.seconds}


@dataclass
class RunResult:
    out: Path
    segments: list[dict]
    times: StageTimes
    json_files: list[Path]
    report: dict


@dataclass
class CameraTrack:
    """One subject's camera: 3DPW's poses with short invalid gaps interpolated."""

    extrinsics: np.ndarray  # (N, 4, 4)
    usable: np.ndarray  # (N,) valid or interpolated
    interpolated: np.ndarray  # (N,)


def valid_runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """Half-open [start, end) runs of True in a per-frame validity mask."""
    v = np.concatenate([[False], np.asarray(valid, dtype=bool), [False]])
    d = np.diff(v.astype(int))
    return list(zip(np.where(d == 1)[0].tolist(), np.where(d == -1)[0].tolist()))


def video_name(seq: str, subject: int, start: int) -> str:
    return f"{seq}_p{subject}_f{start:05d}"


def segment_rng(seed: int, seq: str, subject: int, start: int) -> np.random.Generator:
    """Deterministic per-video randomness: the same video gets the same blanket colour."""
    return np.random.default_rng([seed, zlib.crc32(seq.encode()), subject, start])


def _load_frame(seq: Pw3dSequence, frame: int, size: tuple[int, int]) -> np.ndarray:
    path = seq.image_path(frame)
    try:
        with Image.open(path) as im:
            im = im.convert("RGB")
            if im.size != size:
                im = im.resize(size, Image.LANCZOS)
            return np.asarray(im)
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing frame {frame} of sequence {seq.name}") from None
    except OSError as err:
        raise DatasetError(f"{path}: unreadable frame {frame} of sequence {seq.name} ({err})") from None


class Augmenter:
    """Runs the pipeline with pluggable simulator and renderer (Blender's by default)."""

    def __init__(self, cfg: BlanketGenConfig, body: BodyModel | None = None, simulator=None, renderer=None, progress=None) -> None:
        self.cfg = cfg
        self.body = body or make_body_model(cfg.body_model, cfg.smpl_dir)
        if simulator is None:
            from blanketgen.blender.cloth import BlenderCloth

            simulator = BlenderCloth()
        if renderer is None:
            from blanketgen.blender.cycles import CyclesRenderer

            renderer = CyclesRenderer()
        self.simulator, self.renderer = simulator, renderer
        self.times = StageTimes()
        self.progress = progress
        self.sequence_stats: list[dict] = []

    # -- public -----------------------------------------------------------------------
    def run(self, root: Path, out: Path, splits: tuple[str, ...], sequences: set[str] | None = None) -> RunResult:
        root, out = Path(root), Path(out)
        prepare_output(out, root)
        items = list_sequences(root, splits, sequences)
        if not items:
            raise DatasetError(f"{root}: no sequence files under sequenceFiles/{{{','.join(splits)}}}")
        # One json per split that has sequences, even if none of its frames was kept.
        jsons = {split: HybrikJson() for split, _ in items}
        cocos = {split: CocoKeypointsJson() for split, _ in items}
        segments: list[dict] = []
        for split, pkl in items:
            seq = read_sequence(pkl, split, root)
            segments += self.augment_sequence(seq, out, jsons[split], cocos[split])
        files = [js.write(out / "json" / f"3DPW_{split}.json") for split, js in jsons.items()]
        files += [c.write(out / "json" / f"coco_keypoints_{split}.json") for split, c in cocos.items()]
        write_json_atomic(out / "segments.json", {"segments": segments, "pw3d_root": str(root.resolve()),
                                                  "config": self.cfg.model_dump(mode="json"),
                                                  "stage_seconds_per_frame": self.times.per_frame()})
        report = build_report(self.sequence_stats, segments)
        write_json_atomic(out / "report.json", report)
        return RunResult(out, segments, self.times, files, report)

    def augment_sequence(self, seq: Pw3dSequence, out: Path, js: HybrikJson, coco: CocoKeypointsJson | None = None) -> list[dict]:
        cfg = self.cfg
        if seq.image_size is None:
            raise DatasetError(f"{seq.path}: no images found at imageFiles/{seq.name}/image_00000.jpg")
        size = tuple(cfg.size) if cfg.size else seq.image_size
        K = Intrinsics.from_matrix(seq.intrinsics, *seq.image_size).scaled(*size)
        n = seq.num_frames if cfg.max_frames is None else min(seq.num_frames, cfg.max_frames)

        t = time.perf_counter()
        bodies = [self._pose(seq, p, n) for p in range(seq.num_subjects)]
        between = [self._pose_between(seq, p, n, bodies[p]) for p in range(seq.num_subjects)]
        self.times.add("body", time.perf_counter() - t, n * seq.num_subjects)

        tracks = [CameraTrack(*interpolate_gaps(seq.cam_poses[:n], seq.campose_valid[p][:n], cfg.camera.max_gap_frames))
                  for p in range(seq.num_subjects)]
        records = []
        for p in range(seq.num_subjects):
            fast = self._too_fast(bodies, between, p)
            if fast.any():
                log.info("%s subject %d: %d frames move faster than the cloth solver can follow; cut there",
                         seq.name, p, int((fast & tracks[p].usable).sum()))
            for run_start, run_end in valid_runs(tracks[p].usable & ~fast):
                start = run_start
                while start < run_end:
                    seg = self._segment(seq, p, bodies, between, tracks, start, run_end, K, out, js, coco)
                    after = min(next_start(seg.start, seg.end, cfg.cloth.min_segment_stride), run_end)
                    records.append({"split": seq.split, "sequence": seq.name, "person_id": p, "video": video_name(seq.name, p, start),
                                    "start": seg.start, "end": seg.end, "frames": seg.num_frames, "reason": seg.reason,
                                    "frames_skipped_after": after - seg.end,
                                    "camera_interpolated": int(tracks[p].interpolated[seg.start:seg.end].sum()),
                                    "projected_vertices": seg.projected_vertices,
                                    "max_penetration_mm": round(1000 * seg.max_penetration_m, 2),
                                    "coverage": None if seg.coverage is None else dict(zip(("mean", "min", "max"), seg.coverage))})
                    start = after
            self.sequence_stats.append({"split": seq.split, "sequence": seq.name, "person_id": p, "frames_in": n,
                                        "no_usable_camera": int((~tracks[p].usable).sum()),
                                        "body_too_fast": int((fast & tracks[p].usable).sum())})
            skipped = int((~tracks[p].usable).sum())
            if skipped:
                log.info("%s subject %d: %d frames without a usable camera pose are not generated", seq.name, p, skipped)
        return records

    # -- stages ---------------------------------------------------------------------------
    def _pose(self, seq: Pw3dSequence, p: int, n: int) -> PosedBodies:
        joints = seq.joints_world[p][:n] if seq.joints_world is not None else None
        body = self.body.pose(seq.poses[p][:n], seq.betas[p], seq.trans[p][:n], seq.genders[p], joints_world=joints)
        if seq.joints_world is not None and self.body.name != "smpl":
            body.joints = seq.joints_world[p][:n]  # the dataset's own joints are the ground truth
        return body

    def _pose_between(self, seq: Pw3dSequence, p: int, n: int, body: PosedBodies) -> PosedBodies | None:
        """The body half a frame before each video frame, from 3DPW's 60 Hz poses.

        ``img_frame_ids`` maps each image to its 60 Hz sample; the sample before it is the
        in-between pose. Its pelvis is trans_60Hz plus the subject's own trans -> pelvis
        offset (SMPL's J0, read off the 30 Hz data), and anny is sized by the same joints.
        """
        if not self.cfg.cloth.use_60hz or seq.poses_60hz is None or seq.img_frame_ids is None:
            return None
        ids = np.asarray(seq.img_frame_ids[:n])
        m = len(seq.poses_60hz[p])
        if len(ids) < n or ids.min() < 0 or ids.max() >= m:
            log.warning("%s: img_frame_ids do not index poses_60Hz (%d samples); simulating at 30 Hz", seq.path, m)
            return None
        j = np.maximum(ids - 1, 0)
        j0 = np.mean(body.joints[:, 0] - seq.trans[p][:n], axis=0)
        root = seq.trans_60hz[p][j] + j0
        joints = body.joints - body.joints[:, :1] + root[:, None]
        mid = self.body.pose(seq.poses_60hz[p][j], seq.betas[p], seq.trans_60hz[p][j], seq.genders[p], joints_world=joints)
        return mid

    def _too_fast(self, bodies: list[PosedBodies], between: list[PosedBodies | None], p: int) -> np.ndarray:
        """Frames into which subject p (pinned) moves faster than the colliders' shell allows.

        The limit follows from the settings (simulate.quality.collider_speed_limit): 6.75 m/s
        at 30 Hz with the defaults, twice that with 60 Hz samples.
        """
        sub = 2 if all(b is not None for b in between) else 1
        frames = np.arange(len(bodies[p].vertices))
        root = bodies[p].joints[:, 0]
        root_mid = between[p].joints[:, 0] if sub == 2 else root
        samples = self._samples(bodies[p], between[p] if sub == 2 else None, frames, root, root_mid)
        speed = max_body_speed(samples, 1.0 / (30.0 * sub)).reshape(-1, sub).max(axis=1)
        c = self.cfg.cloth
        return speed > collider_speed_limit(c.collider_thickness_m, c.collision_quality, 30.0 * sub)

    def _samples(self, body: PosedBodies, between: PosedBodies | None, frames: np.ndarray, root: np.ndarray, root_mid: np.ndarray) -> np.ndarray:
        """(T * s, V, 3) pinned collider samples: [between, at frame] per frame (s = 2), or
        the frames alone (s = 1). The segment's first frame has no earlier motion to show."""
        at = body.vertices[frames] - root[:, None].astype(np.float32)
        if between is None:
            return at
        mid = between.vertices[frames] - root_mid[:, None].astype(np.float32)
        mid[0] = at[0]
        return np.stack([mid, at], axis=1).reshape(-1, *at.shape[1:])

    def _segment(self, seq, p, bodies, between, tracks, start, run_end, K, out, js, coco=None) -> Segment:
        cfg = self.cfg
        body = bodies[p]
        cams = tracks[p].extrinsics
        frames = np.arange(start, run_end)
        root = body.joints[frames, 0]
        verts = body.vertices[frames] - root[:, None].astype(np.float32)
        joints = body.joints[frames] - root[:, None]
        E = pin_extrinsics(cams[frames], root)
        others = [(bodies[q].vertices[frames] - root[:, None].astype(np.float32), bodies[q].faces)
                  for q in range(len(bodies)) if q != p]
        sub = 2 if between[p] is not None and all(b is not None for b in between) else 1
        root_mid = between[p].joints[frames, 0] if sub == 2 else root
        samples = self._samples(body, between[p] if sub == 2 else None, frames, root, root_mid)
        other_samples = [(self._samples(bodies[q], between[q] if sub == 2 else None, frames, root, root_mid), bodies[q].faces)
                         for q in range(len(bodies)) if q != p]
        plan = plan_scene(verts, joints, E, cfg.scene, cfg.cloth.grid_quads)

        reason = ["end_of_valid_frames"]
        resolved: list[np.ndarray] = []  # blanket per kept frame, pushed out of the body where needed
        moved = [0, 0.0]  # vertices projected out, deepest penetration (m)

        def on_frame(i: int, blanket: np.ndarray) -> bool:
            """Quality control per simulated frame: the first failing check ends the segment
            before this frame, and names itself as the segment's end reason."""
            if not np.isfinite(blanket).all():
                reason[0] = "cloth_nan"
            elif nearest_distance(blanket, verts[i]) > cfg.cloth.falloff_distance_m:
                reason[0] = "blanket_fell_off"
            elif stretch_ratio(blanket, plan.blanket_vertices, plan.blanket_quads) > cfg.cloth.max_stretch:
                reason[0] = "cloth_overstretched"
            else:
                gap = cfg.cloth.collision_distance_m
                fixed, depth, count = resolve_penetration(blanket, verts[i], body.faces, gap)
                fixed, bed_depth, bed_count = resolve_box(fixed, plan.bed.origin, plan.bed.axes, plan.bed_size, plan.bed_thickness, gap)
                depth, count = max(depth, bed_depth), count + bed_count
                if depth > cfg.cloth.max_penetration_m or count > cfg.cloth.max_projected_vertices:
                    reason[0] = "blanket_inside_body_or_bed"
                    return False
                resolved.append(fixed)
                moved[0] += count
                moved[1] = max(moved[1], depth)
                return True
            return False

        t = time.perf_counter()
        self.simulator.simulate(ClothJob(samples, body.faces, plan, cfg.cloth, other_samples, substeps=sub), on_frame)
        blanket = resolved
        m = len(blanket)
        if moved[0]:
            log.debug("%s subject %d from frame %d: %d blanket vertices projected out of the body (deepest %.1f mm)",
                      seq.name, p, start, moved[0], 1000 * moved[1])
        self.times.add("simulate", time.perf_counter() - t, m + cfg.cloth.settle_frames)
        seg = Segment(start, start + m, reason[0] if m < len(frames) else "end_of_valid_frames", moved[0], moved[1])
        if m == 0:
            log.warning("%s subject %d: blanket fell off while settling at frame %d", seq.name, p, start)
            return seg

        name = video_name(seq.name, p, start)
        rng = segment_rng(cfg.seed, seq.name, p, start)
        color = tuple(float(c) for c in rng.uniform(0.0, 1.0, 3))
        job = RenderJob(K, [body.faces] + [f for _, f in others], plan, plan.blanket_quads, [color], cfg.render, cfg.cloth, "blanket")
        render_frames = [RenderFrame(E[i], [verts[i]] + [o[i] for o, _ in others], [blanket[i]]) for i in range(m)]

        video_dir = out / "imageFiles" / seq.split / seq.name / name
        tmp_dir = video_dir.with_name(name + ".partial")
        shutil.rmtree(tmp_dir, ignore_errors=True)
        tmp_dir.mkdir(parents=True)
        t = time.perf_counter()
        renders = []
        for rgba in self.renderer.render(job, render_frames):
            renders.append(rgba)
            if self.progress:
                self.progress(1)
        self.times.add("render", time.perf_counter() - t, m)

        t = time.perf_counter()
        for i, rgba in enumerate(renders):
            f = int(frames[i])
            photo = _load_frame(seq, f, (K.width, K.height))
            Image.fromarray(alpha_over(photo, rgba)).save(tmp_dir / IMAGE_NAME.format(f), quality=cfg.render.jpeg_quality)
        if video_dir.exists():
            shutil.rmtree(video_dir)
        os.replace(tmp_dir, video_dir)
        self.times.add("composite", time.perf_counter() - t, m)

        t = time.perf_counter()
        triangles = quads_to_triangles(plan.blanket_quads)
        coverage = []
        for i in range(m):
            f = int(frames[i])
            cam = cams[f]
            labels = label_frame(K, [(world_to_camera(b.vertices[f], cam), b.faces) for b in bodies],
                                 [world_to_camera(b.joints[f], cam) for b in bodies],
                                 [world_to_camera(_landmarks(b, f), cam) for b in bodies],
                                 renders[i][..., 3], world_to_camera(blanket[i], E[i]), triangles)
            coverage.append(labels[p].coverage)
            gts, people = [], []
            for q in range(len(bodies)):
                if not tracks[q].usable[f]:  # that subject's pose is not registered in this frame
                    continue
                lab = labels[q]
                v24 = lab.v[:24]
                gts.append(FrameGroundTruth(
                    person_id=q, pose=seq.poses[q][f], betas=seq.betas[q], trans=seq.trans[q][f], gender=seq.genders[q],
                    joints_world=bodies[q].joints[f], root_rest=self.body.root_rest(seq.betas[q], seq.genders[q]),
                    vertices_world=bodies[q].vertices[f],
                    h36m_world=bodies[q].h36m[f] if bodies[q].h36m is not None else None,
                    extra={"smpl_joint_visibility": v24.tolist(),
                           "smpl_joint_hidden_by_blanket": lab.hidden_by_blanket[:24].astype(int).tolist(),
                           "smpl_joint_hidden_by_body": lab.hidden_by_body[:24].astype(int).tolist(),
                           "smpl_joint_in_image": lab.in_image[:24].astype(int).tolist(),
                           "blanket_coverage": None if np.isnan(lab.coverage) else round(lab.coverage, 4)},
                ))
                people.append((q, lab))
            file_name = f"{name}/{IMAGE_NAME.format(f)}"
            image_id = js.add_frame(file_name, f"{seq.split}/{seq.name}", K, cam, gts,
                                    source_sequence=seq.name, source_frame=f, video=name,
                                    camera_interpolated=bool(tracks[p].interpolated[f]),
                                    blanket_coverage=None if np.isnan(coverage[-1]) else round(coverage[-1], 4))
            if coco is not None:
                coco.add_image(image_id, f"{seq.split}/{seq.name}/{file_name}", K.width, K.height,
                               source_sequence=seq.name, source_frame=f, video=name)
                for (q, lab), ann in zip(people, js.annotations[-len(people):] if people else []):
                    keypoints, v17, blanket17, body17 = coco_view(lab, np.asarray(ann["smpl_joint_img"])[:, :2],
                                                                  project(world_to_camera(_landmarks(bodies[q], f), cam), K))
                    coco.add_person(image_id, keypoints, v17, ann["bbox"], float(lab.silhouette_px), lab.visible_mask,
                                    lab.blanket_over_mask, blanket17, body17, lab.coverage, person_id=q, video=name,
                                    source_frame=f, hybrik_annotation_id=ann["id"])
        self.times.add("labels", time.perf_counter() - t, m)
        seen = [c for c in coverage if not np.isnan(c)]
        if seen:
            seg = replace(seg, coverage=(float(np.mean(seen)), float(np.min(seen)), float(np.max(seen))))
        log.info("%s: frames %d-%d (%s)", name, seg.start, seg.end - 1, seg.reason)
        return seg


def _landmarks(body: PosedBodies, f: int) -> np.ndarray:
    """COCO's five face points of frame f: on the mesh when the model has them."""
    return body.face[f] if body.face is not None else coco_from_smpl(body.joints[f])[:5]


_MARKER = ".blanketgen"


def prepare_output(out: Path, root: Path) -> None:
    """Refuse to write into a folder that is not ours (or into the input)."""
    out = out.resolve()
    if out == root.resolve():
        raise DatasetError(f"--out {out} would write inside the input root {root}")
    if out.exists() and any(out.iterdir()) and not (out / _MARKER).exists():
        raise DatasetError(f"--out {out} exists, is not empty and was not made by BlanketGen; choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    (out / _MARKER).write_text("BlanketGen output folder\n")
