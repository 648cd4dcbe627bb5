"""A rasterised renderer with the Cycles backend's scene: headless OpenGL (moderngl on EGL;
Mesa's llvmpipe on a CPU, the driver's GPU where there is one).

Mode 'blanket': bodies and bed drawn to depth only, exact holdouts; each blanket
subdivided as Cycles draws it (mesh.subdivision), shaded like its Principled material
(diffuse base colour, sheen, a weak GGX specular) under the same sun, with a shadow map
that every object casts into, and the same uniform grey world as ambient light. Mode
'source': skin-coloured bodies on a visible bed in front of the world colour, opaque.
Anti-aliased by multisampling (MSAA samples a pixel, resolved by averaging: premultiplied
colour and coverage, turned into straight alpha); colours are display-referred (sRGB, as
Cycles' "Standard" view).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from blanketgen.camera import Intrinsics, camera_center, gl_projection
from blanketgen.device import DeviceError
from blanketgen.mesh.normals import vertex_normals
from blanketgen.mesh.subdivision import grid_size, grid_triangles, subdivide_grid
from blanketgen.raster.depth import GlDepthMaps
from blanketgen.raster.shaders import DEPTH_FRAGMENT, DEPTH_VERTEX, SHADE_FRAGMENT, SHADE_VERTEX
from blanketgen.render.base import RenderFrame, RenderJob
from blanketgen.render.lighting import SHEET, SKIN, WORLD_COLOR, sun_direction
from blanketgen.render.registry import check_mode

MSAA = 4  # samples per pixel (llvmpipe's most; GPUs take more, but 4 matches Cycles' edges)
SHADOW_SIZE = 2048


def _light_projection(direction: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Orthographic clip matrix looking along ``direction`` that holds every point."""
    z = direction / np.linalg.norm(direction)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    local = points @ R.T
    lo, hi = local.min(0) - 0.05, local.max(0) + 0.05
    S = np.eye(4)
    S[:3, :3] = np.diag(2.0 / (hi - lo)) @ R
    S[:3, 3] = -(hi + lo) / (hi - lo)
    return S


