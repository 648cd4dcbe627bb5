"""The synthetic recordings at a glance: one tile per recording (the blanketed frame, or
the twin for BIP off) on the first beat, when the first position change has just ended;
rows by movement, columns by blanket position.

A tile shows a frame its own video has: a blanketed recording cut before the first beat
(quality control ended its video) shows its video's last frame, labelled with its number;
one with no blanketed frame at all says so, and why, on a blank tile, rather than show the
twin without a blanket.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from PIL import Image, ImageDraw

from blanketgen.datasets.pw3d import IMAGE_NAME
from blanketgen.study.protocol import BIPS
from blanketgen.synth.recordings import SynthRecording

BLANK = (60, 60, 60)  # a tile without a frame


@dataclass(frozen=True)
class Tile:
    """What one recording's tile shows: ``path`` (None: no frame), and the note printed on it
    when it is not the first beat's blanketed frame."""

    path: Path | None
    note: str = ""


def beat_frame(rec: SynthRecording) -> int:
    """The video frame (30 Hz) of the first beat."""
    return round(60.0 / rec.bpm * 30)


def ended_by(out: Path) -> dict[str, str]:
    """Each augmented sequence's first video's end reason, from DIR/augmented/segments.json."""
    path = out / "augmented" / "segments.json"
    if not path.exists():
        return {}
    reasons: dict[str, str] = {}
    for seg in json.loads(path.read_text()).get("segments", []):
        reasons.setdefault(seg["sequence"], seg.get("reason", ""))
    return reasons


def tile(out: Path, rec: SynthRecording, reasons: dict[str, str] | None = None) -> Tile:
    """The frame a recording's tile shows (see the module's docstring)."""
    f = beat_frame(rec)
    if rec.bip == "off":
        twin = out / "source" / "imageFiles" / rec.name / IMAGE_NAME.format(f)
        return Tile(twin if twin.exists() else None, "" if twin.exists() else "no twin frame")
    frames = sorted((out / "augmented" / "imageFiles" / rec.split / rec.name).glob("*/image_*.jpg"))
    at_beat = [p for p in frames if p.name == IMAGE_NAME.format(f)]
    if at_beat:
        return Tile(at_beat[0])
    if frames:
        before = [p for p in frames if int(p.stem.split("_")[-1]) < f]
        p = (before or frames)[-1]
        return Tile(p, f"frame {int(p.stem.split('_')[-1])} (cut before beat 1)")
    why = (reasons or {}).get(rec.name, "")
    return Tile(None, "no blanketed frames" + (f": {why}" if why else ""))


def contact_sheet(out: Path, recordings: list[SynthRecording], path: Path) -> Path:
    rows = sorted({r.movement for r in recordings})
    cols = [b for b in BIPS if any(r.bip == b for r in recordings)]
    cells: dict[tuple[int, int], list[SynthRecording]] = {}
    for r in recordings:
        cells.setdefault((rows.index(r.movement), cols.index(r.bip)), []).append(r)
    reasons = ended_by(out)
    tiles = {k: tile(out, v[0], reasons) for k, v in cells.items()}
    size = next((Image.open(t.path).size for t in tiles.values() if t.path is not None), (160, 90))
    sheet = Image.new("RGB", (len(cols) * (size[0] + 4), len(rows) * (size[1] + 4)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for (i, j), t in tiles.items():
        x, y = j * (size[0] + 4), i * (size[1] + 4)
        if t.path is not None:
            sheet.paste(Image.open(t.path).convert("RGB").resize(size), (x, y))
        else:
            draw.rectangle((x, y, x + size[0] - 1, y + size[1] - 1), fill=BLANK)
        rec = cells[(i, j)][0]
        draw.text((x + 3, y + 2), f"{rec.movement} {rec.metadata()['movement_name']}", fill=(255, 255, 0))
        if t.note:
            draw.text((x + 3, y + size[1] // 2 - 6), t.note, fill=(255, 80, 80))
        draw.text((x + 3, y + size[1] - 12), f"{rec.bip} {rec.blanket if rec.bip != 'off' else ''}", fill=(255, 255, 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path
