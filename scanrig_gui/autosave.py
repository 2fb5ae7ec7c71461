"""Autosave of the manual edits, so a crashed or killed window can offer them back.

One JSON file per scan under QStandardPaths' AppDataLocation, keyed by the scan's path and
its SHA-256: ``{"scan": path, "sha256": ..., "edits": session.edits()}``, written atomically.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from PySide6.QtCore import QStandardPaths

from scanrig.io.atomic import atomic_write_text


def autosave_dir() -> Path:
    base = QStandardPaths.writableLocation(QStandardPaths.AppDataLocation)
    return Path(base or Path.home() / ".scanrig") / "autosave"


def _scan_sha(session) -> str:
    """The scan's SHA-256: the session's own (there with or without a rig), else the file's."""
    sha = (getattr(getattr(session, "model", None), "sha256", "")
           or getattr(session.rig, "source_sha256", ""))
    if sha:
        return sha
    h = hashlib.sha256()
    with open(session.scan_path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class Autosave:
    """Where and how the edits of one session are autosaved."""

    def __init__(self, session, directory: Path | None = None) -> None:
        self.scan = Path(session.scan_path).resolve()
        self.sha = _scan_sha(session)
        key = hashlib.sha256(f"{self.scan}\n{self.sha}".encode()).hexdigest()[:20]
        self.path = (directory or autosave_dir()) / f"{self.scan.stem}-{key}.json"

    def write(self, edits: dict) -> None:
        atomic_write_text(self.path, json.dumps(
            {"scan": str(self.scan), "sha256": self.sha, "edits": edits}, indent=1))

    def read(self) -> dict | None:
        """The autosaved edits, or None when there are none (or the file is unreadable)."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(data, dict) or data.get("sha256") != self.sha:
            return None
        edits = data.get("edits")
        return edits if isinstance(edits, dict) and edits else None

    def discard(self) -> None:
        self.path.unlink(missing_ok=True)
