"""Cross-sections grouped by the mesh's connectivity: exact answers on procedural meshes."""
import numpy as np
from helpers import cylinder

from scanrig.rigging.sections import OPEN_COVERAGE, BodySurface, face_edges, section_centre
from scanrig.rigging.slicing import unique_edges


def _surface(V, F, height=1.7):
    return BodySurface.build(V, F, unique_edges(F), height)


def test_face_edges_index_the_faces_own_edges():
    V, F = cylinder(0.05, 0.0, 0.5, n_around=8, n_along=4)
    E = unique_edges(F)
    fe = face_edges(F, E)
    for f, row in zip(F, fe):
        got = {tuple(E[i]) for i in row}
        want = {tuple(sorted((f[a], f[b]))) for a, b in ((0, 1), (1, 2), (2, 0))}
        assert got == want


def test_a_coarse_cylinder_is_one_piece_with_its_axis_as_centre():
    # 6 facets around, edges of 5 cm: a fixed fine grid would split this contour
    V, F = cylinder(0.05, 0.0, 0.6, center=(0.2, -0.1), n_around=6, n_along=7)
    body = _surface(V, F)
    s = body.horizontal(0.31, np.array([0.25, 0.31, -0.1]), max_radius=0.3)
    pts, pieces, _ = body.sections.plane_points(0.31)
    assert len(np.unique(pieces)) == 1
    assert len(s.points) == len(pts)
    np.testing.assert_allclose(s.centre[[0, 2]], [0.2, -0.1], atol=1e-9)
    assert s.coverage > 0.8


def test_two_touching_cylinders_stay_two_pieces():
    a = cylinder(0.05, 0.0, 0.5, center=(0.0, 0.0), n_around=24, n_along=6)
    b = cylinder(0.05, 0.0, 0.5, center=(0.1005, 0.0), n_around=24, n_along=6)
    V = np.concatenate([a[0], b[0]])
    F = np.concatenate([a[1], b[1] + len(a[0])])
    body = _surface(V, F)
    _, pieces, _ = body.sections.plane_points(0.25)
    assert len(np.unique(pieces)) == 2
    s = body.horizontal(0.25, np.array([0.15, 0.25, 0.0]), max_radius=0.3)
    np.testing.assert_allclose(s.centre[[0, 2]], [0.1005, 0.0], atol=2e-3)


def test_half_a_contour_gives_the_circle_centre():
    # the scan saw only the outer half of a limb (its inside lay against the body)
    t = np.linspace(-np.pi / 2, np.pi / 2, 40)
    pts = np.stack([0.3 + 0.04 * np.cos(t), np.full_like(t, 1.0), 0.04 * np.sin(t)], 1)
    c, w, d, cov = section_centre(pts, np.array([0.0, 1.0, 0.0]))
    assert cov < OPEN_COVERAGE
    np.testing.assert_allclose(c, [0.3, 1.0, 0.0], atol=1e-9)


def test_a_plane_across_a_tilted_limb_cuts_its_own_cross_section():
    V, F = cylinder(0.04, -0.3, 0.3, n_around=24, n_along=30)
    ang = np.radians(70)                         # a raised arm: 70 degrees off vertical
    R = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    V = V @ R.T + [0.5, 1.4, 0.0]
    body = _surface(V, F)
    axis = R @ [0.0, 1.0, 0.0]
    s = body.across(np.array([0.5, 1.4, 0.0]), axis, np.array([0.5, 1.4, 0.04]),
                    max_radius=0.2)
    np.testing.assert_allclose(s.centre, [0.5, 1.4, 0.0], atol=1e-3)
    assert abs(max(s.width, s.depth) - 0.08) < 2e-3


def test_mesh_edges_match_unique_edges_and_face_edges():
    V, F = cylinder(0.05, 0.0, 0.5, n_around=9, n_along=5)
    from scanrig.rigging.slicing import mesh_edges
    e, fe = mesh_edges(F)
    np.testing.assert_array_equal(e, unique_edges(F))
    np.testing.assert_array_equal(fe, face_edges(F, e))


def test_sections_from_given_crossings_equal_sections_cut_here():
    from scanrig.rigging.sections import horizontal_sections
    from scanrig.rigging.slicing import horizontal_crossings, mesh_edges
    V, F = cylinder(0.05, 0.0, 0.6, center=(0.2, -0.1), n_around=6, n_along=7)
    E, fe = mesh_edges(F)
    own = horizontal_sections(V, F, E, fe, spacing=0.013)
    shared = horizontal_sections(V, F, E, fe, spacing=0.5,      # the crossings' spacing wins
                                 crossings=horizontal_crossings(V, E, spacing=0.013))
    assert shared.spacing == own.spacing and shared.origin == own.origin
    for name in ("points", "plane", "piece", "starts"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(own, name))
    # one contour per plane that cuts the tube's side
    side = (own.plane > 0) & (own.plane * 0.013 < 0.6)
    assert all(len(np.unique(own.piece[side & (own.plane == k)])) == 1
               for k in np.unique(own.plane[side]))


