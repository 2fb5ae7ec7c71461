"""Landmarks: primary ones where the slices branch or end, secondary ones searched near them.

Primary: head_top, neck, armpits, crotch, fingertips (ends of the arms), toes (ends of the
legs).  Secondary: acromion, elbow, wrist, chest, waist, hip, knee, ankle.  Every landmark is
a point of the scan's surface with a confidence in [0, 1].

Where the surface gives no sharp cue (ankle, waist, chest, neck), the height is a share of a
segment measured on the body itself (the leg from floor to crotch, the trunk from crotch to
armpit, the torso from crotch to the acromions), fitted by scripts/fit_landmark_heights.py.
The knee is the exception: its height is KNEE_ON_STATURE of the stature, which measured better
on the held-out scans than the leg's share; the leg's share is its second cue, whose
disagreement lowers its confidence.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Iterable, Mapping

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from scanrig.errors import LandmarkError, ScanRigError
from scanrig.geometry import local_index, same_points
from scanrig.rig import Landmark, readonly
from scanrig.rigging.boundary import boundary_loops, hand_cut_across
from scanrig.rigging.medial_axis import (
    PARTS,
    MedialAxes,
    closest_point_on_polyline,
    point_at_height,
    polyline_bend,
    polyline_corner,
    smooth_polyline,
)
from scanrig.rigging.normalize import SPECK_GAP
from scanrig.rigging.segmentation import (
    SIDES,
    LimbTrace,
    Segmentation,
    Track,
    find_arm_tips,
    find_legs,
    find_trunk,
    longest_edges,
    notch_top,
    trace_limb,
)
from scanrig.rigging.slicing import PlaneCrossings, Slices, slice_mesh

__all__ = ["HIP_ON_LEG", "KNEE_ON_LEG", "KNEE_ON_STATURE", "ANKLE_ON_LEG", "WAIST_ON_TRUNK",
           "CHEST_ON_TRUNK", "CHEST_ON_TORSO", "NECK_ABOVE_ARMPIT", "NECK_ON_TRUNK",
           "HEAD_ON_TRUNK",
           "SHOULDER_CAP_TOP", "SHOULDER_CAP_SIDE", "ACROMION_PROBE", "FRONT_SOFTNESS",
           "ABDUCTED_DEG", "HORIZONTAL_DEG", "RAISED_SIDE", "HIP_ABOVE_CROTCH", "HIP_LATERAL",
           "HIP_POSTERIOR", "NECK_POSTERIOR", "HEAD_POSTERIOR", "ELBOW_POSTERIOR",
           "WRIST_POSTERIOR", "ANKLE_POSTERIOR", "HANGING_DEG", "PELVIS_UP", "PELVIS_FORWARD",
           "BodyAnalysis", "ARM_LANDMARKS", "LEG_LANDMARKS", "CROTCH_FALLBACK", "TPOSE_SPAN",
           "MIRROR_CONFIDENCE", "analyse_body", "SEGMENT_PROPORTIONS", "SYMMETRY_TOLERANCE",
           "ARM_CONFIDENCE", "CROPPED_WRIST_CONFIDENCE", "RETRACE_JUMP", "GEODESIC_CONFIDENCE",
           "HAND_LENGTH", "HAND_REACH", "ELBOW_BEND_RANGE",
           "find_pelvis_contour", "plane_contour", "ray_contour_hit", "BONE_END_SOFTNESS",
           "NECK_WALL_SLOPE", "SHOULDER_PROFILE_STEP", "SHOULDER_PROFILE_REACH",
           "SHOULDER_PROFILE_DEPTH", "find_acromion", "ARMPIT_HOLE_REACH", "ARMPIT_HOLE_SIZE",
           "HANGING_TRACE_COVER",
           "HOLE_CONFIDENCE", "armpit_hole", "GIVEN_ARM_HINTS", "GIVEN_ARM_CONFIDENCE",
           "FOLLOWS", "followed_landmarks"]

#: heights of the landmarks without a sharp slice cue, as shares of segments measured on
#: the body itself (scripts/fit_landmark_heights.py: the mean share on the first ten
#: reference scans; held-out median height error 4-14 mm, the neck's 27 mm): knee and ankle
#: on floor -> crotch (the leg's own length), waist on crotch -> armpit, chest on crotch ->
#: acromion (CHEST_ON_TORSO; on crotch -> armpit without acromions), neck on armpit -> head
#: top; the hip landmark (at the hip joint's height) on floor -> crotch too
HIP_ON_LEG = 1.079
KNEE_ON_LEG = 0.653
#: the knee also as a share of the stature (same script: held-out median 6.7 mm, max 42,
#: against 11 and 95 for the leg's share, whose agreement it is checked by)
KNEE_ON_STATURE = 0.309
ANKLE_ON_LEG = 0.089
WAIST_ON_TRUNK = 0.453
CHEST_ON_TRUNK = 0.989
#: the chest as a share of crotch -> the acromions' mean height (the same script: held-out
#: median height error 8.8 mm, max 25, against 14.3 and 78 on crotch -> armpit); detection
#: uses it, and CHEST_ON_TRUNK when no acromion is found.  (The waist's share of it, 0.329,
#: measured better too, 8.2 / 16 mm against 12.5 / 45, but moved the lowertrunk joint
#: 2-3 mm further off in the median: the waist stays on crotch -> armpit.)
CHEST_ON_TORSO = 0.720
NECK_ABOVE_ARMPIT = 0.418


def _waist_height(crotch: float, armpits: float) -> float:
    """The waist's height: WAIST_ON_TRUNK of crotch -> the armpits' mean height."""
    return crotch + WAIST_ON_TRUNK * (armpits - crotch)


def _chest_height(crotch: float, acromions: float) -> float:
    """The chest's height: CHEST_ON_TORSO of crotch -> the acromions' mean height."""
    return crotch + CHEST_ON_TORSO * (acromions - crotch)


def _neck_height(armpits: float, top: float) -> float:
    """The neck's height: NECK_ABOVE_ARMPIT of the armpits' mean height -> the body's top."""
    return armpits + NECK_ABOVE_ARMPIT * (top - armpits)


def _neck_on_trunk(crotch: float, top: float) -> float:
    """The neck's height from the trunk's share alone (no armpit seen): NECK_ON_TRUNK of
    crotch -> the body's top."""
    return crotch + NECK_ON_TRUNK * (top - crotch)


def _armpit_on_trunk(crotch: float, top: float) -> float:
    """The armpits' height from the trunk's share alone (no arm seen): below
    :func:`_neck_on_trunk` as :func:`_neck_height` puts the neck above them."""
    neck = _neck_on_trunk(crotch, top)
    return neck - NECK_ABOVE_ARMPIT / (1.0 - NECK_ABOVE_ARMPIT) * (top - neck)


def _pelvis_middle(legs) -> NDArray[np.float64]:
    """A point inside the pelvis: between the two thighs' highest sections."""
    return 0.5 * (legs["left"].centers[-1] + legs["right"].centers[-1])


# neck base and skull base along crotch -> head top (from the same tables: shoulder 0.818 H,
# chin 0.870 H, crotch ~0.47 H; expressed on the trunk so that it follows the body's own
# crotch and head top)
NECK_ON_TRUNK = 0.72
HEAD_ON_TRUNK = 0.83
#: the shoulder's ball-joint centre sits this far (metres) under the top and inside the side
#: of the shoulder cap (humeral head radius plus deltoid thickness; these grow much less
#: than stature, hence the weak scaling in :func:`_cap`)
SHOULDER_CAP_TOP = 0.060
SHOULDER_CAP_SIDE = 0.053
#: the acromion is the surface nearest a point this far (fraction of stature) above the
#: shoulder joint, as make_landmarks.py's operator takes the top of the shoulder
ACROMION_PROBE = 0.08
#: the trunk's most forward point in a band is a soft maximum over this depth (metres for
#: a 1.7 m body: a few mm, the size of the differences a remeshing makes at the front)
FRONT_SOFTNESS = 0.003
#: the chin's underside: going down the band the neck's landmark is looked for in, the front
#: steps back by more than this (metres per plane of the slices, for a 1.7 m body) from one
#: plane to the next.  Chosen between what was measured at the detected neck landmarks of
#: the 111 rigs of make_heldout.py seeds 5150, 6061, 70 and 71 over 0.5 cm bins: at most
#: 0.9 cm below a throat, 2.6-3.6 cm below the five landmarks that sat on a chin
CHIN_STEP = 0.015
#: beyond this elevation of the upper arm from vertical, the shoulder's side is the arm
ABDUCTED_DEG = 45.0
#: an arm this far from vertical or more is a T-pose arm for the shoulder's placement
HORIZONTAL_DEG = 80.0
#: a raised arm's joint centre sits this far outside the chest's side (metres)
RAISED_SIDE = 0.040
#: the hip joint sits this far above the crotch (fraction of stature; trochanter 0.53 H)
HIP_ABOVE_CROTCH = 0.055
#: and this far lateral / posterior of the upper thigh's axis (fractions of its width, depth)
HIP_LATERAL = 0.13
HIP_POSTERIOR = 0.34
#: the cervical spine lies behind the neck's cross-section centre (fractions of its depth:
#: the mean measured over the reference scans at the neck base and at the skull base)
NECK_POSTERIOR = 0.16
HEAD_POSTERIOR = 0.12
#: hinge joints sit behind the limb's cross-section centre by these fractions of its depth
#: (mean measured over the reference scans; the knee's is about zero)
ELBOW_POSTERIOR = 0.20
WRIST_POSTERIOR = 0.17
#: the wrist is where an arm's smoothed section sizes have risen this share above the
#: forearm's narrowest, on the hand's side (:func:`_wrist_on_trace`; fitted by
#: scripts/fit_wrist_rise.py on the ten plain reference scans)
WRIST_RISE = 0.06
ANKLE_POSTERIOR = 0.10
#: a limb section whose axis is within this of vertical belongs to a hanging limb, which
#: the skeleton cuts with horizontal planes (skeleton.RAISED_DEG is 50 for the upper arm)
HANGING_DEG = 45.0
#: the pelvis (root) joint above / in front of the hip joints' midpoint (fractions of stature)
PELVIS_UP = 0.0058
PELVIS_FORWARD = 0.0046


@dataclass(frozen=True)
class BodyAnalysis:
    """Everything found from the scan alone (a scan product: computed once per scan).

    Parameters
    ----------
    height : float
        Stature, metres.
    crotch_y : float
        The crotch's height.
    armpit_y : dict of str to float
        Side -> the armpit's height.
    tpose : bool
        The arms are stretched sideways (traced across their own axis).
    axes : MedialAxes
        The body parts' medial axes (empty for parts not found).
    landmarks : dict of str to Landmark
        The automatic positions.
    joint_offsets : dict of str to (3,) float64
        Joint -> offset, for ball joints not on the medial axis (shoulder and hip): the
        joint is its landmark plus this offset.
    trunk_depth : (k,) float64
        Front-to-back size of the trunk's slice at each point of ``axes.trunk``.
    limb_depth : dict of str to (k,) float64
        Part -> front-to-back size of the limb's cross-section at each point of that part's
        medial axis.
    part_points : (p, 3) float64
        Slice points whose body part is certain.
    part_labels : (p,) int8
        Their part: index into medial_axis.PARTS.
    segmentation : Segmentation or None
        The slices' segmentation the landmarks were found on.
    missing : dict of str to str
        Name -> reason, for each landmark detection could not place (the operator places
        it); those names are absent from ``landmarks``.
    top : float
        The body's highest point's height (what the neck's share is taken up to).
    edge_length : float
        The mesh's median edge length, metres (the pelvis contour's tolerance).
    """
    height: float
    crotch_y: float
    armpit_y: dict[str, float]
    tpose: bool
    axes: MedialAxes
    landmarks: dict[str, Landmark]
    joint_offsets: dict[str, NDArray[np.float64]]
    trunk_depth: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros(0))
    limb_depth: dict[str, NDArray[np.float64]] = field(repr=False, default_factory=dict)
    part_points: NDArray[np.float64] = field(repr=False,
                                             default_factory=lambda: np.zeros((0, 3)))
    part_labels: NDArray[np.int8] = field(repr=False,
                                          default_factory=lambda: np.zeros(0, np.int8))
    segmentation: Segmentation | None = field(repr=False, default=None)
    missing: dict[str, str] = field(default_factory=dict)
    top: float = float("nan")
    edge_length: float = float("nan")

    @cached_property
    def slice_rows(self) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
        """The segmentation's slice points by plane, or None without a segmentation.

        Made on first use, for :func:`followed_landmarks`.
        """
        return None if self.segmentation is None else _slice_rows(self.segmentation.slices)

    @cached_property
    def pelvis_contours(self) -> dict[int, NDArray[np.float64]]:
        """Slice plane -> the pelvis's contour there (:func:`find_pelvis_contour`).

        Filled by :func:`followed_landmarks` as the hips follow a crotch being moved.
        """
        return {}

    def limb_depth_at(self, part: str, s: float) -> float:
        """Front-to-back size of a limb at an arc length along its medial axis.

        Parameters
        ----------
        part : str
            A limb of medial_axis.PARTS.
        s : float
            Arc length from the axis's start (the body end), metres.

        Returns
        -------
        float
            The depth, interpolated linearly (clamped at the ends).
        """
        ax = self.axes[part]
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ax, axis=0), axis=1))])
        return float(np.interp(s, cum, self.limb_depth[part]))

    def trunk_depth_at(self, y: float) -> float:
        """Front-to-back size of the trunk at a height.

        Parameters
        ----------
        y : float
            The height (internal frame).

        Returns
        -------
        float
            The depth, interpolated linearly along the trunk's axis (clamped at the ends).
        """
        ys = self.axes.trunk[:, 1]
        order = np.argsort(ys)
        return float(np.interp(y, ys[order], self.trunk_depth[order]))


