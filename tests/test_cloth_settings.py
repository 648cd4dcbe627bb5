"""The backend-neutral cloth settings (config.ClothConfig, physical units) reach each
backend as the values its cloth was tuned with: the expected numbers below are Blender's
and newton's own, written out by hand."""

import numpy as np
import pytest

from blanketgen.config import ClothConfig
from blanketgen.synth.blankets import PRESETS

DEFAULT_VERTICES = 76 * 76  # the default 75 x 75-quad grid
SIZE = (1.9, 1.5)  # scene.blanket_size_m's default


def _blender():
    pytest.importorskip("bpy")
    from blanketgen.blender import settings

    return settings


@pytest.mark.blender
def test_the_default_cloth_is_blenders_tuned_cloth():
    s = _blender()
    got = s.blender_cloth(ClothConfig(), SIZE, DEFAULT_VERTICES)
    assert (got.mass, got.tension, got.shear, got.bending, got.air_damping) == (0.01, 15.0, 5.0, 0.5, 0.5)
    assert s.collider_friction(ClothConfig()) == 5.0
    b = ClothConfig().blender
    assert (b.quality, b.collision_quality, b.collision_distance_m) == (10, 15, 0.0005)


@pytest.mark.blender
def test_blenders_vertex_mass_follows_the_mass_per_area_and_the_grid():
    s = _blender()
    doubled = s.blender_cloth(
        ClothConfig(mass_per_area_kg_m2=2 * ClothConfig().mass_per_area_kg_m2), SIZE, DEFAULT_VERTICES
    )
    assert doubled.mass == pytest.approx(0.02, rel=1e-12)
    # 58 kg of cloth (its default weight) on a coarser grid: fewer, heavier vertices.
    coarse = s.blender_cloth(ClothConfig(), SIZE, 31 * 31)
    assert coarse.mass == pytest.approx(57.76 / 961, rel=1e-12) and coarse.mass * 961 == pytest.approx(57.76, rel=1e-12)
    assert s.blender_cloth(ClothConfig(), (0.95, 1.5), DEFAULT_VERTICES).mass == pytest.approx(
        0.005, rel=1e-12
    )  # half the cloth
    assert s.collider_friction(ClothConfig(friction=0.5)) == 10.0


def test_the_default_cloth_is_newtons_tuned_cloth():
    from blanketgen.newton.settings import particle_mass
    from blanketgen.simulate.base import BlanketInit, ClothJob

    c = ClothConfig()
    init = BlanketInit(0, np.zeros((DEFAULT_VERTICES, 3)), np.zeros((75 * 75, 4), int), SIZE)
    job = ClothJob((), (init,), None, c, 0, fps=30.0)  # type: ignore[arg-type]
    assert particle_mass(job, init) == 0.01
    # newton takes the rest in its own units: membrane ke 1e4 N/m, edge_ke 1, Coulomb mu 0.25
    assert (c.stretch_stiffness_n_m, c.bend_stiffness_n, c.friction) == (1e4, 1.0, 0.25)
    n = c.newton
    assert (n.steps_per_frame, n.max_body_step_m, n.iterations, n.contact_ke) == (24, 0.0025, 1, 2e5)


@pytest.mark.blender
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_a_synth_blanket_reaches_blender_as_its_preset_says(name):
    """A preset's cloth on the synth preset's 30 x 30 grid: Blender's vertex mass is the
    default 0.01 kg scaled by the blanket's mass over 1.5 kg (to 5 decimals), tension 15
    scaled alike, the default air damping, bending by thickness (as float32, Blender's)."""
    s = _blender()
    p = PRESETS[name]
    got = s.blender_cloth(ClothConfig(**p.cloth(30, SIZE)), SIZE, 31 * 31)
    want = {
        "black_heavy": (0.01667, 25.0, 2.0),
        "white_light": (0.00533, 8.0, 0.2),
        "green_heavy": (0.01667, 25.0, 2.0),
        "grey_heavy": (0.016, 24.0, 2.0),
        "orange_heavy": (0.01467, 22.0, 1.5),
    }[name]
    f = np.float32
    assert (f(got.mass), f(got.tension), f(got.bending), f(got.air_damping), f(got.shear)) == (
        f(want[0]),
        f(want[1]),
        f(want[2]),
        f(0.5),
        f(5.0),
    )
