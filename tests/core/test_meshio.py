"""scanrig.io.mesh: every reader against hand-made files, writer round trips, the shared scans,
bad input, and a fuzz test that mutated files give a mesh or a ScanError and nothing else."""
from __future__ import annotations

import base64
import json
import os
import struct
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanrig.errors import ScanError, ScanFileNotFound
from scanrig.io.mesh import load_mesh, read_mesh_bytes, write_obj, write_off, write_ply, write_stl

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import corpus  # noqa: E402  (tests/corpus.py)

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


# a cube as 6 quads, and what fan triangulation makes of it
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
CUBE_QUADS = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6],
                       [3, 0, 4, 7]])


def fan(polygons: list[list[int]]) -> np.ndarray:
    return np.array([[p[0], p[j], p[j + 1]] for p in polygons for j in range(1, len(p) - 1)])


def mixed_polygons() -> list[list[int]]:
    """The cube with two quads split into triangles and one made a pentagon (a repeated
    corner): polygon sizes 3, 4 and 5 in one list."""
    polys = [list(q) for q in CUBE_QUADS]
    a, b = polys.pop(0), polys.pop(0)
    return [a[:3], [a[0], a[2], a[3]], b + [b[0]]] + polys


def load(tmp_path: Path, name: str, data: bytes | str) -> tuple[np.ndarray, np.ndarray]:
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return load_mesh(path)


# --------------------------------------------------------------------------------------------
# writers: round trips


