"""Detection stages on small procedural meshes with exact answers, and detection that never
refuses a body (the shared scans that used to be refused)."""
from pathlib import Path

import numpy as np
import pytest
from helpers import cylinder

from scanrig.errors import ScanError
from scanrig.io.mesh import load_mesh
from scanrig.rigging.landmarks import (
    ACROMION_PROBE,
    HAND_STEPS,
    _cut_at_join,
    _off_axis_section,
    _up_to_highest,
    _wrist_on_trace,
    analyse_body,
    find_acromion,
)
from scanrig.rigging.normalize import body_pieces, mesh_components, normalize_scan
from scanrig.rigging.segmentation import LimbTrace, contour_notch, pieces_across, trace_limb
from scanrig.rigging.slicing import crossing_components, slice_mesh, unique_edges
from scanrig.skeleton_def import LANDMARK_NAMES

SCANS = Path(__file__).resolve().parents[2].parent / "shared" / "scans"


def _two_circles(r: float, d: float, n: int = 20000) -> np.ndarray:
    """(p, 3) points of the outline of two overlapping circles of radius r at x = +-d."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = []
    for c in (-d, d):
        p = np.stack([c + r * np.cos(t), np.zeros(n), r * np.sin(t)], 1)
        other = np.hypot(p[:, 0] + c, p[:, 2])          # distance to the other centre
        pts.append(p[other >= r])
    return np.concatenate(pts)


def test_two_lobed_contour_notch_is_exact():
    r, d = 0.08, 0.05
    notch = contour_notch(_two_circles(r, d), d, -d)
    # lobes reach z = +-r at their centres; the midline band |x| < 0.16 d reaches the
    # inner arcs at x = +-0.16 d: z = sqrt(r^2 - (0.84 d)^2)
    expected = (r - np.sqrt(r * r - (0.84 * d) ** 2)) / r
    assert notch == pytest.approx(expected, abs=2e-3)


def test_hands_beside_the_lobes_are_not_their_fronts_on_the_pieces_across_them():
    # both hands hanging in front of the thighs, pieces of their own whose edges enter the
    # lobes' bands (within a quarter of the lobe spacing of their centres) but not the centres
    r, d = 0.08, 0.05
    body = _two_circles(r, d)
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    hands = [np.stack([c + 0.012 * np.cos(t), np.zeros_like(t), 0.12 + 0.012 * np.sin(t)], 1)
             for c in (d + 0.035, -d - 0.035)]
    points = np.concatenate([body] + hands)
    pieces = np.repeat([0, 1, 2], [len(body), len(t), len(t)])
    exact = contour_notch(body, d, -d)
    assert contour_notch(points, d, -d) > 2.0 * exact        # the hands read as the fronts
    own = pieces_across(points, pieces, (d, -d, 0.0))
    assert np.array_equal(own, pieces == 0)
    assert contour_notch(points[own], d, -d) == exact


def test_separate_lobes_have_an_infinite_notch_and_one_circle_none():
    apart = _two_circles(0.05, 0.2)
    assert contour_notch(apart, 0.2, -0.2) == np.inf
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    one = np.stack([0.1 * np.cos(t), np.zeros_like(t), 0.1 * np.sin(t)], 1)
    assert contour_notch(one, 0.05, -0.05) == pytest.approx(0.0, abs=0.05)


def test_coarse_cylinder_cross_section_is_one_piece():
    # six faces around a 0.2 m radius: crossings 0.2 m apart, far more than the 12 mm grid
    v, f = cylinder(0.2, 0.0, 1.0, n_around=6, n_along=4, capped=False)
    s = slice_mesh(v, unique_edges(f), spacing=0.05, origin=0.01)
    assert np.all(np.bincount(s.piece_plane) == 1)
    # each plane links to the next through the edges that cross both
    assert len(s.links) == s.n_planes - 1


def test_crossings_of_edges_sharing_a_vertex_join():
    ends = np.array([[0, 1], [0, 2], [5, 6], [6, 7]])
    piece = crossing_components(ends, np.zeros(4, np.int64), np.arange(4))
    assert piece[0] == piece[1] and piece[2] == piece[3] and piece[0] != piece[2]
    # the same vertices in another plane do not join
    piece = crossing_components(ends, np.array([0, 1, 0, 0]), np.arange(4))
    assert piece[0] != piece[1]


def test_trace_limb_keeps_a_coarse_limb_whole():
    import scipy.sparse as sp
    from scipy.spatial import cKDTree
    v, f = cylinder(0.05, 0.0, 0.6, n_around=6, n_along=4, capped=False)
    e = unique_edges(f)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(v), len(e)))
    lt = trace_limb(v, cKDTree(v), np.array([0.0, 0.02, 0.0]), np.array([0.0, 1.0, 0.0]),
                    step=0.02, slab=0.01, reach=0.15, edges=e, vertex_edges=ve)
    # every section is the whole hexagon: 0.1 m across (vertex to vertex) by 0.087 m
    assert len(lt.centers) > 20
    np.testing.assert_allclose(lt.centers[:, [0, 2]], 0.0, atol=1e-6)
    np.testing.assert_allclose(lt.sizes, 0.5 * (0.1 + 0.1 * np.sqrt(3) / 2), atol=1e-6)


def _limb_with_a_gap(gap: float, beside: bool = False):
    """Two open tubes of radius 40 mm along +Y, 0-0.30 m and (0.30 + gap)-0.70 m: a limb a
    band ``gap`` wide was lost round; with ``beside``, a wide tube (radius 0.12 m, centre
    0.18 m away, its surface 20 mm from the limb's) standing beside it from below its foot
    to 0.65 m, as a thigh or the trunk beside a hand."""
    import scipy.sparse as sp

    parts = [_tube(np.linspace(0.0, 0.30, 31), np.full(31, 0.04)),
             _tube(np.linspace(0.30 + gap, 0.70, 41), np.full(41, 0.04))]
    if beside:
        v, f = _tube(np.linspace(-0.05, 0.65, 71), np.full(71, 0.12), n_around=96)
        parts.append((v + [0.18, 0.0, 0.0], f))
    V, F = _merge(*parts)
    e = unique_edges(F)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))
    return V, e, ve


@pytest.mark.parametrize("beside", [False, True])
def test_trace_limb_bridges_a_lost_band_as_wide_as_it_may(beside):
    """A trace of 10 mm steps from the limb's foot: without a bridge it ends at the gap (its
    last section at 0.29-0.30 m); with a bridge of 50 mm it steps across a 40 mm gap and on
    to the top, whether the gap's planes cut nothing or only a tube beside the limb; a gap
    of 160 mm is more than the bridge and the limb's width (80 mm) along the axis, and
    ends the trace at its foot.  Past the gap it is
    the trace without a bridge: a second gap ends it."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    def trace(gap, bridge):
        V, e, ve = _limb_with_a_gap(gap, beside)
        return trace_limb(V, cKDTree(V), np.array([0.0, 0.005, 0.0]), np.array([0.0, 1.0, 0.0]),
                          step=0.01, slab=0.006, reach=0.15, cell=None, edges=e,
                          vertex_edges=ve, bridge=bridge)

    plain = trace(0.04, 0.0)
    on_limb = np.linalg.norm(plain.centers[:, [0, 2]], axis=1) < 2e-3
    assert 0.29 <= plain.centers[on_limb, 1].max() <= 0.30
    crossed = trace(0.04, 0.05)
    assert crossed.centers[-1, 1] > 0.68
    # every section is the limb's (radius 40 mm about the Y axis), none in the gap
    np.testing.assert_allclose(crossed.sizes, 0.08, atol=2e-3)
    np.testing.assert_allclose(crossed.centers[:, [0, 2]], 0.0, atol=2e-3)
    assert not ((crossed.centers[:, 1] > 0.305) & (crossed.centers[:, 1] < 0.335)).any()
    too_wide = trace(0.16, 0.05)
    assert too_wide.centers[-1, 1] < 0.30
    # a second band lost, 0.50-0.54 m: the trace crosses the first and ends at the second
    V, e, ve = _limb_with_a_gap(0.04, beside)
    keep = ~((V[:, 1] > 0.495) & (V[:, 1] < 0.545) & (np.linalg.norm(V[:, [0, 2]], axis=1) < 0.05))
    e = e[keep[e].all(axis=1)]
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))
    twice = trace_limb(V, cKDTree(V), np.array([0.0, 0.005, 0.0]), np.array([0.0, 1.0, 0.0]),
                       step=0.01, slab=0.006, reach=0.15, cell=None, edges=e, vertex_edges=ve,
                       bridge=0.05)
    on_limb = np.linalg.norm(twice.centers[:, [0, 2]], axis=1) < 2e-3
    assert 0.48 <= twice.centers[on_limb, 1].max() <= 0.50


