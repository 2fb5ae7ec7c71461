"""Plausibility checks on a rig: findings that say where a rig is likely wrong.

``check_rig`` looks at a finished :class:`~scanrig.rig.Rig` and returns one
:class:`QAWarning` per finding, each naming the landmarks an operator should check.  The
limits are ranges of human anatomy from the literature (the left/right ones add the
measurement's own spread, fitted on named training scans, below):

- Drillis R, Contini R (1966) *Body segment parameters*, Report 1166-03, New York University,
  as tabulated in Winter DA (2009) *Biomechanics and Motor Control of Human Movement*, 4th ed.,
  fig. 4.1 (segment lengths and landmark heights as fractions of the stature H);
- Gordon CC et al. (2014) *2012 Anthropometric Survey of U.S. Army Personnel (ANSUR II)*,
  NATICK/TR-15/007 (crotch height);
- Auerbach BM, Ruff CB (2006) Limb bone bilateral asymmetry: variability and commonality
  among modern humans, *J Hum Evol* 50:203-218 (left/right bone lengths);
- Knutson GA (2005) Anatomic and functional leg-length inequality, Part I, *Chiropr
  Osteopat* 13:11 (the hip joints' height difference standing);
- Trinkaus E (1981), Holliday TW, Ruff CB (2001) *Am J Phys Anthropol* 116:26-33 (brachial
  and crural indices across modern populations);
- Lund CC, Browder NC (1944) The estimation of areas of burns, *Surg Gynecol Obstet*
  79:352-358 (share of the body surface per segment, adults and children);
- Scoliosis Research Society: a lateral curve of 10 degrees (Cobb) or more is scoliosis.

Where a band is wider than the population spread, the comment says by how much and why
(joint placement has about 10 mm of play; a scan is missing its soles and scalp).  The
left/right checks allow QA_Z standard deviations of the difference, the anatomy's from the
literature and the measurement's fitted by scripts/fit_qa_tolerances.py on named training
scans (BONE_LENGTH_SD, SPLIT_SD, HIP_LEVEL_SD).

Everything runs on numpy arrays; the per-mesh products (triangle area vectors, the winding-
number cells, a k-d tree of the kept vertices) are cached by a fingerprint of the mesh, so a
session that calls ``check_rig`` after every edit pays for them once per scan.
"""
from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from scanrig.geometry import goes_round, same_points
from scanrig.rig import Landmark, Rig
from scanrig.rigging.boundary import HAND_OPENING, boundary_loops, hand_cut_across
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES

__all__ = ["CODES", "JOINT_MARKS", "PAIRED_BONES", "QA_Z", "ANATOMY_ASYMMETRY_SD",
           "HAND_ANATOMY_SD", "BONE_LENGTH_SD", "asymmetry_tolerance", "LIMB_SPLITS",
           "SPLIT_SD", "SPLIT_WHOLE", "split_tolerance", "LEG_LENGTH_INEQUALITY",
           "HIP_LEVEL_SD", "hip_level_tolerance", "HIP_SIDE_ARC", "HIP_SIDE_SLAB",
           "HEAD_TOP_ARC", "FINGERTIP_SEGMENT", "TIP_PLAY",
           "HEIGHT_BAND", "CROTCH_HEIGHT",
           "ARMPIT_HEIGHT", "HIP_JOINT_HEIGHT", "KNEE_HEIGHT", "ANKLE_HEIGHT",
           "SHOULDER_JOINT_HEIGHT", "HEAD_DEPTH", "NECK_DEPTH", "HIP_ABOVE_CROTCH",
           "SHOULDER_ABOVE_ARMPIT", "SPINE_LATERAL_DEG", "SPINE_SAGITTAL_DEG", "SPINE",
           "NECK_LENGTH", "TRUNK_LENGTH", "PELVIS_TILT_DEG", "PELVIS_PLAY", "LANDMARK_LEVEL",
           "LANDMARK_LEVEL_TOLERANCE", "AXIS_JOINTS", "AXIS_OFFSET", "AXIS_PLAY", "AXIS_SLAB",
           "AXIS_REACH", "INSIDE_WINDING", "SURFACE_SHARE", "SURFACE_BAND", "HEAD_SHARE_MAX",
           "LIMB_CHAIN_REGIONS", "LIMB_ROOT_REGIONS", "LIMB_CHAIN_NEIGHBOURS",
           "LIMB_CHAIN_SHARE", "ERROR_PROBABILITY", "CONFIDENCE_COEFFICIENTS",
           "LANDMARK_JOINT", "EVIDENCE", "BEND_STEP", "BEND_SEARCH", "BEND_MIN_ANGLE",
           "BEND_REACH", "BEND_VERTICES", "BEND_UNIT", "BEND_CAP", "SEGMENT_SHARE",
           "QAWarning", "with_warnings", "check_landmarks", "check_proposed", "check_rig",
           "CELL", "SPARSE", "CLUSTER", "winding_numbers", "arm_bends", "landmark_evidence",
           "error_probabilities", "doubted_landmarks", "CHEST_MIDLINE", "CHEST_BIN",
           "CHEST_UPPER", "CHEST_UNIT", "CHEST_CAP", "chest_profile", "NECK_REACH",
           "WAIST_SHARE", "WAIST_UNIT", "WAIST_CAP",
           "NECK_BIN", "neck_above_narrowest",
           "HAND_OPENING", "CUT_REACH", "CUT_RADIUS", "cut_rims"]

#: every code check_rig, check_landmarks and check_proposed can return
CODES: tuple[str, ...] = (
    "asymmetric_bones",     # a left bone and its right twin differ in length
    "crotch_height",        # the crotch outside the human range, or above the hip joints
    "armpit_height",        # an armpit outside the human range, or above its shoulder joint
    "joint_height",         # a joint at a height no human body has it
    "spine_bent",           # the spine kinks between two of its segments
    "spine_length",         # the neck or the trunk too long or too short for the stature
    "pelvis_tilted",        # the two hip joints not mirror images across the midline
    "hip_off_side",         # a hip landmark not on the outside of the pelvis at its height
    "tip_off_end",          # a head_top or fingertip landmark short of its part's end
    "limb_split",           # a knee, elbow or wrist splits its limb unlike its twin does
    "joint_off_landmark",   # a hinge or hip joint away from the level of its landmark
    "joint_off_axis",       # a hinge joint inside the body but far from its limb's axis
    "joint_outside",        # a joint outside the body's surface
    "region_size",          # a region's share of the body surface outside the human range
    "limb_chain",           # a limb joint whose nearest surface belongs to another part
    "low_confidence",       # a detected landmark likely misplaced (calibrated P above the cut)
    "missing_landmarks",    # landmarks detection could not place
    "arm_proposed",         # an arm detection proposed without seeing it leave the trunk
    "hand_cropped",         # a hand that ends in an opening: the scanner's volume cut it
    "limb_cut",             # an elbow beside a band the scanner lost right round its arm
)

#: landmarks an operator moves to move each joint (what a warning about the joint names)
JOINT_MARKS: dict[str, tuple[str, ...]] = {
    "hips": ("crotch", "left_hip", "right_hip"), "lowertrunk": ("waist",),
    "uppertrunk": ("chest",), "neck": ("neck",), "head": ("neck", "head_top"),
}
for _s in ("left", "right"):
    JOINT_MARKS.update({
        f"{_s}_shoulder": ("neck", f"{_s}_acromion"),
        f"{_s}_upperarm": (f"{_s}_acromion", f"{_s}_armpit"),
        f"{_s}_lowerarm": (f"{_s}_elbow",), f"{_s}_hand": (f"{_s}_wrist",),
        f"{_s}_thigh": (f"{_s}_hip", "crotch"), f"{_s}_calf": (f"{_s}_knee",),
        f"{_s}_foot": (f"{_s}_ankle",),
    })

#: paired bone -> the landmarks at its ends on one side.  Lengths alone cannot tell which
#: side is wrong, so a warning names both sides' landmarks.
PAIRED_BONES: dict[str, tuple[str, ...]] = {
    "shoulder": ("acromion",), "upperarm": ("acromion", "elbow"),
    "lowerarm": ("elbow", "wrist"), "hand": ("wrist", "fingertip"), "pelvis": ("hip",),
    "thigh": ("hip", "knee"), "calf": ("knee", "ankle"), "foot": ("ankle", "toe"),
}
#: a left/right check flags a difference beyond this many standard deviations of it, the
#: variance being the anatomy's plus the measurement's (a Gaussian's two-sided 0.27 %)
QA_Z = 3.0
#: Auerbach & Ruff (2006): bilateral length asymmetry of the long bones averages 1-3 % and
#: rarely exceeds 5 %; taking 5 % as two standard deviations, the anatomy's sd is 2.5 % of the
#: bone's length
ANATOMY_ASYMMETRY_SD = 0.025
#: the hand's bone ends at the middle fingertip, so its length follows the fingers' flexion,
#: which differs between the two hands of a scan: the fingers are over half the hand's
#: length, and 30 degrees more flexion at two of their joints shortens it by a fifth to a
#: quarter; a quarter taken as three sds
HAND_ANATOMY_SD = 0.25 / 3
#: the measurement's part: the RMS of left - right length (m) of each paired bone on the
#: rigs of the TRAIN scans (scripts/fit_qa_confidence.py's split: adult_male, child,
#: tall_muscular_tpose, male_floor_outliers_yaw30, adult_male_dense,
#: heavy_female_thighs_touch, female_in_parts_30k, long_legs_short_torso,
#: female_arms_touching, short_adult and their variants), by detection and from the
#: operator's landmarks, whose reference skeletons are mirror images.  Fitted and printed by
#: scripts/fit_qa_tolerances.py, which reports the held-out rigs' flags.  The arm's are
#: the largest: the elbow and the wrist are placed on thin, soft sections; the legs' are
#: small because detection places both legs by one rule.
BONE_LENGTH_SD: dict[str, float] = {
    "shoulder": 0.0044, "upperarm": 0.0096, "lowerarm": 0.0095, "hand": 0.004,
    "pelvis": 0.0005, "thigh": 0.0076, "calf": 0.0055, "foot": 0.0033,
}


def asymmetry_tolerance(bone: str, length: float, *, sd: float | None = None) -> float:
    """The largest left/right length difference the QA allows for a paired bone.

    ``QA_Z`` standard deviations of the difference: the anatomy's (``ANATOMY_ASYMMETRY_SD``,
    the hand's ``HAND_ANATOMY_SD``, of the bone's length) and the measurement's
    (``BONE_LENGTH_SD``) added in quadrature.

    Parameters
    ----------
    bone : str
        A key of PAIRED_BONES.
    length : float
        The longer of the two bones, metres.
    sd : float, optional
        The measurement's sd (m), BONE_LENGTH_SD[bone] by default (the fitting script
        passes its own).

    Returns
    -------
    float
        Metres.
    """
    anatomy = (HAND_ANATOMY_SD if bone == "hand" else ANATOMY_ASYMMETRY_SD) * length
    measured = BONE_LENGTH_SD[bone] if sd is None else sd
    return QA_Z * float(np.hypot(anatomy, measured))


