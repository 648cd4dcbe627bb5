"""What a cloth backend is given and must return.

A backend (Blender's cloth today, a GPU solver later) sees only plain arrays: the body
meshes frame by frame, the bed box, the blanket's rest grid and gravity. It reports each
simulated frame to ``on_frame``, which may stop it (the blanket fell off).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from blanketgen.config import ClothConfig
from blanketgen.scene.placement import ScenePlan


@dataclass
class ClothJob:
    """body_vertices (T * substeps, V, 3): the subject over the segment's video frames,
    ``substeps`` samples per frame, the last of each group at the video frame itself (the
    backend holds the first sample still for ``cloth.settle_frames`` first); body_faces
    (F, 3). Blanket positions come back per video frame."""

    body_vertices: np.ndarray
    body_faces: np.ndarray
    plan: ScenePlan
    cloth: ClothConfig
    extra_colliders: list[tuple[np.ndarray, np.ndarray]] | None = None  # other subjects: (T * substeps, V, 3), faces
    substeps: int = 1


# on_frame(video_frame_index, blanket_vertices) -> keep going?
FrameCallback = Callable[[int, np.ndarray], bool]


class ClothSimulator(Protocol):
    def simulate(self, job: ClothJob, on_frame: FrameCallback | None = None) -> np.ndarray:
        """Blanket vertices (T', M, 3) for video frames 0..T'-1, T' <= T (stopped early
        when on_frame returns False; the frame that stopped it is not included)."""
        ...
