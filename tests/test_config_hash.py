"""The config hash names the output: every field at every value enters it, except the
published speed-only ones (config.UNHASHED), and so does the output version. A folder
begun under another hash is refused in one line naming what differs."""

import hashlib
import json
import types
import typing

import annotated_types as at
import pytest
from pydantic import BaseModel

from blanketgen import config
from blanketgen.config import UNHASHED, BlanketGenConfig
from blanketgen.runner.manifest import Manifest, ManifestError


def _leaf_fields(model: type[BaseModel] = BlanketGenConfig, prefix: str = "") -> dict:
    """Dotted name -> pydantic FieldInfo for every leaf field of the config."""
    out = {}
    for name, info in model.model_fields.items():
        if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel):
            out.update(_leaf_fields(info.annotation, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = info
    return out


def _numeric_type(annotation: object) -> type | None:
    """int or float for a (possibly optional) number field; None for anything else."""
    args = typing.get_args(annotation) if isinstance(annotation, types.UnionType) else (annotation,)
    numbers = [a for a in args if a in (int, float)]
    return numbers[0] if len(numbers) == 1 and all(a in (int, float, type(None)) for a in args) else None


def _bounds(info) -> tuple[float, float, bool, bool]:
    """(low, high, low is exclusive, high is exclusive) from the field's constraints."""
    lo, hi, lo_open, hi_open = float("-inf"), float("inf"), False, False
    for m in info.metadata:
        if isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Le):
            hi = m.le
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
    return lo, hi, lo_open, hi_open


def _other_value(info) -> int | float:
    """A valid value other than the default, derived from the field's type and constraints."""
    kind = _numeric_type(info.annotation)
    lo, hi, lo_open, hi_open = _bounds(info)
    default = info.default if info.default is not None else (lo if lo > float("-inf") else 0) + 1
    step = 1 if kind is int else max(abs(default) * 0.1, 0.01)
    for value in (default + step, default - step, (default + lo) / 2, (default + hi) / 2):
        value = kind(value)
        inside = (lo < value if lo_open else lo <= value) and (value < hi if hi_open else value <= hi)
        if inside and value != info.default:
            return value
    raise AssertionError(f"no other valid value for {info}")


NUMERIC = {name: info for name, info in _leaf_fields().items() if _numeric_type(info.annotation)}


def test_the_numeric_fields_are_found():
    # The fields whose defaults the first layout's hash ignored are among those moved below.
    assert {
        "cloth.newton.steps_per_frame",
        "cloth.newton.max_body_step_m",
        "cloth.newton.iterations",
        "cloth.newton.contact_ke",
        "qc.min_blanket_coverage",
        "qc.max_view_turn_deg",
        "render.world_strength",
        "max_frames",
        "seed",
    } <= set(NUMERIC) - set(UNHASHED)
    assert len(NUMERIC) > 40


@pytest.mark.parametrize("name", sorted(set(NUMERIC) - set(UNHASHED)))
def test_moving_a_numeric_default_changes_the_hash(name):
    value = _other_value(NUMERIC[name])
    moved = BlanketGenConfig().with_overrides(**{name: value})
    assert moved.model_dump(mode="json") != BlanketGenConfig().model_dump(mode="json")  # it did move
    assert moved.config_hash() != BlanketGenConfig().config_hash(), (name, value)


@pytest.mark.parametrize(
    "name,value",
    [
        ("cloth.self_collision", True),
        ("render.denoise", True),
        ("schedule.use_60hz", False),
        ("cover", "all"),
        ("output.size", (160, 90)),
        ("scene.bed_size_m", (2.0, 1.2)),
        ("reference_json", "/data/hybrik"),
    ],
)
def test_moving_any_other_field_changes_the_hash(name, value):
    assert BlanketGenConfig().with_overrides(**{name: value}).config_hash() != BlanketGenConfig().config_hash()


def test_speed_only_fields_are_real_fields_and_do_not_change_the_hash():
    leaves = _leaf_fields()
    assert set(UNHASHED) <= set(leaves)
    base = BlanketGenConfig().config_hash()
    for name in UNHASHED:
        value = "cuda:1" if name == "device" else _other_value(leaves[name])
        assert BlanketGenConfig().with_overrides(**{name: value}).config_hash() == base, name


def test_the_hash_is_of_the_recorded_form_and_covers_the_output_version(monkeypatch):
    cfg = BlanketGenConfig()
    canonical = cfg.canonical()
    assert canonical["output_version"] == config.OUTPUT_VERSION == 6
    assert canonical["cloth"]["newton"]["steps_per_frame"] == 24 and "device" not in canonical
    assert "chunk_frames" not in canonical["schedule"] and "threads" not in canonical["render"]

    def leaves(d: dict, prefix: str = "") -> set[str]:
        return {n for k, v in d.items() for n in (leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k})}

    # Exactly every field of the config, less the speed-only ones, and the output version.
    assert leaves(canonical) == (set(_leaf_fields()) - set(UNHASHED)) | {"output_version"}
    assert hashlib.sha256(json.dumps(canonical, sort_keys=True).encode()).hexdigest() == cfg.config_hash()
    before = cfg.config_hash()
    monkeypatch.setattr(config, "OUTPUT_VERSION", config.OUTPUT_VERSION + 1)
    assert cfg.config_hash() != before


def _begun(tmp_path, cfg: BlanketGenConfig) -> Manifest:
    m = Manifest(tmp_path / "manifest.sqlite")
    m.check_config(cfg.config_hash(), cfg.canonical())
    m.close()
    return Manifest(tmp_path / "manifest.sqlite")


def test_a_folder_of_another_config_is_refused_in_one_line_naming_each_field(tmp_path):
    begun = BlanketGenConfig().with_overrides(**{"cloth.newton.steps_per_frame": 20, "render.threads": 2})
    m = _begun(tmp_path, begun)
    m.check_config(
        begun.with_overrides(**{"render.threads": 7}).config_hash(), begun.canonical()
    )  # speed only: resumes
    now = BlanketGenConfig().with_overrides(seed=3)
    with pytest.raises(ManifestError) as err:
        m.check_config(now.config_hash(), now.canonical())
    line = str(err.value)
    assert "\n" not in line
    assert "cloth.newton.steps_per_frame 20 -> 24" in line and "seed 0 -> 3" in line
    v = config.OUTPUT_VERSION
    assert f"output version {v}, now {v}" in line and "threads" not in line
    assert str(tmp_path) in line


def test_a_folder_of_another_output_version_is_refused_naming_both(tmp_path, monkeypatch):
    m = _begun(tmp_path, BlanketGenConfig())
    v = config.OUTPUT_VERSION
    monkeypatch.setattr(config, "OUTPUT_VERSION", v + 1)
    cfg = BlanketGenConfig()
    with pytest.raises(
        ManifestError, match=rf"begun under output version {v}, this is version {v + 1}; choose a new --out$"
    ):
        m.check_config(cfg.config_hash(), cfg.canonical())


def test_the_path_is_part_of_the_hash_and_fast_is_the_default():
    fast = BlanketGenConfig()
    assert (fast.cloth.backend, fast.render.backend) == ("newton", "raster")
    hashes = {
        fast.with_overrides(**{"cloth.backend": c, "render.backend": r}).config_hash()
        for c in ("newton", "blender")
        for r in ("raster", "cycles")
    }
    assert len(hashes) == 4 and fast.config_hash() in hashes
