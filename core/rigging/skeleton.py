"""The skeleton: 19 joints placed from the 23 landmarks and the body's own cross-sections.

Landmarks are the rig's input (the paper's section 4: automatic or picked by hand, they
build the skeleton).  Every joint is computed from named landmarks (``JOINT_LANDMARKS``) and
the scan's surface only, never from what detection found, so a hand-placed landmark
overrides everything that would have used the detected one, and a scan whose detection
failed is rigged as soon as its landmarks are placed.

- Hinge joints (elbow, wrist, knee, ankle) and the neck are the centre of the limb's
  cross-section through their landmark: the medial-axis point at the landmark, as in the
  paper.  The section is horizontal for a hanging limb (the paper's own slices) and square to
  the limb for a raised one, so clicks anywhere around a limb at one height give one joint.
  Hinges sit a little behind that centre (fractions of the section's depth).
- The shoulder (a ball joint) sits a cap depth under the shoulder's top and inside its side;
  a raised arm's, on the upper arm's axis through the armpit.
- The hip joint sits at its landmark's height, a fraction of the body's frame breadth out
  from the midline between the hip landmarks (mostly the shoulder joints' breadth, partly the
  hip landmarks': :func:`hip_base`), and behind the thigh's axis by a fraction of its depth.
- The spine joints are the trunk's section centres at the waist and chest landmarks; the
  skull base lies between the neck joint and the head top.

The fractions are means measured over reference scans; ``scripts/fit_joint_offsets.py``
refits every one of them on a named subset and reports the error on the scans left out.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.arrays import readonly
from scanrig.rigging.sections import BodySurface, Section
from scanrig.skeleton_def import BONE_TAIL, JOINT_INDEX, JOINT_NAMES

__all__ = ["OFFSET_KINDS", "STATURE_SCALED", "JointConstants", "CONSTANTS", "RAISED_DEG",
           "upper_arm_elevation",
           "MAX_DIAMETER", "THIGH_SLIVER", "JOINT_LANDMARKS", "joints_using", "arm_is_raised",
           "shoulder_joint", "thigh_axis", "hip_base", "place_joints", "bone_tails", "medial_axes"]

#: the joint kinds that carry a fitted offset, and what scales each offset component:
#: (lateral, up, forward) as fractions of (the section's width, the stature, the section's
#: depth) for the kinds measured on a cross-section, of the stature for the others
OFFSET_KINDS: tuple[str, ...] = ("shoulder", "shoulder_raised", "elbow", "wrist", "hip", "knee", "ankle",
                                 "pelvis", "lowertrunk", "uppertrunk", "neck", "head",
                                 "clavicle")
STATURE_SCALED: frozenset[str] = frozenset({"shoulder", "shoulder_raised", "pelvis",
                                            "clavicle"})


@dataclass(frozen=True)
class JointConstants:
    """The numbers the joint rules use (see the module docstring).

    Parameters
    ----------
    offsets : tuple of (str, (float, float, float))
        Kind (OFFSET_KINDS) -> (lateral, up, forward) offset of the joint from the rule's
        base point, as fractions of (width, stature, depth) of the cross-section the rule
        measured (of the stature for the kinds in STATURE_SCALED); lateral is mirrored per
        side.  Fitted by ``scripts/fit_joint_offsets.py`` on the ten plain reference scans
        (adult_male, adult_female, child, older_heavy_female, tall_muscular_tpose,
        thin_female_metres_yup, male_floor_outliers_yaw30, female_arms_close,
        adult_male_dense, male_hair_hole_seams) and checked on the other ten.
        'shoulder_raised' (an upper arm over RAISED_DEG from vertical) rests on the one
        raised-arm scan among them, tall_muscular_tpose: a weak fit, checked on the sample
        re-posed by its own rig (tests/core/test_pipeline.py).
    shoulder_cap_top, shoulder_cap_side : float
        Metres for a 1.7 m body (scaled with stature to the power 0.3): the humeral head's
        radius plus the deltoid's thickness, under the top and inside the side of the
        shoulder (Veeger 2000: humeral head radius about 23 mm; deltoid 20-35 mm).
    shoulder_cap_elevation : float
        Degrees: the upper arm's elevation from hanging (acromion -> elbow) the side cap
        holds at, the median of the ten plain reference scans' (make_landmarks.py's
        landmarks; ``scripts/shoulder_elevation.py`` prints it).  An arm raised further
        than that, up to RAISED_DEG, has its side cap over the cosine ratio: the deltoid
        is a thickness square to the arm, and a cylinder tilted by the elevation has its
        surface at the axis point's height that much farther out.
    head_on_neck_to_top : float
        The skull base's place between the neck joint and the head top (Drillis & Contini:
        chin 0.870 H, shoulder 0.818 H, head top 1.0 H).
    neck_above_acromion : float
        The lowest the neck joint goes, above the acromions' mean height (fraction of
        stature; fitted with the offsets).
    hip_frame_shoulders : float
        The shoulder joints' share of the frame breadth the hip joints' lateral place is a
        fraction of (the hip landmarks' half-distance has the rest): see :func:`hip_base`.
        Fitted by least squares with the offsets.
    """
    offsets: tuple[tuple[str, tuple[float, float, float]], ...] = (
        ("shoulder", (0.0003, -0.0012, 0.0009)),
        ("shoulder_raised", (-0.0061, 0.0047, 0.0094)),
        ("elbow", (0.0042, 0.0008, -0.1858)),
        ("wrist", (0.001, 0.0004, -0.0378)),
        ("hip", (0.5957, 0.0131, -0.2399)),
        ("knee", (0.0975, -0.0237, -0.0343)),
        ("ankle", (-0.0808, 0.0, -0.0832)),
        ("pelvis", (0.0, 0.0069, 0.0055)),
        ("lowertrunk", (0.0, 0.0287, -0.2795)),
        ("uppertrunk", (0.0, 0.0147, -0.3472)),
        ("neck", (0.0, -0.0055, -0.2048)),
        ("head", (0.0, 0.0007, 0.0253)),
        ("clavicle", (0.0012, -0.0013, 0.0074)),
    )
    shoulder_cap_top: float = 0.060
    shoulder_cap_side: float = 0.053
    shoulder_cap_elevation: float = 25.8
    head_on_neck_to_top: float = 0.393
    neck_above_acromion: float = 0.0168
    hip_frame_shoulders: float = 0.838

    def offset(self, kind: str) -> NDArray[np.float64]:
        """The offset of one joint kind.

        Parameters
        ----------
        kind : str
            One of OFFSET_KINDS (KeyError otherwise).

        Returns
        -------
        (3,) float64
            (lateral, up, forward), as fractions (see :class:`JointConstants`).
        """
        return np.asarray(dict(self.offsets)[kind], dtype=np.float64)


#: the constants in use: the fitted and cited values above
CONSTANTS = JointConstants()

#: an upper arm farther than this from hanging straight down is cut square to its axis
RAISED_DEG = 50.0
#: largest cross-section diameter of each part as a fraction of stature: generous bounds
#: (ANSUR II 99th percentiles of the circumferences over pi, divided by stature) used to cut
#: a limb's contour back where the scan joined it to the trunk
MAX_DIAMETER: dict[str, float] = {"elbow": 0.075, "wrist": 0.055, "knee": 0.095,
                                  "ankle": 0.075, "thigh": 0.15, "neck": 0.11,
                                  "head": 0.14, "upperarm": 0.09, "trunk": 0.30}
#: a slice of the upper thigh narrower than this share of the median of the slices the
#: thigh's axis is fitted to is a sliver of its surface, not its section: over the quarter
#: of the crotch's height below the crotch where they are taken the thigh tapers little
#: (139-175 mm wide on make_heldout.py seed 7's heldout_07, both thighs), so half is a
#: generous bound (chosen, not fitted)
THIGH_SLIVER = 0.5

#: joint -> landmarks it is computed from (joints computed from other joints list those too)
JOINT_LANDMARKS: dict[str, tuple[str, ...]] = {}
for _s in ("left", "right"):
    JOINT_LANDMARKS.update({
        f"{_s}_upperarm": (f"{_s}_acromion", f"{_s}_armpit", f"{_s}_elbow"),
        f"{_s}_lowerarm": (f"{_s}_elbow", f"{_s}_acromion", f"{_s}_wrist"),
        f"{_s}_hand": (f"{_s}_wrist", f"{_s}_acromion", f"{_s}_elbow", f"{_s}_fingertip"),
        f"{_s}_thigh": ("left_hip", "right_hip", "crotch"),
        f"{_s}_calf": (f"{_s}_knee", "crotch"),
        f"{_s}_foot": (f"{_s}_ankle", "crotch"),
    })
for _s in ("left", "right"):       # the hip rule's frame breadth reads both shoulder joints
    JOINT_LANDMARKS[f"{_s}_thigh"] = tuple(sorted(set(
        JOINT_LANDMARKS[f"{_s}_thigh"] + JOINT_LANDMARKS["left_upperarm"]
        + JOINT_LANDMARKS["right_upperarm"])))
JOINT_LANDMARKS["hips"] = tuple(sorted(set(JOINT_LANDMARKS["left_thigh"]
                                           + JOINT_LANDMARKS["right_thigh"])))
JOINT_LANDMARKS["neck"] = ("neck", "left_acromion", "right_acromion")
JOINT_LANDMARKS["head"] = JOINT_LANDMARKS["neck"] + ("head_top",)
JOINT_LANDMARKS["lowertrunk"] = tuple(sorted(set(("waist", "left_armpit", "right_armpit")
                                                 + JOINT_LANDMARKS["hips"])))
JOINT_LANDMARKS["uppertrunk"] = ("chest", "left_armpit", "right_armpit")
for _s in ("left", "right"):
    JOINT_LANDMARKS[f"{_s}_shoulder"] = tuple(sorted(set(
        JOINT_LANDMARKS["neck"] + JOINT_LANDMARKS[f"{_s}_upperarm"])))


def joints_using(landmark: str) -> frozenset[str]:
    """The joints that depend on a landmark.

    Parameters
    ----------
    landmark : str
        A landmark name.

    Returns
    -------
    frozenset of str
        The joints whose JOINT_LANDMARKS name it (empty for an unknown name or a toe).
    """
    return frozenset(j for j, lms in JOINT_LANDMARKS.items() if landmark in lms)


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


def _sign(side: str) -> float:
    return 1.0 if side == "left" else -1.0


def _tilt(landmarks: Mapping[str, ArrayLike], side: str, c: JointConstants) -> float:
    """The side cap's factor for a hanging arm (1 up to ``shoulder_cap_elevation``)."""
    return max(1.0, float(np.cos(np.radians(c.shoulder_cap_elevation)))
               / max(float(np.cos(np.radians(upper_arm_elevation(landmarks, side)))), 0.1))


def upper_arm_elevation(landmarks: Mapping[str, ArrayLike], side: str) -> float:
    """The upper arm's angle from hanging straight down (acromion -> elbow), in degrees.

    Parameters
    ----------
    landmarks : mapping of str to (3,) float64
        Positions by name in the internal frame (+Y up), holding the arm's acromion and
        elbow.
    side : str
        Which arm: ``"left"`` or ``"right"``.

    Returns
    -------
    float
        0 for an arm hanging straight down, 90 for one stretched sideways, 180 straight up.
    """
    d = _unit(np.asarray(landmarks[f"{side}_elbow"], float)
              - np.asarray(landmarks[f"{side}_acromion"], float))
    return float(np.degrees(np.arccos(np.clip(-d[1], -1.0, 1.0))))


def arm_is_raised(landmarks: Mapping[str, ArrayLike], side: str) -> bool:
    """Whether an upper arm (acromion -> elbow) is farther than RAISED_DEG from hanging down.

    Parameters
    ----------
    landmarks : mapping of str to (3,) float64
        Internal frame; that side's acromion and elbow are used.
    side : str
        ``"left"`` or ``"right"``.

    Returns
    -------
    bool
        True for a raised arm.
    """
    return upper_arm_elevation(landmarks, side) > RAISED_DEG


def _limb_section(body: BodySurface, point: np.ndarray, axis: np.ndarray, raised: bool,
                  max_diameter: float, *, side: tuple[float, float] | None = None) -> Section:
    r = max_diameter * body.height
    if raised:
        s = body.across(point, axis, point, max_radius=r)
    else:
        s = body.horizontal(point[1], point, max_radius=r, side=side)
    return s


def _wrist_section(body: BodySurface, wrist: np.ndarray, elbow: np.ndarray
                   ) -> tuple[np.ndarray, float, float]:
    """(centre (3,), width, depth) of a hanging arm's wrist: the section square to the
    forearm (elbow -> wrist) through the wrist landmark, its sizes along x and z.

    A horizontal cut of a forearm hanging 15-30 degrees out runs obliquely through the
    wrist into the thumb's base: its depth doubles within a centimetre of height, and its
    centre moves forward 2 mm per mm of the landmark's height (measured on
    adult_male_dense), so a remeshing that moves the landmark 3 mm moved the joint 11.
    Square to the forearm the section holds the wrist alone, and its centre moves along
    the forearm's axis with the landmark.

    It reads the wrist and elbow landmarks alone, so it is kept per pair on the surface
    (``BodySurface.memo``): an edit of the acromion or the fingertip, which re-places the
    hand joint only in case the arm's hanging or raised state changed, does not cut it
    again (the cut is some 2-4 ms, the heaviest part of such an edit)."""
    wrist, elbow = np.asarray(wrist, float), np.asarray(elbow, float)

    def cut() -> tuple[np.ndarray, float, float]:
        s = body.across(wrist, _unit(wrist - elbow), wrist,
                        max_radius=MAX_DIAMETER["wrist"] * body.height)
        if s.empty or not np.all(np.isfinite(s.centre)):
            return wrist.copy(), 0.0, 0.0
        return (np.array(s.centre), float(np.ptp(s.points[:, 0])),
                float(np.ptp(s.points[:, 2])))

    centre, width, depth = body.memo(("wrist_section", wrist.tobytes(), elbow.tobytes()), cut)
    return centre.copy(), width, depth


def _centre_or(s: Section, fallback: np.ndarray, y: float | None = None
               ) -> tuple[np.ndarray, float, float]:
    """(centre (3,), width, depth) of a section, or the fallback point with no size.  With
    ``y``, the query height of a horizontal section: the centre is put there, not at the
    height of the precomputed plane nearest it (planes every few mm from the scan's lowest
    vertex, so that height would step with the mesh's sampling)."""
    if s.empty or not np.all(np.isfinite(s.centre)):
        return np.asarray(fallback, float).copy(), 0.0, 0.0
    c = np.array(s.centre)
    if y is not None:
        c[1] = y
    return c, s.width, s.depth


def shoulder_joint(body: BodySurface, landmarks: Mapping[str, ArrayLike], side: str,
                   c: JointConstants = CONSTANTS, *, tilted: bool = True
                   ) -> NDArray[np.float64]:
    """The gleno-humeral joint centre from the acromion, the armpit and the elbow.

    A hanging arm: a cap depth under the top of the shoulder above the acromion and a cap
    depth inside the shoulder's side at that height.  A raised arm: the point of the upper
    arm's axis (the centres of its sections square to it between armpit and elbow) nearest
    the acromion (the armpit-acromion midpoint when fewer than two sections are found).

    Parameters
    ----------
    body : BodySurface
        The scan's cross-sections.
    landmarks : mapping of str to (3,) float64
        Internal frame; that side's acromion, armpit and elbow are used.
    side : str
        ``"left"`` or ``"right"``.
    c : JointConstants
        The cap depths (``shoulder_cap_top``, ``shoulder_cap_side``).
    tilted : bool
        Whether a hanging arm raised past ``shoulder_cap_elevation`` has its side cap over
        the cosine ratio; False gives the cap as at that elevation (what the hip rule's
        frame breadth reads, so that an arm's pose does not move the hips).

    Returns
    -------
    (3,) float64
        The joint's base point, before the fitted shoulder offset.
    """
    L = {k: np.asarray(v, float) for k, v in landmarks.items()}
    sign = _sign(side)
    H = body.height
    sc = H / 1.7
    top_cap = c.shoulder_cap_top * sc ** 0.3
    side_cap = c.shoulder_cap_side * sc ** 0.3
    acro, pit, elbow = L[f"{side}_acromion"], L[f"{side}_armpit"], L[f"{side}_elbow"]
    if not arm_is_raised(L, side):
        P = _shoulder_surface(body, side, acro, sc)
        # an arm raised beyond the cap's own elevation: its outermost point at the joint's
        # height is on the upper arm's top, a tilted cylinder's side (shoulder_cap_elevation)
        if tilted:
            side_cap *= _tilt(L, side, c)
        jx, jz = acro[0], acro[2]
        top = acro[1]
        jy = top - top_cap
        near = np.abs(P[:, 2] - jz) < 0.08 * sc
        for _ in range(3):
            col = P[(np.abs(P[:, 0] - jx) < 0.012 * sc) & (np.abs(P[:, 2] - jz) < 0.04 * sc)
                    & (P[:, 1] > pit[1])]
            top = float(col[:, 1].max()) if len(col) else acro[1]
            jy = top - top_cap
            band = P[(np.abs(P[:, 1] - jy) < 0.006 * sc) & near & (sign * P[:, 0] > sign * pit[0] - 0.02 * sc)]
            if len(band):
                jx = sign * (float((sign * band[:, 0]).max()) - side_cap)
                # front to back, the middle of the shoulder's cap (its contour outside the
                # joint) at the joint's height: the surface's own depth there, not the
                # acromion's, which slides along a shoulder top flat from front to back
                cap = band[sign * band[:, 0] > sign * jx, 2]
                if len(cap) >= 2:
                    jz = 0.5 * float(cap.min() + cap.max())
        return np.array([jx, jy, jz])
    # a raised arm: the humeral head is on the upper arm's axis (its sections' centres
    # between the armpit and the elbow), under the acromion: the paper's nearest-axis point
    axis = _unit(elbow - acro)
    centres = []
    for t in (0.2, 0.35, 0.5, 0.65):
        p = pit + t * (elbow - pit)
        sec = body.across(p, axis, p, max_radius=MAX_DIAMETER["upperarm"] * H)
        if not sec.empty:
            centres.append(np.array(sec.centre))
    if len(centres) < 2:
        return 0.5 * (pit + acro)
    C = np.array(centres)
    mid = C.mean(axis=0)
    d = np.linalg.svd(C - mid)[2][0] if len(C) > 2 else _unit(C[-1] - C[0])
    return mid + d * float((acro - mid) @ d)


def _shoulder_surface(body: BodySurface, side: str, acro: NDArray[np.float64], sc: float
                      ) -> NDArray[np.float64]:
    """Everything the hanging arm's cap search in :func:`shoulder_joint` can reach: the
    horizontal sections' contour points within 0.25 ``sc`` of the acromion (on the surface
    wherever the mesh's vertices are: the highest or outermost vertex of a thin column or
    band moves with the vertex spacing) and within 0.13 ``sc`` of its depth.

    The search reads points within 0.08 ``sc`` of the acromion's depth, or within 0.04 of
    a depth it takes between those, so the depth window drops only points it never reads.
    Kept on the surface for the latest acromion (:meth:`BodySurface.latest`): an armpit
    edit places the joint twice (as placed, and at the cap's own elevation for the hips)
    and an elbow edit once, and neither moves the acromion."""
    def measure() -> NDArray[np.float64]:
        P = body.sections.points_near(acro, 0.25 * sc)
        return readonly(P[np.abs(P[:, 2] - acro[2]) < 0.13 * sc])
    return body.latest(f"shoulder_surface_{side}", (acro.tobytes(), float(sc)), measure)


def thigh_axis(body: BodySurface, landmarks: Mapping[str, ArrayLike], side: str
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """The upper thigh's axis, from the crotch and hip landmarks only.

    The least-squares line through the thigh's section centres in its upper half, on its own
    side of the crotch; a knee edit therefore does not move the hip.

    Parameters
    ----------
    body : BodySurface
        The scan's cross-sections.
    landmarks : mapping of str to (3,) float64
        Internal frame; the crotch and that side's hip are used.
    side : str
        ``"left"`` or ``"right"``.

    Returns
    -------
    point : (3,) float64
        On the axis, at the crotch's height.
    direction : (3,) float64
        Unit, upward.
    width, depth : float
        The median width and depth of those sections, metres.
        With fewer than 3 sections: the point halfway from the crotch to the hip landmark,
        +Y, and 0.1 of the stature for both.  The arrays are read-only: the body keeps the
        result for the same two landmarks (:meth:`BodySurface.memo`).
    """
    crotch = np.asarray(landmarks["crotch"], float)
    hip = np.asarray(landmarks[f"{side}_hip"], float)
    # the same two landmarks give the same axis: a hip edit re-measures its own side only
    return body.memo(("thigh_axis", side, crotch.tobytes(), hip.tobytes()),
                     lambda: _measure_thigh_axis(body, crotch, hip, side))


def _measure_thigh_axis(body: BodySurface, crotch: NDArray[np.float64],
                        hip: NDArray[np.float64], side: str
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    sign = _sign(side)
    H = body.height
    # the upper half of the thigh: from a quarter of the crotch's height below it to just
    # under it, found around the point halfway out to this side's hip landmark
    y_lo = 0.75 * crotch[1]
    y_hi = crotch[1] - 0.03 * H
    ys = np.linspace(y_lo, max(y_hi, y_lo + 1e-3), 8)
    inside = np.array([0.5 * (crotch[0] + hip[0]), crotch[1], crotch[2]])
    guesses = np.column_stack([np.full(len(ys), inside[0]), ys, np.full(len(ys), inside[2])])
    # the eight sections at once (body.horizontal's, each centre put at its query height)
    xz, wd, found = body.sections.sections_around(
        ys, guesses, max_radius=0.5 * MAX_DIAMETER["thigh"] * H, side=(sign, crotch[0]))
    centres = [np.array([x, y, z]) for (x, z), y in zip(xz[found], ys[found])]
    sizes = [(float(w), float(d)) for w, d in wd[found]]
    if len(centres) >= 3:
        # a slice that meets only a sliver of the thigh (make_heldout.py seed 7's
        # heldout_07, touching thighs: a strip of the thigh's outside 9 mm wide among
        # 139-172 mm sections, its centre 10 cm out) is not its section, and its centre
        # tilts the fit: dropped (THIGH_SLIVER)
        keep = np.array(sizes)[:, 0] >= THIGH_SLIVER * np.median(np.array(sizes)[:, 0])
        centres = [c for c, k in zip(centres, keep) if k]
        sizes = [z for z, k in zip(sizes, keep) if k]
    if len(centres) < 3:
        return readonly(inside), readonly([0.0, 1.0, 0.0]), 0.1 * H, 0.1 * H
    C = np.array(centres)
    if np.ptp(C[:, 1]) < 1e-6:                 # all at one height: a vertical axis
        C = np.concatenate([C, C + [0.0, 1e-3, 0.0]])
    fit = np.polyfit(C[:, 1], C[:, [0, 2]], 1)
    at = np.array([np.polyval(fit[:, 0], crotch[1]), crotch[1], np.polyval(fit[:, 1], crotch[1])])
    d = _unit(np.array([fit[0, 0], 1.0, fit[0, 1]]))
    w, dep = np.median(np.array(sizes), axis=0)
    return readonly(at), readonly(d), float(w), float(dep)


def _frame_shoulder_x(body: BodySurface, L: Mapping[str, NDArray[np.float64]], side: str,
                      c: JointConstants, joints: NDArray[np.float64]) -> float:
    """The shoulder joint's x for the hip rule's frame breadth: the placed joint's, or for
    a hanging arm raised past ``shoulder_cap_elevation`` the one the cap gives at that
    elevation (kept by :meth:`BodySurface.memo` for the same acromion and armpit, which
    alone it reads: an elbow edit does not measure it again)."""
    placed = float(joints[JOINT_INDEX[f"{side}_upperarm"]][0])
    if arm_is_raised(L, side) or _tilt(L, side, c) == 1.0:
        return placed
    acro, pit = (np.asarray(L[f"{side}_{n}"], np.float64) for n in ("acromion", "armpit"))
    base = body.memo(("shoulder_at_cap", side, acro.tobytes(), pit.tobytes(), c),
                     lambda: readonly(shoulder_joint(body, L, side, c, tilted=False)))
    return float(base[0]) + float(c.offset("shoulder")[0]) * body.height * _sign(side)


def hip_base(body: BodySurface, landmarks: Mapping[str, ArrayLike], side: str,
             shoulders: float, constants: JointConstants = CONSTANTS
             ) -> tuple[NDArray[np.float64], float, float]:
    """The base point and scales of the hip joint rule.

    The fitted 'hip' offset then puts the joint a fraction of the body's frame breadth out
    from the midline, as the hip-joint-centre regressions put it a fraction of the pelvic
    width (Bell 1990, Harrington 2007), and behind the thigh's flesh.  The pelvic width
    those regressions take is the bony one (between the anterior superior iliac spines);
    the hip landmarks' is the skin's at the greater trochanters, which the
    gluteofemoral fat of women and heavy bodies widens well beyond the bones.  So the frame
    half-breadth mixes it with the shoulder joints' half-distance (the humeral heads', a
    skeletal breadth, which men's broader shoulders widen as their narrower hips do not):
    ``(1 - s) * hips + s * shoulders``, s = ``constants.hip_frame_shoulders``.  The
    shoulder joints, not the acromion landmarks: an acromion slides along the shoulder's
    top (17 mm sideways on heavy_female_thighs_touch remeshed to 15K triangles), the
    joint, measured from the shoulder's side, moves under 1 mm.

    Parameters
    ----------
    body : BodySurface
        The scan's cross-sections.
    landmarks : mapping of str to (3,) float64
        Internal frame; the crotch and both hips are used.
    side : str
        ``"left"`` or ``"right"``.
    shoulders : float
        Half the distance across between the two shoulder (upper arm) joints, metres.
    constants : JointConstants
        The shoulders' share of the frame breadth.

    Returns
    -------
    base : (3,) float64
        The pelvis's midline (halfway between the hip landmarks) at this side's hip
        landmark's height, front-to-back at the thigh's axis just below the crotch
        (:func:`thigh_axis`).
    half_width : float
        The frame half-breadth, metres.
    depth : float
        The thigh's depth, metres.
    """
    L = {k: np.asarray(v, float) for k, v in landmarks.items()}
    at, _, _, dep = thigh_axis(body, L, side)
    mid = 0.5 * (L["left_hip"][0] + L["right_hip"][0])
    hips = abs(L[f"{side}_hip"][0] - mid)
    s = constants.hip_frame_shoulders
    return np.array([mid, L[f"{side}_hip"][1], at[2]]), (1.0 - s) * hips + s * shoulders, dep


def _trunk_band(L: Mapping[str, NDArray[np.float64]]) -> tuple[float, float]:
    """The x range of the trunk between the armpits (arms hang outside it)."""
    a, b = L["left_armpit"][0], L["right_armpit"][0]
    return (min(a, b), max(a, b))


def place_joints(landmarks: Mapping[str, ArrayLike], body: BodySurface, *,
                 only: frozenset[str] | None = None,
                 previous: NDArray[np.float64] | None = None,
                 constants: JointConstants = CONSTANTS,
                 record: dict | None = None) -> NDArray[np.float64]:
    """Joint positions from landmark positions and the body's surface.

    Parameters
    ----------
    landmarks : mapping of str to (3,) float64
        Internal frame; all of LANDMARK_NAMES.
    body : BodySurface
        The scan's cross-sections.
    only : frozenset of str, optional
        Recompute just these joints, copying the rest from ``previous``; ignored without
        ``previous`` (then every joint is computed).
    previous : (19, 3) float64, optional
        The joints before this edit (not changed).
    constants : JointConstants
        The offsets and cap depths to use.
    record : dict, optional
        If given, filled with joint -> (kind, base (3,), scale (3,), sign): the rule's base
        point and offset scales (for scripts/fit_joint_offsets.py).

    Returns
    -------
    (19, 3) float64
        Joint positions in JOINT_NAMES order, internal frame.
    """
    c = constants
    out = np.array(previous, dtype=np.float64, copy=True) if previous is not None \
        else np.zeros((len(JOINT_NAMES), 3))
    todo = set(JOINT_NAMES) if only is None or previous is None else set(only)
    L = {k: np.asarray(v, dtype=np.float64) for k, v in landmarks.items()}
    H = body.height

    def put(name: str, kind: str, base: np.ndarray, width: float, depth: float,
            sign: float = 0.0) -> None:
        scale = np.array([H, H, H]) if kind in STATURE_SCALED else np.array([width, H, depth])
        off = c.offset(kind) * scale
        off[0] *= sign
        out[JOINT_INDEX[name]] = base + off
        if record is not None:
            record[name] = (kind, np.array(base), scale, sign)

    for side in ("left", "right"):
        sign = _sign(side)
        raised = arm_is_raised(L, side)
        acro, elbow, wrist = L[f"{side}_acromion"], L[f"{side}_elbow"], L[f"{side}_wrist"]
        tip = L[f"{side}_fingertip"]
        if f"{side}_upperarm" in todo:
            put(f"{side}_upperarm", "shoulder_raised" if raised else "shoulder",
                shoulder_joint(body, L, side, c), 0.0, 0.0, sign)
        if f"{side}_lowerarm" in todo:
            s = _limb_section(body, elbow, _unit(wrist - acro), raised, MAX_DIAMETER["elbow"])
            put(f"{side}_lowerarm", "elbow",
                *_centre_or(s, elbow, None if raised else elbow[1]), sign)
        if f"{side}_hand" in todo:
            if raised:
                s = _limb_section(body, wrist, _unit(tip - elbow), raised, MAX_DIAMETER["wrist"])
                put(f"{side}_hand", "wrist", *_centre_or(s, wrist), sign)
            else:
                put(f"{side}_hand", "wrist", *_wrist_section(body, wrist, elbow), sign)
    # the legs after both arms: the hip rule's frame breadth reads both shoulder joints, as
    # the cap places them at its own elevation (an arm raised further does not move a hip);
    # measured only for an edit that places a hip joint again
    shoulders = 0.5 * abs(_frame_shoulder_x(body, L, "left", c, out)
                          - _frame_shoulder_x(body, L, "right", c, out)) \
        if todo & {"left_thigh", "right_thigh"} else 0.0
    for side in ("left", "right"):
        sign = _sign(side)
        split = (sign, L["crotch"][0])
        if f"{side}_thigh" in todo:
            put(f"{side}_thigh", "hip", *hip_base(body, L, side, shoulders, c), sign)
        if f"{side}_calf" in todo:
            knee = L[f"{side}_knee"]
            s = body.horizontal(knee[1], knee, max_radius=MAX_DIAMETER["knee"] * H, side=split)
            put(f"{side}_calf", "knee", *_centre_or(s, knee, knee[1]), sign)
        if f"{side}_foot" in todo:
            ankle = L[f"{side}_ankle"]
            s = body.horizontal(ankle[1], ankle, max_radius=MAX_DIAMETER["ankle"] * H, side=split)
            put(f"{side}_foot", "ankle", *_centre_or(s, ankle, ankle[1]), sign)
    if "hips" in todo:
        put("hips", "pelvis", 0.5 * (out[JOINT_INDEX["left_thigh"]] + out[JOINT_INDEX["right_thigh"]]), 0.0, 0.0)
    hips = out[JOINT_INDEX["hips"]]
    band = _trunk_band(L)

    def trunk_section(y: float, near: np.ndarray, diameter: str
                      ) -> tuple[np.ndarray, float, float]:
        s = body.horizontal(y, near, max_radius=MAX_DIAMETER[diameter] * H, xband=band)
        return _centre_or(s, near, y)

    if "neck" in todo:
        # the neck's base is not below the shoulders' tops: a neck landmark clicked on the
        # upper chest (easy on a full bust) is raised to there
        acro_y = 0.5 * (L["left_acromion"][1] + L["right_acromion"][1])
        y = max(L["neck"][1], acro_y + c.neck_above_acromion * H)
        near = np.array([L["neck"][0], y, L["neck"][2]])
        put("neck", "neck", *trunk_section(y, near, "neck"))
    neck = out[JOINT_INDEX["neck"]]
    if "head" in todo:
        top = L["head_top"]
        y = neck[1] + c.head_on_neck_to_top * (top[1] - neck[1])
        near = np.array([neck[0], y, neck[2]])
        s = body.horizontal(y, near, max_radius=0.5 * MAX_DIAMETER["head"] * H, around=True)
        put("head", "head", *_centre_or(s, near, y))
    if "lowertrunk" in todo:
        q, w, d = trunk_section(L["waist"][1], L["waist"], "trunk")
        put("lowertrunk", "lowertrunk", np.array([hips[0], q[1], q[2]]), w, d)
    if "uppertrunk" in todo:
        q, w, d = trunk_section(L["chest"][1], L["chest"], "trunk")
        put("uppertrunk", "uppertrunk", np.array([0.5 * (band[0] + band[1]), q[1], q[2]]), w, d)
    for side in ("left", "right"):
        name = f"{side}_shoulder"
        if name in todo:
            ua = out[JOINT_INDEX[f"{side}_upperarm"]]
            put(name, "clavicle", np.array([neck[0] + 0.12 * (ua[0] - neck[0]),
                                            neck[1] + 0.7 * (ua[1] - neck[1]),
                                            0.5 * (neck[2] + ua[2])]), 0.0, 0.0, _sign(side))
    return out


def bone_tails(joints: NDArray[np.float64], landmarks: Mapping[str, ArrayLike]
               ) -> NDArray[np.float64]:
    """The end of each bone: its child joint (BONE_TAIL), or the leaf landmark.

    The head's bone ends on the head's axis, not on head_top itself: at head_top's height,
    straight above the head joint (the medial-axis point nearest the landmark, for the
    upright head whose horizontal section places the head joint).  On a closed crown the
    two are within 1-2 cm; on an open one (a scanner's hole at the crown) the highest point
    lies on the hole's rim, up to 6 cm to a side, and the bone would lean 9-23 degrees.  A
    head_top not above the head joint (a misplaced landmark) is its tail as it is.

    Parameters
    ----------
    joints : (19, 3) float64
        Joint positions in JOINT_NAMES order.
    landmarks : mapping of str to (3,) float64
        At least head_top and the fingertips and toes, in the joints' frame (internal: y up).

    Returns
    -------
    (19, 3) float64
        Bone tails in JOINT_NAMES order.
    """
    tails = np.zeros_like(joints)
    for n, t in BONE_TAIL.items():
        tails[JOINT_INDEX[n]] = joints[JOINT_INDEX[t]] if t in JOINT_INDEX else np.asarray(landmarks[t], float)
    h = JOINT_INDEX["head"]
    if tails[h, 1] > joints[h, 1]:
        tails[h, 0], tails[h, 2] = joints[h, 0], joints[h, 2]
    return tails


def medial_axes(joints: NDArray[np.float64], tails: NDArray[np.float64],
                landmarks: Mapping[str, ArrayLike]) -> dict[str, NDArray[np.float64]]:
    """A polyline through the joints of each body part, for display.

    Parameters
    ----------
    joints, tails : (19, 3) float64
        Joint positions and bone tails (:func:`bone_tails`) in JOINT_NAMES order.
    landmarks : mapping of str to (3,) float64
        The crotch is used.

    Returns
    -------
    dict of str to (k, 3) float64
        Part (``trunk``, ``left_arm``, ``right_arm``, ``left_leg``, ``right_leg``) -> its
        polyline: the head bone's end -> crotch for the trunk (7 points), body -> the hand's
        or foot's bone end for the limbs (4 points).
    """
    J = {n: joints[i] for n, i in JOINT_INDEX.items()}
    T = {n: tails[i] for n, i in JOINT_INDEX.items()}
    out = {"trunk": np.stack([T["head"], J["head"], J["neck"], J["uppertrunk"],
                              J["lowertrunk"], J["hips"],
                              np.asarray(landmarks["crotch"], float)])}
    for s in ("left", "right"):
        out[f"{s}_arm"] = np.stack([J[f"{s}_upperarm"], J[f"{s}_lowerarm"], J[f"{s}_hand"],
                                    T[f"{s}_hand"]])
        out[f"{s}_leg"] = np.stack([J[f"{s}_thigh"], J[f"{s}_calf"], J[f"{s}_foot"],
                                    T[f"{s}_foot"]])
    return out
