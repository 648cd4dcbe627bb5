"""A rasterised renderer with the Cycles backend's scene: headless OpenGL (moderngl on EGL;
Mesa's llvmpipe on a CPU, the driver's GPU where there is one).

Mode 'blanket': bodies and bed drawn to depth only, exact holdouts; each blanket
subdivided as Cycles draws it (mesh.subdivision), shaded like its Principled material
(diffuse base colour, sheen, a weak GGX specular) under the same sun, with a shadow map
that every object casts into, and the same uniform grey world as ambient light. Mode
'source': skin-coloured bodies on a visible bed in front of the world colour, opaque.
Anti-aliased by multisampling (MSAA samples a pixel, 8 bits a channel, resolved in a shader by
averaging: premultiplied colour and coverage, turned into straight alpha); colours are
display-referred (sRGB, as Cycles' "Standard" view). In mode 'blanket' only the blankets'
box on screen is drawn and read back: outside it the layer is empty.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from blanketgen.camera import Intrinsics, camera_center, gl_projection
from blanketgen.config import RenderConfig
from blanketgen.device import DeviceError
from blanketgen.mesh.normals import grid_normals, vertex_normals
from blanketgen.mesh.subdivision import grid_size, grid_triangles, subdivide_grid
from blanketgen.raster.depth import GlDepthMaps
from blanketgen.raster.shaders import (
    DEPTH_FRAGMENT,
    DEPTH_VERTEX,
    RESOLVE_FRAGMENT,
    RESOLVE_VERTEX,
    SHADE_FRAGMENT,
    SHADE_VERTEX,
)
from blanketgen.render.base import RenderFrame, RenderJob
from blanketgen.render.lighting import SHEET, SKIN, WORLD_COLOR, sun_direction
from blanketgen.render.registry import check_mode

MSAA = 4  # samples per pixel (llvmpipe's most; GPUs take more, but 4 matches Cycles' edges)
SHADOW_SIZE = 2048
BOX_MARGIN = 2  # pixels around the blankets' projected box (the multisample footprint is 1)

# One mesh to draw: vertices, triangles, vertex normals (None: computed when shaded), and its
# look (colour, roughness, sheen), or None for a holdout.
Item = tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple | None]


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
        self._resolve: Any = self.ctx.program(vertex_shader=RESOLVE_VERTEX, fragment_shader=RESOLVE_FRAGMENT)
        self._resolve_vao = self.ctx.vertex_array(self._resolve, [])
        self._depth_maps: GlDepthMaps | None = None

    def depth_maps(self, K: Intrinsics, meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """Per camera-frame mesh, its depth map for the labels (raster.depth), drawn here."""
        if self._depth_maps is None:
            self._depth_maps = GlDepthMaps(self.ctx)
        return self._depth_maps(K, meshes)

    def _mesh(self, program: Any, item: Item, normals: bool) -> tuple[Any, list[Any]]:
        """A vertex array and the buffers it holds (released with it after the frame)."""
        vertices, faces, vn, _ = item
        v = np.asarray(vertices, dtype=np.float32)
        ibo = self.ctx.buffer(np.ascontiguousarray(faces, dtype=np.int32).tobytes())
        if normals:
            vn = vertex_normals(vertices, faces) if vn is None else vn
            vbo = self.ctx.buffer(np.hstack([v, vn.astype(np.float32)]).tobytes())
            return self.ctx.vertex_array(program, [(vbo, "3f 3f", "in_pos", "in_normal")], ibo), [vbo, ibo]
        vbo = self.ctx.buffer(v.tobytes())
        return self.ctx.vertex_array(program, [(vbo, "3f", "in_pos")], ibo), [vbo, ibo]

    def render(self, job: RenderJob, frames: Iterable[RenderFrame]) -> Iterator[np.ndarray]:
        check_mode("raster", self.modes, job.mode)
        K, ctx = job.intrinsics, self.ctx
        samples = min(MSAA, ctx.max_samples)
        ms_color = ctx.texture((K.width, K.height), 4, samples=samples)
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
                rgba = self._frame(job, frame, targets, ms_color, shadow, held)
                for obj in held:
                    obj.release()
                held.clear()
                yield rgba
        finally:
            for obj in [*held, *targets, ms_color, ms_depth, color, shadow]:
                obj.release()

    def _items(self, job: RenderJob, frame: RenderFrame) -> list[Item]:
        """The frame's meshes, bodies, bed and props first, then the blankets."""
        holdout = job.mode == "blanket"
        items: list[Item] = [
            (np.asarray(v, np.float64), f, None, None if holdout else (*SKIN, 0.0))
            for v, f in zip(frame.bodies, job.body_faces, strict=True)
        ]
        bed_v, bed_q = job.plan.bed_box()
        items.append(
            (
                bed_v,
                np.concatenate([bed_q[:, [0, 1, 2]], bed_q[:, [0, 2, 3]]]),
                None,
                None if holdout else (*SHEET, 0.0),
            )
        )
        items += [
            (p.vertices, p.triangles, None, None if holdout else (p.color, SHEET[1], 0.0)) for p in job.plan.props
        ]
        if job.mode in ("blanket", "scene"):
            rc = job.settings
            for look, v in zip(job.blankets, frame.blankets, strict=True):
                n = grid_size(int(np.max(look.quads)) + 1)
                levels = _levels(job.intrinsics, frame.extrinsic, np.asarray(v, np.float64), n, rc)
                fine = subdivide_grid(v, n, levels)
                m = n * 2**levels
                items.append(
                    (fine, grid_triangles(m), grid_normals(fine, m), (look.color, rc.roughness, rc.sheen_weight))
                )
        return items

    def _frame(
        self, job: RenderJob, frame: RenderFrame, targets: tuple, ms_color: Any, shadow: Any, held: list[Any]
    ) -> np.ndarray:
        K, rc, ctx, E = job.intrinsics, job.settings, self.ctx, frame.extrinsic
        fbo, resolved, shadow_fbo = targets
        items = self._items(job, frame)
        # Bounds need only the blankets' control grids: a subdivided surface lies inside its
        # control points' convex hull.
        drawn = len(job.blankets) if job.mode != "source" else 0
        controls = [np.asarray(v, np.float64).reshape(-1, 3) for v in frame.blankets[:drawn]]
        points = np.concatenate([v for v, *_ in items[: len(items) - drawn]] + controls)
        depth = (points @ E[:3, :3].T + E[:3, 3])[:, 2]
        near = max(0.01, 0.5 * float(depth[depth > 0].min(initial=1.0)))
        view_proj = gl_projection(K, near, 2.0 * float(depth.max()) + 1.0) @ E
        sun = sun_direction(E)
        light = _light_projection(sun, points)
        world = np.asarray(WORLD_COLOR) * rc.world_strength
        box = (0, 0, K.width, K.height)
        if job.mode == "blanket":  # only the blankets' box can be other than transparent
            found = _screen_box(K, E, np.concatenate(controls), near) if controls else (0, 0, 0, 0)
            box = found or box  # none found: a blanket reaches behind the camera
            if box[2] * box[3] == 0:
                return np.zeros((K.height, K.width, 4), np.float32)
        x, y, w, h = box
        gl_box = (x, K.height - y - h, w, h)  # the multisample frame's rows run bottom up

        shadow_fbo.use()  # every object casts a shadow, holdouts included (as in Cycles)
        shadow_fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        self._depth["proj"].write(light.T.astype("f4").tobytes())
        depth_vaos = []
        for item in items:
            vao, buffers = self._mesh(self._depth, item, normals=False)
            vao.render()
            depth_vaos.append(vao)
            held += [vao, *buffers]

        fbo.use()
        ctx.viewport = (0, 0, K.width, K.height)
        fbo.scissor = gl_box
        fbo.use()
        if job.mode == "blanket":
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=gl_box)
        else:
            bg = np.where(world <= 0.0031308, 12.92 * world, 1.055 * world ** (1 / 2.4) - 0.055)
            fbo.clear(float(bg[0]), float(bg[1]), float(bg[2]), 1.0, depth=1.0, viewport=gl_box)
        self._depth["proj"].write(view_proj.T.astype("f4").tobytes())
        fbo.color_mask = (False, False, False, False)  # holdouts: depth only
        fbo.use()
        for vao, item in zip(depth_vaos, items, strict=True):
            if item[3] is None:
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
        for item in items:
            look = item[3]
            if look is not None:
                s["base_color"].value = tuple(look[0])
                s["roughness"].value = look[1]
                s["sheen_weight"].value = look[2]
                vao, buffers = self._mesh(s, item, normals=True)
                vao.render()
                held += [vao, *buffers]
        ctx.disable(ctx.DEPTH_TEST)
        resolved.scissor = (x, y, w, h)  # the resolve writes rows top down
        resolved.use()
        ms_color.use(location=0)
        self._resolve["frame"].value = 0
        self._resolve["samples"].value = ms_color.samples
        self._resolve_vao.render(vertices=3)
        out = np.zeros((K.height, K.width, 4), np.float32)
        out[y : y + h, x : x + w] = np.frombuffer(
            resolved.read(viewport=(x, y, w, h), components=4, dtype="f4"), np.float32
        ).reshape(h, w, 4)
        return out


