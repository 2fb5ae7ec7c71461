"""Mapping the surface onto the skeleton: separating planes, region growing, (u, r, theta).

Planes (the paper's section 6):
- ``bisector``: at a two-link joint, the plane through the joint whose normal bisects the
  parent and child bone directions;
- ``shoulder``: at the shoulder, the plane through the armpit landmark and the acromion,
  facing along the upper arm;
- ``three_fifths``: between the chest and each shoulder, at 3/5 of the way from the chest
  (upper trunk joint) to the shoulder joint, normal along that line;
- ``midline``: the body's mid-sagittal plane through the hips joint, which keeps each thigh
  region on its own side;
- ``jaw``: the head's plane, where the scan's profile shows the jaw (:func:`head_plane`):
  through the corner under the chin and the nape at the head joint's height, square to the
  mid-sagittal plane, so that the jaw is the head's; else the head's ``bisector``.

Regions are grown over the simplified mesh's connectivity from the hands and feet upward;
a region never crosses the plane that bounds it towards its parent.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.arrays import csr_rows
from scanrig.rig import Plane
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT

__all__ = ["PLANE_JOINTS", "GROW_ORDER", "TRUNK_REGIONS", "plane_for", "midline_plane",
           "ProfileEdges", "profile_edges", "head_plane", "all_planes", "vertex_adjacency",
           "main_component", "region_seeds", "forbidden_masks", "Growth", "LOOSE_NEAREST",
           "NearestVertices", "grow", "grow_regions", "bone_coordinates", "LEGS_JOINED_DEPTH",
           "limbs_joined"]

#: the joints that carry a separating plane: every joint but the root.  The plane at a joint
#: bounds that joint's own region (its bone) towards the parent region.
PLANE_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if JOINT_PARENT[n] is not None)
#: growing order: hands and feet first, then up the limbs, then head, neck, trunk; hips last
GROW_ORDER: tuple[str, ...] = (
    "left_hand", "right_hand", "left_foot", "right_foot",
    "left_lowerarm", "right_lowerarm", "left_calf", "right_calf",
    "left_upperarm", "right_upperarm", "left_thigh", "right_thigh",
    "head", "neck", "left_shoulder", "right_shoulder", "uppertrunk", "lowertrunk", "hips")


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


def plane_for(joint: str, joints: NDArray[np.float64], tails: NDArray[np.float64],
              landmarks: Mapping[str, ArrayLike]) -> Plane:
    """The separating plane at a joint (see the module docstring for the kinds).

    Parameters
    ----------
    joint : str
        A joint in PLANE_JOINTS: an upper arm gets a ``shoulder`` plane, a shoulder a
        ``three_fifths`` plane, every other joint a ``bisector`` (at a thigh, of the thigh
        and the trunk's downward direction).
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order, internal frame.
    landmarks : mapping of str to (3,) float64
        Internal frame; the upper arm's plane uses that side's armpit and acromion, the
        head's head_top.

    Returns
    -------
    Plane
        Its normal points towards the distal (child) region.
    """
    j = JOINT_INDEX[joint]
    p = joints[j]
    child_dir = _unit(tails[j] - p)
    if joint == "head" and "head_top" in landmarks:
        # the head's plane bisects the neck and the direction to head_top itself, not the
        # head bone (which stands on the head's axis: skeleton.bone_tails): the crown's
        # highest point lies forward of the axis, and a plane square to the axis would give
        # the jaw to the neck (adult_male: the reference head's vertices in the head region
        # 0.889 -> 0.843)
        child_dir = _unit(np.asarray(landmarks["head_top"], float) - p)
    if joint.endswith("_upperarm"):
        side = joint.split("_")[0]
        armpit = np.asarray(landmarks[f"{side}_armpit"], float)
        acro = np.asarray(landmarks[f"{side}_acromion"], float)
        in_plane = _unit(acro - armpit)
        n = child_dir - in_plane * (child_dir @ in_plane)
        sign = 1.0 if side == "left" else -1.0
        if np.linalg.norm(n) < 1e-6:
            n = np.array([sign, 0.0, 0.0])
        return Plane(joint, "shoulder", 0.5 * (armpit + acro), _unit(n))
    if joint.endswith("_shoulder"):
        chest = joints[JOINT_INDEX["uppertrunk"]]
        ua = joints[JOINT_INDEX[joint.replace("shoulder", "upperarm")]]
        d = _unit(ua - chest)
        return Plane(joint, "three_fifths", chest + 0.6 * (ua - chest), d)
    parent = JOINT_PARENT[joint]
    parent_dir = _unit(p - joints[JOINT_INDEX[parent]]) if parent else child_dir
    if joint.endswith("_thigh"):
        # the pelvis "bone" runs sideways; the hip's cut is the bisector of the thigh
        # and the trunk's downward direction, kept to its own side by the midline plane
        parent_dir = _unit(joints[JOINT_INDEX["hips"]] - joints[JOINT_INDEX["uppertrunk"]])
    n = _unit(parent_dir + child_dir)
    if np.linalg.norm(n) < 1e-6:
        n = child_dir
    return Plane(joint, "bisector", p, n)


def midline_plane(side: str, joints: NDArray[np.float64]) -> Plane:
    """The body's mid-sagittal plane through the hips joint, facing one leg.

    Parameters
    ----------
    side : str
        ``"left"`` (normal +X) or ``"right"`` (normal -X).
    joints : (19, 3) float64
        Joint positions in JOINT_NAMES order.

    Returns
    -------
    Plane
        Kind ``midline``, named by that side's thigh joint.
    """
    sign = 1.0 if side == "left" else -1.0
    return Plane(f"{side}_thigh", "midline", joints[JOINT_INDEX["hips"]], np.array([sign, 0.0, 0.0]))


@dataclass(frozen=True)
class ProfileEdges:
    """The scan's edges above mid-height, where :func:`head_plane` reads the head's profile.

    Built once per scan by :func:`profile_edges`; the section in the mid-sagittal plane is
    then cut from them at every solve.

    Parameters
    ----------
    start, end : (k, 3) float64
        Each edge's two ends, internal frame.
    spacing : float
        The median length of those edges: the profile's resolution.
    """
    start: NDArray[np.float64]
    end: NDArray[np.float64]
    spacing: float


def profile_edges(vertices: ArrayLike, edges: ArrayLike) -> ProfileEdges:
    """The edges :func:`head_plane` reads: those with an end above the body's mid-height.

    A standing body's neck and head lie far above its mid-height; the edges below it are
    left out, so that a section costs less.

    Parameters
    ----------
    vertices : (n, 3) float64
        The scan's vertices, internal frame (+Y up).
    edges : (e, 2) int64
        The body's edges.

    Returns
    -------
    ProfileEdges
    """
    V = np.asarray(vertices, np.float64)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    if len(e) == 0:
        return ProfileEdges(np.zeros((0, 3)), np.zeros((0, 3)), 0.0)
    ya, yb = V[e[:, 0], 1], V[e[:, 1], 1]
    top = np.maximum(ya, yb)
    e = e[top >= 0.5 * (float(np.minimum(ya, yb).min()) + float(top.max()))]
    start, end = V[e[:, 0]], V[e[:, 1]]
    spacing = float(np.median(np.linalg.norm(end - start, axis=1))) if len(e) else 0.0
    return ProfileEdges(start, end, spacing)


def _sagittal_section(profile: ProfileEdges, x: float) -> NDArray[np.float64]:
    """(k, 2) (y, z) where the profile's edges cross the plane X = x."""
    crossing = np.flatnonzero((profile.start[:, 0] < x) != (profile.end[:, 0] < x))
    a, b = profile.start[crossing], profile.end[crossing]
    da, db = a[:, 0] - x, b[:, 0] - x
    t = (da / (da - db))[:, None]
    return (a + t * (b - a))[:, 1:]


def head_plane(profile: ProfileEdges, joints: NDArray[np.float64],
               tails: NDArray[np.float64]) -> Plane | None:
    """The head's plane under the jaw, from the scan's mid-sagittal profile.

    The skull and the jaw turn together on the neck, about the head joint (the skull base,
    behind the upper lip's height). A plane through that joint runs through the mouth, and
    the neck then took the jaw (on adult_male half the reference head's lower face, and a
    neck region 2.6 times the reference's). The skin's own boundary between head and neck
    runs under the jaw: at the front in the corner between the chin's underside and the
    throat, at the back at the skull base. So in the mid-sagittal section through the head
    joint (the scan's edges crossing X = the joint's x):

    - the front profile is the front-most point (in front of the head joint) of each height
      bin one profile edge high, from the neck joint's height to the head joint's;
    - the chin's underside is where that profile turns forwards faster than it rises (the
      surface between two profile points faces more down than forwards): of the runs of
      such steps, the one that comes forwards the most (the lips' undersides come a few
      millimetres, the chin's several centimetres; a hole under the chin is one step);
    - the corner under the chin (the cervico-mental angle) is that run's lowest point;
    - the nape is the back-most point at the head joint's height.

    The plane holds the corner and the nape and is square to the mid-sagittal plane.

    Parameters
    ----------
    profile : ProfileEdges
        The scan's upper edges (:func:`profile_edges`).
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order, internal frame (+Y up, facing
        +Z).

    Returns
    -------
    Plane or None
        Kind ``jaw`` at the head joint, its normal towards the head, its origin the head
        joint's foot on it. None where the section does not show the jaw: no run of
        downward-facing steps that comes forwards at least two profile edges (the mesh's own
        resolution, ``profile.spacing``), no nape, or a plane that does not pass between the
        neck and head joints.
    """
    head, neck = joints[JOINT_INDEX["head"]], joints[JOINT_INDEX["neck"]]
    step = profile.spacing
    if len(profile.start) == 0 or not step > 0 or not head[1] > neck[1]:
        return None
    yz = _sagittal_section(profile, float(head[0]))
    y, z = yz[:, 0], yz[:, 1]
    front = (y >= neck[1]) & (y <= head[1]) & (z > head[2])
    if not front.any():
        return None
    # the front profile: the front-most point in each height bin one profile edge high
    fy, fz = y[front], z[front]
    cell = np.floor((fy - neck[1]) / step).astype(np.int64)
    order = np.lexsort((-fz, cell))
    first = np.r_[True, cell[order][1:] != cell[order][:-1]]
    py, pz = fy[order][first], fz[order][first]
    if len(py) < 2:
        return None
    down = np.diff(pz) > np.diff(py)                   # a step facing more down than forwards
    if not down.any():
        return None
    flips = np.diff(np.r_[0, down.astype(np.int8), 0])
    starts, ends = np.flatnonzero(flips == 1), np.flatnonzero(flips == -1)
    rise = pz[ends] - pz[starts]                       # each run's forward rise
    best = int(np.argmax(rise))
    if rise[best] < 2.0 * step:
        return None
    corner = int(starts[best])
    back = (np.abs(y - head[1]) <= step) & (z < head[2])
    if not back.any():
        return None
    under_chin = np.array([head[0], py[corner], pz[corner]])
    nape = np.array([head[0], head[1], float(z[back].min())])
    normal = _unit(np.cross(np.array([1.0, 0.0, 0.0]), under_chin - nape))
    if normal @ (tails[JOINT_INDEX["head"]] - neck) < 0:
        normal = -normal
    above = float((head - nape) @ normal)
    if not (above > 0.0 and float((neck - nape) @ normal) < 0.0):
        return None
    return Plane("head", "jaw", head - above * normal, normal)


def all_planes(joints: NDArray[np.float64], tails: NDArray[np.float64],
               landmarks: Mapping[str, ArrayLike], *,
               profile: ProfileEdges | None = None) -> dict[str, Plane]:
    """Every separating plane of a skeleton.

    Parameters
    ----------
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order, internal frame.
    landmarks : mapping of str to (3,) float64
        Internal frame (see :func:`plane_for`).
    profile : ProfileEdges, optional
        The scan's upper edges: the head's plane is then :func:`head_plane` where the
        profile shows the jaw (else, and without a profile, the head's bisector).

    Returns
    -------
    dict of str to Plane
        Joint -> its plane for every joint that bounds a region (PLANE_JOINTS), plus
        ``"left_midline"`` and ``"right_midline"`` that keep each thigh on its own side.
    """
    out = {j: plane_for(j, joints, tails, landmarks) for j in PLANE_JOINTS}
    if profile is not None:
        out["head"] = head_plane(profile, joints, tails) or out["head"]
    for side in ("left", "right"):
        out[f"{side}_midline"] = midline_plane(side, joints)
    return out


def vertex_adjacency(n_vertices: int, faces: ArrayLike) -> sp.csr_matrix:
    """The vertex adjacency of a triangle mesh.

    Parameters
    ----------
    n_vertices : int
        n, the number of vertices.
    faces : (m, 3) int64
        Triangle vertex indices.

    Returns
    -------
    scipy.sparse.csr_matrix
        (n, n) symmetric boolean: True where an edge joins two vertices.
    """
    f = np.asarray(faces, dtype=np.int64)
    r = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    c = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    a = sp.coo_matrix((np.ones(r.size, dtype=bool), (r, c)), shape=(n_vertices, n_vertices))
    return a.tocsr()


def main_component(adjacency: sp.csr_matrix) -> NDArray[np.bool_]:
    """The vertices of a mesh's largest connected piece.

    Seeds go there, not onto loose fragments such as the inside of the mouth.

    Parameters
    ----------
    adjacency : (n, n) scipy.sparse.csr_matrix
        From :func:`vertex_adjacency`.

    Returns
    -------
    (n,) bool
        True on the largest connected piece.
    """
    _, comp = connected_components(adjacency, directed=False)
    return comp == np.argmax(np.bincount(comp))


#: trunk regions also grow from the front and the back of the body at their bone's middle:
#: the clavicle regions can cut the chest's front from its back
TRUNK_REGIONS: tuple[str, ...] = ("hips", "lowertrunk", "uppertrunk", "neck")


def region_seeds(vertices: NDArray[np.float64], joints: NDArray[np.float64],
                 tails: NDArray[np.float64], allowed: NDArray[np.bool_] | None = None, *,
                 tree: cKDTree | None = None) -> NDArray[np.int64]:
    """The seed vertices each region grows from.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh regions are grown on, internal frame.
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order.
    allowed : (n,) bool, optional
        The vertices a seed may be (e.g. :func:`main_component`); all of them by default.
    tree : cKDTree, optional
        A k-d tree of ``vertices[allowed]`` (of every vertex without ``allowed``), when the
        caller keeps one; built here otherwise.

    Returns
    -------
    (19, 3) int64
        Seed vertices per region, -1 where there is none.  Column 0: the vertex nearest to
        the bone's middle (for hands, feet and head: nearest to 3/4 of the way to the tail);
        for TRUNK_REGIONS, columns 1 and 2 are the front-most and back-most midline vertices
        (within 4 cm of the bone's x) at the bone's middle.
    """
    cand = np.arange(len(vertices)) if allowed is None else np.flatnonzero(allowed)
    if tree is None:
        tree = cKDTree(vertices[cand])
    frac = np.full(len(JOINT_NAMES), 0.5)
    for n in ("left_hand", "right_hand", "left_foot", "right_foot", "head"):
        frac[JOINT_INDEX[n]] = 0.75
    pts = joints + (tails - joints) * frac[:, None]
    _, i = tree.query(pts)
    out = np.full((len(JOINT_NAMES), 3), -1, dtype=np.int64)
    out[:, 0] = cand[np.asarray(i, dtype=np.int64)]
    V = vertices[cand]
    for r in TRUNK_REGIONS:
        j = JOINT_INDEX[r]
        mid = pts[j]
        half = 0.25 * max(float(np.linalg.norm(tails[j] - joints[j])), 0.02)
        near = np.flatnonzero((np.abs(V[:, 1] - mid[1]) < half) & (np.abs(V[:, 0] - mid[0]) < 0.04))
        if near.size:
            out[j, 1] = cand[near[np.argmax(V[near, 2])]]
            out[j, 2] = cand[near[np.argmin(V[near, 2])]]
    return out


def forbidden_masks(vertex_parts: NDArray[np.int8]) -> dict[str, NDArray[np.bool_]]:
    """The vertices each limb region may not take, from the body parts.

    Parameters
    ----------
    vertex_parts : (n,) int8
        Index into medial_axis.PARTS per vertex, -1 where it was not decided (around the
        joints that join parts).

    Returns
    -------
    dict of str to (n,) bool
        Limb region -> the vertices it may not take: an arm region never takes a vertex put
        on the trunk, another limb or the other side; a leg region may take the trunk's.
    """
    from scanrig.rigging.medial_axis import PARTS
    out = {}
    for r in GROW_ORDER:
        if r.startswith(("left_", "right_")):
            side = r.split("_")[0]
            limb = "arm" if r.split("_", 1)[1] in ("hand", "lowerarm", "upperarm", "shoulder") else "leg"
            own = PARTS.index(f"{side}_{limb}")
            # also the trunk's for a leg (-1 never is a part, so it stands for "no other")
            also = PARTS.index("trunk") if limb == "leg" else -1
            out[r] = (vertex_parts >= 0) & (vertex_parts != own) & (vertex_parts != also)
    return out


@dataclass(frozen=True)
class Growth:
    """What one region growing did, for the next one to reuse (:func:`grow`).

    Parameters
    ----------
    labels : (n,) int16
        The labels (indices into JOINT_NAMES) of every vertex, loose pieces included.
    seeds : dict of str to tuple of int
        Region -> the seed vertices it grew from (after moving a claimed seed to the
        nearest free vertex); absent for a region that had none.
    pieces : dict of str to (inside, around)
        Region -> the vertices it grew to and the other vertices next to them (int64
        indices).
    regrown : frozenset of str
        The regions grown from their seeds this time; the others were taken unchanged from
        the previous growth.
    edges : ((e,) int64, (e,) int64) or None
        The mesh's edges, each once (row < column), for the next growth on the same mesh.
    """
    labels: NDArray[np.int16]
    seeds: dict
    pieces: dict
    regrown: frozenset = frozenset()
    edges: tuple | None = None


def _upper_edges(adjacency: sp.csr_matrix) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each edge once, (row, column) with row < column, from a symmetric CSR adjacency;
    in row order, columns ascending within a row where the CSR's are."""
    a = adjacency.tocsr()
    row = np.repeat(np.arange(a.shape[0], dtype=np.int64), np.diff(a.indptr))
    col = a.indices.astype(np.int64)
    up = col > row
    return row[up], col[up]


#: the nearest vertices a loose vertex looks at first (then 4 times as many, and so on)
LOOSE_NEAREST = 16


class NearestVertices:
    """Each vertex's 4 * LOOSE_NEAREST nearest vertices on one mesh, kept once searched.

    A memo of the mesh alone, searched the first time a vertex is asked for, which the
    caller keeps for the growths of one scan (the loose vertices are much the same from one
    edit to the next; ``ScanModel.simp_nearest``).

    Parameters
    ----------
    tree : cKDTree
        A k-d tree of the mesh's vertices.
    """

    def __init__(self, tree: cKDTree) -> None:
        self.tree = tree
        self.k = min(4 * LOOSE_NEAREST, tree.n)
        self._rows = np.zeros((tree.n, self.k), dtype=np.int64)
        self._have = np.zeros(tree.n, dtype=bool)

    def of(self, vertices: NDArray[np.float64], index: NDArray[np.int64]) -> NDArray[np.int64]:
        """The nearest vertices of some vertices, nearest first.

        Parameters
        ----------
        vertices : (n, 3) float64
            The tree's points.
        index : (j,) int64
            The vertices asked for.

        Returns
        -------
        (j, k) int64
            The ``k`` nearest vertices of each, nearest first.
        """
        new = index[~self._have[index]]
        if new.size:
            _, nb = self.tree.query(vertices[new], k=self.k)
            self._rows[new] = nb.reshape(len(new), self.k)
            self._have[new] = True
        return self._rows[index]


def _fill_loose(V: NDArray[np.float64], lab: NDArray[np.int16],
                nearest: NearestVertices | None = None) -> None:
    """Give each unlabelled vertex (on a loose piece) the label of the nearest labelled one,
    in place.

    With the mesh's nearest vertices (``nearest``), its LOOSE_NEAREST nearest are looked at
    first; those with none labelled among them (a loose piece of more vertices) take the
    nearest vertex labelled by then among 4 times as many, and so on: what a tree over the
    labelled vertices gives, without building one at every edit (it was 1 ms of a crotch
    edit's 15).  Without them, such a tree is built."""
    rest = np.flatnonzero(lab < 0)
    if rest.size == 0 or rest.size == len(V):
        return
    if nearest is None:
        have = np.flatnonzero(lab >= 0)
        _, i = cKDTree(V[have]).query(V[rest])
        lab[rest] = lab[have[i]]
        return
    nb = nearest.of(V, rest)
    first = nb[:, :LOOSE_NEAREST]
    ok = lab[first] >= 0
    found = ok.any(axis=1)
    lab[rest[found]] = lab[first[found, np.argmax(ok[found], axis=1)]]
    todo, near = rest[~found], nb[~found]
    snapshot = lab.copy()
    k = nearest.k
    while todo.size:
        ok = snapshot[near] >= 0
        found = ok.any(axis=1)
        lab[todo[found]] = snapshot[near[found, np.argmax(ok[found], axis=1)]]
        todo = todo[~found]
        if todo.size == 0 or k >= len(V):
            break
        k = min(4 * k, len(V))
        _, near = nearest.tree.query(V[todo], k=k)
        near = near.reshape(len(todo), k)


def _grow(V: NDArray[np.float64], adjacency: sp.csr_matrix, planes: Mapping[str, Plane],
          seeds: NDArray[np.int64], todo: list[str], lab: NDArray[np.int16],
          forbidden: Mapping[str, NDArray[np.bool_]] | None, main: NDArray[np.bool_] | None,
          previous: Growth | None, nearest: NearestVertices | None = None) -> Growth:
    n = len(V)
    A = adjacency.tocsr()
    # the mesh's edges once (row < column), kept with the growth for the next one
    edges = previous.edges if previous is not None and previous.edges is not None \
        else _upper_edges(A)
    for r in todo:
        lab[lab == JOINT_INDEX[r]] = -1
    used: dict[str, tuple[int, ...]] = {}
    pieces: dict[str, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}
    regrown = set()
    for r in todo:
        idx = JOINT_INDEX[r]
        free = lab < 0
        if JOINT_PARENT[r] is not None:           # every region but the root's has a plane
            pl = planes[r]
            free &= V @ pl.normal >= pl.origin @ pl.normal    # (V - origin) . n >= 0
        if forbidden is not None and r in forbidden:
            free &= ~forbidden[r]
        if r.endswith("_thigh"):
            pl = planes[r.replace("thigh", "midline")]
            free &= V @ pl.normal >= pl.origin @ pl.normal
        row = np.atleast_1d(np.asarray(seeds)[idx])
        free_seed = free & main if main is not None else free
        seed = int(row[0])
        if not free_seed[seed]:
            # the seed was claimed or is on the wrong side: nearest free vertex to it
            cand = np.flatnonzero(free_seed)
            if cand.size == 0:
                continue
            seed = int(cand[np.argmin(np.linalg.norm(V[cand] - V[seed], axis=1))])
        extra = [int(s) for s in row[1:] if s >= 0 and free_seed[s]]
        used[r] = (seed, *extra)
        if previous is not None and previous.seeds.get(r) == used[r] and r in previous.pieces:
            # the region grew last time to a set of free vertices holding these seeds; if
            # they are all free now and no free vertex touches them, they are again whole
            # pieces of the free vertices, and the pieces holding the seeds: the same region
            inside, around = previous.pieces[r]
            if free[inside].all() and not free[around].any():
                lab[inside] = idx
                pieces[r] = (inside, around)
                continue
        regrown.add(r)
        rows, cols = edges
        # the free vertices' pieces: the graph of the edges between free vertices, built
        # as CSR directly (the edges are in row order; no sub-matrix slicing or COO sort,
        # which cost more than the components themselves)
        ok = free[rows] & free[cols]
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows[ok], minlength=n), out=indptr[1:])
        sub = sp.csr_matrix((np.ones(int(indptr[-1])), cols[ok], indptr), shape=(n, n))
        _, comp = connected_components(sub, directed=False)
        took = np.zeros(n, dtype=bool)
        for c in set(comp[list(used[r])].tolist()):      # the pieces holding the seeds
            took |= comp == c
        took &= free
        lab[took] = idx
        inside = np.flatnonzero(took)
        near = np.zeros(n, dtype=bool)
        near[csr_rows(A.indptr, A.indices, inside)] = True
        near[inside] = False
        pieces[r] = (inside, np.flatnonzero(near))
    _fill_loose(V, lab, nearest)
    return Growth(labels=lab, seeds=used, pieces=pieces, regrown=frozenset(regrown),
                  edges=edges)


