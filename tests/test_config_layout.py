"""Config sections by consumer: the first layout still loads (with a line naming the new
key), and the hash that names tasks and seeds colours did not move. The pinned values
were computed by the code before the sections were reorganised (commit 9a11011)."""

import hashlib
import json
import logging

import pytest

from blanketgen.config import BlanketGenConfig, ConfigError, load_config, load_config_dict
from blanketgen.config_layout import LEGACY_KEYS

# config_hash() of the pre-refactor code: defaults, the demo's config, and a changed one.
DEFAULT_HASH = "f1c9eef2fa5399a134a5d215b6dd0533a223b56c45c4f7d5a67ad9c3d0629bfb"
DEMO_HASH = "d01ede9a79e8d711df29076d59a6cb57fb56218388729e3cafc9b64ae0e3eb61"
CHANGED_HASH = "f04be13cd6db1d331d9ed00014390a4a7e35cddb89e4bdc1cb68051f5954d329"
# sha256 of json.dumps(segments.json's "config") for the changed config, key order included.
CHANGED_RECORDED = "2b8b2e4c4ba4b3f1e9f611cb6af9becf96ac1fedc404dbf512e997691c603405"

OLD_YAML = """\
cloth:
  max_stretch: 2.0
  settle_frames: 4
render:
  jpeg_quality: 80
  chunk_frames: 3
size: [90, 160]
"""


def _changed() -> BlanketGenConfig:
    return BlanketGenConfig().with_overrides(**{"qc.max_stretch": 2.0, "output.jpeg_quality": 80, "output.size": (90, 160),
                                                "schedule.chunk_frames": 3, "schedule.settle_frames": 4})


def test_the_hash_and_the_recorded_config_are_those_of_the_first_layout():
    assert BlanketGenConfig().config_hash() == DEFAULT_HASH
    assert BlanketGenConfig().with_overrides(**{"render.samples": 16, "seed": 0}).config_hash() == DEMO_HASH
    assert _changed().config_hash() == CHANGED_HASH
    assert hashlib.sha256(json.dumps(_changed().canonical()).encode()).hexdigest() == CHANGED_RECORDED


def test_speed_only_fields_do_not_change_the_hash_but_output_fields_do():
    base = BlanketGenConfig()
    assert base.with_overrides(**{"schedule.chunk_frames": 1, "render.threads": 3}).config_hash() == DEFAULT_HASH
    assert base.with_overrides(**{"qc.max_stretch": 1.6}).config_hash() != DEFAULT_HASH


def test_a_field_added_after_the_first_layout_enters_the_hash_only_off_its_default():
    other = BlanketGenConfig().with_overrides(**{"cloth.backend": "nowhere:Nothing"})
    assert other.config_hash() != DEFAULT_HASH
    assert other.canonical()["cloth"]["backend"] == "nowhere:Nothing" and "backend" not in BlanketGenConfig().canonical()["cloth"]


def test_a_config_file_in_the_first_layout_loads_with_a_line_naming_each_new_key(tmp_path, caplog):
    path = tmp_path / "old.yaml"
    path.write_text(OLD_YAML)
    with caplog.at_level(logging.WARNING, logger="blanketgen.config_layout"):
        cfg = load_config(path)
    assert cfg == _changed()
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 5
    for old in ("cloth.max_stretch", "cloth.settle_frames", "render.jpeg_quality", "render.chunk_frames", "size"):
        new = LEGACY_KEYS[old]
        assert any(f"config key {old} is now {new}" in line and str(path) in line for line in lines), (old, lines)


def test_old_and_new_key_together_is_refused_naming_both():
    with pytest.raises(ConfigError, match=r"cloth\.max_stretch.*qc\.max_stretch"):
        load_config_dict({"cloth": {"max_stretch": 2.0}, "qc": {"max_stretch": 1.7}})


def test_an_unregistered_backend_is_refused_naming_the_registered_ones():
    with pytest.raises(ConfigError, match=r"cloth\.backend.*'warp'.*allowed: blender"):
        load_config_dict({"cloth": {"backend": "warp"}})
    with pytest.raises(ConfigError, match=r"render\.backend.*allowed: cycles"):
        load_config_dict({"render": {"backend": "eevee"}})


def test_the_device_is_validated_and_does_not_change_the_hash():
    assert BlanketGenConfig().with_overrides(device="cuda:1").config_hash() == DEFAULT_HASH
    with pytest.raises(ConfigError, match=r"device must be cpu, cuda or cuda:N"):
        load_config_dict({"device": "gpu"})


def test_the_self_check_threshold_does_not_change_the_hash():
    assert BlanketGenConfig().with_overrides(**{"qc.max_pose2d_offset_px": 60.0}).config_hash() == DEFAULT_HASH
    assert BlanketGenConfig().with_overrides(**{"qc.min_blanket_coverage": 0.2}).config_hash() != DEFAULT_HASH
