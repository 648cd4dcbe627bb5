"""What a render backend is given and must return.

Frames come in as plain arrays; each rendered frame comes back as an (H, W, 4) float32
RGBA array with straight (not premultiplied) alpha in [0, 1], colours in display space,
ready for alpha-over onto the original photo.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Iterator, Literal, Protocol

import numpy as np

from blanketgen.camera import Intrinsics
from blanketgen.config import ClothConfig, RenderConfig
from blanketgen.scene.placement import ScenePlan


@dataclass
class RenderFrame:
    """One frame: the (pinned) camera, every subject's mesh, every blanket's vertices."""

    extrinsic: np.ndarray
    bodies: list[np.ndarray]
    blankets: list[np.ndarray] = field(default_factory=list)


@dataclass
class RenderJob:
    """The static part of a render: meshes' topology, bed, blanket colours, camera.

    mode 'blanket': bodies and bed are holdouts, film transparent (the augmentation);
    mode 'source': bodies skin-coloured on a visible bed, opaque (the demo's 'original').
    """

    intrinsics: Intrinsics
    body_faces: list[np.ndarray]
    plan: ScenePlan
    blanket_quads: np.ndarray | None
    blanket_colors: list[tuple[float, float, float]]
    render: RenderConfig
    cloth: ClothConfig
    mode: Literal["blanket", "source"] = "blanket"


class Renderer(Protocol):
    def render(self, job: RenderJob, frames: Iterable[RenderFrame]) -> Iterator[np.ndarray]:
        ...
