"""The synthetic recordings at a glance: one tile per recording (the blanketed frame, or
the twin for BIP off) on the first beat, when the first position change has just ended;
rows by movement, columns by blanket position."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

from blanketgen.datasets.pw3d import IMAGE_NAME
from blanketgen.study.protocol import BIPS
from blanketgen.synth.recordings import SynthRecording


def _frame(out: Path, rec: SynthRecording) -> Path | None:
    f = round(60.0 / rec.bpm * 30)  # beat 1
    if rec.bip != "off":
        hits = sorted((out / "augmented" / "imageFiles" / rec.split / rec.name).glob(f"*/{IMAGE_NAME.format(f)}"))
        if hits:
            return hits[0]
    twin = out / "source" / "imageFiles" / rec.name / IMAGE_NAME.format(f)
    return twin if twin.exists() else None


def contact_sheet(out: Path, recordings: list[SynthRecording], path: Path) -> Path:
    rows = sorted({r.movement for r in recordings})
    cols = [b for b in BIPS if any(r.bip == b for r in recordings)]
    cells: dict[tuple[int, int], list[SynthRecording]] = {}
    for r in recordings:
        cells.setdefault((rows.index(r.movement), cols.index(r.bip)), []).append(r)
    tiles = {k: _frame(out, v[0]) for k, v in cells.items()}
    size = next((Image.open(p).size for p in tiles.values() if p is not None), (160, 90))
    sheet = Image.new("RGB", (len(cols) * (size[0] + 4), len(rows) * (size[1] + 4)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for (i, j), p in tiles.items():
        x, y = j * (size[0] + 4), i * (size[1] + 4)
        if p is not None:
            sheet.paste(Image.open(p).convert("RGB").resize(size), (x, y))
        rec = cells[(i, j)][0]
        draw.text((x + 3, y + 2), f"{rec.movement} {rec.metadata()['movement_name']}", fill=(255, 255, 0))
        draw.text((x + 3, y + size[1] - 12), f"{rec.bip} {rec.blanket if rec.bip != 'off' else ''}", fill=(255, 255, 0))
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return path
