"""A corpus of scan files for tests: inputs scanrig must refuse, and inputs it must accept.

Every generator writes one file into a given directory and returns its path; all are
deterministic (fixed seeds, no clocks) and take well under 2 s. ``make_corpus(directory)``
writes them all. The files that need a real body scan read the shared reference scan
``../shared/scans/adult_male.ply`` (millimetres, Z up, subject facing -Y, subject's left +X),
else the project's bundled sample ``resources/*.ply``, else the procedural mannequin below.

What each file is, and who refuses it (the regex its one-line error must match):

- ``LOADER_REFUSES``: ``scanrig.io.mesh.load_mesh`` itself raises ScanError.
- ``BODY_CHECK_REFUSES``: loads as a mesh, but is not one standing person; the body checks
  after loading must refuse it (the regexes are the keywords the message should carry).
- ``BAD_INPUTS``: both together, ``{file name: regex}``, for CLI tests to loop over.
- ``GOOD_INPUTS``: files the whole pipeline should accept (after its own clean-up).

Use from a test: ``paths = make_corpus(tmp_path)`` then ``paths["cloud.ply"]``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np

from scanrig.io.mesh import load_mesh, write_ply

ROOT = Path(__file__).resolve().parents[1]
SHARED_SCANS = ROOT.parent / "shared" / "scans"
BODY_SCAN = SHARED_SCANS / "adult_male.ply"

LOADER_REFUSES: dict[str, str] = {
    "empty.ply": r"empty",
    "truncated.ply": r"truncated",
    "random.ply": r"not a PLY file",
    "scan.xyz": r"unknown scan format.*supported",
    "cloud.ply": r"no faces.*point cloud of \d+ points",
    "nan.ply": r"\d+ of \d+ vertices with NaN or infinite",
    "inf.ply": r"\d+ of \d+ vertices with NaN or infinite",
    "triangle.ply": r"too small",
}
BODY_CHECK_REFUSES: dict[str, str] = {
    "sphere.ply": r"(?i)person|body|human|limb",
    "table.ply": r"(?i)person|body|human|limb",
    "two_bodies.ply": r"(?i)two|more than one|several|bodies|people|persons",
    "one_arm.ply": r"(?i)arm",
    "kilometres.ply": r"(?i)unit|scale|tall|height|km|kilomet",
}
BAD_INPUTS: dict[str, str] = {**LOADER_REFUSES, **BODY_CHECK_REFUSES}
GOOD_INPUTS: tuple[str, ...] = ("mannequin.ply", "duplicate_faces.ply", "flipped.ply")


# --------------------------------------------------------------------------------------------
# the body scan the derived files start from


def body_scan() -> tuple[np.ndarray, np.ndarray, np.ndarray | None, list[str] | None]:
    """(vertices (n,3) float64 mm Z up, faces (m,3) int64, labels (n,) int8 | None, regions).

    The shared adult_male scan with its labels when ../shared is present; else the first
    bundled ``resources/*.ply`` (no labels); else the procedural mannequin (no labels).
    """
    if BODY_SCAN.is_file():
        vertices, faces = load_mesh(BODY_SCAN)
        labels_path = BODY_SCAN.with_suffix(".labels.npy")
        truth_path = BODY_SCAN.with_suffix(".truth.json")
        if labels_path.is_file() and truth_path.is_file():
            regions = json.loads(truth_path.read_text())["regions"]
            return vertices, faces, np.load(labels_path), regions
        return vertices, faces, None, None
    bundled = sorted((ROOT / "resources").glob("*.ply"))
    if bundled:
        vertices, faces = load_mesh(bundled[0])
        labels_path = bundled[0].with_suffix(".labels.npy")
        truth_path = bundled[0].with_suffix(".truth.json")
        if labels_path.is_file() and truth_path.is_file():
            regions = json.loads(truth_path.read_text())["regions"]
            return vertices, faces, np.load(labels_path), regions
        return vertices, faces, None, None
    vertices, faces = mannequin_mesh()
    return vertices, faces, None, None


def _body_bytes() -> bytes:
    if BODY_SCAN.is_file():
        return BODY_SCAN.read_bytes()
    bundled = sorted((ROOT / "resources").glob("*.ply"))
    if bundled:
        return bundled[0].read_bytes()
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mannequin.ply"
        write_ply(path, *mannequin_mesh())
        return path.read_bytes()


# --------------------------------------------------------------------------------------------
# inputs the loader refuses


def make_empty(directory: Path) -> Path:
    """``empty.ply``: a file of 0 bytes."""
    path = Path(directory) / "empty.ply"
    path.write_bytes(b"")
    return path


def make_truncated(directory: Path) -> Path:
    """``truncated.ply``: the body scan's PLY file cut in half (header intact, data short)."""
    data = _body_bytes()
    path = Path(directory) / "truncated.ply"
    path.write_bytes(data[:len(data) // 2])
    return path


def make_random(directory: Path) -> Path:
    """``random.ply``: 64 KiB of random bytes (seed 7) under a .ply name."""
    path = Path(directory) / "random.ply"
    path.write_bytes(np.random.default_rng(7).bytes(1 << 16))
    return path


def make_wrong_extension(directory: Path) -> Path:
    """``scan.xyz``: an ascii XYZ point list, a format scanrig does not read."""
    points = body_scan()[0][::50]
    path = Path(directory) / "scan.xyz"
    path.write_text("".join(f"{x:.3f} {y:.3f} {z:.3f}\n" for x, y, z in points))
    return path


def make_cloud(directory: Path) -> Path:
    """``cloud.ply``: the body scan's vertices with no faces (a point cloud)."""
    path = Path(directory) / "cloud.ply"
    write_ply(path, body_scan()[0], np.zeros((0, 3), dtype=np.int64))
    return path


def make_nan(directory: Path) -> Path:
    """``nan.ply``: the body scan with 17 vertices' coordinates set to NaN."""
    vertices, faces = body_scan()[:2]
    vertices = vertices.copy()
    pick = np.random.default_rng(11).choice(len(vertices), 17, replace=False)
    vertices[pick, np.arange(17) % 3] = np.nan
    path = Path(directory) / "nan.ply"
    write_ply(path, vertices, faces)
    return path


def make_inf(directory: Path) -> Path:
    """``inf.ply``: the body scan with 5 vertices' coordinates set to +/- infinity."""
    vertices, faces = body_scan()[:2]
    vertices = vertices.copy()
    pick = np.random.default_rng(13).choice(len(vertices), 5, replace=False)
    vertices[pick, 2] = np.array([1, -1, 1, -1, 1]) * np.inf
    path = Path(directory) / "inf.ply"
    write_ply(path, vertices, faces)
    return path


def make_triangle(directory: Path) -> Path:
    """``triangle.ply``: one triangle (3 vertices, 1 face)."""
    path = Path(directory) / "triangle.ply"
    write_ply(path, np.array([[0.0, 0, 0], [100, 0, 0], [0, 0, 100]]), np.array([[0, 1, 2]]))
    return path


# --------------------------------------------------------------------------------------------
# meshes that load but are not one standing person


def make_sphere(directory: Path) -> Path:
    """``sphere.ply``: a closed ellipsoid 1700 mm tall (500 x 300 mm across), 20480 triangles,
    Z up, resting on z = 0: as tall as a person, with no limbs."""
    vertices, faces = icosphere(5)
    vertices = vertices * np.array([250.0, 150.0, 850.0]) + np.array([0.0, 0.0, 850.0])
    path = Path(directory) / "sphere.ply"
    write_ply(path, vertices, faces)
    return path


def make_table(directory: Path) -> Path:
    """``table.ply``: a table in millimetres, Z up, 750 mm tall: a 1200 x 800 x 40 mm top on
    four 50 x 50 mm legs (five closed boxes, faces gridded every ~50 mm)."""
    parts = [box((-600, -400, 710), (600, 400, 750))]
    for x in (-575, 525):
        for y in (-375, 325):
            parts.append(box((x, y, 0), (x + 50, y + 50, 710)))
    path = Path(directory) / "table.ply"
    write_ply(path, *concatenate(parts))
    return path


def make_two_bodies(directory: Path) -> Path:
    """``two_bodies.ply``: two copies of the body scan side by side, 1000 mm apart in x."""
    vertices, faces = body_scan()[:2]
    shift = np.array([1000.0, 0.0, 0.0])
    path = Path(directory) / "two_bodies.ply"
    write_ply(path, *concatenate([(vertices - shift / 2, faces), (vertices + shift / 2, faces)]))
    return path


def make_one_arm(directory: Path) -> Path:
    """``one_arm.ply``: the body scan with its left arm removed (left upper arm, lower arm and
    hand vertices by the scan's labels; without labels: below the armpit and outside the
    torso's half-width on the +X side). Faces touching a removed vertex go too."""
    vertices, faces, labels, regions = body_scan()
    if labels is not None and regions is not None:
        arm = np.isin(labels, [regions.index(r) for r in
                               ("left_upperarm", "left_lowerarm", "left_hand")])
    else:
        height = vertices[:, 2].max() - vertices[:, 2].min()
        base = vertices[:, 2].min()
        armpit = base + 0.72 * height
        waist = (vertices[:, 2] > base + 0.55 * height) & (vertices[:, 2] < base + 0.6 * height)
        half_width = np.percentile(np.abs(vertices[waist, 0]), 60)
        arm = (vertices[:, 2] < armpit) & (vertices[:, 0] > half_width) \
            & (vertices[:, 2] > base + 0.3 * height)
    path = Path(directory) / "one_arm.ply"
    write_ply(path, *remove_vertices(vertices, faces, arm))
    return path


def make_kilometres(directory: Path) -> Path:
    """``kilometres.ply``: the body scan (mm) rescaled to kilometres (x 1e-6): a 1.7e-3 tall
    body, written in float64 so the coordinates stay distinct."""
    vertices, faces = body_scan()[:2]
    path = Path(directory) / "kilometres.ply"
    write_ply(path, vertices * 1e-6, faces, double=True)
    return path


# --------------------------------------------------------------------------------------------
# inputs the pipeline should accept


def make_duplicate_faces(directory: Path) -> Path:
    """``duplicate_faces.ply``: the body scan with every face twice, plus 200 degenerate
    faces (100 with a repeated corner, 100 with all three corners the same)."""
    vertices, faces = body_scan()[:2]
    rng = np.random.default_rng(17)
    a = rng.integers(0, len(vertices), 100)
    b = rng.integers(0, len(vertices), 100)
    degenerate = np.concatenate([np.column_stack([a, a, b]), np.column_stack([b, b, b])])
    path = Path(directory) / "duplicate_faces.ply"
    write_ply(path, vertices, np.concatenate([faces, faces, degenerate]))
    return path


def make_flipped(directory: Path) -> Path:
    """``flipped.ply``: the body scan with every face's winding reversed (normals inward)."""
    vertices, faces = body_scan()[:2]
    path = Path(directory) / "flipped.ply"
    write_ply(path, vertices, faces[:, ::-1])
    return path


def make_mannequin(directory: Path) -> Path:
    """``mannequin.ply``: the procedural standing body of :func:`mannequin_mesh`."""
    path = Path(directory) / "mannequin.ply"
    write_ply(path, *mannequin_mesh())
    return path


GENERATORS: dict[str, Callable[[Path], Path]] = {
    "empty.ply": make_empty,
    "truncated.ply": make_truncated,
    "random.ply": make_random,
    "scan.xyz": make_wrong_extension,
    "cloud.ply": make_cloud,
    "nan.ply": make_nan,
    "inf.ply": make_inf,
    "triangle.ply": make_triangle,
    "sphere.ply": make_sphere,
    "table.ply": make_table,
    "two_bodies.ply": make_two_bodies,
    "one_arm.ply": make_one_arm,
    "kilometres.ply": make_kilometres,
    "duplicate_faces.ply": make_duplicate_faces,
    "flipped.ply": make_flipped,
    "mannequin.ply": make_mannequin,
}


def make_corpus(directory: Path, names: tuple[str, ...] | None = None) -> dict[str, Path]:
    """Write the corpus (or only ``names``) into ``directory``; returns {file name: path}."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return {name: GENERATORS[name](directory) for name in (names or tuple(GENERATORS))}


# --------------------------------------------------------------------------------------------
# small mesh builders


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere: vertices (n, 3) float64, faces (20 * 4**subdivisions, 3), outward."""
    t = (1 + 5 ** 0.5) / 2
    vertices = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                        dtype=np.float64)
    faces = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                      [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                      [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                      [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = vertices[unique].mean(axis=1)
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = (inverse.reshape(-1, 3) + len(vertices))
        a, b, c = faces.T
        ab, bc, ca = m.T
        faces = np.concatenate([np.column_stack(x) for x in
                                ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        vertices = np.concatenate([vertices, mid])
    return vertices, faces


def box(lo: tuple[float, float, float], hi: tuple[float, float, float], step: float = 50.0
        ) -> tuple[np.ndarray, np.ndarray]:
    """A closed axis-aligned box, each side gridded about every ``step``; outward winding."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    parts = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        nu = max(1, int(np.ceil((hi_a[u] - lo_a[u]) / step)))
        nv = max(1, int(np.ceil((hi_a[v] - lo_a[v]) / step)))
        gu, gv = np.meshgrid(np.linspace(lo_a[u], hi_a[u], nu + 1),
                             np.linspace(lo_a[v], hi_a[v], nv + 1), indexing="ij")
        idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
        q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
        quads = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
        for side, value in ((1, hi_a[axis]), (-1, lo_a[axis])):
            grid = np.zeros((gu.size, 3))
            grid[:, axis], grid[:, u], grid[:, v] = value, gu.ravel(), gv.ravel()
            parts.append((grid, quads if side > 0 else quads[:, ::-1]))
    vertices, faces = concatenate(parts)
    unique, inverse = np.unique(np.round(vertices, 6), axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[faces]


def concatenate(parts: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Several (vertices, faces) meshes as one, face indices shifted."""
    offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    return (np.concatenate([v for v, _ in parts]),
            np.concatenate([f + o for (_, f), o in zip(parts, offsets)]))


def remove_vertices(vertices: np.ndarray, faces: np.ndarray, drop: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Drop the vertices where ``drop`` (n,) bool and every face touching one; reindex."""
    keep = ~np.asarray(drop, dtype=bool)
    new_index = np.cumsum(keep) - 1
    kept_faces = faces[keep[faces].all(axis=1)]
    return vertices[keep], new_index[kept_faces]


# --------------------------------------------------------------------------------------------
# the procedural mannequin


def _capsule(points: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float
             ) -> np.ndarray:
    """Signed distance (approximately, for a taper) to a capsule from a (radius ra) to b (rb)."""
    ab = b - a
    rel = points - a
    t = np.clip((rel @ ab) / (ab @ ab), 0.0, 1.0)
    off = rel - t[:, None] * ab
    return np.sqrt(np.einsum("ij,ij->i", off, off)) - (ra + (rb - ra) * t)


def _smooth_min(d1: np.ndarray, d2: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum: blends the two surfaces within ``k`` of each other."""
    h = np.maximum(k - np.abs(d1 - d2), 0.0) / k
    return np.minimum(d1, d2) - h * h * k / 4


def mannequin_capsules() -> list[tuple[tuple, tuple, float, float, float, bool]]:
    """The mannequin's parts in mm, Z up, feet near z = 0, facing -Y, subject's left +X,
    arms hanging 25 degrees from vertical: (a, b, radius at a, radius at b, blend k, flat)
    where ``flat`` parts (torso, hips) are squashed front-to-back to 62 %."""
    down = np.array([np.sin(np.radians(25.0)), 0.0, -np.cos(np.radians(25.0))])
    parts = [((0, 0, 960), (0, 0, 1330), 150, 160, 60, True),          # torso
             ((0, 0, 880), (0, 0, 960), 155, 150, 60, True),           # hips
             ((0, 5, 1380), (0, 5, 1530), 52, 48, 40, False),          # neck
             ((0, 0, 1600), (0, -10, 1640), 95, 90, 40, False)]        # head
    for side in (1.0, -1.0):
        mirror = np.array([side, 1.0, 1.0])
        hip, knee, ankle = (side * 95, 0, 880), (side * 105, 0, 490), (side * 110, 0, 85)
        parts += [(hip, knee, 85, 55, 40, False), (knee, ankle, 55, 38, 20, False),
                  ((side * 110, 15, 45), (side * 115, -150, 35), 42, 35, 25, False)]   # foot
        shoulder = np.array([side * 195.0, 0.0, 1390.0])
        elbow = shoulder + 300.0 * down * mirror
        wrist = elbow + 270.0 * down * mirror
        hand = wrist + 150.0 * down * mirror
        parts += [((side * 60, 0, 1370), tuple(shoulder), 60, 55, 50, False),   # clavicle
                  (tuple(shoulder), tuple(elbow), 48, 40, 40, False),
                  (tuple(elbow), tuple(wrist), 40, 30, 15, False),
                  (tuple(wrist), tuple(hand), 32, 25, 15, False)]
    return parts


def mannequin_field(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """The mannequin's signed distance-like field (mm, negative inside) on the grid
    xs x ys x zs, shape (len(xs), len(ys), len(zs)): a smooth-min union of capsules, each
    evaluated only in its bounding box plus a margin (beyond it the union is unchanged)."""
    field = np.full((len(xs), len(ys), len(zs)), 1e3)
    squash = np.array([1.0, 1 / 0.62, 1.0])
    for a, b, ra, rb, k, flat in mannequin_capsules():
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        reach = max(ra, rb) + 2 * k
        lo, hi = np.minimum(a, b) - reach, np.maximum(a, b) + reach
        if flat:                                    # the box in unsquashed coordinates
            lo, hi = lo / squash, hi / squash
        sl = tuple(slice(np.searchsorted(axis, l), np.searchsorted(axis, h, side="right"))
                   for axis, l, h in zip((xs, ys, zs), lo, hi))
        gx, gy, gz = np.meshgrid(xs[sl[0]], ys[sl[1]], zs[sl[2]], indexing="ij")
        points = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
        if flat:
            points = points * squash
        d = _capsule(points, a, b, ra, rb).reshape(gx.shape)
        field[sl] = _smooth_min(field[sl], d, k)
    return field


def mannequin_mesh(spacing: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """The procedural mannequin of :func:`mannequin_capsules`, meshed by marching tetrahedra
    (:func:`marching_tetrahedra`) on a ``spacing`` mm grid: about 1.72 m tall, Z up, in
    millimetres.  numpy only, so the core tests need no pyvista.

    Returns vertices (n, 3) float64 (feet on z = 0) and faces (m, 3) int64, outward winding.
    """
    lo = np.array([-600.0, -300.0, -20.0])
    dims = np.ceil((np.array([600.0, 300.0, 1760.0]) - lo) / spacing).astype(int) + 1
    xs, ys, zs = (lo[i] + spacing * np.arange(dims[i]) for i in range(3))
    vertices, faces = marching_tetrahedra(mannequin_field(xs, ys, zs), lo, spacing)
    vertices[:, 2] -= vertices[:, 2].min()
    return vertices, faces


#: the six tetrahedra of a grid cube along its main diagonal (Kuhn's split, the same in every
#: cube, so neighbouring cubes' faces match), as corners ``4 dx + 2 dy + dz``
_KUHN_TETS = np.array([[0, 4 >> a, (4 >> a) | (4 >> b), 7]
                       for a, b in ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))])


def _tet_triangles() -> list[list[list[tuple[int, int]]]]:
    """For each of the 16 inside/outside patterns of a tetrahedron's corners (bit i set:
    corner i inside), its triangles as three corner-to-corner edges each."""
    table = []
    for pattern in range(16):
        inside = [i for i in range(4) if pattern >> i & 1]
        outside = [i for i in range(4) if not pattern >> i & 1]
        if len(inside) in (1, 3):
            lone, rest = (inside, outside) if len(inside) == 1 else (outside, inside)
            table.append([[(lone[0], r) for r in rest]])
        elif len(inside) == 2:
            (a, b), (c, d) = inside, outside
            table.append([[(a, c), (a, d), (b, d)], [(a, c), (b, d), (b, c)]])
        else:
            table.append([])
    return table


def marching_tetrahedra(field: np.ndarray, origin: np.ndarray, spacing: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The surface ``field == 0`` of a sampled field (negative inside).

    field : (nx, ny, nz) float64 at ``origin + spacing * (i, j, k)``; positive on the border
    Returns vertices (n, 3) float64 (one per grid edge the surface crosses) and faces (m, 3)
    int64 wound outwards; every edge is shared by exactly two faces (a closed surface).
    """
    nx, ny, nz = field.shape
    # a grid point exactly on the surface would put the vertices of all its edges on one
    # spot (zero-area faces): move it a twentieth of a cell outside
    flat = np.where(field == 0, 0.05 * spacing, field).ravel()
    inside = flat < 0
    corner = np.array([[dx, dy, dz] for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])
    strides = np.array([ny * nz, nz, 1])
    state = inside.reshape(field.shape)
    views = [state[dx:nx - 1 + dx, dy:ny - 1 + dy, dz:nz - 1 + dz] for dx, dy, dz in corner]
    crossed = np.logical_or.reduce(views) & ~np.logical_and.reduce(views)
    cubes = np.argwhere(crossed) @ strides                            # cubes the surface cuts
    corners = cubes[:, None] + corner @ strides                        # (c, 8) point ids
    tets = corners[:, _KUHN_TETS].reshape(-1, 4)                      # (t, 4) point ids
    pattern = (inside[tets] * (1 << np.arange(4))).sum(axis=1)
    ends = []                                                         # (k, 3, 2) point ids
    for code, triangles in enumerate(_tet_triangles()):
        picked = tets[pattern == code]
        for tri in triangles:
            ends.append(np.stack([picked[:, [i, j]] for i, j in tri], axis=1))
    ends = np.concatenate(ends)
    # put the inside end first, then one vertex per crossed edge
    swap = ~inside[ends[..., 0]]
    ends[swap] = ends[swap][:, ::-1]
    keys = ends[..., 0] * flat.size + ends[..., 1]
    uniq, faces = np.unique(keys.ravel(), return_inverse=True)
    a, b = uniq // flat.size, uniq % flat.size
    t = flat[a] / (flat[a] - flat[b])
    grid = lambda ids: np.stack([ids // (ny * nz), ids // nz % ny, ids % nz], axis=1)
    ga, gb = grid(a), grid(b)
    vertices = np.asarray(origin, dtype=np.float64) + spacing * (ga + t[:, None] * (gb - ga))
    faces = faces.reshape(-1, 3).astype(np.int64)
    # wind each face so its normal points from the inside ends to the outside ends
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = (gb - ga)[faces].sum(axis=1)
    flip = np.einsum("ij,ij->i", normal, outward) < 0
    faces[flip] = faces[flip][:, ::-1]
    return vertices, faces