def _trace(sizes, xs) -> LimbTrace:
    k = len(sizes)
    centers = np.stack([np.asarray(xs, float), np.linspace(0.7, 1.4, k), np.zeros(k)], 1)
    return LimbTrace(centers=centers, normals=np.tile([0.0, 1.0, 0.0], (k, 1)),
                     sizes=np.asarray(sizes, float), points=[np.zeros((1, 3))] * k,
                     merged_at=k)


def test_an_arm_trace_that_runs_on_to_the_midline_is_cut_where_it_joined_the_trunk():
    # an arm's sections (0.09-0.10) up to where the trace joins the trunk (0.19 at `join`),
    # then on over the shoulder (0.17-0.19) to the neck at the midline and up it
    join = HAND_STEPS + 30
    sizes = ([0.02] * HAND_STEPS + [0.09 + 0.01 * (k % 2) for k in range(30)]
             + [0.19, 0.18, 0.17, 0.18, 0.19] + [0.12] * 8)
    xs = [0.2] * (join + 2) + [0.12, 0.04, 0.0] + [0.0] * 8
    cut = _cut_at_join(_trace(sizes, xs), np.abs(np.asarray(xs)) <= 0.05)
    assert len(cut.centers) == join and cut.merged_at == join
    assert np.array_equal(cut.sizes, np.asarray(sizes[:join]))
    # a trace that stays on its side, or whose last section turns into the trunk as it
    # joins it, is left as it is
    whole = _trace(sizes[:join + 2], xs[:join + 2])
    assert _cut_at_join(whole, np.zeros(join + 2, bool)) is whole
    turning = _trace(sizes[:join + 1], xs[:join] + [0.04])
    assert _cut_at_join(turning, np.asarray(xs[:join] + [0.04]) <= 0.05) is turning


def test_a_hanging_arms_trace_ends_at_its_highest_section():
    # up the arm to the armpit's height, then two sections that turned into the trunk:
    # twice the arm's size, their centres lower and on the trunk's side
    k = 40
    sizes = [0.08] * k + [0.165, 0.138]
    xs = [-0.2] * k + [-0.15, -0.09]
    lt = _trace(sizes, xs)
    lt.centers[k:, 1] = lt.centers[k - 1, 1] - np.array([0.006, 0.034])
    up = _up_to_highest(lt)
    assert len(up.centers) == k and up.merged_at == k
    assert np.array_equal(up.centers, lt.centers[:k])
    rising = _trace(sizes[:k], xs[:k])
    assert _up_to_highest(rising) is rising


