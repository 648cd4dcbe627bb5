"""What a render backend is given and must return.

Frames come in as plain arrays; each rendered frame comes back as an (H, W, 4) float32
RGBA array with straight (not premultiplied) alpha in [0, 1], colours in display space,
ready for alpha-over onto the original photo. Backends register in render.registry with
the modes they draw.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from blanketgen.camera import Intrinsics
from blanketgen.config import RenderConfig
from blanketgen.scene.placement import ScenePlan

# 'blanket': bodies and bed are holdouts, film transparent (the augmentation layer);
# 'source': bodies skin-coloured on a visible bed, opaque (the demo's "original video");
# 'scene': everything visible, blankets included (a fully synthetic scene, blanketgen.synth).
RenderMode = Literal["blanket", "source", "scene"]


@dataclass(frozen=True)
class BlanketLook:
    """One blanket's topology and colour, and the subject it covers."""

    subject: int
    quads: np.ndarray
    color: tuple[float, float, float]


@dataclass
class RenderFrame:
    """One frame: the (pinned) camera, every subject's mesh, every blanket's vertices
    (in the order of ``RenderJob.blankets``)."""

    extrinsic: np.ndarray
    bodies: list[np.ndarray]
    blankets: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True)
class RenderJob:
    """The static part of a render: meshes' topology, bed, blankets, camera, settings."""

    intrinsics: Intrinsics
    body_faces: list[np.ndarray]
    plan: ScenePlan
    blankets: tuple[BlanketLook, ...]
    settings: RenderConfig
    mode: RenderMode = "blanket"


class Renderer(Protocol):
    def render(self, job: RenderJob, frames: Iterable[RenderFrame]) -> Iterator[np.ndarray]: ...
