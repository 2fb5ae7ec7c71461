"""Slicing on procedural meshes with exact answers."""
import numpy as np
from helpers import cylinder

from scanrig.rigging import slicing
from scanrig.rigging.slicing import (
    coincident_vertices,
    crossing_components,
    edge_crossings,
    grid_components,
    grid_neighbours,
    horizontal_crossings,
    mesh_edges,
    orientation_flips,
    plane_basis,
    slice_mesh,
    unique_edges,
)


def test_unique_edges_of_a_tetrahedron():
    f = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
    e = unique_edges(f)
    assert e.tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]


def test_edge_crossings_are_exact():
    v = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.25, 0.0]])
    e = np.array([[0, 1], [0, 2]])
    pts, k, origin = edge_crossings(v, e, np.array([0.0, 1.0, 0.0]), 0.1, origin=0.0)
    # edge 0-1 crosses planes 0..10, edge 0-2 planes 0..2 (plane 0 at their shared vertex)
    assert sorted(k[pts[:, 0] == 0].tolist()) == [0] + list(range(11))
    on02 = pts[pts[:, 0] > 0]
    np.testing.assert_allclose(np.sort(on02[:, 0]), [0.4, 0.8], atol=1e-12)
    np.testing.assert_allclose(pts[:, 1], k * 0.1, atol=1e-12)


def test_one_cylinder_gives_one_centred_piece_per_plane():
    v, f = cylinder(0.05, 0.0, 1.0, center=(0.2, -0.1), capped=False)
    s = slice_mesh(v, unique_edges(f), spacing=0.05, origin=0.01)
    counts = np.bincount(s.piece_plane)
    assert np.all(counts == 1)
    np.testing.assert_allclose(s.piece_center[:, [0, 2]], np.tile([0.2, -0.1], (len(counts), 1)),
                               atol=0.002)
    np.testing.assert_allclose(s.piece_extent, 0.1, atol=0.002)
    # consecutive pieces overlap, so each links to the next
    assert len(s.links) == len(counts) - 1


def test_two_legs_give_two_pieces_and_no_links_between_them():
    a = cylinder(0.06, 0.0, 0.8, center=(-0.1, 0.0), capped=False)
    b = cylinder(0.06, 0.0, 0.8, center=(0.1, 0.0), capped=False)
    v = np.concatenate([a[0], b[0]])
    f = np.concatenate([a[1], b[1] + len(a[0])])
    s = slice_mesh(v, unique_edges(f), spacing=0.02, origin=0.01)
    assert np.all(np.bincount(s.piece_plane) == 2)
    side = np.sign(s.piece_center[:, 0])
    assert np.all(side[s.links[:, 0]] == side[s.links[:, 1]])


def test_plane_basis_is_orthonormal():
    for d in ([0, 1, 0], [1, 0, 0], [0.3, 0.4, 0.866]):
        d = np.asarray(d, float) / np.linalg.norm(d)
        b = plane_basis(d)
        m = np.vstack([b, d])
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)


def test_horizontal_crossings_cross_a_vertex_once_and_find_them():
    v = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.25, 0.0]])
    e = np.array([[0, 1], [0, 2]])
    c = horizontal_crossings(v, e, spacing=0.1)
    assert c.origin == 0.0
    # a plane through a vertex is crossed by the edges rising from it: edge 0-1 crosses
    # planes 0..9 (not plane 10 at its top), edge 0-2 planes 0..2
    assert c.plane[c.edge == 0].tolist() == list(range(10))
    assert c.plane[c.edge == 1].tolist() == [0, 1, 2]
    np.testing.assert_allclose(c.points[:, 1], c.plane * 0.1, atol=1e-12)
    np.testing.assert_allclose(c.points[c.edge == 1, 0], [0.0, 0.4, 0.8], atol=1e-12)
    pos = c.find(np.array([0, 0, 1, 1, 1]), np.array([3, 10, 2, 3, -1]))
    assert pos[0] == 3 and pos[2] == 12
    assert pos[[1, 3, 4]].tolist() == [-1, -1, -1]
    assert c.edge[pos[2]] == 1 and c.plane[pos[2]] == 2


