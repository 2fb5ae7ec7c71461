"""Normalise a raw scan: find the body, its units, its up axis and which way it faces.

The result maps the scan into the internal frame (metres, +Y up, subject facing +Z, the
subject's left along +X, feet on y = 0) and says what was dropped (floor plate, stray specks).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.errors import ScanError
from scanrig.frame import UNIT_METRES, Frame
from scanrig.rig import readonly
from scanrig.rigging.slicing import coincident_vertices, grid_components

__all__ = ["MIN_HEIGHT_M", "MAX_HEIGHT_M", "NormalizedScan", "mesh_components", "detect_up",
           "detect_units", "detect_forward", "PIECE_GAP", "ARM_SIDE_RATIO", "ARM_SLABS",
           "side_reach_ratio", "arm_side_ratio", "HEAD_COLUMN", "LEAN_BAND", "LEAN_SLAB",
           "LEAN_SLAB_SHARE",
           "lean",
           "BAND_GAP", "RAISED_ARM_REACH", "PIECE_MIN_SHARE", "SPECK_GAP", "body_pieces",
           "check_body", "normalize_scan"]

#: plausible standing heights of a person, metres: up to the tallest person measured
#: (Robert Wadlow, 2.72 m).  The three units stay apart: a height in mm (500-2800), cm
#: (50-280) or m (0.5-2.8) is read one way only
MIN_HEIGHT_M, MAX_HEIGHT_M = 0.5, 2.8
_AXES = "xyz"


@dataclass(frozen=True)
class NormalizedScan:
    """A scan in the internal frame.

    The arrays are read-only copies after construction.

    Parameters
    ----------
    frame : Frame
        Source -> internal.
    vertices : (n, 3) float64
        Every source vertex, internal frame.
    faces : (m, 3) int64
        The source's faces, each corner at one of the vertices at its coordinates (the
        lowest index: an unwelded triangle soup is joined up; see
        :func:`~scanrig.rigging.slicing.coincident_vertices`).
    kept : (n,) bool
        Vertices of the body.
    component : (n,) int64
        Connected-component index per vertex (0 = the largest); a vertex that coincides
        with another is in that one's component.
    height : float
        Body height in metres.
    dropped : dict of str to int
        What was dropped: ``{"floor": n_vertices, "specks": n, ...}``.
    """
    frame: Frame
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    kept: NDArray[np.bool_]
    component: NDArray[np.int64]
    height: float
    dropped: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", readonly(self.vertices, np.float64))
        object.__setattr__(self, "faces", readonly(self.faces, np.int64))
        object.__setattr__(self, "kept", readonly(self.kept, bool))
        object.__setattr__(self, "component", readonly(self.component, np.int64))


def mesh_components(n_vertices: int, faces: ArrayLike) -> NDArray[np.int64]:
    """Connected components of a triangle mesh, largest first.

    Parameters
    ----------
    n_vertices : int
        The number of vertices n.
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    (n,) int64
        Component labels; 0 is the component with most vertices.  Vertices used by no face
        get their own components.
    """
    f = np.asarray(faces, dtype=np.int64)
    rows = f.ravel()
    cols = np.roll(f, 1, axis=1).ravel()
    adj = sp.coo_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)),
                        shape=(n_vertices, n_vertices)).tocsr()
    _, labels = connected_components(adj, directed=False)
    return _largest_first(labels)


def _largest_first(labels: NDArray[np.integer]) -> NDArray[np.int64]:
    """Component labels renumbered by size, 0 the largest (ties in label order)."""
    counts = np.bincount(labels)
    rank = np.empty_like(counts)
    rank[np.argsort(-counts, kind="stable")] = np.arange(counts.size)
    return rank[labels].astype(np.int64)


def _axis_spread(points: NDArray[np.float64], axis: int) -> float:
    """How spread out the surface is along ``axis``: the share of points *outside* the
    central 30 % of the extent.  Along a standing body's up axis it is large (legs, trunk
    and head all along it); along a T-pose's arm span it is small (only the arms)."""
    c = points[:, axis]
    lo, hi = c.min(), c.max()
    mid = 0.5 * (lo + hi)
    return float(np.mean(np.abs(c - mid) > 0.15 * (hi - lo)))


def _end_area(points: NDArray[np.float64], axis: int, end: int, frac: float = 0.03) -> float:
    """Horizontal bounding-box area of the ``frac`` end band of the extent along ``axis``
    (end=+1 the top, -1 the bottom)."""
    c = points[:, axis]
    lo, hi = c.min(), c.max()
    band = c > hi - frac * (hi - lo) if end > 0 else c < lo + frac * (hi - lo)
    other = [a for a in range(3) if a != axis]
    q = points[band][:, other]
    if len(q) < 3:
        return 0.0
    ext = np.percentile(q, 98, axis=0) - np.percentile(q, 2, axis=0)
    return float(ext[0] * ext[1])


