"""Segmentation into head-and-trunk, arms and legs, from the skeleton the landmarks built.

Each body part is a chain of bone segments with a radius at each end, measured on the
scan's own cross-sections at the joints (:func:`part_radii`).  A vertex belongs to the part
it is nearest to in units of that part's radius (a power diagram of capsules), and the
decision counts only where it is clear: the nearest part is at least ``CLEAR_RATIO`` times
nearer than the next.  Around the joints that join parts (shoulder, hip) nothing is decided
and the separating planes and region growing settle it, as in the paper.

This replaces the slices' own grouping as the evidence that keeps an arm region from
leaking down the torso where the arm touches it, so it follows the landmarks: a hand-placed
armpit, crotch or fingertip rescues a scan whose slices never separated the arm or the legs.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.skeleton_def import JOINT_INDEX

__all__ = ["PARTS", "CLEAR_RATIO", "part_radii", "SegmentRatios", "vertex_parts"]

#: the body parts, in the order :func:`vertex_parts` numbers them
PARTS: tuple[str, ...] = ("trunk", "left_arm", "right_arm", "left_leg", "right_leg")
#: a vertex is given to its nearest part only when the next part is this much farther
#: (in radii); 1.3 leaves about a radius-wide undecided band between parts that touch
CLEAR_RATIO = 1.3


def _chain(joints: NDArray[np.float64], landmarks: Mapping[str, ArrayLike]
           ) -> list[tuple[int, NDArray[np.float64], NDArray[np.float64], str, str]]:
    """(part index, segment start, segment end, radius key at start, at end) per segment."""
    J = {n: joints[i] for n, i in JOINT_INDEX.items()}
    L = {k: np.asarray(v, float) for k, v in landmarks.items()}
    segs = [(0, J["hips"], J["lowertrunk"], "waist", "waist"),
            (0, J["lowertrunk"], J["uppertrunk"], "waist", "chest"),
            (0, J["uppertrunk"], J["neck"], "chest", "neck"),
            (0, J["neck"], J["head"], "neck", "neck"),
            (0, J["head"], L["head_top"], "head", "head")]
    for side in ("left", "right"):
        a, g = PARTS.index(f"{side}_arm"), PARTS.index(f"{side}_leg")
        segs += [(a, J[f"{side}_upperarm"], J[f"{side}_lowerarm"], f"{side}_upperarm",
                  f"{side}_elbow"),
                 (a, J[f"{side}_lowerarm"], J[f"{side}_hand"], f"{side}_elbow", f"{side}_wrist"),
                 (a, J[f"{side}_hand"], L[f"{side}_fingertip"], f"{side}_wrist",
                  f"{side}_wrist"),
                 (g, J[f"{side}_thigh"], J[f"{side}_calf"], f"{side}_thigh", f"{side}_knee"),
                 (g, J[f"{side}_calf"], J[f"{side}_foot"], f"{side}_knee", f"{side}_ankle"),
                 (g, J[f"{side}_foot"], L[f"{side}_toe"], f"{side}_ankle", f"{side}_ankle")]
    return segs


def part_radii(record: Mapping[str, tuple], height: float) -> dict[str, float]:
    """The radius at each end of the parts' bone segments, from the skeleton's sections.

    Parameters
    ----------
    record : mapping of str to tuple
        Joint -> (kind, base, scale (width, stature, depth), sign), as filled by
        :func:`scanrig.rigging.skeleton.place_joints`.
    height : float
        Stature in metres.

    Returns
    -------
    dict of str to float
        Radius key (``"waist"``, ``"chest"``, ``"neck"``, ``"head"``, and per side
        ``upperarm``, ``elbow``, ``wrist``, ``thigh``, ``knee``, ``ankle``) -> metres: a
        quarter of the section's width plus depth.  Missing or degenerate sections, and the
        joints placed by a shoulder, pelvis or clavicle rule, fall back to typical fractions
        of the stature; the head is always 0.06 of it.
    """
    def r(joint: str, default: float) -> float:
        item = record.get(joint)
        if item is None:
            return default * height
        scale = item[2]
        w, d = float(scale[0]), float(scale[2])
        if item[0] in ("shoulder", "shoulder_raised", "pelvis", "clavicle") \
                or not (w > 0 and d > 0):
            return default * height
        return 0.25 * (w + d)

    out = {"waist": r("lowertrunk", 0.09), "chest": r("uppertrunk", 0.09),
           "neck": r("neck", 0.035), "head": 0.06 * height}
    for s in ("left", "right"):
        out[f"{s}_elbow"] = r(f"{s}_lowerarm", 0.025)
        out[f"{s}_wrist"] = r(f"{s}_hand", 0.02)
        out[f"{s}_upperarm"] = 1.2 * out[f"{s}_elbow"]
        out[f"{s}_thigh"] = r(f"{s}_thigh", 0.05)
        out[f"{s}_knee"] = r(f"{s}_calf", 0.035)
        out[f"{s}_ankle"] = r(f"{s}_foot", 0.025)
    return out


def _segment_ratio(V: NDArray[np.float64], vv: NDArray[np.float64], a: NDArray[np.float64],
                   b: NDArray[np.float64], ra: float, rb: float) -> NDArray[np.float64]:
    """Each vertex's distance to the segment a -> b over the segment's radius there (ra at
    a, rb at b, linear between), by (n, 3) @ (3,) products: along the axis s = (v - a) . ab,
    t its clipped fraction, and |v - a - t ab|^2 expanded (``vv``: each vertex's v . v)."""
    ab = b - a
    ll = max(float(ab @ ab), 1e-12)
    s = V @ ab - float(a @ ab)
    t = np.clip(s / ll, 0.0, 1.0)
    d2 = vv - 2.0 * (V @ a) + float(a @ a) - 2.0 * t * s + t * t * ll
    return np.sqrt(np.maximum(d2, 0.0)) / np.maximum(ra + t * (rb - ra), 1e-6)


class SegmentRatios:
    """The columns of :func:`vertex_parts` over one mesh's vertices, kept by segment.

    An edit moves a few joints, so most bone segments and their radii are as they were:
    their columns are taken from here, and only the moved segments' are computed (the last
    ``size`` segments are kept).

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices, internal frame.
    size : int
        Segments kept.
    """

    def __init__(self, vertices: ArrayLike, size: int = 256) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.vv = np.einsum("nk,nk->n", self.vertices, self.vertices)
        self.size = size
        self._columns: OrderedDict = OrderedDict()

    def column(self, a: NDArray[np.float64], b: NDArray[np.float64], ra: float,
               rb: float) -> NDArray[np.float64]:
        """Each vertex's distance to a segment, in the segment's radii there.

        Parameters
        ----------
        a, b : (3,) float64
            The segment's ends.
        ra, rb : float
            Its radius at ``a`` and at ``b`` (linear between).

        Returns
        -------
        (n,) float64
            The distances over the radii, read-only: kept for the next call with the
            same segment.
        """
        key = (a.tobytes(), b.tobytes(), float(ra), float(rb))
        got = self._columns.get(key)
        if got is None:
            got = _segment_ratio(self.vertices, self.vv, a, b, ra, rb)
            got.flags.writeable = False
            self._columns[key] = got
            if len(self._columns) > self.size:
                self._columns.popitem(last=False)
        else:
            self._columns.move_to_end(key)
        return got


def vertex_parts(vertices: ArrayLike, joints: NDArray[np.float64],
                 landmarks: Mapping[str, ArrayLike], radii: Mapping[str, float], *,
                 ratios: SegmentRatios | None = None) -> NDArray[np.int8]:
    """The body part of each vertex: the part it is nearest to in units of its radius.

    Parameters
    ----------
    vertices : (n, 3) float64
        Internal frame.
    joints : (19, 3) float64
        In JOINT_NAMES order.
    landmarks : mapping of str to (3,) float64
        Landmark positions; ``head_top`` and the fingertips and toes end the leaf segments,
        the armpits bound the arms' contact with the trunk.
    radii : mapping of str to float
        From :func:`part_radii`.
    ratios : SegmentRatios, optional
        Kept columns over these same vertices (an edit reuses the unmoved segments'); the
        result is the same without.

    Returns
    -------
    (n,) int8
        Index into PARTS, -1 where it is not clear (the next part is less than
        CLEAR_RATIO times farther).  Below an armpit by more than the upper arm's radius
        (``radii[side + "_upperarm"]``), a vertex whose two nearest parts are that arm and the
        trunk and that is not clearly the arm's is the trunk's: no joint joins the two
        there, and where the arm hangs against the trunk an undecided vertex would go to
        the arm region, which is grown first.
    """
    if ratios is None:
        ratios = SegmentRatios(vertices, size=0)
    elif len(ratios.vertices) != len(vertices):
        raise ValueError("vertex_parts: ratios kept for another mesh")
    V = ratios.vertices
    segs = sorted(_chain(joints, landmarks), key=lambda g: g[0])      # by part, stable
    part = np.array([g[0] for g in segs])
    ratio = np.column_stack([ratios.column(np.asarray(g[1], np.float64),
                                           np.asarray(g[2], np.float64),
                                           radii[g[3]], radii[g[4]]) for g in segs])
    best = np.full((len(V), len(PARTS)), np.inf)
    present, first_seg = np.unique(part, return_index=True)
    best[:, present] = np.minimum.reduceat(ratio, first_seg, axis=1)
    rows = np.arange(len(V))
    nearest = np.argmin(best, axis=1)
    first = best[rows, nearest]
    best[rows, nearest] = np.inf
    runner = np.argmin(best, axis=1)
    second = best[rows, runner]
    out = nearest.astype(np.int8)
    out[second < CLEAR_RATIO * first] = -1
    # below an armpit by more than the upper arm's radius no joint joins that arm to the
    # trunk, so the undecided band the planes need is not needed there: where an arm hangs
    # against the trunk's side, what is not clearly the arm's is the trunk's
    trunk = PARTS.index("trunk")
    for side in ("left", "right"):
        arm = PARTS.index(f"{side}_arm")
        pair = ((nearest == trunk) & (runner == arm)) | ((nearest == arm) & (runner == trunk))
        low = V[:, 1] < (np.asarray(landmarks[f"{side}_armpit"], float)[1]
                         - radii[f"{side}_upperarm"])
        out[(out == -1) & pair & low] = trunk
    return out
