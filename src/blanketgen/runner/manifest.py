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


class Manifest:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=FULL")
            self.db.executescript(SCHEMA)
        except sqlite3.DatabaseError as err:
            raise ManifestError(f"{self.path}: not a readable BlanketGen manifest ({err}); move it away to start over") from None

    def check_config(self, config_hash: str, config_json: str) -> None:
        """Refuse to mix outputs of two configurations in one folder."""
        row = self.db.execute("SELECT value FROM meta WHERE key = 'config_hash'").fetchone()
        if row is None:
            with self.db:
                self.db.execute("INSERT INTO meta VALUES ('config_hash', ?)", (config_hash,))
                self.db.execute("INSERT OR REPLACE INTO meta VALUES ('config', ?)", (config_json,))
        elif row[0] != config_hash:
            raise ManifestError(f"{self.path.parent} was made with another configuration (hash {row[0][:12]}, now "
                                f"{config_hash[:12]}); resume with the same options or choose a new --out")

    def restart_rule(self, current: tuple[str, ...], legacy: tuple[str, ...]) -> tuple[str, ...]:
        """The reasons after which this folder's next segment starts at the end of the last:
        the rule it was begun with, as a resume under another rule would add videos
        overlapping the finished ones. A folder begun before the rule was recorded keeps
        ``legacy`` if one of its finished segments (or simulations) ended, with frames kept,
        for a reason only ``current`` restarts after; otherwise both rules walk its finished
        work alike, and it takes ``current``."""
        recorded = self.get_meta("restart_at_end")
        if recorded is not None:
            return tuple(json.loads(recorded))
        newer = set(current) - set(legacy)
        rule = current
        for start, result in self.db.execute("SELECT start, result FROM tasks WHERE state = 'done'"):
            r = json.loads(result)
            if r.get("reason") in newer and int(r.get("end", start)) > start:
                rule = legacy
                break
        self.set_meta("restart_at_end", json.dumps(list(rule)))
        return tuple(rule)

    def set_meta(self, key: str, value: str) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def get_meta(self, key: str) -> str | None:
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def get(self, task_id: str) -> dict | None:
        row = self.db.execute("SELECT result FROM tasks WHERE id = ? AND state = 'done'", (task_id,)).fetchone()
        return None if row is None else json.loads(row[0])

    def done(self, task_id: str, kind: str, split: str, sequence: str, subject: int, start: int, result: dict,
             data: str = "") -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO tasks VALUES (?, ?, ?, ?, ?, ?, ?, 'done', ?, ?)",
                            (task_id, kind, split, sequence, int(subject), int(start), data, json.dumps(result), time.time()))

    def forget_stale(self, split: str, sequence: str, data: str) -> int:
        """Drop what was made from an earlier version of this sequence file: it is redone."""
        with self.db:
            cur = self.db.execute("DELETE FROM tasks WHERE split = ? AND sequence = ? AND data != ?", (split, sequence, data))
        return cur.rowcount

    def segments(self) -> list[dict]:
        """Finished segments in a fixed order (split, sequence, subject, start)."""
        rows = self.db.execute("SELECT result FROM tasks WHERE kind = 'segment' AND state = 'done' "
                               "ORDER BY split, sequence, subject, start").fetchall()
        return [json.loads(r[0]) for r in rows]

    def close(self) -> None:
        self.db.close()