def grow(vertices: ArrayLike, adjacency: sp.csr_matrix, planes: Mapping[str, Plane],
         seeds: NDArray[np.int64], *, forbidden: Mapping[str, NDArray[np.bool_]] | None = None,
         main: NDArray[np.bool_] | None = None, previous: Growth | None = None,
         nearest: NearestVertices | None = None) -> Growth:
    """Every region grown in GROW_ORDER, reusing what a previous growth provably still gives.

    The labels are those of :func:`grow_regions` over all regions.  A region is taken
    unchanged when it has the same seeds as before and the vertices it grew to are all free
    of the earlier regions, its plane and its forbidden vertices, with no other free vertex
    next to them: they are then again the free pieces holding its seeds.  The result is always the growth from scratch; only its cost changes (an edit
    regrows the few regions around the moved landmark instead of all 19).

    Parameters
    ----------
    vertices, adjacency, planes, seeds, forbidden, main
        As for :func:`grow_regions`.
    previous : Growth, optional
        The growth before the edit, on the same mesh.
    nearest : NearestVertices, optional
        The mesh's nearest vertices, which the caller keeps: the loose pieces' vertices
        find their nearest labelled vertex among them.

    Returns
    -------
    Growth
        The labels, and what the next growth reuses.
    """
    V = np.asarray(vertices, dtype=np.float64)
    lab = np.full(len(V), -1, dtype=np.int16)
    return _grow(V, adjacency, planes, seeds, list(GROW_ORDER), lab, forbidden, main,
                 previous, nearest)


