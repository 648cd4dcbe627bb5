"""Which joints the blanket hides, decided from our own scene.

A joint is hidden by the blanket when the ray from the camera to it crosses the blanket
before reaching it, and the render shows blanket at the joint's pixel (alpha > 0.5, so
nothing held out in front, such as another person, covers that blanket).
"""

from __future__ import annotations

import numpy as np

from blanketgen.camera import Intrinsics, project
from blanketgen.lens import LensWarp
from blanketgen.mesh.rays import first_hit, ray_hits


def occluder_thickness(
    points: np.ndarray,
    triangles: np.ndarray,
    margin_m: np.ndarray | float = 0.0,
    on_surface: np.ndarray | bool = False,
    chunk: int = 4096,
    triangle_parts: np.ndarray | None = None,
    own_parts: list | None = None,
) -> np.ndarray:
    """(R,) metres of closed surface the segment camera -> point passes through before it.

    The (F, 3, 3) triangles form closed skin; its crossings before the point, taken in
    pairs from the camera (enter, exit), bound the parts in front. A point inside the mesh
    has one unpaired last crossing, its own part's near surface, which does not count. A
    point on the surface (on_surface) has no part of its own around it: an unpaired last
    crossing is a part in front reaching up to it, and counts. Crossings within margin_m of
    the point are ignored (a landmark's own skin). With triangle_parts (F,) and own_parts
    (one collection per point), the point's own parts do not count at all: the nose is not
    in front of the head joint, the hand is in front of the hip.
    """
    p = np.asarray(points, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.float64)
    dist = np.maximum(np.linalg.norm(p, axis=1), 1e-9)
    t_max = 1.0 - np.asarray(margin_m, dtype=np.float64) / dist
    hits = [ray_hits(p, tri[s : s + chunk]) for s in range(0, len(tri), chunk)] or [np.full((len(p), 0), np.inf)]
    t = np.concatenate(hits, axis=1)
    if triangle_parts is not None and own_parts is not None:
        for r, own in enumerate(own_parts):
            if own:
                t[r, np.isin(triangle_parts, list(own))] = np.inf
    out = np.zeros(len(p))
    surface = np.broadcast_to(np.asarray(on_surface, dtype=bool), (len(p),))
    for r in range(len(p)):
        tr = np.sort(t[r][t[r] < t_max[r]])
        # A ray through an edge or vertex hits every face that shares it: one crossing.
        tr = tr[np.r_[True, np.diff(tr) * dist[r] > 1e-6]] if len(tr) else tr
        pairs = tr[: len(tr) // 2 * 2].reshape(-1, 2)
        out[r] = float((pairs[:, 1] - pairs[:, 0]).sum() * dist[r])
        if surface[r] and len(tr) % 2:
            out[r] += float((t_max[r] - tr[-1]) * dist[r])
    return out


def hidden_by_blanket(
    joints_cam: np.ndarray,
    blanket_cam: np.ndarray,
    blanket_triangles: np.ndarray,
    alpha: np.ndarray,
    K: Intrinsics,
    threshold: float = 0.5,
    lens: LensWarp | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3) joints and (M, 3) blanket vertices in the camera frame, (F, 3) vertex indices,
    the blanket render's alpha (H, W) -> (hidden (J,), in_image (J,)) boolean arrays.
    ``lens``: the frame's distorting lens (``alpha`` then is the warped layer's, and each
    joint looks it up at its distorted pixel)."""
    j = np.asarray(joints_cam, dtype=np.float64)
    uv, in_image = pixels(j, K, lens)
    shown = np.zeros(len(j), dtype=bool)
    shown[in_image] = alpha[uv[in_image, 1], uv[in_image, 0]] > threshold
    # Rays are cast only to the joints whose pixel shows blanket, and only at the triangles
    # they can cross (a triangle wholly in front of the camera that a ray meets holds the
    # joint's projection; the others are all kept): the same hits, a fraction of the work.
    rows = np.flatnonzero(shown)
    t = np.full(len(j), np.inf)
    if rows.size:
        vertices, faces = np.asarray(blanket_cam), np.asarray(blanket_triangles)
        front, near = projected_near(vertices, faces, j[rows], K)
        crossed = faces[~front | near]
        if len(crossed):
            t[rows] = first_hit(j[rows], vertices[crossed])
    in_front = t < 1.0 - 1e-9  # the ray meets the blanket before the joint
    return in_front & shown, in_image


def pixels(points_cam: np.ndarray, K: Intrinsics, lens: LensWarp | None = None) -> tuple[np.ndarray, np.ndarray]:
    """((P, 2) int pixel, (P,) in_image) of each camera-frame point in the frame: through
    the lens when there is one (and then only points whose ray the pinhole canvas holds)."""
    p = np.asarray(points_cam, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv_f = project(p, K) if lens is None else lens.project(p)
    uv = np.rint(np.nan_to_num(uv_f, nan=-1.0, posinf=-1.0, neginf=-1.0).clip(-(2**30), 2**30)).astype(int)
    inside = (p[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < K.width) & (uv[:, 1] >= 0) & (uv[:, 1] < K.height)
    if lens is not None:
        inside &= lens.on_canvas(p)
    return uv, inside


def projected_near(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, K: Intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """(front (F,), near (F,)): the triangles wholly in front of the camera (z > 1 mm), and
    those whose image bounding box holds some point's projection, a pixel's margin around
    it. A camera ray to a point can cross a triangle in front only if it is near. Each vertex
    is projected once, and the points are taken one at a time (no (P, F, 2) temporaries)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    front = (v[:, 2] > 1e-3)[f].all(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):  # vertices behind the camera: not front anyway
        uv = project(v, K)[f]
    lo, hi = uv.min(axis=1), uv.max(axis=1)
    near = np.zeros(len(f), dtype=bool)
    for x, y in project(np.asarray(points, dtype=np.float64), K):
        near |= (lo[:, 0] <= x + 1) & (hi[:, 0] >= x - 1) & (lo[:, 1] <= y + 1) & (hi[:, 1] >= y - 1)
    return front, near
