"""Quality control of one simulated frame: the first failing check ends the segment
before that frame and names the segment's end reason; a frame that passes is kept with
the few vertices the solver left inside a body or the bed projected out.

Raw contact is measured first (simulate.contact: winding numbers, before anything
moves), per person and for the bed; what projection leaves inside (where a posed body
intersects itself the closest surface is not the one the vertex is inside) is counted too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from blanketgen.camera import Intrinsics, camera_center, project, world_to_camera
from blanketgen.config import QcConfig
from blanketgen.mesh.grid import quads_to_triangles
from blanketgen.mesh.inside import inside
from blanketgen.mesh.raster import owner_map, rasterize_depth
from blanketgen.mesh.subdivision import grid_size, subdivide_grid
from blanketgen.scene.placement import ScenePlan
from blanketgen.simulate.contact import ContactTally, box_depths, mesh_depths
from blanketgen.simulate.quality import inside_box, resolve_box, resolve_penetration, stretch_ratio
from blanketgen.simulate.segments import EndReason, fell_off

# Render-surface points farther than this (or twice qc.max_penetration_m, if more) from
# every body vertex are not tested: what is drawn there lies between control vertices that
# QC has already checked and projected out, a few centimetres apart.
RENDER_SURFACE_WITHIN_M = 0.05
COVERAGE_SIDE_PX = 96  # across the person: enough to tell "covered" from "almost not", cheap at any size
# A person with fewer of its vertices than this share inside the image is out of the
# picture: its coverage is not judged (the frame is kept, as one with the person behind the
# camera). A camera circling two people passes close to one of them, looking past: seen so
# far off axis the near arm's projection swamps the silhouette, and the blanket placed for
# the first view would seem to cover almost none of it, cutting a segment whose person soon
# comes back into view (docs/validation.md, a circling camera).
IN_PICTURE_MIN_SHARE = 0.05


def _around(K: Intrinsics, points_cam: np.ndarray) -> Intrinsics | None:
    """The same camera with its image grown (or cropped) to the points' projection, scaled
    to COVERAGE_SIDE_PX: a person at the frame's edge is judged on the whole silhouette the
    camera would see, not on the sliver inside the frame. None when nothing is in front."""
    front = points_cam[points_cam[:, 2] > 1e-3]
    if not len(front):
        return None
    uv = project(front, K)
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    s = COVERAGE_SIDE_PX / max(float((hi - lo).max()), 1.0)
    w, h = (int(np.ceil((hi - lo)[k] * s)) + 2 for k in (0, 1))
    return Intrinsics(K.fx * s, K.fy * s, (K.cx - lo[0]) * s + 0.5, (K.cy - lo[1]) * s + 0.5, w, h)


def in_picture(points_cam: np.ndarray, K: Intrinsics) -> bool:
    """Whether the person shows at all (IN_PICTURE_MIN_SHARE of the points in front of the
    camera and inside its image): how much of someone nobody sees a blanket covers says
    nothing about the augmentation."""
    front = points_cam[points_cam[:, 2] > 1e-3]
    uv = project(front, K)
    shown = (uv[:, 0] >= 0) & (uv[:, 0] < K.width) & (uv[:, 1] >= 0) & (uv[:, 1] < K.height)
    return int(shown.sum()) >= IN_PICTURE_MIN_SHARE * len(points_cam)


@dataclass
class FrameQC:
    """``bodies``: (name, vertices (T, V, 3), faces) per person, the covered one first."""

    qc: QcConfig
    gap_m: float
    plan: ScenePlan
    bodies: list[tuple[str, np.ndarray, np.ndarray]]
    reason: EndReason = EndReason.END_OF_VALID_FRAMES
    projected: int = 0  # vertex-frames moved out of a body or the bed
    deepest_m: float = 0.0
    inside_after: int = 0  # vertex-frames still enclosed after projection
    # The surface the renderer draws (mesh.subdivision at these levels; 0 = not counted):
    # its vertex-frames inside a body or the bed, after projection.
    render_levels: int = 0
    inside_rendered: int = 0
    tally: ContactTally = field(default_factory=ContactTally)
    K: Intrinsics | None = None  # the output camera, for the coverage check (None: not checked)
    cameras: np.ndarray | None = None  # (T, 4, 4) pinned extrinsics
    # (T, 3) the covered person's pelvis in the pinned frame, for the view-turn check (None: not checked)
    roots: np.ndarray | None = None
    _pending: tuple = field(default=(), repr=False)

    def coverage(self, i: int, blanket: np.ndarray) -> float:
        """Share of the covered person's whole silhouette (others in front excluded) under
        the blanket, rasterised at COVERAGE_SIDE_PX across the person; NaN when the person
        is out of the picture (``in_picture``) or behind the camera."""
        assert self.K is not None and self.cameras is not None
        E = self.cameras[i]
        person = world_to_camera(self.bodies[0][1][i], E)
        K = _around(self.K, person) if in_picture(person, self.K) else None
        if K is None:
            return float("nan")
        depths = [rasterize_depth(world_to_camera(v[i], E), f, K) for _, v, f in self.bodies]
        owner, nearest = owner_map(depths)
        mine = owner == 0
        if not mine.any():
            return float("nan")
        cloth = rasterize_depth(world_to_camera(blanket, E), quads_to_triangles(self.plan.blanket_quads), K)
        return float((cloth[mine] < nearest[mine]).mean())

    def view_turn_deg(self, i: int) -> float:
        """Degrees the camera's line of sight to the covered person's pelvis has turned since
        the segment's first frame, when scene.placement put the bed across it (a synthetic
        scene's own bed is not placed so, but its camera is fixed: the turn stays small)."""
        assert self.cameras is not None and self.roots is not None
        sight = [self.roots[k] - camera_center(self.cameras[k]) for k in (0, i)]
        cos = float(sight[0] @ sight[1]) / float(np.linalg.norm(sight[0]) * np.linalg.norm(sight[1]))
        return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))

    def check(self, i: int, blanket: np.ndarray) -> np.ndarray | None:
        """The frame's blanket as kept, or None when a check fails (``reason`` says which)."""
        qc, plan = self.qc, self.plan
        # First, as it does not depend on the cloth: a camera that has moved round to the
        # person's side sees the bed edge on, and from behind it sees no blanket at all.
        if self.roots is not None and qc.max_view_turn_deg < 180.0 and self.view_turn_deg(i) > qc.max_view_turn_deg:
            self.reason = EndReason.VIEW_TURNED
            return None
        if not np.isfinite(blanket).all():
            self.reason = EndReason.CLOTH_NAN
            return None
        if fell_off(blanket, self.bodies[0][1][i], qc.falloff_distance_m):
            self.reason = EndReason.BLANKET_FELL_OFF
            return None
        if stretch_ratio(blanket, plan.blanket_vertices, plan.blanket_quads) > qc.max_stretch:
            self.reason = EndReason.CLOTH_OVERSTRETCHED
            return None
        box = (plan.bed.origin, plan.bed.axes, plan.bed_size, plan.bed_thickness)
        raw = {name: mesh_depths(blanket, verts[i], faces) for name, verts, faces in self.bodies}
        raw["bed"] = box_depths(blanket, *box)
        fixed, count = np.asarray(blanket, dtype=np.float32), 0
        for _, verts, faces in self.bodies:
            fixed, _, c = resolve_penetration(fixed, verts[i], faces, self.gap_m)
            count += c
        fixed, _, c = resolve_box(fixed, *box, self.gap_m)
        count += c
        deepest = max((float(d.max()) for d in raw.values() if len(d)), default=0.0)
        if deepest > qc.max_penetration_m or count > qc.max_projected_vertices:
            self.reason = EndReason.BLANKET_INSIDE_BODY_OR_BED
            return None
        if self.K is not None and self.coverage(i, fixed) < qc.min_blanket_coverage:  # NaN: not in view, kept
            self.reason = EndReason.BLANKET_NOT_OVER_SUBJECT
            return None
        left = np.zeros(len(fixed), dtype=bool)
        for _, verts, faces in self.bodies:
            left |= inside(fixed, verts[i], faces)
        rendered = 0
        if self.render_levels:
            surface = subdivide_grid(fixed, grid_size(len(fixed)), self.render_levels)
            hit = inside_box(surface, *box, margin=0.0)
            for _, verts, faces in self.bodies:
                hit |= inside(surface, verts[i], faces, within_m=max(RENDER_SURFACE_WITHIN_M, 2 * qc.max_penetration_m))
            rendered = int(hit.sum())
        self._pending = (raw, count, deepest, int((left | inside_box(fixed, *box, margin=0.0)).sum()), rendered)
        return fixed.astype(np.float32)

    def commit(self) -> None:
        """Count the frame last checked: it is kept (every blanket of the segment passed)."""
        raw, count, deepest, left, rendered = self._pending
        for name, depths in raw.items():
            self.tally.add(name, depths)
        self.projected += count
        self.deepest_m = max(self.deepest_m, deepest)
        self.inside_after += left
        self.inside_rendered += rendered
