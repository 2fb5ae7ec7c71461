"""Split a body into head-and-torso, two arms and two legs from where its slices branch.

Horizontal slices (:mod:`scanrig.rigging.slicing`) are walked from the floor up for the legs (two
pieces that become one at the crotch) and from the top of the head down for the trunk (one
piece that becomes three below the armpits: torso and arms).  An arm that is nearly
horizontal (a T-pose) is cut along its length by horizontal slices, so it is traced again
with slices across its own axis (:func:`trace_limb`), which is how its medial axis and
armpit are found.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from scanrig.arrays import csr_rows
from scanrig.errors import ScanError
from scanrig.geometry import goes_round
from scanrig.rigging.normalize import SPECK_GAP
from scanrig.rigging.slicing import (Slices, crossing_components, grid_components,
                                     grid_neighbours, plane_basis)

__all__ = ["SIDES", "Track", "LimbTrace", "Segmentation", "find_legs", "NOTCH_DROP",
           "NOTCH_START", "NOTCH_PLATEAU", "NOTCH_BLEND", "NOTCH_END", "contour_notch",
           "notch_length", "notch_top", "pieces_across",
           "find_trunk", "find_arm_tips", "trace_limb", "longest_edges"]

#: the body's two sides, left (+X) first
SIDES: tuple[str, ...] = ("left", "right")


@dataclass(frozen=True)
class Track:
    """A chain of slice pieces followed through consecutive planes.

    Parameters
    ----------
    pieces : (k,) int64
        Piece index per plane (-1 where the plane had none: a seam gap).
    planes : (k,) int64
        Plane indices.
    centers : (k, 3) float64
        Piece centres (bounding-box centre on the plane).
    extents : (k, 2) float64
        In-plane bounding-box sizes.
    counts : (k,) int64
        Points per piece.
    """
    pieces: NDArray[np.int64]
    planes: NDArray[np.int64]
    centers: NDArray[np.float64]
    extents: NDArray[np.float64]
    counts: NDArray[np.int64]


@dataclass(frozen=True)
class LimbTrace:
    """A limb traced from its tip with slices across its own axis.

    Parameters
    ----------
    centers : (k, 3) float64
        Cross-section centres, tip first.
    normals : (k, 3) float64
        Slice normals (local axis direction, pointing to the body).
    sizes : (k,) float64
        Cross-section size (mean of the two in-plane extents).
    points : list of (j, 3) float64
        Cross-section points (for landmark searches).
    merged_at : int
        Index of the first cross-section that joined the trunk (armpit), or k.
    """
    centers: NDArray[np.float64]
    normals: NDArray[np.float64]
    sizes: NDArray[np.float64]
    points: list[NDArray[np.float64]] = field(repr=False)
    merged_at: int

    def head(self, k: int) -> LimbTrace:
        """The trace's first ``k`` sections (tip first), joined to the trunk by ``k``.

        Parameters
        ----------
        k : int
            How many sections to keep.

        Returns
        -------
        LimbTrace
            Its sections ``[:k]``, ``merged_at`` at most ``k``.
        """
        return LimbTrace(centers=self.centers[:k], normals=self.normals[:k],
                         sizes=self.sizes[:k], points=self.points[:k],
                         merged_at=min(self.merged_at, k))


@dataclass(frozen=True)
class Segmentation:
    """Body parts found by slicing.

    Parameters
    ----------
    height : float
        Stature, metres.
    crotch_y : float
        Height where the legs join the trunk.
    armpit_y : dict of str to float
        Side -> height where that arm joins the trunk.
    legs : dict of str to Track
        Side -> the leg, from the floor up to the crotch.
    trunk : Track
        The trunk, from the top of the head down to the crotch.
    arms : dict of str to LimbTrace
        Side -> the arm, from the fingertip up to the armpit and a little beyond.
    tpose : bool
        The arms were traced across their axis because they are near horizontal.
    slices : Slices
        The horizontal slices the parts were found in.
    """
    height: float
    crotch_y: float
    armpit_y: dict[str, float]
    legs: dict[str, Track]
    trunk: Track
    arms: dict[str, LimbTrace]
    tpose: bool
    slices: Slices = field(repr=False)


def _track(s: Slices, start_plane: int, start_center: NDArray[np.float64], step: int,
           stop_plane: int, radius: float, *, max_gap: int = 4, exclude=None,
           steady: bool = False, bridge: float = 0.0) -> Track:
    """Follow the piece nearest to the running centre from ``start_plane`` towards
    ``stop_plane`` (inclusive), stepping ``step`` (+1 up, -1 down).  Planes with no piece
    within ``radius`` are gaps (seams); after ``max_gap`` of them in a row the track ends.

    steady : a piece much wider than the recent ones (the trunk where horizontal arms join
    it) does not move the running centre, and the track records the running centre there.
    bridge : metres; when > 0, a gap may also span as many planes as ``bridge`` plus the
    width of the track's recent pieces (a band the scanner lost right round a limb: a band
    square to a slanted limb spans its width more of the height), once the track holds five
    pieces; and across a gap the piece may lie as much farther than ``radius`` as the gap
    is high (a limb slanted up to 45 degrees from the planes' normal: a forearm bent forward
    below a band at the elbow).
    """
    by_plane = _pieces_by_plane(s)
    c = np.asarray(start_center, dtype=np.float64)
    rows = []
    widths: list[float] = []
    gap = 0
    for k in range(start_plane, stop_plane + step, step):
        cand = by_plane.get(k)
        every = cand
        best = -1
        if cand is not None and cand.size:
            if exclude is not None:
                cand = cand[~np.isin(cand, exclude)]
            if cand.size:
                d = np.linalg.norm((s.piece_center[cand] - c)[:, [0, 2]], axis=1)
                bridging = bridge > 0.0 and gap and len(rows) >= 5
                reach = radius + (gap + 1) * s.spacing if bridging else radius
                if steady:
                    # a piece whose box holds the running centre is the trunk, even when
                    # an arm joined to it pulls its centre aside; one that does not must be
                    # close (no jumping sideways onto an arm)
                    inside = _boxes_hold(s, cand, c)
                    d = np.where(inside, 0.0, np.where(d <= 0.5 * radius, d, np.inf))
                j = int(np.argmin(d))
                if d[j] <= reach:
                    best = int(cand[j])
        if best < 0:
            gap += 1
            if bridge > 0.0 and exclude is not None and every is not None and _boxes_hold(
                    s, every[np.isin(every, exclude)], c).any():
                break                   # the limb joined to the trunk or a leg: no band
            if gap > max_gap:
                if not (bridge > 0.0 and len(rows) >= 5):
                    break
                if gap > _band_planes(s, [r[0] for r in rows], bridge):
                    break
            continue
        gap = 0
        w = float(s.piece_extent[best].max())
        ref = float(np.median(widths[-20:])) if len(widths) >= 5 else np.inf
        if steady and w > 1.8 * ref:
            center = np.array([c[0], s.piece_center[best, 1], c[2]])
        else:
            center = s.piece_center[best].copy()
            widths.append(w)
        c = center
        rows.append((best, k, center))
    if not rows:
        z = np.zeros((0,))
        return Track(z.astype(np.int64), z.astype(np.int64), np.zeros((0, 3)), np.zeros((0, 2)),
                     z.astype(np.int64))
    p = np.array([r[0] for r in rows])
    return Track(pieces=p, planes=np.array([r[1] for r in rows]),
                 centers=np.array([r[2] for r in rows]),
                 extents=s.piece_extent[p], counts=s.piece_count[p])


def _boxes_hold(s: Slices, pieces: NDArray[np.int64], c: NDArray[np.float64]
                ) -> NDArray[np.bool_]:
    """(j,) bool: whether each piece's box holds the point ``c`` (x and z)."""
    if not len(pieces):
        return np.zeros(0, dtype=bool)
    half = 0.5 * _extent3(s, pieces)[:, [0, 2]]
    return np.all(np.abs((s.piece_center[pieces] - c)[:, [0, 2]]) <= half, axis=1)


