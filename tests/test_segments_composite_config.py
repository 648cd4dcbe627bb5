import numpy as np
import pytest

from blanketgen.composite import alpha_over
from blanketgen.config import BlanketGenConfig, ConfigError, load_config, load_config_dict
from blanketgen.runner.augment import valid_runs
from blanketgen.simulate.segments import Segment, next_start, segments_overlap


def test_next_start_is_max_of_end_and_stride():
    assert next_start(0, 100, 48) == 100  # long video: continue where it ended
    assert next_start(0, 10, 48) == 48  # fell off early: skip ahead, never stall
    assert next_start(48, 48, 48) == 96  # fell off while settling


def test_schedule_never_overlaps_and_the_seeds_rule_did():
    ends_after = [120, 15, 30, 200]  # frames each attempt would last before the blanket falls off
    fixed, seed_bug = [], []
    start = 0
    for length in ends_after:
        fixed.append(Segment(start, start + length, "x"))
        start = next_start(start, start + length, 48)
    start = 0
    for length in ends_after:
        seed_bug.append(Segment(start, start + length, "x"))
        start = start + 48  # the seed's implementation
    assert not segments_overlap(fixed)
    assert segments_overlap(seed_bug)


def test_valid_runs_split_at_invalid_frames():
    assert valid_runs(np.array([1, 1, 0, 0, 1, 1, 1, 0, 1], bool)) == [(0, 2), (4, 7), (8, 9)]
    assert valid_runs(np.zeros(3, bool)) == []


def test_composite_changes_pixels_only_where_alpha_is_positive():
    rng = np.random.default_rng(0)
    photo = rng.integers(0, 256, (40, 30, 3), dtype=np.uint8)
    render = np.zeros((40, 30, 4), np.float32)
    render[10:20, 5:15] = [0.2, 0.9, 0.1, 1.0]
    render[20:22, 5:15] = [0.2, 0.9, 0.1, 0.5]
    out = alpha_over(photo, render)
    changed = np.any(out != photo, axis=-1)
    assert not changed[render[..., 3] == 0].any()
    assert changed[10:20, 5:15].all()
    assert np.array_equal(out[12, 6], np.round(np.array([0.2, 0.9, 0.1]) * 255).astype(np.uint8))


def test_config_defaults_are_the_seeds():
    c = BlanketGenConfig()
    assert (c.cloth.grid_quads, c.cloth.subdivision_levels, c.cloth.quality, c.cloth.collision_quality) == (75, 2, 10, 15)
    assert c.cloth.collision_distance_m == 0.0005 and c.cloth.settle_frames == 24 and c.cloth.min_segment_stride == 48
    assert c.render.sheen_weight == 1.0 and c.render.specular_ior_level == 0.16


def test_config_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match=r"cloth\.quality"):
        load_config_dict({"cloth": {"quality": 0}})
    with pytest.raises(ConfigError, match=r"cloth\.qualty.*[Ee]xtra"):
        load_config_dict({"cloth": {"qualty": 3}})
    p = tmp_path / "c.yaml"
    p.write_text("render:\n  samples: 8\n")
    assert load_config(p).render.samples == 8
    with pytest.raises(ConfigError, match="smpl_dir"):
        load_config_dict({"body_model": "smpl"})
