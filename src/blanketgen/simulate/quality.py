"""Geometric checks on a simulated blanket: does it lie on the body, never inside it?"""

from __future__ import annotations

import numpy as np

from blanketgen.mesh.closest import closest_points


def resolve_penetration(
    points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, offset: float
) -> tuple[np.ndarray, float, int]:
    """Move points that are inside the mesh onto its surface, ``offset`` outside.

    Blender's cloth leaves a few vertices inside thin, moving parts (toes and fingers,
    thinner than a blanket quad) whatever the collision settings (docs/validation.md has
    how many and how deep). Projecting them out keeps the
    rendered blanket and the occlusion it implies outside the body. Returns the fixed
    points, the deepest penetration before the fix (m) and how many points moved. Only
    points within the mesh's bounding box are searched: a closed mesh encloses nothing
    outside it, and most of a blanket hangs there.
    """
    pts = np.asarray(points)
    out = np.array(pts, dtype=np.float32, copy=True)
    v = np.asarray(vertices)
    near = np.where(((pts >= v.min(axis=0)) & (pts <= v.max(axis=0))).all(axis=1))[0]
    if not len(near):
        return out, 0.0, 0
    sd, closest, normal = closest_points(pts[near], vertices, faces)
    inside = sd < 0
    out[near[inside]] = (closest[inside] + offset * normal[inside]).astype(np.float32)
    return out, float(max(0.0, -sd.min())), int(inside.sum())


def box_local(points, frame_origin, axes, size, depth):
    """Points in the box's frame, and their distance to each of its six faces (positive inside)."""
    local = (np.asarray(points, dtype=np.float64) - frame_origin) @ np.asarray(axes).T
    L, W = size
    # Distance to each face, positive inside: -u, +u, -w, +w, top (toward the camera), bottom.
    faces = np.stack(
        [
            local[:, 0] + L / 2,
            L / 2 - local[:, 0],
            local[:, 1] + W / 2,
            W / 2 - local[:, 1],
            local[:, 2],
            depth - local[:, 2],
        ],
        axis=1,
    )
    return local, faces


def inside_box(
    points: np.ndarray,
    frame_origin: np.ndarray,
    axes: np.ndarray,
    size: tuple[float, float],
    depth: float,
    margin: float = 0.003,
) -> np.ndarray:
    """Which points lie inside a cuboid (the bed): within its footprint and past its top face.

    The box spans ``size`` along axes[0], axes[1] around ``frame_origin`` and ``depth``
    along axes[2]; ``margin`` tolerates points resting on its faces. A blanket hanging
    over the bed's edge is past the top plane but outside the box, and is fine.
    """
    _, faces = box_local(points, frame_origin, axes, size, depth)
    return (faces > margin).all(axis=1)


def resolve_box(
    points: np.ndarray,
    frame_origin: np.ndarray,
    axes: np.ndarray,
    size: tuple[float, float],
    depth: float,
    offset: float,
) -> tuple[np.ndarray, float, int]:
    """Move points inside the cuboid out through its nearest face, ``offset`` beyond it.

    The blanket squeezed between a sliding foot and the bed ends up a few millimetres in
    the mattress; this is the bed's counterpart of ``resolve_penetration``.
    """
    local, faces = box_local(points, frame_origin, axes, size, depth)
    inside = (faces > 0).all(axis=1)
    if not inside.any():
        return np.asarray(points, dtype=np.float32), 0.0, 0
    nearest = faces[inside].argmin(axis=1)
    push = faces[inside, nearest] + offset
    direction = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], float)[nearest]
    local[inside] += push[:, None] * direction
    out = (frame_origin + local @ np.asarray(axes)).astype(np.float32)
    return out, float(faces[inside, nearest].max()), int(inside.sum())


def stretch_ratio(vertices: np.ndarray, rest: np.ndarray, quads: np.ndarray, quantile: float = 0.99) -> float:
    """Edge length over rest length of the blanket's grid edges, at a high quantile.

    A quantile, not the maximum: where the blanket catches on a moving foot a few dozen
    edges stretch past 2x in otherwise sound frames while the 99th percentile stays near 1
    (docs/validation.md), whereas a solver failure stretches a large part of the grid.
    """
    q = np.asarray(quads)
    e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]]])
    cur = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    ref = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    return float(np.quantile(cur / np.maximum(ref, 1e-12), quantile))


def max_body_speed(samples: np.ndarray, dt: float) -> np.ndarray:
    """(K, V, 3) pinned body samples dt apart -> (K,) fastest vertex speed into each, m/s."""
    step = np.linalg.norm(np.diff(np.asarray(samples, dtype=np.float64), axis=0), axis=-1).max(axis=-1)
    return np.concatenate([[0.0], step / dt])


def collider_speed_limit(thickness_m: float, collision_steps: int, fps: float) -> float:
    """The speed past which a collider can cross its own shell within one collision step
    and tunnel through the cloth: shell / (1 / (steps x fps))."""
    return thickness_m * collision_steps * fps