class RasterRenderer:
    """Renders RenderJobs in modes 'blanket', 'source' and 'scene' with OpenGL 3.3 on EGL. ``device``
    'cpu' takes Mesa's software rasteriser; 'cuda' / 'cuda:N' the N-th EGL device."""

    extra = "raster"  # the optional dependency group it needs
    modes = frozenset({"blanket", "source", "scene"})

    def __init__(self, device: str = "cpu") -> None:
        import moderngl

        kwargs: dict[str, Any] = {"backend": "egl"}
        if device != "cpu":
            kwargs["device_index"] = int(device.partition(":")[2] or 0)
        try:
            self.ctx = moderngl.create_standalone_context(require=330, **kwargs)
        except Exception as err:  # noqa: BLE001 - moderngl raises plain Exceptions
            raise DeviceError(
                f"--device {device}: no OpenGL 3.3 context through EGL ({err}); "
                "on a CPU machine install Mesa's EGL (libegl1 libegl-mesa0 libgl1-mesa-dri)"
            ) from None
        self.device = device
        self.renderer_name = self.ctx.info.get("GL_RENDERER", "?")
        # Any: moderngl types program[name] as a union that only a Uniform satisfies.
        self._shade: Any = self.ctx.program(vertex_shader=SHADE_VERTEX, fragment_shader=SHADE_FRAGMENT)
        self._depth: Any = self.ctx.program(vertex_shader=DEPTH_VERTEX, fragment_shader=DEPTH_FRAGMENT)
        self._depth_maps: GlDepthMaps | None = None

    def depth_maps(self, K: Intrinsics, meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """Per camera-frame mesh, its depth map for the labels (raster.depth), drawn here."""
        if self._depth_maps is None:
            self._depth_maps = GlDepthMaps(self.ctx)
        return self._depth_maps(K, meshes)

    def _mesh(self, program: Any, vertices: np.ndarray, faces: np.ndarray, normals: bool) -> tuple[Any, list[Any]]:
        """A vertex array and the buffers it holds (released with it after the frame)."""
        v = np.asarray(vertices, dtype=np.float32)
        ibo = self.ctx.buffer(np.ascontiguousarray(faces, dtype=np.int32).tobytes())
        if normals:
            vbo = self.ctx.buffer(np.hstack([v, vertex_normals(v, faces).astype(np.float32)]).tobytes())
            return self.ctx.vertex_array(program, [(vbo, "3f 3f", "in_pos", "in_normal")], ibo), [vbo, ibo]
        vbo = self.ctx.buffer(v.tobytes())
        return self.ctx.vertex_array(program, [(vbo, "3f", "in_pos")], ibo), [vbo, ibo]

    def render(self, job: RenderJob, frames: Iterable[RenderFrame]) -> Iterator[np.ndarray]:
        check_mode("raster", self.modes, job.mode)
        K, ctx = job.intrinsics, self.ctx
        samples = min(MSAA, ctx.max_samples)
        ms_color = ctx.renderbuffer((K.width, K.height), 4, samples=samples, dtype="f4")
        ms_depth = ctx.depth_renderbuffer((K.width, K.height), samples=samples)
        color = ctx.texture((K.width, K.height), 4, dtype="f4")
        shadow = ctx.depth_texture((SHADOW_SIZE, SHADOW_SIZE))
        shadow.compare_func = "<="
        shadow.filter = (ctx.LINEAR, ctx.LINEAR)
        targets = (
            ctx.framebuffer([ms_color], ms_depth),
            ctx.framebuffer([color]),
            ctx.framebuffer(depth_attachment=shadow),
        )
        held: list[Any] = []  # one frame's buffers; everything is released however the loop ends
        try:
            for frame in frames:
                rgba = self._frame(job, frame, targets, color, shadow, held)
                for obj in held:
                    obj.release()
                held.clear()
                yield rgba
        finally:
            for obj in [*held, *targets, ms_color, ms_depth, color, shadow]:
                obj.release()

    def _items(self, job: RenderJob, frame: RenderFrame) -> list[tuple[np.ndarray, np.ndarray, tuple | None]]:
        """The frame's meshes: (vertices, triangles, (colour, roughness, sheen), or None for a holdout)."""
        holdout = job.mode == "blanket"
        items: list[tuple[np.ndarray, np.ndarray, tuple | None]] = [
            (np.asarray(v, np.float64), f, None if holdout else (*SKIN, 0.0))
            for v, f in zip(frame.bodies, job.body_faces, strict=True)
        ]
        bed_v, bed_q = job.plan.bed_box()
        items.append(
            (bed_v, np.concatenate([bed_q[:, [0, 1, 2]], bed_q[:, [0, 2, 3]]]), None if holdout else (*SHEET, 0.0))
        )
        items += [(p.vertices, p.triangles, None if holdout else (p.color, SHEET[1], 0.0)) for p in job.plan.props]
        if job.mode in ("blanket", "scene"):
            rc, levels = job.settings, job.settings.subdivision_levels
            for look, v in zip(job.blankets, frame.blankets, strict=True):
                n = grid_size(int(np.max(look.quads)) + 1)
                items.append(
                    (
                        subdivide_grid(v, n, levels),
                        grid_triangles(n * 2**levels),
                        (look.color, rc.roughness, rc.sheen_weight),
                    )
                )
        return items

    def _frame(
        self, job: RenderJob, frame: RenderFrame, targets: tuple, color: Any, shadow: Any, held: list[Any]
    ) -> np.ndarray:
        K, rc, ctx, E = job.intrinsics, job.settings, self.ctx, frame.extrinsic
        fbo, resolved, shadow_fbo = targets
        items = self._items(job, frame)
        points = np.concatenate([v for v, _, _ in items])
        depth = (points @ E[:3, :3].T + E[:3, 3])[:, 2]
        near = max(0.01, 0.5 * float(depth[depth > 0].min(initial=1.0)))
        view_proj = gl_projection(K, near, 2.0 * float(depth.max()) + 1.0) @ E
        sun = sun_direction(E)
        light = _light_projection(sun, points)
        world = np.asarray(WORLD_COLOR) * rc.world_strength

        shadow_fbo.use()  # every object casts a shadow, holdouts included (as in Cycles)
        shadow_fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        self._depth["proj"].write(light.T.astype("f4").tobytes())
        depth_vaos = []
        for v, f, _ in items:
            vao, buffers = self._mesh(self._depth, v, f, normals=False)
            vao.render()
            depth_vaos.append(vao)
            held += [vao, *buffers]

        fbo.use()
        ctx.viewport = (0, 0, K.width, K.height)
        if job.mode == "blanket":
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        else:
            bg = np.where(world <= 0.0031308, 12.92 * world, 1.055 * world ** (1 / 2.4) - 0.055)
            fbo.clear(float(bg[0]), float(bg[1]), float(bg[2]), 1.0, depth=1.0)
        self._depth["proj"].write(view_proj.T.astype("f4").tobytes())
        fbo.color_mask = (False, False, False, False)  # holdouts: depth only
        fbo.use()
        for vao, (_, _, look) in zip(depth_vaos, items, strict=True):
            if look is None:
                vao.render()
        fbo.color_mask = (True, True, True, True)
        fbo.use()
        shadow.use(location=0)
        s = self._shade
        s["shadow_map"].value = 0
        s["view_proj"].write(view_proj.T.astype("f4").tobytes())
        s["light_proj"].write(light.T.astype("f4").tobytes())
        s["sun_dir"].value = tuple(sun)
        s["sun_strength"].value = rc.sun_strength
        s["world"].value = tuple(world)
        s["cam_pos"].value = tuple(camera_center(E))
        s["specular_level"].value = rc.specular_ior_level
        for v, f, look in items:
            if look is not None:
                s["base_color"].value = tuple(look[0])
                s["roughness"].value = look[1]
                s["sheen_weight"].value = look[2]
                vao, buffers = self._mesh(s, v, f, normals=True)
                vao.render()
                held += [vao, *buffers]
        ctx.copy_framebuffer(resolved, fbo)  # the multisample resolve
        raw = np.frombuffer(color.read(), dtype=np.float32).reshape(K.height, K.width, 4)[::-1]
        return _straight(raw)


def _straight(rgba: np.ndarray) -> np.ndarray:
    """Resolved samples (premultiplied colour, coverage) -> float32 straight alpha. Only
    partly covered pixels change: where nothing was drawn colour is already 0, and a fully
    covered pixel's premultiplied colour is its colour."""
    out = np.array(rgba, dtype=np.float32)
    a = out[..., 3]
    edge = (a > 0.0) & (a < 1.0)
    out[edge, :3] = np.clip(out[edge, :3] / a[edge, None], 0.0, 1.0)
    return out