def _band_planes(s: Slices, pieces: list[int], bridge: float) -> int:
    """The most planes in a row a limb's walk may find nothing of it: a band the scanner
    lost right round it, ``bridge`` wide, plus the limb's width (a band square to a slanted
    limb spans that much more of the height), the median of its last ten ``pieces``'."""
    recent = pieces[-10:]
    width = float(np.median(s.piece_extent[recent].max(axis=1))) if recent else 0.0
    return int(np.ceil((bridge + width) / s.spacing))


def _pieces_by_plane(s: Slices) -> dict[int, NDArray[np.int64]]:
    order = np.argsort(s.piece_plane, kind="stable")
    planes, starts = np.unique(s.piece_plane[order], return_index=True)
    ends = np.append(starts[1:], order.size)
    return {int(k): order[a:b] for k, a, b in zip(planes, starts, ends)}


def find_legs(s: Slices, height: float) -> tuple[dict[str, Track], float, float]:
    """Track both legs from the floor up to the crotch.

    Parameters
    ----------
    s : Slices
        The body's horizontal slices.
    height : float
        Stature, metres.

    Returns
    -------
    legs : dict of str to Track
        Side -> the leg's track, floor up.
    crotch_y : float
        The crotch's height.
    contrast : float
        The notch's contrast there: how much deeper the notch between the thighs is below
        the crotch than above it, in lobe depths (the crotch's evidence).

    Raises
    ------
    ScanError
        When no plane up to 15 % of the height shows the legs as two pieces, when the two
        legs never join, or when they join outside 30-65 % of the height.
    """
    by_plane = _pieces_by_plane(s)
    k0 = min(by_plane)
    # the two biggest pieces a little above the floor (the soles are holes); feet that touch
    # each other make one piece there, so look higher up the shins (to 15 % of the height)
    first = k0 + max(1, int(round(0.03 * height / s.spacing)))
    for probe in range(first, k0 + int(round(0.15 * height / s.spacing)) + 1):
        cand = by_plane.get(probe, np.zeros(0, np.int64))
        big = cand[s.piece_count[cand] >= 0.2 * s.piece_count[cand].max()] if cand.size else cand
        if big.size == 2:
            break
    else:
        raise ScanError(f"the legs never show as two pieces up to {0.15 * height:.2f} m: "
                        "legs and feet together")
    a, b = big[np.argsort(-s.piece_center[big, 0])]        # left (+x) first
    top = max(by_plane)

    def max_gap(side: str) -> int:
        """The most planes in a row a leg may have no piece in: a band the scanner lost
        right round a shin or a thigh, as wide as normalisation keeps a piece apart
        (SPECK_GAP)."""
        return _band_planes(s, [r[0] for r in rows[side]], SPECK_GAP)

    radius = 0.12 * height / 1.7
    centers = {"left": s.piece_center[a].copy(), "right": s.piece_center[b].copy()}
    rows: dict = {"left": [], "right": []}
    gaps = {"left": 0, "right": 0}
    crotch_k = None
    for k in range(probe, top + 1):
        cand = by_plane.get(k, np.zeros(0, np.int64))
        if cand.size:
            # a piece whose in-plane box holds both legs' running centres: the crotch
            lo = s.piece_center[cand] - 0.5 * _extent3(s, cand) - 0.02
            hi = s.piece_center[cand] + 0.5 * _extent3(s, cand) + 0.02
            both = np.ones(cand.size, bool)
            for c in centers.values():
                both &= np.all((c[[0, 2]] >= lo[:, [0, 2]]) & (c[[0, 2]] <= hi[:, [0, 2]]), 1)
            both &= s.piece_count[cand] >= 10
            if both.any():
                crotch_k = k
                break
        for side in SIDES:
            if not cand.size:
                gaps[side] += 1
                continue
            d = np.linalg.norm((s.piece_center[cand] - centers[side])[:, [0, 2]], axis=1)
            j = int(np.argmin(d))
            if d[j] <= radius:
                centers[side] = s.piece_center[cand[j]].copy()
                rows[side].append((int(cand[j]), k))
                gaps[side] = 0
            else:
                gaps[side] += 1
        # (the limit only where a gap is open: measuring it at every plane cost 13 ms a scan)
        if any(gaps[side] and gaps[side] > max_gap(side) for side in SIDES):
            break
    if crotch_k is None:
        raise ScanError("the two legs never join: no crotch found; is this one person?")
    legs = {}
    for side in SIDES:
        p = np.array([r[0] for r in rows[side]], dtype=np.int64)
        legs[side] = Track(p, np.array([r[1] for r in rows[side]], dtype=np.int64),
                           s.piece_center[p], s.piece_extent[p], s.piece_count[p])
    # touching thighs join in one piece below the crotch: the crotch is the top of the
    # notch between them
    xl = float(np.median(legs["left"].centers[-10:, 0])) if len(rows["left"]) else 0.05
    xr = float(np.median(legs["right"].centers[-10:, 0])) if len(rows["right"]) else -0.05
    crotch_k, contrast = notch_top(s, crotch_k, xl, xr, height)
    crotch_y = s.origin + (crotch_k - 0.5) * s.spacing
    if not (0.3 * height < crotch_y < 0.65 * height):
        raise ScanError(f"legs join at {crotch_y / height:.0%} of the height, expected "
                        "30-65 %: not a standing person?")
    return legs, crotch_y, contrast