def test_an_arm_trace_ends_before_a_section_that_steps_off_its_axis():
    # a hanging arm's sections a step apart up its axis, then one whose centre lies 0.088
    # across the axis from the one before (the plane under the armpit met the trunk's side)
    k = HAND_STEPS + 30
    xs = [-0.2] * k + [-0.112, -0.06, -0.04]
    lt = _trace([0.09] * len(xs), xs)
    assert _off_axis_section(lt, 0.02) == k
    # the step across a band the trace bridged is along the axis, however long: kept
    bridged = _trace([0.09] * k, [-0.2] * k)
    bridged.centers[k // 2:, 1] += 0.05
    assert _off_axis_section(bridged, 0.02) == k
    # the hand's sections (the fingers') are not looked at
    fingers = _trace([0.02] * k, [-0.2 + 0.03 * (i % 2) * (i < HAND_STEPS) for i in range(k)])
    assert _off_axis_section(fingers, 0.02) == k


def test_a_placed_fingertip_the_mesh_joins_to_the_thigh_starts_the_arm_a_step_higher(
        monkeypatch):
    """A hanging arm (a tube of radius 15 mm at x = 0.2, its tip a point at y = 0.785) beside
    a thigh (80 mm, its surface 2 mm from the arm's), and one triangle joining the
    fingertip to the thigh, as a scan's mesh fuses a fingertip to the thigh it touches.  The
    plane through the placed fingertip cuts the thigh's ring with it; the two-click arm
    starts a step higher, where the plane cuts the arm alone, and every section is the
    arm's.  Started at the tip itself (no restarts), the trace takes the thigh instead."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    from scanrig.rigging import landmarks
    from scanrig.rigging.segmentation import longest_edges

    H = 1.7
    arm_v, arm_f = _tube(0.79 + 0.01 * np.arange(51), np.full(51, 0.015))
    arm_v = arm_v + [0.2, 0.0, 0.0]
    tip = len(arm_v)                                     # a cone's point closes the bottom
    a = np.arange(32)
    arm_v = np.concatenate([arm_v, [[0.2, 0.785, 0.0]]])
    arm_f = np.concatenate([arm_f, np.stack([(a + 1) % 32, a, np.full(32, tip)], 1)])
    thigh_v, thigh_f = _tube(0.303 + 0.01 * np.arange(71), np.full(71, 0.08))
    thigh_v = thigh_v + [0.2 - 0.015 - 0.002 - 0.08, 0.0, 0.0]
    V, F = _merge((arm_v, arm_f), (thigh_v, thigh_f))
    on_thigh = len(arm_v) + 32 * np.array([48, 49])      # the rings at 0.783 and 0.793
    F = np.concatenate([F, [[tip, on_thigh[0], on_thigh[1]]]])
    e = unique_edges(F)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))
    tree, reach = cKDTree(V), longest_edges(V, e)

    def arm():
        found = landmarks._given_arm(V, tree, e, ve, V[tip], [0.2, 1.2, 0.0], 1.0, H,
                                     v_reach=reach)
        assert found is not None
        return found[1]

    lt = arm()
    assert len(lt.centers) >= 30 and lt.centers[-1, 1] >= 1.19
    assert np.abs(lt.centers[:, [0, 2]] - [0.2, 0.0]).max() < 1e-9
    assert lt.sizes.max() < landmarks.TIP_SECTION * H
    monkeypatch.setattr(landmarks, "TIP_RESTARTS", 0)
    assert np.abs(arm().centers[:, 0] - 0.2).max() > 0.05


def test_a_placed_fingertip_and_armpit_of_an_arm_stretched_sideways_trace_it_to_the_trunk():
    """A horizontal arm (a tube of radius 30 mm along +X at y = 1.4, from x = 0.15 to its
    tip, a point at 0.86), its fingertip and armpit placed (the armpit 30 mm below the arm,
    not 0.1 H: the hanging arm's rule does not apply).  The arm is traced from the fingertip
    along its axis to 0.06 H / 1.7 short of the armpit across the body, every section on
    the axis, and the armpit's height is the arm's centre there, as detection takes a
    T-pose arm's."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    from scanrig.rigging import landmarks
    from scanrig.rigging.segmentation import longest_edges

    H = 1.7
    v, f = _tube(0.15 + 0.01 * np.arange(71), np.full(71, 0.03))
    V = np.column_stack([v[:, 1], 1.4 + v[:, 0], v[:, 2]])     # the tube's axis along +X
    tip = len(V)
    a = np.arange(32) + 70 * 32
    V = np.concatenate([V, [[0.86, 1.4, 0.0]]])
    F = np.concatenate([f, np.stack([a, 70 * 32 + (np.arange(32) + 1) % 32,
                                     np.full(32, tip)], 1)])
    e = unique_edges(F)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))
    tree = cKDTree(V)
    armpit = np.array([0.15, 1.37, 0.0])
    assert armpit[1] <= V[tip, 1] + 0.1 * H
    found = landmarks._given_arm(V, tree, e, ve, V[tip], armpit, 1.0, H,
                                 v_reach=longest_edges(V, e))
    assert found is not None
    t, lt, pit_y, pit, conf = found
    assert np.array_equal(t, V[tip]) and np.allclose(pit, armpit, rtol=0.0, atol=1e-12)
    assert conf == landmarks.GIVEN_ARM_CONFIDENCE
    assert len(lt.centers) >= 60
    assert np.abs(lt.centers[:, 1:] - [1.4, 0.0]).max() < 1e-9
    assert np.all(np.diff(lt.centers[:, 0]) < 0)
    assert 0.21 - 0.01 < lt.centers[-1, 0] < 0.21 and pit_y == pytest.approx(1.4, abs=1e-9)