@pytest.mark.parametrize("writer, suffix, kwargs", [
    (write_ply, ".ply", {}), (write_ply, ".ply", {"binary": False}),
    (write_ply, ".ply", {"double": True}), (write_ply, ".ply", {"double": True, "binary": False}),
    (write_obj, ".obj", {}), (write_off, ".off", {}),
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
    assert len(v) == 6 and len(f) == 8                 # welded: connectivity is back
    np.testing.assert_array_equal(v[f], vertices[faces])


def test_float64_round_trip_needs_double(tmp_path):
    vertices = octahedron()[0] + 1e-9
    faces = octahedron()[1]
    for kwargs in ({"double": True}, {"double": True, "binary": False}):
        write_ply(tmp_path / "m.ply", vertices, faces, **kwargs)
        np.testing.assert_array_equal(load_mesh(tmp_path / "m.ply")[0], vertices)
    for writer in (write_obj, write_off):
        writer(tmp_path / f"m{writer.__name__}.{writer.__name__[6:]}", vertices, faces)
        np.testing.assert_array_equal(
            load_mesh(tmp_path / f"m{writer.__name__}.{writer.__name__[6:]}")[0], vertices)
    write_ply(tmp_path / "m.ply", vertices, faces)
    np.testing.assert_array_equal(load_mesh(tmp_path / "m.ply")[0],
                                  vertices.astype(np.float32).astype(np.float64))


def test_writers_are_atomic(tmp_path, monkeypatch):
    vertices, faces = octahedron()
    path = tmp_path / "m.ply"
    write_ply(path, vertices, faces)
    before = path.read_bytes()
    with pytest.raises(ScanError, match=r"expected vertices \(n, 3\)"):
        write_ply(path, vertices[:, :2], faces)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["m.ply"]


# --------------------------------------------------------------------------------------------
# PLY


def ply_header(fmt: str, vertex_props: str, face_props: str, nv: int, nf: int,
               extra: str = "") -> bytes:
    return (f"ply\nformat {fmt} 1.0\ncomment test\nobj_info none\nelement vertex {nv}\n"
            f"{vertex_props}element face {nf}\n{face_props}{extra}end_header\n").encode()


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("count_type, index_type", [
    ("uchar", "int"), ("ushort", "uint"), ("uint", "int"), ("int", "short"), ("uint8", "uint32"),
])
def test_binary_ply_with_extra_properties_and_mixed_polygons(tmp_path, order, count_type,
                                                             index_type):
    ply_np = {"uchar": "u1", "ushort": "u2", "uint": "u4", "int": "i4", "short": "i2",
              "uint8": "u1", "uint32": "u4"}
    fmt = "binary_little_endian" if order == "<" else "binary_big_endian"
    vprops = ("property float x\nproperty float y\nproperty float z\nproperty float nx\n"
              "property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n"
              "property uchar blue\n")
    polys = mixed_polygons()
    fprops = (f"property uchar flags\nproperty list {count_type} {index_type} vertex_index\n"
              "property list uchar float texcoord\n")
    extra = "element edge 2\nproperty int vertex1\nproperty int vertex2\n"
    vrec = np.zeros(8, dtype=[("p", order + "f4", 3), ("n", order + "f4", 3), ("c", "u1", 3)])
    vrec["p"] = CUBE_V
    vrec["c"] = 200
    body = [ply_header(fmt, vprops, fprops, 8, len(polys), extra), vrec.tobytes()]
    for k, poly in enumerate(polys):
        body.append(struct.pack("B", k))
        body.append(np.array([len(poly)], order + ply_np[count_type]).tobytes())
        body.append(np.array(poly, order + ply_np[index_type]).tobytes())
        body.append(struct.pack("B", 2 * len(poly)) + np.zeros(2 * len(poly), order + "f4").tobytes())
    body.append(np.array([0, 1, 1, 2], order + "i4").tobytes())
    v, f = load(tmp_path, "cube.ply", b"".join(body))
    np.testing.assert_array_equal(v, CUBE_V)
    np.testing.assert_array_equal(f, fan(polys))


def test_ascii_ply_with_extra_elements_and_polygons(tmp_path):
    polys = mixed_polygons()
    text = ply_header("ascii", "property double x\nproperty double y\nproperty double z\n"
                      "property uchar alpha\n", "property list uchar int vertex_indices\n"
                      "property int material\n", 8, len(polys),
                      "element material 1\nproperty float shine\n").decode()
    text = ("ply\r\nformat ascii 1.0\r\nelement material 1\r\nproperty float shine\r\n"
            + text.split("\n", 2)[2].replace("\n", "\r\n")
            .replace("element material 1\r\nproperty float shine\r\n", ""))
    text += "0.5\r\n"
    text += "".join(f"{x} {y}   {z}\t255\r\n" for x, y, z in CUBE_V)
    text += "".join(f"{len(p)} {' '.join(map(str, p))} 7\r\n" for p in polys)
    v, f = load(tmp_path, "cube.ply", text)
    np.testing.assert_array_equal(v, CUBE_V)
    np.testing.assert_array_equal(f, fan(polys))


def test_ascii_ply_keeps_the_declared_precision(tmp_path):
    text = ply_header("ascii", "property float x\nproperty float y\nproperty float z\n", "", 4, 0)
    v = np.array([[0.1, 0.2, 0.3], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    body = "".join(f"{a!r} {b!r} {c!r}\n" for a, b, c in v.tolist())
    data = text.replace(b"element face 0\n", b"element face 2\n"
                        b"property list uchar int vertex_indices\n") + body.encode() + b"3 0 1 2\n3 0 2 3\n"
    vertices, _ = load(tmp_path, "p.ply", data)
    np.testing.assert_array_equal(vertices, v.astype(np.float32).astype(np.float64))


def test_large_mixed_binary_ply_is_walked_correctly(tmp_path):
    """Thousands of random triangles and quads: the lockstep walker must find every record."""
    rng = np.random.default_rng(5)
    n, m = 3000, 20000
    vertices = rng.random((n, 3))
    sizes = rng.choice([3, 4, 5], m, p=[0.6, 0.3, 0.1])
    flat = rng.integers(0, n, sizes.sum())
    chunks = [ply_header("binary_little_endian", "property double x\nproperty double y\n"
                         "property double z\n", "property list uchar int vertex_indices\n", n, m),
              vertices.astype("<f8").tobytes()]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    record = bytearray()
    for s, k in zip(starts, sizes):
        record += bytes([k]) + flat[s:s + k].astype("<i4").tobytes()
    v, f = load(tmp_path, "mixed.ply", b"".join(chunks) + bytes(record))
    np.testing.assert_array_equal(v, vertices)
    np.testing.assert_array_equal(f, fan([list(flat[s:s + k]) for s, k in zip(starts, sizes)]))
    with pytest.raises(ScanError, match="truncated"):
        read_mesh_bytes(b"".join(chunks) + bytes(record[:-3]), name="mixed.ply")


@pytest.mark.parametrize("seed", range(4))
def test_record_walkers_agree(seed):
    """The lockstep walker and the brute-force pointer doubling find the same record starts
    among garbage candidates, and both notice when the records do not fit."""
    from scanrig.io import mesh as meshio

    rng = np.random.default_rng(seed)
    sizes = rng.choice([13, 17, 21, 1, 2], 5000, p=[0.5, 0.3, 0.1, 0.05, 0.05])
    total = int(sizes.sum())
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    size_at = rng.integers(1, 60, total + 40)            # garbage at every other position
    size_at[starts] = sizes

    def walk_every(count, limit, step):
        return meshio.walk_records_exhaustively(count, limit,
                                                lambda p: np.minimum(step(p), limit + 1))

    for walk in (meshio.walk_records, walk_every):
        for limit in (total, total + int(rng.integers(1, 40))):
            found, end = walk(len(sizes), limit, lambda p: p + size_at[p])
            np.testing.assert_array_equal(found, starts)
            assert end == total
        with pytest.raises(IndexError):                  # one unit short
            walk(len(sizes), total - 1, lambda p: p + size_at[p])


# --------------------------------------------------------------------------------------------
# OBJ, STL, OFF


def test_obj_forms(tmp_path):
    text = """# a cube
mtllib cube.mtl
o cube
v 0 0 0
v 1 0 0 1.0
v 1 1 0 0.5 0.5 0.5
v 0 1 0
vt 0 0
vn 0 0 1
g bottom
usemtl skin
s off
f 1/1/1 4/1/1 3/1/1 2/1/1
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
f -4//1 -3//1 -2//1 -1//1   # negative: counted back from the last vertex so far
f 1/1 2/1 6/1 5/1
f 2 3 7 6
f\t3 4 8 7
f 4 1 5 8
l 1 2
"""
    v, f = load(tmp_path, "cube.obj", text.replace("\n", "\r\n"))
    np.testing.assert_array_equal(v, CUBE_V)
    np.testing.assert_array_equal(f, fan([list(q) for q in CUBE_QUADS]))


BAD_OBJ = [
    ("v 0 0 0\nv 1 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n", "OBJ vertex line"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 x\nf 1 2 4\n", "not a vertex index"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 0 1 2\nf 1 2 4\n", "index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 9\nf 1 2 4\n", "out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -1 -2 -9\nf 1 2 4\n", "out of range"),
    ("# nothing\nvn 0 0 1\n", "expected 'v x y z'"),
]


def test_ascii_stl_with_odd_spacing_and_binary_stl_whose_header_says_solid(tmp_path):
    vertices, faces = octahedron()
    text = "solid cube\n" + "".join(
        "  facet normal 0 0 0\n    outer loop\n" + "".join(
            f"      vertex\t{x:e} {y}  {z}\n" for x, y, z in vertices[tri])
        + "    endloop\n  endfacet\n" for tri in faces) + "endsolid cube\n"
    v, f = load(tmp_path, "a.stl", text)
    np.testing.assert_array_equal(v[f], vertices[faces])
    write_stl(tmp_path / "b.stl", vertices, faces)
    data = bytearray((tmp_path / "b.stl").read_bytes())
    data[:5] = b"solid"
    v, f = load(tmp_path, "b.stl", bytes(data))
    assert len(v) == 6
    np.testing.assert_array_equal(v[f], vertices[faces])


def test_stl_welds_negative_zero(tmp_path):
    vertices, faces = octahedron()
    corners = vertices[faces].astype("<f4")
    corners[corners == 0] = -0.0
    corners[0, 0, 1] = 0.0                        # one +0.0 among the -0.0
    data = (b"\0" * 80 + struct.pack("<I", len(faces))
            + b"".join(b"\0" * 12 + tri.tobytes() + b"\0\0" for tri in corners))
    v, f = load(tmp_path, "z.stl", data)
    assert len(v) == 6


@pytest.mark.parametrize("text", [
    "OFF\n8 7 12\n{v}{f}",
    "OFF 8 7 12\n{v}{f}",
    "# comment\nOFF\n# another\n\n8 7 0\n{v}\n{f}",
    "COFF\n8 7 0\n{vc}{fc}",
])
def test_off_forms(tmp_path, text):
    polys = mixed_polygons()
    v = "".join(f"{x} {y} {z}\n" for x, y, z in CUBE_V)
    vc = "".join(f"{x} {y} {z} 255 0 0 255\n" for x, y, z in CUBE_V)
    f = "".join(f"{len(p)} {' '.join(map(str, p))}\n" for p in polys)
    fc = "".join(f"{len(p)} {' '.join(map(str, p))} 1 0 0\n" for p in polys)
    vertices, faces = load(tmp_path, "cube.off", text.format(v=v, f=f, vc=vc, fc=fc))
    np.testing.assert_array_equal(vertices, CUBE_V)
    np.testing.assert_array_equal(faces, fan(polys))


BAD_OFF = [
    ("OFF\n8 6 0\n0 0 0\n", "truncated"),
    ("OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n4 0 1 2\n", "count does not match"),
    ("OFF\nfour two\n", "count line"),
    ("OFF BINARY\n", "count line"),
    ("nothing\n", "not an ascii 3D OFF"),
    ("OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0\n3 0 1 2\n3 0 1 3\n", "fewer than 3"),
]


# --------------------------------------------------------------------------------------------
# legacy VTK


def vtk_legacy(vertices: np.ndarray, polygons: list[list[int]], *, binary: bool, layout: str,
               point_type: str = "float") -> bytes:
    """A legacy VTK POLYDATA file: layout 'old' (n i j k) or 'new' (OFFSETS/CONNECTIVITY)."""
    version = "5.1" if layout == "new" else "4.2"
    out = [f"# vtk DataFile Version {version}\nmade by a test\n"
           f"{'BINARY' if binary else 'ASCII'}\nDATASET POLYDATA\n".encode()]

    def block(values: np.ndarray, dtype: str, per_line: int = 9) -> bytes:
        if binary:
            return np.asarray(values, dtype=">" + dtype).tobytes() + b"\n"
        flat = np.asarray(values).ravel()
        rows = [" ".join(repr(float(x)) if dtype[0] == "f" else str(int(x))
                         for x in flat[i:i + per_line]) for i in range(0, len(flat), per_line)]
        return ("\n".join(rows) + "\n").encode()

    dt = {"float": "f4", "double": "f8"}[point_type]
    out.append(f"POINTS {len(vertices)} {point_type}\n".encode())
    out.append(block(vertices, dt))
    if layout == "new":
        out.append(b"METADATA\nINFORMATION 0\n\n")
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in polygons])])
        conn = np.concatenate(polygons)
        out.append(f"VERTICES 1 0\nOFFSETS vtktypeint64\n{block([0], 'i8').decode('latin1')}"
                   f"CONNECTIVITY vtktypeint64\n".encode("latin1"))
        out.append(f"POLYGONS {len(offsets)} {len(conn)}\nOFFSETS vtktypeint64\n".encode())
        out.append(block(offsets, "i8"))
        out.append(b"CONNECTIVITY vtktypeint64\n")
        out.append(block(conn, "i8"))
    else:
        cells = np.concatenate([[len(p), *p] for p in polygons])
        out.append(b"LINES 1 3\n" + block([2, 0, 1], "i4"))
        out.append(f"POLYGONS {len(polygons)} {len(cells)}\n".encode())
        out.append(block(cells, "i4", per_line=5))
    out.append(f"POINT_DATA {len(vertices)}\nSCALARS s float 1\nLOOKUP_TABLE default\n".encode())
    out.append(block(np.zeros(len(vertices)), "f4"))
    return b"".join(out)


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("layout", ["old", "new"])
@pytest.mark.parametrize("point_type", ["float", "double"])
def test_legacy_vtk(tmp_path, binary, layout, point_type):
    polys = mixed_polygons()
    v, f = load(tmp_path, "cube.vtk", vtk_legacy(CUBE_V, polys, binary=binary, layout=layout,
                                                 point_type=point_type))
    np.testing.assert_array_equal(v, CUBE_V)
    np.testing.assert_array_equal(f, fan(polys))