#: a contour's notch (front plus back, in units of its lobes' depth) has dropped off when
#: it is below this share of the notch's running level between the thighs
NOTCH_DROP = 0.5
#: the crotch is where the notch starts to drop: the last plane still above this share
NOTCH_START = 0.9
#: touching thighs keep a steady notch over this height (fraction of stature, ~5 cm) at
#: least; a thigh gap closing at the crotch loses its notch within 2-3 cm (measured on
#: adult_male and heavy_female_thighs_touch)
NOTCH_PLATEAU = 0.03
#: a notch holding between NOTCH_DROP -/+ half this share of its start level one plateau
#: up is neither a gap closing nor touching lobes for sure: the two tops are blended
#: (the leg notches measured hold 0.17-0.30 for a gap and about 0.7 touching, clear of it)
NOTCH_BLEND = 0.2


def contour_notch(points: NDArray[np.float64], left_x: float, right_x: float) -> float:
    """Depth of the re-entrant notch of a two-lobed horizontal contour.

    The paper's criterion: a concave notch between two lobes within one contour.  The
    lobes' front (max z) and back (min z) are those of the points within a quarter of the
    lobe spacing of each centre; the notch is how far the midline's front and back lie
    inside the lower of the lobes' fronts and the higher of their backs, summed, in units
    of the lobes' mean depth.

    Parameters
    ----------
    points : (p, 3) float64
        Contour points of one plane.
    left_x, right_x : float
        The lobes' centres along x.

    Returns
    -------
    float
        The notch's depth in lobe depths: +inf for two separate lobes (nothing on the
        midline, or a lobe with no points); about 0 for one convex contour.
    """
    gap = float(left_x - right_x)
    x = points[:, 0]
    lobes = []
    for c in (left_x, right_x):
        q = points[np.abs(x - c) < 0.25 * abs(gap), 2]
        if q.size == 0:
            return np.inf
        lobes.append((q.max(), q.min()))
    mid = points[np.abs(x - 0.5 * (left_x + right_x)) < 0.08 * abs(gap), 2]
    if mid.size == 0:
        return np.inf
    depth = 0.5 * sum(f - b for f, b in lobes)
    front = min(lobes[0][0], lobes[1][0]) - mid.max()
    back = mid.min() - max(lobes[0][1], lobes[1][1])
    return float((front + back) / max(depth, 1e-9))


