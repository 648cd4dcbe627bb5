"""A synthetic recording as a 3DPW sequence: the twin without a blanket.

Each recording becomes ``DIR/source/sequenceFiles/<split>/<name>.pkl`` (SMPL poses at 30
and 60 Hz, trans, the participant's joint positions, the Kinect's track and intrinsics,
OpenPose-like 2D joints as 3DPW stores them) and its frames ``imageFiles/<name>/``, the
body rendered on the hospital bed (render mode ``source``): what BlanketSet recorded without
a blanket. The scene facts the runner needs to add the blanket (position, preset, its
cloth settings and colour) and the protocol metadata travel in the pickle's
``blanketgen_scene`` dict, so the task ids (which hash the sequence file) follow them.

The bed: a hospital mattress (``BED_SIZE_M``, 0.15 m thick) centred under the camera, its
top at y = 0, and a pillow under the head (``pillow_spec``, scene.props); the body is laid on
the mattress frame by frame, its lowest vertex 5 mm above the top.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from blanketgen.body.base import BodyModel
from blanketgen.body.skeleton import forward_kinematics
from blanketgen.camera import project, world_to_camera
from blanketgen.config import BlanketGenConfig
from blanketgen.datasets.pw3d import IMAGE_NAME, write_sequence
from blanketgen.render.base import Renderer, RenderFrame, RenderJob
from blanketgen.runner.demo import detections
from blanketgen.scene.placement import Frame3, ScenePlan
from blanketgen.scene.props import pillow_from_spec
from blanketgen.synth import kinect
from blanketgen.synth.blankets import preset
from blanketgen.synth.motion import recording_motion
from blanketgen.synth.recordings import SynthRecording

log = logging.getLogger(__name__)

BED_SIZE_M = (2.0, 0.9)  # a hospital mattress
BED_THICKNESS_M = 0.15
CLEARANCE_M = 0.005
HALF_MIN_COVERAGE = 0.005  # BIP half's quality-control floor (the run's default is 5 %)
# The pillow: a hospital pillow (~50 x 70 cm flat) lies across the bed; filled and lain on, it
# covers ~35 x 60 cm of the mattress. It sits under the first frame's head (its middle PILLOW_BEYOND_HEAD_M past the head
# joint toward the bed's head end, inside the mattress), and its height follows the head's:
# PILLOW_SINK_M below the head joint, within PILLOW_HEIGHT_M (lying on the back the head
# sinks ~5 cm into a soft pillow; on the side the pillow fills the gap under it).
PILLOW_SIZE_M = (0.35, 0.6)
PILLOW_BEYOND_HEAD_M = 0.05
PILLOW_SINK_M = 0.03
PILLOW_HEIGHT_M = (0.05, 0.12)


def bed_plan() -> ScenePlan:
    """The mattress as a ScenePlan (top centred at the origin, gravity down, long side along Z)."""
    n = np.array([0.0, -1.0, 0.0])
    u = np.array([0.0, 0.0, -1.0])  # toward the head
    bed = Frame3(np.zeros(3), np.stack([u, np.cross(n, u), n]))
    return ScenePlan(n, bed, BED_SIZE_M, BED_THICKNESS_M, np.zeros((0, 3)), np.zeros((0, 4), dtype=int))


def pillow_spec(head: np.ndarray, plan: ScenePlan) -> dict:
    """Where the pillow goes (``blanketgen_scene["pillow"]``, runner.scene.world_props):
    its bottom's centre on the mattress and (along, across, height), from the first frame's
    head joint (world, the mattress top at y = 0)."""
    u = plan.bed.axes[0]  # toward the bed's head end
    reach = plan.bed_size[0] / 2 - PILLOW_SIZE_M[0] / 2 - 0.02
    along = float(np.clip((head - plan.bed.origin) @ u + PILLOW_BEYOND_HEAD_M, -reach, reach))
    height = float(np.clip(head[1] - PILLOW_SINK_M, *PILLOW_HEIGHT_M))
    return {"centre": (plan.bed.origin + along * u).tolist(), "size": [*PILLOW_SIZE_M, height]}


def with_pillow(plan: ScenePlan, spec: dict) -> ScenePlan:
    return replace(plan, props=(pillow_from_spec(spec, plan.bed.axes[0], -plan.normal),))


def lighting_render(bits: str) -> dict:
    """The protocol's lighting (two bits: blinds up, lights on) as render settings: daylight
    through the window is the sun (strong with the blinds up, a little through them down),
    the room's light the uniform world (dim with the lights off)."""
    blinds_up, lights_on = bits[0] == "1", bits[1] == "1"
    return {"sun_strength": 3.0 if blinds_up else 0.6, "world_strength": 0.6 if lights_on else 0.2}