def _screen_box(K: Intrinsics, E: np.ndarray, points: np.ndarray, near: float) -> tuple[int, int, int, int] | None:
    """(x, y, width, height) in image pixels, rows top down, holding every point's pixel and
    BOX_MARGIN around it, clipped to the frame; None when a point lies before the near plane."""
    cam = points @ E[:3, :3].T + E[:3, 3]
    if (cam[:, 2] <= near).any():
        return None
    u = K.fx * cam[:, 0] / cam[:, 2] + K.cx
    v = K.fy * cam[:, 1] / cam[:, 2] + K.cy
    x0 = int(np.clip(np.floor(u.min() + 0.5) - BOX_MARGIN, 0, K.width))
    x1 = int(np.clip(np.floor(u.max() + 0.5) + BOX_MARGIN + 1, 0, K.width))
    y0 = int(np.clip(np.floor(v.min() + 0.5) - BOX_MARGIN, 0, K.height))
    y1 = int(np.clip(np.floor(v.max() + 0.5) + BOX_MARGIN + 1, 0, K.height))
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def _levels(K: Intrinsics, E: np.ndarray, grid: np.ndarray, n: int, rc: RenderConfig) -> int:
    """The subdivision level for one blanket's (n+1)^2 control grid: the fewest levels that
    bring its cells' median edge on screen to render.raster_cell_px, at least 1 (level 0 draws
    the control grid, not the limit surface) and at most render.subdivision_levels."""
    top = rc.subdivision_levels
    cam = (grid @ E[:3, :3].T + E[:3, 3]).reshape(n + 1, n + 1, 3)
    if rc.raster_cell_px == 0.0 or top <= 1 or (cam[..., 2] <= 1e-6).any():
        return top
    uv = np.stack([K.fx * cam[..., 0], K.fy * cam[..., 1]], axis=-1) / cam[..., 2:]
    edges = np.concatenate([np.linalg.norm(np.diff(uv, axis=a), axis=-1).ravel() for a in (0, 1)])
    cell = float(np.median(edges))
    return int(np.clip(math.ceil(math.log2(max(cell / rc.raster_cell_px, 1.0))), 1, top))
