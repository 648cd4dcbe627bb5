"""BlanketSet's blankets (seed 5.2.3.1) as presets: black heavy, white light, green heavy
before the Covid restrictions lifted; grey heavy, white light, orange heavy after. Five
distinct (the two white light ones are alike).

Each has the real blanket's rough mass and thickness (a hospital fleece or wool blanket of
about 1.5 x 2 m: heavy ~2.5 kg, 6 mm; light ~0.8 kg, 2 mm), its colour, and what the cloth
backend is given. The Blender cloth's own mass is per vertex and tuned on the run's default
(config.ClothConfig: 0.01 kg a vertex drapes a 76 x 76 grid smoothly); a preset scales it,
and the tension stiffness with it, by the blanket's mass relative to a 1.5 kg blanket, and
sets bending stiffness by thickness, so a heavy blanket folds less finely than a light one
without stretching more.
"""

from __future__ import annotations

from dataclasses import dataclass

REFERENCE_MASS_KG = 1.5  # the blanket the run's default cloth settings stand for


@dataclass(frozen=True)
class BlanketPreset:
    name: str
    color: tuple[float, float, float]  # linear RGB base colour
    mass_kg: float
    thickness_m: float
    bending_stiffness: float  # Blender cloth's

    def cloth(self, default_vertex_mass_kg: float = 0.01, default_tension: float = 15.0) -> dict:
        """ClothConfig fields for the Blender backend: vertex mass and tension stiffness both
        scaled by the mass (a heavier, thicker weave is stiffer in proportion, so it sags
        and stretches as the default blanket does), bending stiffness by thickness."""
        ratio = self.mass_kg / REFERENCE_MASS_KG
        return {"mass_kg": round(default_vertex_mass_kg * ratio, 5), "tension_stiffness": round(default_tension * ratio, 2),
                "bending_stiffness": self.bending_stiffness}

    def metadata(self) -> dict:
        return {"name": self.name, "color": list(self.color), "mass_kg": self.mass_kg, "thickness_m": self.thickness_m}


PRESETS: dict[str, BlanketPreset] = {p.name: p for p in (
    BlanketPreset("black_heavy", (0.02, 0.02, 0.022), 2.5, 0.006, 2.0),
    BlanketPreset("white_light", (0.8, 0.8, 0.76), 0.8, 0.002, 0.2),
    BlanketPreset("green_heavy", (0.05, 0.25, 0.07), 2.5, 0.006, 2.0),
    BlanketPreset("grey_heavy", (0.22, 0.22, 0.23), 2.4, 0.006, 2.0),
    BlanketPreset("orange_heavy", (0.8, 0.25, 0.03), 2.2, 0.005, 1.5),
)}
# The protocol's blanket numbers 1-3, before and after the restrictions lifted (5.2.3.1).
PROTOCOL_BLANKETS = {"before": ("black_heavy", "white_light", "green_heavy"),
                     "after": ("grey_heavy", "white_light", "orange_heavy")}


def preset(name: str) -> BlanketPreset:
    if name not in PRESETS:
        raise ValueError(f"unknown blanket '{name}'; allowed: {', '.join(PRESETS)}")
    return PRESETS[name]
