"""Vertex blending weights (the paper's section 7), continuous over the whole body.

The paper blends a two-link joint across a deformable band at each end of a bone: from 1.0
inside the bone to 0.5 at the joint, the rest going to the neighbouring bone, so the two
sides meet at 0.5/0.5 on the joint's plane.  Its multi-link joints (pelvis, chest, clavicles)
take inverse-square distance to the two nearest bones, and that, the shoulder planes and the
3/5 planes leave hard seams: a vertex's weights jump when the second-nearest bone changes or
when it crosses into a region whose formula differs.

Here every region boundary is a blend.  Each separating plane is a *switch*
``s(x) in [0, 1]``: 0.5 on the plane, ramping linearly to 1 over ``band`` times the child
bone's length on the distal side and to 0 over ``band`` times the parent bone's length on the
proximal side (each kind of plane has its own band: the constants below).  Along a
straight two-link joint ``s`` is the paper's ramp in ``u`` (signed distance to the plane =
u times the bone length); on a bent joint it follows the plane, so both sides of the plane
compute the same weight there.  The body is then split by these
switches as a tree:

- the trunk hands mass to five limbs, each with one attachment switch: the legs (hip
  bisector, times a blend across the midline plane so the two thighs meet at 0.5/0.5
  between the legs), the arms (beyond the 3/5 plane near the clavicle's bone, *or* beyond
  the shoulder plane near the upper arm's bone, *or* far enough down the upper arm), and
  the neck (its bisector, near the neck's bone).  The "near" gates keep an infinite plane
  from reaching where it does not belong (the 3/5 plane tilts up to the back of the head,
  the shoulder plane runs down the side of the waist, the neck's plane crosses a T-posed
  arm).  Where attachments overlap (the top of the shoulder claimed by neck and arm) they
  share the mass in proportion;
- what the limbs leave is the trunk's, split between hips, lower and upper trunk by the
  two trunk bisectors;
- inside a limb each bone passes on to its child through the child's switch (clavicle ->
  upper arm through the shoulder plane, upper arm -> forearm through the elbow's, ...).

Weights are therefore products of switches, non-negative, summing to 1, and continuous in
position wherever the switches used on both sides of a boundary are the same.  The region
only decides which switches a vertex evaluates: a plane is infinite, and the hand hanging by
the thigh is beyond the hip plane, so each switch is evaluated only in the regions around it
(:data:`EVALUATED`); elsewhere it is fixed to 1 for regions inside its subtree and 0 outside.
The sets are wide enough that every pair of regions that meet on a body (also where they meet
off a plane, e.g. lower trunk against the upper arm under the armpit, or the neck against
the clavicle) evaluates the same switches at their border.  A vertex's weights thus depend on
its own position and region and on the skeleton and planes only, so a subset of vertices
gives exactly the weights the full computation gives them (see :func:`regions_affected_by`
for which regions an edit must recompute).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from scanrig.arrays import csr_rows
from scanrig.rig import Plane
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT

N_INFLUENCES = 4
#: default band: fraction of a bone's length over which a switch ramps on that bone's side.
#: The paper uses 0.2 (1.0 -> 0.5 over 20 % of the bone).  Scanner meshes have triangles of
#: 12-35 mm on the limbs and trunk, so a ramp must be wide to keep each edge's jump small,
#: and the wider it is the more LBS shrinks the limb in motion: on the sample over the CMU
#: walk, 0.4 gives p99.9 jumps of 0.11-0.14 and forearms shrinking by 12-23 %, 0.2 gives
#: 0.14-0.18 and 6-11 %; 0.3 is between (scripts/weight_continuity.py, docs/measurements.md,
#: "Continuous weights").
DEFAULT_BAND = 0.3
#: the same at the knees and elbows: the paper's 0.2.  The hinges bend the most in a walk,
#: and there a ramp of 0.3 shrinks the calf by 11.5 % instead of 8 % for a 99.9th-percentile
#: jump of 0.122 instead of 0.131 (adult_male; the other scans do not change)
HINGE_BAND = 0.2
#: at the wrists and ankles: END_BAND[0] of the forearm's (calf's) length on its side, and
#: END_BAND[1] of the hand's (foot's) on the other.  The hand turns about the forearm in a
#: walk, and a ramp far up the forearm lets LBS wring it: the sample's right forearm shrinks
#: 12.7 % with 0.3 / 0.3 and 9.9 % with 0.12 / 0.35, at the same seams
END_BAND = (0.12, 0.35)
#: the same for the trunk's, the neck's, the 3/5 and the clavicle side of the shoulder
#: planes: trunk bones are short for the trunk's coarse triangles, so their ramps overlap
#: (0.4: 99.9th-percentile jumps of 0.124 / 0.137 on adult_male / adult_female, 0.6: 0.110 /
#: 0.127; 0.7 and more lets the 3/5 plane reach the T-pose's chest)
TRUNK_BAND = 0.6
#: half-width of the blend across the midline between the thighs, as a fraction of the
#: distance between the two hip joints: the thighs meet at 0.5/0.5 on the midline.  Where
#: thighs touch (heavy_female_thighs_touch) the mesh joins them and a narrow blend is a seam;
#: a wide one drags each inner thigh with the other leg: 0.25 gives 0.005 % hard edges there
#: and thighs shrinking 13 % in the walk (sample), 0.12 0.025 % and 6.5-9 %, 0.15 0.009 % and
#: 7.5-9 % (scripts/weight_continuity.py).  Now only for legs that no mesh edge joins:
#: where edges join them the half-width comes from those edges' lengths (:func:`leg_contact`)
MIDLINE_BAND = 0.15
#: side -> the regions whose midline blend fades out below the legs' contact
#: (:func:`leg_contact`): each leg's thigh and calf (the feet take the legs' switches
#: fixed)
LEG_REGIONS: dict[str, tuple[str, str]] = {s: (f"{s}_thigh", f"{s}_calf") for s in ("left", "right")}
#: the trunk's regions whose edges to an arm's regions make the arm's contact
#: (:func:`arm_contact`)
ARM_TRUNK = ("hips", "lowertrunk", "uppertrunk")
#: the arm's attachment is whole from u = ARM_ALONG[1] along the upper arm on, whatever
#: side of the shoulder plane, ramping from ARM_ALONG[0] (negative: above the shoulder
#: joint): the later the ramp, the more of the inner upper arm stays partly on the trunk and
#: the more the walk shrinks it; the narrower, the steeper the side of the chest's weights.
#: Chosen by ``scripts/weight_continuity.py --fit-arm-along`` on adult_male and adult_female
#: (the least upper-arm volume change in the walk at no worse a 99.9th-percentile jump):
#: there (-0.2, 0.4) instead of (0.1, 0.3) gives p99.9 0.135 / 0.135 instead of 0.143 /
#: 0.145 and upper arms 10.7-15.2 % / 7.6-18.1 % instead of 12.9-15.7 % / 8.1-18.2 %; on
#: the scans left out, heavy_female_thighs_touch p99.9 0.179 (was 0.180), upper arms
#: 10.2-26.5 % (11.3-27.3 %), tall_muscular_tpose p99.9 0.129 (0.124), upper arms
#: 14.7-15.8 % (19.6-19.7 %)
ARM_ALONG = (-0.2, 0.4)
#: outside the upper arm's region the arm's attachment holds within ARM_RADIUS[0] upper-arm
#: lengths of its bone and fades out by ARM_RADIUS[1]: the upper arm's radius is 0.2-0.3
#: of its length on the reference scans (heavy bodies the most, whose trunk touches the arm
#: there and must follow it), the side of the waist of a body whose arms hang free 0.6-0.7;
#: and only as far down the upper arm as the mesh joins the arm to the trunk
#: (:func:`arm_contact`), or the trunk's side beside a hanging arm follows it to the elbow;
#: past ARM_ALONG[1] a trunk vertex holds it only near the edges that join them
ARM_RADIUS = (0.3, 0.75)
#: the same for the clavicle (through the 3/5 plane), in clavicle lengths: the top of the
#: shoulder lies within 0.5 of the bone, the side of the chest below the armpit beyond 1
CLAVICLE_RADIUS = (0.5, 1.0)
#: the neck's switch holds within NECK_RADIUS[0] half shoulder widths of the neck's bone
#: (the neck's radius is 0.3-0.35 of it) and fades out by NECK_RADIUS[1] (past the
#: shoulder joints, so a T-posed arm never follows the neck)
NECK_RADIUS = (0.4, 1.2)
#: the switches are ramps in space, and scanner meshes are coarse where the ramps are (edges
#: of 10-30 mm on the limbs and trunk, 2-5 mm on hands, feet and face), so on the longest
#: edges a ramp still steps by 0.13-0.18 (99.9th percentile).  :func:`limit_jumps` takes
#: every edge whose jump exceeds SEAM_JUMP down towards SEAM_TARGET, spreading the excess
#: onto its neighbours, for SEAM_STEPS Jacobi steps, each moving SEAM_RELAX / 2 of the way
#: (shared between a vertex's steep edges; below 2 every update is a convex combination of
#: the vertex's and its neighbours' weights, so they stay non-negative and sum to 1).  Only
#: the steep edges' ramps widen, by a few edges each: the walk's limb volumes change by at
#: most 2 points (docs/measurements.md, "Continuous weights").  The steps bound how far an
#: edit reaches: it recomputes the weights within SEAM_STEPS edges of the vertices it changed.
#: Chosen by ``scripts/weight_continuity.py --fit-seams`` on adult_male and adult_female (the lowest
#: worst 99.9th-percentile jump of eight candidates: 0.085 / 0.085, from 0.135 / 0.135);
#: left out, heavy_female_thighs_touch 0.101 (from 0.179) and tall_muscular_tpose 0.084
#: (from 0.129); 16 steps instead of 32 leave 0.10-0.12.  SEAM_STEPS is a budget, not a
#: fit: the limit stops moving a region once its edges are within SEAM_JUMP, and on the
#: fit scans it has by 32 steps (64 give the same figures).  heavy_female_thighs_touch,
#: whose touching thighs and arms join the mesh, had not: 0.102 at 32 steps, 0.086 at 64,
#: 0.085 at 128 (``scripts/weight_continuity.py --steps``), so the budget is 64 and that
#: scan no longer tests the step count as a left-out one
SEAM_JUMP = 0.085
SEAM_TARGET = 0.075
SEAM_RELAX = 1.8
SEAM_STEPS = 64

_SIDES = ("left", "right")
_UPPER = ("lowertrunk", "uppertrunk", "neck", "left_shoulder", "right_shoulder",
          "left_upperarm", "right_upperarm")


def _side_regions(side: str, parts: Iterable[str]) -> tuple[str, ...]:
    return tuple(f"{side}_{p}" for p in parts)


def _switch_table() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """switch -> (regions that evaluate it, regions inside its subtree)."""
    t: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    above_waist = ("lowertrunk", "uppertrunk", "neck", "head") + tuple(
        f"{s}_{p}" for s in _SIDES for p in ("shoulder", "upperarm", "lowerarm", "hand"))
    trunk_eval = ("hips",) + _UPPER + ("left_thigh", "right_thigh")
    t["lowertrunk"] = (trunk_eval, above_waist)
    t["uppertrunk"] = (trunk_eval, tuple(r for r in above_waist if r != "lowertrunk"))
    t["neck"] = (_UPPER + ("head",), ("neck", "head"))
    t["head"] = (("neck", "head"), ("head",))
    for s in _SIDES:
        t[f"{s}_leg"] = (("hips", "lowertrunk", "left_thigh", "right_thigh", "left_calf",
                          "right_calf"),
                         _side_regions(s, ("thigh", "calf", "foot")))
        # both legs' regions: where knees or thighs touch, the midline blend gives a vertex
        # of one leg mass in the other's chain
        legs = tuple(f"{x}_{p}" for x in _SIDES for p in ("thigh", "calf", "foot"))
        t[f"{s}_calf"] = (legs, _side_regions(s, ("calf", "foot")))
        t[f"{s}_foot"] = (legs, (f"{s}_foot",))
        arm_eval = ("hips", "lowertrunk", "uppertrunk", "neck", f"{s}_shoulder", f"{s}_upperarm")
        t[f"{s}_girdle"] = (arm_eval, (f"{s}_shoulder",))
        t[f"{s}_upperarm"] = (arm_eval, _side_regions(s, ("upperarm", "lowerarm", "hand")))
        t[f"{s}_lowerarm"] = (_side_regions(s, ("upperarm", "lowerarm", "hand")),
                              _side_regions(s, ("lowerarm", "hand")))
        t[f"{s}_hand"] = (_side_regions(s, ("lowerarm", "hand")), (f"{s}_hand",))
    return t


#: switch -> (regions that evaluate it, regions inside its subtree, where it is fixed to 1)
SWITCHES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = _switch_table()
#: switch -> regions that evaluate it
EVALUATED: dict[str, frozenset[str]] = {k: frozenset(v[0]) for k, v in SWITCHES.items()}


def _switch_bones() -> dict[str, frozenset[str]]:
    """switch -> bones whose joint or tail it reads (through its planes, band lengths and
    gates); a plane moved without its joint counts as that joint's bone."""
    neck = frozenset({"uppertrunk", "neck", "left_upperarm", "right_upperarm"})
    d: dict[str, frozenset[str]] = {
        "lowertrunk": frozenset({"hips", "lowertrunk"}),
        "uppertrunk": frozenset({"lowertrunk", "uppertrunk"}),
        "neck": neck,
        "head": frozenset({"neck", "head"}),
    }
    for s in _SIDES:
        d[f"{s}_leg"] = frozenset({"hips", "uppertrunk", "left_thigh", "right_thigh"})
        d[f"{s}_calf"] = frozenset({f"{s}_thigh", f"{s}_calf"})
        d[f"{s}_foot"] = frozenset({f"{s}_calf", f"{s}_foot"})
        d[f"{s}_girdle"] = neck | {f"{s}_shoulder", f"{s}_upperarm"}
        d[f"{s}_upperarm"] = frozenset({f"{s}_shoulder", f"{s}_upperarm"})
        d[f"{s}_lowerarm"] = frozenset({f"{s}_upperarm", f"{s}_lowerarm"})
        d[f"{s}_hand"] = frozenset({f"{s}_lowerarm", f"{s}_hand"})
    return d