def _running_median(values: NDArray[np.float64], size: int = 5) -> NDArray[np.float64]:
    """(n,) float64: the median of each value's window of ``size`` (odd), the ends repeated
    past the ends (``scipy.ndimage.median_filter(values, size, mode="nearest")``)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values.copy()
    padded = np.pad(values, size // 2, mode="edge")
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, size), axis=1)


def _surface_extreme(points: NDArray[np.float64], direction: ArrayLike
                     ) -> NDArray[np.float64]:
    """The point of ``points`` farthest along ``direction``."""
    return points[int(np.argmax(points @ np.asarray(direction, float)))]


#: the head top and the toes are soft extremes over this depth (metres for a 1.7 m body):
#: wider than a coarse scan's edges there (1-2 cm at 15K triangles), so the point does not
#: jump from vertex to vertex when the surface is sampled differently
BONE_END_SOFTNESS = 0.01


def _soft_extreme(points: NDArray[np.float64], softness: float, *, direction: ArrayLike
                  ) -> NDArray[np.float64]:
    """The extreme of ``points`` (p, 3) along ``direction``, as a soft maximum: the points
    weighted by exp((score - max) / softness), their mean set out to the extreme's score.
    Where the surface ends in a flat or rounded cap (a foot's front, the top of a head
    with its scalp missing) the hard maximum is whichever vertex sticks out most, which
    moves across the cap with the spacing of the vertices; this one stays in the cap's
    middle (not on the surface: see :func:`_onto_edges`)."""
    P = np.asarray(points, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    score = P @ d
    top = float(score.max())
    w = np.exp((score - top) / softness)
    m = w @ P / w.sum()
    return m + (top - float(m @ d)) * d


def _onto_edges(Vk: NDArray[np.float64], tree: cKDTree, e_local: NDArray[np.int64],
                v_edges: sp.csr_matrix, x: ArrayLike) -> NDArray[np.float64]:
    """The point of the mesh's edges nearest ``x`` (among the edges of its 8 nearest
    vertices): a surface point, so that a landmark read back from a rig (snapped to the
    closest point of the triangles) is the same point."""
    x = np.asarray(x, dtype=np.float64)
    _, vi = tree.query(x, k=min(8, len(Vk)))
    eid = np.unique(v_edges[np.atleast_1d(vi)].indices)
    if eid.size == 0:
        return Vk[int(np.atleast_1d(vi)[0])].copy()
    a, b = Vk[e_local[eid, 0]], Vk[e_local[eid, 1]]
    ab = b - a
    t = np.einsum("ij,ij->i", x - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30)
    q = a + ab * np.clip(t, 0.0, 1.0)[:, None]
    return q[int(np.argmin(np.linalg.norm(q - x, axis=1)))]


#: landmarks that each part's detection proposes (missing together when the part is not found)
ARM_LANDMARKS: tuple[str, ...] = ("fingertip", "armpit", "acromion", "elbow", "wrist")
LEG_LANDMARKS: tuple[str, ...] = ("hip", "knee", "ankle")
#: crotch height when the legs cannot be tracked, only to start the trunk's walk (Drillis &
#: Contini: crotch ~0.47 H); the crotch and leg landmarks are then reported missing
CROTCH_FALLBACK = 0.47
#: an upper body wider than this share of the stature holds arms stretched sideways
TPOSE_SPAN = 0.6
#: confidence of an arm found by mirroring the other arm (a weaker cue than the slices)
MIRROR_CONFIDENCE = 0.3
#: what detection can fail on, as opposed to a bug
_DETECTION_ERRORS = (ScanRigError, ValueError, IndexError)


def analyse_body(vertices: ArrayLike, edges: ArrayLike, kept: NDArray[np.bool_],
                 height: float, *, progress: Callable[[float, str], None] | None = None,
                 crossings: PlaneCrossings | None = None,
                 tree: cKDTree | None = None,
                 open_edges: ArrayLike | None = None,
                 given: Mapping[str, ArrayLike] | None = None,
                 pieces: ArrayLike | None = None,
                 propose_arms: bool = False) -> BodyAnalysis:
    """Segment the body, build its medial axes and propose every landmark it can find.

    Never raises for a body: what it cannot find goes into ``missing`` (name -> reason) and
    the axes of parts not found are empty.

    Landmarks an operator placed can be given as hints: an arm the slices and the surface
    never separate from the trunk (its landmarks missing without hints) is found from its
    given armpit and fingertip (:func:`_given_arm`), and everything that reads the arms
    (the armpits' heights, the acromions) follows from it.

    Parameters
    ----------
    vertices : (n, 3) float64
        Internal frame.
    edges : (e, 2) int64
        Unique edges of the body's faces.
    kept : (n,) bool
        The body's vertices.
    height : float
        Stature, metres.
    progress : callable, optional
        Accepted for the stages' uniform signature; not called.
    crossings : PlaneCrossings, optional
        The edges' crossings with the horizontal planes 5 mm apart (scaled with stature)
        when already computed (the pipeline shares them with the skeleton's
        cross-sections), else computed here.
    tree : cKDTree, optional
        A k-d tree over ``vertices[kept]`` when the caller has one (the pipeline's
        ``vertex_tree``); built here otherwise, and also when its points are not those.
    open_edges : (b, 2) int64, optional
        The body's open edges (:func:`scanrig.rigging.boundary.boundary_edges` of its
        faces): an armpit a hole hides is placed at the hole's middle (:func:`armpit_hole`).
    given : mapping of str to (3,) float64, optional
        Placed landmarks (internal frame) detection may start from: ``SIDE_armpit`` and
        ``SIDE_fingertip`` of an arm it cannot find itself (GIVEN_ARM_HINTS).  Without them
        (or with others) the analysis is the same as without ``given``.
    pieces : (n,) int, optional
        The mesh piece (connected component) of each vertex, when the caller has them
        (the normalised scan's ``component``); computed here otherwise.  The trace of an
        arm the slices see apart from the trunk (hanging, or held out) keeps to the arm's
        piece but across the gap it bridges (``trace_limb``'s ``vertex_piece``); an arm
        found along the surface is traced up to where it meets the trunk, which may be
        another piece.
    propose_arms : bool
        Also propose an arm that nothing here sees leave the trunk (its trace from the
        fingertip stops where the mesh joins its forearm or elbow to the trunk, and the
        other arm does not complete it): its armpit at the trunk's share
        (:func:`_armpit_proposed`), the arm found from it and the fingertip as from given
        hints, at PROPOSED_ARM_CONFIDENCE.  Off (the default), such an arm is missing for
        the operator to place.

    Returns
    -------
    BodyAnalysis
        The segmentation, medial axes, landmarks found and the reasons for those missing.
    """
    H = float(height)
    sc = H / 1.7
    V = np.asarray(vertices, dtype=np.float64)
    # detection reads the mesh the edges make: a kept vertex on no edge (the repeats an
    # unwelded soup's faces leave once welded onto the first copy, or a loose vertex) is
    # left out, so that no walk over the edges starts from one and no slab holds a point
    # twice.  Every landmark is a position, so the body's vertices are the same to it
    on_edge = np.zeros(len(V), dtype=bool)
    on_edge[np.asarray(edges, dtype=np.int64).ravel()] = True
    kept = np.asarray(kept, dtype=bool) & on_edge
    Vk = V[kept]
    if tree is None or not same_points(tree, Vk):
        tree = cKDTree(Vk)
    e_local = local_index(kept)[np.asarray(edges, dtype=np.int64)]
    e_local = e_local[(e_local >= 0).all(axis=1)]
    ne = len(e_local)
    if pieces is None:
        _, v_piece = connected_components(sp.coo_matrix(
            (np.ones(ne, dtype=np.int8), (e_local[:, 0], e_local[:, 1])),
            shape=(len(Vk),) * 2), directed=False)
    else:
        v_piece = np.asarray(pieces, dtype=np.int64)[kept]
    v_edges = sp.csr_matrix((np.ones(2 * ne, dtype=np.int8),
                             (e_local.ravel(), np.repeat(np.arange(ne), 2))),
                            shape=(len(Vk), ne))
    # every vertex's longest edge: what each arm trace needs of the mesh, computed once
    v_reach = longest_edges(Vk, e_local)
    s = slice_mesh(V, edges, spacing=0.005 * sc, min_points=5, crossings=crossings)
    holes = None
    if open_edges is not None and len(open_edges):
        o_local = local_index(kept)[np.asarray(open_edges, dtype=np.int64).reshape(-1, 2)]
        o_local = o_local[(o_local >= 0).all(axis=1)]
        holes = boundary_loops(Vk, None, edges=o_local)
    lm: dict[str, Landmark] = {}
    missing: dict[str, str] = {}
    offsets: dict[str, np.ndarray] = {}
    axis_depth: dict[str, np.ndarray] = {}
    top_y = float(Vk[:, 1].max())
    soft = BONE_END_SOFTNESS * sc
    head_top = _onto_edges(Vk, tree, e_local, v_edges,
                           _soft_extreme(Vk[Vk[:, 1] > top_y - 10.0 * soft], soft,
                                         direction=(0.0, 1.0, 0.0)))
    lm["head_top"] = Landmark(head_top, "auto", 0.9)
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        foot = Vk[(Vk[:, 1] < 0.06 * H) & (sign * (Vk[:, 0] - head_top[0]) > 0)]
        if len(foot):
            toe = _soft_extreme(foot, soft, direction=(0.0, 0.0, 1.0))
            lm[f"{side}_toe"] = Landmark(_onto_edges(Vk, tree, e_local, v_edges, toe), "auto",
                                         0.8)
        else:
            missing[f"{side}_toe"] = f"no {side} foot at the bottom of the scan: place {side}_toe"
    # ---- legs and crotch -----------------------------------------------------------------
    try:
        legs, crotch_y, contrast = find_legs(s, H)
        # a notch that vanishes at the crotch is a sharp cue (0.3-0.9 lobe depths on the
        # reference scans); a faint one leaves the crotch's height uncertain
        crotch_conf = float(np.clip(0.3 + contrast, 0.2, 0.9))
    except _DETECTION_ERRORS as exc:
        legs, crotch_y, crotch_conf = None, CROTCH_FALLBACK * H, 0.0
        reason = f"{exc}; place crotch, the hips, knees and ankles"
        missing["crotch"] = reason
        for side in SIDES:
            for n in LEG_LANDMARKS:
                missing[f"{side}_{n}"] = reason
    trunk = find_trunk(s, H, crotch_y, legs)
    if trunk.planes.size < 10:
        reason = "the trunk's slices could not be followed from the crotch to the head"
        for n in ("neck", "chest", "waist") + tuple(f"{sd}_{a}" for sd in SIDES
                                                     for a in ARM_LANDMARKS):
            missing[n] = f"{reason}: place {n}"
        return _analysis(H, crotch_y, {}, False, lm, missing, offsets, axis_depth, s, trunk,
                         legs, {}, {}, {}, None, {})
    if legs is not None:
        # the surface point nearest the middle of the trunk's slice at the crotch's height
        cx = 0.5 * (legs["left"].centers[-1, 0] + legs["right"].centers[-1, 0])
        ip = int(np.argmin(np.abs(trunk.centers[:, 1] - crotch_y)))
        probe = np.array([cx, crotch_y, trunk.centers[ip, 2]])
        crotch_pt = _snap(tree, Vk, probe)
        lm["crotch"] = Landmark(crotch_pt, "auto", crotch_conf)
    hanging = find_arm_tips(s, trunk, crotch_y, H, legs)
    upper = Vk[Vk[:, 1] > crotch_y + 0.2 * H]
    tpose = not hanging and float(np.ptp(upper[:, 0])) > TPOSE_SPAN * H
    # ---- arm traces ----------------------------------------------------------------------
    arm_traces, armpit_y, arm_conf, armpit_pts = {}, {}, {}, {}
    mid_x = float(trunk.centers[:, 0].mean())
    arms_found: dict[str, tuple] = {}
    short_traces: dict[str, dict] = {}
    # the armpits' height from the trunk's share alone: where a proposed arm leaves the
    # trunk, and the lowest an arm found along the surface may join it
    pit_share = _armpit_on_trunk(crotch_y, top_y)
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        other = "right" if side == "left" else "left"
        found = None
        try:
            if side in hanging:
                found = _hanging_arm(Vk, tree, s, trunk, hanging[side], sc, e_local, v_edges,
                                     v_reach=v_reach, holes=holes, v_piece=v_piece)
            elif tpose:
                found = _tpose_arm(Vk, tree, s, trunk, crotch_y, H, sign, e_local, v_edges,
                                   v_reach=v_reach, v_piece=v_piece)
            elif other in hanging:
                found = _hanging_arm(Vk, tree, s, trunk, hanging[other], sc, e_local,
                                     v_edges, mirror_x=mid_x, v_reach=v_reach, v_piece=v_piece)
        except _DETECTION_ERRORS:
            found = None
        if found is None and not tpose:
            short_traces[side] = {}
            try:
                found = _geodesic_arm(Vk, tree, e_local, v_edges, lm, crotch_y, sign, mid_x, H,
                                      v_reach=v_reach, short=short_traces[side],
                                      lowest_join=pit_share - JOIN_BELOW_SHARE * H)
            except _DETECTION_ERRORS:
                found = None
        if found is not None:
            arms_found[side] = found
    for side, other in (("left", "right"), ("right", "left")):
        short = short_traces.get(side)
        if side not in arms_found and short and other in arms_found:
            # its own trace stopped where the mesh joins it to the trunk: the other arm,
            # mirrored, completes it above there
            try:
                done = _arm_completed_by_mirror(Vk, tree, short["tip"], short["trace"],
                                                arms_found[other], mid_x, H)
            except _DETECTION_ERRORS:
                done = None
            if done is not None:
                arms_found[side] = done
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        hint = {a: given[f"{side}_{a}"] for a in GIVEN_ARM_HINTS
                if given is not None and f"{side}_{a}" in given}
        if side not in arms_found and len(hint) == len(GIVEN_ARM_HINTS):
            try:
                found = _given_arm(Vk, tree, e_local, v_edges, hint["fingertip"],
                                   hint["armpit"], sign, H, v_reach=v_reach)
            except _DETECTION_ERRORS:
                found = None
            if found is not None:
                arms_found[side] = found
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        short = short_traces.get(side)
        if (propose_arms and side not in arms_found and short
                and short["trace"].centers[-1, 1] - short["tip"][1] >= HAND_LENGTH * H):
            # neither the slices, the surface nor the other arm see where this arm leaves
            # the trunk (an upper arm the mesh joins to it from the forearm up): its armpit
            # is proposed at the trunk's share, and the arm found from it and the fingertip
            # as from placed ones, at PROPOSED_ARM_CONFIDENCE for the operator to check.
            # Only for a trace that rose past the hand (one that turned down a thigh the
            # hand lies against measured a leg, not this arm)
            try:
                found = _given_arm(Vk, tree, e_local, v_edges, short["tip"],
                                   _armpit_proposed(s, short["trace"], sign, mid_x,
                                                    pit_share),
                                   sign, H, v_reach=v_reach)
            except _DETECTION_ERRORS:
                found = None
            if found is not None:
                arms_found[side] = found[:4] + (PROPOSED_ARM_CONFIDENCE,)
    for side in ("left", "right"):
        found = arms_found.get(side)
        if found is None:
            seen = (f"{side} arm stretched sideways was not traced to the trunk" if tpose
                    else f"{side} arm touches the torso: the slices never separate it")
            why = (f"{seen}; place {side}_armpit and {side}_fingertip, and detection "
                   f"proposes the other {side} arm landmarks from them")
            for a in ARM_LANDMARKS:
                missing[f"{side}_{a}"] = why
            continue
        tip, lt, y_pit, pit, conf = found
        arm_traces[side], armpit_y[side], arm_conf[side] = lt, y_pit, conf
        armpit_pts[side] = pit
        lm[f"{side}_fingertip"] = Landmark(tip, "auto", 0.9 * conf)
    # ---- trunk axis, neck, waist, chest --------------------------------------------------
    trunk_axis = smooth_polyline(trunk.centers, 5)
    if armpit_y:
        ap = float(np.mean(list(armpit_y.values())))
        neck_y = _neck_height(ap, top_y)
        tconf = 0.6 * min(arm_conf.values()) / 0.8
    else:
        # no armpit: the trunk's share from Drillis & Contini's tables (a weak cue)
        neck_y = _neck_on_trunk(crotch_y, top_y)
        ap = pit_share
        tconf = 0.2
    lm["neck"] = Landmark(_trunk_front(s, trunk_axis, neck_y, sc, below=True), "auto", tconf)
    # ---- arms ----------------------------------------------------------------------------
    arm_axes: dict[str, np.ndarray] = {}
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        if side not in arm_traces:
            continue
        try:
            found = _arm_landmarks(Vk, tree, s, trunk, arm_traces[side], armpit_pts[side],
                                   armpit_y[side], sign, tpose, H, e_local, v_edges=v_edges,
                                   v_reach=v_reach, holes=holes)
        except _DETECTION_ERRORS as exc:
            for a in ARM_LANDMARKS[1:]:
                missing[f"{side}_{a}"] = f"{side} arm traced but its joints not found ({exc})"
            continue
        arm_lms, joint_off, axis, depth, cropped = found
        for a, p in arm_lms.items():
            c = ARM_CONFIDENCE[a] * arm_conf[side] / 0.8
            lm[f"{side}_{a}"] = Landmark(p, "auto", c * CROPPED_WRIST_CONFIDENCE
                                         if cropped and a == "wrist" else c)
        offsets[f"{side}_upperarm"] = joint_off
        arm_axes[side] = axis
        axis_depth[f"{side}_arm"] = depth
    # ---- waist, chest ----------------------------------------------------------------------
    # the waist: a share of crotch -> armpits; the chest: of crotch -> the acromions (the
    # shoulders' top, a sharp height wherever the arms are), else of crotch -> armpits.  An
    # arm lying against the trunk leaves a notch that can fade over 10 cm, and where in that
    # fade the armpit is read moved the chest with it (heavy_female_thighs_touch: 93 mm low)
    acro = [lm[f"{sd}_acromion"].position[1] for sd in SIDES if f"{sd}_acromion" in lm]
    for name, y in (("waist", _waist_height(crotch_y, ap)),
                    ("chest", _chest_height(crotch_y, float(np.mean(acro)))
                     if acro else crotch_y + CHEST_ON_TRUNK * (ap - crotch_y))):
        lm[name] = Landmark(_trunk_front(s, trunk_axis, y, sc), "auto",
                            tconf * (crotch_conf / 0.9))
    # ---- legs ----------------------------------------------------------------------------
    leg_axes: dict[str, np.ndarray] = {}
    edge_len = float(np.median(np.linalg.norm(Vk[e_local[:, 0]] - Vk[e_local[:, 1]], axis=1)))
    if legs is not None:
        pelvis_middle = _pelvis_middle(legs)
    for sign, side in ((1.0, "left"), (-1.0, "right")):
        if legs is None:
            continue
        try:
            leg_lms, joint_off, axis, depth = _leg_landmarks(Vk, s, trunk, legs[side],
                                                             crotch_y, sign, H, arm_traces,
                                                             pelvis_middle, edge_len,
                                                             e_local)
        except _DETECTION_ERRORS as exc:
            for n in LEG_LANDMARKS:
                missing[f"{side}_{n}"] = f"{side} leg too short to follow ({exc}): place {side}_{n}"
            continue
        for n, (p, c) in leg_lms.items():
            lm[f"{side}_{n}"] = Landmark(p, "auto", c)
        offsets[f"{side}_thigh"] = joint_off
        leg_axes[side] = axis
        axis_depth[f"{side}_leg"] = depth
    ap = float(np.mean(list(armpit_y.values()))) if armpit_y else np.nan
    lm = _weigh_evidence(lm, H, {"leg": crotch_y, "trunk": ap - crotch_y, "neck": top_y - ap})
    return _analysis(H, crotch_y, armpit_y, tpose, lm, missing, offsets, axis_depth, s, trunk,
                     legs, arm_traces, arm_axes, leg_axes, trunk_axis, hanging, top=top_y,
                     edge_length=edge_len)


#: segments' shares of the stature on the fit set (scripts/fit_landmark_heights.py): mean, sd
SEGMENT_PROPORTIONS = {"leg": (0.473, 0.014), "trunk": (0.267, 0.017), "neck": (0.263, 0.025)}
#: which segment a landmark's height is a share of
_SHARE_OF = {"hip": "leg", "ankle": "leg", "waist": "trunk", "chest": "trunk",
             "neck": "neck"}
#: left and right of a symmetric stance agree in height within about this (metres)
SYMMETRY_TOLERANCE = 0.03


def _weigh_evidence(lm: dict, H: float, segments: dict) -> dict:
    """Lower each landmark's confidence where its cues disagree.

    - A height placed at a share of a segment is as good as the body's proportions are
      ordinary: the confidence falls with the segment's distance (in sds) from the fit
      set's share of the stature.
    - The left and right landmark of a pair should be level in a symmetric stance: the
      confidence of both falls with their height difference.
    """
    out = dict(lm)
    for name, l in lm.items():
        side = name.split("_", 1)[0]
        base = name.split("_", 1)[1] if side in SIDES else name
        f = 1.0
        seg = _SHARE_OF.get(base)
        if seg is not None and np.isfinite(segments[seg]):
            mean, sd = SEGMENT_PROPORTIONS[seg]
            z = (segments[seg] / H - mean) / sd
            f /= 1.0 + (z / 2.0) ** 2
        if side in SIDES:
            other = ("right_" if side == "left" else "left_") + base
            if other in lm:
                dy = float(lm[other].position[1] - l.position[1])
                f /= 1.0 + (dy / SYMMETRY_TOLERANCE) ** 2
        if f < 1.0:
            out[name] = Landmark(l.position, l.source, float(l.confidence * f))
    return out


#: confidence of each arm landmark when the arm is found by the slices (scaled down with
#: the arm's own confidence)
ARM_CONFIDENCE = {"armpit": 0.8, "acromion": 0.6, "elbow": 0.5, "wrist": 0.6, "fingertip": 0.9}
#: the wrist's confidence is scaled by this where the scan cut its hand across (placed on
#: the forearm traced again, without the hand's widest section above it; a weaker cue, as
#: an armpit hidden in a hole: HOLE_CONFIDENCE.  Chosen, not fitted)
CROPPED_WRIST_CONFIDENCE = 0.5
#: the forearm traced again towards a cut hand has left it where a section's centre lies
#: more than this many steps from the one before (its sections follow one another a step
#: apart; past the cut the planes meet a thigh or the trunk, 10 and more steps off on
#: make_stress.py's crop of heldout_25's arm touching the hip.  Chosen, not fitted)
RETRACE_JUMP = 2.0


#: the detected landmarks whose height detection takes as a share of a segment between
#: others: name -> the landmarks that segment is read from.  The chest's is crotch ->
#: acromions (CHEST_ON_TORSO); the hips' the floor -> crotch (HIP_ON_LEG).  (The knee's is a
#: share of the stature, the ankle's 0.089 of the crotch's height: it moves under 1 cm.)
FOLLOWS: dict[str, tuple[str, ...]] = {
    "waist": ("crotch", "left_armpit", "right_armpit"),
    "chest": ("crotch", "left_acromion", "right_acromion"),
    "neck": ("left_armpit", "right_armpit"),
    "left_hip": ("crotch",),
    "right_hip": ("crotch",),
}


def followed_landmarks(analysis: BodyAnalysis, positions: Mapping[str, ArrayLike],
                       names: Iterable[str]) -> dict[str, NDArray[np.float64]]:
    """Detected landmarks placed again from the landmarks they read (FOLLOWS).

    Detection puts the waist, chest, neck and hip landmarks at shares of segments between
    the crotch, the armpits and the acromions it found.  When an operator moves one of
    those, the same rules, on the same slices, give these landmarks from the moved one:
    the waist at WAIST_ON_TRUNK of crotch -> the armpits' mean height, the chest at
    CHEST_ON_TORSO of crotch -> the acromions', the neck at NECK_ABOVE_ARMPIT of the
    armpits -> the body's top (each the trunk's most forward point there on its midline),
    and each hip at the side of the pelvis at HIP_ON_LEG of the crotch's height.

    Parameters
    ----------
    analysis : BodyAnalysis
        The scan's detection (its slices, trunk and limb traces).
    positions : mapping of str to (3,) float64
        The current landmarks, internal frame (every landmark FOLLOWS reads for ``names``).
    names : iterable of str
        Which of FOLLOWS to place.

    Returns
    -------
    dict of str to (3,) float64
        Name -> its new position; names whose segment or slices are missing are left out.
    """
    seg = analysis.segmentation
    if seg is None or seg.trunk.planes.size == 0 or len(analysis.axes.trunk) == 0:
        return {}
    s, trunk, H = seg.slices, seg.trunk, analysis.height
    sc = H / 1.7
    rows = analysis.slice_rows
    y = {n: float(np.asarray(p, float)[1]) for n, p in positions.items()}
    out: dict[str, NDArray[np.float64]] = {}
    contour = None
    for name in names:
        if any(n not in y for n in FOLLOWS.get(name, ("?",))):
            continue
        if name == "waist":
            h = _waist_height(y["crotch"], 0.5 * (y["left_armpit"] + y["right_armpit"]))
            out[name] = _trunk_front(s, analysis.axes.trunk, h, sc, rows=rows)
        elif name == "chest":
            h = _chest_height(y["crotch"], 0.5 * (y["left_acromion"] + y["right_acromion"]))
            out[name] = _trunk_front(s, analysis.axes.trunk, h, sc, rows=rows)
        elif name == "neck":
            if not np.isfinite(analysis.top):
                continue
            h = _neck_height(0.5 * (y["left_armpit"] + y["right_armpit"]), analysis.top)
            out[name] = _trunk_front(s, analysis.axes.trunk, h, sc, below=True, rows=rows)
        elif name in ("left_hip", "right_hip"):
            if not seg.legs or not np.isfinite(analysis.edge_length):
                continue
            if contour is None:                      # one contour for both sides
                h = HIP_ON_LEG * y["crotch"]
                # the contour is the nearest trunk plane's, a scan product: kept per plane
                # (a crotch drag crosses a plane every few mm)
                k = int(trunk.planes[int(np.argmin(np.abs(trunk.centers[:, 1] - h)))])
                contours = analysis.pelvis_contours
                if k not in contours:
                    contours[k] = readonly(find_pelvis_contour(
                        s, trunk, h, seg.arms, _pelvis_middle(seg.legs),
                        edge_length=analysis.edge_length))
                contour = contours[k]
            if len(contour):
                sign = 1.0 if name == "left_hip" else -1.0
                out[name] = _surface_extreme(contour, (sign, 0.0, 0.0))
    return out


def _analysis(H, crotch_y, armpit_y, tpose, lm, missing, offsets, axis_depth, s, trunk, legs,
              arm_traces, arm_axes, leg_axes, trunk_axis, hanging, *, top=float("nan"),
              edge_length=float("nan")) -> BodyAnalysis:
    """Assemble a BodyAnalysis from what was found (empty arrays for parts not found)."""
    empty = np.zeros((0, 3))
    axes = MedialAxes(trunk=empty if trunk_axis is None else trunk_axis,
                      left_arm=arm_axes.get("left", empty), right_arm=arm_axes.get("right", empty),
                      left_leg=leg_axes.get("left", empty), right_leg=leg_axes.get("right", empty))
    pp, pl = [], []
    ap = min(armpit_y.values()) if armpit_y else -np.inf
    parts = [("trunk", trunk.pieces[trunk.centers[:, 1] < ap])] if trunk.planes.size else []
    if legs is not None:
        parts += [("left_leg", legs["left"].pieces), ("right_leg", legs["right"].pieces)]
    for part, pieces in parts:
        m = np.isin(s.piece, pieces)
        pp.append(s.points[m])
        pl.append(np.full(int(m.sum()), PARTS.index(part), np.int8))
    for side, lt in arm_traces.items():
        if side in hanging:
            pts = s.points[np.isin(s.piece, hanging[side][1].pieces)]
        else:
            pts = np.concatenate(lt.points) if lt.points else np.zeros((0, 3))
        pp.append(pts)
        pl.append(np.full(len(pts), PARTS.index(f"{side}_arm"), np.int8))
    seg_obj = Segmentation(height=H, crotch_y=crotch_y, armpit_y=armpit_y, legs=legs or {},
                           trunk=trunk, arms=arm_traces, tpose=tpose, slices=s)
    trunk_depth = (_running_median(trunk.extents[:, 0])
                   if trunk.planes.size else np.zeros(0))
    return BodyAnalysis(height=H, crotch_y=crotch_y, armpit_y=armpit_y, tpose=tpose, axes=axes,
                        landmarks=lm, joint_offsets={k: readonly(v) for k, v in offsets.items()},
                        trunk_depth=readonly(trunk_depth),
                        limb_depth={k: readonly(v) for k, v in axis_depth.items()},
                        part_points=readonly(np.concatenate(pp) if pp else np.zeros((0, 3))),
                        part_labels=readonly(np.concatenate(pl) if pl else np.zeros(0, np.int8)),
                        segmentation=seg_obj, missing=dict(missing), top=float(top),
                        edge_length=float(edge_length))


#: the mirror about the trunk's midline plane x = mid_x, as it acts on a direction
_MIRROR = np.array([-1.0, 1.0, 1.0])


def _mirrored(points, mid_x: float) -> NDArray[np.float64]:
    """Points mirrored about the trunk's midline plane x = ``mid_x`` (the other side's
    landmarks and trace taken for this side's)."""
    x0 = np.array([mid_x, 0.0, 0.0])
    return (np.asarray(points, dtype=np.float64) - x0) * _MIRROR + x0


def _hanging_arm(Vk, tree, s, trunk, hang, sc, e_local, v_edges, mirror_x=None, v_reach=None,
                 holes=None, v_piece=None):
    """(tip, trace, armpit height, armpit point, confidence) of an arm hanging beside the
    trunk: its slice track gives the tip, a trace across its axis the cross-sections.

    mirror_x : for an arm lying against the trunk, the trunk's midline: ``hang`` is then the
    OTHER arm, whose tip is mirrored about the midline and snapped to the surface, and
    traced up across its own axis with the mesh's connectivity until it joins the trunk;
    the armpit is the other armpit mirrored, with confidence MIRROR_CONFIDENCE (symmetry is
    a weaker cue than the slices).

    holes : (open edges over ``Vk``, their loops, the loops' lengths), optional
    (:func:`scanrig.rigging.boundary.boundary_loops`): where the gap between the arm and the
    trunk runs up into a hole (:func:`armpit_hole`), the armpit is at the hole's middle
    height.

    v_piece : (len(Vk),) int, optional
        Each vertex's mesh piece: the trace kept to the arm's (``trace_limb``'s
        ``vertex_piece``, no gap bridged) is taken when it ends within PIECE_KEPT_REACH of
        the armpit, so past a band lost round the arm at the armpit it does not step onto
        the trunk's side, a piece of its own there; else the trace over every piece.
    """
    k, tr = hang
    y_pit = float(s.origin + k * s.spacing)
    low = s.points[np.isin(s.piece, tr.pieces[-4:])]
    tip = low[int(np.argmin(low[:, 1]))]
    d0 = tr.centers[0] - tr.centers[-1]
    if mirror_x is not None:
        tip, d0 = _mirrored(tip, mirror_x), d0 * _MIRROR
        snapped = _snap(tree, Vk, tip)
        if np.linalg.norm(snapped - tip) > 0.05 * sc:
            return None
        tip = snapped

    bridge = 0.0
    pieces = v_piece

    def trace_to(y: float) -> LimbTrace:
        """The arm's trace from the tip up to height ``y``."""
        return trace_limb(Vk, tree, tip, d0, step=0.01 * sc, slab=0.006 * sc, reach=0.15 * sc,
                          merge_ratio=2.2, stop=lambda c: c[1] >= y, edges=e_local,
                          vertex_edges=v_edges, vertex_reach=v_reach, bridge=bridge,
                          vertex_piece=pieces, piece_after=HAND_STEPS)

    def covers(lt: LimbTrace) -> bool:
        return lt.centers.shape[0] >= 10 and \
            lt.centers[-1, 1] - tip[1] >= HANGING_TRACE_COVER * (y_pit - tip[1])

    def first_trace() -> LimbTrace:
        nonlocal bridge
        bridge = 0.0
        lt = trace_to(y_pit)
        if lt.centers[-1, 1] < y_pit:
            # the trace ended below the armpit the slices found: where a band lost
            # right round the arm leaves the hand a piece of its own, a trace that steps
            # across the gap (SPECK_GAP, the farthest normalisation keeps a piece) goes on
            bridge = SPECK_GAP
            again = trace_to(y_pit)
            if again.centers[-1, 1] > lt.centers[-1, 1]:
                lt = again
            else:
                bridge = 0.0
        return lt

    lt = trace_to(y_pit) if pieces is not None else None
    if lt is None or lt.centers[-1, 1] < y_pit - PIECE_KEPT_REACH * sc:
        # kept to the arm's piece, the trace stopped well short of the armpit: the arm goes
        # on on another piece (a band lost round it lower down, whose partial sections the
        # trace over every piece walks through, and the elbow's bend is read on them), and
        # the trace over every piece stands
        pieces = None
        lt = first_trace()
    if not covers(lt):
        # it lost the arm (a hole across the hand broke its sections), and what it
        # measured is not this arm
        return None
    # armpit: the top of the gap, on the arm's inner side at the armpit
    piece_pts = s.points[s.piece == tr.pieces[0]]
    tp = s.points[s.piece == trunk.pieces[np.argmin(np.abs(trunk.planes - k))]]
    dd, _ = cKDTree(tp).query(piece_pts)
    pit = piece_pts[int(np.argmin(dd))]
    hole = None if holes is None or mirror_x is not None else armpit_hole(
        Vk, holes[0], holes[1], pit, y_pit, 2.0 * s.spacing, ARMPIT_HOLE_REACH * sc,
        ARMPIT_HOLE_SIZE * sc)
    if hole is not None:
        # the slices see the arm apart from the trunk up to the hole's top, where the mesh
        # closes again: the junction is hidden in the hole, and put at its middle
        y_hole = hole
        held = trace_to(y_hole)
        if held.centers.shape[0] >= 10:
            pit = _snap(tree, Vk, np.array([pit[0], y_hole, pit[2]]))
            return tip, held, y_hole, pit, HOLE_CONFIDENCE
    if mirror_x is not None:
        pit = _mirrored(pit, mirror_x)
    else:
        # an upper arm lying against the trunk joins it below the armpit: the armpit is the
        # top of the notch between the arm's and the trunk's lobes in the joined contour
        x_arm = float(s.piece_center[tr.pieces[0], 0])
        k_top, contrast = notch_top(s, k + 1, x_arm, 2.0 * pit[0] - x_arm, 1.7 * sc,  # H
                                    decide_a_plateau_up=False)
        conf = 0.8
        if k_top > k + 1:
            # from the split's plane up by the notch's (fractional) length past the plane
            # above it, so the armpit moves continuously with the notch
            y_pit = float(s.origin + (k_top - 1) * s.spacing)
            pit = _snap(tree, Vk, np.array([pit[0], y_pit, pit[2]]))
            # the notch's contrast says how sure its top is; at the split's own plane
            # (a gap closing) the slices' 0.8 holds, and between them the two are blended
            # over the first plane, so the confidence follows the top continuously
            frac = float(np.clip(k_top - (k + 1), 0.0, 1.0))
            conf = 0.8 + frac * (float(np.clip(0.3 + contrast, 0.3, 0.8)) - 0.8)
            higher = trace_to(y_pit)
            # it retraces the trace up to the split and goes on; one that ends lower than
            # that turned down past it (off the arm, down the trunk's side: a band lost
            # round the arm at the shoulder), so the trace up to the split stands
            if higher.centers[-1, 1] >= lt.centers[-1, 1]:
                lt = higher
        return tip, _up_to_highest(lt), y_pit, pit, conf
    return tip, _up_to_highest(lt), y_pit, _snap(tree, Vk, pit), MIRROR_CONFIDENCE


def _up_to_highest(lt: LimbTrace) -> LimbTrace:
    """A hanging arm's trace (tip first) up to its highest section: it is traced up to the
    armpit's height, and sections after the highest that lie lower have turned into the
    trunk where the arm joins it (a section twice the arm's, its centre on the trunk's side)."""
    top = int(np.argmax(lt.centers[:, 1]))
    return lt if top == len(lt.centers) - 1 else lt.head(top + 1)


#: a hanging arm's trace kept to the arm's mesh piece (with no gap bridged) that ends more
#: than this (x stature / 1.7 m) below the armpit the slices found is not taken; the trace
#: over every piece is (chosen, not fitted: a band lost round the arm at the armpit leaves
#: the piece's top 1-2 cm below it, one at the elbow some 30 cm)
PIECE_KEPT_REACH = 0.05
#: a hanging arm's trace from its tip must rise at least this share of the way to the
#: armpit the slices found, else it lost the arm and the arm is traced another way
#: (_geodesic_arm).  On the 20 shared scans, the sample, 28 held-out and 110 stress scans
#: every trace that found its arm rose 0.95-1.02 of the way; the one that did not (a 12 cm
#: hole across make_stress.py's hole_random__heldout_18's left hand) 0.24 (chosen between
#: them, not fitted)
HANGING_TRACE_COVER = 0.5
#: an open edge this close to the armpit the slices found (x stature / 1.7 m; about one
#: and a half edges of a 25K-triangle body, whose edges are some 13 mm) is the rim of a hole
#: the gap runs up into (chosen, not fitted)
ARMPIT_HOLE_REACH = 0.02
#: ... and its rim stays this close to the armpit (x stature / 1.7 m; 15 cm at 1.7 m):
#: a hole of the armpit's hollow (make_stress.py's are balls 0.06 of the stature across,
#: whose rims run up to 0.065 of it from the armpit the slices find); a sensor seam that
#: runs down the body's side is longer and is not the armpit's hole (chosen, not fitted)
ARMPIT_HOLE_SIZE = 0.15
#: confidence of an armpit in a hole: the junction itself is not seen (as an arm
#: found along the surface, GEODESIC_CONFIDENCE)
HOLE_CONFIDENCE = 0.5


def armpit_hole(vertices: ArrayLike, open_edges: ArrayLike, loops: ArrayLike,
                armpit: ArrayLike, height: float, depth: float, reach: float, size: float
                ) -> float | None:
    """The middle height of a hole that hides an armpit, or None when none does.

    The slices find the armpit where the arm's section last stands apart from the trunk's.
    Where the scanner saw nothing of the armpit's hollow (a hole in the mesh: the sensors
    seldom see into it) the two sections stay apart up to the hole's top,
    where the mesh closes again, and the armpit found is there.  The junction of the arm
    and the trunk is hidden somewhere in the hole's height: the armpit is put at its
    middle, at most half the hole's height off (at its top, the whole height).  On
    make_stress.py's three armpit-hole scans the neck joint, which follows the armpits,
    is 2-16 mm off with the armpit there, 6-123 mm with it at the top, 2-25 mm at the
    bottom.

    Parameters
    ----------
    vertices : (n, 3) float64
        The body's vertices, internal frame.
    open_edges : (b, 2) int64
        Its open edges (over ``vertices``).
    loops : (b,) int64
        Each open edge's loop (:func:`scanrig.rigging.boundary.edge_loops`).
    armpit : (3,) float64
        The armpit the slices found.
    height : float
        Its height (the slices' plane).
    depth : float
        How far below ``height`` a hole must reach to count (metres; less is the slices'
        own step).
    reach : float
        How near the armpit the hole's rim must pass (metres).
    size : float
        How far from the armpit the rim may run (metres): a longer opening (a sensor seam
        down the body's side) is not the armpit's hole.

    Returns
    -------
    float or None
        Halfway between the lowest and the highest point of the loops whose rim passes
        within ``reach`` of ``armpit`` and stays within ``size`` of it, when they reach
        more than ``depth`` below ``height`` and up to within ``depth`` of it; else None.
    """
    V = np.asarray(vertices, dtype=np.float64)
    E = np.asarray(open_edges, dtype=np.int64).reshape(-1, 2)
    if len(E) == 0:
        return None
    loop = np.asarray(loops, dtype=np.int64)
    near = np.linalg.norm(V[E] - np.asarray(armpit, dtype=np.float64), axis=2).min(axis=1)
    ids = np.unique(loop[near < reach])
    if ids.size == 0:
        return None
    rim = V[E[np.isin(loop, ids)]]
    if np.linalg.norm(rim - np.asarray(armpit, dtype=np.float64), axis=2).max() > size:
        return None
    lo, hi = float(rim[:, :, 1].min()), float(rim[:, :, 1].max())
    if lo < height - depth and hi > height - depth:
        return 0.5 * (lo + hi)
    return None


#: confidence of an arm found along the surface (geodesic tip, connectivity-only trace)
GEODESIC_CONFIDENCE = 0.5
#: hand length, fraction of stature (Drillis & Contini: 0.108 H): a trace from the fingertip
#: widens over the hand without having reached the trunk
HAND_LENGTH = 0.108
#: the sections of 0.01 x stature / 1.7 m an arm's trace from the fingertip takes over the hand
HAND_STEPS = int(HAND_LENGTH * 1.7 / 0.01)


def _geodesic_arm(Vk, tree, e_local, v_edges, lm, crotch_y, sign, mid_x, H, v_reach=None,
                  short=None, lowest_join=-np.inf):
    """An arm the horizontal slices never separate (lying against the trunk), found along
    the surface: the fingertip is the point of its side above the thighs farthest from
    the crotch along the mesh's edges (the path runs up the trunk, over the shoulder and
    down the arm; a hand lying against the hip shares no edge with it), then the arm is
    traced up across its own axis with the mesh's connectivity alone, which keeps it apart
    from the trunk it touches, up to where they join (the armpit).

    A hand that is a piece of its own (a band lost right round the forearm), lower than
    that farthest point, gives the fingertip instead (:func:`_piece_apart_tip`), and the
    trace from it steps across the gap (``trace_limb``'s bridge).

    short : dict, optional
        Where a trace that stops too low to be a whole arm (an elbow or forearm the mesh
        joins to the trunk) is left, as ``short["tip"], short["trace"]``, for
        :func:`_arm_completed_by_mirror`.
    lowest_join : float
        A trace that joins the trunk below this height met it at a contact below the armpit
        (an elbow against the waist: JOIN_BELOW_SHARE) and is left in ``short`` too.
    """
    sc = H / 1.7
    start = lm.get("crotch")
    if start is None:
        return None
    i0 = int(tree.query(start.position)[1])
    w = np.linalg.norm(Vk[e_local[:, 0]] - Vk[e_local[:, 1]], axis=1)
    g = sp.coo_matrix((w, (e_local[:, 0], e_local[:, 1])), shape=(len(Vk),) * 2).tocsr()
    dist = dijkstra(g, directed=False, indices=i0)
    inner_edge = 0.05 * sc                  # the arm's side begins this far from the midline
    side = (sign * (Vk[:, 0] - mid_x) > inner_edge) & (Vk[:, 1] > crotch_y - 0.2 * H)
    cand = np.isfinite(dist) & side
    tips = [Vk[np.flatnonzero(cand)[int(np.argmax(dist[cand]))]]] if cand.any() else []
    # a hand the scanner delivered apart (a band lost right round the forearm), or a whole
    # arm exported as a piece of its own, is a piece the surface does not reach: the arm's
    # end is that piece's far end when it lies lower than the farthest point reached
    apart = _piece_apart_tip(Vk, g, i0, side)
    if apart is not None and (not tips or apart[1] < tips[0][1]):
        tips.insert(0, apart)

    def trace_from(start: np.ndarray, bridge: float) -> LimbTrace:
        return trace_limb(Vk, tree, start, np.array([0.0, 1.0, 0.0]), step=0.01 * sc,
                          slab=0.006 * sc, reach=0.15 * sc, cell=None, merge_ratio=2.2,
                          edges=e_local, vertex_edges=v_edges, vertex_reach=v_reach,
                          min_steps_before_merge=HAND_STEPS,
                          bridge=bridge)

    def off_arm(lt: LimbTrace) -> NDArray[np.bool_]:
        return sign * (lt.centers[:, 0] - mid_x) <= inner_edge

    def rose(lt: LimbTrace, tip: np.ndarray) -> bool:
        # an arm hangs down from where it joins the trunk: its trace (with a section)
        # ends 0.15 H or more above the fingertip
        return bool(lt.centers[-1, 1] - tip[1] >= 0.15 * H)

    lt = None
    for tip in tips:
        # from a piece apart the trace steps across the gap to the arm it was cut from
        lt = trace_from(tip, SPECK_GAP if tip is apart else 0.0)
        if lt.centers.shape[0] and not rose(lt, tip):
            # up the arm and on where the mesh joins it to the trunk (under the merge
            # ratio), across it and down the other side to a foot: cut where it joined,
            # it may have risen as an arm does
            cut = _cut_at_join(lt, off_arm(lt))
            if cut is not lt and rose(cut, tip):
                lt = cut
        if lt.centers.shape[0] >= 10 and rose(lt, tip):
            break
    if lt is None:
        return None
    # an arm: long and hanging down from where it joins the trunk
    if lt.centers.shape[0] < 10 or not rose(lt, tip):
        if short is not None:
            short.update(tip=tip, trace=lt)
        return None
    # a trace that reaches the arm's side's inner edge (where no arm's fingertip is looked
    # for) has left the arm: over the shoulder to the neck, its sections as wide as the
    # arm's.  It joined the trunk where its section grew most against the sections below
    lt = _cut_at_join(lt, off_arm(lt))
    # the last sections run over the shoulder into the trunk: the arm ends a few cm below
    # where the trace joined it, and the armpit is the arm's inner side lifted to there
    y_top = float(lt.centers[-1, 1])
    i = int(np.flatnonzero(lt.centers[:, 1] < y_top - 0.04 * sc)[-1])
    lt = lt.head(i + 1)
    if y_top < lowest_join:
        # it joined the trunk far below any armpit: at an elbow or forearm the mesh joins
        # to the waist, a trace too short for the whole arm (as one that stopped lower)
        if short is not None:
            short.update(tip=tip, trace=lt)
        return None
    q = lt.points[-1]
    inner = q[int(np.argmin(sign * (q[:, 0] - mid_x)))]
    pit = _snap(tree, Vk, np.array([inner[0], y_top, inner[2]]))
    return tip, lt, y_top, pit, GEODESIC_CONFIDENCE


#: the sections below a trace's section that its growth is measured against (_cut_at_join)
JOIN_WINDOW = 5
#: an arm's surface trace that joins the trunk more than this share of the stature below the
#: trunk's share of the armpits (:func:`_armpit_on_trunk`) joined it at a contact below the
#: armpit (an elbow against the waist).  Measured on the 85 arms found along the surface in
#: 47 of 206 shared, held-out and stress scans (every female_arms_* and heavy or pregnant
#: female variant): the join lies from 0.023 H above to 0.036 H below that share on 83, and
#: 0.108 and 0.113 H below it on the two that joined at an elbow (seed 123's heldout_05,
#: seed 5150's heldout_25; their armpits 138-167 mm below the operator's).  Chosen in that
#: gap, not fitted
JOIN_BELOW_SHARE = 0.07


def _cut_at_join(lt: LimbTrace, off_arm: NDArray[np.bool_]) -> LimbTrace:
    """``lt`` (an arm's trace, tip first) up to where it joined the trunk, when it runs on
    past that for JOIN_WINDOW sections or more beyond the first one ``off_arm`` marks
    (True: not on the arm); else ``lt`` itself (a trace whose last sections turn into the
    trunk as they join it ends there already).

    The join is the section, up to that first one off the arm, that is largest against the
    median of the JOIN_WINDOW sections below it, those sections all past the hand
    (HAND_STEPS); the trace is cut just below it (that section's ``merged_at``).
    """
    off = np.flatnonzero(off_arm)
    if off.size == 0 or len(lt.centers) - int(off[0]) <= JOIN_WINDOW:
        return lt
    stop = int(off[0])
    first = HAND_STEPS + JOIN_WINDOW
    if stop < first:
        return lt
    sizes = np.asarray(lt.sizes, dtype=np.float64)
    growth = [sizes[k] / max(float(np.median(sizes[k - JOIN_WINDOW:k])), 1e-9)
              for k in range(first, stop + 1)]
    return lt.head(first + int(np.argmax(growth)))


#: a piece of its own counts as an arm's hand, or as the arm, when it has at least this many
#: vertices (fewer are specks the scan kept near the body; chosen, not fitted)
PIECE_APART_MIN = 50


def _piece_apart_tip(Vk, g, i0, side) -> NDArray[np.float64] | None:
    """The far end of the lowest-reaching piece the surface does not reach from vertex
    ``i0`` (the crotch; ``g`` the mesh's edge graph, weighted by length) that lies wholly
    in ``side`` (an arm's side above the thighs) and has at least PIECE_APART_MIN vertices:
    its point farthest along its surface from its top (the fingertip of a hand hanging
    from its cut, or of an arm hanging from its shoulder).  None when there is none.

    Normalisation keeps such a piece only when it lies within SPECK_GAP of the body: a hand
    the scanner cut off by losing a band of forearm, or an arm exported apart.
    """
    n_pieces, piece = connected_components(g, directed=False)
    if n_pieces < 2:
        return None
    counts = np.bincount(piece, minlength=n_pieces)
    outside = np.bincount(piece[~side], minlength=n_pieces)
    ok = (counts >= PIECE_APART_MIN) & (outside == 0)
    ok[piece[i0]] = False
    if not ok.any():
        return None
    idx = np.flatnonzero(ok[piece])
    members = np.flatnonzero(piece == piece[idx[int(np.argmin(Vk[idx, 1]))]])
    top = members[int(np.argmax(Vk[members, 1]))]
    dist = dijkstra(g, directed=False, indices=int(top))[members]
    return Vk[members[int(np.argmax(np.where(np.isfinite(dist), dist, -1.0)))]].copy()


def _arm_completed_by_mirror(Vk, tree, tip, short, other, mid_x, H):
    """An arm whose own trace from the fingertip stops where the mesh joins it to the trunk
    (an elbow against the waist), completed above that point by the other arm's trace
    mirrored about the trunk's midline: the hand and forearm are this arm's own sections,
    the rest are planes where the other arm's are, mirrored (the landmarks are cut from
    this side's surface on them).  The armpit is the other's mirrored and snapped.  The
    pose's symmetry is an assumption, so the confidence is MIRROR_CONFIDENCE.

    tip : (3,) float64 the fingertip; short : LimbTrace this arm's own trace (tip first);
    other : the other arm as :func:`_geodesic_arm` returns it.  Returns the same, or None
    when the other arm does not reach above where this trace stopped.
    """
    sc = H / 1.7
    _, olt, o_ypit, o_pit, _ = other
    # the own sections well below where the trace joined the trunk
    keep = short.centers[:, 1] < short.centers[-1, 1] - 0.04 * sc
    k = int(np.count_nonzero(np.cumprod(keep)))
    y_cut = float(short.centers[k - 1, 1]) if k else float(tip[1])
    above = np.flatnonzero(olt.centers[:, 1] > y_cut)
    if above.size < 5 or o_ypit <= y_cut:
        return None
    j0 = int(above[0])
    lt = LimbTrace(centers=np.concatenate([short.centers[:k], _mirrored(olt.centers[j0:], mid_x)]),
                   normals=np.concatenate([short.normals[:k], olt.normals[j0:] * _MIRROR]),
                   sizes=np.concatenate([short.sizes[:k], olt.sizes[j0:]]),
                   points=list(short.points[:k]) + [_mirrored(q, mid_x) for q in olt.points[j0:]],
                   merged_at=k + len(olt.centers) - j0)
    return tip, lt, o_ypit, _snap(tree, Vk, _mirrored(o_pit, mid_x)), MIRROR_CONFIDENCE


#: the landmarks of an arm an operator places for detection to find the rest of it from
#: (analyse_body's ``given``)
GIVEN_ARM_HINTS: tuple[str, ...] = ("armpit", "fingertip")
#: confidence of an arm found from its placed armpit and fingertip: the part of it the mesh
#: joins to the trunk is cut off at a boundary interpolated between them, not seen
GIVEN_ARM_CONFIDENCE = 0.4
#: the hand's breadth, fraction of stature (Drillis & Contini: 0.055 H)
HAND_BREADTH = 0.055
#: a plane through a placed fingertip cuts the finger's end, narrower than this share of the
#: stature (half the hand's breadth: two fingers side by side); a wider section holds what
#: the mesh joins to the tip (the thigh it touches)
TIP_SECTION = 0.5 * HAND_BREADTH
#: steps of 0.01 x stature / 1.7 m above such a fingertip where a two-click arm's trace may
#: start instead, for a plane that cuts the finger alone
TIP_RESTARTS = 2


#: confidence of an arm whose armpit is proposed at the trunk's share (:func:`_armpit_proposed`;
#: chosen, not fitted: below every other method's, and the QA names such an arm whatever
#: it is): on the 20 shared scans that height lies 6-63 mm from the operator's armpit
#: (median 33 above it), where the slices' armpits lie a median 14.5 mm off
PROPOSED_ARM_CONFIDENCE = 0.1


def _armpit_proposed(s: Slices, short: LimbTrace, sign: float, mid_x: float,
                     y_pit: float) -> NDArray[np.float64]:
    """An armpit at height ``y_pit`` for an arm whose trace from the fingertip (``short``,
    tip first) stopped where the mesh joins it to the trunk: on the slice nearest that
    height, one arm's width (the median of the trace's last five sections) in from the
    body's side, halfway between the slice's front and back there (:func:`_given_arm`
    snaps it)."""
    k = int(round((y_pit - s.origin) / s.spacing))
    pts = s.points[s.plane == k]
    pts = pts[sign * (pts[:, 0] - mid_x) > 0]
    width = float(np.median(short.sizes[-5:]))
    c = short.centers[-1]
    if len(pts) == 0:
        return np.array([c[0], y_pit, c[2]])
    outer = float(pts[int(np.argmax(sign * pts[:, 0])), 0])
    x = outer - sign * width
    if sign * (x - mid_x) <= 0:
        x = 0.5 * (outer + mid_x)
    near = pts[np.abs(pts[:, 0] - x) < 0.5 * width, 2]
    z = 0.5 * (float(near.min()) + float(near.max())) if near.size else float(c[2])
    return np.array([x, y_pit, z])


def _given_arm(Vk, tree, e_local, v_edges, fingertip, armpit, sign, H, v_reach=None):
    """An arm the slices and the surface never separate from the trunk, from its placed
    fingertip and armpit: (tip, trace, armpit height, armpit, confidence) as
    :func:`_hanging_arm` gives them.

    From the fingertip the arm is traced up across its own axis with the mesh's
    connectivity alone (as :func:`_geodesic_arm` does), which keeps the hand and forearm
    apart from the hip they lie against, up to where the mesh joins them (or to the
    armpit's height).  Above there, to the armpit, each horizontal plane's contour is cut
    at a vertical plane between the arm and the trunk, interpolated from the inner side
    of the last section traced (where the mesh joined them) to the placed armpit (where
    the arm leaves the trunk), and the arm is the part of the contour on its side, near
    the section below.  Returns None when the trace from the fingertip does not go up.

    An arm stretched sideways (its fingertip less than 0.1 H below the armpit) is traced
    from the fingertip towards the armpit, to 0.06 H / 1.7 m short of it across the body,
    as :func:`_tpose_arm` traces one from the body's side to the trunk's.
    """
    sc = H / 1.7
    tip = _snap(tree, Vk, np.asarray(fingertip, dtype=np.float64))
    pit = _snap(tree, Vk, np.asarray(armpit, dtype=np.float64))
    y_pit = float(pit[1])
    if y_pit <= tip[1] + 0.1 * H:
        return _given_sideways_arm(Vk, tree, e_local, v_edges, tip, pit, sign, H, v_reach)

    up = np.array([0.0, 1.0, 0.0])

    def trace(bridge: float, start: NDArray[np.float64] = tip) -> LimbTrace:
        return trace_limb(Vk, tree, start, up, step=0.01 * sc,
                          slab=0.006 * sc, reach=0.15 * sc, cell=None, merge_ratio=2.2,
                          edges=e_local, vertex_edges=v_edges, vertex_reach=v_reach,
                          stop=lambda c: c[1] >= y_pit,
                          min_steps_before_merge=HAND_STEPS, bridge=bridge)

    start = tip
    lt = trace(0.0)
    for k in range(1, TIP_RESTARTS + 1):
        if not (lt.sizes.size and lt.sizes[0] > TIP_SECTION * H):
            break
        # the plane through the fingertip cut more than a finger: the mesh joins the tip
        # to the thigh it touches, and the trace would follow the thigh.  It starts a step
        # higher, where the plane cuts the finger alone, if there is such a step
        higher = tip + k * 0.01 * sc * up
        again = trace(0.0, higher)
        if again.sizes.size and again.sizes[0] <= TIP_SECTION * H:
            start, lt = higher, again
    if lt.centers.shape[0] and lt.centers[-1, 1] < y_pit - 0.05 * sc:
        # it ended well below the armpit: across a band lost round the forearm
        # (the fingertip on a hand that is a piece of its own) it goes on
        again = trace(SPECK_GAP, start)
        if again.centers.shape[0] and again.centers[-1, 1] > lt.centers[-1, 1]:
            lt = again
    if lt.centers.shape[0] < 5:
        return None
    # a section whose centre steps off the trace's axis has met the trunk beside the arm
    # (a plane under the armpit cutting the shoulder's side): the arm ends before it, and
    # joins the trunk there
    off = _off_axis_section(lt, RETRACE_JUMP * 0.01 * sc)
    joined = off < len(lt.centers) or lt.merged_at < len(lt.centers)
    lt = lt.head(off)
    centers, normals, sizes = list(lt.centers), list(lt.normals), list(lt.sizes)
    points = list(lt.points)
    if joined or lt.centers[-1, 1] < y_pit - 0.01 * sc:
        # the trace ran into the trunk: its last sections already straddle the join
        keep = lt.centers[:, 1] < lt.centers[-1, 1] - 0.04 * sc
        k = max(int(np.count_nonzero(np.cumprod(keep))), 3)
        centers, normals, sizes, points = centers[:k], normals[:k], sizes[:k], points[:k]
        y0 = float(centers[-1][1])
        q0 = points[-1]
        x0 = float(q0[int(np.argmin(sign * q0[:, 0])), 0])      # its inner side
        ref = float(np.median(sizes[-5:]))
        for y in np.arange(y0 + 0.01 * sc, y_pit, 0.01 * sc):
            f = (y - y0) / max(y_pit - y0, 1e-9)
            x_cut = (1.0 - f) * x0 + f * float(pit[0])
            c = centers[-1]
            pts = plane_contour(Vk, e_local, 1, float(y), near=np.array([c[0], y, c[2]]),
                                radius=1.5 * ref)
            pts = pts[sign * (pts[:, 0] - x_cut) > 0] if len(pts) else pts
            if len(pts) < 3:
                break
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            centers.append(np.array([0.5 * (lo[0] + hi[0]), float(y), 0.5 * (lo[2] + hi[2])]))
            normals.append(up)
            sizes.append(float(0.5 * ((hi[0] - lo[0]) + (hi[2] - lo[2]))))
            points.append(pts)
        if centers[-1][1] < y_pit - 0.05 * sc:
            return None
    trace = LimbTrace(centers=np.array(centers), normals=np.array(normals),
                      sizes=np.array(sizes), points=points, merged_at=len(centers))
    return tip, trace, y_pit, pit, GIVEN_ARM_CONFIDENCE


def _given_sideways_arm(Vk, tree, e_local, v_edges, tip, pit, sign, H, v_reach=None):
    """:func:`_given_arm` of an arm stretched sideways, from its placed fingertip and
    armpit (snapped to the mesh): traced from the fingertip towards the armpit until the
    centre is within 0.06 H / 1.7 m of it across the body (where :func:`_tpose_arm` stops
    outside the trunk's side), or until the section grows four times its running size.
    Returns None for a trace of fewer than ten sections or one that ends short of that
    place by more than a tenth of the arm."""
    sc = H / 1.7
    toward = pit - tip
    toward[1] = 0.0
    if not np.any(toward):
        return None
    limit = sign * float(pit[0]) + 0.06 * sc

    def reached(c: np.ndarray) -> bool:
        return sign * c[0] < limit

    lt = trace_limb(Vk, tree, tip, toward, step=0.01 * sc, slab=0.006 * sc,
                    reach=0.15 * sc, merge_ratio=4.0, stop=reached, edges=e_local,
                    vertex_edges=v_edges, vertex_reach=v_reach)
    if lt.centers.shape[0] < 10 or \
            sign * lt.centers[-1, 0] - limit > 0.1 * (sign * float(tip[0]) - limit):
        return None
    return tip, lt, float(lt.centers[-1, 1]), pit, GIVEN_ARM_CONFIDENCE


def _off_axis_section(lt: LimbTrace, limit: float) -> int:
    """The first section of a trace (past its hand's HAND_STEPS) whose centre lies more than
    ``limit`` across the trace's axis from the centre before (the part of the step square
    to the section before's normal: a step along the axis, however long, as across a band
    the trace bridged, is not off it); the trace's length where none is."""
    step = np.diff(lt.centers, axis=0)
    n = lt.normals[:-1] / np.linalg.norm(lt.normals[:-1], axis=1, keepdims=True)
    across = np.linalg.norm(step - np.sum(step * n, axis=1, keepdims=True) * n, axis=1)
    off = np.flatnonzero(across[HAND_STEPS:] > limit)
    return int(off[0]) + HAND_STEPS + 1 if off.size else len(lt.centers)


def _tpose_arm(Vk, tree, s, trunk, crotch_y, H, sign, e_local, v_edges, v_reach=None,
               v_piece=None):
    """An arm stretched sideways: traced from the body's lateral extreme inwards
    (``v_piece``: each vertex's mesh piece, which the trace keeps to when it reaches the
    trunk so, as in :func:`_hanging_arm`)."""
    sc = H / 1.7
    upper = Vk[Vk[:, 1] > crotch_y + 0.2 * H]
    tip = _surface_extreme(upper, (sign, 0.0, 0.0))
    half = _trunk_half_width(s, trunk, tip[1] - 0.2 * sc, sign)

    def reached(c: np.ndarray) -> bool:
        return sign * c[0] < half + 0.06 * sc

    def trace(bridge: float, pieces) -> LimbTrace:
        return trace_limb(Vk, tree, tip, np.array([-sign, 0.0, 0.0]), step=0.01 * sc,
                          slab=0.006 * sc, reach=0.15 * sc, merge_ratio=4.0, stop=reached,
                          edges=e_local, vertex_edges=v_edges, vertex_reach=v_reach,
                          bridge=bridge, vertex_piece=pieces, piece_after=HAND_STEPS)

    # kept to the arm's mesh piece, with no gap bridged, the trace is taken when it reaches
    # the trunk; else the trace over every piece stands (as a hanging arm's, _hanging_arm)
    lt = trace(0.0, v_piece) if v_piece is not None else None
    if lt is None or not (lt.centers.shape[0] and reached(lt.centers[-1])):
        lt = trace(0.0, None)
        if lt.centers.shape[0] and not reached(lt.centers[-1]):
            # it ended short of the trunk: across a band lost round the arm it goes on
            again = trace(SPECK_GAP, None)
            if again.centers.shape[0] > lt.centers.shape[0]:
                lt = again
    if lt.centers.shape[0] < 10:
        return None
    q = lt.points[-1]
    return tip, lt, float(lt.centers[-1, 1]), q[int(np.argmin(q[:, 1]))], 0.8


def _arm_landmarks(Vk, tree, s, trunk, lt, armpit, armpit_y, sign, tpose, H, e_local, *,
                   v_edges=None, v_reach=None, holes=None):
    """Armpit, acromion, elbow, wrist of one traced arm, the shoulder joint's offset from
    the acromion, the arm's medial axis (shoulder -> tip), its depth along the axis, and
    whether the scan cut its hand across.
    e_local : (e, 2) int64 the mesh's edges over ``Vk`` (the contours are cut from them);
    v_edges, v_reach : their vertex-edge incidence and longest edges (for a trace again);
    holes : the mesh's open edges over ``Vk`` as boundary_loops gives them.  A hand whose
    far half holds an opening wider than a palm (the scanner's volume cropped it:
    boundary.hand_cut_across) starts the trace at the cut, where the sections tilt; the
    trace's hand end is then traced again from the forearm (:func:`_hand_retraced`) and the
    wrist found on those sections (:func:`_cut_wrist_on_trace`)."""
    sc = H / 1.7
    C, cum, L, sizes = _trace_profile(lt)
    iw, w_pos = _wrist_on_trace(cum, L, sizes)
    # the shoulder joint from the arm's own trace (a hand traced again changes the trace's
    # length, and with it the share taken for the upper arm's axis)
    joint, _ = _shoulder_joint(Vk, s, trunk, C, cum, L, sign, armpit_y, tpose, H)
    hand_index = _hand_vertices(Vk, tree, e_local, lt, iw, H)
    cropped = False
    if holes is not None and len(holes[0]) and v_edges is not None:
        hand = np.zeros(len(Vk), dtype=bool)
        hand[hand_index] = True
        if hand_cut_across(Vk, None, hand, lt.centers[iw], H, loops=holes) is not None:
            again = _hand_retraced(Vk, tree, e_local, v_edges, v_reach, lt, cum, H)
            if again is not None:
                (lt, k), cropped = again, True
                C, cum, L, sizes = _trace_profile(lt)
                iw, w_pos = _cut_wrist_on_trace(cum, sizes, k)
                hand_index = _hand_vertices(Vk, tree, e_local, lt, iw, H)
    # the top of the shoulder as an operator takes it: the surface nearest a point well above
    # the joint (make_landmarks.py's 0.08 H) on the arm's side of the neck-shoulder junction
    acromion = find_acromion(Vk, joint, sign, H)
    if acromion is None:
        acromion = _snap(tree, Vk, joint + np.array([0.0, ACROMION_PROBE * H, 0.0]))
    # elbow: where the arm's axis bends between wrist and shoulder joint (the paper's
    # medial axis has its corner there); an arm too straight for its bend to stand out of
    # the sections' jitter: midway (by arc length) between them
    arm = np.concatenate([C, joint[None]])      # tip ... armpit, shoulder joint
    seg = np.linalg.norm(np.diff(arm, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    e_pos = float(np.clip(_elbow_position(arm, cum, iw), w_pos + 1.0, len(C) - 1))
    # the operator clicks the surface nearest each joint (the joint sits behind the
    # section's centre: its back) and the fingertip farthest from the wrist
    wrist_c = lt.centers[iw]
    hand_pts = _hand_surface(Vk, tree, lt, iw, H, hand_index)
    # (the hard extreme: a soft one lies between the fingers, and the surface nearest it
    # on the side of any of them)
    tip = hand_pts[int(np.argmax(np.linalg.norm(hand_pts - wrist_c, axis=1)))]
    lms = {"armpit": armpit, "acromion": acromion, "fingertip": tip,
           "wrist": _section_point(Vk, e_local, lt, w_pos, WRIST_POSTERIOR, sc),
           "elbow": _section_point(Vk, e_local, lt, e_pos, ELBOW_POSTERIOR, sc)}
    depth = np.array([np.ptp(q[:, 2]) if len(q) else np.nan for q in lt.points])
    depth = _running_median(np.nan_to_num(depth, nan=float(np.nanmedian(depth))))
    return (lms, joint - acromion, arm[::-1].copy(),
            np.concatenate([depth[-1:], depth])[::-1].copy(), cropped)


def _trace_profile(lt: LimbTrace):
    """A trace's smoothed centres (k, 3), their arc lengths from the tip (k,), the whole
    length and the sections' sizes (k,) with one-slice dips at scan holes filtered out."""
    C = smooth_polyline(lt.centers, 3)
    seg = np.linalg.norm(np.diff(C, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return C, cum, float(cum[-1]), _running_median(lt.sizes)


def _wrist_on_trace(cum: np.ndarray, L: float, sizes: np.ndarray) -> tuple[int, float]:
    """On an arm's trace (tip first; arc lengths ``cum``, length ``L``, filtered section
    sizes): the forearm's narrowest section ``iw`` just above the hand's widest one (the
    hand is wider, the forearm thicker), where the hand's vertices begin and the elbow's
    search starts, and the wrist's fractional index, where that narrowest part ends
    towards the hand.

    On the sizes smoothed over three sections, the wrist is where they first rise, from
    the narrowest, WRIST_RISE above it on the hand's side, interpolated between the two
    sections that straddle that level.  The narrowest section itself is ill-defined where
    the forearm is as narrow over several sections (a plateau within a millimetre), and a
    shift of the trace's steps (they start at the fingertip) moved it a whole section or
    more; the level's crossing, on the steep rise into the hand, moves with them only as
    far as they do."""
    hand = cum < 0.32 * L
    peak = np.where(hand, sizes, -np.inf)
    # the hand's widest section nearest the wrist (palm and thumb base can both be wide)
    ip = int(np.flatnonzero(peak >= 0.9 * peak.max())[-1])
    win = (cum > cum[ip]) & (cum <= cum[ip] + 0.25 * L) & (cum < 0.55 * L)
    if not win.any():
        iw = int(0.33 * len(cum))
        return iw, float(iw)
    inside = np.flatnonzero(win)
    iw = int(inside[np.argmin(sizes[inside])])
    smooth = _smoothed_over_three(sizes)
    i = int(inside[np.argmin(smooth[inside])])
    level = (1.0 + WRIST_RISE) * smooth[i]
    while i > ip + 1 and smooth[i - 1] <= level:     # along the flat towards the hand
        i -= 1
    if smooth[i - 1] <= level:                         # flat up to the hand's widest
        return iw, float(i)
    return iw, float(i - 1 + (smooth[i - 1] - level) / (smooth[i - 1] - smooth[i]))


def _narrowest_offset(sizes: np.ndarray, iw: int) -> float:
    """Where between sections the narrowest one (index ``iw``) narrows most: the vertex of the
    parabola through it and its two neighbours, of the sizes smoothed over three sections
    (the median's plateaus have no vertex), so the wrist does not move a whole step when the
    trace's steps shift (they start at the fingertip, which a coarser mesh shortens)."""
    return _parabola_vertex(_smoothed_over_three(sizes), iw)


def _smoothed_over_three(sizes: np.ndarray) -> np.ndarray:
    """A trace's section sizes, each the mean of itself and its two neighbours (the end
    ones repeated past the ends): the wrist's rules read them so."""
    return np.convolve(np.pad(sizes, 1, mode="edge"), np.ones(3) / 3, mode="valid")


def _cut_wrist_on_trace(cum: np.ndarray, sizes: np.ndarray, k: int) -> tuple[int, float]:
    """The wrist's section and fractional index on an arm's trace whose first ``k``
    sections (tip first; arc lengths ``cum``, filtered sizes) were traced again from the
    forearm to a cut hand (:func:`_hand_retraced`): the narrowest of them above the widest
    in their distal half (what is left of the palm, at the cut).  Not the arm's rule
    (:func:`_wrist_on_trace`): what the cut leaves of a palm can be narrower than the
    forearm below the elbow, which that rule would take for the hand's widest section."""
    distal = np.flatnonzero(cum[:k] <= 0.5 * cum[k - 1])
    ip = int(distal[np.argmax(sizes[distal])])
    iw = ip + 1 + int(np.argmin(sizes[ip + 1:k])) if ip + 1 < k else ip
    return iw, float(iw) + _narrowest_offset(sizes, iw)


def _hand_retraced(Vk, tree, e_local, v_edges, v_reach, lt: LimbTrace, cum: np.ndarray,
                   H: float) -> tuple[LimbTrace, int] | None:
    """An arm's trace whose hand the scan cut across, its hand end traced again from the
    forearm.

    The first trace starts on the cut's rim, and its sections across the half palm that is
    left tilt its axis (by 45-50 degrees on make_stress.py's crops) and skip the wrist: the
    sections past it are oblique and wider than the forearm's, so its narrowest is read up
    the forearm.  The forearm's own sections stand square to it.  From the section
    HAND_LENGTH of the stature up the trace from its start (beyond the wrist, which a cut
    across the palm leaves under a palm's length, some 0.06 H, from the cut; short of the
    elbow, a forearm's 0.146 H further: Drillis & Contini) the arm is traced back down its
    own axis to the cut (where the sections end, or jump off the arm: RETRACE_JUMP), with
    the mesh's connectivity alone (a hand beside the thigh or the trunk stays apart from
    it); those sections, tip first, replace the first trace's below that section.

    lt : the arm's trace, tip first, with arc lengths ``cum`` of its smoothed centres.
    Returns the trace and how many of its sections (the first) were traced again, or None
    where the first trace is too short or the second finds less than three sections.
    """
    sc = H / 1.7
    step = 0.01 * sc
    j0 = int(np.searchsorted(cum, HAND_LENGTH * H))
    if j0 < 3 or j0 >= len(cum) - 3:
        return None
    down = -lt.normals[j0]
    ahead = float((lt.centers[0] - lt.centers[j0]) @ down)
    rt = trace_limb(Vk, tree, lt.centers[j0], down, step=step, slab=0.006 * sc,
                    reach=0.15 * sc, cell=None, merge_ratio=2.2, edges=e_local,
                    vertex_edges=v_edges, vertex_reach=v_reach,
                    max_steps=int(max(ahead, 0.0) / step) + 10)
    # past the cut the planes may meet a thigh or the trunk within the trace's reach: the
    # trace ends before the first section whose centre jumps from the one before
    gap = np.linalg.norm(np.diff(rt.centers, axis=0), axis=1)
    jump = np.flatnonzero(gap > RETRACE_JUMP * step)
    k = int(jump[0]) + 1 if jump.size else len(rt.centers)
    if k < 3:
        return None
    # the second trace's normals point to the hand: turned, they point to the body
    return LimbTrace(centers=np.concatenate([rt.centers[k - 1::-1], lt.centers[j0 + 1:]]),
                     normals=np.concatenate([-rt.normals[k - 1::-1], lt.normals[j0 + 1:]]),
                     sizes=np.concatenate([rt.sizes[k - 1::-1], lt.sizes[j0 + 1:]]),
                     points=list(rt.points[k - 1::-1]) + list(lt.points[j0 + 1:]),
                     merged_at=k + max(lt.merged_at - j0 - 1, 0)), k


#: the neck's side begins where the top of the shoulder, followed from the shoulder joint
#: towards the neck, first rises steeper than this (dy / dx, over two steps; 76 degrees).
#: Measured (the profile as find_acromion builds it): short of a wall the rise is at most
#: 1.76 over the 106 shoulders of the shared scans, the sample, the 28 held-out scans and
#: the four that put the acromion on the neck (a coarse mesh's vertex spacing, the cap's
#: round, the trapezius); at the neck's side under the head, where the top jumps to the
#: jaw or the ear, 14.1-16.2 (10 shoulders).  4 sits between them, a factor 2.3 above
#: the one and 3.5 below the other
NECK_WALL_SLOPE = 4.0
#: the top of the shoulder is followed in steps of this (fraction of stature / 1.7 m) ...
SHOULDER_PROFILE_STEP = 0.005
#: ... at most this far medial of the joint (the fixed bound the search had before the
#: junction, kept where no wall is found) ...
SHOULDER_PROFILE_REACH = 0.06
#: ... over the points within this of the joint front to back (about a shoulder's half
#: depth; chosen, not fitted)
SHOULDER_PROFILE_DEPTH = 0.06


def find_acromion(vertices: ArrayLike, joint: ArrayLike, sign: float, height: float
                  ) -> NDArray[np.float64] | None:
    """The top of the shoulder above a shoulder joint, as an operator clicks it.

    The surface point nearest a probe ``ACROMION_PROBE * height`` above the joint (as
    make_landmarks.py's operator takes it), among the points above the joint on the arm's
    side of the neck-shoulder junction.  The junction is where the shoulder's top profile
    (the highest point in each step across the body, in a slab as deep as a shoulder around
    the joint), followed from the joint towards the midline, first rises steeper than
    NECK_WALL_SLOPE: the neck's side, which faces sideways, begins there.  The probe sits
    high above the shoulder (0.08 H), so on a short or thick neck, or a long body, the
    neck's side can be nearer it than the shoulder's top; the junction keeps the search on
    the shoulder whatever the neck's width.

    Parameters
    ----------
    vertices : (n, 3) float64
        The body's vertices, internal frame (metres, +Y up).
    joint : (3,) float64
        The shoulder joint's centre.
    sign : float
        +1 for the left shoulder (+X), -1 for the right.
    height : float
        The stature (metres).

    Returns
    -------
    (3,) float64 or None
        A vertex; None when no vertex lies above the joint within the search.
    """
    V = np.asarray(vertices, dtype=np.float64)
    j = np.asarray(joint, dtype=np.float64)
    sc = height / 1.7
    step, reach = SHOULDER_PROFILE_STEP * sc, SHOULDER_PROFILE_REACH * sc
    lateral = sign * (V[:, 0] - j[0])             # + towards the arm, - towards the neck
    above = (V[:, 1] > j[1]) & (lateral > -reach)
    slab = above & (np.abs(V[:, 2] - j[2]) < SHOULDER_PROFILE_DEPTH * sc) & (lateral <= 0)
    junction = -reach
    if np.count_nonzero(slab) >= 3:
        n = int(np.ceil(reach / step))
        k = np.minimum((-lateral[slab] / step).astype(np.int64), n - 1)
        top = np.full(n, -np.inf)
        np.maximum.at(top, k, V[slab, 1])
        have = np.isfinite(top)
        if np.count_nonzero(have) >= 3:
            # each step's top is the highest of it and its two neighbours', and then the
            # highest so far from the joint on: a step a coarse mesh leaves empty or low
            # (the joint's own column holding a few vertices of the cap's round) is not a
            # dip to rise from; the first rise steeper than NECK_WALL_SLOPE over two steps
            # is the neck's side
            pad = np.concatenate([[-np.inf], top, [-np.inf]])
            top = np.maximum(np.maximum(pad[:-2], pad[1:-1]), pad[2:])
            top = np.maximum.accumulate(np.where(np.isfinite(top), top, top[have][0]))
            rise = (top[2:] - top[:-2]) / (2.0 * step)
            steep = np.flatnonzero(rise > NECK_WALL_SLOPE)
            if steep.size:
                junction = -float(steep[0] + 1) * step
    cand = V[above & (lateral >= junction)]
    if not len(cand):
        return None
    probe = j + np.array([0.0, ACROMION_PROBE * height, 0.0])
    return cand[int(np.argmin(np.linalg.norm(cand - probe, axis=1)))].copy()


#: how far from the wrist section's centre the hand's surface is looked for, in hand lengths
#: (HAND_LENGTH): the fingers' ends are about one hand length from it
HAND_REACH = 1.5


def _hand_surface(Vk, tree, lt, iw, H, hand_index):
    """The hand's surface points: the trace's sections from the tip to the wrist (index
    ``iw``), the points within 0.03 H / 1.7 of the trace's start, and the vertices joined
    to them by the mesh's edges beyond the wrist's section and within HAND_REACH hand lengths
    of its centre (``hand_index``: :func:`_hand_vertices`).  The sections are a slab every
    step, so on a hand whose fingers point off the trace's axis (a T-pose's hand turned
    forwards) the fingers' ends lie between or beside them, up to 70 mm from the trace's
    start; the edges reach them."""
    slabs = np.concatenate(lt.points[:iw + 1])
    pts = np.concatenate([slabs, Vk[tree.query_ball_point(lt.centers[0], 0.03 * H / 1.7)]])
    return np.concatenate([pts, Vk[hand_index]])


def _hand_vertices(Vk, tree, e_local, lt, iw, H) -> NDArray[np.int64]:
    """The hand's vertices (indices into ``Vk``, ascending): those beyond the wrist's section
    (index ``iw`` of the trace ``lt``, tip first) and within HAND_REACH hand lengths of its
    centre that the mesh's edges join to the trace's sections from the tip to the wrist.  A
    thigh the hand lies against shares no edge with it (as ``_geodesic_arm`` takes it);
    where a mesh joins them, they stay within HAND_REACH hand lengths of the wrist.  Empty
    without edges."""
    none = np.zeros(0, dtype=np.int64)
    if e_local is None or len(e_local) == 0:
        return none
    wrist_c = lt.centers[iw]
    toward = lt.centers[0] - wrist_c
    norm = float(np.linalg.norm(toward))
    if norm <= 0:
        return none
    near = np.asarray(tree.query_ball_point(wrist_c, HAND_REACH * HAND_LENGTH * H), np.int64)
    inside = np.zeros(len(Vk), dtype=bool)
    inside[near[(Vk[near] - wrist_c) @ (toward / norm) > 0]] = True
    # the flood starts from the sections' points (not the ball, which may touch a thigh); a
    # sample of them, every 8th, holds every piece of a hand, which is one surface anyway
    slabs = np.concatenate(lt.points[:iw + 1])
    seeds = np.unique(tree.query(slabs[::8])[1])
    seeds = seeds[inside[seeds]]
    if seeds.size == 0:
        return none
    local = local_index(inside)                     # the graph of the vertices inside only
    e = local[e_local[inside[e_local[:, 0]] & inside[e_local[:, 1]]]]
    n = int(np.count_nonzero(inside))
    graph = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    _, comp = connected_components(graph, directed=False)
    return np.flatnonzero(inside)[np.isin(comp, comp[local[seeds]])]


#: the elbow's bend is taken only in the middle of the wrist -> shoulder arc: each of the
#: forearm and upper arm is at least this share of it (Drillis & Contini: forearm 0.146 H,
#: upper arm 0.186 H, so 0.44 and 0.56; a corner nearer an end is the wrist or shoulder)
ELBOW_BEND_RANGE = 0.3


def _elbow_position(arm: np.ndarray, cum: np.ndarray, iw: int) -> float:
    """Fractional index in ``arm`` (k, 3: tip ... shoulder joint, arc lengths ``cum``) of
    the elbow: the corner of the axis's significant bend from the wrist ``iw`` to the
    shoulder (where the forearm's and the upper arm's lines meet, taken on the axis), else
    midway; fractional, so that it moves with the surface and not a section at a time."""
    b, _, bent = polyline_bend(arm[iw:])
    s_el = cum[iw + b]
    frac = (s_el - cum[iw]) / max(cum[-1] - cum[iw], 1e-9)
    idx = np.arange(len(arm), dtype=np.float64)
    if bent and ELBOW_BEND_RANGE <= frac <= 1.0 - ELBOW_BEND_RANGE:
        _, s_corner = closest_point_on_polyline(arm[iw:], polyline_corner(arm[iw:], b))
        return float(np.interp(cum[iw] + s_corner, cum, idx))
    return float(np.interp(0.5 * (cum[iw] + cum[-1]), cum, idx))


def _parabola_vertex(values: np.ndarray, i: int) -> float:
    """Offset in (-0.5, 0.5) from index ``i`` of the vertex of the parabola through
    ``values[i - 1: i + 2]`` (0 at an end or where the three are collinear)."""
    if i <= 0 or i >= len(values) - 1:
        return 0.0
    a, b, c = values[i - 1], values[i], values[i + 1]
    den = a - 2.0 * b + c
    if not abs(den) > 1e-12:
        return 0.0
    return float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def _leg_landmarks(Vk, s, trunk, t, crotch_y, sign, H, arms, middle, edge_length, e_local):
    """Hip, knee, ankle of one leg's track: name -> (point, confidence), the hip joint's
    offset from the hip landmark, the leg's medial axis (hip joint -> floor), its depth.
    arms : side -> LimbTrace of the arms found (an arm hanging against the hip is not it);
    middle : (3,) a point inside the pelvis (between the thighs' tops); edge_length : the
    mesh's median edge length; e_local : (e, 2) int64 its edges over ``Vk``."""
    sc = H / 1.7
    A = smooth_polyline(t.centers, 5)
    hy = crotch_y + HIP_ABOVE_CROTCH * H
    upper = (t.centers[:, 1] > 0.6 * crotch_y) & (t.centers[:, 1] < 0.92 * crotch_y)
    thigh = A[upper]
    if len(thigh) < 3:
        raise LandmarkError("thigh too short to find the hip")
    fit = np.polyfit(thigh[:, 1], thigh[:, [0, 2]], 1)
    hx, hz = np.polyval(fit[:, 0], hy), np.polyval(fit[:, 1], hy)
    depth, width = np.median(t.extents[upper], axis=0)     # (z, x) for horizontal slices
    joint = np.array([hx + sign * HIP_LATERAL * width, hy, hz - HIP_POSTERIOR * depth])
    # the landmark: the outside of the pelvis at the hip joint's height (a share of the
    # leg's own length; the joint estimate above keeps its own height)
    contour = find_pelvis_contour(s, trunk, HIP_ON_LEG * crotch_y, arms, middle,
                                  edge_length=edge_length)
    hip_lm = _surface_extreme(contour, (sign, 0.0, 0.0))
    # knee: the stature's share, which measured better than the leg's on the reference
    # bodies; the leg's share is a second cue, and their disagreement lowers the confidence
    ky, ay = KNEE_ON_STATURE * H, ANKLE_ON_LEG * crotch_y
    k_conf = 0.5 / (1.0 + ((KNEE_ON_LEG * crotch_y - ky) / (0.02 * H)) ** 2)
    lms = {"hip": (hip_lm, 0.6),
           "knee": (_front_point(Vk, e_local, A, ky, sc, radius=0.1 * sc), k_conf),
           "ankle": (_nearest_at_height(Vk, e_local, A, ay, sc, ANKLE_POSTERIOR), 0.5)}
    axis = np.concatenate([joint[None], A[A[:, 1] < hy][::-1]])
    d_leg = _running_median(t.extents[:, 0])[A[:, 1] < hy][::-1]
    return lms, joint - hip_lm, axis, np.concatenate([d_leg[:1], d_leg])


def _shoulder_joint(Vk: np.ndarray, s, trunk, C: np.ndarray, cum: np.ndarray, L: float,
                    sign: float, armpit_y: float, tpose: bool, H: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The shoulder's ball-joint centre and the acromion above it (not yet on the surface).

    Vk : (n, 3) body vertices; C : (k, 3) the arm's trace centres, fingertip first, with arc
    lengths ``cum`` (k,) of total ``L``; sign : +1 left, -1 right; H : stature.
    Scanner stance and A-pose (upper arm within ABDUCTED_DEG of vertical): a cap depth under
    the shoulder's top and inside its side.  A raised arm: on the upper arm's axis, a cap
    depth under the top and just outside the chest (least squares along the axis, so the
    better-posed constraint wins).  A T-pose: a cap depth outside the trunk's side, under
    the top.
    """
    sc = H / 1.7
    # the upper arm's axis: a line through the proximal quarter of the trace
    ua = C[cum >= 0.72 * L] if np.count_nonzero(cum >= 0.72 * L) >= 3 else C[-3:]
    u_dir = ua[-1] - ua[0]
    u_dir /= max(np.linalg.norm(u_dir), 1e-9)
    elevation = float(np.degrees(np.arccos(np.clip(u_dir[1], -1.0, 1.0))))
    top_cap, side_cap = _cap(SHOULDER_CAP_TOP, H), _cap(SHOULDER_CAP_SIDE, H)
    if not tpose and elevation <= ABDUCTED_DEG:
        jx, jz = C[-1, 0], C[-1, 2]
        jy = armpit_y + 0.06 * sc
        for _ in range(4):
            top = _top_above(Vk, jx, jz, armpit_y, sc, jy + top_cap)
            jy = top - top_cap
            band = Vk[(np.abs(Vk[:, 1] - jy) < 0.006 * sc) & (np.abs(Vk[:, 2] - jz) < 0.08 * sc)]
            outer = float((sign * band[:, 0]).max()) if len(band) else sign * jx
            jx = sign * (outer - side_cap)
        return np.array([jx, jy, jz]), np.array([jx, top, jz])
    if not tpose or elevation < HORIZONTAL_DEG:
        half = _trunk_half_width(s, trunk, armpit_y - 0.1 * sc, sign)
        x_target = sign * (half + _cap(RAISED_SIDE, H))
        p0 = C[-1]
        t = 0.0
        for _ in range(5):
            p = p0 + u_dir * t
            top = _top_above(Vk, p[0], p[2], armpit_y, sc, p[1] + top_cap)
            a = u_dir[[0, 1]]
            r = np.array([x_target - p0[0], top - top_cap - p0[1]])
            t = float(np.clip((a @ r) / max(a @ a, 1e-9), 0.0, 0.3 * sc))
        joint = p0 + u_dir * t
        joint[2] = p0[2]            # front-to-back, the joint stays level with the armpit's arm
        return joint, np.array([joint[0], top, joint[2]])
    half = _trunk_half_width(s, trunk, C[0, 1] - 0.2 * sc, sign)
    jx, jz = sign * (half + side_cap), C[-1, 2]
    top = _top_above(Vk, jx, jz, -np.inf, sc, C[-1, 1] + top_cap)
    return np.array([jx, top - top_cap, jz]), np.array([jx, top, jz])


def _top_above(Vk: np.ndarray, x: float, z: float, above: float, sc: float,
               default: float) -> float:
    """Height of the highest surface point in a thin vertical column at (x, z)."""
    col = Vk[(np.abs(Vk[:, 0] - x) < 0.012 * sc) & (np.abs(Vk[:, 2] - z) < 0.04 * sc)
             & (Vk[:, 1] > above)]
    return float(col[:, 1].max()) if len(col) else default


def _cap(depth: float, height: float) -> float:
    """A soft-tissue depth scaled weakly with stature (bones grow less than the body)."""
    return depth * (height / 1.7) ** 0.3


def _snap(tree: cKDTree, pts: NDArray[np.float64], x: ArrayLike) -> NDArray[np.float64]:
    _, i = tree.query(x)
    return pts[int(i)].copy()


#: angular bins (5 degrees) for telling a contour's outer surface from what lies beyond it
_CONTOUR_BINS = 72


def find_pelvis_contour(s: Slices, trunk: Track, y: float, arms: dict[str, LimbTrace],
                        middle: ArrayLike, *, edge_length: float) -> NDArray[np.float64]:
    """The points of the pelvis's contour in the slice nearest a height.

    Every piece of that plane (a scan in parts cuts one contour into several), less an arm
    lying against the hip or a separate arm mesh (the arm traced from the hand says which
    points are its own: those inside its cross-sections that cross the plane, and the
    pieces mostly inside them), and less what lies outside the body's contour (a thumb or
    fingers beside the thigh: pieces most of whose points are hidden, seen from
    ``middle``, behind another piece).

    Parameters
    ----------
    s : Slices
        The body's horizontal slices.
    trunk : Track
        The trunk's track through them.
    y : float
        The height.
    arms : dict of str to LimbTrace
        Side -> the arm traced from the hand.
    middle : (3,) float64
        A point inside the pelvis.
    edge_length : float
        The mesh's typical edge length (metres), the most that neighbouring points of one
        contour lie apart, which is every tolerance here (the mesh's own resolution, not a
        distance on the body).

    Returns
    -------
    (p, 3) float64
        The contour's points (the trunk's own piece only, where fewer than 8 points lie in
        the plane or every point is an arm's).
    """
    i = int(np.argmin(np.abs(trunk.centers[:, 1] - y)))
    k = int(trunk.planes[i])
    m = s.plane == k
    pts, pc = s.points[m], s.piece[m]
    own = pc == trunk.pieces[i]
    if len(pts) < 8:
        return pts[own]
    xz = pts[:, [0, 2]]
    gap = float(edge_length)
    arm = np.zeros(len(pts), bool)
    for lt in arms.values():
        near = [q for q in lt.points if len(q) and q[:, 1].min() <= y <= q[:, 1].max()]
        if near:
            arm |= _inside_outline(np.concatenate(near)[:, [0, 2]], xz, gap)
    _, inv = np.unique(pc, return_inverse=True)
    arm |= (np.bincount(inv, weights=arm) / np.bincount(inv))[inv] > 0.5
    rest = ~arm
    if not rest.any():
        return pts[own]
    # a piece most of whose points are hidden, seen from inside the pelvis, behind
    # another piece's point (one within the contour's spacing of the line of sight) lies
    # outside the contour
    c = np.asarray(middle, float)[[0, 2]]
    idx = np.flatnonzero(rest)
    d = xz[idx] - c
    r = np.linalg.norm(d, axis=1)
    u = d / np.maximum(r, 1e-12)[:, None]
    along = u @ d.T                                   # (p, q): q's distance along p's ray
    across = np.abs(u[:, :1] * d[None, :, 1] - u[:, 1:] * d[None, :, 0])
    blocked = ((along > 0) & (along < r[:, None] - gap) & (across < gap)
               & (pc[idx][:, None] != pc[idx][None, :])).any(axis=1)
    _, inv = np.unique(pc[idx], return_inverse=True)
    hidden = (np.bincount(inv, weights=blocked) / np.bincount(inv))[inv] > 0.5
    keep = np.zeros(len(pts), bool)
    keep[idx] = ~hidden | own[idx]
    return pts[keep]


def _angle_bin(d: NDArray[np.float64]) -> NDArray[np.int64]:
    """(p,) int angular bin of each (p, 2) direction."""
    b = ((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi) * _CONTOUR_BINS).astype(int)
    return b % _CONTOUR_BINS


def _inside_outline(outline: NDArray[np.float64], pts: NDArray[np.float64], grow: float
                    ) -> NDArray[np.bool_]:
    """(p,) bool: which of ``pts`` (p, 2) lie inside the star-shaped outline of the (q, 2)
    points ``outline`` about their mean, grown by ``grow``."""
    c = outline.mean(axis=0)
    rmax = np.zeros(_CONTOUR_BINS)
    np.maximum.at(rmax, _angle_bin(outline - c), np.linalg.norm(outline - c, axis=1))
    rmax = np.maximum(rmax, np.maximum(np.roll(rmax, 1), np.roll(rmax, -1)))
    return np.linalg.norm(pts - c, axis=1) <= rmax[_angle_bin(pts - c)] + grow


def _trunk_half_width(s: Slices, trunk: Track, y: float, sign: float) -> float:
    """Half width of the trunk's slice at height ``y`` on one side of its centre."""
    i = int(np.argmin(np.abs(trunk.centers[:, 1] - y)))
    pts = s.points[s.piece == trunk.pieces[i]]
    return float(np.max(sign * (pts[:, 0] - trunk.centers[i, 0])))


def plane_contour(vertices: NDArray[np.float64], edges: NDArray[np.int64], axis: int,
                  value: float, *, near: ArrayLike | None = None,
                  radius: float = np.inf) -> NDArray[np.float64]:
    """The points where the mesh's edges cross an axis-aligned plane.

    The contour is the surface's own intersection with the plane: unlike the vertices of a
    band around it, it does not move with the mesh's vertex spacing.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices.
    edges : (e, 2) int64
        Its edges.
    axis : int
        The plane is ``x[axis] = value`` (axis 0: a sagittal-ish plane x = value; 1: a
        horizontal plane at height value).
    value : float
        Where the plane lies along ``axis``.
    near : (3,) float64, optional
        Keep only the points within ``radius`` of this point.
    radius : float
        See ``near``.

    Returns
    -------
    (p, 3) float64
        The crossings (an edge with one end on the plane counts once).
    """
    h = vertices[:, axis]
    ha, hb = h[edges[:, 0]], h[edges[:, 1]]
    x = (ha - value) * (hb - value) < 0
    x |= (ha == value) & (hb != value)
    e = edges[x]
    if not len(e):
        return np.zeros((0, 3))
    ta = (value - ha[x]) / (hb[x] - ha[x])
    a, b = vertices[e[:, 0]], vertices[e[:, 1]]
    pts = a + (b - a) * ta[:, None]
    if near is not None and np.isfinite(radius):
        pts = pts[np.linalg.norm(pts - np.asarray(near, float), axis=1) <= radius]
    return pts


def ray_contour_hit(points: ArrayLike, origin: ArrayLike, direction: ArrayLike,
                    normal: ArrayLike) -> NDArray[np.float64] | None:
    """Where a ray leaves a planar contour.

    The two points nearest the ray in angle, one on each side of it, are taken as the
    contour's segment the ray crosses; the crossing is interpolated on that segment, so
    the point moves continuously with the surface, not by a vertex spacing at a time.

    Parameters
    ----------
    points : (p, 3) float64
        Contour points on the plane, seen from ``origin`` inside it (a star-shaped contour
        about it: a limb's or the trunk's section).
    origin : (3,) float64
        The ray's start.
    direction : (3,) float64
        The ray's direction (projected onto the plane).
    normal : (3,) float64
        The plane's unit normal.

    Returns
    -------
    (3,) float64 or None
        The crossing (the nearest point in angle where all points lie on one side of the
        ray); None when no point lies within 90 degrees of the ray, or the direction is
        along the normal.
    """
    n = np.asarray(normal, float)
    d = np.asarray(direction, float)
    d = d - (d @ n) * n
    if len(points) == 0 or not np.linalg.norm(d) > 1e-12:
        return None
    d = d / np.linalg.norm(d)
    w = np.cross(n, d)
    rel = np.asarray(points, float) - np.asarray(origin, float)
    a, b = rel @ d, rel @ w
    ang = np.arctan2(b, a)
    front = np.abs(ang) < 0.5 * np.pi
    if not front.any():
        return None
    pos, neg = front & (ang >= 0), front & (ang < 0)
    if not (pos.any() and neg.any()):
        k = np.flatnonzero(front)[int(np.argmin(np.abs(ang[front])))]
        return np.array(points[k], float)
    i = np.flatnonzero(pos)[int(np.argmin(ang[pos]))]
    j = np.flatnonzero(neg)[int(np.argmax(ang[neg]))]
    t = b[i] / (b[i] - b[j])
    return np.asarray(points[i], float) + t * (np.asarray(points[j], float)
                                               - np.asarray(points[i], float))


def _slice_rows(s) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The slices' points by plane: ``order[starts[k]:starts[k + 1]]`` are plane k's (in
    their own order)."""
    order = np.argsort(s.plane, kind="stable")
    starts = np.searchsorted(s.plane[order], np.arange(int(s.plane.max(initial=-1)) + 2))
    return order, starts


def _trunk_front(s, axis: np.ndarray, y: float, sc: float, *, below: bool = False,
                 rows: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
                 ) -> np.ndarray:
    """The most forward (+Z) point of the trunk's surface on its midline within 0.03 sc of
    height ``y`` (the sternum, not one of the two breasts or pectorals an operator might
    take: the most forward point within 0.03 H up or down, as make_landmarks.py's operator
    does); ``below``: the neck, not the chin above it (the band reaches only 0.015 sc
    up, and not above where the front steps back by CHIN_STEP from one plane to the next:
    the chin's underside).  Searched among the slices' contour
    points ``s`` (planes every few mm), which lie on the surface wherever the mesh's
    vertices are: the most forward vertex of a band moves with the vertex spacing.
    ``rows`` (:func:`_slice_rows`) looks at the planes within reach only: the same points,
    in the same order, so the same point."""
    c = point_at_height(axis, y)
    P = s.points
    if rows is not None:
        order, starts = rows
        k = (np.array([y - 0.03 * sc, y + 0.03 * sc]) - s.origin) / s.spacing
        k0 = int(np.clip(np.floor(k[0]) - 1, 0, len(starts) - 1))
        k1 = int(np.clip(np.ceil(k[1]) + 2, 0, len(starts) - 1))
        P = P[np.sort(order[starts[k0]:starts[k1]])]
    m = np.abs(P[:, 1] - y) < 0.03 * sc
    if below:
        m &= P[:, 1] < y + 0.015 * sc
    m &= np.abs(P[:, 0] - c[0]) < 0.015 * sc
    m &= P[:, 2] > c[2]
    q = P[m]
    if len(q) == 0:
        return c
    if below:
        # the band reaches above the chin's underside: the neck is below it
        levels = np.unique(q[:, 1])[::-1]               # planes, top first
        front = np.array([q[q[:, 1] == v, 2].max() for v in levels])
        step = np.flatnonzero(front[:-1] - front[1:] > CHIN_STEP * sc)
        if step.size:
            q = q[q[:, 1] <= levels[int(step[-1]) + 1]]
    # the height of the most forward point as a soft maximum (weights falling by e every
    # FRONT_SOFTNESS behind the front): two bulges within a band (pectorals and sternum,
    # belly and ribs) as far forward as each other share the height instead of one
    # taking it whole when a different mesh puts it a millimetre ahead
    w = np.exp((q[:, 2] - q[:, 2].max()) / (FRONT_SOFTNESS * sc))
    y_front = float(w @ q[:, 1] / w.sum())
    k = np.abs(q[:, 1] - y_front)
    row = q[k <= k.min() + 1e-9]                     # the contour points of that plane
    return np.asarray(row[int(np.argmax(row[:, 2]))], float)


def _front_point(Vk: np.ndarray, e_local: np.ndarray, axis: np.ndarray, y: float, sc: float,
                 *, radius: float) -> np.ndarray:
    """The front (+Z) of the body's contour at height ``y``, straight ahead of the axis's
    point there (the trunk: its midline, the sternum rather than one of the two breasts or
    pectorals; a limb: the front of the knee).  The contour within ``radius`` of the axis;
    the axis point itself if the ray meets none."""
    c = point_at_height(axis, y)
    c = np.array([c[0], y, c[2]])
    pts = plane_contour(Vk, e_local, 1, y, near=c, radius=radius)
    hit = ray_contour_hit(pts, c, np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]))
    return c if hit is None else hit


def _nearest_behind(points: np.ndarray, centre: np.ndarray, depth: float,
                    posterior: float) -> np.ndarray:
    """The point of a contour ``points`` (p, 3) nearest a hinge joint: the section's
    ``centre`` (3,) moved back (-Z) by ``posterior`` of its front-to-back ``depth`` (where
    make_landmarks.py's operator clicks: the surface nearest the joint)."""
    c = np.asarray(centre, float) - np.array([0.0, 0.0, posterior * depth])
    return np.asarray(points[int(np.argmin(np.linalg.norm(points - c, axis=1)))], float)


def _section_point(Vk: np.ndarray, e_local: np.ndarray, trace, position: float,
                   posterior: float, sc: float) -> np.ndarray:
    """The surface point nearest the hinge joint at fractional index ``position`` of a limb
    trace (centre and depth interpolated between its two sections there).  A hanging limb
    (the section's axis within HANGING_DEG of vertical; the skeleton cuts it horizontally
    at the landmark's height) takes it on the contour of the horizontal plane through the
    centre, so its height is the centre's, whichever side of the limb is nearest; a raised
    one on the sections across its axis (their plane fixes its place along the limb)."""
    k = len(trace.centers)
    i0 = int(np.clip(np.floor(position), 0, k - 1))
    i1 = min(i0 + 1, k - 1)
    w = float(np.clip(position - i0, 0.0, 1.0)) if i1 > i0 else 0.0
    depth = [float(np.ptp(trace.points[i][:, 2])) for i in (i0, i1)]
    c = (1.0 - w) * trace.centers[i0] + w * trace.centers[i1]
    n = (1.0 - w) * trace.normals[i0] + w * trace.normals[i1]
    dep = (1.0 - w) * depth[0] + w * depth[1]
    tilt = np.degrees(np.arccos(min(abs(n[1]) / max(float(np.linalg.norm(n)), 1e-12), 1.0)))
    if tilt < HANGING_DEG:
        pts = plane_contour(Vk, e_local, 1, float(c[1]), near=c, radius=0.1 * sc)
        if len(pts):
            return _nearest_behind(pts, c, dep, posterior)
    p0 = _nearest_behind(trace.points[i0], trace.centers[i0], depth[0], posterior)
    p1 = _nearest_behind(trace.points[i1], trace.centers[i1], depth[1], posterior)
    return (1.0 - w) * p0 + w * p1


def _nearest_at_height(Vk: np.ndarray, e_local: np.ndarray, axis: np.ndarray, y: float,
                       sc: float, posterior: float) -> np.ndarray:
    """The surface point at height ``y`` nearest the joint: on the limb's contour at that
    height (within 0.1 sc of its axis), nearest its centre moved back by ``posterior`` of
    its depth."""
    c = point_at_height(axis, y)
    c = np.array([c[0], y, c[2]])
    pts = plane_contour(Vk, e_local, 1, y, near=c, radius=0.1 * sc)
    if not len(pts):
        return c
    return _nearest_behind(pts, c, float(np.ptp(pts[:, 2])), posterior)