def test_the_wrist_is_where_the_forearms_narrowest_part_ends_however_the_steps_fall():
    # an arm's section sizes along its trace from the fingertip (m): the fingers, the hand's
    # widest at 0.06, down to a forearm as narrow over 4 cm (0.14-0.18), then wider up to
    # the elbow.  Where the trace's steps fall (they start at the fingertip) must not move
    # the wrist: it is where the sizes have risen WRIST_RISE above the narrowest on the
    # hand's side, 0.1352 on the profile itself (0.08 - 0.5 (x - 0.06) = 1.06 x 0.04), a
    # little nearer the forearm on sizes smoothed over three sections
    knots = [0.0, 0.04, 0.06, 0.14, 0.18, 0.35, 0.60]
    sizes = [0.01, 0.02, 0.08, 0.04, 0.04, 0.06, 0.07]
    wrists = []
    for start in (0.0, 0.0025, 0.005, 0.0075):
        x = start + 0.01 * np.arange(60)
        cum = x - x[0]
        iw, pos = _wrist_on_trace(cum, float(cum[-1]), np.interp(x, knots, sizes))
        assert 0.14 <= cum[iw] + start <= 0.18          # the narrowest section: the forearm's
        wrists.append(start + np.interp(pos, np.arange(60), cum))
    assert np.all(np.abs(np.array(wrists) - 0.1352) < 0.004), wrists
    assert np.ptp(wrists) < 0.0015, wrists


