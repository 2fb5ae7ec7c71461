"""Open boundaries (scanrig.rigging.boundary): the edges one triangle uses, their loops, and
the widest opening in a part's far half, on procedural cylinders with exact answers; an
armpit a hole hides, on a hole's rim."""
from __future__ import annotations

import numpy as np
import pytest
from helpers import cylinder

from scanrig.rigging.boundary import boundary_edges, boundary_loops, open_end

N = 24          # vertices around


def _open_tube(radius: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """A tube along +Y from 0 to 0.1 m, capped at y = 0 and open at y = 0.1 (a part cut
    across at its far end)."""
    V, F = cylinder(radius, 0.0, 0.1, n_around=N, n_along=11, capped=True)
    top_centre = len(V) - 1
    return V, F[~(F == top_centre).any(axis=1)]


def test_a_closed_cylinder_has_no_open_edges():
    V, F = cylinder(0.02, 0.0, 0.1, n_around=N, n_along=11)
    assert boundary_edges(F).shape == (0, 2)
    edges, loop, length = boundary_loops(V, F)
    assert edges.shape == (0, 2) and loop.shape == (0,) and length.shape == (0,)


def test_an_open_end_is_one_loop_of_the_rings_edges():
    V, F = _open_tube()
    edges, loop, length = boundary_loops(V, F)
    ring = 10 * N + np.arange(N)                      # the last ring's vertices
    assert len(edges) == N and set(np.unique(edges)) == set(ring)
    assert np.all(loop == 0)
    np.testing.assert_allclose(length, [2 * N * 0.02 * np.sin(np.pi / N)], rtol=1e-12)


def test_repeated_faces_count_once_and_two_holes_are_two_loops():
    V, F = cylinder(0.02, 0.0, 0.1, n_around=N, n_along=11, capped=False)
    doubled = np.concatenate([F, F[:50]])             # an export's duplicate faces
    edges, loop, length = boundary_loops(V, doubled)
    assert len(edges) == 2 * N and len(length) == 2
    np.testing.assert_allclose(length, 2 * N * 0.02 * np.sin(np.pi / N), rtol=1e-12)
    assert len(np.unique(loop[np.isin(edges, np.arange(N)).all(axis=1)])) == 1


def test_open_end_is_the_opening_span_in_the_far_half_only():
    V, F = _open_tube(radius=0.02)
    part = np.ones(len(V), dtype=bool)
    span, reach = open_end(V, F, part, np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(span, 0.04, rtol=1e-12)       # N even: opposite vertices
    np.testing.assert_allclose(reach, np.hypot(0.1, 0.02), rtol=1e-12)
    # seen from the open end, the opening is in the near half: not counted
    span, _ = open_end(V, F, part, np.array([0.0, 0.1, 0.0]))
    assert span == 0.0
    # a part that holds only some of the ring's vertices holds none of its edges whole
    span, _ = open_end(V, F, V[:, 1] < 0.095, np.array([0.0, 0.0, 0.0]))
    assert span == 0.0
    closed_V, closed_F = cylinder(0.02, 0.0, 0.1, n_around=N, n_along=11)
    assert open_end(closed_V, closed_F, np.ones(len(closed_V), bool), np.zeros(3))[0] == 0.0


def test_an_armpit_hidden_in_a_hole_is_put_at_the_holes_middle():
    from scanrig.rigging.landmarks import armpit_hole

    # a hole's rim: a circle of radius 0.04 m in the x-y plane about (0, 1, 0), one loop;
    # the slices found the armpit at its top, where the mesh closes again
    t = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    V = np.column_stack([0.04 * np.sin(t), 1.0 + 0.04 * np.cos(t), np.zeros(16)])
    E = np.column_stack([np.arange(16), (np.arange(16) + 1) % 16])
    loops = np.zeros(16, dtype=np.int64)
    top = V[0]
    assert armpit_hole(V, E, loops, top, 1.04, 0.01, 0.02, 0.1) == pytest.approx(1.0, abs=1e-12)
    # a rim that runs farther from the armpit than ``size`` (a seam) is not its hole
    assert armpit_hole(V, E, loops, top, 1.04, 0.01, 0.02, 0.05) is None
    # a hole whose rim does not pass near the armpit, or that ends below it
    assert armpit_hole(V, E, loops, top + [0.1, 0.0, 0.0], 1.04, 0.01, 0.02, 0.3) is None
    assert armpit_hole(V, E, loops, top, 1.1, 0.01, 0.07, 0.3) is None
    assert armpit_hole(V, np.zeros((0, 2), np.int64), np.zeros(0, np.int64), top, 1.04,
                       0.01, 0.02, 0.1) is None


def test_given_open_edges_give_the_same_loops_and_the_models_are_the_meshs():
    """The pipeline hands its open edges (from the edge-face table it builds anyway) to the
    QA: the loops of given edges are the computed ones', and on a scan with holes the
    model's open edges are the edges boundary_edges finds."""
    from helpers import SAMPLE

    from scanrig.rigging.slicing import mesh_edges
    V, F = _open_tube()
    edges, fe = mesh_edges(F)
    given = edges[np.bincount(fe.ravel(), minlength=len(edges)) == 1]
    a, b = boundary_loops(V, F), boundary_loops(V, np.zeros((0, 3), np.int64), edges=given)
    np.testing.assert_array_equal(np.sort(a[0], axis=0), np.sort(b[0], axis=0))
    assert len(a[2]) == len(b[2]) == 1 and a[2][0] == pytest.approx(b[2][0])
    from scanrig.jobs import open_scan
    m = open_scan(SAMPLE)
    F = np.asarray(m.scan.faces)
    body = F[np.asarray(m.scan.kept)[F].all(axis=1)]
    found = {tuple(e) for e in boundary_edges(body)}
    assert found and found == {tuple(e) for e in np.sort(m.open_edges, axis=1)}