def test_slices_from_given_crossings_equal_slices_cut_here():
    a = cylinder(0.06, 0.0, 0.8, center=(-0.1, 0.0), capped=False)
    b = cylinder(0.06, 0.0, 0.8, center=(0.1, 0.0), capped=False)
    v = np.concatenate([a[0], b[0]])
    f = np.concatenate([a[1], b[1] + len(a[0])])
    e = unique_edges(f)
    # planes between the cylinders' rings: no plane passes through a vertex
    own = slice_mesh(v, e, spacing=0.02, origin=0.01)
    shared = slice_mesh(v, e, crossings=horizontal_crossings(v, e, spacing=0.02, origin=0.01))
    for name in ("points", "plane", "piece", "piece_plane", "piece_centroid", "piece_center",
                 "piece_extent", "links"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(own, name))
    assert len(shared.links) > 0


def test_grid_cells_touching_by_a_corner_are_one_group():
    occ = np.array([[1, 0, 0, 1],
                    [0, 1, 0, 1],
                    [0, 0, 0, 0],
                    [1, 1, 0, 0]], dtype=bool)
    labels, count = grid_components(occ)
    assert count == 3
    # numbered in raster order of each group's first cell, 0 where empty
    assert labels.tolist() == [[1, 0, 0, 2],
                               [0, 1, 0, 2],
                               [0, 0, 0, 0],
                               [3, 3, 0, 0]]
    cells, pairs = grid_neighbours(occ)
    assert cells.tolist() == [0, 3, 5, 7, 12, 13]
    assert sorted(map(sorted, pairs.tolist())) == [[0, 2], [1, 3], [4, 5]]


def test_the_planes_of_a_grid_stack_are_labelled_apart():
    occ = np.zeros((2, 3, 3), dtype=bool)
    occ[:, 1, 1] = True                     # the same cell in both planes
    occ[1, 2, 2] = True                     # and its corner neighbour in the second
    labels, count = grid_components(occ)
    assert count == 2
    assert labels[0, 1, 1] == 1 and labels[1, 1, 1] == labels[1, 2, 2] == 2


def test_linked_labels_join_their_crossings():
    ends = np.array([[0, 1], [2, 3], [4, 5], [6, 7]])
    plane = np.zeros(4, np.int64)
    cells = np.array([10, 11, 12, 13])
    assert len(set(crossing_components(ends, plane, cells).tolist())) == 4
    piece = crossing_components(ends, plane, cells, links=np.array([[11, 13]]))
    assert piece.tolist() == [0, 1, 2, 1]    # numbered by first crossing


def _pieces_by_union_find(ends, plane, labels, joins, links):
    """The pieces crossing_components documents, one crossing at a time."""
    p = len(plane)
    parent = list(range(p))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def join(i, j):
        parent[root(i)] = root(j)

    by_label, by_key = {}, {}
    for i in range(p):
        by_label.setdefault(int(labels[i]), []).append(i)
        if joins is None or joins[i]:
            for v in ends[i]:
                by_key.setdefault((int(v), int(plane[i])), []).append(i)
    for group in list(by_label.values()) + list(by_key.values()):
        for i in group[1:]:
            join(i, group[0])
    for a, b in links if links is not None else ():
        join(by_label[int(a)][0], by_label[int(b)][0])
    number = {}
    return np.array([number.setdefault(root(i), len(number)) for i in range(p)])


