"""Shared test fixtures: the bundled sample scan and the reference scans in ../shared."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import SAMPLE


@pytest.fixture(scope="session")
def sample_model():
    """The bundled sample's ScanModel (built once for the whole run)."""
    from scanrig.pipeline import open_scan
    return open_scan(SAMPLE)


@pytest.fixture(scope="session")
def sample_rig(sample_model):
    from scanrig.pipeline import landmarks_from_model, make_rig, solve_rig
    state, _, _ = solve_rig(sample_model, landmarks_from_model(sample_model))
    return make_rig(sample_model, state)


@pytest.fixture
def sample_copy(tmp_path) -> Path:
    """A private copy of the bundled sample (outputs are written beside it)."""
    dst = tmp_path / SAMPLE.name
    dst.write_bytes(SAMPLE.read_bytes())
    return dst
