"""One recording's annotation, as one SQLite file: every frame's COCO-17 keypoints with their
source and confidence, the edit log (for undo), and which frames a person has reviewed.

Each write is its own transaction in WAL mode with ``synchronous=FULL``: a process killed
mid-edit leaves every committed edit on disk and nothing half-written."""

from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Self

import numpy as np

SCHEMA_VERSION = 1
JOINTS = 17  # COCO-17, in COCO's order (annotate.coco.COCO_KEYPOINTS)
PROPAGATE = "propagate"  # the edit kind of flow carrying a correction (labelling.flow.repropagate)


class Source(StrEnum):
    """Where a keypoint came from."""

    MODEL = "model"  # the pose model's own detection
    FLOW = "flow"  # carried by optical flow from a frame where it was known
    TWIN = "twin"  # transferred from the blanket-free twin recording
    MANUAL = "manual"  # placed by a person: a keyframe


class StoreError(ValueError):
    """An annotation file that cannot be used as asked: the message names the file."""


@dataclass(frozen=True)
class Keypoint:
    """One joint of one frame: pixel position, confidence in [0, 1], source, and whether
    the blanket hides it."""

    frame: int
    joint: int
    x: float
    y: float
    confidence: float
    source: Source
    hidden: bool


@dataclass(frozen=True)
class Points:
    """Keypoints of frames (T, 17, ...) as arrays: xy (T, 17, 2), confidence (T, 17),
    source (T, 17) of Source values, hidden (T, 17) bool."""

    xy: np.ndarray
    confidence: np.ndarray
    source: np.ndarray
    hidden: np.ndarray


