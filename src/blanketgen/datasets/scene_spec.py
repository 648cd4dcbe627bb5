"""A synthetic recording's scene (``blanketgen_scene`` in its sequence pickle, written by
``blanketgen.synth``): where its bed, pillow and blanket are, the blanket's and the room's
settings, and the protocol facts every image records. Parsed and checked once, here."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from blanketgen.config import ClothConfig, QcConfig, RenderConfig

# What a synthetic sequence's images record of its protocol (synth.recordings), in this order.
PROTOCOL_FIELDS = (
    "movement",
    "movement_name",
    "bip",
    "blanket",
    "lighting",
    "lighting_name",
    "hand",
    "bpm",
    "timings",
    "participant",
)
BIPS = ("off", "full", "half")  # blanket initial positions: none, to the neck, over the shins and feet
# Written for whoever reads the pickle; the runner uses neither.
DESCRIPTIVE_FIELDS = ("split", "blanket_preset")
SECTIONS: dict[str, type[BaseModel]] = {"cloth": ClothConfig, "qc": QcConfig, "render": RenderConfig}


@dataclass(frozen=True)
class BedSpec:
    """The mattress's top face: its centre, the unit axes toward the head and down (across
    each other), length x width and thickness, metres, world coordinates."""

    centre: tuple[float, float, float]
    head_axis: tuple[float, float, float]
    down: tuple[float, float, float]
    size: tuple[float, float]
    thickness: float


@dataclass(frozen=True)
class PillowSpec:
    """The pillow's bottom centre (world) and its size along the bed, across it and up."""

    centre: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class SceneSpec:
    """A synthetic sequence's scene. ``bip`` None: a blanket to the neck. ``cloth``, ``qc``
    and ``render``: values of those config sections that this recording sets over the run's
    (a blanket preset, half BIP's coverage floor, the lighting)."""

    synthetic: bool = False
    bip: str | None = None
    hand: str | None = None
    blanket_color: tuple[float, float, float] | None = None
    bed: BedSpec | None = None
    pillow: PillowSpec | None = None
    cloth: dict[str, Any] = field(default_factory=dict)
    qc: dict[str, Any] = field(default_factory=dict)
    render: dict[str, Any] = field(default_factory=dict)
    protocol: dict[str, Any] = field(default_factory=dict)

    def section(self, name: str) -> dict[str, Any]:
        """This recording's own values of config section ``name`` (cloth, qc or render)."""
        return {"cloth": self.cloth, "qc": self.qc, "render": self.render}[name]


def _plain(v: object, depth: int = 0) -> bool:
    if isinstance(v, dict) and depth < 3:
        return all(isinstance(k, str) and _plain(x, depth + 1) for k, x in v.items())
    if isinstance(v, list | tuple) and depth < 3:
        return all(_plain(x, depth + 1) for x in v)
    return isinstance(v, str | int | float | bool) or v is None


def _vector(value: object, n: int, what: str) -> tuple[float, ...]:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (n,) or not np.isfinite(v).all():
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in v)


def _bed(bed: object) -> BedSpec:
    if not isinstance(bed, dict):
        raise TypeError(f"not a dict: {bed!r}")
    missing = [k for k in ("centre", "head_axis", "down", "size", "thickness") if k not in bed]
    if missing:
        raise ValueError(f"no '{missing[0]}'")
    u, n = _vector(bed["head_axis"], 3, "head_axis"), _vector(bed["down"], 3, "down")
    if abs(float(np.dot(u, n))) > 1e-6:
        raise ValueError("head_axis must lie across down")
    return BedSpec(_vector(bed["centre"], 3, "centre"), u, n, _vector(bed["size"], 2, "size"), float(bed["thickness"]))  # type: ignore[arg-type]


def _pillow(spec: object) -> PillowSpec:
    if not isinstance(spec, dict) or "centre" not in spec or "size" not in spec:
        raise ValueError(f"no 'centre' or 'size' in {spec!r}")
    size = _vector(spec["size"], 3, "size")
    if min(size) <= 0:
        raise ValueError(f"size must be positive, got {spec['size']!r}")
    return PillowSpec(_vector(spec["centre"], 3, "centre"), size)  # type: ignore[arg-type]


def _section(name: str, own: object) -> dict[str, Any]:
    if not isinstance(own, dict):
        raise TypeError(f"not a dict: {own!r}")
    cls = SECTIONS[name]
    try:
        cls.model_validate({**cls().model_dump(), **own})
    except ValidationError as err:
        raise ValueError(f"not a valid {name} section ({err.errors()[0]['msg']})") from None
    return dict(own)


def parse_scene(value: object, path: object) -> SceneSpec | None:
    """``blanketgen_scene`` as a SceneSpec (None when the file has none, as 3DPW's own); a
    bad field is a ValueError of one line naming ``path`` and the field."""
    if value is None:
        return None
    if not isinstance(value, dict) or not _plain(value):
        raise ValueError(f"{path}: field 'blanketgen_scene' must be a dict of names to plain values")
    known = {"synthetic", "blanket_color", "bed", "pillow", *SECTIONS, *PROTOCOL_FIELDS, *DESCRIPTIVE_FIELDS}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(
            f"{path}: blanketgen_scene has an unknown field '{unknown[0]}'; allowed: {', '.join(sorted(known))}"
        )
    key = ""
    try:
        key = "bip"
        bip = value.get("bip")
        if bip is not None and bip not in BIPS:
            raise ValueError(f"must be one of {', '.join(BIPS)}, got {bip!r}")
        key = "hand"
        hand = value.get("hand")
        if hand is not None and not isinstance(hand, str):
            raise ValueError(f"must be a hand position's name, got {hand!r}")
        key = "blanket_color"
        color = value.get("blanket_color")
        rgb = _vector(color, 3, "the RGB") if color is not None else None
        key = "bed"
        bed = _bed(value["bed"]) if value.get("bed") else None
        key = "pillow"
        if value.get("pillow") and bed is None:
            raise ValueError("has no 'bed' to lay it on")
        pillow = _pillow(value["pillow"]) if value.get("pillow") else None
        sections = {}
        for key in SECTIONS:
            sections[key] = _section(key, value[key]) if value.get(key) else {}
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: blanketgen_scene '{key}' is malformed ({' '.join(str(err).split())})") from None
    return SceneSpec(
        synthetic=bool(value.get("synthetic", False)),
        bip=bip,
        hand=hand,
        blanket_color=rgb,  # type: ignore[arg-type]
        bed=bed,
        pillow=pillow,
        protocol={k: value[k] for k in PROTOCOL_FIELDS if k in value},
        **sections,
    )