#: switch -> bones it reads (through its planes and band lengths)
SWITCH_BONES: dict[str, frozenset[str]] = _switch_bones()
#: region -> bones its weights read
REGION_BONES: dict[str, frozenset[str]] = {
    r: frozenset({r}).union(*(SWITCH_BONES[k] for k, ev in EVALUATED.items() if r in ev))
    for r in JOINT_NAMES}


def regions_affected_by(moved_bones: set[str] | frozenset[str]) -> set[str]:
    """Regions whose weights must be recomputed when ``moved_bones`` moved.

    moved_bones : names of bones whose joint or tail moved, and of joints whose separating
                  plane changed (a plane change without a joint move, e.g. an armpit edit
                  moving the shoulder plane, counts as that plane's joint moving).
    Returns the region names (a superset of ``moved_bones``).
    """
    moved = set(moved_bones)
    unknown = moved - set(JOINT_NAMES) - {f"{s}_midline" for s in _SIDES}
    if unknown:
        from scanrig.errors import ScanRigError
        raise ScanRigError(f"unknown bones {sorted(unknown)}: expected names from JOINT_NAMES")
    moved |= {f"{s}_thigh" for s in _SIDES if f"{s}_midline" in moved}
    return {r for r, bones in REGION_BONES.items() if bones & moved} | (moved & set(JOINT_NAMES))


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def skeleton_planes(joints: np.ndarray, tails: np.ndarray) -> dict[str, Plane]:
    """Planes from the skeleton alone, for callers that give none: bisectors everywhere
    (also at the shoulder, where the rig's plane needs the armpit and acromion landmarks),
    the 3/5 planes and the midline planes as in :mod:`scanrig.rigging.mapping`."""
    from scanrig.rigging.mapping import midline_plane, plane_for
    out: dict[str, Plane] = {}
    for j in JOINT_NAMES:
        if JOINT_PARENT[j] is None:
            continue
        if j.endswith("_upperarm"):
            p = joints[JOINT_INDEX[j]]
            par = _unit(p - joints[JOINT_INDEX[JOINT_PARENT[j]]])
            n = _unit(par + _unit(tails[JOINT_INDEX[j]] - p))
            out[j] = Plane(j, "bisector", p, n if np.linalg.norm(n) > 1e-6 else par)
        else:
            out[j] = plane_for(j, joints, tails, {})
    for s in _SIDES:
        out[f"{s}_midline"] = midline_plane(s, joints)
    return out


