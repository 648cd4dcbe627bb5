"""BlanketSet's participants, sampled: who lies in the bed.

The distribution, per participant (dissertation 5.2.3: 14 people, 9 men and 5 women, adults in an
epilepsy monitoring unit; body shape uncontrolled):

- sex: male with probability 9/14, as BlanketSet's participants;
- age: uniform in 18-75 years;
- height: normal, men 1.74 +- 0.07 m, women 1.62 +- 0.065 m (southern European adults),
  cut at 2.5 standard deviations;
- weight: from a body-mass index normal around 26.5 +- 4 (cut to 18-40) and the height;
- proportions: anny's ``proportions`` phenotype, uniform in 0.3-0.7 (legs against trunk).

The subject's skeleton (SMPL's 24 joints) is SMPL's neutral one with the legs (below the
hips) lengthened or shortened by up to 6 % with the proportions, then scaled so that its
head-to-ankle span is the neutral one's times height / 1.70 m (the neutral template's height); the sequence's ``jointPositions`` are its forward kinematics, so the runner
fits anny's height and proportions to it (body.anny_model). Sex goes into the 3DPW field
``genders``; age and weight are recorded as metadata only: the runner's anny keeps its
default age, weight and muscle (body.anny_model fits height and proportions alone).

Splits are by participant (no person in two splits): 15 % validation and 15 % test (at least
one person each from 3 participants), the rest train, in order of the participant codes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from blanketgen.body.skeleton import SMPL_NEUTRAL_REST
from blanketgen.study.protocol import participant_code

SMPL_NEUTRAL_HEIGHT_M = 1.70
LEG_JOINTS = (1, 2, 4, 5, 7, 8, 10, 11)


@dataclass(frozen=True)
class Participant:
    code: str
    sex: str  # "m" or "f", as 3DPW's genders
    age: int
    height_m: float
    weight_kg: float
    proportions: float

    def metadata(self) -> dict:
        return asdict(self)

    def skeleton(self) -> np.ndarray:
        """(24, 3) rest joints, SMPL's axes, the pelvis where SMPL's neutral has it."""
        rest = SMPL_NEUTRAL_REST - SMPL_NEUTRAL_REST[0]
        shaped = rest.copy()
        legs = list(LEG_JOINTS)
        hips = rest[[1, 2]].mean(axis=0)
        shaped[legs] = hips + (rest[legs] - hips) * (
            1.0 + 0.12 * (self.proportions - 0.5)
        )  # the legs, from the hips down
        return shaped * (self.height_m / SMPL_NEUTRAL_HEIGHT_M) * _span(rest) / _span(shaped) + SMPL_NEUTRAL_REST[0]


def _span(joints: np.ndarray) -> float:
    """Head joint to the ankles' middle, standing (SMPL's rest pose, Y up)."""
    return float(joints[15, 1] - joints[[7, 8], 1].mean())


def _normal(rng: np.random.Generator, mean: float, sd: float) -> float:
    return float(mean + sd * np.clip(rng.normal(), -2.5, 2.5))


def sample_participants(n: int, seed: int = 0, first_code: str = "SY01") -> list[Participant]:
    if not 1 <= n <= 10000:
        raise ValueError(f"--subjects must be in 1-10000, got {n}")
    rng = np.random.default_rng([seed, 5])
    out = []
    for k in range(n):
        male = bool(rng.uniform() < 9 / 14)
        height = _normal(rng, 1.74, 0.07) if male else _normal(rng, 1.62, 0.065)
        bmi = float(np.clip(rng.normal(26.5, 4.0), 18.0, 40.0))
        out.append(
            Participant(
                participant_code(first_code, k),
                "m" if male else "f",
                int(rng.integers(18, 76)),
                round(height, 3),
                round(bmi * height**2, 1),
                round(float(rng.uniform(0.3, 0.7)), 3),
            )
        )
    return out


def split_of(index: int, count: int) -> str:
    """train / validation / test by participant: 15 % (at least one person) in each of
    validation and test, the first participants in train (with fewer than 3 participants
    every one is in test)."""
    if count < 3:
        return "test"
    held = max(1, round(0.15 * count))
    train = count - 2 * held
    return "train" if index < train else "validation" if index < train + held else "test"
