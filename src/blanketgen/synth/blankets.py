"""BlanketSet's blankets (dissertation 5.2.3.1) as presets: black heavy, white light, green heavy
before the Covid restrictions lifted; grey heavy, white light, orange heavy after. Five
distinct (the two white light ones are alike).

Each has the real blanket's rough mass and thickness (a hospital fleece or wool blanket of
about 1.5 x 2 m: heavy ~2.5 kg, 6 mm; light ~0.8 kg, 2 mm), its colour, and what the cloth
backend is given. The simulated cloth's weight is tuned as a mass per vertex of the grid
(0.01 kg drapes the run's default grid smoothly), and so is its air drag: a preset scales
the vertex mass, and the stretch stiffness with it, by the blanket's mass relative to a
1.5 kg blanket, keeps the default drag per vertex, and sets the bending stiffness by
thickness, so a heavy blanket folds less finely than a light one without stretching more.
The config takes them per area, so ``cloth()`` spreads them over the grid it runs with.
"""

from __future__ import annotations

from dataclasses import dataclass

REFERENCE_MASS_KG = 1.5  # the blanket the run's default cloth settings stand for
VERTEX_MASS_KG = 0.01  # the default cloth's mass per vertex
VERTEX_DRAG_N_S_M = 0.005  # the default cloth's air drag per vertex (N per m/s)
STRETCH_N_M = 1e4  # the default cloth's stretch stiffness


@dataclass(frozen=True)
class BlanketPreset:
    name: str
    color: tuple[float, float, float]  # linear RGB base colour
    mass_kg: float
    thickness_m: float
    bend_stiffness_n: float  # config.ClothConfig's

    def cloth(self, grid_quads: int, size_m: tuple[float, float]) -> dict:
        """ClothConfig fields for a blanket of ``size_m`` on a ``grid_quads`` grid: the vertex
        mass and the stretch stiffness both scaled by the mass (a heavier, thicker weave is
        stiffer in proportion, so it sags and stretches as the default blanket does), the
        default drag per vertex, bending stiffness by thickness."""
        ratio = self.mass_kg / REFERENCE_MASS_KG
        per_area = (grid_quads + 1) ** 2 / (size_m[0] * size_m[1])  # vertices per square metre
        return {
            "mass_per_area_kg_m2": round(VERTEX_MASS_KG * ratio, 5) * per_area,
            "stretch_stiffness_n_m": STRETCH_N_M * ratio,
            "air_damping_n_s_m3": VERTEX_DRAG_N_S_M * per_area,
            "bend_stiffness_n": self.bend_stiffness_n,
        }

    def metadata(self) -> dict:
        return {"name": self.name, "color": list(self.color), "mass_kg": self.mass_kg, "thickness_m": self.thickness_m}


PRESETS: dict[str, BlanketPreset] = {
    p.name: p
    for p in (
        BlanketPreset("black_heavy", (0.02, 0.02, 0.022), 2.5, 0.006, 4.0),
        BlanketPreset("white_light", (0.8, 0.8, 0.76), 0.8, 0.002, 0.4),
        BlanketPreset("green_heavy", (0.05, 0.25, 0.07), 2.5, 0.006, 4.0),
        BlanketPreset("grey_heavy", (0.22, 0.22, 0.23), 2.4, 0.006, 4.0),
        BlanketPreset("orange_heavy", (0.8, 0.25, 0.03), 2.2, 0.005, 3.0),
    )
}
# The protocol's blanket numbers 1-3, before and after the restrictions lifted (5.2.3.1).
PROTOCOL_BLANKETS = {
    "before": ("black_heavy", "white_light", "green_heavy"),
    "after": ("grey_heavy", "white_light", "orange_heavy"),
}


def preset(name: str) -> BlanketPreset:
    if name not in PRESETS:
        raise ValueError(f"unknown blanket '{name}'; allowed: {', '.join(PRESETS)}")
    return PRESETS[name]