def test_a_sliver_of_the_thigh_does_not_tilt_its_axis():
    # two thighs 0.16 m wide; at the highest of the axis's eight slices the left one has
    # ended (as touching thighs' outer strip near the crotch does) and only a 1 cm sliver
    # 0.1 m further out is cut: dropped, the axis stays the thigh's own
    from scanrig.rigging.skeleton import thigh_axis

    parts = [cylinder(0.08, 0.0, 0.74, center=(0.1, 0.0), n_around=24, n_along=30),
             cylinder(0.08, 0.0, 0.80, center=(-0.1, 0.0), n_around=24, n_along=30),
             cylinder(0.005, 0.744, 0.754, center=(0.2, 0.0), n_around=8, n_along=3)]
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    V = np.concatenate([p[0] for p in parts])
    F = np.concatenate([p[1] + o for p, o in zip(parts, offsets)])
    marks = {"crotch": np.array([0.0, 0.8, 0.0]), "left_hip": np.array([0.2, 0.85, 0.0]),
             "right_hip": np.array([-0.2, 0.85, 0.0])}
    at, direction, width, depth = thigh_axis(_surface(V, F), marks, "left")
    np.testing.assert_allclose(at, [0.1, 0.8, 0.0], atol=1e-9)     # with it: x 0.162
    np.testing.assert_allclose(direction, [0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose([width, depth], [0.16, 0.16], atol=1e-9)


def test_sections_around_equal_one_section_at_a_time():
    # two legs side by side, one of them seen only on its outer half (an open contour, whose
    # centre is a circle fit), and queries between planes, on planes, off the body and on a
    # side with nothing: the batch gives what section(around=True) gives, query by query
    a = cylinder(0.06, 0.0, 0.8, center=(-0.07, 0.0), n_around=24, n_along=30, capped=False)
    b = cylinder(0.06, 0.0, 0.8, center=(0.07, 0.01), n_around=24, n_along=30, capped=False)
    keep = (b[0][b[1]][:, :, 0] > 0.065).all(axis=1)          # the outer half of the right leg
    V = np.concatenate([a[0], b[0]])
    F = np.concatenate([a[1], b[1][keep] + len(a[0])])
    body = _surface(V, F, height=1.0)
    hs = body.sections
    rng = np.random.default_rng(3)
    opened = 0
    for trial in range(40):
        side = (float(rng.choice([-1.0, 1.0])), float(rng.normal(0.0, 0.02)))
        ys = rng.uniform(-0.05, 0.85, 8)
        if trial % 4 == 0:
            ys = hs.origin + hs.spacing * rng.integers(0, hs.n_planes, 8)   # exactly on planes
        nears = np.column_stack([side[0] * rng.uniform(0.0, 0.12, 8), ys,
                                 rng.normal(0.0, 0.03, 8)])
        radius = float(rng.uniform(0.03, 0.2))
        xz, sizes, found = hs.sections_around(ys, nears, max_radius=radius, side=side)
        for i in range(8):
            s = hs.section(ys[i], nears[i], max_radius=radius, side=side, around=True)
            assert found[i] == (not s.empty)
            if found[i]:
                assert (xz[i] == s.centre[[0, 2]]).all()
                assert (sizes[i] == [s.width, s.depth]).all()
                opened += s.coverage < OPEN_COVERAGE
            else:
                assert np.isnan(xz[i]).all() and (sizes[i] == 0).all()
    assert opened > 0                                 # the circle fit was exercised


def test_points_near_is_the_ball_of_contour_points():
    V, F = cylinder(0.05, 0.0, 0.6, n_around=16, n_along=12)
    body = _surface(V, F)
    hs = body.sections
    centre = np.array([0.03, 0.3, 0.01])
    got = hs.points_near(centre, 0.12)
    every = hs.points
    want = every[np.linalg.norm(every - centre, axis=1) <= 0.12]
    assert len(got) > 0
    assert sorted(map(tuple, got)) == sorted(map(tuple, want))


def test_latest_keeps_one_result_per_slot():
    V, F = cylinder(0.05, 0.0, 0.5, n_around=8, n_along=4)
    body = _surface(V, F)
    calls = []

    def compute(value):
        def run():
            calls.append(value)
            return value
        return run
    assert body.latest("a", (1,), compute("a1")) == "a1"
    assert body.latest("a", (1,), compute("again")) == "a1"     # the same key: kept
    assert body.latest("b", (1,), compute("b1")) == "b1"        # another slot: its own
    assert body.latest("a", (2,), compute("a2")) == "a2"        # a new key replaces it
    assert body.latest("a", (1,), compute("a1 again")) == "a1 again"
    assert calls == ["a1", "b1", "a2", "a1 again"]