_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE points (
    frame INTEGER NOT NULL, joint INTEGER NOT NULL,
    x REAL NOT NULL, y REAL NOT NULL, confidence REAL NOT NULL,
    source TEXT NOT NULL CHECK (source IN ('model', 'flow', 'twin', 'manual')),
    hidden INTEGER NOT NULL CHECK (hidden IN (0, 1)),
    PRIMARY KEY (frame, joint)
);
CREATE TABLE edits (
    id INTEGER PRIMARY KEY AUTOINCREMENT, at REAL NOT NULL, kind TEXT NOT NULL,
    before TEXT NOT NULL, after TEXT NOT NULL, undone INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE reviewed (frame INTEGER PRIMARY KEY, at REAL NOT NULL);
"""


class AnnotationStore:
    """An open annotation file. ``create`` starts one, ``open`` reads an existing one."""

    def __init__(self, path: Path, db: sqlite3.Connection) -> None:
        self.path = path
        self._db = db

    @classmethod
    def create(cls, path: Path | str, meta: dict[str, object]) -> AnnotationStore:
        """A new file with these facts (json values): at least ``recording`` (its path),
        ``frames`` (count), ``width``, ``height`` and ``fps``. An existing file is refused."""
        path = Path(path)
        if path.exists():
            raise StoreError(f"{path}: already exists; annotate into another file or remove it first")
        missing = [k for k in ("recording", "frames", "width", "height", "fps") if k not in meta]
        if missing:
            raise StoreError(f"{path}: meta lacks {', '.join(missing)}")
        path.parent.mkdir(parents=True, exist_ok=True)
        db = _connect(path)
        with db:
            db.executescript(_SCHEMA)
            db.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [(k, json.dumps(v)) for k, v in {**meta, "schema_version": SCHEMA_VERSION}.items()],
            )
        return cls(path, db)

    @classmethod
    def open(cls, path: Path | str) -> AnnotationStore:
        path = Path(path)
        if not path.is_file():
            raise StoreError(f"{path}: no such annotation file")
        db = _connect(path)
        try:
            version = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        except sqlite3.DatabaseError as e:
            raise StoreError(f"{path}: not a BlanketGen annotation file ({e})") from None
        if version is None or json.loads(version[0]) != SCHEMA_VERSION:
            raise StoreError(
                f"{path}: annotation schema {version and version[0]}, this BlanketGen reads {SCHEMA_VERSION}"
            )
        return cls(path, db)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def meta(self) -> dict[str, object]:
        return {k: json.loads(v) for k, v in self._db.execute("SELECT key, value FROM meta")}

    def set_meta(self, **values: object) -> None:
        with self._db:
            self._db.executemany(
                "INSERT OR REPLACE INTO meta VALUES (?, ?)", [(k, json.dumps(v)) for k, v in values.items()]
            )

    @property
    def frames(self) -> int:
        return int(self.meta["frames"])  # type: ignore[call-overload]

    def write_points(self, points: Points, first_frame: int = 0) -> None:
        """Frames first_frame.. at once (the prior), in one transaction; replaces what was there."""
        t, j = points.confidence.shape
        if j != JOINTS or points.xy.shape != (t, j, 2):
            raise StoreError(f"{self.path}: points of shape {points.xy.shape}, expected (T, {JOINTS}, 2)")
        rows = [
            (
                first_frame + f,
                k,
                float(points.xy[f, k, 0]),
                float(points.xy[f, k, 1]),
                float(points.confidence[f, k]),
                str(Source(points.source[f, k])),
                int(bool(points.hidden[f, k])),
            )
            for f in range(t)
            for k in range(j)
        ]
        with self._db:
            self._db.executemany("INSERT OR REPLACE INTO points VALUES (?, ?, ?, ?, ?, ?, ?)", rows)

    def points(self, frames: range | None = None) -> Points:
        """The keypoints of these frames (all by default); a frame never written is NaN, confidence 0."""
        frames = frames if frames is not None else range(self.frames)
        n = len(frames)
        xy = np.full((n, JOINTS, 2), np.nan)
        conf = np.zeros((n, JOINTS))
        source = np.full((n, JOINTS), str(Source.MODEL), dtype=object)
        hidden = np.zeros((n, JOINTS), bool)
        rows = self._db.execute(
            "SELECT frame, joint, x, y, confidence, source, hidden FROM points WHERE frame >= ? AND frame < ?",
            (frames.start, frames.stop),
        )
        for f, k, x, y, c, s, h in rows:
            if (f - frames.start) % frames.step == 0:
                i = (f - frames.start) // frames.step
                xy[i, k], conf[i, k], source[i, k], hidden[i, k] = (x, y), c, s, bool(h)
        return Points(xy, conf, source, hidden)

    def keypoint(self, frame: int, joint: int) -> Keypoint | None:
        row = self._db.execute(
            "SELECT frame, joint, x, y, confidence, source, hidden FROM points WHERE frame = ? AND joint = ?",
            (frame, joint),
        ).fetchone()
        return _keypoint(row) if row else None

    def edit(self, changes: list[Keypoint], kind: str = "move") -> int:
        """Writes these keypoints as one undoable edit, in one transaction; returns its id."""
        for c in changes:
            if not (0 <= c.frame < self.frames and 0 <= c.joint < JOINTS):
                raise StoreError(f"{self.path}: no frame {c.frame} joint {c.joint} (frames 0-{self.frames - 1})")
        before = [self.keypoint(c.frame, c.joint) for c in changes]
        with self._db:
            cur = self._db.execute(
                "INSERT INTO edits (at, kind, before, after) VALUES (?, ?, ?, ?)",
                (
                    time.time(),
                    kind,
                    json.dumps([_row(b) if b else [c.frame, c.joint] for b, c in zip(before, changes, strict=True)]),
                    json.dumps([_row(c) for c in changes]),
                ),
            )
            self._db.executemany(
                "INSERT OR REPLACE INTO points VALUES (?, ?, ?, ?, ?, ?, ?)", [_row(c) for c in changes]
            )
        return int(cur.lastrowid or 0)

    def undo(self) -> list[Keypoint]:
        """Reverts the newest edit not yet undone (a propagation together with the correction
        it carried), in one transaction; returns the restored keypoints, the correction's own
        first (empty when there is nothing to undo)."""
        rows = self._db.execute(
            "SELECT id, kind, before FROM edits WHERE undone = 0 ORDER BY id DESC LIMIT 2"
        ).fetchall()
        if not rows:
            return []
        if rows[0][1] != PROPAGATE or len(rows) == 1:
            rows = rows[:1]
        kept: dict[tuple[int, int], Keypoint] = {}
        gone = []
        for r in [r for row in reversed(rows) for r in json.loads(row[2])]:  # oldest first: its state wins
            if len(r) == 2:
                gone.append(tuple(r))
            else:
                kept.setdefault((r[0], r[1]), _keypoint(r))
        restored = list(kept.values())
        with self._db:
            self._db.executemany("UPDATE edits SET undone = 1 WHERE id = ?", [(row[0],) for row in rows])
            self._db.executemany(
                "INSERT OR REPLACE INTO points VALUES (?, ?, ?, ?, ?, ?, ?)", [_row(k) for k in restored]
            )
            self._db.executemany("DELETE FROM points WHERE frame = ? AND joint = ?", gone)
        return restored

    def keyframes(self, joint: int) -> list[int]:
        """The frames where a person placed this joint (source manual), in order."""
        rows = self._db.execute(
            "SELECT frame FROM points WHERE joint = ? AND source = 'manual' ORDER BY frame", (joint,)
        )
        return [r[0] for r in rows]

    def next_below(self, frame: int, threshold: float, step: int = 1) -> int | None:
        """The first frame after ``frame`` (before it, step -1), wrapping around to ``frame``
        itself, that holds a keypoint with confidence below ``threshold``; None when none does."""
        first = "MIN" if step > 0 else "MAX"
        op, wrap_op = (">", "<=") if step > 0 else ("<", ">=")
        for agg, cmp in ((first, op), (first, wrap_op)):
            row = self._db.execute(
                f"SELECT {agg}(frame) FROM points WHERE confidence < ? AND frame {cmp} ?", (threshold, frame)
            ).fetchone()
            if row[0] is not None:
                return int(row[0])
        return None

    def mark_reviewed(self, frame: int) -> None:
        with self._db:
            self._db.execute("INSERT OR REPLACE INTO reviewed VALUES (?, ?)", (frame, time.time()))

    def progress(self) -> dict[str, int]:
        """Frames reviewed, corrections made (edits not undone, propagations not counted) and
        the recording's frame count."""
        reviewed = self._db.execute("SELECT COUNT(*) FROM reviewed").fetchone()[0]
        corrections = self._db.execute(
            "SELECT COUNT(*) FROM edits WHERE undone = 0 AND kind != ?", (PROPAGATE,)
        ).fetchone()[0]
        return {"reviewed": int(reviewed), "corrections": int(corrections), "frames": self.frames}


def _connect(path: Path) -> sqlite3.Connection:
    db = sqlite3.connect(str(path), isolation_level="DEFERRED", check_same_thread=False)
    db.execute("PRAGMA journal_mode = WAL")
    db.execute("PRAGMA synchronous = FULL")
    return db


def _row(k: Keypoint) -> list:
    return [k.frame, k.joint, k.x, k.y, k.confidence, str(k.source), int(k.hidden)]


def _keypoint(r) -> Keypoint:
    return Keypoint(int(r[0]), int(r[1]), float(r[2]), float(r[3]), float(r[4]), Source(r[5]), bool(r[6]))