#: Drillis & Contini (1966) heights as fractions of the stature, with a band of +-20 % of the
#: mean.  Such ratios vary by a few percent between adults (in ANSUR II crotch height varies
#: by about 5 % and stature by 4 %, strongly correlated), so the band is several standard
#: deviations wide; it also holds children from about six years old.
HEIGHT_BAND = 0.20
CROTCH_HEIGHT = 0.48     # ANSUR II crotch height / stature: 0.482 men, 0.478 women
ARMPIT_HEIGHT = 0.720    # D&C chest (axilla) level
HIP_JOINT_HEIGHT = 0.530  # D&C greater trochanter, the level of the hip joint centre
KNEE_HEIGHT = 0.285      # D&C knee joint
ANKLE_HEIGHT = 0.039     # D&C ankle joint; 10 mm of play is 15 % of it, so 0.5x-1.75x
SHOULDER_JOINT_HEIGHT = 0.818 - 0.03  # D&C acromion, less the humeral head's radius (~3 % H)
#: skull base (the head joint) below the vertex: D&C chin at 0.870 H and eye at 0.936 H put
#: the skull base near 0.91 H, i.e. 0.09 H below the top; a child's head is up to 1.5x larger
HEAD_DEPTH = (0.06, 0.16)
#: base of the neck below the vertex: D&C shoulder line 0.818 H, chin 0.870 H
NECK_DEPTH = (0.10, 0.26)
#: the neck joint marks the neck's base (the cervico-thoracic junction, at the height of the
#: suprasternal notch), which is below the neck's narrowest section: neck circumference is
#: measured just below the laryngeal prominence, at mid-neck (ISO 7250-1, ANSUR II), and
#: the neck widens from there down into the trapezius and the shoulders.  A neck joint above
#: the narrowest section sits up the throat.  The section: the kept vertices within
#: NECK_REACH x the stature of the neck joint's vertical line, their left-right extent in
#: slabs of NECK_BIN x the stature, from the acromions' mean height up to the head's widest
#: slab in the upper half of acromions -> vertex.  (On the rigs of eval_qa.py, none fitted:
#: the neck joints within 30 mm of the reference are 0.011 H or more below it, the one neck
#: landmark moved up the throat, 65 mm off, 0.008 H above it.)
NECK_REACH = 0.10
NECK_BIN = 0.005
#: the hip joint centres lie above the crotch (D&C trochanter 0.530 H, crotch 0.48 H): their
#: height above it as a fraction of H, from level (0) to 2.4x the mean gap
HIP_ABOVE_CROTCH = (0.0, 0.12)
#: the shoulder joint above its armpit (D&C: 0.818 - 0.03 vs 0.720 H); a T-pose brings the
#: armpit up to the joint, so from 0.02 H below it to twice the arms-down gap
SHOULDER_ABOVE_ARMPIT = (-0.02, 0.16)

#: (No crural, brachial or intermembral index: a population's range of shank / thigh is a
#: statement about typical bodies, and flags correct rigs of unusual ones (a short adult's
#: reference skeleton has a crural index of 1.55).  Both knees or both elbows wrong
#: together are what the calibrated landmark confidences are for; one wrong is asymmetry.)

#: the spine: lateral (frontal-plane) bend between consecutive segments above the 10 degree
#: Cobb angle that defines scoliosis, plus 5 degrees for 10 mm of joint play over a segment
#: of 120 mm; a bend in the sagittal plane beyond the largest normal curve (thoracic
#: kyphosis up to 45 degrees, lumbar lordosis up to 60 over five vertebrae), taken as 50
SPINE_LATERAL_DEG = 15.0
SPINE_SAGITTAL_DEG = 50.0
SPINE = ("hips", "lowertrunk", "uppertrunk", "neck", "head")
#: spine lengths as fractions of the stature.  Gray's Anatomy (1918, "The vertebral column"):
#: in an adult man the cervical part measures about 12.5 cm, the thoracic 28 cm and the
#: lumbar 18 cm, i.e. 0.073, 0.165 and 0.106 of a 1.70 m stature.  The neck bone (base of
#: the neck to the skull base) is the cervical spine, band 0.55x-1.5x; the trunk (pelvis
#: centre to the base of the neck) the thoracic and lumbar spine, 0.27 H, plus up to the
#: cervical length again for the pelvis below L5, band 0.8x-1.2x of 0.27-0.34 H.
NECK_LENGTH = (0.073 * 0.55, 0.073 * 1.5)
TRUNK_LENGTH = (0.27 * 0.8, 0.34 * 1.2)

#: the pelvis is one rigid, bilaterally symmetric bone, and standing it is turned by a few
#: degrees at most: the hip joints may differ in depth by sin(10 deg) of their distance apart,
#: plus 20 mm for two joints' placement
PELVIS_TILT_DEG = 10.0
PELVIS_PLAY = 0.020
#: a joint inside a limb (knee, elbow, wrist) moved along it lengthens one of its bones and
#: shortens the other by as much, so the left - right differences of the two bones have
#: opposite signs, while the limb's whole length stays.  The split: (upper bone's left - right
#: difference) - (lower bone's left - right difference), twice the joint's shift.  Joint ->
#: (the limb's bone above it, the one below it, the landmarks that place the joint)
LIMB_SPLITS: dict[str, tuple[str, str, str]] = {
    "knee": ("thigh", "calf", "knee"), "elbow": ("upperarm", "lowerarm", "elbow"),
    "wrist": ("lowerarm", "hand", "wrist"),
}
#: the measurement's part of the split (m): its RMS on the same TRAIN rigs as
#: BONE_LENGTH_SD (fitted and printed by scripts/fit_qa_tolerances.py).  It is larger than
#: the two bones' sds in quadrature: an error of the middle joint counts in both, with
#: opposite signs
SPLIT_SD: dict[str, float] = {"knee": 0.0108, "elbow": 0.0178, "wrist": 0.0117}
#: a split is a middle joint's only when the whole limb's left - right difference is under
#: this share of it: the two bones' differences of opposite signs, the smaller at least a
#: third of the larger
SPLIT_WHOLE = 0.5


def split_tolerance(joint: str, upper: float, lower: float, *, sd: float | None = None
                    ) -> float:
    """The largest split difference (LIMB_SPLITS) the QA allows at a knee, elbow or wrist.

    ``QA_Z`` sds: the two bones' anatomical asymmetries (as in asymmetry_tolerance) and the
    measurement's (``SPLIT_SD``) in quadrature.

    Parameters
    ----------
    joint : str
        A key of LIMB_SPLITS.
    upper, lower : float
        The longer left or right length of the bone above and of the bone below, metres.
    sd : float, optional
        The measurement's sd (m), SPLIT_SD[joint] by default.

    Returns
    -------
    float
        Metres.
    """
    a, b, _ = LIMB_SPLITS[joint]
    anatomy = [(HAND_ANATOMY_SD if bone == "hand" else ANATOMY_ASYMMETRY_SD) * length
               for bone, length in ((a, upper), (b, lower))]
    measured = SPLIT_SD[joint] if sd is None else sd
    return QA_Z * float(np.sqrt(anatomy[0] ** 2 + anatomy[1] ** 2 + measured ** 2))


#: in height, standing on both feet, the hip joints differ by the legs' length inequality:
#: anatomic leg-length inequality, measured on x-rays, is found in 90 % of people, with a
#: mean of 5.2 mm (sd 4.1 mm) (Knutson GA (2005) Anatomic and functional leg-length
#: inequality: a review and recommendation for clinical decision-making. Part I, Chiropr
#: Osteopat 13:11): an RMS of sqrt(5.2^2 + 4.1^2) = 6.6 mm
LEG_LENGTH_INEQUALITY = 0.0066
#: the measurement's part: the RMS of left - right hip joint height (m) on the operator's
#: rigs of the TRAIN scans (as BONE_LENGTH_SD; detection places both hips at one height).
#: Fitted and printed by scripts/fit_qa_tolerances.py
HIP_LEVEL_SD = 0.0064


def hip_level_tolerance(*, sd: float | None = None) -> float:
    """The largest height difference between the two hip joints the QA allows.

    ``QA_Z`` sds of the difference: leg-length inequality (``LEG_LENGTH_INEQUALITY``) and
    the hip landmarks' placement (``HIP_LEVEL_SD``) in quadrature.

    Parameters
    ----------
    sd : float, optional
        The measurement's sd (m), HIP_LEVEL_SD by default.

    Returns
    -------
    float
        Metres.
    """
    return QA_Z * float(np.hypot(LEG_LENGTH_INEQUALITY, HIP_LEVEL_SD if sd is None else sd))


#: the hip landmark marks the outside of the pelvis (LANDMARK_DESCRIPTIONS: "outside of the
#: pelvis at the height of the hip joint"): the greater trochanter, the outermost point of
#: the hips in their horizontal section.  The operator may click anywhere on it (4-5 cm,
#: about 0.025 H) and place it 10 mm off: an arc of HIP_SIDE_ARC x the stature along the
#: section from its outermost point.  On a section whose side is curved with radius rho
#: (an ellipse of half-width a and half-depth b: rho = b^2 / a), an arc s in from the
#: outermost point is s^2 / (2 rho) inside it; a landmark further inside is on the front or
#: the back of the hips, not their side.  The section: the trunk's and thighs' vertices within
#: HIP_SIDE_SLAB x the stature of the landmark's height.
HIP_SIDE_ARC = 0.03
HIP_SIDE_SLAB = 0.006
_HIP_REGIONS = ("hips", "lowertrunk", "left_thigh", "right_thigh")

#: head_top marks the top of the skull (LANDMARK_DESCRIPTIONS: "the highest point of the
#: head"), the end of the head's bone.  The operator may click anywhere on the crown within
#: HEAD_TOP_ARC x the stature (about 4 cm) of its highest point; on a crown whose radius is
#: half the head's breadth (measured: the head region's left-right extent), an arc s from the
#: top is s^2 / (2 rho) below it.  A head_top further below the head region's highest point is
#: on the side, front or back of the head, and the head's bone points there.
HEAD_TOP_ARC = 0.025
#: the fingertip marks the hand's end, the tip of the middle finger (LANDMARK_DESCRIPTIONS),
#: the end of the hand's bone: the hand's farthest point from the wrist joint, whatever the
#: fingers' flexion.  The operator may click anywhere on the finger's distal segment: about a
#: quarter of the middle finger, which is 0.43 of the hand's 0.108 H (Drillis & Contini), so
#: FINGERTIP_SEGMENT x the stature; with TIP_PLAY (m) of the wrist joint's placement, a
#: fingertip that much nearer the wrist joint than the hand region's farthest point is on the
#: palm, the back of the hand or another finger's side, and the hand's bone is short.
FINGERTIP_SEGMENT = 0.012
TIP_PLAY = 0.010

#: joints whose landmark marks their level (LANDMARK_DESCRIPTIONS: the knee "at the joint
#: line", the elbow "at the joint", the wrist's narrowest point, the ankle bones, the hip
#: "at the height of the hip joint"), measured along the limb (the hip: vertically).  The
#: feature an operator clicks (kneecap, epicondyles, malleoli, greater trochanter) is 4-5 cm
#: tall, about 0.025 H, and may be clicked anywhere on it; with the joint centre's own offset
#: from it (the knee's centre above the joint line, the ankle's above the malleoli) and 10 mm
#: of placement, 0.03 of the stature.
LANDMARK_LEVEL: dict[str, str] = {"calf": "knee", "lowerarm": "elbow", "hand": "wrist",
                                  "foot": "ankle", "thigh": "hip"}
