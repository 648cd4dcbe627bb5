"""The BlanketSet recording plan of chapter 5 (Figure 5.1's spreadsheet), generated.

Controlled variables are covered evenly: each participant records 3 of the 8 movement
sequences (rotating across participants, so every sequence gets the same share), each
with the 3 blankets, each with the 3 blanket initial positions: 27 recordings. Lighting
(2 bits), hand position (2 bits) and the timing (integer BPM for 0.5-2 s per position
change) are drawn at random once per (movement, blanket), shared by its 3 BIPs as in
the dissertation's spreadsheet.
"""

from __future__ import annotations

import csv
import wave
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

MOVEMENTS = {
    1: "Foot to knee",
    2: "Knee bend",
    3: "Swinging legs",
    4: "Hands to shoulders",
    5: "Belly-down spread",
    6: "Torso lean",
    7: "Stretched arms",
    8: "Feet stretched",
}
BIPS = ("off", "full", "half")  # no blanket, fully covering, pulled down to the lower legs
BLANKETS = (1, 2, 3)
TIMINGS_PER_RECORDING = 20


@dataclass
class Recording:
    participant: str
    n: int
    movement: int
    bip: str
    blanket: int
    lighting: str
    hand: str
    bpm: int
    name: str
    command: str


def participant_code(first: str, k: int) -> str:
    prefix = first.rstrip("0123456789")
    digits = first[len(prefix) :]
    if not prefix or not digits:
        raise ValueError(f"--first-code must be letters then digits, like IT01, got {first!r}")
    return f"{prefix}{int(digits) + k:0{len(digits)}d}"


def plan(participants: int, first_code: str = "IT01", seed: int = 0) -> list[Recording]:
    if not 1 <= participants <= 1000:
        raise ValueError(f"--participants must be in 1..1000, got {participants}")
    rng = np.random.default_rng(seed)
    out = []
    for p in range(participants):
        code = participant_code(first_code, p)
        moves = sorted(((3 * p + k) % 8) + 1 for k in range(3))
        n = 0
        for m in moves:
            for b in BLANKETS:
                lighting = f"{rng.integers(0, 4):02b}"
                hand = f"{rng.integers(0, 4):02b}"
                bpm = int(rng.integers(30, 121))  # 60/bpm in [0.5, 2] s
                for bip in BIPS:
                    n += 1
                    name = f"{code}mov{m}blank{b}lights{lighting}hand{hand}bip{bip}"
                    out.append(
                        Recording(
                            code,
                            n,
                            m,
                            bip,
                            b,
                            lighting,
                            hand,
                            bpm,
                            name,
                            f"k4arecorder -d NFOV_2X2BINNED -r 30 {name}.mkv",
                        )
                    )
    return out


def write_plan(recordings: list[Recording], out: Path) -> list[Path]:
    """CSV and XLSX side by side (``out`` with each suffix)."""
    from openpyxl import Workbook

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = [asdict(r) for r in recordings]
    header = list(rows[0].keys())
    csv_path, xlsx_path = out.with_suffix(".csv"), out.with_suffix(".xlsx")
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=header)
        w.writeheader()
        w.writerows(rows)
    wb = Workbook()
    ws = wb.active
    ws.title = "plan"
    ws.append(header + ["done"])
    for r in rows:
        ws.append([r[h] for h in header] + [False])
    wb.save(xlsx_path)
    return [csv_path, xlsx_path]


def click_track(bpm: int, path: Path, beats: int = TIMINGS_PER_RECORDING, rate: int = 44100) -> Path:
    """A metronome WAV: a 1 kHz, 30 ms click on every beat, plus one count-in beat."""
    period = round(rate * 60.0 / bpm)
    n = period * (beats + 1)
    t = np.arange(int(0.03 * rate)) / rate
    click = (0.6 * np.sin(2 * np.pi * 1000 * t) * np.exp(-t / 0.01) * 32767).astype(np.int16)
    audio = np.zeros(n, np.int16)
    for k in range(beats + 1):
        audio[k * period : k * period + len(click)] = click[: max(0, min(len(click), n - k * period))]
    with wave.open(str(path), "wb") as wf:
        wf.setnchannels(1)
        wf.setsampwidth(2)
        wf.setframerate(rate)
        wf.writeframes(audio.tobytes())
    return path