def planes_by_joint(planes: Iterable[Plane]) -> dict[str, Plane]:
    """The ``planes`` argument of :func:`blend_weights` from a Rig's ``planes`` tuple: keyed
    by joint, the midline planes as ``"left_midline"`` / ``"right_midline"``."""
    return {(p.joint.replace("thigh", "midline") if p.kind == "midline" else p.joint): p
            for p in planes}


def _dot(points: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n,) points @ v, written out so that every row's value is the same whatever the rows
    around it (a subset of vertices gets bit-identical weights)."""
    return points[:, 0] * v[0] + points[:, 1] * v[1] + points[:, 2] * v[2]


def _ramp(points: np.ndarray, plane: Plane, h_neg: float, h_pos: float) -> np.ndarray:
    """(n,) switch value: 0.5 on the plane, 1 at ``h_pos`` on its normal's side, 0 at
    ``h_neg`` on the other."""
    d = _dot(points, plane.normal) - float(plane.origin @ plane.normal)
    s = 0.5 + d * np.where(d >= 0, 0.5 / max(h_pos, 1e-6), 0.5 / max(h_neg, 1e-6))
    return np.clip(s, 0.0, 1.0, out=s)


def _near_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray, inner: float,
                  outer: float) -> np.ndarray:
    """(n,) gate: 1 within ``inner`` of the segment a-b, falling linearly to 0 at ``outer``."""
    ab = b - a
    ll = max(float(ab @ ab), 1e-12)
    q = points - a
    along = _dot(q, ab)
    t = np.clip(along / ll, 0.0, 1.0)
    r2 = _dot(q * q, np.ones(3)) - t * (2.0 * along - t * ll)
    r = np.sqrt(np.maximum(r2, 0.0))
    return np.clip((outer - r) / max(outer - inner, 1e-6), 0.0, 1.0)


@dataclass(frozen=True)
class LegContact:
    """Where the mesh joins the legs, as the midline blend needs it (:func:`leg_contact`).

    floor : the lowest height (Y) of an edge joining a leg to the other leg or to the trunk;
            below it the thighs' and calves' midline blend fades out (``-inf``: nowhere)
    half_width : the midline ramp's half-width (m) across the midline plane
    """
    floor: float
    half_width: float


def leg_contact(vertices: np.ndarray, region: np.ndarray, first: np.ndarray,
                second: np.ndarray, joints: np.ndarray) -> LegContact:
    """The legs' contact along the mesh: how low it reaches and how narrow a ramp it allows.

    The midline blend shares a vertex near the midline plane between the two legs, so that
    where the mesh joins the legs (touching thighs, the crotch) no edge between them jumps;
    each inner thigh then moves partly with the other leg, and the walk swells or shrinks the
    thighs by as much as the blend is wide and long.  Two things are measured on the mesh:

    - the **floor**: below the lowest edge joining a leg's thigh or calf region to the other
      leg's, the hips' or the lower trunk's, the legs are apart and need no blend at all;
    - the **half-width**: the switch goes from 0 to 1 over twice the half-width, so an edge of
      length l lying straight across it jumps by l / (2 half-width).  Twice the median length
      of the edges joining the two legs keeps such an edge at or under 0.25 (the hard-seam
      threshold of ../shared/tools/weight_seams.py) where the legs meet; the seam limit
      (:func:`limit_jumps`) spreads the longer ones.  Without such edges the half-width is
      MIDLINE_BAND of the hip joints' distance.

    vertices : (n, 3) float64 internal frame (+Y up)
    region   : (n,) int index into JOINT_NAMES (-1: dropped)
    first, second : (e,) int  the two ends of each mesh edge
    joints   : (19, 3) float64  (the hip joints' distance, for the half-width without contact)
    Returns the LegContact.
    """
    region = np.asarray(region)
    V = np.asarray(vertices, dtype=np.float64)
    a, b = np.asarray(first, dtype=np.int64), np.asarray(second, dtype=np.int64)
    ra, rb = region[a], region[b]
    side = np.full(len(JOINT_NAMES) + 1, -1, dtype=np.int8)     # index -1: dropped
    for k, s in enumerate(_SIDES):
        side[[JOINT_INDEX[r] for r in LEG_REGIONS[s] + (f"{s}_foot",)]] = k
    trunk = np.zeros(len(JOINT_NAMES) + 1, dtype=bool)
    trunk[[JOINT_INDEX[r] for r in EVALUATED["left_leg"] if not r.endswith(
        ("_thigh", "_calf"))]] = True
    sa, sb = side[ra], side[rb]
    legs = (sa >= 0) & (sb >= 0) & (sa != sb)
    joins = legs | ((sa >= 0) & trunk[rb]) | ((sb >= 0) & trunk[ra])
    floor = (float(min(V[a[joins], 1].min(), V[b[joins], 1].min())) if joins.any()
             else float("-inf"))
    if legs.any():
        half = 2.0 * float(np.median(np.linalg.norm(V[a[legs]] - V[b[legs]], axis=1)))
    else:
        half = MIDLINE_BAND * float(np.linalg.norm(joints[JOINT_INDEX["left_thigh"]] -
                                                   joints[JOINT_INDEX["right_thigh"]]))
    return LegContact(floor, half)


@dataclass(frozen=True, eq=False)
class ArmContact:
    """How far down each arm the mesh joins it to the trunk, and where, as the arm's
    attachment off its own regions needs it (:func:`arm_contact`).

    reach : (left, right) the largest u along the upper arm (0 at the shoulder joint, 1 at
            the elbow) of an edge joining that arm's upper arm, forearm or hand region to the
            hips, lower or upper trunk near the upper arm's bone (within ARM_RADIUS[1] of
            it); beyond it the arm's attachment off the arm's own regions fades out
            (``inf``: nowhere)
    fade : (left, right) the length in u over which it fades: four times the median length
           of the joining edges, over the upper arm's length, or the rest of the upper arm
           (1 - reach), whichever is longer
    ends : (left, right) (k, 3) float64 the trunk ends of those joining edges (empty: none).
           Past ARM_ALONG[1] down the upper arm a trunk vertex keeps the arm's attachment
           only within ``band`` of them
    band : (left, right) four times the joining edges' median length (m; 0: none)
    """
    reach: tuple[float, float]
    fade: tuple[float, float]
    ends: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 3)), np.zeros((0, 3)))
    band: tuple[float, float] = (0.0, 0.0)
    _trees: dict = field(default_factory=dict, repr=False, compare=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArmContact):
            return NotImplemented
        return (self.reach == other.reach and self.fade == other.fade
                and self.band == other.band
                and all(np.array_equal(x, y) for x, y in zip(self.ends, other.ends)))

    __hash__ = None  # type: ignore[assignment]

    def same_side(self, other: ArmContact, side: int) -> bool:
        """Whether ``other`` is this contact on arm ``side`` (0 left, 1 right)."""
        return (self.reach[side] == other.reach[side] and self.fade[side] == other.fade[side]
                and self.band[side] == other.band[side]
                and np.array_equal(self.ends[side], other.ends[side]))

    def distance(self, side: int, points: np.ndarray) -> np.ndarray:
        """(n,) Euclidean distance of each point to the nearest trunk end of ``side``'s
        joining edges (``inf`` without any); each value depends on its own point only."""
        ends = self.ends[side]
        if len(ends) == 0:
            return np.full(len(points), np.inf)
        if side not in self._trees:
            self._trees[side] = cKDTree(ends)
        return self._trees[side].query(np.asarray(points, dtype=np.float64), k=1)[0]


def arm_contact(vertices: np.ndarray, region: np.ndarray, first: np.ndarray,
                second: np.ndarray, joints: np.ndarray, tails: np.ndarray) -> ArmContact:
    """The arms' contact with the trunk along the mesh: how far down the arm it reaches.

    Off the arm's own regions, the arm's attachment (the shoulder plane's ramp, and past
    ARM_ALONG[1] of the upper arm the arm whole) holds within ARM_RADIUS of the upper arm's
    bone, so that where the mesh joins the arm to the trunk no edge between them jumps.  But
    the trunk's side lies within that radius all the way down the upper arm of a body whose
    arms hang against it, and it then moves with the arm like a curtain from the armpit to
    the hip.  Beyond the farthest edge down the arm that joins the arm's regions to the
    trunk the two are apart on the mesh (holes under the arm, or separate surfaces), so a
    trunk vertex there needs none of the arm: the attachment fades out past that **reach**
    (u along the upper arm), over four times the median length of the joining edges (twice
    the half-width :func:`leg_contact` takes for a ramp across a contact: an attachment of 1
    then steps by at most 0.25 along such an edge, the hard-seam threshold of
    ../shared/tools/weight_seams.py; the seam limit spreads it further) or over the rest of
    the upper arm, whichever is longer: so the fade ends at the elbow for a reach short of
    it (a fade of four edges instead lets the shoulder+upper arm of adult_female lose
    16.7 % of its volume in the walk with CoR instead of 8.5 %, 21.8 instead of 15.0 % with
    LBS, and adult_male's left 17.8 instead of 14.5 %), and the trunk's side beside a hanging
    arm keeps part of the arm's attachment down to the elbow.  An arm that hangs
    free is joined only around its root, so the reach is the armpit's and the blend around
    the shoulder is as before.  Only edges whose trunk end lies within ARM_RADIUS[1]
    upper-arm lengths of the upper arm's bone count: a hand resting on the hip is joined to
    the trunk where the attachment is 0 already.

    An arm that lies against the body may be joined past the elbow, and then the reach never
    cuts in.  So the contact also keeps **where** it is: the joining edges' trunk ends, and
    a band of the same four median edge lengths.  Past ARM_ALONG[1] down the upper arm (over
    the same fade) a trunk vertex (hips, lower or upper trunk) keeps the attachment only
    within that band of a trunk end, falling linearly to 0 at the band: the trunk's side at
    the contact keeps the arm, so its edges do not jump, and the side farther from it
    follows the trunk.  Above ARM_ALONG[1] (the root, where the 3/5 and shoulder planes
    hand the trunk to the arm) nothing changes.

    vertices : (n, 3) float64 internal frame (+Y up)
    region   : (n,) int index into JOINT_NAMES (-1: dropped)
    first, second : (e,) int  the two ends of each mesh edge
    joints, tails : (19, 3) float64
    Returns the ArmContact (reach ``inf``, fade 0, no ends, band 0 for an arm no such edge
    joins).
    """
    region = np.asarray(region)
    V = np.asarray(vertices, dtype=np.float64)
    a, b = np.asarray(first, dtype=np.int64), np.asarray(second, dtype=np.int64)
    ra, rb = region[a], region[b]
    trunk = np.zeros(len(JOINT_NAMES) + 1, dtype=bool)     # index -1: dropped
    trunk[[JOINT_INDEX[r] for r in ARM_TRUNK]] = True
    reaches, fades, ends_, bands = [], [], [], []
    for s in _SIDES:
        arm = np.zeros(len(JOINT_NAMES) + 1, dtype=bool)
        arm[[JOINT_INDEX[r] for r in _side_regions(s, ("upperarm", "lowerarm", "hand"))]] = True
        joins = np.flatnonzero((arm[ra] & trunk[rb]) | (arm[rb] & trunk[ra]))
        t_end = np.where(trunk[ra[joins]], a[joins], b[joins])
        k = JOINT_INDEX[f"{s}_upperarm"]
        axis = tails[k] - joints[k]
        L = float(np.linalg.norm(axis))
        near = _near_segment(V[t_end], joints[k], tails[k], ARM_RADIUS[0] * L,
                             ARM_RADIUS[1] * L) > 0
        joins, t_end = joins[near], t_end[near]
        if joins.size == 0:
            reaches.append(float("inf"))
            fades.append(0.0)
            ends_.append(np.zeros((0, 3)))
            bands.append(0.0)
            continue
        ends = np.concatenate([a[joins], b[joins]])
        u = _dot(V[ends] - joints[k], axis) / max(L * L, 1e-12)
        reach = float(u.max())
        edge = 4.0 * float(np.median(np.linalg.norm(V[a[joins]] - V[b[joins]], axis=1)))
        reaches.append(reach)
        fades.append(max(edge / max(L, 1e-6), 1.0 - reach))
        ends_.append(np.array(V[np.unique(t_end)]))
        bands.append(edge)
    return ArmContact((reaches[0], reaches[1]), (fades[0], fades[1]),
                      (ends_[0], ends_[1]), (bands[0], bands[1]))


class _Switches:
    """The switches at some points (n, 3), each computed when first asked for.

    ``leg``: the side whose leg region (thigh or calf) the points are in, or None; ``contact``
    (:func:`leg_contact`): the midline ramp's half-width, and the floor below which it fades
    out in a leg's region (None: MIDLINE_BAND of the hip gap, no floor); ``arms``
    (:func:`arm_contact`): how far down the upper arm an arm's attachment off its own
    regions holds (None: all the way), and, with ``trunk`` (the points are in the hips,
    lower or upper trunk), past ARM_ALONG[1] only near the contact's trunk ends; ``head``:
    the points are in the neck's or the head's own region (those that evaluate the head's
    switch), where the neck's near-the-bone gate gives way to the head's switch."""

    def __init__(self, points: np.ndarray, planes: Mapping[str, Plane], joints: np.ndarray,
                 tails: np.ndarray, band: float, hinge: float, *, leg: str | None = None,
                 contact: LegContact | None = None, arms: ArmContact | None = None,
                 trunk: bool = False, head: bool = False) -> None:
        self.P, self.planes, self.joints, self.tails = points, planes, joints, tails
        self.band, self.hinge = band, hinge
        self.leg, self.contact, self.arms, self.trunk = leg, contact, arms, trunk
        self.head = head
        length = np.linalg.norm(tails - joints, axis=1)
        self.L = {n: float(length[i]) for i, n in enumerate(JOINT_NAMES)}
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._cache:
            self._cache[key] = self._compute(key)
        return self._cache[key]

    def _compute(self, key: str) -> np.ndarray:
        P, planes, joints, tails, L = self.P, self.planes, self.joints, self.tails, self.L
        band, hinge, tb = self.band, self.hinge, TRUNK_BAND
        if key in ("lowertrunk", "uppertrunk", "head"):
            return _ramp(P, planes[key], tb * L[JOINT_PARENT[key]], tb * L[key])
        if key == "neck":
            # the neck's plane, level with the shoulders, would take a T-posed arm: it hands
            # over to the neck only near the neck's bone (NECK_RADIUS) ...
            half_width = 0.5 * float(np.linalg.norm(joints[JOINT_INDEX["left_upperarm"]] -
                                                    joints[JOINT_INDEX["right_upperarm"]]))
            near = _near_segment(P, joints[JOINT_INDEX["neck"]], tails[JOINT_INDEX["neck"]],
                                 NECK_RADIUS[0] * half_width, NECK_RADIUS[1] * half_width)
            if self.head:
                # ... but the head lies past the bone's end: there the gate gives way to the
                # head's own switch (evaluated by the neck's and the head's regions, 0 off
                # them), or the crown went half back to the upper trunk
                near = near + (1.0 - near) * self["head"]
            return _ramp(P, planes["neck"], tb * L["uppertrunk"], tb * L["neck"]) * near
        if key == "midline":
            if self.contact is None:
                half = MIDLINE_BAND * float(np.linalg.norm(joints[JOINT_INDEX["left_thigh"]] -
                                                           joints[JOINT_INDEX["right_thigh"]]))
                floor = float("-inf")
            else:
                half, floor = self.contact.half_width, self.contact.floor
            ramp = _ramp(P, planes["left_midline"], half, half)
            if self.leg is None or not np.isfinite(floor):
                return ramp
            # below the legs' lowest contact a leg's vertex is its own leg's: the blend
            # fades out over the ramp's own half-width, so the switch is nowhere steeper
            # than across the midline plane (and is the ramp itself wherever an edge joins
            # this leg to the other side, all of which lie at or above the floor)
            keep = np.clip(1.0 - (floor - P[:, 1]) / max(half, 1e-6), 0.0, 1.0)
            own = 1.0 if self.leg == "left" else 0.0
            return own + keep * (ramp - own)
        side, part = key.split("_", 1)
        if part == "leg":
            thigh = f"{side}_thigh"
            hip = _ramp(P, planes[thigh], band * L[thigh], band * L[thigh])
            return hip * (self["midline"] if side == "left" else 1.0 - self["midline"])
        if part == "calf":
            return _ramp(P, planes[key], hinge * L[f"{side}_thigh"], hinge * L[key])
        if part == "foot":
            return _ramp(P, planes[key], END_BAND[0] * L[f"{side}_calf"], END_BAND[1] * L[key])
        if part == "lowerarm":
            return _ramp(P, planes[key], hinge * L[f"{side}_upperarm"], hinge * L[key])
        if part == "hand":
            return _ramp(P, planes[key], END_BAND[0] * L[f"{side}_lowerarm"],
                         END_BAND[1] * L[key])
        sh, ua = f"{side}_shoulder", f"{side}_upperarm"
        if part == "girdle":
            # the 3/5 plane tilts up towards the midline and down the side of the trunk: it
            # hands the trunk to the clavicle only near the clavicle's bone, and not where the
            # neck's switch has taken over (the back of the head is beyond the plane too)
            three_fifths = _ramp(P, planes[sh], tb * L["uppertrunk"], tb * L[sh])
            near_clavicle = _near_segment(P, joints[JOINT_INDEX[sh]], tails[JOINT_INDEX[sh]],
                                          CLAVICLE_RADIUS[0] * L[sh], CLAVICLE_RADIUS[1] * L[sh])
            return three_fifths * near_clavicle * (1.0 - self["neck"])
        if part == "upperarm_u":
            j_ua = joints[JOINT_INDEX[ua]]
            axis = tails[JOINT_INDEX[ua]] - j_ua
            return _dot(P - j_ua, axis) / max(float(axis @ axis), 1e-12)
        if part == "upperarm_own":
            # past ARM_ALONG[1] of the way down the upper arm the attachment is whole
            # whatever side of the shoulder plane (a heavy arm's inner elbow lies medial of it)
            shoulder = _ramp(P, planes[ua], tb * L[sh], band * L[ua])
            along = np.clip((self[f"{ua}_u"] - ARM_ALONG[0]) / (ARM_ALONG[1] - ARM_ALONG[0]),
                            0.0, 1.0)
            return 1.0 - (1.0 - shoulder) * (1.0 - along)
        if part == "upperarm":
            # ... and off the upper arm's own region it holds only near the arm's bone
            # (ARM_RADIUS): the shoulder plane runs on down the side of the trunk
            k = JOINT_INDEX[ua]
            gated = self[f"{ua}_own"] * _near_segment(P, joints[k], tails[k],
                                                      ARM_RADIUS[0] * L[ua],
                                                      ARM_RADIUS[1] * L[ua])
            i = _SIDES.index(side)
            if self.arms is None or not np.isfinite(self.arms.reach[i]):
                return gated
            # ... and only as far down the arm as the mesh joins it to the trunk: past the
            # contact's reach the trunk is apart from the arm, and the attachment fades out
            # (:func:`arm_contact`)
            reach, fade = self.arms.reach[i], self.arms.fade[i]
            u = self[f"{ua}_u"]
            keep = np.clip(1.0 - (u - reach) / max(fade, 1e-6), 0.0, 1.0)
            band_ = self.arms.band[i]
            if self.trunk and band_ > 0:
                # ... and past ARM_ALONG[1] a trunk vertex keeps it only near where the mesh
                # joins it to the arm: within ``band`` of a joining edge's trunk end
                root = np.clip(1.0 - (u - ARM_ALONG[1]) / max(fade, 1e-6), 0.0, 1.0)
                near = np.clip(1.0 - self.arms.distance(i, P) / band_, 0.0, 1.0)
                keep = np.minimum(keep, np.maximum(root, near))
            return gated * keep
        raise KeyError(key)


def dense_weights(vertices: np.ndarray, region: np.ndarray, joints: np.ndarray,
                  tails: np.ndarray, *, band: float = DEFAULT_BAND,
                  hinge_band: float = HINGE_BAND,
                  planes: Mapping[str, Plane] | None = None,
                  contact: LegContact | None = None,
                  arms: ArmContact | None = None) -> np.ndarray:
    """The switches' blend (see the module docstring), every bone's weight per vertex.

    Arguments as :func:`blend_weights`; ``contact``: the legs' contact on the mesh
    (:func:`leg_contact`), which sets the midline ramp's half-width and the floor under which
    the thighs' and calves' midline blend fades out (None: MIDLINE_BAND of the hip joints'
    distance, blended at every height); ``arms``: the arms' contact with the trunk
    (:func:`arm_contact`), beyond whose reach down the upper arm the arm's attachment off
    the arm's own regions fades out, and past ARM_ALONG[1] holds on the trunk's regions only
    near the contact (None: it holds all the way).  Returns W (n, 19) float64, rows summing to 1 (all
    zero for region -1); each row depends on its own vertex, region, the skeleton and the
    contacts only.
    """
    V = np.asarray(vertices, dtype=np.float64)
    region = np.asarray(region)
    n = len(V)
    if planes is None:
        planes = skeleton_planes(joints, tails)
    kept = region >= 0
    reg = np.where(kept, region, 0).astype(np.int64)
    J, T = np.asarray(joints, float), np.asarray(tails, float)
    # a switch outside the regions that evaluate it is fixed: 1 inside its subtree, else 0;
    # each region evaluates its own switches on its own vertices
    sw: dict[str, np.ndarray] = {}
    for k, (_, subtree) in SWITCHES.items():
        fixed = np.zeros(len(JOINT_NAMES))
        fixed[[JOINT_INDEX[r] for r in subtree]] = 1.0
        sw[k] = fixed[reg]
    for r in np.unique(reg[kept]):
        sel = np.flatnonzero(kept & (reg == r))
        name = JOINT_NAMES[r]
        leg = next((s for s in _SIDES if name in LEG_REGIONS[s]), None)
        values = _Switches(V[sel], planes, J, T, band, hinge_band, leg=leg,
                           contact=contact, arms=arms, trunk=name in ARM_TRUNK,
                           head=name in EVALUATED["head"])
        for k, evaluated in EVALUATED.items():
            if name in evaluated:
                # the upper arm's own region takes its switch without the near-the-bone gate
                own = k == name and k.endswith("_upperarm")
                sw[k][sel] = values[f"{k}_own" if own else k]
    W = np.zeros((n, len(JOINT_NAMES)))
    limbs = ("left_leg", "right_leg", "left_arm", "right_arm", "neck")
    # an arm is reached beyond its girdle switch (the clavicle's) or its shoulder switch
    # (the upper arm's, which passes by the clavicle)
    arm = {s: 1.0 - (1.0 - sw[f"{s}_girdle"]) * (1.0 - sw[f"{s}_upperarm"]) for s in _SIDES}
    attach = np.stack([sw["left_leg"], sw["right_leg"], arm["left"], arm["right"], sw["neck"]], 1)
    attach /= np.maximum(attach.sum(1, keepdims=True), 1.0)
    trunk = 1.0 - attach.sum(1)
    lt, ut = sw["lowertrunk"], sw["uppertrunk"]
    W[:, JOINT_INDEX["hips"]] = trunk * (1.0 - lt)
    W[:, JOINT_INDEX["lowertrunk"]] = trunk * lt * (1.0 - ut)
    W[:, JOINT_INDEX["uppertrunk"]] = trunk * lt * ut
    chains = {"left_leg": ("left_thigh", "left_calf", "left_foot"),
              "right_leg": ("right_thigh", "right_calf", "right_foot"),
              "left_arm": ("left_shoulder", "left_upperarm", "left_lowerarm", "left_hand"),
              "right_arm": ("right_shoulder", "right_upperarm", "right_lowerarm", "right_hand"),
              "neck": ("neck", "head")}
    for i, limb in enumerate(limbs):
        mass = attach[:, i]
        chain = chains[limb]
        if limb.endswith("_arm"):
            side = limb.split("_")[0]
            upper = sw[f"{side}_upperarm"]
            share = np.divide(upper, arm[side], out=np.zeros(n), where=arm[side] > 0)
            W[:, JOINT_INDEX[chain[0]]] = mass * (1.0 - share)
            mass = mass * share
            chain = chain[1:]
        for b, nxt in zip(chain, chain[1:] + (None,)):  # each bone passes on to its child
            on = sw[nxt] if nxt is not None else 0.0
            W[:, JOINT_INDEX[b]] = mass * (1.0 - on)
            mass = mass * on
    W[~kept] = 0.0
    return W


def blend_weights(vertices: np.ndarray, region: np.ndarray, u: np.ndarray, joints: np.ndarray,
                  tails: np.ndarray, *, band: float = DEFAULT_BAND,
                  hinge_band: float = HINGE_BAND,
                  planes: Mapping[str, Plane] | None = None,
                  graph: sp.csr_matrix | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Blending weights per vertex, continuous across every region boundary.

    vertices : (n, 3) float64 internal frame
    region   : (n,) int index into JOINT_NAMES (-1: dropped vertex, all-zero weights)
    u        : (n,) float64 position along the region's bone (kept for the call's shape; the
               switches measure the same ramp along each plane's normal, see the module
               docstring)
    joints, tails : (19, 3) float64
    band     : switch ramp on each side of a plane, as a fraction of that side's bone length
               (0 < band <= 0.5: at 0.5 the ramps of a bone's two ends meet in its middle)
    hinge_band : the same at the knees and elbows (the wrists and ankles: END_BAND)
    planes   : joint name -> Plane as from :func:`scanrig.rigging.mapping.all_planes` (bisector,
               shoulder, three_fifths and the two ``*_midline`` planes); None: the planes
               :func:`skeleton_planes` builds from the skeleton alone
    graph    : (n, n) csr the mesh's vertex adjacency (:func:`vertex_graph`): the midline
               blend then takes its width and floor from the legs' contact along it
               (:func:`leg_contact`), the arms' attachment off their regions its reach from
               the arms' contact with the trunk (:func:`arm_contact`), and the blend is passed through
               :func:`limit_jumps` (no edge's weights jump by more than SEAM_JUMP where
               SEAM_STEPS steps can spread it); None: the blend as it is, the midline
               blended at every height
    Returns bones (n, 4) int16 and weights (n, 4) float32, sorted by weight, zero-padded; a
    vertex with more than four non-zero influences keeps its four largest, renormalised.
    """
    contact, arms = None, None
    if graph is not None:
        edges = EdgeIncidence.of_graph(graph)
        contact = leg_contact(vertices, region, edges.first, edges.second, joints)
        arms = arm_contact(vertices, region, edges.first, edges.second, joints, tails)
    W = dense_weights(vertices, region, joints, tails, band=band, hinge_band=hinge_band,
                      planes=planes, contact=contact, arms=arms)
    if graph is not None:
        W = limit_jumps(W, graph)
    return capped_influences(W)


def capped_influences(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The four largest weights of each row of W (n, 19) float64, renormalised: bones (n, 4)
    int16 and weights (n, 4) float32 sorted by weight, zero-padded (all-zero rows stay so)."""
    # the four largest of each row (argpartition works on each row alone, so a subset of
    # vertices gets the same answer as the whole), then those four by weight
    top = np.argpartition(-W, N_INFLUENCES - 1, axis=1)[:, :N_INFLUENCES]
    wt = np.take_along_axis(W, top, 1)
    by_weight = np.argsort(-wt, axis=1, kind="stable")
    order = np.take_along_axis(top, by_weight, 1)
    wt = np.take_along_axis(wt, by_weight, 1)
    s = wt.sum(axis=1, keepdims=True)
    wt = np.where(s > 0, wt / np.where(s > 0, s, 1.0), 0.0)
    bones = np.where(wt > 0, order, 0).astype(np.int16)
    return bones, wt.astype(np.float32)


def vertex_graph(edges: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(n, n) csr symmetric vertex adjacency of a mesh, sorted indices, from its unique edges.

    edges : (e, 2) int  each edge once (as :func:`scanrig.rigging.slicing.mesh_edges`)
    """
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    rows = np.concatenate([e[:, 0], e[:, 1]])
    cols = np.concatenate([e[:, 1], e[:, 0]])
    g = sp.csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)),
                      shape=(n_vertices, n_vertices))
    g.sum_duplicates()
    g.sort_indices()
    return g