LANDMARK_LEVEL_TOLERANCE = 0.03

#: hinge joints lie on the limb's flexion axis, which crosses the limb's section near its
#: middle: behind the centre by at most about a fifth of the section's depth (the elbow's
#: trochlea, the knee's condyles, the ankle's talus), i.e. 0.4 of the section's radius;
#: a joint further off than 0.6 of the radius plus 10 mm of placement is off its axis.
#: The section: the limb's own vertices within 0.008 H of the joint along the limb.
AXIS_JOINTS = ("lowerarm", "hand", "calf", "foot")
AXIS_OFFSET = 0.6
AXIS_PLAY = 0.010
AXIS_SLAB = 0.008
AXIS_REACH = 0.06          # the largest hinge section radius: a heavy knee, 100 mm at 1.7 m

#: winding number at or above which a joint is inside.  Closed surface: 1 inside, 0 outside;
#: a scan's holes (soles, scalp, armpits, crotch) take away their solid angle, and 0.5 is
#: what is left when half of the view from the joint is open.
INSIDE_WINDING = 0.5

#: share of the body surface per region group, Lund & Browder (1944), adult percent
#: (children: head 13 % at 5 years, 19 % at 1); band 0.4x-2.5x, wide because our region
#: borders are planes at the joints, not the chart's lines, and scans lose soles and scalp
SURFACE_SHARE: dict[str, float] = {
    "head": 9.0,                          # head 7 + neck 2
    "trunk": 32.0,                        # front 13 + back 13 + buttocks 5 + genitals 1
    "upperarm": 4.0, "lowerarm": 3.0, "hand": 2.5,
    "thigh": 9.5, "calf": 7.0, "foot": 3.5,
}
SURFACE_BAND = (0.4, 2.5)
HEAD_SHARE_MAX = 19.0                    # Lund & Browder, age 1

#: the regions each joint's nearest surface may belong to: the limb's own bones
LIMB_CHAIN_REGIONS: dict[str, tuple[str, ...]] = {
    "upperarm": ("shoulder", "upperarm", "lowerarm"), "lowerarm": ("upperarm", "lowerarm"),
    "hand": ("lowerarm", "hand"), "thigh": ("thigh", "calf"), "calf": ("thigh", "calf"),
    "foot": ("calf", "foot"),
}
#: the trunk regions a shoulder or hip joint's nearest surface may also belong to
LIMB_ROOT_REGIONS: dict[str, tuple[str, ...]] = {
    "upperarm": ("uppertrunk",), "thigh": ("hips", "lowertrunk")}
_LIMB = {"upperarm": "arm", "lowerarm": "arm", "hand": "arm", "thigh": "leg", "calf": "leg",
         "foot": "leg"}
#: a limb joint placed wrongly lands in the trunk or in the other limb of its pair; the
#: limbs of the other pair (a hand hanging against the hip, a thigh under a resting hand)
#: touch it only where they lie against the body, so their vertices have no vote
_OTHER_PAIR = {"arm": ("thigh", "calf", "foot"), "leg": ("upperarm", "lowerarm", "hand")}
LIMB_CHAIN_NEIGHBOURS = 12
LIMB_CHAIN_SHARE = 0.5                   # most of the nearest vertices off the limb

#: a detected landmark whose calibrated P(joint error > 30 mm) is above this is warned about.
#: Chosen and printed by scripts/fit_qa_confidence.py on its TRAIN scans alone, with each
#: training scan's P from a fit on the other nine: of the cuts at which the confidence
#: warnings warn at most 10 % of its good detected rigs (issue 9's false-alarm target), the
#: one that warns the most of its bad rigs (recall comes first), then the fewest good ones,
#: then the lowest.  (On the rigs since the hip joints' frame breadth the training bad rigs
#: are all warned up to 0.20 and 97 % from 0.25, and 2 % of the good ones at 0.20)
ERROR_PROBABILITY = 0.20
#: the calibrated confidences' logistic model, fitted and printed by
#: scripts/fit_qa_confidence.py on the detected rigs of its TRAIN scans (every other scan of
#: each table of ../shared/scans/README.md: adult_male, child, tall_muscular_tpose,
#: male_floor_outliers_yaw30, adult_male_dense, heavy_female_thighs_touch,
#: female_in_parts_30k, long_legs_short_torso, female_arms_touching, short_adult, and their
#: variants); the other ten scans, the sample and their variants are held out.  log-odds =
#: evidence @ shared + kind's bias + kind's slope x detector_logit.  Refit when detection
#: changes: the detector's score is one of the inputs.
CONFIDENCE_COEFFICIENTS: dict[str, tuple[float, ...]] = {
    "shared": (-4.518, -0.372, 0.791, 0.513, 0.433, 0.830),
    # bias, detector_logit, proportion_z, bend_offset, chest_profile, waist_level
    "acromion": (-0.291, 0.022),
    "ankle": (-0.316, 0.436),
    "armpit": (-0.244, -0.007),
    "chest": (0.080, 0.069),
    "crotch": (0.111, 0.010),
    "elbow": (0.229, -0.093),
    "head_top": (0.190, 0.417),
    "hip": (-0.099, 0.078),
    "knee": (-0.028, -0.425),
    "neck": (0.190, -0.328),
    "waist": (0.282, -0.556),
    "wrist": (-0.103, 0.005),
}

#: the joint each detected landmark places, whose error its calibrated confidence predicts
#: (the fingertips and toes place no joint, only the ends of the hand and foot bones)
LANDMARK_JOINT: dict[str, str] = {"crotch": "hips", "waist": "lowertrunk",
                                  "chest": "uppertrunk", "neck": "neck", "head_top": "head"}
for _s in ("left", "right"):
    LANDMARK_JOINT.update({f"{_s}_{m}": f"{_s}_{j}" for m, j in (
        ("armpit", "upperarm"), ("acromion", "upperarm"), ("elbow", "lowerarm"),
        ("wrist", "hand"), ("hip", "thigh"), ("knee", "calf"), ("ankle", "foot"))})

#: the evidence each calibrated confidence weighs (landmark_evidence's columns)
EVIDENCE: tuple[str, ...] = ("bias", "detector_logit", "proportion_z", "bend_offset",
                             "chest_profile", "waist_level")
#: the chest landmark marks the front of the sternum just below the armpits; the most
#: forward point of the trunk's midline profile in its upper part is the chest's (pectoral
#: or breast) contour, at or above the landmark on a right chest (on the training scans'
#: right chests (joint <= 30 mm) the landmark is at most 0.021 H above it, on the rigs of
#: the resolution work).  A landmark well above that maximum was put on a trunk whose front
#: the slices misread (a heavy or pregnant belly, a T-pose's raised armpits).  The profile: the trunk regions' vertices
#: within CHEST_MIDLINE x H of the midline, their most forward depth in bins of
#: CHEST_BIN x H, over the upper CHEST_UPPER of crotch -> armpits.  ``chest_profile`` is
#: the landmark's height above the maximum in units of CHEST_UNIT x H, from 0, capped at
#: CHEST_CAP; a body with no midline vertices there gives 0.
CHEST_MIDLINE = 0.03
CHEST_BIN = 0.01
CHEST_UPPER = 0.4
CHEST_UNIT = 0.01
CHEST_CAP = 6.0
#: a second cue to the waist's height: detection places the waist at a share of crotch ->
#: armpits; the reference waist joint is at WAIST_SHARE of the crotch -> head_top landmarks'
#: heights, fitted and printed by scripts/fit_qa_tolerances.py on the rigs of its TRAIN
#: scans (detection's and the operator's, not broken), where that share predicts the
#: reference's height with an RMS residual of 0.50 x 0.01 H (held out: 0.65, against 1.36
#: for crotch -> armpits).  ``waist_level`` is the waist joint's distance from that height in
#: WAIST_UNIT x the stature, capped at WAIST_CAP.
WAIST_SHARE = 0.2778
WAIST_UNIT = 0.01
WAIST_CAP = 4.0
#: the elbow is where the arm bends.  Even a fully extended arm bends there: the forearm
#: meets the upper arm at the carrying angle, about 10-15 degrees in adults (Paraskevas G et
#: al. (2004) Surg Radiol Anat 26:19-23), and a hanging arm is flexed a little more.  The
#: arm's centre line (the middle of its sections across the shoulder-wrist chord, every
#: BEND_STEP of the chord) is fitted by two lines meeting at a knot sought in BEND_SEARCH;
#: below BEND_MIN_ANGLE between them (half the smallest carrying angle: a straight arm, or a
#: T-pose with the palms down) the knot is not located and the evidence is 0.
BEND_STEP = 0.025
BEND_SEARCH = (0.25, 0.80)
BEND_MIN_ANGLE = float(np.radians(5.0))
#: the arm's own surface: its vertices within this share of the stature of its two bones
#: (AXIS_REACH less a heavy arm's skin beyond it); a hand or forearm resting on the hip
#: brings trunk vertices into the forearm's region, farther from its bone than that
BEND_REACH = 0.045
#: at most about this many of an arm's vertices are measured (every few on a dense scan):
#: some 200 per section
BEND_VERTICES = 8000
#: ``bend_offset`` is the elbow joint's distance along the chord from the knot in units of
#: BEND_UNIT of the chord (two sections), capped at BEND_CAP units
BEND_UNIT = 0.05
BEND_CAP = 4.0
#: body segments' shares of the stature, population mean and sd, for how ordinary the
#: body's proportions are where a landmark's height is a share of one: crotch height 0.48 H
#: (ANSUR II; sd of crotch height / stature about 0.015), the trunk from crotch to axilla
#: 0.72 - 0.48 = 0.24 H and the axilla to the vertex 0.28 H (Drillis & Contini; sd 0.015,
#: the same relative spread as the crotch's)
SEGMENT_SHARE: dict[str, tuple[float, float]] = {"leg": (0.48, 0.015),
                                                 "trunk": (0.24, 0.015),
                                                 "head": (0.28, 0.015)}
#: the segment each landmark kind's detected height is a share of.  The elbow and the wrist
#: have none: detection finds them along the arm's own trace (the bend of its axis, the
#: narrowest section), not at a share of a segment, so a long or short trunk says nothing
#: about them (with the trunk's share as their evidence, every long-trunked body's elbows
#: were doubted: short_legs_long_torso_v0's at P 0.23-0.25 with their joints 16 and 20 mm off)
_SEGMENT_OF = {"crotch": "leg", "hip": "leg", "knee": "leg", "ankle": "leg",
               "waist": "trunk", "chest": "trunk", "armpit": "trunk", "acromion": "head",
               "neck": "head", "head_top": "head"}