def test_trace_limb_keeps_to_the_limbs_piece():
    """A limb (tube of radius 40 mm along +Y, 0-0.30 m) and, a piece of its own, a wider tube
    (50 mm) slanting away from 15 mm above the limb's end, as the trunk's side beyond a band
    lost round an upper arm at the armpit.  Without the pieces the trace steps onto the
    other tube and follows it; kept to the limb's piece it ends at the limb's end, every
    section on its axis.  Across a 40 mm gap to the limb's far part (another piece, a wider
    tube beside both) the bridged trace still goes on to the top, on the piece beyond."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    c, s = np.cos(-1.2), np.sin(-1.2)
    v, f = _tube(np.linspace(0.0, 0.40, 41), np.full(41, 0.05))
    V, F = _merge(_tube(np.linspace(0.0, 0.30, 31), np.full(31, 0.04)),
                  (v @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
                   + [0.0, 0.315, 0.0], f))
    e = unique_edges(F)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))

    def trace(V, e, ve, pieces, bridge=0.0):
        return trace_limb(V, cKDTree(V), np.array([0.0, 0.005, 0.0]), np.array([0.0, 1.0, 0.0]),
                          step=0.01, slab=0.006, reach=0.15, cell=None, edges=e,
                          vertex_edges=ve, bridge=bridge, vertex_piece=pieces)

    astray = trace(V, e, ve, None)
    assert np.abs(astray.centers[:, 0]).max() > 0.2
    kept = trace(V, e, ve, mesh_components(len(V), F))
    assert 0.29 <= kept.centers[-1, 1] <= 0.30
    np.testing.assert_allclose(kept.centers[:, [0, 2]], 0.0, atol=2e-3)
    V, e, ve = _limb_with_a_gap(0.04, beside=True)
    n_limb = 31 * 32                        # the vertices of the limb's first tube
    pieces = np.zeros(len(V), np.int64)
    pieces[n_limb:n_limb + 41 * 32] = 1
    pieces[n_limb + 41 * 32:] = 2
    crossed = trace(V, e, ve, pieces, bridge=0.05)
    assert crossed.centers[-1, 1] > 0.68
    np.testing.assert_allclose(crossed.centers[:, [0, 2]], 0.0, atol=2e-3)


def test_bridged_adjacency_joins_a_piece_apart_at_its_closest_pair():
    """Pieces nearer than ``gap`` join at every close pair; a piece apart farther than that,
    but within ``reach``, joins at its one closest pair; a speck shorter than ``reach``
    does not."""
    from scipy.sparse.csgraph import connected_components

    from scanrig.rigging.pipeline import bridged_adjacency

    limb = _tube(np.linspace(0.0, 0.30, 31), np.full(31, 0.04))
    hand = _tube(np.linspace(0.34, 0.50, 17), np.full(17, 0.04))      # 40 mm above
    speck = _tube(np.array([0.60, 0.61]), np.full(2, 0.005), n_around=6)
    V, F = _merge(limb, hand, speck)
    plain = bridged_adjacency(V, F, 0.02)
    assert connected_components(plain, directed=False)[0] == 3
    joined = bridged_adjacency(V, F, 0.02, 0.05)
    n, comp = connected_components(joined, directed=False)
    assert n == 2 and comp[0] == comp[len(limb[0])]
    assert (joined - plain).nnz == 2                 # one pair, both ways
    # within ``gap`` a piece joins as before, at every close pair
    near = _tube(np.linspace(0.31, 0.50, 20), np.full(20, 0.04))      # 10 mm above
    V2, F2 = _merge(limb, near)
    assert (bridged_adjacency(V2, F2, 0.02, 0.05) != bridged_adjacency(V2, F2, 0.02)).nnz == 0


def test_scan_in_parts_is_one_body():
    trunk = cylinder(0.15, 0.8, 1.6)
    # one leg 5 mm below the trunk, the other 20 cm below (within its footprint)
    legs = [cylinder(0.06, 0.0, 0.795, center=(-0.08, 0.0)),
            cylinder(0.06, 0.0, 0.6, center=(0.08, 0.0))]
    far = cylinder(0.15, 0.0, 1.6, center=(3.0, 0.0))
    parts = [trunk, *legs, far]
    v = np.concatenate([p[0] for p in parts])
    offs = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    f = np.concatenate([p[1] + o for p, o in zip(parts, offs)])
    comp = mesh_components(len(v), f)
    chosen = body_pieces(v, comp, axis=1)
    picked = np.isin(comp, chosen)
    # the trunk and both legs, not the piece 3 m away
    assert picked[:offs[3]].all() and not picked[offs[3]:].any()
    assert np.ptp(v[picked, 1]) == pytest.approx(1.6)


@pytest.mark.skipif(not SCANS.is_dir(), reason="../shared/scans is absent (a user's clone)")
def test_scan_in_parts_stature_is_the_whole_body():
    import json
    path = SCANS / "female_in_parts_30k.ply"
    ns = normalize_scan(*load_mesh(path))
    truth = json.loads(path.with_suffix(".truth.json").read_text())
    metres = {"m": 1.0, "cm": 0.01, "mm": 0.001}[truth["units"]]
    assert ns.height == pytest.approx(truth["height"] * metres, abs=0.01)


@pytest.mark.skipif(not SCANS.is_dir(), reason="../shared/scans is absent (a user's clone)")
@pytest.mark.parametrize("name", ["female_arms_touching", "female_in_parts_30k",
                                  "heavy_female_thighs_touch", "male_coarse_25k_floor"])
def test_detection_never_refuses_a_body(name):
    ns = normalize_scan(*load_mesh(SCANS / f"{name}.ply"))
    faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
    a = analyse_body(ns.vertices, unique_edges(faces), ns.kept, ns.height)
    # every landmark is either proposed or missing with a reason, never both
    assert set(a.landmarks) | set(a.missing) == set(LANDMARK_NAMES)
    assert not set(a.landmarks) & set(a.missing)
    assert all(isinstance(r, str) and r for r in a.missing.values())
    for lm in a.landmarks.values():
        assert 0.0 <= lm.confidence <= 1.0 and np.isfinite(lm.position).all()


def test_a_ball_is_refused_with_one_line():
    from corpus import icosphere
    v, f = icosphere(4)
    v = v * np.array([250.0, 150.0, 850.0]) + np.array([0.0, 0.0, 850.0])
    with pytest.raises(ScanError, match="not a standing person"):
        normalize_scan(v, f)


@pytest.mark.skipif(not (SCANS / "adult_male_dense.ply").is_file(),
                    reason="../shared/scans is absent (a user's clone)")
def test_one_body_at_four_resolutions_gives_the_same_landmarks():
    """adult_male_dense (394K triangles) decimated to 15K, 30K and 100K: measured median
    distance to the full mesh's landmarks 3-7 mm, largest height difference 14 mm (the
    fingertip: decimation shortens it); held here to 10 mm and 20 mm."""
    import fast_simplification
    v, f = load_mesh(SCANS / "adult_male_dense.ply")
    found = {}
    for n in (15000, 30000, 100000, None):
        if n is None:
            sv, sf = v, f
        else:
            sv, sf = fast_simplification.simplify(v.astype(np.float32), f.astype(np.int32),
                                                  target_count=n)
        ns = normalize_scan(np.asarray(sv, float), np.asarray(sf, np.int64))
        faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
        a = analyse_body(ns.vertices, unique_edges(faces), ns.kept, ns.height)
        assert not a.missing
        # compare in the scan's own frame (each resolution normalises on its own)
        found[n] = {k: ns.frame.to_source(l.position) / 1000.0 for k, l in a.landmarks.items()}
    full = found[None]
    for n in (15000, 30000, 100000):
        d = np.array([np.linalg.norm(found[n][k] - full[k]) for k in full])
        dz = np.array([abs(found[n][k][2] - full[k][2]) for k in full])      # Z up, metres
        assert np.median(d) <= 0.010, (n, np.median(d))
        assert dz.max() <= 0.020, (n, dict(zip(full, dz.round(3))))


#: per landmark, the largest height difference (m) to make_landmarks.py's click allowed on
#: ANY of the 21 shared scans and the sample; measured: crotch 31, hips 30, elbows 25,
#: ankles 16, waist 33 mm, chest 32 (scripts/eval_landmarks.py; the chest 93 mm low on
#: heavy_female_thighs_touch and 68 high on tall_muscular_tpose when it was a share of
#: crotch -> armpits instead of crotch -> acromions)
HEIGHT_LIMITS = {"crotch": 0.045, "left_hip": 0.045, "right_hip": 0.045, "left_elbow": 0.040,
                 "right_elbow": 0.040, "left_ankle": 0.025, "right_ankle": 0.025,
                 "waist": 0.050, "chest": 0.045}
#: per landmark, the largest distance (m) to the click allowed on any of them: the fingertips
#: (the hand's farthest point from the wrist) measured at most 3 mm since the hand's surface
#: takes the mesh's edges beyond the trace's slabs (41-56 mm on four scans before, the
#: T-poses' and male_coarse_25k_floor's)
DISTANCE_LIMITS = {"left_fingertip": 0.010, "right_fingertip": 0.010}


@pytest.mark.skipif(not SCANS.is_dir(), reason="../shared/scans is absent (a user's clone)")
def test_every_shared_scan_detected_near_the_operators_clicks(capsys):
    """All shared scans and the sample: none refused, nothing missing; over every landmark
    the distance to make_landmarks.py's is a median <= 25 mm (measured 18) and p95 <= 80 mm
    (measured 60), and the heights in HEIGHT_LIMITS and the distances in DISTANCE_LIMITS hold
    on every scan."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "eval_landmarks", Path(__file__).resolve().parents[2] / "scripts" / "eval_landmarks.py")
    ev = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ev)
    res = ev.evaluate(ev.default_scans())
    assert not res["refused"] and not res["missing"], (res["refused"], res["missing"])
    d = np.array([r[1] for rows in res["rows"].values() for r in rows])
    assert len(d) == 23 * 21
    assert np.median(d) <= 0.025 and np.percentile(d, 95) <= 0.080
    for name, limit in HEIGHT_LIMITS.items():
        worst = max(res["rows"][name], key=lambda r: abs(r[2]))
        assert abs(worst[2]) <= limit, (name, worst)
    for name, limit in DISTANCE_LIMITS.items():
        worst = max(res["rows"][name], key=lambda r: r[1])
        assert worst[1] <= limit, (name, worst)


