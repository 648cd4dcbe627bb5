"""Bed and blanket placement for one generated segment (dissertation 4.3).

The subject is pinned at the origin every frame (the camera is re-posed instead, see
camera.pin_extrinsics). The bed is a cuboid whose top face lies a fixed gap behind the
body vertex farthest from the camera, its normal pointing away from the camera; gravity
points the same way. The blanket starts flat, a short distance in front of the nearest
body vertex, oriented like the bed, its long side along the body's head-feet axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from blanketgen.camera import camera_center
from blanketgen.config import SceneConfig
from blanketgen.mesh.grid import grid
from blanketgen.scene.props import Prop


@dataclass(frozen=True)
class Frame3:
    """An orthonormal frame: axes rows (length u, width w, normal n) and an origin."""

    origin: np.ndarray
    axes: np.ndarray  # (3, 3)

    def to_world(self, local: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(local) @ self.axes


@dataclass(frozen=True)
class ScenePlan:
    """Everything a simulator or renderer needs to build the static part of a segment.

    ``normal`` points from the camera toward the bed (gravity's direction). The bed's top
    face is centred on ``bed.origin``; the blanket's rest grid is ``blanket_vertices``
    ((G+1)^2, 3) with quads ``blanket_quads`` (G^2, 4).
    """

    normal: np.ndarray
    bed: Frame3
    bed_size: tuple[float, float]
    bed_thickness: float
    blanket_vertices: np.ndarray
    blanket_quads: np.ndarray
    props: tuple[Prop, ...] = ()  # static furniture on the bed (a synthetic scene's pillow)

    def bed_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The bed cuboid as 8 vertices and 6 quads (top face first, facing the camera)."""
        L, W = self.bed_size
        T = self.bed_thickness
        corners = np.array(
            [[su * L / 2, sw * W / 2, sn] for sn in (0.0, T) for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        )
        quads = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
        return self.bed.to_world(corners), quads


def plan_scene(
    vertices: np.ndarray,
    joints: np.ndarray,
    extrinsics: np.ndarray,
    cfg: SceneConfig,
    grid_quads: int,
    bip: str = "full",
) -> ScenePlan:
    """Place bed and blanket for a segment.

    vertices (T, V, 3) and joints (T, 24, 3) of the pinned subject over the segment's
    frames, extrinsics (T, 4, 4) the re-posed cameras. The bed clears every frame's
    farthest vertex, so the body never starts inside it.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    joints = np.asarray(joints, dtype=np.float64)
    cam = camera_center(extrinsics[0])
    root = joints[0, 0]
    n = root - cam
    n /= np.linalg.norm(n)

    depth = vertices @ n
    far = float(depth.max()) + cfg.bed_gap_m

    head = joints[0, 15]
    feet = 0.5 * (joints[0, 7] + joints[0, 8])
    u = head - feet
    u -= (u @ n) * n
    if np.linalg.norm(u) < 1e-6:  # body axis along the view: any in-plane axis will do
        u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    axes = np.stack([u, w, n])

    mid = 0.5 * (head + feet)
    bed_origin = mid - (mid @ n) * n + far * n
    bed = Frame3(bed_origin, axes)
    blanket, quads = blanket_grid(vertices[0], joints[0], axes, cfg, grid_quads, bip, cfg.bed_size_m[1])
    return ScenePlan(n, bed, cfg.bed_size_m, cfg.bed_thickness_m, blanket, quads)


def plan_on_bed(
    vertices: np.ndarray,
    joints: np.ndarray,
    bed: Frame3,
    size: tuple[float, float],
    thickness: float,
    cfg: SceneConfig,
    grid_quads: int,
    bip: str = "full",
) -> ScenePlan:
    """Place a blanket on a bed the scene already has (a synthetic scene's mattress, in the
    pinned frame): gravity along the bed's normal, the blanket over the first frame's body."""
    blanket, quads = blanket_grid(vertices[0], joints[0], bed.axes, cfg, grid_quads, bip, size[1])
    return ScenePlan(bed.axes[2], bed, size, thickness, blanket, quads)


BLANKET_POSITIONS = ("full", "half")  # BlanketSet's blanket initial positions with a blanket (its third: off)


def blanket_grid(
    vertices: np.ndarray,
    joints: np.ndarray,
    axes: np.ndarray,
    cfg: SceneConfig,
    grid_quads: int,
    bip: str = "full",
    bed_width: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One person's flat blanket (first frame (V, 3), (24, 3)), oriented like the bed
    (``axes`` rows u, w, n): centred across the body at the pelvis, a short distance in
    front of its nearest vertex, its top edge a margin below the head (``bip`` full, the
    dissertation's placement) or a quarter of the way down the shins (half: BlanketSet's blanket pulled
    down to the feet and lower legs, folded back and forth over them, ``_folded``). A half
    blanket wider than the bed (``bed_width``) has its sides folded in over its middle first
    (``_folded_across``): bunched at the feet it lies on the mattress, not out past its sides."""
    if bip not in BLANKET_POSITIONS:
        raise ValueError(f"blanket position must be one of {', '.join(BLANKET_POSITIONS)}, got {bip!r}")
    u, n = axes[0], axes[2]
    root, head = joints[0], joints[15]
    near = float((np.asarray(vertices, dtype=np.float64) @ n).min())
    L, W = cfg.blanket_size_m
    if bip == "half":
        top_u = (
            0.375 * (joints[4] + joints[5]) + 0.125 * (joints[7] + joints[8]) - root
        ) @ u  # a quarter down the shins
    else:
        top_u = (head - root) @ u - cfg.blanket_top_margin_m
    centre = root + (top_u - L / 2) * u - (root @ n) * n + (near - cfg.blanket_offset_m) * n
    local, quads = grid((L, W), grid_quads)
    if bip == "half":  # pulled down and bunched: folded back and forth over the shins and feet
        toes_u = (0.5 * (joints[10] + joints[11]) - root) @ u
        layers = 1
        if bed_width is not None and W > bed_width:
            local, layers = _folded_across(local, W, bed_width), 2
        local = _folded(local, L, max(top_u - toes_u + HALF_OVERHANG_M, 0.2), layers)
    return Frame3(centre, axes).to_world(local), quads


HALF_OVERHANG_M = 0.12  # a half-pulled blanket's folds reach this far past the toes
FOLD_LAYER_M = 0.015  # each folded layer starts this much above the one below


def _folded(local: np.ndarray, length: float, panel: float, layers: int = 1) -> np.ndarray:
    """The grid (local u from -L/2 to L/2, the top edge at +L/2; ``layers`` thick, its
    layers at local n = 0, -FOLD_LAYER_M, ...) folded like an accordion into panels of
    ``panel`` metres from the top edge down, each panel's layers a little nearer the camera
    (local -n) than the one under it. Edge lengths are kept within a layer; the rest shape
    the cloth is given is this folded one."""
    d = length / 2 - local[:, 0]  # distance from the top edge along the blanket
    k = np.floor(d / panel)
    t = d - k * panel
    along = np.where(k % 2 == 0, t, panel - t)
    out = local.copy()
    out[:, 0] = length / 2 - along
    out[:, 2] = local[:, 2] - k * layers * FOLD_LAYER_M
    return out


def _folded_across(local: np.ndarray, width: float, bed_width: float) -> np.ndarray:
    """The flat grid (local w from -W/2 to W/2) with each side folded in over the middle
    (one layer nearer the camera) along a line ``(W - bed_width) / 2`` in from its edge (at
    most a quarter of the width), so that it is at most ``bed_width`` wide."""
    flap = min((width - bed_width) / 2, width / 4)
    line = width / 2 - flap
    w = local[:, 1]
    over = np.abs(w) > line
    out = local.copy()
    out[:, 1] = np.where(over, np.sign(w) * (2 * line - np.abs(w)), w)
    out[:, 2] = np.where(over, local[:, 2] - FOLD_LAYER_M, local[:, 2])
    return out


def plan_scene_all(
    people: list[tuple[np.ndarray, np.ndarray]], extrinsics: np.ndarray, cfg: SceneConfig, grid_quads: int
) -> tuple[ScenePlan, list[np.ndarray]]:
    """Bed and one blanket per person, every person covered (``--cover all``).

    people: (vertices (T, V, 3), joints (T, 24, 3)) per covered person, pinned, the first
    one at the origin (it sets gravity's direction and the bed's axes, as in plan_scene).
    The bed clears every person's farthest vertex and grows to span all of them; each
    blanket lies over its own person. Returns the plan (its blanket: the first person's)
    and every person's blanket grid.
    """
    first = plan_scene(people[0][0], people[0][1], extrinsics, cfg, grid_quads)
    axes, n = first.bed.axes, first.normal
    allv = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1, 3) for v, _ in people])
    far = float((allv @ n).max()) + cfg.bed_gap_m
    now = np.concatenate([np.asarray(v[0], dtype=np.float64) for v, _ in people])
    lo, hi = (now @ axes[:2].T).min(axis=0), (now @ axes[:2].T).max(axis=0)
    mid_uw = 0.5 * (lo + hi)
    size = (max(cfg.bed_size_m[0], float(hi[0] - lo[0]) + 0.4), max(cfg.bed_size_m[1], float(hi[1] - lo[1]) + 0.4))
    bed = Frame3(mid_uw[0] * axes[0] + mid_uw[1] * axes[1] + far * n, axes)
    grids = [blanket_grid(v[0], j[0], axes, cfg, grid_quads)[0] for v, j in people]
    plan = ScenePlan(n, bed, size, cfg.bed_thickness_m, grids[0], first.blanket_quads)
    return plan, grids