def pieces_across(points: NDArray[np.float64], pieces: NDArray[np.int64],
                  xs: Iterable[float]) -> NDArray[np.bool_]:
    """(p,) bool: the points whose piece reaches across one of the x positions ``xs``.

    The crotch's notch is read on the legs' own pieces and the one joining them, each of
    which reaches across a thigh's centre or the midline; a hand hanging beside the thigh
    is a piece of its own that does neither, and its edge entering a lobe's band would
    otherwise stand in for the lobe's front or back (:func:`contour_notch`).

    Parameters
    ----------
    points : (p, 3) float64
        Contour points (any number of planes).
    pieces : (p,) int
        Each point's piece.
    xs : iterable of float
        The x positions.

    Returns
    -------
    (p,) bool
        True for the points of a piece whose x range holds one of ``xs``.
    """
    if len(points) == 0:
        return np.zeros(0, bool)
    _, inv = np.unique(pieces, return_inverse=True)
    lo = np.full(inv.max() + 1, np.inf)
    hi = np.full(inv.max() + 1, -np.inf)
    np.minimum.at(lo, inv, points[:, 0])
    np.maximum.at(hi, inv, points[:, 0])
    keep = np.zeros(len(lo), bool)
    for x in xs:
        keep |= (lo <= x) & (hi >= x)
    return keep[inv]


def notch_top(s: Slices, start_plane: int, left_x: float, right_x: float, height: float,
              *, decide_a_plateau_up: bool = True) -> tuple[float, float]:
    """Walk up while the slices' contours keep a notch between the thighs.

    With a gap between the thighs the notch drops within a few planes of the start; with
    touching thighs the single contour stays two-lobed up to the crotch.
    ``decide_a_plateau_up=False`` keeps the earlier rule (a gap closing is a notch that
    halves within a plateau's height of the start, judged plane by plane against its
    running level), which the armpit of an arm against the trunk still uses: on the
    reference scans the rule above puts those armpits 40-60 mm lower and the chest with
    them (female_arms_close, female_in_parts_30k), so the change is made for the crotch
    only, whose notch profiles were measured (see NOTCH_BLEND).

    Parameters
    ----------
    s : Slices
        The body's horizontal slices.
    start_plane : int
        Where one piece first holds both legs.
    left_x, right_x : float
        The two lobes' (thighs') centres along x.
    height : float
        Stature, metres.
    decide_a_plateau_up : bool
        The rule above (True, the crotch's) or the earlier plane-by-plane rule (False).

    Returns
    -------
    plane : float
        The last plane before the notch drops off, fractional where the two readings below
        are blended.
    contrast : float
        The notch's contrast: its level below minus above that plane.
    """
    order = np.argsort(s.plane, kind="stable")
    planes = s.plane[order]
    top = start_plane + int(round(0.3 * height / s.spacing))
    if decide_a_plateau_up:
        # the crotch's lobes are the legs' own pieces and the one joining them (the
        # armpit's, an arm against the trunk, read every piece, as measured)
        span = order[(planes >= start_plane) & (planes <= top)]
        order = span[pieces_across(s.points[span], s.piece[span],
                                   (left_x, right_x, 0.5 * (left_x + right_x)))]
        planes = s.plane[order]
    bounds = np.searchsorted(planes, np.arange(start_plane, top + 2))
    notch = np.array([contour_notch(s.points[order[a:b]], left_x, right_x) if b > a else np.inf
                      for a, b in zip(bounds[:-1], bounds[1:])])
    notch = np.minimum(notch, 2.0)                  # separate lobes: a notch of 2 depths
    plateau = int(round(NOTCH_PLATEAU * height / s.spacing))
    if not decide_a_plateau_up:
        # a notch lost within half a plateau is the gap closing (the start is the top);
        # one held over one and a half, lobes lying against each other (its length is);
        # in between the two are blended, so the top follows the profile continuously
        # instead of jumping a plateau's height where the length crosses a threshold
        length, level, above = notch_length(notch)
        weight = float(np.clip(length / max(plateau, 1) - 0.5, 0.0, 1.0))
        return start_plane + weight * max(length - 1.0, 0.0), level - above
    if len(notch) < plateau + 2:
        return start_plane, 0.0
    # a gap between the thighs closing at the crotch (where the pieces joined) loses its
    # notch steadily: one plateau's height up it has lost half its level; touching thighs
    # still hold it there.  Deciding on the level a plateau up (not on the plane where the
    # notch first halves, which a slowly fading notch reaches at any plane of that
    # stretch) keeps the decision away from its threshold whatever the mesh's resolution;
    # a notch that fades at about that rate is in between, and gets the two answers
    # blended by how far it holds (so a slightly different mesh moves the top a little,
    # not a plateau's height at once)
    start = float(np.median(notch[:3]))
    held = float(np.median(notch[plateau - 1:plateau + 2]))
    ratio = held / max(start, 1e-9)
    gap_closing = (start_plane, start - held)
    weight = float(np.clip((ratio - NOTCH_DROP) / NOTCH_BLEND + 0.5, 0.0, 1.0))
    if weight == 0.0:
        return gap_closing
    touching = (start_plane, 0.0)
    for i in range(plateau, len(notch)):
        level = float(np.median(notch[max(0, i - 10):i]))
        if notch[i] < NOTCH_DROP * level:
            j = i
            while j > 0 and notch[j - 1] < NOTCH_START * level:
                j -= 1
            above = float(np.median(notch[i:i + 4]))
            touching = (start_plane + max(j - 1, 0), level - above)
            break
    if weight == 1.0:
        return touching
    return (gap_closing[0] + weight * (touching[0] - gap_closing[0]),
            gap_closing[1] + weight * (touching[1] - gap_closing[1]))


