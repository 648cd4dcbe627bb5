"""What a cloth backend is given and must return.

A backend (Blender's cloth, newton's VBD; registered in simulate.registry)
sees only plain arrays: every subject's body mesh frame by frame, the bed box, each
blanket's rest grid, gravity's direction and the frame rate. It reports each simulated
video frame to ``on_frame``, which may stop it (quality control failed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np

from blanketgen.config import ClothConfig
from blanketgen.scene.placement import ScenePlan
from blanketgen.simulate.quality import max_body_speed

# SMPL parts of the feet (ankles, toes) and of the hands and feet (wrists, hands too): thin
# parts a blanket's vertices can straddle.
FOOT_PARTS = (7, 8, 10, 11)
EXTREMITY_PARTS = (*FOOT_PARTS, 20, 21, 22, 23)


@dataclass(frozen=True)
class Collider:
    """One subject's body over the segment: vertices (T * substeps, V, 3), faces (F, 3), and
    ``parts`` (F,) each face's SMPL part (the body's face parts; None: unknown), from which
    a backend that keeps only the blanket's vertices off the body finds the thin hands and
    feet to widen its contact at (newton.settings)."""

    subject: int
    vertices: np.ndarray
    faces: np.ndarray
    parts: np.ndarray | None = None

    @property
    def thin(self) -> np.ndarray:
        """(F,) bool: the hands' and feet's faces (EXTREMITY_PARTS); none when parts is None."""
        return self._in(EXTREMITY_PARTS)

    @property
    def feet(self) -> np.ndarray:
        """(F,) bool: the feet's faces (FOOT_PARTS), whose widening also grows with a coarse grid."""
        return self._in(FOOT_PARTS)

    def _in(self, parts: tuple[int, ...]) -> np.ndarray:
        if self.parts is None:
            return np.zeros(len(self.faces), dtype=bool)
        return np.isin(self.parts, parts)


@dataclass(frozen=True)
class BlanketInit:
    """One blanket: its rest grid ((G+1)^2, 3), quads (G^2, 4), the subject it covers, and
    its flat size (length x width, m), over which the cloth's mass and drag per area spread."""

    subject: int
    rest_vertices: np.ndarray
    quads: np.ndarray
    size_m: tuple[float, float]


@dataclass(frozen=True)
class ClothJob:
    """A segment to simulate.

    ``colliders`` are every subject's bodies (the covered subjects first), ``substeps``
    samples per video frame, the last of each group at the video frame itself; the
    backend holds the first sample still for ``settle_frames`` video frames first.
    ``fps`` is the input's video frame rate. Gravity points along ``plan.normal``, from
    the camera toward the bed; the bed is ``plan.bed_box()``.
    """

    colliders: tuple[Collider, ...]
    blankets: tuple[BlanketInit, ...]
    plan: ScenePlan
    settings: ClothConfig
    settle_frames: int
    fps: float
    substeps: int = 1

    @property
    def frames(self) -> int:
        """Video frames the job covers."""
        return len(self.colliders[0].vertices) // self.substeps

    @cached_property
    def furthest_move_m(self) -> float:
        """The furthest any body vertex moves from one sample to the next (m): how finely a
        solver must step to follow the bodies (newton's steps, newton.settings)."""
        return max((float(max_body_speed(c.vertices, 1.0).max()) for c in self.colliders), default=0.0)


# on_frame(video_frame_index, blankets (B, M, 3)) -> keep going?
FrameCallback = Callable[[int, np.ndarray], bool]


class ClothSimulator(Protocol):
    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        """Blanket vertices (T', B, M, 3) for video frames 0..T'-1, T' <= T (stopped early
        when on_frame returns False; the frame that stopped it is not included)."""
        ...


@runtime_checkable
class BatchClothSimulator(ClothSimulator, Protocol):
    """A backend that can step several segments together as separate worlds of one model
    (``cloth.batch_segments``: on a GPU one segment leaves most of it idle)."""

    def simulate_batch(
        self, jobs: list[ClothJob], callbacks: list[FrameCallback | None] | None = None
    ) -> list[np.ndarray]:
        """Each job's ``simulate`` result, the same bytes as simulated alone."""
        ...

    def batch_conflict(self, jobs: list[ClothJob]) -> str | None:
        """Why these jobs cannot be batched (None when they can)."""
        ...