def grow_regions(vertices: ArrayLike, adjacency: sp.csr_matrix, planes: Mapping[str, Plane],
                 seeds: NDArray[np.int64], *, regions: tuple[str, ...] = GROW_ORDER,
                 labels: NDArray[np.int16] | None = None,
                 forbidden: Mapping[str, NDArray[np.bool_]] | None = None,
                 main: NDArray[np.bool_] | None = None) -> NDArray[np.int16]:
    """Label every vertex with the region that reaches it first, never across a plane.

    Parameters
    ----------
    vertices : (n, 3) float64
        The simplified mesh's vertices.
    adjacency : (n, n) scipy.sparse.csr_matrix
        Its adjacency (:func:`vertex_adjacency`).
    planes : mapping of str to Plane
        Joint -> Plane (:func:`all_planes`, with the midline planes).
    seeds : (19,) or (19, k) int64
        Seed vertices per region (:func:`region_seeds`; -1 for none): a region takes the
        pieces of its free vertices that hold its seeds.
    regions : tuple of str
        Which regions to (re)grow, in GROW_ORDER; the others keep ``labels``.
    labels : (n,) int16, optional
        The current labels, needed when regrowing a subset (not changed); without them
        every vertex starts unlabelled.
    forbidden : mapping of str to (n,) bool, optional
        Region -> the vertices it may not take (:func:`forbidden_masks`).
    main : (n,) bool, optional
        The vertices a seed may sit on (:func:`main_component`).

    Returns
    -------
    (n,) int16
        Labels (indices into JOINT_NAMES): every vertex connected to a seed gets a region,
        the rest (loose pieces) go to the region of the nearest labelled vertex.
    """
    V = np.asarray(vertices, dtype=np.float64)
    lab = np.full(len(V), -1, dtype=np.int16) if labels is None else labels.astype(np.int16).copy()
    todo = [r for r in GROW_ORDER if r in regions]
    return _grow(V, adjacency, planes, seeds, todo, lab, forbidden, main, None).labels


