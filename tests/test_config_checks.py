"""Config values a user gets wrong are refused naming the field and what is allowed."""

import pytest

from blanketgen.config import ConfigError, load_config_dict


def test_an_unregistered_backend_is_refused_naming_the_registered_ones():
    with pytest.raises(ConfigError, match=r"cloth\.backend.*'warp'.*allowed: blender"):
        load_config_dict({"cloth": {"backend": "warp"}})
    with pytest.raises(ConfigError, match=r"render\.backend.*allowed: cycles"):
        load_config_dict({"render": {"backend": "eevee"}})


def test_the_device_is_validated():
    with pytest.raises(ConfigError, match=r"device must be cpu, cuda or cuda:N"):
        load_config_dict({"device": "gpu"})


def test_a_key_of_the_first_layout_is_an_unknown_key():
    with pytest.raises(ConfigError, match=r"cloth\.settle_frames: Extra inputs are not permitted"):
        load_config_dict({"cloth": {"settle_frames": 4}})
