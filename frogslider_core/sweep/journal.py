"""The resume journal of a sweep: DIR/<name>.points.jsonl, one line per finished point.

A line is {"key": ..., "row": {metric: value, ..., "error": ...}}, appended and flushed as each
point's result arrives, so a sweep killed at any moment keeps every point finished before. The
key is a hash of everything the point's result depends on (the scene table, [set], the window,
the metrics, the point's values, core or which FMU, the package version): a resumed sweep reuses
exactly the points whose key it finds, also after the design grew or changed. JSON keeps floats
exact (repr), so a resumed sweep writes the same CSV as an uninterrupted one.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path


def point_key(spec: dict, point: dict) -> str:
    from .. import __version__
    blob = json.dumps({"spec": spec, "point": point, "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


class Journal:
    """Finished points by key; ``add`` appends one. ``resume=False`` starts it empty."""

    def __init__(self, path, resume: bool):
        self.path = Path(path)
        self.rows: dict[str, dict] = {}
        if resume and self.path.is_file():
            for line in self.path.read_text().splitlines():
                try:
                    entry = json.loads(line)
                    self.rows[entry["key"]] = entry["row"]
                except (ValueError, KeyError, TypeError):
                    continue  # the line a kill cut short
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # rewritten clean (without a cut line), then appended to
        with self.path.open("w") as fh:
            for key, row in self.rows.items():
                fh.write(json.dumps({"key": key, "row": row}) + "\n")
        self._fh = self.path.open("a")

    def add(self, key: str, row: dict) -> None:
        self.rows[key] = row
        self._fh.write(json.dumps({"key": key, "row": row}) + "\n")
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()