def test_what_detection_cannot_find_is_missing_with_a_reason(monkeypatch):
    """The sample with the legs' walk failing and the arms' cues all failing: the legs' and
    arms' landmarks are missing with reasons that name what to place; the head top, toes,
    neck, chest and waist are still proposed."""
    import scanrig.rigging.landmarks as landmarks
    from scanrig.errors import ScanError as _ScanError
    root = Path(__file__).resolve().parents[2]
    ns = normalize_scan(*load_mesh(root / "resources" / "sample_person.ply"))
    faces = ns.faces[ns.kept[ns.faces].all(axis=1)]

    def no_legs(*args, **kwargs):
        raise _ScanError("the legs never show as two pieces up to 0.25 m: legs and feet together")
    monkeypatch.setattr(landmarks, "find_legs", no_legs)
    monkeypatch.setattr(landmarks, "find_arm_tips", lambda *a, **k: {})
    monkeypatch.setattr(landmarks, "_geodesic_arm", lambda *a, **k: None)
    a = analyse_body(ns.vertices, unique_edges(faces), ns.kept, ns.height)
    legs = {"crotch"} | {f"{s}_{n}" for s in ("left", "right") for n in ("hip", "knee", "ankle")}
    arms = {f"{s}_{n}" for s in ("left", "right")
            for n in ("fingertip", "armpit", "acromion", "elbow", "wrist")}
    assert set(a.missing) == legs | arms
    assert "place crotch" in a.missing["left_knee"]
    assert "place left_armpit and left_fingertip" in a.missing["left_elbow"]
    assert {"head_top", "left_toe", "right_toe", "neck", "chest", "waist"} <= set(a.landmarks)
    # the parts not found have empty axes, the trunk's is there
    assert a.axes.left_leg.shape == (0, 3) and a.axes.left_arm.shape == (0, 3)
    assert len(a.axes.trunk) > 10


def _merge(*meshes):
    vs, fs, n = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def test_pelvis_contour_leaves_out_an_arm_against_the_hip_and_a_thumb_beside_it():
    from scanrig.rigging.landmarks import find_pelvis_contour
    from scanrig.rigging.segmentation import LimbTrace, Track
    # a pelvis 0.15 m in radius; on its left an arm (0.03 m) lying against it, a separate
    # mesh; on its right, in front, a thumb outside the pelvis's contour
    pelvis = cylinder(0.15, 0.0, 0.4, n_around=96, capped=False)
    arm = cylinder(0.03, 0.0, 0.4, center=(0.179, 0.0), n_around=24, capped=False)
    thumb = cylinder(0.01, 0.1, 0.3, center=(-0.15, 0.15), n_around=12, capped=False)
    v, f = _merge(pelvis, arm, thumb)
    s = slice_mesh(v, unique_edges(f), spacing=0.01, origin=0.005)
    k = 20
    pieces = s.pieces_in(k)
    own = pieces[np.argmax(s.piece_count[pieces])]     # the pelvis (the arm lies against it)
    trunk = Track(np.array([own]), np.array([k]), s.piece_center[[own]],
                  s.piece_extent[[own]], s.piece_count[[own]])
    y = s.origin + k * s.spacing
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    ring = np.stack([0.179 + 0.03 * np.cos(t), y + 0.004 * np.sin(3 * t), 0.03 * np.sin(t)], 1)
    arms = {"left": LimbTrace(centers=np.array([[0.179, y, 0.0]]), normals=np.array([[0, 1.0, 0]]),
                              sizes=np.array([0.06]), points=[ring], merged_at=1)}
    pts = find_pelvis_contour(s, trunk, y, arms, np.array([0.0, y, 0.0]), edge_length=0.01)
    # the arm's and the thumb's points are out, the pelvis's are in: its sides are the
    # extremes (the arm's contact leaves the pelvis's side just beside it)
    assert pts[:, 0].max() == pytest.approx(0.15, abs=0.004)
    assert pts[:, 0].min() == pytest.approx(-0.15, abs=1e-3)
    np.testing.assert_allclose(np.linalg.norm(pts[:, [0, 2]], axis=1), 0.15, atol=1e-3)
    # without the arm's trace, the arm's piece is outside the contour, but nothing hides
    # it: it would be taken for the hip
    assert find_pelvis_contour(s, trunk, y, {}, np.array([0.0, y, 0.0]),
                               edge_length=0.01)[:, 0].max() > 0.2


def test_contour_points_do_not_move_with_the_vertex_spacing():
    """A cylinder of radius 0.05 m meshed with 12 and with 200 vertices around: the front
    of its contour at a height between two vertex rings, straight ahead of the axis, is
    r in front of it on both (on the coarse one within the sagitta of its facets), and
    the height is the one asked for, not a vertex ring's."""
    from scanrig.rigging.landmarks import plane_contour, ray_contour_hit
    r = 0.05
    for n_around in (12, 200):
        v, f = cylinder(r, 0.0, 0.3, n_around=n_around, n_along=7)
        edges = unique_edges(f)
        y = 0.137                                     # between rings at 0.1 and 0.15
        pts = plane_contour(v, edges, 1, y)
        assert len(pts) >= n_around and np.allclose(pts[:, 1], y)
        c = np.array([0.0, y, 0.0])
        hit = ray_contour_hit(pts, c, np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))
        sagitta = r * (1 - np.cos(np.pi / n_around))
        assert hit[1] == pytest.approx(y)
        assert abs(hit[0]) < 1e-9
        assert r - sagitta - 1e-9 <= hit[2] <= r + 1e-9


