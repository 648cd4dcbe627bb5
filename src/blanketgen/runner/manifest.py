"""The run manifest, ``OUT/manifest.sqlite``: what is finished, so a re-run resumes.

One row per task. Only the driver process writes it, each state change in its own
transaction with ``synchronous=FULL``: after a crash (SIGKILL, power) the file holds every
change that returned, and nothing half-written. A segment's outputs are renamed into place
*before* its row says ``done``, so ``done`` always means the files exist.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from blanketgen.config import UNHASHED

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS tasks (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,           -- 'simulate' or 'segment'
    split TEXT NOT NULL, sequence TEXT NOT NULL, subject INTEGER NOT NULL, start INTEGER NOT NULL,
    data TEXT NOT NULL,           -- fingerprint of the input sequence file
    state TEXT NOT NULL,          -- 'done'
    result TEXT NOT NULL,         -- json
    updated REAL NOT NULL
);
"""


class ManifestError(RuntimeError):
    pass


def _leaves(data: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in data.items():
        out.update(_leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


_ABSENT = object()


def _show(value: object) -> str:
    return "(none)" if value is _ABSENT else value if isinstance(value, str) else json.dumps(value)


def config_changes(before: dict, now: dict) -> list[str]:
    """``field old -> new`` for every dotted field whose hashed value differs, ``(none)``
    where a side lacks it; the output version is left out (it is named on its own)."""
    a, b = _leaves(before), _leaves(now)
    keys = sorted((a.keys() | b.keys()) - {"output_version", *UNHASHED})
    return [
        f"{key} {_show(a.get(key, _ABSENT))} -> {_show(b.get(key, _ABSENT))}"
        for key in keys
        if a.get(key, _ABSENT) != b.get(key, _ABSENT)
    ]


class Manifest:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.executescript(SCHEMA)
        except sqlite3.DatabaseError as err:
            raise ManifestError(
                f"{self.path}: not a readable BlanketGen manifest ({err}); move it away to start over"
            ) from None

    def check_config(self, config_hash: str, canonical: dict) -> None:
        """Refuse to mix outputs of two configurations (or output versions) in one folder:
        ``canonical`` is BlanketGenConfig.canonical(), kept here to name what differs."""
        row = self.db.execute("SELECT value FROM meta WHERE key = 'config_hash'").fetchone()
        if row is None:
            with self.db:
                self.db.execute("INSERT INTO meta VALUES ('config_hash', ?)", (config_hash,))
                self.db.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('config', ?)", (json.dumps(canonical, sort_keys=True),)
                )
                self.db.execute(
                    "INSERT OR REPLACE INTO meta VALUES ('output_version', ?)", (str(canonical["output_version"]),)
                )
            return
        if row[0] == config_hash:
            return
        before = json.loads(self.get_meta("config") or "{}")
        version = self.get_meta("output_version") or "1"
        if version != str(canonical["output_version"]):  # another output version: its keys may differ too
            raise ManifestError(
                f"{self.path.parent} was begun under output version {version}, this is version "
                f"{canonical['output_version']}; choose a new --out"
            )
        changed = config_changes(before, canonical)
        raise ManifestError(
            f"{self.path.parent} was begun under another configuration (output version {version}, now "
            f"{canonical['output_version']}; {'; '.join(changed) or 'no field differs'}); resume with the same "
            "options or choose a new --out"
        )

    def set_meta(self, key: str, value: str) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def get_meta(self, key: str) -> str | None:
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def get(self, task_id: str) -> dict | None:
        row = self.db.execute("SELECT result FROM tasks WHERE id = ? AND state = 'done'", (task_id,)).fetchone()
        return None if row is None else json.loads(row[0])

    def done(
        self, task_id: str, kind: str, split: str, sequence: str, subject: int, start: int, result: dict, data: str = ""
    ) -> None:
        with self.db:
            self.db.execute(
                "INSERT OR REPLACE INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, 'done', ?, ?)",
                (task_id, kind, split, sequence, int(subject), int(start), data, json.dumps(result), time.time()),
            )

    def forget_stale(self, split: str, sequence: str, data: str) -> int:
        """Drop what was made from an earlier version of this sequence file: it is redone."""
        with self.db:
            cur = self.db.execute(
                "DELETE FROM tasks WHERE split = ? AND sequence = ? AND data != ?", (split, sequence, data)
            )
        return cur.rowcount

    def segments(self) -> list[dict]:
        """Finished segments in a fixed order (split, sequence, subject, start; a scene's views
        by their ids, the first view's before ``<id>:v1``...)."""
        rows = self.db.execute(
            "SELECT result FROM tasks WHERE kind = 'segment' AND state = 'done' "
            "ORDER BY split, sequence, subject, start, id"
        ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def close(self) -> None:
        self.db.close()