def within_hops(graph: sp.csr_matrix, rows: np.ndarray, hops: int) -> np.ndarray:
    """(k,) int64 sorted: the vertices at most ``hops`` edges from any of ``rows`` (int)."""
    rows = np.unique(np.asarray(rows, dtype=np.int64))
    if rows.size == 0 or hops <= 0:
        return rows
    dist = dijkstra(graph, indices=rows, unweighted=True, limit=hops + 0.5, min_only=True)
    return np.flatnonzero(np.isfinite(dist)).astype(np.int64)


@dataclass(frozen=True)
class EdgeIncidence:
    """The edges of a vertex graph, each once, and the edges at each vertex.

    first, second : (e,) int64  the two ends of each edge (first < second), in the graph's
                    row order (by first, then second)
    indptr        : (n + 1,) int64, edge_ids : (2 e,) int64  the edges at vertex v are
                    ``edge_ids[indptr[v]:indptr[v + 1]]`` (ascending)
    """
    first: np.ndarray
    second: np.ndarray
    indptr: np.ndarray
    edge_ids: np.ndarray

    @classmethod
    def of_edges(cls, edges: np.ndarray, n_vertices: int) -> "EdgeIncidence":
        """The incidence of a mesh's edges (e, 2) int (any order, repeats and loops
        dropped): the same as :meth:`of_graph` of :func:`vertex_graph` of them."""
        e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        lo, hi = np.minimum(e[:, 0], e[:, 1]), np.maximum(e[:, 0], e[:, 1])
        key = np.sort((lo * n_vertices + hi)[lo < hi])     # (np.unique hashes: slower)
        key = key[np.concatenate([[True], key[1:] != key[:-1]])]
        return cls._build(key // n_vertices, key % n_vertices, n_vertices)

    @classmethod
    def of_graph(cls, graph: sp.csr_matrix) -> "EdgeIncidence":
        """The incidence of a symmetric (n, n) csr adjacency with sorted indices."""
        n = graph.shape[0]
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(graph.indptr))
        cols = graph.indices.astype(np.int64)
        upper = rows < cols
        return cls._build(rows[upper], cols[upper], n)

    @classmethod
    def _build(cls, first: np.ndarray, second: np.ndarray, n: int) -> "EdgeIncidence":
        ends = np.concatenate([first, second])
        ids = np.tile(np.arange(len(first), dtype=np.int64), 2)
        order = np.argsort(ends, kind="stable")     # by vertex, then edge id
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(ends, minlength=n), out=indptr[1:])
        return cls(_frozen(first), _frozen(second), _frozen(indptr), _frozen(ids[order]))

    def at(self, vertices: np.ndarray) -> np.ndarray:
        """(k,) int64 the ids of the edges at ``vertices`` (int, no repeats), unsorted, an
        edge between two of them twice."""
        return csr_rows(self.indptr, self.edge_ids, vertices)


