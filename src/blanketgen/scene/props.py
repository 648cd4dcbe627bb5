"""Static furniture on the bed besides the mattress: the pillow of a synthetic
in-bed scene (blanketgen.synth). A prop is a closed triangle mesh fixed in the scene's
frame; cloth backends collide the blanket with it, renderers draw it like the bed (a
holdout in blanket mode, its own colour otherwise), and the synthetic depth
camera sees it.

The pillow is rigid. Where the head lies on it the head sinks in (the two meshes
intersect): that stands for the pillow's compression, which a rigid collider cannot show,
and no check counts body-prop intersection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PILLOW_ROUNDNESS = 0.35  # height ~ ((1 - a^2)(1 - c^2))^this: flat on top, rounded to a seam at the edge
PILLOW_COLOR = (0.85, 0.86, 0.88)  # a white pillowcase, a little cooler than the sheet


@dataclass(frozen=True)
class Prop:
    """A named closed mesh: vertices (V, 3) in the scene's frame, triangles (F, 3) facing out."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    color: tuple[float, float, float]

    def shifted(self, offset: np.ndarray) -> Prop:
        """The same prop moved by ``offset`` (into a segment's pinned frame)."""
        return Prop(self.name, self.vertices + np.asarray(offset, float), self.triangles, self.color)


def pillow(
    centre: np.ndarray, along: np.ndarray, up: np.ndarray, size: tuple[float, float, float], n: int = 16
) -> Prop:
    """A pillow resting on a surface: ``centre`` is the middle of its bottom, ``along`` the
    bed's long axis, ``up`` away from the mattress; ``size`` is (along, across, height).
    Its top and bottom share the seam, so the mesh is closed (winding numbers inside it are 1)."""
    if min(size) <= 0 or n < 2:
        raise ValueError(f"pillow size must be positive (got {size}) and n >= 2 (got {n})")
    u = np.asarray(along, float) / np.linalg.norm(along)
    up_ = np.asarray(up, float) / np.linalg.norm(up)
    w = np.cross(up_, u)
    t = np.linspace(-1.0, 1.0, n + 1)
    a, c = np.meshgrid(t, t, indexing="ij")
    h = size[2] * np.clip((1 - a**2) * (1 - c**2), 0.0, None) ** PILLOW_ROUNDNESS
    local_top = np.stack([a * size[0] / 2, c * size[1] / 2, h], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    interior = idx[1:-1, 1:-1].ravel()
    bottom_idx = idx.copy()  # the bottom's vertex for each grid point: the seam's are the top's
    bottom_idx[1:-1, 1:-1] = len(local_top) + np.arange(len(interior)).reshape(n - 1, n - 1)
    local = np.concatenate([local_top, local_top[interior] * np.array([1.0, 1.0, 0.0])])

    def quads(ix: np.ndarray) -> np.ndarray:
        return np.stack([ix[:-1, :-1], ix[1:, :-1], ix[1:, 1:], ix[:-1, 1:]], axis=-1).reshape(-1, 4)

    top, bottom = quads(idx), quads(bottom_idx)[:, ::-1]
    tris = np.concatenate([q[:, [0, 1, 2]] for q in (top, bottom)] + [q[:, [0, 2, 3]] for q in (top, bottom)])
    verts = np.asarray(centre, float) + local[:, :1] * u + local[:, 1:2] * w + local[:, 2:] * up_
    tris = tris[
        np.abs(np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]])).sum(1) > 0
    ]
    return Prop("pillow", verts, tris, PILLOW_COLOR)


def pillow_from_spec(spec: dict, along: np.ndarray, up: np.ndarray) -> Prop:
    """The pillow a scene description holds: ``{"centre": [x, y, z], "size": [along, across, height]}``
    (its bottom's centre), oriented by the bed's long axis and its up direction."""
    centre = np.asarray(spec["centre"], float)
    size = tuple(float(x) for x in spec["size"])
    if centre.shape != (3,) or len(size) != 3:
        raise ValueError(f"centre must be 3 numbers and size 3 numbers, got {spec['centre']!r} and {spec['size']!r}")
    return pillow(centre, along, up, (size[0], size[1], size[2]))