def test_crossing_components_match_a_union_find_on_random_crossings(monkeypatch):
    rng = np.random.default_rng(7)
    # long chains of crossings, their labels shuffled (many rounds of hooking)
    for p in (2000, 5000):
        ends = np.stack([np.arange(p), np.arange(1, p + 1)], axis=1)
        ends[p // 2:] += p + 1                   # two chains
        plane, labels = np.zeros(p, np.int64), rng.permutation(p)
        want = _pieces_by_union_find(ends, plane, labels, None, None)
        assert crossing_components(ends, plane, labels).tolist() == want.tolist()
        assert sorted(set(want.tolist())) == [0, 1]
    # and on small random ones, also through scipy's components (the fallback)
    cases = []
    for t in range(400):
        p, nv = int(rng.integers(1, 40)), int(rng.integers(2, 30))
        ends, plane = rng.integers(0, nv, (p, 2)), rng.integers(0, 3, p)
        # labels of every kind the callers pass: one per crossing, grid cells 0..c-1,
        # groups numbered from 1 (int32), and scattered values
        labels = [rng.permutation(p), rng.integers(0, max(1, p // 2), p),
                  rng.integers(1, 2 + p // 3, p).astype(np.int32),
                  rng.integers(-5, 500, p)][t % 4]
        joins = rng.random(p) < 0.5 if t % 3 == 0 else None
        if joins is not None:
            joins[0] = True       # (with none, the labels' own ids come back as they are)
        values = np.unique(labels)
        links = values[rng.integers(0, len(values), (int(rng.integers(0, 4)), 2))] \
            if t % 2 else None
        got = crossing_components(ends, plane, labels, joins=joins, links=links)
        want = _pieces_by_union_find(ends, plane, labels, joins, links)
        assert got.tolist() == want.tolist(), t
        cases.append(((ends, plane, labels), {"joins": joins, "links": links}, want))
    monkeypatch.setattr(slicing, "_component_roots", lambda *args, **kwargs: None)
    for args, kwargs, want in cases:
        assert crossing_components(*args, **kwargs).tolist() == want.tolist()


def _outward_cylinder():
    V, F = cylinder(0.1, 0.0, 1.0, n_around=16, n_along=12)
    return V, F[:, ::-1].copy()            # helpers.cylinder winds its faces inwards


def test_coincident_vertices_join_a_triangle_soup_back_to_its_mesh():
    V, F = _outward_cylinder()
    soup = V[F].reshape(-1, 3)             # every triangle its own three vertices
    canon = coincident_vertices(soup)
    # each corner maps to the first corner at its point: one per mesh vertex
    assert len(np.unique(canon)) == len(V)
    assert np.array_equal(soup[canon], soup)
    first = {}
    for i, p in enumerate(map(tuple, soup)):
        first.setdefault(p, i)
    assert np.array_equal(canon, [first[tuple(p)] for p in soup])
    # the welded soup has the mesh's edges
    welded = canon[np.arange(len(soup)).reshape(-1, 3)]
    assert len(mesh_edges(welded)[0]) == len(mesh_edges(F)[0])


def test_coincident_vertices_keep_distinct_points_and_join_signed_zeros():
    V = np.array([[0.0, 0.0, 0.0], [-0.0, 0.0, 0.0], [1e-12, 0.0, 0.0], [1.0, 2.0, 3.0],
                  [1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])
    assert coincident_vertices(V).tolist() == [0, 0, 2, 3, 3, 5]
    assert coincident_vertices(np.eye(3)).tolist() == [0, 1, 2]
    assert coincident_vertices(np.zeros((0, 3))).shape == (0,)


def test_orientation_flips_undo_random_flips_on_a_closed_mesh():
    V, F = _outward_cylinder()
    _, fe = mesh_edges(F)
    assert not orientation_flips(V, F, fe).any()            # consistent and outward
    assert orientation_flips(V, F[:, ::-1], fe[:, [1, 0, 2]]).all()   # all inwards
    rng = np.random.default_rng(3)
    for share in (0.1, 0.5, 0.9):
        turned = rng.random(len(F)) < share
        G, ge = F.copy(), fe.copy()
        G[turned], ge[turned] = G[turned][:, ::-1], ge[turned][:, [1, 0, 2]]
        assert np.array_equal(orientation_flips(V, G, ge), turned)


def test_orientation_flips_turn_each_large_piece_outwards_on_its_own():
    V, F = _outward_cylinder()
    V2 = V + [0.5, 0.0, 0.0]                # a second, separate cylinder, wound inwards
    VV = np.vstack([V, V2])
    FF = np.vstack([F, F[:, ::-1] + len(V)])
    turned = np.zeros(len(FF), bool)
    turned[:len(F)][::7] = True             # and some of the first's faces reversed
    FF[turned] = FF[turned][:, ::-1]
    _, fe = mesh_edges(FF)
    want = turned.copy()
    want[len(F):] = True
    assert np.array_equal(orientation_flips(VV, FF, fe), want)
