"""The backend-neutral cloth settings (config.ClothConfig, physical units) as Blender's cloth
and collision knobs. Blender's stiffnesses are unitless: the constants here are the pairs by
which its values were matched to newton's (whose units the config's are)."""

from __future__ import annotations

from dataclasses import dataclass

from blanketgen.config import ClothConfig

# Blender's tension 15 stands for a membrane stiffness of 1e4 N/m; shear springs scale alike.
STIFFNESS_N_M, STIFFNESS_BLENDER = 1e4, 15.0
BEND_PER_BLENDER = 2.0  # Blender's bending 0.5 stands for 1 N (newton's edge_ke)
FRICTION_PER_MU = 20.0  # Blender's cloth_friction 5 stands for Coulomb mu 0.25
# Blender's air drag on a vertex is 0.01 x air_damping (N per m/s): its "viscosity in percent".
DRAG_PER_AIR_DAMPING = 0.01


@dataclass(frozen=True)
class BlenderClothValues:
    """One blanket's Blender cloth settings: ``mass`` per vertex (kg), ``tension`` (also used
    for compression), ``shear``, ``bending`` and ``air_damping``. The colliders' friction is
    ``collider_friction``."""

    mass: float
    tension: float
    shear: float
    bending: float
    air_damping: float


def blender_cloth(cloth: ClothConfig, size_m: tuple[float, float], vertices: int) -> BlenderClothValues:
    """``cloth`` for a blanket of ``size_m`` (length x width of flat cloth) simulated on
    ``vertices`` vertices: Blender's mass and drag are per vertex, so they take each
    vertex's share of the area."""
    area = size_m[0] * size_m[1]
    return BlenderClothValues(
        mass=cloth.mass_per_area_kg_m2 * area / vertices,
        tension=cloth.stretch_stiffness_n_m * STIFFNESS_BLENDER / STIFFNESS_N_M,
        shear=cloth.shear_stiffness_n_m * STIFFNESS_BLENDER / STIFFNESS_N_M,
        bending=cloth.bend_stiffness_n / BEND_PER_BLENDER,
        air_damping=cloth.air_damping_n_s_m3 * area / vertices / DRAG_PER_AIR_DAMPING,
    )


def collider_friction(cloth: ClothConfig) -> float:
    """The cloth_friction of every collider (bodies, bed, props, other blankets)."""
    return cloth.friction * FRICTION_PER_MU