@dataclass(frozen=True)
class SeamLimit:
    """What :func:`limit_blend` starts from and what it moved, kept so that after an edit
    only the changed rows' jumps are recomputed (see :func:`limit_blend`).

    blend  : (n, J) float32  the blend before the limit, each row cut to N_INFLUENCES
             (:func:`_top_rows`); all-zero rows are dropped vertices
    jumps  : (e,) float32  its jump across each edge of the incidence (0 where an end is
             dropped, or where both ends' rows are equal)
    moved  : (k,) int64 sorted  the rows the limit changed
    limited : (n, J) float32  the blend after the limit
    groups : (n,) int32  of each moved row, its group of moved rows connected by edges
             (-1: not moved); an edit reruns only the groups it reaches
    contact : the legs' contact the blend was computed with (:func:`leg_contact`), so that an
             edit that changes it recomputes the blend of every region the midline reaches
    arms : the same for the arms' contact with the trunk (:func:`arm_contact`)
    """
    blend: np.ndarray
    jumps: np.ndarray
    moved: np.ndarray
    limited: np.ndarray
    groups: np.ndarray
    contact: LegContact | None = None
    arms: ArmContact | None = None


def limit_jumps(W: np.ndarray, graph: sp.csr_matrix, *, jump: float = SEAM_JUMP,
                steps: int = SEAM_STEPS, relax: float = SEAM_RELAX,
                target: float = SEAM_TARGET) -> np.ndarray:
    """Weights whose jump across any edge is spread onto the neighbours beyond ``jump``.

    W     : (n, J) float64 weights, rows summing to 1 (all-zero rows: dropped vertices,
            left out, as their edges are)
    graph : (n, n) csr vertex adjacency with sorted indices (:func:`vertex_graph`)
    jump, target, steps, relax : SEAM_JUMP, SEAM_TARGET, SEAM_STEPS, SEAM_RELAX
    A jump is the total-variation distance ``0.5 * sum |W_a - W_b|`` (as
    ../shared/tools/weight_seams.py measures it).  Each of ``steps`` Jacobi steps moves each
    end of every edge whose jump exceeds ``jump`` towards the other end, by ``relax / 2`` of
    its excess over ``target``, divided by the number of such edges at that end, then keeps
    each moved row's N_INFLUENCES largest weights (renormalised), so the steps see the capped
    weights the skin stores.  Edges at or below ``jump`` move nothing, so the rest of the
    body is left exactly as it was.  A vertex's result
    depends only on the weights within ``steps`` edges of it, computed in the same order
    whatever the rest of the graph: the rows of a subgraph that hold all of a vertex's
    ``steps``-hop neighbourhood come out bit-identical to the whole graph's.
    The work is that of the steep edges: only the edges at the rows a step moved are
    measured again (see :func:`limit_blend`).
    Returns (n, J) float64.
    """
    if len(W) == 0 or steps <= 0:
        return np.array(W, dtype=np.float64)
    limit, _ = limit_blend(W, EdgeIncidence.of_graph(graph), jump=jump, steps=steps,
                           relax=relax, target=target)
    return limit.limited.astype(np.float64)


