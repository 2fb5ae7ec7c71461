"""The test corpus (tests/corpus.py): the loader refuses what it should, the rest loads as
described, and every generator is deterministic."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import corpus  # noqa: E402  (tests/corpus.py)

from scanrig.errors import ScanError  # noqa: E402
from scanrig.io.mesh import load_mesh  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    return corpus.make_corpus(tmp_path_factory.mktemp("corpus"))


def test_the_corpus_lists_agree():
    assert set(corpus.BAD_INPUTS) | set(corpus.GOOD_INPUTS) == set(corpus.GENERATORS)
    assert not set(corpus.LOADER_REFUSES) & set(corpus.BODY_CHECK_REFUSES)


@pytest.mark.parametrize("name", sorted(corpus.LOADER_REFUSES))
def test_loader_refuses(files, name):
    with pytest.raises(ScanError, match=corpus.LOADER_REFUSES[name]) as caught:
        load_mesh(files[name])
    assert "\n" not in str(caught.value)


def _height(vertices: np.ndarray) -> float:
    return float(np.ptp(vertices[:, 2]))


@pytest.mark.parametrize("name", sorted(corpus.BODY_CHECK_REFUSES) + list(corpus.GOOD_INPUTS))
def test_loads(files, name):
    vertices, faces = load_mesh(files[name])
    assert len(vertices) >= 4 and len(faces) >= 2


def test_geometric_files_are_what_they_say(files):
    body, body_faces = corpus.body_scan()[:2]
    v, f = load_mesh(files["sphere.ply"])
    assert len(f) == 20480 and _height(v) == pytest.approx(1700, rel=1e-6)
    v, f = load_mesh(files["table.ply"])
    assert _height(v) == pytest.approx(750) and v[:, 2].min() == 0
    v, f = load_mesh(files["two_bodies.ply"])
    assert len(v) == 2 * len(body) and len(f) == 2 * len(body_faces)
    v, f = load_mesh(files["one_arm.ply"])
    assert len(v) < 0.95 * len(body)
    assert v[:, 0].max() < 0.7 * body[:, 0].max()          # the +X (left) arm is gone
    assert v[:, 0].min() == body[:, 0].min()                # the right one is not
    v, f = load_mesh(files["kilometres.ply"])
    assert _height(v) == pytest.approx(_height(body) * 1e-6)


def test_repairable_files(files):
    body, body_faces = corpus.body_scan()[:2]
    v, f = load_mesh(files["duplicate_faces.ply"])
    np.testing.assert_array_equal(f[:len(body_faces)], f[len(body_faces):2 * len(body_faces)])
    degenerate = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    assert degenerate.sum() == 200
    v, f = load_mesh(files["flipped.ply"])
    np.testing.assert_array_equal(f, body_faces[:, ::-1])


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)


def test_mannequin_is_a_closed_standing_body(files):
    v, f = load_mesh(files["mannequin.ply"])
    assert 1650 < _height(v) < 1800 and v[:, 2].min() == 0          # mm, Z up, on the floor
    edges = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert (uses == 2).all()                                         # closed, manifold
    assert _signed_volume(v, f) > 0                                  # outward winding
    # arms hang clear of the torso at waist height: three separate bands of the slice
    band = v[np.abs(v[:, 2] - 1100) < 5, 0]
    gaps = np.diff(np.sort(band))
    assert (gaps > 40).sum() == 2
    assert np.ptp(v[:, 0]) > 900                                     # arms out 25 degrees


@pytest.mark.parametrize("name", sorted(corpus.GENERATORS))
def test_generators_are_deterministic(tmp_path, name):
    runs = []
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        runs.append(corpus.GENERATORS[name](tmp_path / sub).read_bytes())
    assert runs[0] == runs[1]