#: the notch's profile has ended where it holds less than this share of its start level
NOTCH_END = 0.25


def notch_length(notch: NDArray[np.float64]) -> tuple[float, float, float]:
    """How many planes a notch profile holds its start level, as an equivalent length.

    The profile, divided by its start level (the median of its first three planes) and
    clipped to [0, 1], is summed up to where it has ended (its three-plane running median
    below NOTCH_END), the planes between NOTCH_END and twice it tapered to nothing.  A notch that holds fully for d planes and then vanishes gives d; one
    that fades linearly gives the height where it has halved, averaged over every plane of
    the fade instead of read at the one plane that first drops below a threshold (which,
    on a notch fading over several centimetres, any plane of the fade can be: its height
    then moved by 30-45 mm between remeshings of one body, heavy_female_thighs_touch's
    armpits).

    Parameters
    ----------
    notch : (m,) float64
        The notch's depth per plane, from the first plane up (:func:`contour_notch`,
        capped).

    Returns
    -------
    length : float
        The equivalent length, in planes (0 for an empty or non-positive profile).
    level : float
        The start level.
    above : float
        The notch's median level over the four planes above the length.
    """
    if notch.size == 0:
        return 0.0, 0.0, 0.0
    level = float(np.median(notch[:3]))
    if not level > 0.0:
        return 0.0, level, level
    f = np.clip(notch / level, 0.0, 1.0)
    padded = np.pad(f, 1, mode="edge")            # three-plane running median
    run = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    ended = np.flatnonzero(run < NOTCH_END)
    end = int(ended[0]) if ended.size else f.size
    # planes fading towards the end count less and less (none at NOTCH_END), so the
    # length does not jump by a plane's share where the end moves by a plane
    taper = np.clip(run[:end] / NOTCH_END - 1.0, 0.0, 1.0)
    length = float((f[:end] * taper).sum())
    i = int(np.ceil(length))
    above = float(np.median(notch[i:i + 4])) if i < notch.size else float(notch[-1])
    return length, level, above


def _extent3(s: Slices, pieces: NDArray[np.int64]) -> NDArray[np.float64]:
    """(j, 3) axis-aligned extents of horizontal pieces (y extent 0)."""
    e = np.abs(s.piece_extent[pieces][:, :, None] * s.basis[None]).sum(axis=1)
    return e


def find_trunk(s: Slices, height: float, crotch_y: float,
               legs: dict[str, Track] | None = None) -> Track:
    """Track the trunk between the crotch and the top of the head.

    The walk goes up from the crotch, where the trunk is the one piece holding both legs,
    following the piece nearest the running centre: beside the arms (scanner stance) that is
    the torso, and where horizontal arms join it (a T-pose) the joined piece is still
    centred on the body.  Gaps (seams, holes) of a few planes are stepped over.  Where the
    walk up loses the trunk before the head, a walk down from the head supplies the part
    above.

    Parameters
    ----------
    s : Slices
        The body's horizontal slices.
    height : float
        Stature, metres.
    crotch_y : float
        The crotch's height.
    legs : dict of str to Track, optional
        The legs (:func:`find_legs`): the walk starts between their top centres, else on
        the vertical axis at the crotch.

    Returns
    -------
    Track
        The trunk, top first.
    """
    by_plane = _pieces_by_plane(s)
    top = max(by_plane)
    kc = int(round((crotch_y - s.origin) / s.spacing))
    if legs:
        start_c = 0.5 * (legs["left"].centers[-1] + legs["right"].centers[-1])
    else:
        start_c = np.array([0.0, crotch_y, 0.0])
    k0 = min((k for k in by_plane if k >= kc), default=kc)
    radius = 0.12 * height / 1.7
    up = _track(s, k0, start_c, +1, top, radius, max_gap=12, steady=True)
    r = slice(None, None, -1)
    up = Track(up.pieces[r], up.planes[r], up.centers[r], up.extents[r], up.counts[r])
    if up.planes.size and up.planes[0] >= top - int(0.05 * height / s.spacing):
        return up
    # the walk up lost the trunk (arms joined to it, a hole): walk down from the head
    # and keep its part above where the walk up ended
    cand = by_plane[top]
    start = cand[np.argmax(s.piece_count[cand])]
    down = _track(s, top, s.piece_center[start], -1, kc, radius, max_gap=12, steady=True)
    if not up.planes.size:
        return down
    above = down.planes > up.planes[0]
    return Track(np.concatenate([down.pieces[above], up.pieces]),
                 np.concatenate([down.planes[above], up.planes]),
                 np.concatenate([down.centers[above], up.centers]),
                 np.concatenate([down.extents[above], up.extents]),
                 np.concatenate([down.counts[above], up.counts]))