def limit_blend(W: np.ndarray, edges: EdgeIncidence, *, previous: SeamLimit | None = None,
                rows: np.ndarray | None = None, jump: float = SEAM_JUMP,
                steps: int = SEAM_STEPS, relax: float = SEAM_RELAX,
                target: float = SEAM_TARGET,
                contact: LegContact | None = None,
                arms: ArmContact | None = None) -> tuple[SeamLimit, np.ndarray]:
    """:func:`limit_jumps` on the edges of ``edges``, returning what an edit reuses.

    W        : (n, J) float64 the blend (:func:`dense_weights`); with ``previous`` and
               ``rows``, only ``W``'s rows ``rows`` are read: (len(rows), J) float64 the
               new blend of those rows, every other row being ``previous.blend``'s
    edges    : the graph's :class:`EdgeIncidence`
    previous : the SeamLimit of the same graph before an edit; rows : (k,) int the rows of
               the blend the edit recomputed (any order, no repeats)
    contact  : the legs' contact ``W`` was computed with (:func:`leg_contact`), kept in the
               result; arms : the same for the arms' (:func:`arm_contact`)
    The steps are those of :func:`limit_jumps`, the same arithmetic on the same rows in the
    same order, so the result is bit-identical to it; but only the edges at the rows a
    step moved are measured again, and with ``previous`` only the edges at the rows whose
    blend changed, so a step costs what its steep edges cost.
    Returns the SeamLimit (``limited`` (n, J) float32 holds the weights) and (k,) int64
    sorted the rows whose limited weights differ from ``previous.limited`` (every row
    without ``previous``).
    """
    a, b = edges.first, edges.second
    if previous is None:
        blend = np.array(W, dtype=np.float32)
        live = blend.sum(axis=1) > 0
        blend = _top_rows(blend)
        J = np.zeros(len(a), dtype=np.float32)
        # equal rows jump by exactly 0: measure only edges between rows that differ,
        # found cheaply where both rows are one bone's alone
        single = (np.count_nonzero(blend, axis=1) == 1) & (blend.max(axis=1) == 1.0)
        key = np.where(single, np.argmax(blend, axis=1), -1)
        measure = np.flatnonzero(live[a] & live[b] & ((key[a] != key[b]) | (key[a] < 0)))
        J[measure] = _jumps(blend, a[measure], b[measure])
        changed_rows = np.zeros(0, dtype=np.int64)
    else:
        rows = np.asarray(rows, dtype=np.int64)
        new = _top_rows(np.array(W, dtype=np.float32).reshape(len(rows), -1))
        differ = (new != previous.blend[rows]).any(axis=1)
        changed_rows = np.sort(rows[differ])
        blend = np.array(previous.blend)
        blend[rows[differ]] = new[differ]
        live = blend.sum(axis=1) > 0
        J = np.array(previous.jumps)
        redo = np.flatnonzero(np.bincount(edges.at(changed_rows), minlength=len(a)))
        J[redo] = 0.0
        redo = redo[live[a[redo]] & live[b[redo]]]
        J[redo] = _jumps(blend, a[redo], b[redo])
    params = (jump, steps, relax, target)
    if previous is None:
        Wl, moved_any = _steps(blend, J.copy(), np.flatnonzero(J > jump), edges, live, params)
    else:
        Wl, moved_any = _steps_near(blend, J, changed_rows, previous, edges, live, params)
    moved = np.flatnonzero(moved_any)
    limit = SeamLimit(blend=_frozen(blend), jumps=_frozen(J), moved=_frozen(moved),
                      limited=_frozen(Wl), groups=_frozen(_groups(moved_any, edges)),
                      contact=contact, arms=arms)
    if previous is None:
        return limit, np.arange(len(Wl), dtype=np.int64)
    # a row the limit moved neither time and whose blend is unchanged is as it was
    moved_any[previous.moved] = True
    moved_any[changed_rows] = True
    maybe = np.flatnonzero(moved_any)
    return limit, maybe[(Wl[maybe] != previous.limited[maybe]).any(axis=1)]