@pytest.mark.skipif(not SCANS.is_dir(), reason="../shared/scans is absent (a user's clone)")
def test_one_body_decimated_gives_the_same_joints():
    """Issue 9: adult_female (99K triangles) and the same body decimated to 15K and 30K
    with fast_simplification: every one of the 19 automatic joints within 10 mm of the
    full mesh's (measured max 3.0 mm at 15K, 8.1 at 30K; scripts/eval_resolution.py)."""
    import fast_simplification

    from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model
    from scanrig.rigging.skeleton import place_joints

    def joints(v, f):
        m = build_scan_model(v, f)
        assert not m.missing
        pos = {k: lm.position for k, lm in landmarks_from_model(m).items()}
        return np.array([m.frame.to_source(j) for j in place_joints(pos, m.body)])

    v, f = load_mesh(SCANS / "adult_female.ply")
    full = joints(v, f)
    for n in (15000, 30000):
        sv, sf = fast_simplification.simplify(v.astype(np.float32), f.astype(np.int32),
                                              target_count=n)
        J = joints(np.asarray(sv, float), np.asarray(sf, np.int64))
        d = np.linalg.norm(J - full, axis=1)            # mm: the scan's own units
        assert d.max() <= 10.0, (n, d.round(1))


def _shoulders_and_thick_neck(scale: float = 1.0) -> np.ndarray:
    """(p, 3) surface points of a flat-topped trunk (top y = 1.5, |x| <= 0.2, |z| <= 0.1)
    with a neck cylinder of radius 0.1 up to y = 1.75, all times ``scale`` (a 1.7 m body
    at 1)."""
    g = np.round(np.arange(-0.2, 0.2001, 0.01), 3)
    x, z = np.meshgrid(g, g[(g >= -0.1) & (g <= 0.1)])
    top = np.stack([x.ravel(), np.full(x.size, 1.5), z.ravel()], 1)
    top = top[np.hypot(top[:, 0], top[:, 2]) > 0.1]
    t = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    rings = [np.stack([0.1 * np.cos(t), np.full(72, y), 0.1 * np.sin(t)], 1)
             for y in np.arange(1.5, 1.7501, 0.01)]
    sides = [np.stack([np.full(21, sx), np.full(21, y), np.linspace(-0.1, 0.1, 21)], 1)
             for sx in (-0.2, 0.2) for y in np.arange(1.3, 1.5, 0.01)]
    return scale * np.concatenate([top, *rings, *sides])


@pytest.mark.parametrize("scale", [1.0, 1.6, 0.6])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_acromion_is_the_shoulder_top_not_a_thick_necks_side(sign, scale):
    # the joint 6 cm under the shoulder's top, 5 cm medial of its side: the probe
    # (0.08 H above it) is nearer the neck's side (5 cm, within the 6 cm of stature / 1.7
    # the search used to allow medially) than the shoulder's top (7.6 cm below it)
    V = _shoulders_and_thick_neck(scale)
    H = 1.7 * scale
    joint = scale * np.array([sign * 0.15, 1.44, 0.0])
    probe = joint + np.array([0.0, ACROMION_PROBE * H, 0.0])
    old = V[(sign * (V[:, 0] - joint[0]) > -0.06 * scale) & (V[:, 1] > joint[1])]
    nearest = old[np.argmin(np.linalg.norm(old - probe, axis=1))]
    assert np.hypot(nearest[0], nearest[2]) == pytest.approx(0.1 * scale)   # the neck
    acromion = find_acromion(V, joint, sign, H)
    assert acromion == pytest.approx(scale * np.array([sign * 0.15, 1.5, 0.0]), abs=1e-9)


def test_acromion_without_a_neck_in_reach_is_the_surface_nearest_the_probe():
    V = _shoulders_and_thick_neck()
    V = V[np.hypot(V[:, 0], V[:, 2]) > 0.1 + 1e-6]              # no neck, no wall
    acromion = find_acromion(V, [0.15, 1.44, 0.0], 1.0, 1.7)
    assert acromion == pytest.approx([0.15, 1.5, 0.0], abs=1e-9)
    assert find_acromion(V, [0.15, 1.8, 0.0], 1.0, 1.7) is None   # nothing above the joint


def _tube(ys: np.ndarray, radii: np.ndarray, n_around: int = 32
          ) -> tuple[np.ndarray, np.ndarray]:
    """A tube about the Y axis through rings at heights ``ys`` of radii ``radii``, open at
    both ends."""
    t = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    V = np.concatenate([np.column_stack([r * np.cos(t), np.full(n_around, y), r * np.sin(t)])
                        for y, r in zip(ys, radii)])
    a = np.arange(len(ys) - 1)[:, None] * n_around + np.arange(n_around)[None]
    b = np.arange(len(ys) - 1)[:, None] * n_around + (np.arange(n_around)[None] + 1) % n_around
    F = np.concatenate([np.stack([a, a + n_around, b], -1).reshape(-1, 3),
                        np.stack([b, a + n_around, b + n_around], -1).reshape(-1, 3)])
    return V, F.astype(np.int64)


