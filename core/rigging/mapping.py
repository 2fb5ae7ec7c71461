"""Mapping the surface onto the skeleton: separating planes, region growing, (u, r, theta).

Planes (the paper's section 6):
- ``bisector``: at a two-link joint, the plane through the joint whose normal bisects the
  parent and child bone directions;
- ``shoulder``: at the shoulder, the plane through the armpit landmark and the acromion,
  facing along the upper arm;
- ``three_fifths``: between the chest and each shoulder, at 3/5 of the way from the chest
  (upper trunk joint) to the shoulder joint, normal along that line;
- ``midline``: the body's mid-sagittal plane through the hips joint, which keeps each thigh
  region on its own side.

Regions are grown over the simplified mesh's connectivity from the hands and feet upward;
a region never crosses the plane that bounds it towards its parent.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.rig import Plane
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES, JOINT_PARENT

__all__ = ["PLANE_JOINTS", "GROW_ORDER", "PLANE_REGIONS", "TRUNK_REGIONS", "plane_for",
           "midline_plane", "all_planes", "vertex_adjacency", "main_component", "region_seeds",
           "forbidden_masks", "grow_regions", "bone_coordinates"]

#: the joints that carry a separating plane: every joint but the root.  The plane at a joint
#: bounds that joint's own region (its bone) towards the parent region.
PLANE_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if JOINT_PARENT[n] is not None)
#: growing order: hands and feet first, then up the limbs, then head, neck, trunk; hips last
GROW_ORDER: tuple[str, ...] = (
    "left_hand", "right_hand", "left_foot", "right_foot",
    "left_lowerarm", "right_lowerarm", "left_calf", "right_calf",
    "left_upperarm", "right_upperarm", "left_thigh", "right_thigh",
    "head", "neck", "left_shoulder", "right_shoulder", "uppertrunk", "lowertrunk", "hips")
#: plane (by joint) -> the regions it bounds (regrown when the plane moves)
PLANE_REGIONS: dict[str, tuple[str, ...]] = {j: (j, JOINT_PARENT[j]) for j in PLANE_JOINTS}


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
        Internal frame; the upper arm's plane uses that side's armpit and acromion.

    Returns
    -------
    Plane
        Its normal points towards the distal (child) region.
    """
    j = JOINT_INDEX[joint]
    p = joints[j]
    child_dir = _unit(tails[j] - p)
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


def all_planes(joints: NDArray[np.float64], tails: NDArray[np.float64],
               landmarks: Mapping[str, ArrayLike]) -> dict[str, Plane]:
    """Every separating plane of a skeleton.

    Parameters
    ----------
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order, internal frame.
    landmarks : mapping of str to (3,) float64
        Internal frame (see :func:`plane_for`).

    Returns
    -------
    dict of str to Plane
        Joint -> its plane for every joint that bounds a region (PLANE_JOINTS), plus
        ``"left_midline"`` and ``"right_midline"`` that keep each thigh on its own side.
    """
    out = {j: plane_for(j, joints, tails, landmarks) for j in PLANE_JOINTS}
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
                 tails: NDArray[np.float64], allowed: NDArray[np.bool_] | None = None
                 ) -> NDArray[np.int64]:
    """The seed vertices each region grows from.

    Parameters
    ----------
    vertices : (n, 3) float64
        The mesh regions are grown on, internal frame.
    joints, tails : (19, 3) float64
        Joint positions and bone tails in JOINT_NAMES order.
    allowed : (n,) bool, optional
        The vertices a seed may be (e.g. :func:`main_component`); all of them by default.

    Returns
    -------
    (19, 3) int64
        Seed vertices per region, -1 where there is none.  Column 0: the vertex nearest to
        the bone's middle (for hands, feet and head: nearest to 3/4 of the way to the tail);
        for TRUNK_REGIONS, columns 1 and 2 are the front-most and back-most midline vertices
        (within 4 cm of the bone's x) at the bone's middle.
    """
    cand = np.arange(len(vertices)) if allowed is None else np.flatnonzero(allowed)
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
            allowed = {PARTS.index(f"{side}_{limb}")}
            if limb == "leg":
                allowed.add(PARTS.index("trunk"))
            out[r] = (vertex_parts >= 0) & ~np.isin(vertex_parts, list(allowed))
    return out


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
    n = len(V)
    lab = np.full(n, -1, dtype=np.int16) if labels is None else labels.astype(np.int16).copy()
    todo = [r for r in GROW_ORDER if r in regions]
    upper = sp.triu(adjacency, k=1, format="coo")
    rows, cols = upper.row, upper.col
    for r in todo:
        lab[lab == JOINT_INDEX[r]] = -1
    for r in todo:
        free = lab < 0
        if JOINT_PARENT[r] is not None:           # every region but the root's has a plane
            pl = planes[r]
            free &= (V - pl.origin) @ pl.normal >= 0.0
        if forbidden is not None and r in forbidden:
            free &= ~forbidden[r]
        if r.endswith("_thigh"):
            pl = planes[r.replace("thigh", "midline")]
            free &= (V - pl.origin) @ pl.normal >= 0.0
        row = np.atleast_1d(np.asarray(seeds)[JOINT_INDEX[r]])
        free_seed = free & main if main is not None else free
        seed = int(row[0])
        if not free_seed[seed]:
            # the seed was claimed or is on the wrong side: nearest free vertex to it
            cand = np.flatnonzero(free_seed)
            if cand.size == 0:
                continue
            seed = int(cand[np.argmin(np.linalg.norm(V[cand] - V[seed], axis=1))])
        extra = [int(s) for s in row[1:] if s >= 0 and free_seed[s]]
        # the free vertices' pieces: the graph of the edges between free vertices (no
        # sub-matrix slicing, which costs more than the components themselves)
        ok = free[rows] & free[cols]
        sub = sp.csr_matrix((np.ones(int(ok.sum()), dtype=bool), (rows[ok], cols[ok])),
                            shape=(n, n))
        _, comp = connected_components(sub, directed=False)
        lab[free & np.isin(comp, comp[[seed] + extra])] = JOINT_INDEX[r]
    rest = lab < 0
    if rest.any() and (~rest).any():
        tree = cKDTree(V[~rest])
        _, i = tree.query(V[rest])
        lab[rest] = lab[~rest][i]
    return lab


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