def detect_up(points: NDArray[np.float64]) -> tuple[int, int]:
    """The up direction of a standing person.

    Candidates are the axes whose extent is at least 60 % of the largest; of those the one
    with the widest spread of surface along it; the sign puts the smaller end (the head,
    not the two feet) on top.

    Parameters
    ----------
    points : (n, 3) float64
        The body's points, in any units.

    Returns
    -------
    axis : int
        The up axis, 0, 1 or 2 (x, y, z).
    sign : int
        +1 or -1: up is ``sign`` times that axis.
    """
    ext = np.ptp(points, axis=0)
    cand = [a for a in range(3) if ext[a] >= 0.6 * ext.max()]
    axis = max(cand, key=lambda a: _axis_spread(points, a))
    sign = 1 if _end_area(points, axis, +1) < _end_area(points, axis, -1) else -1
    return axis, sign


def detect_units(height: float) -> str:
    """Units whose conversion makes ``height`` a plausible standing person.

    Parameters
    ----------
    height : float
        The body's height in the scan's units.

    Returns
    -------
    str
        ``"mm"``, ``"cm"`` or ``"m"``: the first that puts the height between MIN_HEIGHT_M
        and MAX_HEIGHT_M.

    Raises
    ------
    ScanError
        When none does.
    """
    for units, m in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
        if MIN_HEIGHT_M <= height * m <= MAX_HEIGHT_M:
            return units
    raise ScanError(
        f"scan is {height:.4g} units tall: not a person in mm, cm or m "
        f"(expected {MIN_HEIGHT_M}-{MAX_HEIGHT_M} m); pass --units if it is one")


def _up_rotation(axis: int, sign: int) -> NDArray[np.float64]:
    """A proper rotation taking source ``sign * axis`` to +Y (rows: internal X, Y, Z in
    source axes).  Forward starts as the scanners' convention (-Y for Z up, +Z for Y up);
    the yaw is fixed afterwards from the feet."""
    up = np.zeros(3)
    up[axis] = sign
    fwd = {2: np.array([0.0, -sign, 0.0]), 1: np.array([0.0, 0.0, sign]),
           0: np.array([0.0, 0.0, 1.0])}[axis]
    return np.stack([np.cross(up, fwd), up, fwd])


def _rot_y(angle: float) -> NDArray[np.float64]:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def detect_forward(points: NDArray[np.float64], height: float) -> NDArray[np.float64]:
    """The horizontal direction the subject faces, from the feet.

    The lateral axis is the principal horizontal direction of the trunk-and-arms part; the
    toes point forward: each foot's front is farther from its shin than its heel is.

    Parameters
    ----------
    points : (n, 3) float64
        Body vertices, Y up, metres, feet near y = min.
    height : float
        The body's height, metres.

    Returns
    -------
    (3,) float64
        Unit horizontal (x, 0, z) direction the subject faces.

    Raises
    ------
    ScanError
        When no feet are found at the bottom of the scan.
    """
    y = points[:, 1] - points[:, 1].min()
    upper = points[(y > 0.45 * height) & (y < 0.85 * height)][:, [0, 2]]
    cov = np.cov((upper - upper.mean(0)).T)
    w, vecs = np.linalg.eigh(cov)
    lateral = vecs[:, 1]
    depth = np.array([-lateral[1], lateral[0]])
    feet = points[y < 0.04 * height][:, [0, 2]]
    shins = points[(y > 0.12 * height) & (y < 0.2 * height)][:, [0, 2]]
    if len(feet) < 10 or len(shins) < 10:
        raise ScanError("no feet found at the bottom of the scan: is it a standing person?")
    # split feet and shins left/right along the lateral axis
    score = 0.0
    for side in (-1, 1):
        fs = feet[np.sign((feet - feet.mean(0)) @ lateral) == side]
        ss = shins[np.sign((shins - shins.mean(0)) @ lateral) == side]
        if len(fs) < 5 or len(ss) < 5:
            continue
        d = (fs - ss.mean(0)) @ depth
        # the toes stick out farther in front than the heel behind
        score += np.percentile(d, 99) + np.percentile(d, 1)
    f2 = depth if score >= 0 else -depth
    return np.array([f2[0], 0.0, f2[1]])


