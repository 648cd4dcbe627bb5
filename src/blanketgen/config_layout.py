"""Where every config field lived in the first layout, and the canonical form built on it.

The config hash names every task and seeds every blanket colour, so it must not change
when the sections are reorganised: an output folder made before would no longer resume,
and the same seed would give other colours. It is therefore computed from a *canonical
form* that is fixed here once and for all: the first layout's keys in its order
(``V1_LAYOUT``), each read from wherever the field lives now, minus the fields that change
speed and not output (threads, chunk size). A field added after the first layout enters
the canonical form only when it differs from its default, so outputs made before it
existed keep their hash.

Config files in the first layout still load: ``move_legacy_keys`` moves each old key to
its new section and logs one line naming the new key. (Chosen over refusing them because
nothing about the old keys is ambiguous, and a researcher's saved config should keep
reproducing the dataset it made.)
"""

from __future__ import annotations

import copy
import logging
from typing import Any

log = logging.getLogger(__name__)

# (key in the first layout, key now, part of the canonical form). Order matters: it is the
# order segments.json has always recorded the config in.
V1_LAYOUT: tuple[tuple[str, str, bool], ...] = (
    ("scene.bed_gap_m", "scene.bed_gap_m", True),
    ("scene.bed_size_m", "scene.bed_size_m", True),
    ("scene.bed_thickness_m", "scene.bed_thickness_m", True),
    ("scene.blanket_size_m", "scene.blanket_size_m", True),
    ("scene.blanket_offset_m", "scene.blanket_offset_m", True),
    ("scene.blanket_top_margin_m", "scene.blanket_top_margin_m", True),
    ("cloth.grid_quads", "cloth.grid_quads", True),
    ("cloth.subdivision_levels", "render.subdivision_levels", True),
    ("cloth.quality", "cloth.quality", True),
    ("cloth.collision_quality", "cloth.collision_quality", True),
    ("cloth.collision_distance_m", "cloth.collision_distance_m", True),
    ("cloth.collider_thickness_m", "cloth.collider_thickness_m", True),
    ("cloth.self_collision", "cloth.self_collision", True),
    ("cloth.mass_kg", "cloth.mass_kg", True),
    ("cloth.tension_stiffness", "cloth.tension_stiffness", True),
    ("cloth.shear_stiffness", "cloth.shear_stiffness", True),
    ("cloth.bending_stiffness", "cloth.bending_stiffness", True),
    ("cloth.air_damping", "cloth.air_damping", True),
    ("cloth.friction", "cloth.friction", True),
    ("cloth.gravity_m_s2", "cloth.gravity_m_s2", True),
    ("cloth.use_60hz", "schedule.use_60hz", True),
    ("cloth.settle_frames", "schedule.settle_frames", True),
    ("cloth.falloff_distance_m", "qc.falloff_distance_m", True),
    ("cloth.max_penetration_m", "qc.max_penetration_m", True),
    ("cloth.max_projected_vertices", "qc.max_projected_vertices", True),
    ("cloth.max_stretch", "qc.max_stretch", True),
    ("cloth.min_segment_stride", "schedule.min_segment_stride", True),
    ("render.samples", "render.samples", True),
    ("render.time_limit_s", "render.time_limit_s", True),
    ("render.denoise", "render.denoise", True),
    ("render.sheen_weight", "render.sheen_weight", True),
    ("render.specular_ior_level", "render.specular_ior_level", True),
    ("render.roughness", "render.roughness", True),
    ("render.sun_strength", "render.sun_strength", True),
    ("render.jpeg_quality", "output.jpeg_quality", True),
    ("render.threads", "render.threads", False),
    ("render.chunk_frames", "schedule.chunk_frames", False),
    ("camera.max_gap_frames", "camera.max_gap_frames", True),
    ("body_model", "body_model", True),
    ("smpl_dir", "smpl_dir", True),
    ("seed", "seed", True),
    ("max_frames", "max_frames", True),
    ("size", "output.size", True),
)

LEGACY_KEYS: dict[str, str] = {old: new for old, new, _ in V1_LAYOUT if old != new}
# Fields added later that change speed, not content, and so never enter the hash: the
# device (a GPU renders the same scene with other sampling noise; a run may resume on
# another machine).
# The 2D self-check's threshold decides whether a run starts, not what it writes. Batching
# segments gives each the bytes it has alone (tests/test_cloth_contract.py, the end-to-end
# newton test; on CPU: a GPU's own determinism is untested here).
UNHASHED = frozenset({"device", "qc.max_pose2d_offset_px", "cloth.batch_segments"})


def _get(data: dict, key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        node = node[part]
    return node


def _has(data: dict, key: str) -> bool:
    try:
        _get(data, key)
    except (KeyError, TypeError):
        return False
    return True


def _set(data: dict, key: str, value: Any) -> None:
    *parents, leaf = key.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise TypeError(f"config key {p} must be a mapping")
    node[leaf] = value


def _pop(data: dict, key: str) -> Any:
    *parents, leaf = key.split(".")
    node = data
    for p in parents:
        node = node[p]
    value = node.pop(leaf)
    if parents and not node:  # an emptied legacy section
        _pop(data, ".".join(parents))
    return value


def move_legacy_keys(data: dict, source: str) -> dict:
    """A copy of ``data`` with first-layout keys moved to where they live now."""
    out = copy.deepcopy(data)
    for old, new in LEGACY_KEYS.items():
        if not _has(out, old):
            continue
        if _has(out, new):
            raise ValueError(f"{source}: both {old} (the old key) and {new} are set; keep only {new}")
        _set(out, new, _pop(out, old))
        log.warning("%s: config key %s is now %s (the old key still works; rename it)", source, old, new)
    return out


def canonical_form(dump: dict, defaults: dict) -> dict:
    """The hashed form of a config dump (``model_dump(mode="json")``): see the module doc."""
    out: dict = {}
    seen = set()
    for old, new, hashed in V1_LAYOUT:
        seen.add(new)
        if hashed:
            _set(out, old, _get(dump, new))
    for key, value in _leaves(dump):  # fields added after the first layout
        if key not in seen and key not in UNHASHED and value != _get(defaults, key):
            _set(out, key, value)
    return out


def _leaves(data: dict, prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for k, v in data.items():
        key = f"{prefix}{k}"
        items += _leaves(v, key + ".") if isinstance(v, dict) else [(key, v)]
    return items