def find_arm_tips(s: Slices, trunk: Track, crotch_y: float, height: float,
                  legs: dict[str, Track] | None = None) -> dict[str, tuple[int, Track]]:
    """Find the arms hanging down (scanner stance, A-pose).

    Below the armpit the trunk's slice splits off one piece per side; the first plane, down
    the trunk, with a piece beside it on a side that then continues down as long as an arm
    is that side's armpit.

    Parameters
    ----------
    s : Slices
        The body's horizontal slices.
    trunk : Track
        The trunk (:func:`find_trunk`).
    crotch_y : float
        The crotch's height.
    height : float
        Stature, metres.
    legs : dict of str to Track, optional
        The legs, whose pieces an arm's track may not take.

    Returns
    -------
    dict of str to (int, Track)
        Side -> (armpit plane, Track of the arm going down to the fingertip) for each side
        where a hanging arm is found: both for scanner stance and A-pose, none for a
        T-pose, one if an arm is missing or raised.
    """
    by_plane = _pieces_by_plane(s)
    kc = int(round((crotch_y - s.origin) / s.spacing))
    out = {}
    trunk_at = dict(zip(trunk.planes.tolist(), trunk.pieces.tolist()))
    excl = np.concatenate([trunk.pieces] + ([t.pieces for t in legs.values()] if legs else []))
    radius = 0.08 * height / 1.7

    def arm_long(tr: Track) -> bool:
        """As long as an arm (the straight distance: a jittery track's path is longer than
        it reaches), and going down at up to 70 degrees from vertical (not a T-pose arm's
        underside wandering sideways)."""
        reach = float(np.linalg.norm(tr.centers[-1] - tr.centers[0])) \
            if tr.planes.size > 1 else 0.0
        drop = (tr.planes[0] - tr.planes[-1]) * s.spacing if tr.planes.size else 0.0
        return reach > 0.18 * height and drop > max(0.1 * height, 0.34 * reach)

    for sign, side in ((1, "left"), (-1, "right")):
        # walk down the trunk; the first plane with a piece beside the trunk piece on this
        # side that then continues down for a while is the armpit
        for k in sorted(trunk_at, reverse=True):
            if k < kc:
                break
            tp = trunk_at[k]
            cand = by_plane[k]
            cand = cand[cand != tp]
            if not cand.size:
                continue
            t_c = s.piece_center[tp]
            t_half = 0.5 * s.piece_extent[tp].max()
            side_ok = sign * (s.piece_center[cand, 0] - t_c[0]) > 0.3 * t_half
            cand = cand[side_ok & (s.piece_count[cand] >= 8)]
            if not cand.size:
                continue
            # the candidate nearest the trunk (an arm hangs right beside it)
            p = cand[np.argmin(np.abs(s.piece_center[cand, 0] - t_c[0]))]
            if s.origin + k * s.spacing < crotch_y + 0.15 * height:
                break
            tr = _track(s, k, s.piece_center[p], -1, 0, radius, exclude=excl)
            if not arm_long(tr):
                # a band lost round the arm ends the track early; across it, the arm below
                tr = _track(s, k, s.piece_center[p], -1, 0, radius, exclude=excl,
                            bridge=SPECK_GAP)
            if arm_long(tr):
                out[side] = (k, tr)
                break
    return out


