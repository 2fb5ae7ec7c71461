"""Shared test fixtures: the bundled sample scan and the reference scans in ../shared."""
from __future__ import annotations

from pathlib import Path

import pytest
from helpers import REQUIRE_SHARED, SAMPLE, SHARED_SCANS, skip_without_shared


def pytest_sessionstart(session):
    """In CI (SCANRIG_REQUIRE_SHARED set) a missing ../shared stops the run at once: the
    tests that need it would otherwise be skipped, some of them at collection."""
    if REQUIRE_SHARED and not SHARED_SCANS.is_dir():
        raise pytest.UsageError(f"SCANRIG_REQUIRE_SHARED is set but the reference scans are "
                                f"not at {SHARED_SCANS}: clone scanrig beside ../shared")


@pytest.fixture
def shared_scans_present():
    """Used by helpers.needs_shared: skip, or in CI fail, without ../shared/scans."""
    skip_without_shared()


@pytest.fixture(scope="session")
def sample_model():
    """The bundled sample's ScanModel (built once for the whole run)."""
    from scanrig.jobs import open_scan
    return open_scan(SAMPLE)


@pytest.fixture(scope="session")
def sample_rig(sample_model):
    from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
    state, _, _ = solve_rig(sample_model, landmarks_from_model(sample_model))
    return make_rig(sample_model, state)


@pytest.fixture
def sample_copy(tmp_path) -> Path:
    """A private copy of the bundled sample (outputs are written beside it)."""
    dst = tmp_path / SAMPLE.name
    dst.write_bytes(SAMPLE.read_bytes())
    return dst
