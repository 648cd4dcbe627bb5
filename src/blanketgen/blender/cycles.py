"""Cycles as a Renderer (dissertation 4.5): mode 'blanket', blankets over holdout bodies and bed on a
transparent film; mode 'source', skin-coloured bodies on a visible bed (the demo's video);
mode 'scene', both (a synthetic recording's frame, blanketgen.synth)."""

from __future__ import annotations

import itertools
import logging
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import bpy
import numpy as np
from PIL import Image

from blanketgen.blender import scene as bs
from blanketgen.camera import blender_camera_matrix, blender_lens
from blanketgen.device import DeviceError
from blanketgen.render.base import RenderFrame, RenderJob
from blanketgen.render.lighting import SHEET, SKIN, SUN_ANGLE_DEG, WORLD_COLOR, sun_matrix
from blanketgen.render.registry import check_mode

log = logging.getLogger(__name__)


def _principled(
    name: str, color: tuple[float, float, float], roughness: float, sheen: float = 0.0, specular: float = 0.5
) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Sheen Weight"].default_value = sheen
    bsdf.inputs["Specular IOR Level"].default_value = specular
    return mat


class CyclesRenderer:
    """Renders each frame to a temporary PNG and reads it back as straight-alpha RGBA, on
    the CPU or (``device`` cuda / cuda:N) on an NVIDIA GPU through OptiX or CUDA."""

    extra = "blender"  # the optional dependency group it needs
    modes = frozenset({"blanket", "source", "scene"})

    def __init__(self, device: str = "cpu") -> None:
        self.device = device
        self._gpu = _select_gpu(device, announce=True) if device != "cpu" else None

    def render(self, job: RenderJob, frames: Iterable[RenderFrame]) -> Iterator[np.ndarray]:
        check_mode("cycles", self.modes, job.mode)
        frame_iter = iter(frames)
        try:
            first = next(frame_iter)
        except StopIteration:
            return
        rc = job.settings
        scene = bs.reset()
        K = job.intrinsics
        r = scene.render
        r.engine = "CYCLES"
        r.resolution_x, r.resolution_y, r.resolution_percentage = K.width, K.height, 100
        r.film_transparent = job.mode == "blanket"
        r.image_settings.file_format = "PNG"
        r.image_settings.color_mode = "RGBA"
        r.image_settings.color_depth = "8"
        if rc.threads:
            r.threads_mode, r.threads = "FIXED", rc.threads
        scene.view_settings.view_transform = "Standard"  # photos are display-referred
        cy = scene.cycles
        cy.device = "CPU" if self._gpu is None else "GPU"
        if self._gpu is not None:
            _select_gpu(self.device)  # reset() cleared the preferences' device choice
        cy.samples = rc.samples
        cy.use_adaptive_sampling = True
        cy.time_limit = rc.time_limit_s
        cy.use_denoising = rc.denoise
        cy.max_bounces = 4
        cy.seed = 0

        world = bpy.data.worlds.new("world")
        scene.world = world
        world.use_nodes = True
        bg = world.node_tree.nodes["Background"]
        bg.inputs["Color"].default_value = (*WORLD_COLOR, 1.0)
        bg.inputs["Strength"].default_value = rc.world_strength

        cam_data = bpy.data.cameras.new("camera")
        lens = blender_lens(K)
        cam_data.sensor_fit = "HORIZONTAL"
        cam_data.sensor_width = lens.sensor_width_mm
        cam_data.lens = lens.lens_mm
        cam_data.shift_x, cam_data.shift_y = lens.shift_x, lens.shift_y
        cam_data.clip_start, cam_data.clip_end = 0.01, 1000.0
        r.pixel_aspect_x, r.pixel_aspect_y = lens.pixel_aspect_x, lens.pixel_aspect_y
        cam = bpy.data.objects.new("camera", cam_data)
        scene.collection.objects.link(cam)
        scene.camera = cam

        sun_data = bpy.data.lights.new("sun", "SUN")
        sun_data.energy = rc.sun_strength
        sun_data.angle = np.deg2rad(SUN_ANGLE_DEG)
        sun = bpy.data.objects.new("sun", sun_data)
        scene.collection.objects.link(sun)

        skin = _principled("skin", *SKIN)
        sheet = _principled("sheet", *SHEET)
        bodies = []
        for k, faces in enumerate(job.body_faces):
            o = bs.mesh_object(f"body_{k}", np.zeros((int(faces.max()) + 1, 3)), faces)
            o.is_holdout = job.mode == "blanket"
            o.data.materials.append(skin)
            for p in o.data.polygons:
                p.use_smooth = True
            bodies.append(o)
        bed_v, bed_q = job.plan.bed_box()
        bed = bs.mesh_object("bed", bed_v, bed_q)
        bed.is_holdout = job.mode == "blanket"
        bed.data.materials.append(sheet)
        for prop in job.plan.props:
            o = bs.mesh_object(prop.name, prop.vertices, prop.triangles)
            o.is_holdout = job.mode == "blanket"
            o.data.materials.append(_principled(prop.name, prop.color, SHEET[1]))
            for poly in o.data.polygons:
                poly.use_smooth = True

        blankets = []
        if job.mode in ("blanket", "scene"):
            for k, look in enumerate(job.blankets):
                color = look.color
                o = bs.mesh_object(f"blanket_{k}", first.blankets[k], look.quads)
                sub = o.modifiers.new("Subdivision", "SUBSURF")
                sub.levels = 0
                sub.render_levels = rc.subdivision_levels
                sub.boundary_smooth = "PRESERVE_CORNERS"  # the surface mesh.subdivision computes
                o.modifiers.new("Solidify", "SOLIDIFY").thickness = 0.004
                o.data.materials.append(
                    _principled(f"blanket_{k}", color, rc.roughness, rc.sheen_weight, rc.specular_ior_level)
                )
                for p in o.data.polygons:
                    p.use_smooth = True
                blankets.append(o)

        with tempfile.TemporaryDirectory(prefix="blanketgen_render_") as tmp:
            path = Path(tmp) / "frame.png"
            r.filepath = str(path)
            for frame in itertools.chain([first], frame_iter):
                cam.matrix_world = _matrix(blender_camera_matrix(frame.extrinsic))
                # Sun from over the camera's shoulder, so the blanket's folds show.
                sun.matrix_world = _matrix(sun_matrix(frame.extrinsic))
                for o, v in zip(bodies, frame.bodies, strict=True):
                    bs.set_vertices(o, v)
                drawn = frame.blankets if blankets else []  # mode 'source' draws no blanket
                for o, v in zip(blankets, drawn, strict=True):
                    bs.set_vertices(o, v)
                with bs.quiet_stdout():
                    bpy.ops.render.render(write_still=True)
                with Image.open(path) as im:
                    rgba = np.asarray(im.convert("RGBA"), dtype=np.float32) / 255.0
                yield rgba


def _select_gpu(device: str, announce: bool = False) -> str:
    """Enable one GPU for Cycles (OptiX first, then CUDA); returns its name, logged once."""
    index = int(device.partition(":")[2] or 0)
    prefs = bpy.context.preferences.addons["cycles"].preferences
    seen = []
    for backend in ("OPTIX", "CUDA"):
        try:
            prefs.compute_device_type = backend
        except TypeError:  # this Blender build lacks the backend
            continue
        prefs.get_devices()
        gpus = [d for d in prefs.devices if d.type == backend]
        seen += [f"{backend}: {d.name}" for d in gpus]
        if index < len(gpus):
            for d in prefs.devices:
                d.use = d is gpus[index]
            if announce:
                log.info("Cycles renders on %s (%s)", gpus[index].name, backend)
            return str(gpus[index].name)
    found = ", ".join(seen) or "none (only the CPU)"
    raise DeviceError(
        f"--device {device}: Cycles sees no such OptiX or CUDA GPU (GPUs found: {found}); use --device cpu"
    )


def _matrix(m: np.ndarray):
    from mathutils import Matrix

    return Matrix([list(map(float, row)) for row in m])