def _dilated(occupied: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(m, n) bool: the occupied cells and their four side neighbours (what
    ``scipy.ndimage.binary_dilation`` gives with its default structure)."""
    out = occupied.copy()
    out[1:] |= occupied[:-1]
    out[:-1] |= occupied[1:]
    out[:, 1:] |= occupied[:, :-1]
    out[:, :-1] |= occupied[:, 1:]
    return out


def longest_edges(vertices: NDArray[np.float64], edges: NDArray[np.int64]
                  ) -> NDArray[np.float64]:
    """The length of each vertex's longest edge.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices.
    edges : (e, 2) int64
        Its edges.

    Returns
    -------
    (n,) float64
        0 at a vertex of no edge.
    """
    el = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    out = np.zeros(len(vertices))
    np.maximum.at(out, edges[:, 0], el)
    np.maximum.at(out, edges[:, 1], el)
    return out


def trace_limb(vertices: NDArray[np.float64], tree: cKDTree, tip: ArrayLike,
               direction: ArrayLike, *, step: float, slab: float, reach: float,
               cell: float | None = 0.012, max_steps: int = 400, merge_ratio: float = 2.2,
               min_steps_before_merge: int = 8,
               stop: Callable[[NDArray[np.float64]], bool] | None = None,
               edges: NDArray[np.int64] | None = None,
               vertex_edges: sp.csr_matrix | None = None,
               vertex_reach: NDArray[np.float64] | None = None,
               bridge: float = 0.0,
               vertex_piece: NDArray[np.int64] | None = None,
               piece_after: int | None = None) -> LimbTrace:
    """Trace a limb from its tip with slices across its own, updated, axis.

    The trace stops when the cross-section grows to ``merge_ratio`` times the running
    median size (it has reached the trunk: the armpit), when ``stop(center)`` is true (the
    centre is kept), or when it finds nothing (past a gap of up to ``bridge``).

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices, internal frame.
    tree : cKDTree
        A k-d tree over ``vertices``.
    tip : (3,) float64
        The start point.
    direction : (3,) float64
        Initial axis direction towards the body.
    step : float
        Distance between slices.
    slab : float
        Half thickness of the vertex slab per slice.
    reach : float
        Radius of the neighbourhood looked at per slice.
    cell : float or None
        Points of a cross-section are one piece when a ``cell`` grid joins them or (with
        ``edges``) when their edges share a vertex, so a coarse mesh's section stays whole;
        ``cell=None`` (with edges) groups by connectivity alone.
    max_steps : int
        The most slices taken.
    merge_ratio : float
        The growth of the cross-section over its running median size that ends the trace.
    min_steps_before_merge : int
        Slices taken before the growth test applies.
    stop : callable, optional
        ``stop(center)`` true ends the trace (the centre is kept).
    edges : (e, 2) int64, optional
        Mesh edges over ``vertices``; with ``vertex_edges``, each cross-section is the exact
        contour where edges cross the plane (dense, so near-touching pieces stay apart),
        else the vertices of a slab.
    vertex_edges : (n, e) sparse, optional
        The vertex-edge incidence of ``edges``.
    vertex_reach : (n,) float64, optional
        :func:`longest_edges` of ``vertices`` and ``edges``, when the caller has it (a
        trace of every arm over one mesh); computed otherwise.
    bridge : float
        The widest gap the trace steps across: a band the scanner lost right round the
        limb (a hand or forearm delivered as a piece of its own).  Along the trace's axis
        it steps up to ``bridge`` plus the limb's running size (a plane tilted across the
        band's cut meets the two rims up to a limb's width apart along it).  In the
        gap a plane finds nothing, or not the whole limb: the piece nearest the running
        centre does not go round it (what the plane cuts there is a rim's part of the
        limb, or a thigh or the trunk beside it).  Gaps are
        looked for once the trace holds ``min_steps_before_merge`` sections (a fingertip's
        sections are not the limb's).  One gap is crossed, the first: past it the trace ends
        as it would without a bridge.  0 (the default): the trace ends at the first plane
        that finds nothing.
    vertex_piece : (n,) int64, optional
        The mesh piece (connected component) of each vertex.  Given, once the trace holds
        ``piece_after`` sections it keeps to the piece of its sections, and past the gap it
        bridges to the piece found beyond: a plane tilted across a band lost round an arm
        at the armpit also cuts the trunk's side beside it (a piece of its own there),
        which without it the trace steps onto and follows.  Where another piece lies
        within ``reach``, a section of the limb's piece that does not go round the trace's
        centre is the rim where that piece ends: the trace ends there (or bridges it, as a
        gap).  On a mesh of one piece the trace is the same with or without it.
    piece_after : int, optional
        Sections traced before the trace keeps to its piece (default
        ``min_steps_before_merge``): a fingertip may be a speck of its own, and a hand's
        sections lie oblique to the forearm.

    Returns
    -------
    LimbTrace
        The limb's cross-sections, tip first; a gap bridged leaves no section in it.
    """
    c = np.asarray(tip, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    if edges is not None and vertex_reach is None:
        # a vertex farther from a plane than its longest edge has no edge crossing it:
        # only the band of vertices near each plane is looked at
        vertex_reach = longest_edges(vertices, edges)
    centers, normals, sizes, pts_out = [], [], [], []
    merged_at = None
    crossed = 0.0                       # how far the trace has stepped since its last section
    # the piece the trace keeps to, from when it holds the limb (None: every piece; in a
    # gap being bridged, too)
    own = None
    if piece_after is None:
        piece_after = min_steps_before_merge
    for i in range(max_steps):
        idx = tree.query_ball_point(c, reach)
        if not idx:
            break
        idx = np.fromiter(idx, dtype=np.int64, count=len(idx))       # (asarray: slower)
        beside = False                  # another piece than the limb's within reach
        if own is not None and crossed == 0.0:
            on_own = vertex_piece[idx] == own
            beside = not on_own.all()
            idx = idx[on_own]
        if edges is not None:
            # edges at the ball's vertices (an edge met from both ends is listed twice: its
            # crossing twice, which changes no box and no piece)
            band = idx[np.abs((vertices[idx] - c) @ d) <= vertex_reach[idx]]
            # the rows' entries, as vertex_edges[band].indices gives them (row by row)
            eid = csr_rows(vertex_edges.indptr, vertex_edges.indices, band)
            a, b = vertices[edges[eid, 0]], vertices[edges[eid, 1]]
            ha, hb = (a - c) @ d, (b - c) @ d
            x = (ha * hb < 0) | ((ha == 0) & (hb != 0))
            t = ha[x] / (ha[x] - hb[x])
            q = a[x] + (b[x] - a[x]) * t[:, None]
            ends = edges[eid[x]]
        else:
            in_slab = idx[np.abs((vertices[idx] - c) @ d) <= slab]
            q = vertices[in_slab]
        # gaps are bridged once the trace holds the limb (past the fingers' sections, whose
        # size is not the limb's), as far as the bridge and the limb's running size
        bridging = bridge > 0.0 and len(sizes) >= max(min_steps_before_merge, 1)
        can_cross = bridging and crossed < bridge + float(np.median(sizes[-12:]))
        if len(q) < 4:
            if i < 3:
                c = c + step * d
                continue
            if can_cross:
                crossed += step
                c = c + step * d
                continue
            break
        basis = plane_basis(d)
        uv = (q - c) @ basis.T
        if cell is None and edges is not None:
            # connectivity alone: surfaces that lie against each other without sharing
            # an edge (an arm against the trunk) stay apart
            pl = crossing_components(ends, np.zeros(len(q), np.int64), np.arange(len(q)))
        else:
            ij = np.floor(uv / (cell or 0.012)).astype(np.int64)
            ij -= ij.min(axis=0)
            occ = np.zeros(tuple(ij.max(axis=0) + 1), dtype=bool)
            occ[ij[:, 0], ij[:, 1]] = True
            if edges is None:
                pl = grid_components(_dilated(occ))[0][ij[:, 0], ij[:, 1]]
            else:
                # the cells that touch join, and the mesh's connectivity joins a coarse
                # mesh's sparse crossings into one contour: one graph of both
                cells, touching = grid_neighbours(occ)
                in_cell = np.searchsorted(cells, np.ravel_multi_index((ij[:, 0], ij[:, 1]),
                                                                      occ.shape))
                long_edge = np.linalg.norm(vertices[ends[:, 0]] - vertices[ends[:, 1]], axis=1)
                pl = crossing_components(ends, np.zeros(len(q), np.int64), in_cell,
                                         joins=long_edge > 0.5 * cell, links=touching)
        # the piece nearest the running centre
        dist = np.linalg.norm(uv, axis=1)
        mine = pl == pl[np.argmin(dist)]
        qm, uvm = q[mine], uv[mine]
        lo, hi = uvm.min(axis=0), uvm.max(axis=0)
        if (bridging or beside) and not goes_round(uvm):
            # the piece nearest the running centre does not go round it: the limb is not
            # whole in this plane (a band of it lost, or the part of a section a rim
            # leaves), only what lies beside it (a thigh, the hip), or (another piece
            # beside the limb's) only the rim where the limb's piece ends.  Step on for the
            # limb's own section beyond
            if can_cross:
                crossed += step
                c = c + step * d
                continue
            break
        size = float(np.mean(hi - lo))
        center = c + (0.5 * (lo + hi)) @ basis
        if len(sizes) >= min_steps_before_merge:
            ref = float(np.median(sizes[-12:]))
            if size > merge_ratio * ref or np.max(hi - lo) > 1.8 * merge_ratio * ref:
                merged_at = len(centers)
                break
        if vertex_piece is not None and (
                crossed > 0.0 or (own is None and len(sizes) + 1 >= piece_after)):
            # the piece of the limb's section (past a gap, the one found beyond it)
            at = ends[mine][:, 0] if edges is not None else in_slab[mine]
            own = int(np.bincount(vertex_piece[at]).argmax())
        if crossed > 0.0:
            bridge = 0.0                # one gap crossed: the limb's far end is as without
        crossed = 0.0
        centers.append(center)
        normals.append(d.copy())
        sizes.append(size)
        pts_out.append(qm)
        if stop is not None and stop(center):
            break
        # new axis: from the centre a few slices back to this one
        if len(centers) >= 4:
            nd = centers[-1] - centers[max(0, len(centers) - 8)]
            if np.linalg.norm(nd) > 1e-6:
                nd /= np.linalg.norm(nd)
                d = 0.6 * d + 0.4 * nd
                d /= np.linalg.norm(d)
        c = center + step * d
    k = len(centers)
    return LimbTrace(centers=np.array(centers).reshape(-1, 3),
                     normals=np.array(normals).reshape(-1, 3),
                     sizes=np.array(sizes), points=pts_out,
                     merged_at=k if merged_at is None else merged_at)
