"""Which recordings to generate: the rows of a protocol plan (``blanketgen protocol plan``)
or, without one, every movement x blanket position x blanket, spread over the participants.

Protocol fields kept as BlanketSet's spreadsheet has them: ``lighting`` two bits (blinds
up, lights on), ``hand`` two bits naming one of the four hand positions (5.2.3.4), ``bpm``
the timing. A plan's blanket numbers 1-3 are the blankets used before the restrictions
lifted (synth.blankets.PROTOCOL_BLANKETS).
"""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from blanketgen.study.protocol import BIPS, MOVEMENTS, TIMINGS_PER_RECORDING
from blanketgen.synth.blankets import PRESETS, PROTOCOL_BLANKETS
from blanketgen.synth.motion import BPM_RANGE
from blanketgen.synth.subjects import Participant, sample_participants, split_of

HANDS = ("relaxed", "fingers spread", "fingers stretched touching", "closed fist")  # by the plan's two bits
LIGHTING = {
    "00": "blinds down, lights off",
    "01": "blinds down, lights on",
    "10": "blinds up, lights off",
    "11": "blinds up, lights on",
}


@dataclass(frozen=True)
class SynthRecording:
    participant: Participant
    split: str
    movement: int
    bip: str
    blanket: str  # synth.blankets preset name
    lighting: str  # two bits, LIGHTING
    hand: str  # two bits, HANDS
    bpm: int
    timings: int
    seed: int

    @property
    def name(self) -> str:
        return f"{self.participant.code}_mov{self.movement}_{self.bip}_{self.blanket}"

    def metadata(self) -> dict:
        return {
            "movement": self.movement,
            "movement_name": MOVEMENTS[self.movement],
            "bip": self.bip,
            "blanket": self.blanket,
            "lighting": self.lighting,
            "lighting_name": LIGHTING[self.lighting],
            "hand": HANDS[int(self.hand, 2)],
            "bpm": self.bpm,
            "timings": self.timings,
            "participant": self.participant.metadata(),
            "split": self.split,
        }


def parse_movements(value: str) -> list[int]:
    """``all``, numbers (``1,2``) or names (``knee bend``, case and spaces free)."""
    if value.strip() == "all":
        return sorted(MOVEMENTS)
    names = {v.lower().replace(" ", "").replace("-", ""): k for k, v in MOVEMENTS.items()}
    out = []
    for part in (p.strip() for p in value.split(",") if p.strip()):
        key = part.lower().replace(" ", "").replace("-", "")
        if part.isdigit() and int(part) in MOVEMENTS:
            out.append(int(part))
        elif key in names:
            out.append(names[key])
        else:
            raise ValueError(f"--movements {part!r}: allowed all, 1-8 or {', '.join(MOVEMENTS.values())}")
    return out


def parse_bpm(value: str) -> tuple[int, int]:
    lo, _, hi = value.partition("-")
    try:
        a, b = int(lo), int(hi or lo)
    except ValueError:
        raise ValueError(f"--bpm must be N or LO-HI, e.g. 30-120, got {value!r}") from None
    if not BPM_RANGE[0] <= a <= b <= BPM_RANGE[1]:
        raise ValueError(f"--bpm {value}: must lie within {BPM_RANGE[0]}-{BPM_RANGE[1]} (0.5-2 s per timing)")
    return a, b


def balanced(
    subjects: int,
    movements: list[int],
    bips: list[str],
    blankets: list[str],
    bpm: tuple[int, int],
    seed: int = 0,
    timings: int = TIMINGS_PER_RECORDING,
    people: list[Participant] | None = None,
) -> list[SynthRecording]:
    """Every movement x blanket position x blanket once, dealt to the participants in turn,
    the deal shifted by one person every round (a Latin-square order), so no participant
    (and no split) gets one blanket position or blanket only; lighting, hand and timing
    drawn per recording. ``people``: the participants (default: sampled from the seed)."""
    for b in bips:
        if b not in BIPS:
            raise ValueError(f"--bip {b!r}: allowed {', '.join(BIPS)}")
    for b in blankets:
        if b not in PRESETS:
            raise ValueError(f"--blankets {b!r}: allowed {', '.join(PRESETS)}")
    people = people or sample_participants(subjects, seed)
    subjects = len(people)
    rng = np.random.default_rng([seed, 13])
    out = []
    for k, (m, bip, blanket) in enumerate(itertools.product(movements, bips, blankets)):
        q = (k + k // subjects) % subjects
        out.append(
            SynthRecording(
                people[q],
                split_of(q, subjects),
                m,
                bip,
                blanket,
                f"{rng.integers(0, 4):02b}",
                f"{rng.integers(0, 4):02b}",
                int(rng.integers(bpm[0], bpm[1] + 1)),
                timings,
                seed + k,
            )
        )
    return out


def from_plan(path: Path, seed: int = 0, timings: int = TIMINGS_PER_RECORDING) -> list[SynthRecording]:
    """Exactly the recordings of a plan CSV (``blanketgen protocol plan``)."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as err:
        raise ValueError(f"--plan {path}: cannot read it ({err})") from None
    need = {"participant", "movement", "bip", "blanket", "lighting", "hand", "bpm"}
    if not rows or not need <= set(rows[0]):
        raise ValueError(f"--plan {path}: not a recording plan (needs columns {', '.join(sorted(need))})")
    codes = sorted({r["participant"] for r in rows})
    people = {c: p for c, p in zip(codes, sample_participants(len(codes), seed, codes[0]), strict=True)}
    people = {c: Participant(c, *list(p.metadata().values())[1:]) for c, p in people.items()}
    out = []
    for n, r in enumerate(rows):
        where = f"--plan {path} row {n + 2}"
        try:
            m, bpm, blanket = int(r["movement"]), int(r["bpm"]), int(r["blanket"])
        except ValueError:
            raise ValueError(f"{where}: movement, blanket and bpm must be integers") from None
        if (
            m not in MOVEMENTS
            or r["bip"] not in BIPS
            or not 1 <= blanket <= 3
            or {r["hand"], r["lighting"]} - set(LIGHTING)
        ):
            raise ValueError(
                f"{where}: movement 1-8, bip {'/'.join(BIPS)}, blanket 1-3, lighting and hand two bits each expected"
            )
        q = codes.index(r["participant"])
        out.append(
            SynthRecording(
                people[r["participant"]],
                split_of(q, len(codes)),
                m,
                r["bip"],
                PROTOCOL_BLANKETS["before"][blanket - 1],
                r["lighting"],
                r["hand"],
                bpm,
                timings,
                seed + n,
            )
        )
    return out