def _bbox_area(q: NDArray[np.float64]) -> float:
    if len(q) < 3:
        return 0.0
    e = np.ptp(q[:, [0, 2]], axis=0)
    return float(e[0] * e[1])


def _fused_floor_top(points: NDArray[np.float64], height: float) -> float | None:
    """Height below which a floor plate joined to the feet lies, or None if there is none.

    points : (n, 3) float64 body vertices, Y up, metres.  A plate is a bottom layer whose
    horizontal box is over four times that of the ankles (3-5 % of the height up); it ends
    where the layers shrink to twice the ankles' box.
    """
    y = points[:, 1]
    y0 = float(y.min())
    ankles = _bbox_area(points[(y > y0 + 0.03 * height) & (y < y0 + 0.05 * height)])
    step = 0.002
    first = _bbox_area(points[y < y0 + step])
    if ankles <= 0 or first < 4.0 * ankles:
        return None
    for t in np.arange(step, 0.03 * height, step):
        band = points[(y >= y0 + t) & (y < y0 + t + step)]
        if _bbox_area(band) < 2.0 * ankles:
            return y0 + t
    return None


#: a piece this close to the body (fraction of the largest piece's longest extent, its
#: height when it holds the body's length) is part of it: scanner software that exports a
#: body in parts leaves gaps of a few mm between them
PIECE_GAP = 0.05
#: one side of the body (hips to shoulders) reaching less than this share of the other side's
#: reach from the head's midline is a missing arm: an arm hanging at the side adds its width
#: (~0.1 of the stature) to a trunk half-width of ~0.1.  Measured as the median, over
#: ARM_SLABS height slabs of the band, of each slab's shorter reach over its longer (so a
#: hand cropped by the scanner's volume, which shortens the farthest reach, costs only the
#: slabs it spans), on the body with its sideways lean (:func:`lean`) taken out.
#: ``scripts/arm_side_ratio.py`` prints it: 0.96-1.00 on the 20 reference scans and 55
#: held-out variants (make_heldout.py seeds 7 and 11), 0.67-0.83 with a hand cropped,
#: 0.89-0.97 tilted 3-6 degrees (make_stress.py; 0.49-0.80 measured about the feet's
#: vertical, which refused a tilted arms-touching body), 0.36 with one arm removed
#: (tests/corpus.py one_arm.ply); the 99th-percentile reach of the whole band used before
#: gave 0.75 to a cropped hand, refused.  The threshold lies between 0.36 and 0.67.
ARM_SIDE_RATIO = 0.6
#: height slabs of the arm band (0.45-0.75 of the head's height) the ratio is a median over
ARM_SLABS = 30
#: the head's column: points within this share of the stature of the midline.  A head's
#: half-width is about 0.045 of the stature (Drillis & Contini's head breadth, 0.09 H), so
#: the column holds the head and a hand raised beside it falls outside.
HEAD_COLUMN = 0.06
#: a gap wider than this share of the head's height (or three of the mesh's longer edges, if
#: more) splits a height band into pieces: arms hang or are raised a few centimetres from
#: the trunk and the head
BAND_GAP = 0.01
#: a side short of an arm below the shoulders still has one when, above the shoulders, it
#: reaches this share of the stature further out than the other side, or its highest point
#: is this share above the head: the arm is raised (an arm held out reaches ~0.4 H past the
#: shoulder; a hand overhead is ~0.1-0.2 H above the head)
RAISED_ARM_REACH = 0.05
#: pieces smaller than this share of the largest do not count towards the stature
PIECE_MIN_SHARE = 0.01
#: a piece with no point this close to the body (metres) is a stray speck and dropped; a
#: nearer one is kept as part of the body (a hand the scanner lost a band of forearm above)
SPECK_GAP = 0.05


