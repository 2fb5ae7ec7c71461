"""scanrig.meshio: readers, writers, bad input, the shared scans."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from scanrig.errors import ScanError, ScanFileNotFound
from scanrig.meshio import load_mesh, write_obj, write_off, write_ply, write_stl

SCANS = Path(__file__).resolve().parents[3] / "shared" / "scans"
needs_scans = pytest.mark.skipif(not SCANS.is_dir(),
                                 reason=f"the shared reference scans are absent ({SCANS})")


def octahedron() -> tuple[np.ndarray, np.ndarray]:
    """6 vertices, 8 triangles, outward winding; coordinates exact in float32."""
    vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                        dtype=np.float64) * 0.5
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                      [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], dtype=np.int64)
    return vertices, faces


@pytest.mark.parametrize("writer, suffix, kwargs", [
    (write_ply, ".ply", {}), (write_ply, ".ply", {"binary": False}),
    (write_ply, ".ply", {"double": True}), (write_obj, ".obj", {}), (write_off, ".off", {}),
])
def test_round_trip_is_exact(tmp_path, writer, suffix, kwargs):
    vertices, faces = octahedron()
    path = tmp_path / f"mesh{suffix}"
    writer(path, vertices, faces, **kwargs)
    v, f = load_mesh(path)
    assert v.dtype == np.float64 and f.dtype == np.int64
    np.testing.assert_array_equal(v, vertices)
    np.testing.assert_array_equal(f, faces)


@pytest.mark.parametrize("binary", [True, False])
def test_stl_round_trip_welds_corners(tmp_path, binary):
    vertices, faces = octahedron()
    write_stl(tmp_path / "mesh.stl", vertices, faces, binary=binary)
    v, f = load_mesh(tmp_path / "mesh.stl")
    assert len(v) == 6 and len(f) == 8
    np.testing.assert_array_equal(v[f], vertices[faces])


def test_missing_file(tmp_path):
    with pytest.raises(ScanFileNotFound, match="not found"):
        load_mesh(tmp_path / "nope.ply")


@needs_scans
def test_shared_scans_load_with_their_header_counts():
    for ply in sorted(SCANS.glob("*.ply")):
        truth = json.loads(ply.with_suffix(".truth.json").read_text())
        v, f = load_mesh(ply)
        assert v.shape == (truth["n_vertices"], 3), ply.name
        assert f.shape == (truth["n_faces"], 3), ply.name