def bone_coordinates(vertices: NDArray[np.float64], region: NDArray[np.integer],
                     joints: NDArray[np.float64], tails: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The (u, r, theta) of each vertex about its region's bone.

    Parameters
    ----------
    vertices : (n, 3) float64
        Internal frame.
    region : (n,) int
        Index into JOINT_NAMES per vertex, -1 for none (its coordinates are zeros).
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order.

    Returns
    -------
    u : (n,) float64
        Position along the bone: 0 at the joint, 1 at the tail.
    r : (n,) float64
        Distance from the bone's line, metres.
    theta : (n,) float64
        Angle about the bone, radians, from the reference direction (the +Z (forward) axis
        made perpendicular to the bone, or +Y for bones along Z).
    """
    reg = np.where(region >= 0, region, 0)
    a = joints[reg]
    ab = tails[reg] - a
    ll = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    rel = vertices - a
    u = np.einsum("ij,ij->i", rel, ab) / ll
    radial = rel - ab * u[:, None]
    r = np.linalg.norm(radial, axis=1)
    axis = ab / np.sqrt(ll)[:, None]
    ref = np.tile([0.0, 0.0, 1.0], (len(axis), 1))
    along_z = np.abs(axis[:, 2]) > 0.9
    ref[along_z] = [0.0, 1.0, 0.0]
    ref -= axis * np.einsum("ij,ij->i", ref, axis)[:, None]
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    other = np.cross(axis, ref)
    theta = np.arctan2(np.einsum("ij,ij->i", radial, other), np.einsum("ij,ij->i", radial, ref))
    none = region < 0
    u[none] = r[none] = theta[none] = 0.0
    return u, r, theta


#: legs that the mesh joins more than this far below the crotch (fraction of the stature)
#: touch: the shared scans and the sample with a thigh gap join them 0.001-0.027 H below it
#: (the crotch's own bottom), male_legs_together and heavy_female_thighs_touch 0.116 and
#: 0.157 H (their thighs and knees touch).  Chosen between the two, not fitted
LEGS_JOINED_DEPTH = 0.06
_LEFT_LEG = ("left_thigh", "left_calf", "left_foot")
_RIGHT_LEG = ("right_thigh", "right_calf", "right_foot")
_FOREARMS = ("left_lowerarm", "left_hand", "right_lowerarm", "right_hand")
_TRUNK = ("hips", "lowertrunk", "uppertrunk")


def limbs_joined(vertices: ArrayLike, regions: ArrayLike, faces: ArrayLike,
                 crotch_height: float, stature: float) -> bool:
    """Whether the scan fuses limbs that part in motion.

    Its legs joined below the crotch, or a forearm or hand joined to the trunk: a posed
    skin stretches a web where the scan joined two such surfaces, and the web's triangles
    can turn over (culled, they are holes); a skin without such contacts shows only its
    front faces from outside.

    Parameters
    ----------
    vertices : (n, 3) float64
        Internal frame (+Y up).
    regions : (n,) int
        Each vertex's region (a JOINT_NAMES index; negative for none).
    faces : (m, 3) int
        Triangle vertex indices.
    crotch_height : float
        The crotch landmark's height.
    stature : float
        The body's height (metres).

    Returns
    -------
    bool
        True if a mesh edge joins the two legs' regions more than LEGS_JOINED_DEPTH of the
        stature below the crotch, or a forearm's or hand's region to the hips' or trunk's.
    """
    V = np.asarray(vertices, dtype=np.float64)
    lab = np.asarray(regions).astype(np.int64).ravel()
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(f):
        return False
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    side = np.zeros(len(JOINT_NAMES) + 1, dtype=np.int8)       # the last slot: no region
    side[[JOINT_INDEX[n] for n in _LEFT_LEG]] = 1
    side[[JOINT_INDEX[n] for n in _RIGHT_LEG]] = 2
    side[[JOINT_INDEX[n] for n in _FOREARMS]] = 4
    side[[JOINT_INDEX[n] for n in _TRUNK]] = 8
    pair = side[lab[a]] | side[lab[b]]
    if np.any(pair == 12):
        return True
    legs = pair == 3
    low = crotch_height - LEGS_JOINED_DEPTH * stature
    return bool(np.any(np.minimum(V[a[legs], 1], V[b[legs], 1]) < low))