def test_a_hand_cut_across_is_traced_again_square_to_the_forearm():
    """A hanging forearm (radius 40 mm at y = 0 narrowing to 25 mm at the wrist, y = -0.252)
    and a palm widening to 35 mm over 30 mm below it, cut open 80 mm below the wrist (the
    scanner's volume).  The cut is the palm's breadth wide; a first trace starts on its rim
    tilted 45 degrees (as the half palm tilts it on a scan); the hand end traced again from
    the forearm has sections square to it, as wide as the tube, and the wrist is found on
    them within one step of the narrowing."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    from scanrig.rigging.boundary import HAND_OPENING, boundary_loops, hand_cut_across
    from scanrig.rigging.landmarks import (
        _cut_wrist_on_trace,
        _hand_retraced,
        _trace_profile,
        _wrist_on_trace,
    )
    from scanrig.rigging.segmentation import longest_edges

    H, yw = 1.4, -0.252
    ys = np.round(np.arange(0.0, -0.332 - 1e-9, -0.004), 12)
    radius = np.where(ys >= yw, 0.025 + 0.015 * (ys - yw) / -yw,
                      0.025 + 0.010 * np.minimum((yw - ys) / 0.03, 1.0))
    V, F = _tube(ys, radius)
    e = unique_edges(F)
    ve = sp.csr_matrix((np.ones(2 * len(e), np.int8), (e.ravel(), np.repeat(np.arange(len(e)), 2))),
                       shape=(len(V), len(e)))
    tree, reach, sc = cKDTree(V), longest_edges(V, e), H / 1.7
    tip = V[np.argmin(V[:, 1] + 1e-3 * V[:, 0])]           # on the cut's rim
    tilted = np.array([np.sin(np.radians(45.0)), np.cos(np.radians(45.0)), 0.0])
    first = trace_limb(V, tree, tip, tilted, step=0.01 * sc, slab=0.006 * sc, reach=0.15 * sc,
                       edges=e, vertex_edges=ve, vertex_reach=reach)
    _, cum, L, sizes = _trace_profile(first)
    iw, _ = _wrist_on_trace(cum, L, sizes)
    # the cut: the palm's whole breadth, 70 mm (the 32-gon's opposite vertices), seen from
    # the wrist; closed, no opening
    hand = V[:, 1] < first.centers[iw][1]
    span = hand_cut_across(V, F, hand, first.centers[iw], H, loops=boundary_loops(V, F))
    assert span == pytest.approx(0.070, rel=1e-12) and span > HAND_OPENING * H
    capped = np.concatenate([V, [[0.0, ys[-1], 0.0]]])
    ring = (len(ys) - 1) * 32 + np.arange(32)
    cap = np.column_stack([ring, np.full(32, len(V)), np.roll(ring, -1)])
    assert hand_cut_across(capped, np.concatenate([F, cap]), np.append(hand, True),
                           first.centers[iw], H) is None
    found = _hand_retraced(V, tree, e, ve, reach, first, cum, H)
    assert found is not None
    again, n = found                                   # its first n sections traced again
    assert again.centers[n - 1][1] > yw > again.centers[0][1]
    below = slice(0, n)
    # square to the forearm: within 2 degrees of +Y (it starts along the first trace's
    # axis there, 1.6 degrees off, and turns to the centres'), centres on the axis, sizes
    # the diameter (the 32-gon's extents in the section's basis, vertex to vertex)
    assert np.all(again.normals[below] @ [0.0, 1.0, 0.0] > np.cos(np.radians(2.0)))
    np.testing.assert_allclose(again.centers[below][:, [0, 2]], 0.0, atol=1e-4)
    diameter = 2.0 * np.interp(again.centers[below][:, 1], ys[::-1], radius[::-1])
    np.testing.assert_allclose(again.sizes[below], diameter, rtol=1e-3)
    _, cum2, _, sizes2 = _trace_profile(again)
    _, w_pos = _cut_wrist_on_trace(cum2, sizes2, n)
    i0 = int(np.floor(w_pos))
    wrist = again.centers[i0] + (w_pos - i0) * (again.centers[i0 + 1] - again.centers[i0])
    assert abs(wrist[1] - yw) < 0.01 * sc                 # within one step of the trace
    # (the first trace's, read on its oblique sections, is up the forearm: 16 mm)
    assert first.centers[iw][1] - yw > 0.01 * sc


def test_the_necks_landmark_is_below_the_chins_underside():
    """Planes every 5 mm: a throat whose front is 0.10 m ahead of the axis up to 1.725 m and
    a chin 0.19 m ahead from 1.730 m up.  The neck's band (0.03 down, 0.015 up of 1.739 m)
    reaches the chin, whose front is the most forward: the landmark is the throat's."""
    from types import SimpleNamespace

    from scanrig.rigging.landmarks import CHIN_STEP, _trunk_front
    ys = np.round(np.arange(1.60, 1.80, 0.005), 6)
    front = np.where(ys >= 1.7299, 0.19, 0.10)
    pts = np.array([p for y, f in zip(ys, front) for p in ([0.0, y, f], [0.0, y, -0.05],
                                                           [0.01, y, f - 0.01])])
    s = SimpleNamespace(points=pts)
    axis = np.array([[0.0, 1.5, 0.0], [0.0, 1.9, 0.0]])
    got = _trunk_front(s, axis, 1.739, 1.0, below=True)
    assert got[2] == 0.10 and got[1] < 1.73
    # a throat whose front moves less than CHIN_STEP a plane is left as it is: the most
    # forward point of the band
    gentle = np.where(ys >= 1.7299, 0.10 + 0.5 * CHIN_STEP, 0.10)
    pts = np.array([[0.0, y, f] for y, f in zip(ys, gentle)])
    got = _trunk_front(SimpleNamespace(points=pts), axis, 1.739, 1.0, below=True)
    assert got[2] == 0.10 + 0.5 * CHIN_STEP
