"""Procedural meshes and paths shared by the tests (imported as ``helpers``)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SHARED_SCANS = SHARED / "scans"
SAMPLE = ROOT / "resources" / "sample_person.ply"

#: set (to anything but 0) in CI: a test that needs ../shared fails instead of skipping
REQUIRE_SHARED = os.environ.get("SCANRIG_REQUIRE_SHARED", "0") not in ("", "0")


def skip_without_shared(path: Path = SHARED_SCANS) -> None:
    """Skip the calling test when ``path`` (in ../shared) is missing; with
    SCANRIG_REQUIRE_SHARED set, as in CI, fail it instead."""
    if path.exists():
        return
    reason = f"the reference data is not here ({path}): clone beside ../shared to run"
    if REQUIRE_SHARED:
        pytest.fail(f"{reason}; SCANRIG_REQUIRE_SHARED is set, so this fails", pytrace=False)
    pytest.skip(reason)


#: marks a test that needs ../shared/scans (the fixture calls skip_without_shared)
needs_shared = pytest.mark.usefixtures("shared_scans_present")


def shared_scan_paths() -> list[Path]:
    return sorted(SHARED_SCANS.glob("*.ply")) if SHARED_SCANS.is_dir() else []


def truth_for(scan: Path) -> dict:
    return json.loads(scan.with_name(scan.stem + ".truth.json").read_text())


def open_session_copy(tmp_path_factory, scan: Path):
    """A RigSession on a copy of ``scan`` in a fresh temporary folder (its autosaves and
    outputs land there, not beside the original)."""
    from scanrig.session import RigSession
    p = tmp_path_factory.mktemp("scan") / scan.name
    p.write_bytes(scan.read_bytes())
    return RigSession.open(p)


def undo_all_after(session):
    """Yield ``session``, then undo every edit made on it (a fixture's body)."""
    yield session
    while session.can_undo:
        session.undo()


def cylinder(radius: float, y0: float, y1: float, *, center=(0.0, 0.0), n_around: int = 32,
             n_along: int = 40, capped: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangulated cylinder along +Y (metres)."""
    t = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    ys = np.linspace(y0, y1, n_along)
    ring = np.stack([center[0] + radius * np.cos(t), np.zeros_like(t),
                     center[1] + radius * np.sin(t)], 1)
    V = np.concatenate([ring + [0, y, 0] for y in ys])
    F = []
    for k in range(n_along - 1):
        a = k * n_around + np.arange(n_around)
        b = k * n_around + (np.arange(n_around) + 1) % n_around
        F += [np.stack([a, b, a + n_around], 1), np.stack([b, b + n_around, a + n_around], 1)]
    F = np.concatenate(F)
    if capped:
        c0, c1 = len(V), len(V) + 1
        V = np.concatenate([V, [[center[0], y0, center[1]], [center[0], y1, center[1]]]])
        a = np.arange(n_around)
        b = (a + 1) % n_around
        top = (n_along - 1) * n_around
        F = np.concatenate([F, np.stack([b, a, np.full(n_around, c0)], 1),
                            np.stack([top + a, top + b, np.full(n_around, c1)], 1)])
    return V, F.astype(np.int64)
