import numpy as np

from scanrig.geometry import (
    closest_points_on_triangles,
    goes_round,
    kept_faces,
    local_index,
    locality_order,
    outward_oriented,
    ray_triangles_hit,
    same_points,
    vertex_normals,
)

TRI = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])


def test_closest_point_in_each_voronoi_region():
    cases = {(0.2, 0.2, 1.0): (0.2, 0.2, 0), (-1, -1, 0): (0, 0, 0), (2, -0.5, 0): (1, 0, 0),
             (0.5, -1, 3): (0.5, 0, 0), (-1, 0.5, 0): (0, 0.5, 0), (1, 1, 0): (0.5, 0.5, 0),
             (-0.5, 3, 0): (0, 1, 0)}
    for p, q in cases.items():
        np.testing.assert_allclose(closest_points_on_triangles(np.array(p, float), TRI)[0], q,
                                   atol=1e-12)


def test_ray_hits_and_misses():
    np.testing.assert_allclose(ray_triangles_hit(TRI, [0.25, 0.25, 2.0], [0, 0, -1]),
                               [0.25, 0.25, 0])
    assert ray_triangles_hit(TRI, [0.25, 0.25, 2.0], [0, 0, 1]) is None
    assert ray_triangles_hit(TRI, [2.0, 2.0, 2.0], [0, 0, -1]) is None


def test_normals_of_a_tetrahedron_point_outwards():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    n = vertex_normals(v, f)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    centre = v.mean(0)
    assert np.all(np.einsum("ij,ij->i", n, v - centre) > 0)


def test_kept_faces_drops_faces_touching_a_dropped_vertex_and_renumbers():
    faces = np.array([[0, 1, 2], [1, 3, 2], [3, 4, 1]])
    keep = np.array([True, True, True, False, True])
    assert local_index(keep).tolist() == [0, 1, 2, -1, 3]
    assert kept_faces(faces, keep).tolist() == [[0, 1, 2]]
    assert kept_faces(faces, np.ones(5, bool)).tolist() == faces.tolist()
    assert kept_faces(faces, np.zeros(5, bool)).shape == (0, 3)


def _cube() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube, 12 triangles wound counter-clockwise seen from outside."""
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], np.int64)
    return v, f


def test_outward_oriented_wants_consistent_outward_winding():
    v, f = _cube()
    assert outward_oriented(v, f)
    assert outward_oriented(v, f[2:]), "a hole does not matter"
    assert not outward_oriented(v, f[:, ::-1]), "inside out"
    flipped = f.copy()
    flipped[5] = flipped[5, ::-1]
    assert not outward_oriented(v, flipped), "one triangle against its neighbours"
    assert not outward_oriented(v, f[:0])


def test_same_points_tells_a_tree_over_these_points_from_any_other():
    from scipy.spatial import cKDTree
    p = np.random.default_rng(0).random((500, 3))
    tree = cKDTree(p)
    assert same_points(tree, p)
    assert same_points(tree, p.astype(np.float32).astype(np.float64)) == bool(
        np.array_equal(p, p.astype(np.float32)))
    assert not same_points(tree, p[:-1])                       # fewer points
    assert not same_points(tree, p[::-1])                      # another order
    q = p.copy()
    q[7, 1] += 1e-12
    assert not same_points(tree, q)                            # one point moved


def test_points_go_round_the_origin_or_leave_a_gap():
    t = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t)], axis=1)
    assert goes_round(ring) and goes_round(ring, 0.5 * np.pi)
    arc = ring[t < 1.2 * np.pi]                       # 0 .. 210 degrees: a 150-degree gap
    assert goes_round(arc) and not goes_round(arc, 0.5 * np.pi)
    assert not goes_round(ring[t < 0.9 * np.pi])      # 0 .. 150 degrees: a 210-degree gap
    assert not goes_round(ring[:2])


def _fifo_misses(faces: np.ndarray, size: int = 16) -> float:
    """Vertex-cache misses per triangle of a FIFO cache of ``size`` vertices."""
    cache: list[int] = []
    misses = 0
    for v in faces.ravel().tolist():
        if v not in cache:
            misses += 1
            cache.append(v)
            if len(cache) > size:
                cache.pop(0)
    return misses / len(faces)


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid of unit squares in the plane z = 0, two triangles each."""
    ij = np.arange((n + 1) * (n + 1)).reshape(n + 1, n + 1)
    a, b, c, d = ij[:-1, :-1].ravel(), ij[:-1, 1:].ravel(), ij[1:, :-1].ravel(), ij[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    y, x = np.divmod(np.arange((n + 1) * (n + 1)), n + 1)
    return np.stack([x, y, np.zeros_like(x)], 1).astype(float), faces


def test_locality_order_puts_neighbouring_triangles_together():
    vertices, faces = _grid(40)
    shuffled = faces[np.random.default_rng(3).permutation(len(faces))]
    order = locality_order(vertices, shuffled)
    assert order.dtype == np.int64
    np.testing.assert_array_equal(np.sort(order), np.arange(len(faces)))
    assert _fifo_misses(shuffled) > 2.5                     # nearly every vertex anew
    assert _fifo_misses(shuffled[order]) < 1.0              # an ideal order: about 0.5
    # the order depends on where the triangles are, not on the order they came in
    again = locality_order(vertices, shuffled[::-1])
    np.testing.assert_array_equal(shuffled[::-1][again], shuffled[order])


def test_locality_order_of_a_two_square_strip_follows_the_curve():
    # the triangles' centres, on the grid of 1023 cells along the longest side (x, 4/3):
    # faces 1, 2, 3, 0 at cells (256, 0), (0, 256), (767, 0), (1023, 256), whose Z-order
    # codes (x's bits at 3i, y's at 3i + 1) are 2**24, 2**25, then two above 2**27
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]])
    faces = np.array([[4, 2, 5], [0, 1, 4], [0, 4, 3], [1, 2, 4]])
    np.testing.assert_array_equal(locality_order(vertices, faces), [1, 2, 3, 0])
    assert locality_order(vertices, np.zeros((0, 3), int)).shape == (0,)