def body_pieces(vertices: NDArray[np.float64], component: NDArray[np.int64], axis: int
                ) -> NDArray[np.int64]:
    """The components that make up the body.

    The largest, every sizeable piece whose middle lies within its footprint (above or
    below it), and every sizeable piece within ``PIECE_GAP`` of the largest's longest
    extent of those, or within ``SPECK_GAP`` where that is wider (in the units the sizeable
    pieces' whole extent suggests), repeatedly, so an arm beside a trunk counts; except
    flat plates (a floor).

    Parameters
    ----------
    vertices : (n, 3) float64
        Source frame.
    component : (n,) int64
        Component labels from :func:`mesh_components` (0 the largest).
    axis : int
        The up axis (0, 1 or 2).

    Returns
    -------
    (k,) int64
        Component indices, 0 first.
    """
    counts = np.bincount(component)
    order = np.argsort(component, kind="stable")
    splits = np.searchsorted(component[order], np.arange(counts.size + 1))
    main = vertices[order[splits[0]:splits[1]]]
    # the largest piece's longest extent: its height when it holds the body's length, and
    # still its size when it does not (a band lost right round the body at the shoulders
    # leaves the head and shoulders the largest piece, wider than tall, whose up axis is
    # not yet known)
    h_main = float(np.ptp(main, axis=0).max())
    gap = PIECE_GAP * h_main
    sizeable = np.flatnonzero(counts >= max(PIECE_MIN_SHARE * counts[0], 20))
    if sizeable.size > 1:
        # and at least SPECK_GAP, the distance at which a piece is kept as the body's, in
        # the units the sizeable pieces' whole extent suggests: a band lost right round the
        # body leaves a largest piece smaller than the body, and gaps as wide as the band
        whole = vertices[np.isin(component, sizeable)]
        try:
            units = detect_units(float(np.ptp(whole, axis=0).max()))
        except ScanError:
            units = None
        if units is not None:
            gap = max(gap, SPECK_GAP / UNIT_METRES[units])
    lateral = [a for a in range(3) if a != axis]
    cand = []
    for c in sizeable[1:]:
        q = vertices[order[splits[c]:splits[c + 1]]]
        ext = np.ptp(q, axis=0)
        if ext[axis] < gap and ext[lateral].max() > 3.0 * gap:
            continue                                    # a floor plate
        cand.append((int(c), q))
    # a piece under or over the largest (inside its footprint) is part of the body however
    # far below it lies: a leg exported apart from the trunk
    lo, hi = main[:, lateral].min(axis=0), main[:, lateral].max(axis=0)
    mids = [np.median(q[:, lateral], axis=0) for _, q in cand]
    under = [cq for cq, m in zip(cand, mids) if np.all((m > lo) & (m < hi))]
    chosen = [0] + [c for c, _ in under]
    body = np.concatenate([main] + [q for _, q in under])
    taken = set(chosen)
    cand = [(c, q) for c, q in cand if c not in taken]
    while cand:
        tree = cKDTree(body[:: max(1, len(body) // 20000)])
        near = [(c, q) for c, q in cand
                if float(tree.query(q[:: max(1, len(q) // 2000)], k=1)[0].min()) < gap]
        if not near:
            break
        chosen += [c for c, _ in near]
        body = np.concatenate([body] + [q for _, q in near])
        taken = {c for c, _ in near}
        cand = [(c, q) for c, q in cand if c not in taken]
    return np.array(chosen, dtype=np.int64)


def _central_widths(vertices: NDArray[np.float64], faces: NDArray[np.int64], top: float,
                    mid: float, gap: float, *, bins: int = 100, first: int = 70
                    ) -> NDArray[np.float64]:
    """(bins,) float64 left-right extent of the piece of the body's cross-section that holds
    the midline, at the middle of each height band from ``first`` up: the points where the
    mesh's edges cross that height, split where their x values leave a gap wider than
    ``gap``, and the run nearest ``mid`` kept.  An arm hanging apart from the trunk, or
    raised beside the head, is another run.  NaN below ``first`` and where no edge crosses.

    vertices : (n, 3) float64 internal frame, feet at y = 0; faces : (m, 3) int64, the body's
    faces at or above band ``first`` (others are passed over at no cost but their edges');
    top : the height the bands divide; mid : the midline's x; gap : metres, wider than the
    mesh's edges (crossings of one contour lie at most an edge apart).
    """
    y = vertices[:, 1]
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    # an edge longer than two gaps is no part of a contour's sampling (a degenerate face
    # joining far vertices, a hole's bridge): its crossings would land off the surface
    e = e[np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1) <= 2.0 * gap]
    y0, y1 = y[e[:, 0]], y[e[:, 1]]
    lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
    # every (edge, band) pair where the band's middle height lies within the edge
    b_lo = np.maximum(np.ceil(lo / top * bins - 0.5), first).astype(np.int64)
    b_hi = np.minimum(np.floor(hi / top * bins - 0.5), bins - 1).astype(np.int64)
    count = np.maximum(b_hi - b_lo + 1, 0)
    edge = np.repeat(np.arange(len(e)), count)
    band = np.repeat(b_lo - np.cumsum(count) + count, count) + np.arange(int(count.sum()))
    h = (band + 0.5) / bins * top
    a, b = e[edge, 0], e[edge, 1]
    s = (h - y[a]) / np.where(y[b] != y[a], y[b] - y[a], 1.0)
    x = vertices[a, 0] + s * (vertices[b, 0] - vertices[a, 0])
    order = np.lexsort((x, band))
    band, x = band[order], x[order]
    splits = np.searchsorted(band, np.arange(bins + 1))
    out = np.full(bins, np.nan)
    for k in range(first, bins):
        xs = x[splits[k]:splits[k + 1]]
        if len(xs) < 3:
            continue
        cut = np.flatnonzero(np.diff(xs) > gap) + 1
        run = np.searchsorted(cut, int(np.argmin(np.abs(xs - mid))), side="right")
        bounds = np.r_[0, cut, len(xs)]
        out[k] = xs[bounds[run + 1] - 1] - xs[bounds[run]]
    return out


#: the legs' band the body's lean is measured on, in shares of the stature: above the
#: ankles (0.039 H, Drillis & Contini), so the feet, which point forwards and out and turn
#: with any yaw the facing left, are not in it, and below the knee (0.285 H) and so below
#: any hanging hand (the fingertips hang at about 0.38 H)
LEAN_BAND = (0.06, 0.26)
#: ... in slabs this share of the stature thick
LEAN_SLAB = 0.02
#: a slab of the lean's band counts when it holds at least this share of the median slab's
#: points: fewer are a rim's last vertices, of one leg (a seam band 0.02 H high at 0.25 H cut
#: the top slab of a 2.3 m body down to one vertex, which leant the body 14 degrees and
#: refused it as a missing arm; on the 159 scans at hand, shared, sample, held-out and
#: stress, every slab holds at least 0.46 of the median: chosen between, not fitted)
LEAN_SLAB_SHARE = 0.2


def lean(points: ArrayLike, height: float) -> float:
    """How far the body leans sideways: dx / dy of its midline, fitted on the legs.

    The middle of each slab of the shins (halfway between its leftmost and rightmost
    points), over LEAN_BAND of the stature, fitted by a straight line over the height.  A
    standing body's legs are a mirror pair whatever its arms do, so their middle is the
    midline; a scan tilted sideways (a scanner's turntable or a leaning subject: 3-6
    degrees) leans it by the tilt's tangent.

    Parameters
    ----------
    points : (n, 3) float64
        Body points, internal frame (feet on y = 0).
    height : float
        The stature (metres).

    Returns
    -------
    float
        dx / dy; 0.0 when fewer than three slabs hold points.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    y0, y1 = LEAN_BAND[0] * height, LEAN_BAND[1] * height
    n = round((LEAN_BAND[1] - LEAN_BAND[0]) / LEAN_SLAB)
    low = P[(P[:, 1] >= y0) & (P[:, 1] < y1)]
    k = np.clip(((low[:, 1] - y0) / (LEAN_SLAB * height)).astype(np.int64), 0, n - 1)
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, k, low[:, 0])
    np.maximum.at(hi, k, low[:, 0])
    # a slab holding a small share of the points a slab holds (the rim of a band the
    # scanner lost right round the legs, a few vertices of one leg) does not span both legs
    count = np.bincount(k, minlength=n)
    have = np.isfinite(lo) & (count >= LEAN_SLAB_SHARE * np.median(count[count > 0])) \
        if len(k) else np.isfinite(lo)
    if np.count_nonzero(have) < 3:
        return 0.0
    y = y0 + (np.arange(n)[have] + 0.5) * LEAN_SLAB * height
    return float(np.polyfit(y, 0.5 * (lo[have] + hi[have]), 1)[0])


def _upright(points: NDArray[np.float64], slope: float) -> NDArray[np.float64]:
    """``points`` with the lean ``slope`` (dx / dy) taken out: x less slope * y."""
    out = np.array(points, dtype=np.float64)
    out[:, 0] -= slope * out[:, 1]
    return out


def _midline_x(points: NDArray[np.float64], height: float) -> float:
    """The body's midline x: the middle of what stands on the floor (the feet), which no
    arm's pose moves; the median x of the body when nothing is near the floor."""
    feet = points[points[:, 1] < 0.03 * height, 0]
    return float(0.5 * (feet.min() + feet.max())) if len(feet) >= 5 else float(
        np.median(points[:, 0]))


def _side_reach(points: NDArray[np.float64], mid: float) -> tuple[float, float]:
    """99th-percentile reach of ``points`` to the left (+x) and right of the midline; 0 for
    a side with no point."""
    d = points[:, 0] - mid
    left, right = d[d > 0], -d[d < 0]
    return (float(np.percentile(left, 99)) if len(left) else 0.0,
            float(np.percentile(right, 99)) if len(right) else 0.0)


def side_reach_ratio(points: ArrayLike, mid: float, y0: float, y1: float, *,
                     slabs: int = ARM_SLABS) -> float:
    """How far the body's two sides reach from its midline, the shorter over the longer.

    Parameters
    ----------
    points : (n, 3) float64
        Body points, internal frame.
    mid : float
        The midline's x.
    y0, y1 : float
        The height band measured, cut into ``slabs`` slabs.
    slabs : int
        The number of slabs.

    Returns
    -------
    float
        The median over the slabs holding points on both sides of each slab's shorter
        farthest reach over its longer; 0 when no slab has points on both sides.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    inside = (P[:, 1] >= y0) & (P[:, 1] < y1)
    P = P[inside]
    k = np.minimum(((P[:, 1] - y0) / max(y1 - y0, 1e-12) * slabs).astype(np.int64), slabs - 1)
    d = P[:, 0] - mid
    left = np.zeros(slabs)
    right = np.zeros(slabs)
    np.maximum.at(left, k, np.maximum(d, 0.0))
    np.maximum.at(right, k, np.maximum(-d, 0.0))
    both = (left > 0) & (right > 0)
    if not both.any():
        return 0.0
    return float(np.median(np.minimum(left, right)[both] / np.maximum(left, right)[both]))


def _head_top(P: NDArray[np.float64], mid: float, H: float) -> float:
    """The head's top: the highest point of the midline's column (a raised hand is not)."""
    column = P[np.abs(P[:, 0] - mid) < HEAD_COLUMN * H]
    return float(column[:, 1].max()) if len(column) else H


def arm_side_ratio(scan: NormalizedScan) -> float:
    """The missing-arm measure of a scan: how evenly its two sides reach out.

    :func:`side_reach_ratio` of the body between 0.45 and 0.75 of the head's height, the
    band the arms hang beside (what :func:`check_body` holds to ARM_SIDE_RATIO).

    Parameters
    ----------
    scan : NormalizedScan
        The scan, in the internal frame.

    Returns
    -------
    float
        About 1 for a body with both arms, about 0.5 with one missing.
    """
    P = scan.vertices[scan.kept]
    P = _upright(P, lean(P, scan.height))
    mid = _midline_x(P, scan.height)
    top = _head_top(P, mid, scan.height)
    return side_reach_ratio(_arm_band(P, top), mid, 0.45 * top, 0.75 * top)


def _arm_band(P: NDArray[np.float64], top: float) -> NDArray[np.float64]:
    """The body points beside which the arms hang, 0.45-0.75 of the head's height, at most
    about 50,000 of them (every k-th)."""
    band = P[(P[:, 1] > 0.45 * top) & (P[:, 1] < 0.75 * top)]
    return band[::max(1, len(band) // 50000)]


def check_body(scan: NormalizedScan) -> None:
    """Refuse what is not one standing person, with one line; accept every body.

    Detection's failures on a body (arms against the trunk, touching thighs, an arm raised
    overhead) are never refused here: they become missing landmarks.

    The head is looked for at the top of the midline's column, not at the top of the scan:
    a hand raised above the head is the scan's top.  The neck and the head are measured on
    the piece of each cross-section (edge crossings, so a coarse mesh's sparse vertices do
    not break it) that holds the midline, so an arm raised beside the head does not widen
    the neck.

    Parameters
    ----------
    scan : NormalizedScan
        The scan, in the internal frame.

    Raises
    ------
    ScanError
        When the top of the scan has no head over a narrower neck (a ball, a table, a box),
        when the bottom does not stand on one or two feet (a table's four legs), or when the
        body's two sides differ as much as a missing arm makes them (the rig needs both
        arms).
    """
    H = scan.height
    # measured on the body with its sideways lean taken out (a tilted scan's head and arms
    # lie off the feet's vertical)
    V = _upright(scan.vertices, lean(scan.vertices[scan.kept], H))
    P = V[scan.kept]
    mid = _midline_x(P, H)
    top = _head_top(P, mid, H)
    # a cross-section parts where its crossings leave a gap wider than a few of the mesh's
    # own edges
    f = scan.faces[:: max(1, len(scan.faces) // 20000)]
    edge = np.linalg.norm(V[f[:, 0]] - V[f[:, 1]], axis=1)
    gap = max(BAND_GAP * top, 3.0 * float(np.percentile(edge, 90)) if len(edge) else 0.0)
    up = (V[:, 1] >= 0.7 * top - gap) & scan.kept
    w = _central_widths(V, scan.faces[up[scan.faces].all(axis=1)], top, mid, gap)
    # the head: its widest band in the top 12 % over a neck band at least 15 % narrower
    # (a head is ~0.6 of the shoulders' width and the neck ~0.6 of the head's)
    head_w = np.nanmax(w[88:]) if np.isfinite(w[88:]).any() else np.nan
    i_head = 88 + int(np.nanargmax(w[88:])) if np.isfinite(head_w) else 99
    neck_w = np.nanmin(w[70:i_head]) if np.isfinite(w[70:i_head]).any() else np.nan
    if not (np.isfinite(head_w) and np.isfinite(neck_w) and neck_w < 0.85 * head_w):
        raise ScanError(f"not a standing person: no head over a narrower neck at the top of "
                        f"the scan ({H:.2f} m tall); scan one whole standing person")
    # the feet: one or two pieces on the floor
    foot = P[P[:, 1] < 0.03 * H][:, [0, 2]]
    if len(foot):
        cell = 0.02 * H
        ij = np.floor((foot - foot.min(axis=0)) / cell).astype(np.int64)
        occ = np.zeros(tuple(ij.max(axis=0) + 1), dtype=bool)
        occ[ij[:, 0], ij[:, 1]] = True
        lab, n = grid_components(occ)
        sizes = np.bincount(lab[ij[:, 0], ij[:, 1]])[1:]
        n = int(np.count_nonzero(sizes >= 0.1 * sizes.max()))
        if n > 2:
            raise ScanError(f"not a standing person: {n} separate supports on the floor, "
                            "expected one or two feet")
    # both arms: the surface beside the trunk between the hips and the shoulders, or, for an
    # arm raised to the side or overhead, above the shoulders
    y = P[:, 1]
    band = _arm_band(P, top)
    lw, rw = _side_reach(band, mid)
    if side_reach_ratio(band, mid, 0.45 * top, 0.75 * top) < ARM_SIDE_RATIO:
        short = 0 if lw < rw else 1
        above = P[y >= 0.75 * top]
        reach_above = _side_reach(above[::max(1, len(above) // 50000)], mid)
        highest = P[np.argmax(y)]
        over_head = (y.max() > top + RAISED_ARM_REACH * top
                     and (highest[0] - mid > 0) == (short == 0))
        raised = over_head or reach_above[short] > reach_above[1 - short] + RAISED_ARM_REACH * top
        if not raised:
            side = ("left", "right")[short]
            raise ScanError(f"no {side} arm: the body reaches {min(lw, rw) * 100:.0f} cm to "
                            f"the {side} of its midline and {max(lw, rw) * 100:.0f} cm to the "
                            "other side; scan a person with both arms")


def normalize_scan(vertices: ArrayLike, faces: ArrayLike, *, units: str | None = None,
                   up: str | None = None,
                   progress: Callable[[float, str], None] | None = None) -> NormalizedScan:
    """Find the body in a raw scan and map it into the internal frame.

    The body is the largest piece with every piece near it (:func:`body_pieces`); its
    stature is measured over all of them.  Floor plates and specks are dropped (``kept``
    is False for them), and the subject is turned to face +Z with its feet on y = 0.

    Parameters
    ----------
    vertices : (n, 3) float64
        Source coordinates.
    faces : (m, 3) int64
        Triangle vertex indices.
    units : str, optional
        ``"mm"``, ``"cm"`` or ``"m"``; None to detect from the body's height.
    up : str, optional
        ``"x"``, ``"y"`` or ``"z"`` (optionally ``"-x"`` ...); None to detect.
    progress : callable, optional
        Accepted for the pipeline's uniform signature; not called (normalisation is one
        step).

    Returns
    -------
    NormalizedScan
        Every source vertex in the internal frame, the body's ``kept`` mask, its height and
        what was dropped.

    Raises
    ------
    ScanError
        For what is not one standing person: a largest piece under 500 vertices, a bad
        ``up`` or ``units``, a height outside MIN_HEIGHT_M-MAX_HEIGHT_M, two bodies side
        by side, or what :func:`check_body` refuses.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    # an unwelded export (STL-like soups, texture seams) repeats vertices: join the faces up
    canon = coincident_vertices(v)
    welded = not np.array_equal(canon, np.arange(len(v)))
    if welded:
        f = canon[f]
    comp = mesh_components(len(v), f)
    if welded:                                # the repeats go with the vertex they repeat
        comp = _largest_first(comp[canon])
    main = comp == 0
    if main.sum() < 500:
        raise ScanError(f"largest connected piece of the scan has {int(main.sum())} vertices: "
                        "too small for a body scan")
    if up is None:
        axis, sign = detect_up(v[main])
    else:
        u = up.strip().lower()
        if u.lstrip("+-") not in _AXES:
            raise ScanError(f"--up must be x, y or z (optionally with a sign), got {up!r}")
        axis, sign = _AXES.index(u.lstrip("+-")), (-1 if u.startswith("-") else 1)
    # the body: the largest piece and every piece near it (a scan delivered in parts)
    body_set = body_pieces(v, comp, axis)
    in_body = np.isin(comp, body_set)
    body = v[in_body]
    if up is None and body_set.size > 1:
        first = axis
        axis, sign = detect_up(body)          # the head and feet of the whole body
        if axis != first:
            # the largest piece alone misled the first guess: the pieces again, with the
            # up axis of the whole
            body_set = body_pieces(v, comp, axis)
            in_body = np.isin(comp, body_set)
            body = v[in_body]
            axis, sign = detect_up(body)
    h_src = float(np.ptp(body[:, axis]))
    if units is None:
        units = detect_units(h_src)
    elif units not in UNIT_METRES:
        raise ScanError(f"--units must be mm, cm or m, got {units!r}")
    scale = UNIT_METRES[units]
    height = h_src * scale
    if not (MIN_HEIGHT_M <= height <= MAX_HEIGHT_M):
        raise ScanError(f"body is {height:.3g} m tall in {units}: expected a person of "
                        f"{MIN_HEIGHT_M}-{MAX_HEIGHT_M} m; check --units")

    r_up = _up_rotation(axis, sign)
    p = scale * (v @ r_up.T)
    p_body = p[in_body]

    # two bodies side by side: a large piece that is not part of the body
    counts = np.bincount(comp)
    n_body = int(in_body.sum())
    others = np.setdiff1d(np.flatnonzero(counts > 0.3 * n_body), body_set)
    if others.size:
        raise ScanError(f"scan holds two large separate pieces ({n_body} and "
                        f"{int(counts[others].max())} vertices) far apart: two people? "
                        "scan one person at a time")

    # drop floor plates: pieces flat in y at the bottom, wide horizontally; and specks
    y0 = p_body[:, 1].min()
    kept = in_body.copy()
    dropped = {"floor": 0, "specks": 0}
    if counts.size > 1:
        tree = cKDTree(p_body[:: max(1, len(p_body) // 20000)])
        order = np.argsort(comp, kind="stable")
        splits = np.searchsorted(comp[order], np.arange(counts.size + 1))
        for c in range(1, counts.size):
            if c in body_set:
                continue
            idx = order[splits[c]:splits[c + 1]]
            q = p[idx]
            ext = np.ptp(q, axis=0)
            if ext[1] < 0.02 * height and max(ext[0], ext[2]) > 0.15 * height and \
                    q[:, 1].mean() < y0 + 0.03 * height:
                dropped["floor"] += len(idx)
                continue
            dist, _ = tree.query(q, k=1, distance_upper_bound=SPECK_GAP)
            if np.all(np.isinf(dist)):
                dropped["specks"] += len(idx)
            else:
                kept[idx] = True
    # a floor plate fused to the feet (one piece with the body): a thin layer at the bottom
    # far wider than the ankles above it
    cut = _fused_floor_top(p[kept], height)
    if cut is not None:
        plate = kept & (p[:, 1] < cut)
        dropped["floor"] += int(plate.sum())
        kept &= ~plate
    pk = p[kept]
    # yaw: the subject faces +Z
    fwd = detect_forward(pk, height)
    ang = np.arctan2(fwd[0], fwd[2])          # rotate fwd onto +Z
    r_yaw = _rot_y(-ang)
    rot = r_yaw @ r_up
    p = scale * (v @ rot.T)
    pk = p[kept]
    offset = np.array([-np.median(pk[:, 0]), -pk[:, 1].min(), -np.median(pk[:, 2])])
    # centre on the trunk, not on the arms: the box of the mid-height band
    yk = pk[:, 1] - pk[:, 1].min()
    band = (yk > 0.5 * height) & (yk < 0.6 * height)
    if band.sum() > 10:
        offset[[0, 2]] = -0.5 * (pk[band][:, [0, 2]].min(0) + pk[band][:, [0, 2]].max(0))
    frame = Frame(rotation=rot, scale=scale, offset=offset, units=units,
                  up=("" if sign > 0 else "-") + _AXES[axis])
    scan = NormalizedScan(frame=frame, vertices=p + offset, faces=f, kept=kept, component=comp,
                          height=height, dropped=dropped)
    check_body(scan)
    return scan