def laid_on_bed(
    rec: SynthRecording, body: BodyModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(poses_60, trans_60, joints_60, vertices at 30 Hz, faces): the motion on the participant's
    skeleton, its middle over the mattress's centre and its lowest vertex just above it."""
    motion = recording_motion(rec.movement, rec.bpm, rec.seed, rec.timings)
    poses_60 = motion.poses_60
    skeleton = rec.participant.skeleton()
    j0 = forward_kinematics(poses_60, np.zeros((len(poses_60), 3)), skeleton)
    first = j0[0]
    centre = 0.5 * (first[15] + 0.5 * (first[7] + first[8]))
    shift = np.array([-centre[0], 0.0, -centre[2]])
    posed = body.pose(
        poses_60[::2],
        np.zeros(10),
        np.zeros((len(poses_60[::2]), 3)) + shift,
        joints_world=j0[::2] + shift,
        hand=rec.metadata()["hand"],
    )
    lift = CLEARANCE_M - posed.vertices[:, :, 1].min(axis=1).astype(np.float64)  # per 30 Hz frame
    lift_60 = np.interp(np.arange(len(poses_60)) / 2.0, np.arange(len(lift)), lift)
    trans_60 = shift + np.stack([np.zeros_like(lift_60), lift_60, np.zeros_like(lift_60)], axis=1)
    joints_60 = j0 + trans_60[:, None]
    vertices = posed.vertices + np.array([0.0, 1.0, 0.0], np.float32) * lift[:, None, None].astype(np.float32)
    return poses_60, trans_60, joints_60, vertices, posed.faces


def write_recording(
    root: Path, rec: SynthRecording, body: BodyModel, cfg: BlanketGenConfig, size: tuple[int, int], renderer: Renderer
) -> Path:
    """The recording's sequence pickle and its twin's frames under the 3DPW root ``root``."""
    poses_60, trans_60, joints_60, vertices, faces = laid_on_bed(rec, body)
    poses, trans, joints = poses_60[::2], trans_60[::2], joints_60[::2]
    n = len(poses)
    K = kinect.color_intrinsics(size)
    E = kinect.mount(np.zeros(3)).color
    uv = project(world_to_camera(joints, E), K)
    blanket = preset(rec.blanket)
    scene = {
        **rec.metadata(),
        "synthetic": True,
        "blanket_color": list(blanket.color),
        "cloth": blanket.cloth(cfg.cloth.grid_quads, cfg.scene.blanket_size_m),
        "blanket_preset": blanket.metadata(),
    }
    if rec.bip == "half":  # the shins and feet are a few per cent of the silhouette seen from above
        scene["qc"] = {"min_blanket_coverage": HALF_MIN_COVERAGE}
    plan = bed_plan()  # the cloth lies on the mattress and pillow the twin shows (runner.scene.world_bed)
    scene["bed"] = {
        "centre": plan.bed.origin.tolist(),
        "head_axis": plan.bed.axes[0].tolist(),
        "down": plan.normal.tolist(),
        "size": list(plan.bed_size),
        "thickness": plan.bed_thickness,
    }
    scene["pillow"] = pillow_spec(joints[0, 15], plan)
    plan = with_pillow(plan, scene["pillow"])
    scene["render"] = lighting_render(rec.lighting)
    settings = cfg.render.model_copy(update=scene["render"])
    seq = {
        "sequence": rec.name,
        "betas": [np.zeros(10)],
        "poses": [poses],
        "trans": [trans],
        "poses_60Hz": [poses_60],
        "trans_60Hz": [trans_60],
        "img_frame_ids": 2 * np.arange(n),
        "betas_clothed": [np.zeros(10)],
        "v_template_clothed": [None],
        "genders": [rec.participant.sex],
        "texture_maps": [None],
        "jointPositions": [joints.reshape(n, 72)],
        "poses2d": [detections(uv, max(size), np.random.default_rng(rec.seed))],
        "cam_poses": np.tile(E, (n, 1, 1)),
        "campose_valid": [np.ones(n, dtype=bool)],
        "cam_intrinsics": K.matrix,
        "blanketgen_scene": scene,
    }
    pkl = write_sequence(root, rec.split, seq)
    job = RenderJob(K, [faces], plan, (), settings, "source")
    img_dir = Path(root) / "imageFiles" / rec.name
    img_dir.mkdir(parents=True, exist_ok=True)
    for i, rgba in enumerate(renderer.render(job, (RenderFrame(E, [vertices[i]]) for i in range(n)))):
        Image.fromarray((np.clip(rgba[..., :3], 0, 1) * 255).round().astype(np.uint8)).save(
            img_dir / IMAGE_NAME.format(i), quality=95
        )
    return pkl
