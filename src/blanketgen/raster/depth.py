"""Per-body camera depth maps drawn by OpenGL, for the labels (annotate.labels).

The same maps as mesh.raster.rasterize_depth (the nearest surface's camera z at every
pixel centre, inf where the mesh does not cover it, both windings filled), drawn with the
raster backend's context instead of numpy, which is far slower at full resolution
(docs/validation.md). Each pixel holds the interpolated camera z itself (a
float32 colour target, no multisampling), not the depth buffer's 24-bit value, so depths
are exact to float32; GL's pixel-centre convention is camera.gl_projection's, the
numpy rasteriser's. Pixels whose centre lies exactly on a triangle edge may fall to the
neighbouring triangle (GL's top-left rule): tests/test_raster.py bounds the difference.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from blanketgen.camera import Intrinsics, gl_projection

_VERTEX = """
#version 330
uniform mat4 proj;
in vec3 in_pos;
out float v_z;
void main() { v_z = in_pos.z; gl_Position = proj * vec4(in_pos, 1.0); }
"""

_FRAGMENT = """
#version 330
in float v_z;
out vec4 f_depth;
void main() { f_depth = vec4(v_z, 0.0, 0.0, 1.0); }
"""

_NEAR = 1e-3  # metres, as mesh.raster: nearer faces are dropped


class GlDepthMaps:
    """Draws camera-frame meshes into float32 depth maps with a moderngl context."""

    def __init__(self, ctx: Any) -> None:
        self.ctx = ctx
        self.program: Any = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)

    def __call__(self, K: Intrinsics, meshes: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        """meshes: per body (vertices (V, 3) in the camera frame, faces (F, 3)) -> per body
        (H, W) float32 depth, inf where it does not cover the pixel centre."""
        ctx = self.ctx
        color = ctx.renderbuffer((K.width, K.height), 1, dtype="f4")
        depth = ctx.depth_renderbuffer((K.width, K.height))
        fbo = ctx.framebuffer([color], depth)
        held: list[Any] = [fbo, color, depth]
        out = []
        try:
            fbo.use()
            ctx.viewport = (0, 0, K.width, K.height)
            ctx.enable(ctx.DEPTH_TEST)
            ctx.disable(ctx.CULL_FACE)
            for v, f in meshes:
                v = np.asarray(v, dtype=np.float32)
                faces = np.asarray(f, dtype=np.int32)
                faces = faces[(v[faces, 2] > _NEAR).all(axis=1)]
                fbo.clear(red=np.inf, depth=1.0)
                if len(faces):
                    z = v[faces, 2]
                    # The depth test's 24 bits spread over [near, far]: near as far out as the mesh allows.
                    near, far = max(_NEAR, 0.5 * float(z.min())), 2.0 * float(z.max()) + 1.0
                    self.program["proj"].write(gl_projection(K, near, far).T.astype("f4").tobytes())
                    vbo = ctx.buffer(v.tobytes())
                    ibo = ctx.buffer(np.ascontiguousarray(faces).tobytes())
                    vao = ctx.vertex_array(self.program, [(vbo, "3f", "in_pos")], ibo)
                    held += [vao, vbo, ibo]
                    vao.render()
                data = np.frombuffer(fbo.read(components=1, dtype="f4"), dtype=np.float32)
                out.append(data.reshape(K.height, K.width)[::-1].copy())  # GL's rows run bottom-up
        finally:
            for obj in held:
                obj.release()
        return out