def test_legacy_vtk_triangle_strips(tmp_path):
    text = ("# vtk DataFile Version 3.0\n\nASCII\nDATASET POLYDATA\nPOINTS 6 float\n"
            "0 0 0 1 0 0 0 1 0 1 1 0 0 2 0 1 2 0\nTRIANGLE_STRIPS 1 7\n6 0 1 2 3 4 5\n")
    v, f = load(tmp_path, "strip.vtk", text)
    np.testing.assert_array_equal(f, [[0, 1, 2], [1, 3, 2], [2, 3, 4], [3, 5, 4]])


BAD_LEGACY_VTK = [
    ("# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 0 float\n",
     "POLYDATA"),
    ("# vtk DataFile Version 3.0\nx\nHEX\nDATASET POLYDATA\n", "'ASCII' or 'BINARY'"),
    ("# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n0 0 0 1 0 0\n",
     "truncated"),
    ("# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 4 quad\n0 0 0 1 0 0\n",
     "data type"),
    ("# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n"
     "0 0 0 1 0 0 0 1 0 0 0 1\nPOLYGONS 2 8\n3 0 1 2\n9 0 1 3\n", "malformed VTK POLYGONS"),
]


# --------------------------------------------------------------------------------------------
# VTP


def vtp(vertices: np.ndarray, polygons: list[list[int]], *, mode: str, header: str = "UInt32",
        compress: bool = False, together: bool = False) -> bytes:
    """A VTK XML PolyData file: mode 'ascii', 'binary' (inline base64) or 'appended' (raw)."""
    htype = {"UInt32": "<u4", "UInt64": "<u8"}[header]
    offsets = np.cumsum([len(p) for p in polygons])
    arrays = [("Points", "Float64", np.asarray(vertices, "<f8"), 'NumberOfComponents="3"'),
              ("connectivity", "Int64", np.concatenate(polygons).astype("<i8"), ""),
              ("offsets", "Int64", offsets.astype("<i8"), "")]

    def encode(raw: bytes) -> bytes:
        if compress:
            blocks = [raw[i:i + 32] for i in range(0, len(raw), 32)] or [b""]
            packed = [zlib.compress(b) for b in blocks]
            head = np.array([len(blocks), 32, len(blocks[-1])] + [len(p) for p in packed], htype)
            return head.tobytes(), b"".join(packed)
        return np.array([len(raw)], htype).tobytes(), raw

    appended = b""
    xml = {}
    for name, vtype, values, extra in arrays:
        if mode == "ascii":
            body = " ".join(map(str, values.ravel().tolist()))
            xml[name] = f'<DataArray type="{vtype}" Name="{name}" {extra} format="ascii">{body}</DataArray>'
            continue
        head, data = encode(values.tobytes())
        if mode == "binary":
            text = (base64.b64encode(head + data) if together and not compress
                    else base64.b64encode(head) + base64.b64encode(data)).decode()
            xml[name] = f'<DataArray type="{vtype}" Name="{name}" {extra} format="binary">\n{text}\n</DataArray>'
        else:
            xml[name] = (f'<DataArray type="{vtype}" Name="{name}" {extra} format="appended" '
                         f'offset="{len(appended)}"/>')
            appended += head + data
    compressor = ' compressor="vtkZLibDataCompressor"' if compress else ""
    doc = (f'<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" '
           f'byte_order="LittleEndian" header_type="{header}"{compressor}>\n<PolyData>\n'
           f'<Piece NumberOfPoints="{len(vertices)}" NumberOfVerts="0" NumberOfLines="0" '
           f'NumberOfStrips="0" NumberOfPolys="{len(polygons)}">\n'
           f'<PointData><DataArray type="Float32" Name="s" format="ascii">'
           f'{" 0" * len(vertices)}</DataArray></PointData>\n'
           f'<Points>{xml["Points"]}</Points>\n'
           f'<Polys>{xml["connectivity"]}{xml["offsets"]}</Polys>\n</Piece>\n</PolyData>\n')
    if mode == "appended":
        return doc.encode() + b'<AppendedData encoding="raw">\n_' + appended + b"\n</AppendedData>\n</VTKFile>\n"
    return (doc + "</VTKFile>\n").encode()


