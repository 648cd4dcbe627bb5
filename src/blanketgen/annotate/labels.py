"""Per frame and per subject: which keypoints are seen, hidden, or out of the image, and
the masks that say why.

A keypoint is
- out of the image (COCO v = 0) when it projects outside the frame or lies behind the camera;
- hidden by the blanket when the camera ray crosses the blanket before it and the render
  shows blanket at its pixel (``visibility.hidden_by_blanket``);
- hidden by a body when another subject's mesh is nearer at its pixel than the keypoint
  (read off the rasterised depth), or when its own body is in front of it: a joint lies
  inside a limb and is seen through that limb's near surface, so the camera ray's last
  crossing of its own skin is that surface; every crossing pair before it is another part
  of the body in front (a hand before the hip). With the mesh's part labels (from its
  skinning weights), the parts around the joint itself never count (the nose is not in
  front of the head joint); parts thinner than 2 cm along the ray (a fingertip, a grazed
  edge) do not hide. Face
  landmarks lie on the skin: crossings within 1 cm of them are their own skin, and
  anything in front hides them (the nose seen from behind).
Otherwise it is visible (v = 2). Occluders that exist only in the photo (furniture, props)
are not known to us and not labelled.

Masks: ``visible`` is where the subject is the nearest body and no blanket is drawn;
``blanket_over`` is where the blanket lies over the subject's silhouette (as seen without
the blanket: nearest body, other people in front excluded). Coverage is their ratio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blanketgen.annotate.visibility import hidden_by_blanket, occluder_thickness, pixels, projected_near
from blanketgen.body.joints import SMPL_PARENTS
from blanketgen.camera import Intrinsics
from blanketgen.lens import LensWarp
from blanketgen.mesh.raster import owner_map, rasterize_depth

VISIBLE, HIDDEN, OUTSIDE = 2, 1, 0
_BODY_DEPTH_TOLERANCE_M = 0.01  # another body must be this much nearer than the keypoint
_SURFACE_MARGIN_M = 0.01  # face landmarks ignore their own skin within this distance
_MIN_OCCLUDER_M = 0.02  # own-body parts thinner than this along the ray do not hide


@dataclass
class SubjectLabels:
    """One subject in one frame. Keypoint arrays run over the points given (joints, then
    surface landmarks); v in {0, 1, 2} as in COCO."""

    v: np.ndarray  # (P,) int
    hidden_by_blanket: np.ndarray  # (P,) bool
    hidden_by_body: np.ndarray  # (P,) bool
    in_image: np.ndarray  # (P,) bool
    visible_mask: np.ndarray  # (H, W) bool
    blanket_over_mask: np.ndarray  # (H, W) bool
    silhouette_px: int  # pixels where the subject is the nearest body
    coverage: float  # blanket_over / silhouette, NaN when the subject is not in view


def label_frame(
    K: Intrinsics,
    bodies_cam: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray | None]],
    joints_cam: list[np.ndarray],
    landmarks_cam: list[np.ndarray],
    alpha: np.ndarray,
    blanket_cam: np.ndarray | None,
    blanket_triangles: np.ndarray | None,
    threshold: float = 0.5,
    depths: list[np.ndarray] | None = None,
    lens: LensWarp | None = None,
) -> list[SubjectLabels]:
    """Labels for every subject of one frame.

    bodies_cam: per subject (vertices (V, 3), faces (F, 3), face_parts (F,) or None) in the camera
    frame (with parts, joints must be SMPL's 24); joints_cam: per subject (J, 3) joints inside the body; landmarks_cam: per subject (L, 3)
    points on the skin (may be empty); alpha (H, W): the blanket render's alpha;
    blanket_cam/blanket_triangles: the blanket mesh in the camera frame (None: no blanket);
    depths: per subject its rasterised depth map, when a renderer drew them (raster.depth);
    by default mesh.raster draws them. lens: the frame's distorting lens (lens.warp_rgba
    made ``alpha``): the depth maps are drawn (or were, when given) on its pinhole canvas
    and warped like the layer, and every keypoint looks the maps up at its distorted pixel,
    so the masks and labels lie on the distorted frame.
    """
    if depths is None:
        depths = [rasterize_depth(v, f, K if lens is None else lens.canvas) for v, f, _ in bodies_cam]
    if lens is not None:
        depths = [lens.warp(d, nearest=True, fill=np.inf) for d in depths]
    owner, nearest = owner_map(depths)
    blanket = alpha > threshold
    out = []
    for q, ((v, f, parts), joints, marks) in enumerate(zip(bodies_cam, joints_cam, landmarks_cam, strict=True)):
        marks = np.asarray(marks, dtype=np.float64).reshape(-1, 3)
        pts = np.concatenate([np.asarray(joints, dtype=np.float64), marks])
        nj = len(joints)
        uv, in_image = pixels(pts, K, lens)
        if blanket_cam is not None and blanket_triangles is not None:
            by_blanket, _ = hidden_by_blanket(pts, blanket_cam, blanket_triangles, alpha, K, threshold, lens)
        else:
            by_blanket = np.zeros(len(pts), dtype=bool)
        # Other people: the nearest body at the keypoint's pixel is someone else, in front.
        px = np.where(in_image)[0]
        other = np.zeros(len(pts), dtype=bool)
        o = owner[uv[px, 1], uv[px, 0]]
        other[px] = (o >= 0) & (o != q) & (nearest[uv[px, 1], uv[px, 0]] < pts[px, 2] - _BODY_DEPTH_TOLERANCE_M)
        # Own body: crossings of its own skin on the way to the keypoint.
        tri = np.asarray(v, dtype=np.float64)[np.asarray(f)]
        margin = np.r_[np.zeros(nj), np.full(len(marks), _SURFACE_MARGIN_M)]
        thick = np.zeros(len(pts))
        if len(px):
            near = _faces_near_rays(v, f, pts[px], K)
            own = [_own_parts(int(k)) if (k < nj and parts is not None and nj == 24) else set() for k in px]
            thick[px] = occluder_thickness(
                pts[px],
                tri[near],
                margin[px],
                px >= nj,
                triangle_parts=None if parts is None else np.asarray(parts)[near],
                own_parts=own,
            )
        self_hidden = thick >= _MIN_OCCLUDER_M
        by_body = (other | self_hidden) & in_image
        by_blanket &= in_image
        v_ = np.where(~in_image, OUTSIDE, np.where(by_blanket | by_body, HIDDEN, VISIBLE))
        mine = owner == q
        silhouette = int(mine.sum())
        over = mine & blanket
        out.append(
            SubjectLabels(
                v_,
                by_blanket,
                by_body,
                in_image,
                mine & ~blanket,
                over,
                silhouette,
                float(over.sum() / silhouette) if silhouette else float("nan"),
            )
        )
    return out


def _own_parts(j: int) -> set[int]:
    """The body parts around SMPL joint j (its own, its parent's, its children's): they hold
    the joint, so they never hide it."""
    return {j, SMPL_PARENTS[j]} | {c for c, par in enumerate(SMPL_PARENTS) if par == j}


def _faces_near_rays(vertices: np.ndarray, faces: np.ndarray, pts: np.ndarray, K: Intrinsics) -> np.ndarray:
    """Indices of the triangles in front of the camera whose image bounding box holds some
    keypoint's pixel: the only ones a camera ray to a keypoint can cross, a small share of the mesh."""
    front, near = projected_near(vertices, faces, pts, K)
    return np.where(front & near)[0]