@dataclass(frozen=True, slots=True)
class QAWarning:
    """One finding: a stable code, a sentence for the operator, the landmarks to check.

    Parameters
    ----------
    code : str
        One of CODES.
    message : str
        The sentence for the operator (also the warning's ``str``).
    landmarks : tuple of str
        The landmarks to check.
    """
    code: str
    message: str
    landmarks: tuple[str, ...] = ()

    def __str__(self) -> str:
        return self.message

    def to_json(self) -> dict:
        """The warning as JSON-ready data (how ``rig.json`` stores it).

        Returns
        -------
        dict
            ``{"code": str, "message": str, "landmarks": [str, ...]}``.
        """
        return {"code": self.code, "message": self.message, "landmarks": list(self.landmarks)}


def with_warnings(rig: Rig, *, tree: cKDTree | None = None,
                  open_edges: NDArray[np.int64] | None = None) -> Rig:
    """The rig with its QA findings attached.

    Parameters
    ----------
    rig : Rig
        A complete rig.
    tree : cKDTree, optional
        A k-d tree over the rig's kept vertices, when the caller has one (see
        :func:`check_rig`).
    open_edges : (b, 2) int64, optional
        The body's open edges, when the caller has them (see :func:`check_rig`).

    Returns
    -------
    Rig
        A copy whose ``warnings`` are :func:`check_rig`'s findings.
    """
    return replace(rig, warnings=check_rig(rig, tree=tree, open_edges=open_edges))


def check_landmarks(missing: Mapping[str, str]) -> tuple[QAWarning, ...]:
    """A warning for an incomplete landmark set.

    Parameters
    ----------
    missing : mapping of str to str
        Landmark name -> why it is missing.

    Returns
    -------
    tuple of QAWarning
        One ``missing_landmarks`` warning naming them all (sorted), or () when none is
        missing.
    """
    if not missing:
        return ()
    names = tuple(sorted(missing))
    text = "; ".join(f"{n} ({missing[n]})" for n in names)
    return (QAWarning("missing_landmarks", f"landmarks not placed: {text}", names),)


def check_proposed(missing: Mapping[str, str],
                   landmarks: Mapping[str, Landmark]) -> tuple[QAWarning, ...]:
    """A warning for each arm detection proposed without seeing it.

    Detection misses an arm that nothing sees leave the trunk (``missing`` names its
    landmarks); a rig made with no operator has it proposed from an armpit at the trunk's
    share (``landmarks_from_model``'s ``propose_unseen_arms``).  Those landmarks are still
    detection's (``"auto"``) in ``landmarks``.  The arm is the operator's once its armpit
    and fingertip are both placed (detection then finds the rest from them:
    ``RigSession.propose_arms``); until then it is warned, naming its landmarks not placed.

    Parameters
    ----------
    missing : mapping of str to str
        Landmark name -> why detection missed it (the scan model's ``missing``).
    landmarks : mapping of str to Landmark
        The rig's landmarks.

    Returns
    -------
    tuple of QAWarning
        One ``arm_proposed`` warning per such arm, naming its proposed landmarks; () when
        there is none.
    """
    out = []
    for side in ("left", "right"):
        names = tuple(n for n in (f"{side}_{a}" for a in
                                  ("armpit", "acromion", "elbow", "wrist", "fingertip"))
                      if n in missing and n in landmarks and landmarks[n].source == "auto")
        if f"{side}_armpit" in names:
            out.append(QAWarning(
                "arm_proposed",
                f"{side}_armpit is proposed, not seen: the mesh joins the {side} arm to the "
                f"trunk from the forearm up, so the armpit is put at the trunk's share of "
                f"the body and the arm found from it: check {', '.join(names)}; or give "
                f"{side}_armpit and {side}_fingertip (in the window, or scanrig rig "
                f"--landmarks FILE) for detection to find the rest from them",
                names))
        elif f"{side}_fingertip" in names:
            # the armpit placed, the fingertip not: the arm is still the proposal's until
            # both are placed and detection finds the rest from them
            out.append(QAWarning(
                "arm_proposed",
                f"the {side} arm is proposed, not seen: its landmarks not placed were found "
                f"from an armpit at the trunk's share: check {', '.join(names)}; or place "
                f"{side}_fingertip too, for detection to find the rest from the armpit and "
                f"fingertip placed",
                names))
    return tuple(out)


def check_rig(rig: Rig, *, tree: cKDTree | None = None,
              open_edges: NDArray[np.int64] | None = None) -> tuple[QAWarning, ...]:
    """Every plausibility check on a rig.

    Bone symmetry and limb splits, heights against the stature (and the neck joint below the
    neck's narrowest section), a straight spine, the pelvis
    level and its hip landmarks on its sides, head_top and fingertips at their part's end,
    joints inside the body,
    region sizes, limb chains on their limbs, detected landmarks likely misplaced
    (calibrated confidences).  The first call on a mesh builds its cached products (tens of
    ms on 100K triangles); later calls take a few ms.

    Parameters
    ----------
    rig : Rig
        A complete rig (joints (19, 3), tails (19, 3), landmarks, skin.region (n,)).
    tree : cKDTree, optional
        A k-d tree over ``rig.vertices[rig.kept]`` that the caller has built already (the
        pipeline's ``vertex_tree``), for the cached products; one is built when it is not
        given or is over other points.
    open_edges : (b, 2) int64, optional
        The body's open edges (the edges one body face uses), when the caller has them (the
        scan model's); otherwise :func:`scanrig.rigging.boundary.boundary_edges` finds them
        (some 40 ms on 100K triangles, once per mesh).

    Returns
    -------
    tuple of QAWarning
        The findings in that order, () for a plausible rig.
    """
    mesh = _mesh_products(rig, tree, open_edges)
    out: list[QAWarning] = []
    out += _check_symmetry(rig)
    out += _check_splits(rig)
    out += _check_heights(rig, mesh)
    out += _check_spine(rig)
    out += _check_spine_lengths(rig, mesh)
    out += _check_pelvis(rig)
    out += _check_hip_sides(rig, mesh)
    out += _check_tips(rig, mesh)
    out += _check_joint_levels(rig, mesh)
    outside = _check_inside(rig, mesh)
    out += _check_joint_axes(rig, mesh, skip={w.message.split()[0] for w in outside})
    out += outside
    out += _check_regions(rig, mesh)
    out += _check_limb_chains(rig, mesh)
    out += _check_confidence(rig)
    out += _check_open_hands(rig, mesh)
    out += _check_cut_limbs(rig, mesh)
    return tuple(out)


# ---------------------------------------------------------------------------- per mesh


@dataclass(frozen=True)
class _MeshProducts:
    """What the checks need from the mesh alone.

    floor, stature      : lowest kept y and the kept body's height (m)
    vertex_area         : (n,) float64 a third of the area of each vertex's body triangles
    kept_index          : (k,) int64 kept vertices, tree : cKDTree over them
    sparse_index        : (s,) int64 every few kept vertices (at most SPARSE), sparse_tree
    tri                 : (m, 3, 3) float64 body triangles, vertices clustered (CLUSTER)
    cell_start          : (c + 1,) int64 CSR ranges into ``tri_order``; tri_order : (m,) int64
    cell_normal, cell_centre : (c, 3) float64 summed area vector and area-weighted centre
    cell_radius         : (c,) float64 farthest triangle corner from the cell's centre
    openings            : boundary_loops of the body's triangles (None where not asked for)
    """
    floor: float
    stature: float
    vertex_area: np.ndarray
    kept_index: np.ndarray
    tree: cKDTree
    sparse_index: np.ndarray
    sparse_tree: cKDTree
    tri: np.ndarray
    tri_order: np.ndarray
    cell_start: np.ndarray
    cell_normal: np.ndarray
    cell_centre: np.ndarray
    cell_radius: np.ndarray
    openings: tuple | None = None


#: winding-number cell edge (m): about a limb's radius, so a joint's own limb is summed
#: exactly and the rest of the body by cells
CELL = 0.04
#: vertices the section measurements sample: enough for some 20 in a 1.4 cm slab of a wrist
SPARSE = 30000
_CACHE: "OrderedDict[bytes, _MeshProducts]" = OrderedDict()
_CACHE_SIZE = 4