@pytest.mark.parametrize("mode, header, compress, together", [
    ("ascii", "UInt32", False, False),
    ("binary", "UInt32", False, False), ("binary", "UInt32", False, True),
    ("binary", "UInt64", False, False), ("binary", "UInt64", False, True),
    ("binary", "UInt32", True, False), ("binary", "UInt64", True, False),
    ("appended", "UInt32", False, False), ("appended", "UInt64", True, False),
])
def test_vtp(tmp_path, mode, header, compress, together):
    polys = mixed_polygons()
    data = vtp(CUBE_V, polys, mode=mode, header=header, compress=compress, together=together)
    v, f = load(tmp_path, "cube.vtp", data)
    np.testing.assert_array_equal(v, CUBE_V)
    np.testing.assert_array_equal(f, fan(polys))


def test_vtp_not_polydata(tmp_path):
    with pytest.raises(ScanError, match="PolyData"):
        load(tmp_path, "grid.vtp", '<?xml version="1.0"?><VTKFile type="UnstructuredGrid"/>')


def test_vtk_library_files(tmp_path):
    """Files written by VTK itself, every XML mode and both legacy versions."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray

    vertices, faces = octahedron()
    points = vtk.vtkPoints()
    points.SetData(numpy_to_vtk(vertices * 3.25 + 0.125, deep=True))
    cells = vtk.vtkCellArray()
    cells.SetCells(len(faces), numpy_to_vtkIdTypeArray(
        np.column_stack([np.full(len(faces), 3), faces]).ravel().astype(np.int64), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    poly.SetPolys(cells)
    written = []
    for mode in ("Ascii", "Binary", "Appended"):
        for header in ("UInt32", "UInt64"):
            for zlib_on in (False, True):
                for encode in ((False, True) if mode == "Appended" else (True,)):
                    path = tmp_path / f"{mode}{header}{zlib_on}{encode}.vtp"
                    writer = vtk.vtkXMLPolyDataWriter()
                    writer.SetFileName(str(path))
                    writer.SetInputData(poly)
                    getattr(writer, f"SetDataModeTo{mode}")()
                    getattr(writer, f"SetHeaderTypeTo{header}")()
                    (writer.SetCompressorTypeToZLib if zlib_on else writer.SetCompressorTypeToNone)()
                    writer.SetEncodeAppendedData(encode)
                    writer.Write()
                    written.append(path)
    for binary in (False, True):
        for version in (42, 51):
            path = tmp_path / f"legacy{binary}{version}.vtk"
            writer = vtk.vtkPolyDataWriter()
            writer.SetFileName(str(path))
            writer.SetInputData(poly)
            (writer.SetFileTypeToBinary if binary else writer.SetFileTypeToASCII)()
            writer.SetFileVersion(version)
            writer.Write()
            written.append(path)
    for path in written:
        v, f = load_mesh(path)
        np.testing.assert_array_equal(v, vertices * 3.25 + 0.125, err_msg=path.name)
        np.testing.assert_array_equal(f, faces, err_msg=path.name)


@pytest.mark.parametrize("name, text, match",
                         [("bad.obj", *case) for case in BAD_OBJ]
                         + [("bad.off", *case) for case in BAD_OFF]
                         + [("bad.vtk", *case) for case in BAD_LEGACY_VTK])
def test_bad_text_files(tmp_path, name, text, match):
    with pytest.raises(ScanError, match=match):
        load(tmp_path, name, text)


# --------------------------------------------------------------------------------------------
# the shared scans


@needs_scans
def test_shared_scans_load_with_their_header_counts():
    for ply in sorted(SCANS.glob("*.ply")):
        truth = json.loads(ply.with_suffix(".truth.json").read_text())
        head = ply.read_bytes()[:400].decode("ascii", "replace")
        v, f = load_mesh(ply)
        assert f"element vertex {len(v)}\n" in head and f"element face {len(f)}\n" in head
        assert v.shape == (truth["n_vertices"], 3), ply.name
        assert f.shape == (truth["n_faces"], 3), ply.name
        assert len(np.load(ply.with_suffix(".labels.npy"))) == len(v)


@needs_scans
def test_dense_scan_uses_the_fast_path(tmp_path, monkeypatch):
    """An all-triangle binary PLY is read in one pass over uniform records, never record by
    record (the load time itself is in the benchmark below and in ``scanrig bench``)."""
    import scanrig.io.mesh as meshio
    walks = []

    def counted_walk(*args, **kwargs):
        walks.append(args[0])
        return walk(*args, **kwargs)
    walk = meshio.walk_records
    monkeypatch.setattr(meshio, "walk_records", counted_walk)
    v, f = load_mesh(SCANS / "adult_male_dense.ply")
    assert len(f) == 394276 and walks == []
    # the same reader on polygons of mixed sizes has to walk, so the counter does count
    polys = mixed_polygons()
    body = [ply_header("binary_little_endian", "property float x\nproperty float y\n"
                       "property float z\n", "property list uchar int vertex_indices\n",
                       8, len(polys)), CUBE_V.astype("<f4").tobytes()]
    body += [np.array([len(q)], "u1").tobytes() + np.array(q, "<i4").tobytes() for q in polys]
    v, f = load(tmp_path, "mixed.ply", b"".join(body))
    np.testing.assert_array_equal(f, fan(polys))
    assert walks == [len(polys)]


def _seconds(call) -> float:
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


@needs_scans
@pytest.mark.skipif(not os.environ.get("SCANRIG_BENCH"), reason="benchmark: set SCANRIG_BENCH=1")
def test_benchmark_every_loader_on_the_dense_scan(tmp_path):
    """SCANRIG_BENCH=1 pytest -s -k benchmark: time each reader on the 394K-triangle scan."""
    vertices, faces = load_mesh(SCANS / "adult_male_dense.ply")
    pv = pytest.importorskip("pyvista")
    mesh = pv.PolyData(vertices, np.column_stack([np.full(len(faces), 3), faces]).ravel())
    files = {
        "PLY binary (shared file)": SCANS / "adult_male_dense.ply",
        "PLY ascii": (write_ply, {"binary": False}, ".ply"),
        "OBJ": (write_obj, {}, ".obj"),
        "OFF": (write_off, {}, ".off"),
        "STL binary": (write_stl, {}, ".stl"),
        "STL ascii": (write_stl, {"binary": False}, ".stl"),
    }
    lines = []
    for label, spec in files.items():
        if isinstance(spec, tuple):
            writer, kwargs, suffix = spec
            path = tmp_path / f"{label.replace(' ', '_')}{suffix}"
            writer(path, vertices, faces, **kwargs)
        else:
            path = spec
        lines.append((label, path))
    for binary in (True, False):
        path = tmp_path / f"dense_{binary}.vtk"
        mesh.save(path, binary=binary)
        lines.append((f"legacy VTK {'binary' if binary else 'ascii'} (VTK 5 layout)", path))
    for binary in (True, False):
        path = tmp_path / f"dense_{binary}.vtp"
        mesh.save(path, binary=binary)
        lines.append((f"VTP {'binary zlib' if binary else 'ascii'}", path))
    print()
    for label, path in lines:
        best = min(_seconds(lambda: load_mesh(path)) for _ in range(3))
        v, f = load_mesh(path)
        assert len(f) == len(faces), label
        print(f"{label:40s} {best * 1000:8.1f} ms  ({path.stat().st_size / 1e6:.1f} MB)")


# --------------------------------------------------------------------------------------------
# bad input


def test_missing_file(tmp_path):
    with pytest.raises(ScanFileNotFound, match="not found"):
        load_mesh(tmp_path / "nope.ply")


def test_directory(tmp_path):
    with pytest.raises(ScanError, match="got a directory"):
        load_mesh(tmp_path)


@pytest.mark.parametrize("name", sorted(corpus.LOADER_REFUSES))
def test_corpus_files_the_loader_refuses(tmp_path, name):
    path = corpus.GENERATORS[name](tmp_path)
    with pytest.raises(ScanError, match=corpus.LOADER_REFUSES[name]):
        load_mesh(path)


@pytest.mark.parametrize("make, match", [
    (lambda v, f: (v, f[:0]), r"no faces: got a point cloud of 6 points; mesh it first"),
    (lambda v, f: (v[:3], f[:1]), "too small"),
    (lambda v, f: (v, f + 1), r"face indices out of range: expected 0\.\.5"),
    (lambda v, f: (np.where(np.arange(6)[:, None] == 2, np.nan, v), f), r"1 of 6 vertices"),
])
def test_unusable_meshes(tmp_path, make, match):
    vertices, faces = make(*octahedron())
    write_ply(tmp_path / "m.ply", vertices, faces, double=True)
    with pytest.raises(ScanError, match=match):
        load_mesh(tmp_path / "m.ply")


@pytest.mark.parametrize("data, match", [
    (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n", "end_header"),
    (b"ply\nformat binary_middle_endian 1.0\nend_header\n", "binary_little_endian"),
    (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty quad x\nend_header\n",
     "expected 'property TYPE NAME'"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
     b"end_header\n1 2\n", "x, y, z"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
     b"property float z\nend_header\n1 2 oops\n", "not a number"),
    (b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
     b"end_header\n3 0 1 2\n", "no 'element vertex'"),
    (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
     b"property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
     b"end_header\n0 0 0 1 0 0 0 1 0 0 0 1\n3 0 1 2\n3 0 1\n", "truncated"),
    (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
     b"property float z\nelement face 2\nproperty list float int vertex_indices\n"
     b"end_header\n", "integer type"),
    (b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
     b"property float z\nelement face 2\nproperty list uchar float vertex_indices\n"
     b"end_header\n0 0 0 1 0 0 0 1 0 0 0 1\n3 0 1 2.5\n3 0 1 3\n", "whole numbers"),
    (b"ply\nformat ascii 1.0\nbogus line\nend_header\n", "unknown keyword"),
])
def test_bad_ply(data, match):
    with pytest.raises(ScanError, match=match):
        read_mesh_bytes(data, name="bad.ply")


def test_unknown_format_names_the_supported_ones(tmp_path):
    with pytest.raises(ScanError, match=r"unknown scan format.*PLY.*OBJ.*STL.*OFF.*VTK.*VTP"):
        load(tmp_path, "scan.dae", "<COLLADA/>")


def test_errors_are_one_line(tmp_path):
    for name in corpus.LOADER_REFUSES:
        try:
            load_mesh(corpus.GENERATORS[name](tmp_path))
        except ScanError as error:
            assert "\n" not in str(error) and len(str(error)) < 400, name


def test_progress_is_reported(tmp_path):
    write_ply(tmp_path / "m.ply", *octahedron())
    seen: list[float] = []
    load_mesh(tmp_path / "m.ply", progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


# --------------------------------------------------------------------------------------------
# fuzz: a mutated file is a mesh or a ScanError, never another exception


def _seed_files() -> dict[str, bytes]:
    vertices, faces = octahedron()
    polys = mixed_polygons()
    out = {}
    for name, writer, kwargs in (("b.ply", write_ply, {}), ("a.ply", write_ply, {"binary": False}),
                                 ("m.obj", write_obj, {}), ("m.off", write_off, {}),
                                 ("b.stl", write_stl, {}), ("a.stl", write_stl, {"binary": False})):
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            writer(Path(tmp) / name, vertices, faces, **kwargs)
            out[name] = (Path(tmp) / name).read_bytes()
    out["mixed.vtk"] = vtk_legacy(CUBE_V, polys, binary=True, layout="old")
    out["new.vtk"] = vtk_legacy(CUBE_V, polys, binary=False, layout="new")
    out["z.vtp"] = vtp(CUBE_V, polys, mode="binary", compress=True)
    out["r.vtp"] = vtp(CUBE_V, polys, mode="appended", header="UInt64")
    return out


SEEDS = _seed_files()

mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 1 << 20), st.integers(1, 255)),
    st.tuples(st.just("cut"), st.integers(0, 1 << 20), st.just(0)),
    st.tuples(st.just("insert"), st.integers(0, 1 << 20), st.binary(min_size=1, max_size=12)),
    st.tuples(st.just("digit"), st.integers(0, 1 << 20), st.sampled_from(b"0123456789-.e ")),
)


def mutate(data: bytes, edits) -> bytes:
    out = bytearray(data)
    for kind, at, arg in edits:
        if not out:
            break
        at %= len(out)
        if kind == "flip":
            out[at] ^= arg
        elif kind == "cut":
            del out[at:]
        elif kind == "insert":
            out[at:at] = arg
        else:
            out[at] = arg
    return bytes(out)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(SEEDS)), edits=st.lists(mutation, min_size=1, max_size=4))
def test_fuzz_mutated_files_give_a_mesh_or_a_scan_error(name, edits):
    data = mutate(SEEDS[name], edits)
    try:
        vertices, faces = read_mesh_bytes(data, name=name)
    except ScanError as error:
        assert "\n" not in str(error)
        return
    assert vertices.dtype == np.float64 and vertices.ndim == 2 and vertices.shape[1] == 3
    assert faces.dtype == np.int64 and faces.ndim == 2 and faces.shape[1] == 3
    assert len(vertices) >= 4 and len(faces) >= 2
    assert faces.min() >= 0 and faces.max() < len(vertices)
    assert np.isfinite(vertices).all()