def _steps(blend: np.ndarray, J: np.ndarray, hot: np.ndarray, edges: EdgeIncidence,
           live: np.ndarray, params: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The limit's steps from ``blend`` (n, J) float32 with edge jumps J (e,) float32
    (changed in place) and steep edges ``hot`` (sorted ids).  Returns the limited weights
    (n, J) float32 and which rows moved (n,) bool."""
    jump, steps, relax, target = params
    a, b = edges.first, edges.second
    Wl = blend.copy()
    moved_any = np.zeros(len(Wl), dtype=bool)
    mark = np.zeros(len(a), dtype=bool)
    for _ in range(steps):
        if hot.size == 0:
            break
        # both ends of each steep edge, grouped by the vertex that moves, in graph order
        r = np.concatenate([a[hot], b[hot]])
        c = np.concatenate([b[hot], a[hot]])
        j = np.concatenate([J[hot], J[hot]])
        o = np.argsort(r * len(Wl) + c)       # by (r, c); every pair is there once
        r, c, j = r[o], c[o], j[o]
        first = np.flatnonzero(np.concatenate([[True], r[1:] != r[:-1]]))
        n_hot = np.diff(np.append(first, len(r)))
        beta = (0.5 * relax) * (1.0 - target / j) / np.repeat(n_hot, n_hot)
        pulls = beta[:, None].astype(np.float32) * (Wl[c] - Wl[r])
        delta = _group_sums(pulls, first, n_hot)
        moved = r[first]
        Wl[moved] = _top_rows(Wl[moved] + delta)
        moved_any[moved] = True
        # only the edges at a moved row change their jump (edges to a dropped vertex stay
        # out); the steep set is the old one's unchanged edges and the remeasured steep ones
        mark[edges.at(moved)] = True
        kept = hot[~mark[hot]]
        redo = np.flatnonzero(mark)
        mark[redo] = False
        redo = redo[live[a[redo]] & live[b[redo]]]
        J[redo] = _jumps(Wl, a[redo], b[redo])
        hot = np.sort(np.concatenate([kept, redo[J[redo] > jump]]))
    return Wl, moved_any


def _steps_near(blend: np.ndarray, J: np.ndarray, changed_rows: np.ndarray,
                previous: SeamLimit, edges: EdgeIncidence, live: np.ndarray,
                params: tuple) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_steps` after an edit, rerunning only the groups of moved rows it can reach.

    The rows the previous limit moved fall into groups connected by edges (``groups``).  A
    group's steps read only its own rows and their neighbours, which never moved: a group
    whose blend, and whose neighbours' blend, the edit did not change, and that the new
    steps' moving rows never come next to, takes the same steps as before and ends as it
    ended.  So the steps run without those groups' steep edges; if the moving rows then
    came next to one, the steps run again with it, until none is touched.
    """
    a, b = edges.first, edges.second
    groups = previous.groups
    near = np.concatenate([a[edges.at(changed_rows)], b[edges.at(changed_rows)],
                           changed_rows])
    rerun = np.zeros(int(groups.max(initial=-1)) + 2, dtype=bool)   # index -1: no group
    rerun[groups[near]] = True
    while True:
        frozen = (groups >= 0) & ~rerun[groups]
        hot = np.flatnonzero(J > params[0])
        hot = hot[~(frozen[a[hot]] | frozen[b[hot]])]
        Wl, moved_any = _steps(blend, J.copy(), hot, edges, live, params)
        moved = np.flatnonzero(moved_any)
        at = edges.at(moved)
        touched = np.concatenate([a[at], b[at], moved])
        touched = touched[frozen[touched]]
        if touched.size == 0:
            break
        rerun[groups[touched]] = True
    Wl[frozen] = previous.limited[frozen]
    moved_any[previous.moved[frozen[previous.moved]]] = True
    return Wl, moved_any


def _groups(moved: np.ndarray, edges: EdgeIncidence) -> np.ndarray:
    """(n,) int32 the connected group (by edges between moved rows) of each moved row, -1
    for the rest."""
    both = moved[edges.first] & moved[edges.second]
    n = len(moved)
    graph = sp.csr_matrix((np.ones(int(both.sum()), dtype=np.int8),
                           (edges.first[both], edges.second[both])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.where(moved, labels, -1).astype(np.int32)


def _group_sums(x: np.ndarray, first: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(g, J) ``np.add.reduceat(x, first, axis=0)`` for runs of ``counts`` rows of x (m, J)
    from ``first`` (g,), bit for bit, with one vectorised add per row of a run instead of a
    small reduction per run.  reduceat adds a run's first row to the sum of the others
    taken in order, which for nine rows or more is a pairwise sum: those runs (a vertex
    with more than eight steep edges, rare) are left to reduceat itself."""
    out = x[first]
    if counts.max(initial=1) == 1:
        return out
    two = np.flatnonzero(counts > 1)
    rest = x[first[two] + 1]
    for k in range(2, min(int(counts.max()), 8)):
        longer = np.flatnonzero(counts[two] > k)
        rest[longer] += x[first[two[longer]] + k]
    out[two] += rest
    for g in np.flatnonzero(counts > 8):
        out[g] = np.add.reduceat(x[first[g]:first[g] + counts[g]], [0], axis=0)[0]
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` itself, made read-only (no copy: ``a`` is new and nobody else holds it)."""
    a.setflags(write=False)
    return a


def _jumps(W: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(k,) float32 total-variation distance between rows ``p`` and ``q`` of W (n, J)."""
    return 0.5 * np.abs(W[p] - W[q]).sum(axis=1)


def _top_rows(W: np.ndarray) -> np.ndarray:
    """W (k, J) with all but each row's N_INFLUENCES largest weights zeroed, renormalised."""
    many = np.count_nonzero(W, axis=1) > N_INFLUENCES
    if not many.any():
        return W
    W = W.copy()
    W[many] = _top_of(W[many])
    return W


def _top_of(W: np.ndarray) -> np.ndarray:
    """Each row of W (k, J) cut to its N_INFLUENCES largest (the lowest bones on a tie)."""
    cut = -np.partition(-W, N_INFLUENCES - 1, axis=1)[:, N_INFLUENCES - 1:N_INFLUENCES]
    rank = (W > cut).sum(axis=1, keepdims=True)
    # ties at the cut: keep those of lowest bone index up to four
    tie = (W == cut) & (np.cumsum(W == cut, axis=1) <= N_INFLUENCES - rank)
    W = np.where((W > cut) | tie, W, 0.0)
    return W / W.sum(axis=1, keepdims=True)