def _fingerprint(rig: Rig) -> bytes:
    V, F, K = rig.vertices, rig.faces, rig.kept
    h = hashlib.blake2b(digest_size=16)
    h.update(np.asarray(V.shape + F.shape, dtype=np.int64).tobytes())
    for a in (V, F, K):
        step = max(1, len(a) // 512)
        h.update(np.ascontiguousarray(a[::step]).tobytes())
    return h.digest()


def _mesh_products(rig: Rig, tree: cKDTree | None = None,
                   open_edges: NDArray[np.int64] | None = None) -> _MeshProducts:
    key = _fingerprint(rig)
    got = _CACHE.get(key)
    if got is not None:
        _CACHE.move_to_end(key)
        return got
    got = _build_mesh_products(rig.vertices, rig.faces, rig.kept, tree=tree,
                               open_edges=open_edges, openings=True)
    _CACHE[key] = got
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return got


def _build_mesh_products(vertices: np.ndarray, faces: np.ndarray, kept: np.ndarray, *,
                         tree: cKDTree | None = None,
                         open_edges: NDArray[np.int64] | None = None,
                         openings: bool = False) -> _MeshProducts:
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    K = np.asarray(kept, dtype=bool)
    kept_index = np.flatnonzero(K)
    if kept_index.size == 0:
        kept_index = np.arange(len(V))
    y = V[kept_index, 1]
    floor, top = float(y.min()), float(y.max())
    body = F[K[F].all(axis=1)] if len(F) else F.reshape(0, 3)
    full = V[body]                                              # (m, 3, 3)
    full_area = np.linalg.norm(np.cross(full[:, 1] - full[:, 0], full[:, 2] - full[:, 0]),
                               axis=1) / 2
    vertex_area = np.bincount(body.ravel(), weights=np.repeat(full_area / 3.0, 3),
                              minlength=len(V))
    tri = _clustered_triangles(V, body)
    area_vec = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(area_vec, axis=1)
    centre = tri.mean(axis=1)
    cell = np.floor(centre / CELL).astype(np.int64)
    cell -= cell.min(axis=0) if len(cell) else 0
    dims = cell.max(axis=0) + 1 if len(cell) else np.ones(3, dtype=np.int64)
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]]) if len(ks) else np.zeros(0, np.int64)
    start = np.r_[first, len(ks)].astype(np.int64)
    if len(first):
        cell_normal = np.add.reduceat(area_vec[order], first, axis=0)
        w = np.add.reduceat(area[order], first)
        cell_centre = np.add.reduceat(centre[order] * area[order, None], first, axis=0)
        cell_centre /= np.maximum(w, 1e-300)[:, None]
        owner = np.repeat(np.arange(len(first)), np.diff(start))
        corner = np.linalg.norm(tri[order] - cell_centre[owner, None, :], axis=2).max(axis=1)
        cell_radius = np.maximum.reduceat(corner, first)
    else:
        cell_normal = cell_centre = np.zeros((0, 3))
        cell_radius = np.zeros(0)
    sparse = kept_index[::max(1, -(-len(kept_index) // SPARSE))]
    return _MeshProducts(floor=floor, stature=max(top - floor, 1e-9), vertex_area=vertex_area,
                         kept_index=kept_index, tree=tree if tree is not None and
                         same_points(tree, V[kept_index]) else cKDTree(V[kept_index]),
                         sparse_index=sparse, sparse_tree=cKDTree(V[sparse]), tri=tri,
                         tri_order=order, cell_start=start, cell_normal=cell_normal,
                         cell_centre=cell_centre, cell_radius=cell_radius,
                         openings=boundary_loops(V, body, edges=open_edges) if openings
                         else None)


#: vertex clustering grid (m) for the winding-number surface: it moves the surface by under
#: 9 mm, a third of a wrist's radius, and caps a dense scan at some 40K triangles
CLUSTER = 0.01


def _clustered_triangles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(k, 3, 3) triangles of the mesh with its vertices merged on a CLUSTER grid (each
    cluster at its mean), less the triangles that collapse."""
    if len(faces) == 0:
        return np.zeros((0, 3, 3))
    used = np.flatnonzero(np.bincount(faces.ravel(), minlength=len(vertices)))
    cell = np.floor(vertices[used] / CLUSTER).astype(np.int64)
    cell -= cell.min(axis=0)
    # one int64 key per cell, in the cells' (x, y, z) order: a scalar unique sorts what
    # np.unique(axis=0) would, several times faster
    span = cell.max(axis=0) + 1
    key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
    _, cluster, counts = np.unique(key, return_inverse=True, return_counts=True)
    mean = np.stack([np.bincount(cluster, weights=vertices[used, c]) for c in range(3)], 1)
    mean /= counts[:, None]
    remap = np.zeros(len(vertices), dtype=np.int64)
    remap[used] = cluster
    F = remap[faces]
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    return mean[F]


def _winding_numbers(mesh: _MeshProducts, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of the body surface at each point (Jacobson et al. 2013):
    the solid angle the triangles subtend, over 4 pi.  Triangles in cells near a point are
    summed exactly (van Oosterom & Strackee 1983); a far cell counts as its area vector, a
    dipole (Barnes-Hut, as in Barill et al. 2018).

    points : (p, 3) float64 -> (p,) float64; about 1 inside a closed body, 0 outside.
    """
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(mesh.cell_centre) == 0:
        return np.zeros(len(P))
    rel = mesh.cell_centre[None, :, :] - P[:, None, :]          # (p, c, 3)
    dist = np.linalg.norm(rel, axis=2)
    near = dist < 2.5 * np.maximum(mesh.cell_radius, CELL / 2)[None, :]
    far_term = np.einsum("pcj,cj->pc", rel, mesh.cell_normal) / np.maximum(dist, 1e-12) ** 3
    w = np.where(near, 0.0, far_term).sum(axis=1) / (4 * np.pi)
    pi, ci = np.nonzero(near)
    if pi.size:
        counts = mesh.cell_start[ci + 1] - mesh.cell_start[ci]
        pt = np.repeat(pi, counts)
        offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        tri = mesh.tri[mesh.tri_order[np.repeat(mesh.cell_start[ci], counts) + offs]]
        a, b, c = (tri[:, k] - P[pt] for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
               + np.einsum("ij,ij->i", a, c) * lb + np.einsum("ij,ij->i", b, c) * la)
        omega = 2.0 * np.arctan2(num, den)
        w += np.bincount(pt, weights=omega, minlength=len(P)) / (4 * np.pi)
    return w


def winding_numbers(vertices: ArrayLike, faces: ArrayLike, points: ArrayLike
                    ) -> NDArray[np.float64]:
    """Generalised winding number of a triangle surface at each point.

    Parameters
    ----------
    vertices : (n, 3) float64
        The surface's vertices.
    faces : (m, 3) int64
        Its triangles.
    points : (p, 3) float64
        Where to evaluate it.

    Returns
    -------
    (p,) float64
        1 inside a closed outward-facing surface, 0 outside; a hole lowers it by the share
        of the view from the point that it leaves open.
    """
    V = np.asarray(vertices, dtype=np.float64)
    mesh = _build_mesh_products(V, faces, np.ones(len(V), dtype=bool))
    return _winding_numbers(mesh, points)


# ---------------------------------------------------------------------------- checks


def _outside(code: str, what: str, value: float, band: tuple[float, float],
             names: tuple[str, ...], *, of: str = "") -> list[QAWarning]:
    """[warning] when ``value`` is outside ``band``, else []."""
    lo, hi = band
    if lo <= value <= hi:
        return []
    return [QAWarning(code, f"{what} {value:.3f}{of}, outside the human range {lo:.3f}-"
                            f"{hi:.3f}: check {', '.join(names)}", names)]


def _bone_length(rig: Rig, bone: str) -> float:
    if bone.endswith("_pelvis"):
        side = bone.split("_")[0]
        return float(np.linalg.norm(rig.joints[JOINT_INDEX[f"{side}_thigh"]] - rig.joints[JOINT_INDEX["hips"]]))
    i = JOINT_INDEX[bone]
    return float(np.linalg.norm(rig.tails[i] - rig.joints[i]))


def _check_symmetry(rig: Rig) -> list[QAWarning]:
    out = []
    for bone, marks in PAIRED_BONES.items():
        left, right = _bone_length(rig, f"left_{bone}"), _bone_length(rig, f"right_{bone}")
        diff = abs(left - right)
        allowed = asymmetry_tolerance(bone, max(left, right))
        if diff <= allowed:
            continue
        names = tuple(f"{side}_{m}" for side in ("left", "right") for m in marks)
        if bone == "shoulder":
            names = ("neck",) + names
        if bone == "pelvis":
            names = names + ("crotch",)
        out.append(QAWarning(
            "asymmetric_bones",
            f"left and right {bone} differ by {diff * 1000:.0f} mm ({left * 1000:.0f} vs "
            f"{right * 1000:.0f} mm; allowed {allowed * 1000:.0f}"
            f" mm): check "
            f"{', '.join(names)}", names))
    return out


def _check_splits(rig: Rig) -> list[QAWarning]:
    out = []
    for joint, (a, b, mark) in LIMB_SPLITS.items():
        la, ra = _bone_length(rig, f"left_{a}"), _bone_length(rig, f"right_{a}")
        lb, rb = _bone_length(rig, f"left_{b}"), _bone_length(rig, f"right_{b}")
        split = (la - ra) - (lb - rb)
        whole = (la - ra) + (lb - rb)
        allowed = split_tolerance(joint, max(la, ra), max(lb, rb))
        # a moved middle joint leaves the whole limb's length: one bone longer and the other
        # shorter by a third as much or more; a moved end (a hip, an ankle) lengthens one
        # bone alone, and the checks of that end name it
        if abs(split) <= allowed or abs(whole) >= SPLIT_WHOLE * abs(split):
            continue
        names = (f"left_{mark}", f"right_{mark}")
        out.append(QAWarning(
            "limb_split", f"the {joint}s split their limbs differently: left {a} / {b} "
                          f"{la * 1000:.0f} / {lb * 1000:.0f} mm, right {ra * 1000:.0f} / "
                          f"{rb * 1000:.0f} mm (a {joint} {abs(split) * 500:.0f} mm along the "
                          f"limb from its twin's place; allowed {allowed * 500:.0f} mm): check "
                          f"{', '.join(names)}", names))
    return out


def _y(rig: Rig, joint: str) -> float:
    return float(rig.joints[JOINT_INDEX[joint], 1])


def _band(mean: float, low: float = 1 - HEIGHT_BAND, high: float = 1 + HEIGHT_BAND
          ) -> tuple[float, float]:
    return mean * low, mean * high


def _check_heights(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    H, floor = mesh.stature, mesh.floor
    lm = rig.landmarks
    top = floor + H
    out: list[QAWarning] = []

    def frac(y: float) -> float:
        return (y - floor) / H

    def report(code: str, what: str, value: float, band: tuple[float, float],
               names: tuple[str, ...]) -> None:
        out.extend(_outside(code, f"{what} at", value, band, names, of=" of the stature"))

    if "crotch" in lm:
        cy = float(lm["crotch"].position[1])
        report("crotch_height", "crotch", frac(cy), _band(CROTCH_HEIGHT), ("crotch",))
        hip_y = 0.5 * (_y(rig, "left_thigh") + _y(rig, "right_thigh"))
        gap = (hip_y - cy) / H
        lo, hi = HIP_ABOVE_CROTCH
        if not (lo <= gap <= hi):
            where = "below" if gap < lo else "far above"
            names = ("crotch", "left_hip", "right_hip")
            out.append(QAWarning(
                "crotch_height", f"hip joints {where} the crotch ({gap * H * 1000:+.0f} mm; "
                                 f"anatomy puts them 0-{hi * H * 1000:.0f} mm above): check "
                                 f"{', '.join(names)}", names))
    for side in ("left", "right"):
        name = f"{side}_armpit"
        if name in lm:
            ay = float(lm[name].position[1])
            report("armpit_height", name.replace("_", " "), frac(ay), _band(ARMPIT_HEIGHT),
                   (name,))
            gap = (_y(rig, f"{side}_upperarm") - ay) / H
            lo, hi = SHOULDER_ABOVE_ARMPIT
            if not (lo <= gap <= hi):
                names = (name, f"{side}_acromion")
                out.append(QAWarning(
                    "armpit_height", f"{side} shoulder joint {gap * H * 1000:+.0f} mm above "
                                     f"its armpit (anatomy: {lo * H * 1000:.0f} to "
                                     f"{hi * H * 1000:.0f} mm): check {', '.join(names)}",
                    names))
        for joint, mean, band in ((f"{side}_thigh", HIP_JOINT_HEIGHT, None),
                                  (f"{side}_calf", KNEE_HEIGHT, None),
                                  (f"{side}_foot", ANKLE_HEIGHT, (0.5, 1.75)),
                                  (f"{side}_upperarm", SHOULDER_JOINT_HEIGHT, None)):
            rng = _band(mean) if band is None else _band(mean, *band)
            report("joint_height", f"{joint} joint", frac(_y(rig, joint)), rng,
                   JOINT_MARKS[joint])
    for joint, band in (("head", HEAD_DEPTH), ("neck", NECK_DEPTH)):
        out += _outside("joint_height", f"{joint} joint below the top of the head by",
                        (top - _y(rig, joint)) / H, band, JOINT_MARKS[joint],
                        of=" of the stature")
    above = neck_above_narrowest(rig)
    if above > 0.0:
        names = JOINT_MARKS["neck"]
        out.append(QAWarning(
            "joint_height", f"neck joint {above * H * 1000:.0f} mm above the neck's narrowest "
                            f"section (the neck's base is below it): check "
                            f"{', '.join(names)}", names))
    return out


def neck_above_narrowest(rig: Rig) -> float:
    """How far the neck joint is above the neck's narrowest section, as a share of the stature.

    The section (NECK_REACH, NECK_BIN): the left-right extent of the kept vertices near the
    neck joint's vertical line in slabs from the acromions' mean height up to the head's
    widest slab in the upper half of acromions -> head top; the narrowest slab below that.

    Parameters
    ----------
    rig : Rig
        A complete rig with head_top and both acromion landmarks.

    Returns
    -------
    float
        The neck joint's height less the narrowest slab's middle, over the stature
        (negative: below it, as on a right rig); -inf when a landmark or the section is
        missing.
    """
    lm = rig.landmarks
    if any(n not in lm for n in ("head_top", "left_acromion", "right_acromion")):
        return -np.inf
    mesh = _mesh_products(rig)
    H = mesh.stature
    lo = 0.5 * float(lm["left_acromion"].position[1] + lm["right_acromion"].position[1])
    hi = float(lm["head_top"].position[1])
    neck = rig.joints[JOINT_INDEX["neck"]]
    P = rig.vertices[mesh.sparse_index]
    P = P[(P[:, 1] >= lo) & (P[:, 1] < hi)
          & (np.hypot(P[:, 0] - neck[0], P[:, 2] - neck[2]) < NECK_REACH * H)]
    if len(P) == 0:
        return -np.inf
    b = np.floor((P[:, 1] - lo) / (NECK_BIN * H)).astype(np.int64)
    n = int(b.max()) + 1
    left, right = np.full(n, np.inf), np.full(n, -np.inf)
    np.minimum.at(left, b, P[:, 0])
    np.maximum.at(right, b, P[:, 0])
    width = right - left                                    # -inf where a slab is empty
    half = n // 2
    widest = half + int(np.argmax(width[half:]))
    narrow = np.where(np.isfinite(width[:widest + 1]), width[:widest + 1], np.inf)
    k = int(np.argmin(narrow))
    if not np.isfinite(narrow[k]):
        return -np.inf
    return float((neck[1] - (lo + (k + 0.5) * NECK_BIN * H)) / H)


def _check_spine(rig: Rig) -> list[QAWarning]:
    P = rig.joints[[JOINT_INDEX[n] for n in SPINE]]
    seg = np.diff(P, axis=0)                                    # (4, 3)
    # frontal plane (x, y) and sagittal plane (z, y) angles of each segment from vertical
    lateral = np.degrees(np.arctan2(seg[:, 0], seg[:, 1]))
    sagittal = np.degrees(np.arctan2(seg[:, 2], seg[:, 1]))
    out = []
    for k in range(len(seg) - 1):
        joint = SPINE[k + 1]
        bend_lat = abs(lateral[k + 1] - lateral[k])
        bend_sag = abs(sagittal[k + 1] - sagittal[k])
        upright = seg[k, 1] > 0 and seg[k + 1, 1] > 0
        if bend_lat > SPINE_LATERAL_DEG or bend_sag > SPINE_SAGITTAL_DEG or not upright:
            names = JOINT_MARKS[joint]
            how = ("turns downwards" if not upright else
                   f"bends {bend_lat:.0f} deg sideways and {bend_sag:.0f} deg front-to-back")
            out.append(QAWarning(
                "spine_bent", f"the spine {how} at {joint} (limits {SPINE_LATERAL_DEG:.0f} and "
                              f"{SPINE_SAGITTAL_DEG:.0f} deg): check {', '.join(names)}", names))
    return out


def _check_spine_lengths(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    H = mesh.stature
    J = rig.joints
    out = []
    for what, a, b, band, names in (
            ("neck", "neck", "head", NECK_LENGTH, ("neck", "head_top")),
            ("trunk", "hips", "neck", TRUNK_LENGTH, ("neck", "crotch", "left_hip", "right_hip"))):
        out += _outside("spine_length", f"the {what} ({a} to {b} joint) is",
                        float(np.linalg.norm(J[JOINT_INDEX[b]] - J[JOINT_INDEX[a]])) / H, band, names,
                        of=" of the stature")
    return out


def _check_pelvis(rig: Rig) -> list[QAWarning]:
    left, right = rig.joints[JOINT_INDEX["left_thigh"]], rig.joints[JOINT_INDEX["right_thigh"]]
    d = left - right
    apart = float(np.linalg.norm(d))
    limits = {1: hip_level_tolerance(),
              2: np.sin(np.radians(PELVIS_TILT_DEG)) * apart + PELVIS_PLAY}
    out = []
    for axis, what in ((1, "height"), (2, "depth")):
        if abs(float(d[axis])) > limits[axis]:
            names = ("left_hip", "right_hip", "crotch")
            out.append(QAWarning(
                "pelvis_tilted", f"the hip joints differ in {what} by {abs(d[axis]) * 1000:.0f} mm"
                                 f" (a pelvis allows {limits[axis] * 1000:.0f} mm): check "
                                 f"{', '.join(names)}", names))
    return out


def _check_hip_sides(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    """Hip landmarks that are not on the outside of the pelvis (HIP_SIDE_ARC)."""
    H = mesh.stature
    V = rig.vertices[mesh.kept_index]
    region = np.asarray(rig.skin.region)[mesh.kept_index]
    trunk = np.isin(region, [JOINT_INDEX[n] for n in _HIP_REGIONS])
    out = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        name = f"{side}_hip"
        if name not in rig.landmarks:
            continue
        p = np.asarray(rig.landmarks[name].position, dtype=np.float64)
        P = V[trunk & (np.abs(V[:, 1] - p[1]) < HIP_SIDE_SLAB * H)]
        if len(P) < 8:
            continue                                   # no section to measure: say nothing
        mid = 0.5 * (P[:, 0].min() + P[:, 0].max())
        half_width = float((sign * (P[:, 0] - mid)).max())
        half_depth = 0.5 * float(np.ptp(P[:, 2]))
        if half_width <= 0 or half_depth <= 0:
            continue
        rho = half_depth ** 2 / half_width
        allowed = (HIP_SIDE_ARC * H) ** 2 / (2 * rho)
        inside = half_width - sign * (float(p[0]) - mid)
        if inside > allowed:
            out.append(QAWarning(
                "hip_off_side", f"{name} is {inside * 1000:.0f} mm inside the outermost point "
                                f"of the hips at its height: it marks the outside of the "
                                f"pelvis (allowed {allowed * 1000:.0f} mm, an arc of "
                                f"{HIP_SIDE_ARC * H * 1000:.0f} mm): check {name}", (name,)))
    return out


def _check_tips(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    """head_top and fingertip landmarks short of their part's end (HEAD_TOP_ARC,
    FINGERTIP_SEGMENT)."""
    H = mesh.stature
    V = rig.vertices[mesh.kept_index]
    region = np.asarray(rig.skin.region)[mesh.kept_index]
    lm = rig.landmarks
    out = []
    head = V[region == JOINT_INDEX["head"]]
    if "head_top" in lm and len(head) >= 8 and np.ptp(head[:, 0]) > 0:
        rho = 0.5 * float(np.ptp(head[:, 0]))
        allowed = (HEAD_TOP_ARC * H) ** 2 / (2 * rho)
        below = float(head[:, 1].max() - lm["head_top"].position[1])
        if below > allowed:
            out.append(QAWarning(
                "tip_off_end", f"head_top is {below * 1000:.0f} mm below the top of the head: "
                               f"it marks the top of the skull (allowed {allowed * 1000:.0f} "
                               f"mm, an arc of {HEAD_TOP_ARC * H * 1000:.0f} mm): check "
                               f"head_top", ("head_top",)))
    for side in ("left", "right"):
        name = f"{side}_fingertip"
        hand = V[region == JOINT_INDEX[f"{side}_hand"]]
        if name not in lm or len(hand) < 8:
            continue
        wrist = rig.joints[JOINT_INDEX[f"{side}_hand"]]
        reach = float(np.linalg.norm(hand - wrist, axis=1).max())
        short = reach - float(np.linalg.norm(np.asarray(lm[name].position) - wrist))
        allowed = FINGERTIP_SEGMENT * H + TIP_PLAY
        if short > allowed:
            out.append(QAWarning(
                "tip_off_end", f"{name} is {short * 1000:.0f} mm nearer the wrist joint than "
                               f"the hand's farthest point: it marks the hand's end (allowed "
                               f"{allowed * 1000:.0f} mm): check {name}", (name,)))
    return out


def _check_joint_levels(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    J = rig.joints
    tolerance = LANDMARK_LEVEL_TOLERANCE * mesh.stature
    out = []
    for side in ("left", "right"):
        for part, mark in LANDMARK_LEVEL.items():
            name = f"{side}_{mark}"
            if name not in rig.landmarks:
                continue
            i = JOINT_INDEX[f"{side}_{part}"]
            axis = np.array([0.0, 1.0, 0.0]) if part == "thigh" else _limb_axis(rig, i)
            off = float((J[i] - rig.landmarks[name].position) @ axis)
            if abs(off) > tolerance:
                if part == "thigh":
                    where = "above" if off > 0 else "below"
                else:                                  # the axis points down the limb
                    where = "down the limb from" if off > 0 else "up the limb from"
                out.append(QAWarning(
                    "joint_off_landmark", f"{side}_{part} joint is {abs(off) * 1000:.0f} mm "
                                          f"{where} the level of {name} (anatomy: within "
                                          f"{tolerance * 1000:.0f} mm): check "
                                          f"{name}", (name,)))
    return out


def _limb_axis(rig: Rig, i: int) -> np.ndarray:
    """(3,) unit direction of the limb at joint ``i``: the mean of the bone into it and the
    bone out of it (the foot's bone points forwards, so the ankle uses the shank)."""
    J = rig.joints
    axis = _unit(J[i] - J[rig.parents[i]])
    if not rig.joint_names[i].endswith("_foot"):
        axis = _unit(axis + _unit(rig.tails[i] - J[i]))
    return axis


def _check_joint_axes(rig: Rig, mesh: _MeshProducts, *, skip: set[str] = frozenset()
                      ) -> list[QAWarning]:
    """Hinge joints off their limb's axis; ``skip`` names joints already found outside."""
    H = mesh.stature
    V = rig.vertices
    region = np.asarray(rig.skin.region)
    names = [f"{s}_{p}" for s in ("left", "right") for p in AXIS_JOINTS]
    idx = [JOINT_INDEX[n] for n in names]
    near = mesh.sparse_tree.query_ball_point(rig.joints[idx], r=AXIS_REACH * H)
    out = []
    for joint, i, cand in zip(names, idx, near):
        if joint in skip:
            continue
        side, part = joint.split("_", 1)
        vi = mesh.sparse_index[np.asarray(cand, dtype=np.int64)]
        allowed = [JOINT_INDEX[f"{side}_{r}"] for r in LIMB_CHAIN_REGIONS[part]]
        axis = _limb_axis(rig, i)
        rel = V[vi] - rig.joints[i]
        keep = (np.abs(rel @ axis) < AXIS_SLAB * H) & np.isin(region[vi], allowed)
        if keep.sum() < 8:
            continue                                   # no section to measure: say nothing
        e1 = _unit(np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0, 0]))
        e2 = np.cross(axis, e1)
        flat = rel[keep] @ np.stack([e1, e2], axis=1)  # (k, 2), the joint at the origin
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = 0.25 * float((hi - lo).sum())
        off = float(np.linalg.norm(centre))
        limit = AXIS_OFFSET * radius + AXIS_PLAY
        if off > limit:
            marks = JOINT_MARKS[joint]
            out.append(QAWarning(
                "joint_off_axis", f"{joint} joint is {off * 1000:.0f} mm from the centre of its "
                                  f"limb's section (radius {radius * 1000:.0f} mm; a hinge "
                                  f"allows {limit * 1000:.0f} mm): check {', '.join(marks)}",
                marks))
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _check_inside(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    w = np.abs(_winding_numbers(mesh, rig.joints))
    out = []
    for i in np.flatnonzero(w < INSIDE_WINDING):
        joint = rig.joint_names[i]
        names = JOINT_MARKS[joint]
        out.append(QAWarning(
            "joint_outside", f"{joint} joint is outside the body (winding number {w[i]:.2f}): "
                             f"check {', '.join(names)}", names))
    return out


#: region group -> side ("" for the midline) -> the bone regions it sums
_REGION_GROUPS: dict[str, dict[str, tuple[int, ...]]] = {
    "head": {"": (JOINT_INDEX["head"], JOINT_INDEX["neck"])},
    "trunk": {"": tuple(JOINT_INDEX[n] for n in ("hips", "lowertrunk", "uppertrunk", "left_shoulder",
                                         "right_shoulder"))},
    **{part: {s: (JOINT_INDEX[f"{s}_{part}"],) for s in ("left", "right")}
       for part in ("upperarm", "lowerarm", "hand", "thigh", "calf", "foot")},
}


_REGION_MARKS: dict[str, tuple[str, ...]] = {
    "head": ("head_top", "neck"), "trunk": ("neck", "chest", "waist", "crotch"),
    "upperarm": ("acromion", "armpit", "elbow"), "lowerarm": ("elbow", "wrist"),
    "hand": ("wrist", "fingertip"), "thigh": ("hip", "knee"), "calf": ("knee", "ankle"),
    "foot": ("ankle", "toe"),
}


def _check_regions(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    region = np.asarray(rig.skin.region)
    ok = region >= 0
    area = np.bincount(region[ok], weights=mesh.vertex_area[ok], minlength=len(JOINT_NAMES))
    total = float(area.sum())
    out = []
    if total <= 0:
        return [QAWarning("region_size", "no vertex belongs to any region", ())]
    for group, sides in _REGION_GROUPS.items():
        mean = SURFACE_SHARE[group]
        lo, hi = mean * SURFACE_BAND[0], mean * SURFACE_BAND[1]
        if group == "head":
            hi = max(hi, HEAD_SHARE_MAX)
        for side, ids in sides.items():
            share = 100.0 * float(area[list(ids)].sum()) / total
            if lo <= share <= hi:
                continue
            marks = _REGION_MARKS[group]
            names = tuple(f"{side}_{m}" for m in marks) if side else marks
            what = f"{side} {group}" if side else group
            out.append(QAWarning(
                "region_size", f"{what} region holds {share:.1f} % of the body surface, outside "
                               f"the human range {lo:.1f}-{hi:.1f} %: check {', '.join(names)}",
                names))
    return out


def _check_limb_chains(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    joints = [f"{s}_{p}" for s in ("left", "right") for p in LIMB_CHAIN_REGIONS]
    P = rig.joints[[JOINT_INDEX[j] for j in joints]]
    k = min(LIMB_CHAIN_NEIGHBOURS, len(mesh.kept_index))
    _, nn = mesh.tree.query(P, k=k)
    labels = np.asarray(rig.skin.region)[mesh.kept_index[np.asarray(nn).reshape(len(P), k)]]
    out = []
    for row, joint in enumerate(joints):
        side, part = joint.split("_", 1)
        allowed = [JOINT_INDEX[f"{side}_{r}"] for r in LIMB_CHAIN_REGIONS[part]]
        allowed += [JOINT_INDEX[r] for r in LIMB_ROOT_REGIONS.get(part, ())]
        neutral = [JOINT_INDEX[f"{sd}_{r}"] for sd in ("left", "right") for r in _OTHER_PAIR[_LIMB[part]]]
        votes = labels[row][~np.isin(labels[row], neutral)]
        if votes.size == 0 or float(np.isin(votes, allowed).mean()) >= LIMB_CHAIN_SHARE:
            continue
        where = np.bincount(votes[votes >= 0], minlength=len(JOINT_NAMES))
        other = JOINT_NAMES[int(np.argmax(where))] if where.any() else "no region"
        names = JOINT_MARKS[joint]
        out.append(QAWarning(
            "limb_chain", f"{joint} joint is not on its limb: its nearest surface is "
                          f"{other}, not the {side} {_LIMB[part]}: check {', '.join(names)}",
            names))
    return out


def arm_bends(rig: Rig) -> dict[str, tuple[float, float, float]]:
    """Where each arm bends.

    The arm is its upper-arm and forearm regions' vertices (``rig.skin.region``; at most
    about BEND_VERTICES of them) within BEND_REACH of its bones.  Its centre line (the
    middle of each section across the chord, every BEND_STEP along it) is fitted by two
    straight lines that meet at a knot (least squares, the knot tried every BEND_STEP / 5
    in BEND_SEARCH); the bend is the best knot, the angle the one between the two lines.

    Parameters
    ----------
    rig : Rig
        A complete rig.

    Returns
    -------
    dict of str to (float, float, float)
        Side -> (bend u, elbow joint u, bend angle in radians), u the fraction of the
        shoulder-to-wrist chord from the shoulder joint.  A side with under 5 vertices in
        some section is left out.
    """
    mesh = _mesh_products(rig)
    region = np.asarray(rig.skin.region)
    J = rig.joints
    edges = np.arange(0.1, 0.9 + 1e-9, BEND_STEP)
    centres = 0.5 * (edges[:-1] + edges[1:])
    knots = np.arange(BEND_SEARCH[0], BEND_SEARCH[1] + 1e-9, BEND_STEP / 5)
    out = {}
    for side in ("left", "right"):
        shoulder, elbow, wrist = (J[JOINT_INDEX[f"{side}_{j}"]] for j in ("upperarm", "lowerarm", "hand"))
        chord = wrist - shoulder
        length = float(np.linalg.norm(chord))
        if length < 1e-6:
            continue
        axis = chord / length
        arm = np.flatnonzero((region == JOINT_INDEX[f"{side}_upperarm"])
                             | (region == JOINT_INDEX[f"{side}_lowerarm"]))
        P = rig.vertices[arm[::max(1, len(arm) // BEND_VERTICES)]]
        P = P[_segment_distance(P, shoulder, elbow, wrist) < BEND_REACH * mesh.stature]
        rel = P - shoulder
        u = rel @ axis / length
        e1 = _unit(np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0, 0]))
        flat = rel @ np.stack([e1, np.cross(axis, e1)], axis=1) / length   # (k, 2) across
        b = np.floor((u - edges[0]) / BEND_STEP).astype(np.int64)
        inside = (b >= 0) & (b < len(centres))
        b, flat = b[inside], flat[inside]
        counts = np.bincount(b, minlength=len(centres))
        if counts.min() < 5:
            continue
        order = np.argsort(b, kind="stable")
        start = np.r_[0, np.cumsum(counts)[:-1]]
        f = flat[order]
        mid = 0.5 * (np.minimum.reduceat(f, start, axis=0) + np.maximum.reduceat(f, start, axis=0))
        # mid(u) ~ a + b u + c max(0, u - knot), a, b, c in the plane across the chord
        design = np.stack([np.ones((len(knots), len(centres))),
                           np.broadcast_to(centres, (len(knots), len(centres))),
                           np.maximum(0.0, centres[None, :] - knots[:, None])], axis=2)
        coef = np.linalg.solve(np.einsum("kni,knj->kij", design, design),
                               np.einsum("kni,nj->kij", design, mid))      # (knots, 3, 2)
        residual = ((design @ coef - mid[None]) ** 2).sum(axis=(1, 2))
        k = int(np.argmin(residual))
        s1, s2 = np.r_[1.0, coef[k, 1]], np.r_[1.0, coef[k, 1] + coef[k, 2]]
        angle = float(np.arccos(np.clip(s1 @ s2 / (np.linalg.norm(s1) * np.linalg.norm(s2)),
                                        -1.0, 1.0)))
        out[side] = (float(knots[k]), float((elbow - shoulder) @ axis / length), angle)
    return out


def _segment_distance(points: NDArray[np.float64], *chain: NDArray[np.float64]
                      ) -> NDArray[np.float64]:
    """(k,) distance of each of ``points`` (k, 3) from the polyline through ``chain``."""
    best = np.full(len(points), np.inf)
    for a, b in zip(chain[:-1], chain[1:]):
        d = b - a
        t = np.clip((points - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - a - t[:, None] * d, axis=1))
    return best


def landmark_evidence(rig: Rig) -> dict[str, NDArray[np.float64]]:
    """The evidence about each detected landmark that its calibrated confidence weighs.

    Only landmarks with ``source == "auto"`` that place a joint (LANDMARK_JOINT).

    Parameters
    ----------
    rig : Rig
        A complete rig.

    Returns
    -------
    dict of str to (len(EVIDENCE),) float64
        Name -> its evidence, in EVIDENCE order:

        - ``bias``: 1;
        - ``detector_logit``: the log-odds of detection's own confidence (its method, the
          notch's contrast, its cues' agreement with each other and between left and right),
          clipped to 0.02-0.98;
        - ``proportion_z``: how far the body segment the landmark's height is a share of (leg:
          floor to crotch; trunk: crotch to armpits; head: armpits to vertex) is from the
          population's share of the stature, in sds (SEGMENT_SHARE), capped at 6; 0 for the
          elbows and wrists, which detection finds along the arm, not at a share;
        - ``bend_offset`` (elbows only, else 0): how far along the arm the elbow joint is from
          where the arm bends (arm_bends), in BEND_UNIT of the arm's chord, capped at BEND_CAP;
          0 for an arm too straight to show its bend;
        - ``chest_profile`` (the chest only, else 0): how far the chest landmark is above
          the most forward point of the trunk's upper midline profile (chest_profile);
        - ``waist_level`` (the waist only, else 0): how far the waist (lowertrunk) joint is
          from WAIST_SHARE of the crotch -> head_top landmarks' heights, in WAIST_UNIT of the
          stature, capped at WAIST_CAP; 0 without those landmarks.
    """
    mesh = _mesh_products(rig)
    H, floor = mesh.stature, mesh.floor
    lm = rig.landmarks
    y = {n: float(l.position[1]) for n, l in lm.items()}
    pits = [y[n] for n in ("left_armpit", "right_armpit") if n in y]
    shares: dict[str, float] = {}
    if "crotch" in y:
        shares["leg"] = (y["crotch"] - floor) / H
        if pits:
            shares["trunk"] = (float(np.mean(pits)) - y["crotch"]) / H
    if pits:
        shares["head"] = (floor + H - float(np.mean(pits))) / H
    elbows = any(l.source == "auto" for n, l in lm.items() if n.endswith("_elbow"))
    bends = arm_bends(rig) if elbows else {}
    out = {}
    for name, l in lm.items():
        if l.source != "auto" or name not in LANDMARK_JOINT:
            continue
        side, _, base = name.partition("_")
        if side not in ("left", "right"):
            base = name
        c = float(np.clip(l.confidence, 0.02, 0.98))
        seg = _SEGMENT_OF.get(base)
        z = 0.0
        if seg in shares:
            mean, sd = SEGMENT_SHARE[seg]
            z = min(abs(shares[seg] - mean) / sd, 6.0)
        bend = 0.0
        if base == "elbow" and side in bends:
            knot, joint, angle = bends[side]
            if angle >= BEND_MIN_ANGLE:
                bend = min(abs(joint - knot) / BEND_UNIT, BEND_CAP)
        chest = chest_profile(rig) if base == "chest" else 0.0
        waist = 0.0
        if base == "waist" and "crotch" in y and "head_top" in y:
            level = y["crotch"] + WAIST_SHARE * (y["head_top"] - y["crotch"])
            off = abs(float(rig.joints[JOINT_INDEX["lowertrunk"], 1]) - level)
            waist = min(off / (WAIST_UNIT * H), WAIST_CAP)
        out[name] = np.array([1.0, np.log(c / (1 - c)), z, bend, chest, waist])
    return out


def chest_profile(rig: Rig) -> float:
    """How far the chest landmark sits above the chest's most forward point.

    The trunk's midline profile (``rig.skin.region`` hips, lowertrunk and uppertrunk; the
    kept vertices within CHEST_MIDLINE x the stature of its median left-right position):
    the most forward depth in each bin of CHEST_BIN x the stature, front being the side the
    chest landmark is on, over the upper CHEST_UPPER of crotch -> the armpits' mean height.

    Parameters
    ----------
    rig : Rig
        A complete rig with chest, crotch and both armpit landmarks.

    Returns
    -------
    float
        The chest landmark's height above the profile's highest-reaching maximum, in
        CHEST_UNIT x the stature, clipped to 0-CHEST_CAP; 0 when a landmark or the profile
        is missing.
    """
    lm = rig.landmarks
    need = ("chest", "crotch", "left_armpit", "right_armpit")
    if any(n not in lm for n in need):
        return 0.0
    mesh = _mesh_products(rig)
    H = mesh.stature
    region = np.asarray(rig.skin.region)
    trunk = np.isin(region, [JOINT_INDEX[n] for n in ("hips", "lowertrunk", "uppertrunk")])
    trunk &= np.asarray(rig.kept, bool)
    P = rig.vertices[trunk]
    if len(P) == 0:
        return 0.0
    P = P[np.abs(P[:, 0] - np.median(P[:, 0])) < CHEST_MIDLINE * H]
    chest = lm["chest"].position
    crotch = float(lm["crotch"].position[1])
    pits = 0.5 * float(lm["left_armpit"].position[1] + lm["right_armpit"].position[1])
    lo = crotch + (1.0 - CHEST_UPPER) * (pits - crotch)
    P = P[(P[:, 1] >= lo) & (P[:, 1] < pits)]
    if len(P) == 0 or pits <= lo:
        return 0.0
    centre = float(np.median(P[:, 2]))
    front = np.sign(chest[2] - centre) or 1.0
    b = np.floor((P[:, 1] - lo) / (CHEST_BIN * H)).astype(np.int64)
    depth = np.full(int(b.max()) + 1, -np.inf)
    np.maximum.at(depth, b, front * (P[:, 2] - centre))
    top = lo + (int(np.argmax(depth)) + 0.5) * CHEST_BIN * H
    return float(np.clip((chest[1] - top) / (CHEST_UNIT * H), 0.0, CHEST_CAP))


def error_probabilities(rig: Rig) -> dict[str, float]:
    """The calibrated probability that each detected landmark's joint is off.

    Parameters
    ----------
    rig : Rig
        A complete rig.

    Returns
    -------
    dict of str to float
        P(the landmark's joint is more than 30 mm off | its evidence) for each detected
        landmark that places a joint (landmark_evidence, CONFIDENCE_COEFFICIENTS).
    """
    shared = np.asarray(CONFIDENCE_COEFFICIENTS["shared"])
    out = {}
    for name, x in landmark_evidence(rig).items():
        side, _, base = name.partition("_")
        kind = base if side in ("left", "right") else name
        bias, slope = CONFIDENCE_COEFFICIENTS[kind]
        z = float(x @ shared) + bias + slope * float(x[1])
        out[name] = float(1.0 / (1.0 + np.exp(-z)))
    return out


def doubted_landmarks(warnings: Iterable[QAWarning]) -> frozenset[str]:
    """The detected landmarks the QA warns about, which the window draws red.

    Parameters
    ----------
    warnings : iterable of QAWarning
        A rig's warnings.

    Returns
    -------
    frozenset of str
        The landmarks named by its calibrated-confidence warnings (code
        ``low_confidence``) and by those of an arm proposed unseen (``arm_proposed``).
    """
    return frozenset(n for w in warnings if w.code in ("low_confidence", "arm_proposed")
                     for n in w.landmarks)


def _check_confidence(rig: Rig) -> list[QAWarning]:
    p = error_probabilities(rig)
    out = []
    for name in sorted(p):
        if p[name] > ERROR_PROBABILITY:
            joint = LANDMARK_JOINT[name]
            out.append(QAWarning(
                "low_confidence", f"{name} is likely misplaced: P({joint} joint more than "
                                  f"30 mm off) = {p[name]:.2f} (warned above "
                                  f"{ERROR_PROBABILITY:.2f}) from the evidence (detection's "
                                  f"score {rig.landmarks[name].confidence:.2f}): check it",
                (name,)))
    return out


def _check_open_hands(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    """Hands whose far half holds an opening wider than HAND_OPENING x the stature
    (:func:`scanrig.rigging.boundary.hand_cut_across`, the rule detection applies to the
    hand it finds: where it holds, detection traces the forearm again from above the wrist
    and lowers the wrist's confidence; the warning names the wrist and the fingertip, which
    stays on the cut, either way)."""
    H = mesh.stature
    region = np.asarray(rig.skin.region)
    kept = np.asarray(rig.kept, dtype=bool)
    loops = mesh.openings
    out = []
    for side in ("left", "right"):
        i = JOINT_INDEX[f"{side}_hand"]
        hand = (region == i) & kept
        if np.count_nonzero(hand) < 8:
            continue
        span = hand_cut_across(rig.vertices, rig.faces, hand, rig.joints[i], H, loops=loops)
        if span is not None:
            out.append(QAWarning(
                "hand_cropped", f"the {side} hand ends in an opening {span * 1000:.0f} mm "
                                f"wide (wider than {HAND_OPENING * H * 1000:.0f} mm, 0.7 of "
                                f"a palm): the scan cut it across, so the wrist and the "
                                f"fingertip may be off: check {side}_wrist, "
                                f"{side}_fingertip",
                (f"{side}_wrist", f"{side}_fingertip")))
    return out


#: an opening whose rim goes right round a limb (a band the scanner lost round it: a seam
#: between two sensors' fields) this close to an elbow joint along the limb (x the
#: stature; 2 cm at 1.7 m) has the joint on the band's edge: detection reads an elbow at
#: the bend of the arm's section centres, and the sections the band cuts bend them there.
#: Measured (scripts/eval_seam_bands.py, a horizontal band 0.01 H high at 0.65 H; and
#: make_stress.py's band_gap 0.02 H wide 0.3 along the left forearm): the elbow joints 37-69
#: mm off lay 0-13 mm from the rim, those 2-24 mm off 32-44 mm from it.  Chosen between
#: the two, not fitted
CUT_REACH = 0.012
#: ... and whose rim stays within this distance of the limb's axis (x the stature; 10 cm
#: at 1.7 m, more than a heavy arm's radius at the elbow): an opening of the limb itself,
#: not of the trunk beside it
CUT_RADIUS = 0.06
#: the joints checked: joint -> (the joint above it, the joint below it, the landmark that
#: places it).  The elbows only: detection reads an elbow at the bend of the arm's
#: cross-sections' centres, and the sections a band cuts bend them; a knee is read at a
#: share of the stature, which a band does not move (horizontal bands 0.01 H wide at 0.25
#: and 0.35 H on the 20 shared scans left every knee joint under 25 mm)
_CUT_JOINTS: dict[str, tuple[str, str, str]] = {
    f"{s}_lowerarm": (f"{s}_upperarm", f"{s}_hand", f"{s}_elbow") for s in ("left", "right")}


def cut_rims(vertices: ArrayLike, loops: tuple, joint: ArrayLike, axis: ArrayLike,
             reach: float, radius: float) -> float | None:
    """The distance along a limb from ``joint`` to the nearest rim right round the limb.

    A rim right round it is an opening's loop that goes round ``axis`` (a band the scanner
    lost round the limb); only those within ``reach`` of ``joint`` count.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh's vertices.
    loops : tuple
        :func:`scanrig.rigging.boundary.boundary_loops` of the mesh: open edges, each edge's
        loop, the loops' lengths.
    joint : (3,) float64
        A point on the limb's axis.
    axis : (3,) float64
        The limb's direction there.
    reach : float
        The farthest the rim's middle may lie from ``joint`` along ``axis``.
    radius : float
        The farthest any point of the rim may lie from the axis.

    Returns
    -------
    float or None
        The distance along the axis (m) to the nearest such rim's middle; None when no
        rim is within ``reach`` or goes right round the axis (no angle between two
        neighbouring rim points, seen from the axis, as wide as a quarter turn).
    """
    E, loop, _ = loops
    if len(E) == 0:
        return None
    V = np.asarray(vertices, dtype=np.float64)
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    d = V[E[:, 0]] - np.asarray(joint, dtype=np.float64)
    t = d @ a
    perp = d - np.outer(t, a)
    rho = np.linalg.norm(perp, axis=1)
    near = (np.abs(t) < reach + radius) & (rho < radius)
    best = None
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(a, u)
    for k in np.unique(loop[near]):
        mine = loop == k
        if not np.all(near[mine]) or np.count_nonzero(mine) < 8:
            continue                    # part of the rim strays off the limb
        mid = float(np.mean(t[mine]))
        if abs(mid) > reach:
            continue
        if not goes_round(np.stack([perp[mine] @ u, perp[mine] @ w], axis=1), 0.5 * np.pi):
            continue                    # not right round the limb: a hole in its side
        if best is None or abs(mid) < best:
            best = abs(mid)
    return best


def _check_cut_limbs(rig: Rig, mesh: _MeshProducts) -> list[QAWarning]:
    """Detected elbows within CUT_REACH of an opening whose rim goes right round their arm
    (:func:`cut_rims`): the warning names the elbow landmark.  An elbow the operator placed
    is theirs: it was not read on the band's cut sections."""
    if mesh.openings is None:
        return []
    H = mesh.stature
    out = []
    for joint, (above, below, landmark) in _CUT_JOINTS.items():
        lm = rig.landmarks.get(landmark)
        if lm is None or lm.source != "auto":
            continue
        j = rig.joints[JOINT_INDEX[joint]]
        axis = rig.joints[JOINT_INDEX[below]] - rig.joints[JOINT_INDEX[above]]
        if not np.linalg.norm(axis) > 0:
            continue
        far = cut_rims(rig.vertices, mesh.openings, j, axis, CUT_REACH * H, CUT_RADIUS * H)
        if far is not None:
            side = joint.split("_", 1)[0]
            out.append(QAWarning(
                "limb_cut", f"the scan lost a band right round the {side} arm "
                            f"{far * 1000:.0f} mm from the elbow joint (a seam between two "
                            f"sensors' fields): the elbow is read where the surface is "
                            f"missing, so it may be off: check {landmark}", (landmark,)))
    return out
