"""The ``cloth`` section: the cloth in physical units, and each solver's own knobs."""

from __future__ import annotations

from pydantic import Field, field_validator

from blanketgen.config.sections import _registered, _Strict


class BlenderClothConfig(_Strict):
    """Blender's own cloth solver knobs (``cloth.backend: blender``; blender.settings translates the rest)."""

    quality: int = Field(10, ge=1, le=80, description="cloth solver steps per frame")
    collision_quality: int = Field(
        15,
        ge=1,
        le=80,
        description="Blender's collision steps per frame (its collision_quality)",
    )
    collision_distance_m: float = Field(
        0.0005,
        gt=0.0,
        le=0.1,
        description="Blender's cloth collision distance (distance_min)",
    )


class NewtonClothConfig(_Strict):
    """newton VBD's own solver knobs (``cloth.backend: newton``; newton.settings translates the rest)."""

    steps_per_frame: int = Field(
        24, ge=1, le=1000, description="VBD solver steps per video frame (the bodies move every step)"
    )
    max_body_step_m: float = Field(
        0.0025,
        ge=0.0,
        le=0.1,
        description="the furthest any body vertex may move in one solver "
        "step; a segment whose bodies move further takes a whole multiple of steps_per_frame "
        "(0: always steps_per_frame)",
    )
    iterations: int = Field(1, ge=1, le=100, description="VBD iterations per step")
    contact_ke: float = Field(2e5, gt=0.0, le=1e9, description="contact stiffness of body and bed (N/m)")
    cpu_threads: int = Field(
        0,
        ge=0,
        le=256,
        description="CPU threads for each colour's particle solve (0: every core; the same bytes at any count)",
    )


class ClothConfig(_Strict):
    """The cloth in physical units every backend translates, and each backend's own knobs (dissertation 4.4)."""

    backend: str = Field("newton", description="cloth solver (simulate.registry): newton (VBD on warp) or blender")
    grid_quads: int = Field(75, ge=4, le=400, description="quads per side of the simulated blanket")
    collider_thickness_m: float = Field(
        0.015, ge=0.0, le=0.1, description="outer thickness of body and bed colliders (keeps the blanket off the skin)"
    )
    self_collision: bool = Field(
        False, description="each blanket collides with itself (Blender's self collision; newton has none)"
    )
    # Defaults: the Blender values the dissertation's cloth was tuned with, on the default
    # 76 x 76-vertex grid over scene.blanket_size_m (blender.settings turns them back exactly).
    mass_per_area_kg_m2: float = Field(
        20.26666666666667,
        gt=0.0,
        le=1000.0,
        description="the blanket's mass per area of cloth, spread evenly over its vertices",
    )
    stretch_stiffness_n_m: float = Field(
        1e4, ge=0.0, le=1e8, description="membrane stiffness against stretching and compression (N/m)"
    )
    shear_stiffness_n_m: float = Field(
        1e4 / 3,
        ge=0.0,
        le=1e8,
        description="membrane stiffness against shearing (N/m); newton's VBD takes the stretch stiffness for both",
    )
    bend_stiffness_n: float = Field(
        1.0,
        ge=0.0,
        le=1e5,
        description="bending stiffness of a fold: moment per metre of fold "
        "per radian of fold angle (N m / m / rad = N)",
    )
    friction: float = Field(
        0.25, ge=0.0, le=4.0, description="Coulomb friction coefficient of body, bed and props on the cloth"
    )
    air_damping_n_s_m3: float = Field(
        10.133333333333335,
        ge=0.0,
        le=1e4,
        description="air drag on the cloth: force per area per speed (N s/m^3); newton's VBD has none",
    )
    gravity_m_s2: float = Field(
        9.81, ge=0.0, le=50.0, description="gravity magnitude, pointing from the camera toward the bed"
    )
    batch_segments: int = Field(
        1,
        ge=1,
        le=4096,
        description="most segments one simulation task takes: a backend that "
        "batches (newton) steps them as worlds of one model, which fills a GPU (on a CPU it is no "
        "faster); others run them one after the other. The output is the same",
    )
    blender: BlenderClothConfig = BlenderClothConfig()
    newton: NewtonClothConfig = NewtonClothConfig()

    @field_validator("backend")
    @classmethod
    def _backend(cls, value: str) -> str:
        return _registered("cloth.backend", value, "cloth")
