"""The auto-rig pipeline, split the libigl way: a slow precompute once per scan
(:func:`build_scan_model`) and a fast solve per set of landmarks (:func:`solve_rig`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable, Mapping

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.arrays import csr_rows
from scanrig.errors import IncompleteRigError, LandmarkError, ScanError
from scanrig.frame import Frame
from scanrig.geometry import closest_points_on_triangles, kept_faces, ray_triangles_hit
from scanrig.rig import Landmark, Rig, Skin, readonly
from scanrig.rigging.boundary import boundary_edges
from scanrig.rigging.landmarks import (
    ARM_LANDMARKS,
    FOLLOWS,
    GIVEN_ARM_HINTS,
    BodyAnalysis,
    analyse_body,
    followed_landmarks,
)
from scanrig.rigging.mapping import (
    Growth,
    NearestVertices,
    ProfileEdges,
    all_planes,
    bone_coordinates,
    forbidden_masks,
    grow,
    main_component,
    profile_edges,
    region_seeds,
    vertex_adjacency,
)
from scanrig.rigging.normalize import SPECK_GAP, NormalizedScan, normalize_scan
from scanrig.rigging.parts import SegmentRatios, part_radii, vertex_parts
from scanrig.rigging.qa import check_proposed, with_warnings
from scanrig.rigging.sections import BodySurface, section_spacing
from scanrig.rigging.segmentation import SIDES
from scanrig.rigging.skeleton import bone_tails, joints_using, medial_axes, place_joints
from scanrig.rigging.slicing import (
    PlaneCrossings,
    horizontal_crossings,
    mesh_edges,
    orientation_flips,
)
from scanrig.rigging.weights import (
    EVALUATED,
    EdgeIncidence,
    SeamLimit,
    arm_contact,
    capped_influences,
    dense_weights,
    leg_contact,
    limit_blend,
    regions_affected_by,
)
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES, LANDMARK_NAMES

__all__ = ["Progress", "DEFAULT_TRIANGLES", "SCAN_PRODUCTS", "LANDMARK_PRODUCTS", "BRIDGE_GAP",
           "report_progress", "ScanModel", "ray_surface_hit", "detect_landmarks",
           "bridged_adjacency", "SimplifyStart", "simplify_now", "build_scan_model",
           "RigState", "missing_landmarks",
           "landmarks_from_model", "hinted_arms", "propose_landmarks", "follow_placed",
           "solve_rig",
           "refresh_weights", "carry_regions",
           "compute_skin", "planes_in_order", "make_rig"]

#: an optional ``progress(fraction in [0, 1], text)`` callback
Progress = Callable[[float, str], None] | None
#: the simplified mesh's triangle count (regions are grown on it)
DEFAULT_TRIANGLES = 5000

#: products computed once per scan: they depend on the mesh only, never on detection
SCAN_PRODUCTS: frozenset[str] = frozenset({
    "mesh", "frame", "body", "sections", "auto_landmarks", "simplified", "adjacency",
    "surface_index", "profile"})
#: products that depend on landmarks, in dependency order
LANDMARK_PRODUCTS: tuple[str, ...] = ("landmarks", "joints", "parts", "planes", "regions",
                                      "weights")
#: simplified-mesh pieces closer than this (fraction of stature) are joined for region
#: growing: a scan delivered in parts (trunk, arms, legs as separate meshes) is one body
BRIDGE_GAP = 0.02


def report_progress(progress: Progress, f: float, text: str) -> None:
    """Call a progress callback, if there is one.

    Parameters
    ----------
    progress : callable or None
        ``progress(fraction, text)``, or None to report nothing.
    f : float
        The fraction done, in [0, 1].
    text : str
        What is being done.
    """
    if progress is not None:
        progress(f, text)


@dataclass(frozen=True)
class ScanModel:
    """Everything that depends on the scan alone.

    Built by :func:`build_scan_model`.

    Parameters
    ----------
    scan : NormalizedScan
        Vertices in the internal frame, kept mask, frame.
    edges : (e, 2) int64
        Unique edges of the body's faces.
    body : BodySurface
        Cross-sections the skeleton reads.
    auto_landmarks : dict of str to Landmark
        Name -> Landmark detection proposed (detection only proposes: the rig is built from
        whatever landmarks the session holds).
    missing : dict of str to str
        Name -> reason, for the landmarks detection did not propose.
    analysis : BodyAnalysis or None
        The detection's analysis, or None where it failed outright.
    simp_vertices : (k, 3) float64
        The simplified body's vertices.
    simp_faces : (m, 3) int64
        The simplified body's faces.
    adjacency : (k, k) scipy.sparse.csr_matrix
        Vertex adjacency of the simplified body (pieces within BRIDGE_GAP of the stature
        joined).
    full_to_simp : (n,) int64
        Nearest simplified vertex of each source vertex (-1: dropped).
    vertex_tree : cKDTree
        A k-d tree over the kept vertices (``scan.vertices[kept_index]``).
    simp_tree : cKDTree
        A k-d tree over every simplified vertex (``simp_vertices``).
    kept_index : (j,) int64
        The kept (body) vertices' indices, ascending.
    vertex_faces : (n, f) scipy.sparse.csr_matrix
        Vertex-face incidence of ``body_faces``.
    body_faces : (f, 3) int64
        The source faces whose three vertices are kept.
    simp_main : (k,) bool
        The simplified body's largest connected piece (where region seeds go).
    open_edges : (b, 2) int64
        The body's open edges (those one body face uses): the rims of the scan's holes, for
        detection and the QA.
    profile : ProfileEdges or None
        The body's edges above mid-height, from which the head's plane reads the jaw
        (:func:`scanrig.rigging.mapping.head_plane`); None: the head's bisector.
    source_file, sha256 : str
        The scan file and its SHA-256.
    timings : dict of str to float
        Stage -> wall seconds of the precompute.
    """
    scan: NormalizedScan
    edges: NDArray[np.int64]
    body: BodySurface
    auto_landmarks: dict[str, Landmark]
    missing: dict[str, str]
    analysis: BodyAnalysis | None
    simp_vertices: NDArray[np.float64]
    simp_faces: NDArray[np.int64]
    adjacency: sp.csr_matrix = field(repr=False)
    full_to_simp: NDArray[np.int64] = field(repr=False)
    vertex_tree: cKDTree = field(repr=False)
    simp_tree: cKDTree = field(repr=False)
    kept_index: NDArray[np.int64] = field(repr=False)
    vertex_faces: sp.csr_matrix = field(repr=False)
    body_faces: NDArray[np.int64] = field(repr=False)
    simp_main: NDArray[np.bool_] | None = field(repr=False, default=None)
    open_edges: NDArray[np.int64] | None = field(repr=False, default=None)
    profile: ProfileEdges | None = field(repr=False, default=None)
    source_file: str = ""
    sha256: str = ""
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def frame(self) -> Frame:
        """The source -> internal frame (the normalised scan's)."""
        return self.scan.frame

    @cached_property
    def edge_incidence(self) -> EdgeIncidence:
        """The body's edges and the edges at each scan vertex, built on first use.

        What the weights' seam limit works on.
        """
        return EdgeIncidence.of_edges(self.edges, len(self.scan.vertices))

    @cached_property
    def _proposals(self) -> dict:
        """The last :func:`propose_landmarks` detection (hints -> landmarks found), made on
        first use: a placement's proposal is asked for again by the session's next look."""
        return {}

    @cached_property
    def simp_nearest(self) -> NearestVertices:
        """The simplified vertices' nearest vertices, searched as asked for and kept.

        The loose pieces' vertices of every growth on this scan find their nearest
        labelled vertex among them (:class:`mapping.NearestVertices`).
        """
        return NearestVertices(self.simp_tree)

    @cached_property
    def segment_ratios(self) -> SegmentRatios:
        """The body parts' segment columns over the simplified vertices.

        Kept between solves (:class:`parts.SegmentRatios`): an edit recomputes only the
        columns of the segments it moved.
        """
        return SegmentRatios(self.simp_vertices)

    @cached_property
    def seed_tree(self) -> cKDTree:
        """A k-d tree of the simplified vertices a region's seed may be on.

        Those of ``simp_main`` (all of them without it), for :func:`mapping.region_seeds`.
        """
        v = self.simp_vertices if self.simp_main is None else self.simp_vertices[self.simp_main]
        return cKDTree(v)

    def closest_surface_point(self, point: ArrayLike) -> NDArray[np.float64]:
        """The exact closest point on the body's triangles to a point.

        Parameters
        ----------
        point : (3,) float64
            Internal frame.

        Returns
        -------
        (3,) float64
            The closest point of the triangles around the point's eight nearest kept
            vertices (that vertex itself where it has no faces).
        """
        x = np.asarray(point, dtype=np.float64)
        _, vi = self.vertex_tree.query(x, k=min(8, len(self.kept_index)))
        verts = self.kept_index[np.atleast_1d(vi)]
        vf = self.vertex_faces
        faces = np.unique(csr_rows(vf.indptr, vf.indices, verts))
        if faces.size == 0:
            return self.scan.vertices[verts[0]].copy()
        tri = self.scan.vertices[self.body_faces[faces]]
        q = closest_points_on_triangles(x, tri)
        d = np.linalg.norm(q - x, axis=1)
        return q[int(np.argmin(d))]


def ray_surface_hit(model: "ScanModel", origin: ArrayLike, direction: ArrayLike
                    ) -> NDArray[np.float64] | None:
    """First point where the ray ``origin + t * direction`` (t > 0) meets the body.

    Parameters
    ----------
    model : ScanModel
        The scan; its body faces are hit.
    origin : (3,) float64
        The ray's start, internal frame.
    direction : (3,) float64
        The ray's direction.

    Returns
    -------
    (3,) float64 or None
        The first hit, or None where the ray misses the body.
    """
    return ray_triangles_hit(model.scan.vertices[model.body_faces], origin, direction)


def detect_landmarks(scan: NormalizedScan, edges: NDArray[np.int64], *,
                     progress: Progress = None, crossings: PlaneCrossings | None = None,
                     tree: cKDTree | None = None, open_edges: NDArray[np.int64] | None = None,
                     given: Mapping[str, ArrayLike] | None = None,
                     propose_arms: bool = False
                     ) -> tuple[BodyAnalysis | None, dict[str, Landmark], dict[str, str]]:
    """Run detection and split what it proposes from what it could not place.

    A body whose features detection cannot find is not an error: its landmarks are missing,
    and the operator or a landmark file places them.

    Parameters
    ----------
    scan : NormalizedScan
        The scan in the internal frame.
    edges : (e, 2) int64
        Unique edges of the body's faces.
    progress : callable, optional
        Accepted for the stages' uniform signature; not called.
    crossings : PlaneCrossings, optional
        The edges' crossings with the horizontal planes, when already computed (see
        :func:`build_scan_model`).
    tree : cKDTree, optional
        A k-d tree over the kept vertices, when already built (the model's
        ``vertex_tree``).
    open_edges : (b, 2) int64, optional
        The body's edges that one face uses (holes' rims), when already known; found
        from the scan's faces otherwise (:func:`scanrig.rigging.boundary.boundary_edges`).
    given : mapping of str to (3,) float64, optional
        Placed landmarks (internal frame) detection may start from (see
        :func:`scanrig.rigging.landmarks.analyse_body`).
    propose_arms : bool
        Also propose the arms nothing sees leave the trunk (``analyse_body``'s
        ``propose_arms``).

    Returns
    -------
    analysis : BodyAnalysis or None
        Detection's analysis; None where it raised a LandmarkError.
    found : dict of str to Landmark
        Name -> Landmark found.
    missing : dict of str to str
        Name -> reason, for the rest of LANDMARK_NAMES.
    """
    try:
        if open_edges is None:
            open_edges = boundary_edges(scan.faces[scan.kept[scan.faces].all(axis=1)])
        analysis = analyse_body(scan.vertices, edges, scan.kept, scan.height,
                                crossings=crossings, tree=tree, open_edges=open_edges,
                                given=given, pieces=scan.component,
                                propose_arms=propose_arms)
    except LandmarkError as e:
        reason = str(e)
        return None, {}, {n: reason for n in LANDMARK_NAMES}
    missing = dict(getattr(analysis, "missing", None) or {})
    found = {n: lm for n, lm in analysis.landmarks.items()
             if n in LANDMARK_NAMES and n not in missing}
    for n in LANDMARK_NAMES:
        if n not in found and n not in missing:
            missing[n] = "not found by detection"
    return analysis, found, missing


def bridged_adjacency(vertices: NDArray[np.float64], faces: NDArray[np.int64], gap: float,
                      reach: float = 0.0) -> sp.csr_matrix:
    """The vertex adjacency of a mesh, with its separate pieces joined where they come close.

    A scan delivered as several part meshes is one body, and so is a hand the scanner cut
    off by losing a band of forearm.

    Parameters
    ----------
    vertices : (k, 3) float64
        The mesh's vertices.
    faces : (m, 3) int64
        Its faces.
    gap : float
        Vertices of different pieces within this distance are joined.
    reach : float
        A piece still apart from the largest after those joins, and longer than ``reach``
        (a body part, not a speck), is joined to the rest at the closest pair of their
        rims' vertices (the open edges a lost band leaves on both sides), when within
        ``reach`` (repeatedly, so a piece may join through another).  A hand lying
        against the hip joins the forearm it was cut from, not the hip.  0 (the default):
        no such joins.

    Returns
    -------
    (k, k) scipy.sparse.csr_matrix
        The adjacency along the faces' edges, plus the joins.
    """
    adjacency = vertex_adjacency(len(vertices), faces)
    n_comp, comp = connected_components(adjacency, directed=False)
    if n_comp < 2:
        return adjacency
    pairs = cKDTree(vertices).query_pairs(gap, output_type="ndarray")
    pairs = pairs[comp[pairs[:, 0]] != comp[pairs[:, 1]]]
    if reach > gap:
        joined = adjacency
        if len(pairs):
            joined = adjacency + _pair_matrix(pairs, adjacency.shape)
        rim = np.zeros(len(vertices), dtype=bool)
        rim[boundary_edges(faces).ravel()] = True
        pairs = np.concatenate([pairs, _far_joins(vertices, joined, reach, rim)])
    if not len(pairs):
        return adjacency
    return (adjacency + _pair_matrix(pairs, adjacency.shape)).tocsr()


def _pair_matrix(pairs: NDArray[np.int64], shape: tuple[int, int]) -> sp.csr_matrix:
    """(k, k) symmetric bool: True at each pair of vertices (both ways)."""
    return sp.coo_matrix((np.ones(2 * len(pairs), dtype=bool),
                          (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                           np.concatenate([pairs[:, 1], pairs[:, 0]]))), shape=shape).tocsr()


def _far_joins(vertices: NDArray[np.float64], adjacency: sp.csr_matrix, reach: float,
               rim: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(k, 2) int64: the closest pair of rim vertices (``rim``) joining each piece longer
    than ``reach`` that is apart from the largest to the rest, where within ``reach``;
    pieces joined one after another, nearest first."""
    _, comp = connected_components(adjacency, directed=False)
    counts = np.bincount(comp)
    main = comp == int(np.argmax(counts))
    out: list[tuple[int, int]] = []
    order = np.argsort(comp, kind="stable")
    splits = np.searchsorted(comp[order], np.arange(counts.size + 1))
    apart = [order[splits[c]:splits[c + 1]] for c in range(counts.size)]
    apart = [idx for idx in apart if not main[idx[0]] and rim[idx].any()
             and float(np.linalg.norm(np.ptp(vertices[idx], axis=0))) > reach]
    while apart:
        to = np.flatnonzero(main & rim)
        if not to.size:
            break
        tree = cKDTree(vertices[to])
        best = None
        for j, idx in enumerate(apart):
            own = idx[rim[idx]]
            d, i = tree.query(vertices[own], distance_upper_bound=reach)
            k = int(np.argmin(d))
            if np.isfinite(d[k]) and (best is None or d[k] < best[0]):
                best = (float(d[k]), j, int(own[k]), int(to[i[k]]))
        if best is None:
            break
        _, j, a, b = best
        out.append((a, b))
        main[apart.pop(j)] = True
    return np.array(out, dtype=np.int64).reshape(-1, 2)


#: ``simplify(points, faces, target)`` -> a function giving the simplified (vertices, faces)
SimplifyStart = Callable[[NDArray[np.float64], NDArray[np.int32], int],
                         Callable[[], tuple[NDArray, NDArray]]]


def simplify_now(points: NDArray[np.float64], faces: NDArray[np.int32], target: int
                 ) -> Callable[[], tuple[NDArray, NDArray]]:
    """Simplify a mesh here and now (``build_scan_model``'s default ``simplify``).

    Parameters
    ----------
    points : (n, 3) float64
        Vertex positions.
    faces : (m, 3) int32
        Triangles.
    target : int
        The triangle count asked of :func:`fast_simplification.simplify`.

    Returns
    -------
    callable
        Returns the simplified ``(vertices, faces)``.
    """
    # imported here: with the simplification in a child process (scanrig.workers) this
    # process never needs it (its import is 15-20 ms, importlib.metadata with it)
    import fast_simplification
    sv, sf = fast_simplification.simplify(points, faces, target_count=int(target))
    return lambda: (sv, sf)


def _slice_crossings(ns: NormalizedScan, edges: NDArray[np.int64],
                     crossings: PlaneCrossings | None = None) -> PlaneCrossings:
    """The crossings detection's slices cut: the skeleton's horizontal planes (``crossings``
    when given) from the scan's lowest vertex, dropped pieces included (a floor plate below
    the feet: there they are other planes, cut apart)."""
    V = ns.vertices
    spacing = section_spacing(ns.height)
    lowest = float(V[:, 1].min())
    if crossings is not None and lowest == crossings.origin:
        return crossings
    return horizontal_crossings(V, edges, spacing=spacing, origin=lowest)


def build_scan_model(vertices: ArrayLike, faces: ArrayLike, *, units: str | None = None,
                     up: str | None = None, target_triangles: int = DEFAULT_TRIANGLES,
                     source_file: str = "", sha256: str = "",
                     progress: Progress = None,
                     simplify: SimplifyStart | None = None) -> ScanModel:
    """The once-per-scan precompute.

    Normalise, cross-sections, simplification and adjacency (all from the mesh alone), and
    the landmarks detection proposes.

    Parameters
    ----------
    vertices : (n, 3) float64
        Source frame.
    faces : (m, 3) int64
        Triangle vertex indices.
    units : str, optional
        The scan's units (``"mm"``, ``"cm"``, ``"m"``); detected by default.
    up : str, optional
        The scan's up axis (``"x"``, ``"-z"``, ...); detected by default.
    target_triangles : int
        The simplified mesh's triangle count (a body under 1.2 times it is not simplified).
    source_file, sha256 : str
        Recorded in the model (and the rig) as where the scan came from.
    progress : callable, optional
        ``progress(fraction in [0, 1], text)``.
    simplify : callable, optional
        How the mesh is simplified: ``simplify(points, faces, target)`` starts it and
        returns a function that gives ``(vertices, faces)``; it is started before the
        landmarks are detected and waited for after, so that it may run elsewhere
        (:class:`scanrig.workers.SimplifyProcess`).  :func:`simplify_now` by default.

    Returns
    -------
    ScanModel
        Everything that depends on the scan alone.

    Raises
    ------
    ScanError
        For a mesh that is not one body (also a body of fewer than 100 triangles); never
        for a body whose landmarks detection cannot find (see ``ScanModel.missing``).
    """
    t = {}
    t0 = time.perf_counter()
    report_progress(progress, 0.05, "normalising")
    ns = normalize_scan(vertices, faces, units=units, up=up)
    t["normalise"] = time.perf_counter() - t0
    V = ns.vertices
    in_body = ns.kept[ns.faces].all(axis=1)
    body_faces = ns.faces[in_body]
    if len(body_faces) < 100:
        raise ScanError(f"body has only {len(body_faces)} triangles: not a body scan")
    t1 = time.perf_counter()
    edges, fe = mesh_edges(body_faces)
    # one consistent, outward winding (a file's mixed windings break the QA's winding
    # numbers, and a viewer's shading of the outputs)
    flip = orientation_flips(V, body_faces, fe)
    if flip.any():
        body_faces, fe = body_faces.copy(), fe.copy()
        body_faces[flip] = body_faces[flip][:, ::-1]
        fe[flip] = fe[flip][:, [1, 0, 2]]
        faces = ns.faces.copy()
        faces[np.flatnonzero(in_body)[flip]] = body_faces[flip]
        ns = replace(ns, faces=faces)
    # detection's slices and the skeleton's cross-sections cut the same horizontal planes,
    # from the body's lowest point: the edges' crossings with them are computed once, for
    # both.  Detection's planes start at the scan's lowest vertex, dropped pieces included
    # (a floor plate below the feet): there they are other planes, cut apart
    crossings = horizontal_crossings(V, edges, spacing=section_spacing(ns.height))
    slice_crossings = _slice_crossings(ns, edges, crossings)
    body = BodySurface.build(V, body_faces, edges, ns.height, fe=fe, crossings=crossings)
    t["sections"] = time.perf_counter() - t1
    kept_index = np.flatnonzero(ns.kept)
    local_faces = kept_faces(body_faces, ns.kept)
    simplified = None
    t2 = time.perf_counter()
    if len(local_faces) > target_triangles * 1.2:
        simplified = (simplify or simplify_now)(V[kept_index], local_faces.astype(np.int32),
                                                int(target_triangles))
    started = time.perf_counter() - t2
    t1 = time.perf_counter()
    report_progress(progress, 0.25, "finding landmarks")
    # the body surface's tree is over the kept vertices when its faces use every one (but
    # where normalisation kept a loose vertex): detection and the QA share it
    vertex_tree = body.tree if np.array_equal(body.point_index, kept_index) else \
        cKDTree(V[kept_index])
    # the edges one face uses: the rims of the scan's holes
    open_edges = edges[np.bincount(fe.ravel(), minlength=len(edges)) == 1]
    analysis, found, missing = detect_landmarks(ns, edges, crossings=slice_crossings,
                                                tree=vertex_tree, open_edges=open_edges)
    t["landmarks"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    report_progress(progress, 0.6, "simplifying")
    if simplified is not None:
        sv, sf = simplified()
    else:
        sv, sf = V[kept_index].copy(), local_faces
    sv = np.asarray(sv, dtype=np.float64)
    sf = np.asarray(sf, dtype=np.int64)
    used = np.unique(sf)
    if used.size < len(sv):                        # drop unreferenced vertices
        m = np.full(len(sv), -1, dtype=np.int64)
        m[used] = np.arange(used.size)
        sv, sf = sv[used], m[sf]
    # normalisation kept every piece within SPECK_GAP of the body; simplified, each rim
    # moves by up to about an edge
    se = np.linalg.norm(sv[sf[:, 0]] - sv[sf[:, 1]], axis=1)
    adjacency = bridged_adjacency(sv, sf, BRIDGE_GAP * ns.height,
                                  SPECK_GAP + 2.0 * float(np.median(se)) if len(se) else 0.0)
    simp_main = main_component(adjacency)
    simp_tree = cKDTree(sv)
    _, nearest = simp_tree.query(V[kept_index])
    full_to_simp = np.full(len(V), -1, dtype=np.int64)
    full_to_simp[kept_index] = nearest
    nf = len(body_faces)
    vf = sp.csr_matrix((np.ones(3 * nf, dtype=np.int8),
                        (body_faces.ravel(), np.repeat(np.arange(nf), 3))), shape=(len(V), nf))
    t["simplify"] = started + time.perf_counter() - t2      # what the landmarks waited for
    return ScanModel(scan=ns, edges=edges, body=body, auto_landmarks=found, missing=missing,
                     analysis=analysis, simp_vertices=readonly(sv),
                     simp_faces=readonly(sf), adjacency=adjacency, full_to_simp=full_to_simp,
                     vertex_tree=vertex_tree, simp_tree=simp_tree, kept_index=kept_index,
                     vertex_faces=vf, simp_main=simp_main, body_faces=body_faces,
                     open_edges=readonly(open_edges, np.int64),
                     profile=profile_edges(V, edges), source_file=source_file, sha256=sha256,
                     timings=t)


@dataclass(frozen=True)
class RigState:
    """Everything that depends on the landmarks, in the internal frame.

    Parameters
    ----------
    landmarks : dict of str to Landmark
        The 23 landmarks the state was solved from.
    joints, tails : (19, 3) float64
        Joint positions and bone tails, JOINT_NAMES order.
    planes : dict of str to Plane
        The separating plane at each joint (and the two midline planes).
    simp_regions : (k,) int16
        Region labels of the simplified mesh's vertices.
    skin : Skin
        Per source vertex: region, bones, weights and (u, r, theta).
    parts : (k,) int8
        Body part of each simplified vertex, -1 where undecided.
    forbidden : dict of str to (k,) bool
        Per region, the simplified vertices it may not take.
    sections : dict
        Per joint, what the skeleton measured there (``skeleton.place_joints``'s ``record``).
    stale : frozenset of str
        Regions whose weights and (u, r, theta) in ``skin`` are not yet recomputed for this
        state (``skin.region`` is always current); empty when the skin is whole.
    seams : SeamLimit or None
        The seam limit the skin's weights came from (its blend before the limit, kept so that
        an edit recomputes the blend of the regions it touches only); None before the first
        weights.
    growth : Growth or None
        The region growing that gave ``simp_regions`` (:func:`mapping.grow`), which the next
        edit's growing reuses.
    """
    landmarks: dict
    joints: NDArray[np.float64]
    tails: NDArray[np.float64]
    planes: dict
    simp_regions: NDArray[np.int16]
    skin: Skin
    parts: NDArray[np.int8] = field(repr=False, default_factory=lambda: np.zeros(0, np.int8))
    forbidden: dict = field(repr=False, default_factory=dict)
    sections: dict = field(repr=False, default_factory=dict)
    #: regions whose weights and (u, r, theta) in ``skin`` are not yet recomputed for this
    #: state (``skin.region`` is always current); empty when the skin is whole
    stale: frozenset = frozenset()
    seams: SeamLimit | None = field(repr=False, default=None)
    growth: Growth | None = field(repr=False, default=None)

    @property
    def medial_axes(self) -> dict[str, NDArray[np.float64]]:
        """Per body part, the medial axis through the joints (skeleton.medial_axes)."""
        return medial_axes(self.joints, self.tails,
                           {"crotch": self.landmarks["crotch"].position})


def missing_landmarks(landmarks: Mapping[str, Landmark]) -> tuple[str, ...]:
    """The landmarks a full rig needs that a set lacks.

    Parameters
    ----------
    landmarks : mapping of str to Landmark
        The landmarks held.

    Returns
    -------
    tuple of str
        The names of LANDMARK_NAMES not in ``landmarks``, in that order.
    """
    return tuple(n for n in LANDMARK_NAMES if n not in landmarks)


def landmarks_from_model(model: ScanModel, given: Mapping[str, ArrayLike] | None = None,
                         *, propose_unseen_arms: bool = False) -> dict[str, Landmark]:
    """The automatic landmarks, with given ones snapped onto the surface and marked manual.

    Parameters
    ----------
    model : ScanModel
        The scan, with the landmarks detection proposed.
    given : mapping of str to (3,) float64, optional
        Landmark positions, internal frame; a given landmark overrides the detected one.
    propose_unseen_arms : bool
        Where an arm is missing (nothing sees it leave the trunk) and no armpit and
        fingertip are given for it, let detection propose it at low confidence
        (:func:`propose_landmarks`' ``unseen_arms``), as a rig made with no operator
        needs; the window leaves such an arm for the operator to place instead.

    Returns
    -------
    dict of str to Landmark
        The detected landmarks and the given ones (``"manual"``, confidence 1), each given
        one at the closest point of the body's surface.

    Raises
    ------
    LandmarkError
        For a given name not in LANDMARK_NAMES, or a position that is not 3 finite numbers.
    """
    placed = {}
    for name, pos in (given or {}).items():
        if name not in LANDMARK_NAMES:
            raise LandmarkError(f"unknown landmark {name!r}: expected one of "
                                f"{', '.join(LANDMARK_NAMES)}")
        p = np.asarray(pos, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise LandmarkError(f"landmark {name!r} must be 3 finite numbers, got {pos!r}")
        placed[name] = Landmark(model.closest_surface_point(p), "manual", 1.0)
    out = propose_landmarks(model, {n: lm.position for n, lm in placed.items()},
                            unseen_arms=propose_unseen_arms)
    out.update(placed)
    return follow_placed(model, out, frozenset(placed), unseen_arms=propose_unseen_arms)


def follow_placed(model: ScanModel, landmarks: Mapping[str, Landmark],
                  touched: frozenset[str] | set[str], *,
                  unseen_arms: bool = False) -> dict[str, Landmark]:
    """The landmarks, with the detected ones that read a touched landmark placed again.

    Detection puts the waist, chest, neck and hips at shares of segments between the crotch,
    the armpits and the acromions (``landmarks.FOLLOWS``).  A placed landmark overrides
    every stage that used the detected one, so where an edit touches one of those, each
    detected landmark that reads it is placed again by the same rule
    (:func:`scanrig.rigging.landmarks.followed_landmarks`) from the landmarks as they now
    are when any of them is placed by hand, and is detection's own when none is (an edit
    that resets them).  A landmark placed by hand is never moved.

    Parameters
    ----------
    model : ScanModel
        The scan and its detection.
    landmarks : mapping of str to Landmark
        The landmarks after the edit, internal frame.
    touched : set of str
        The landmarks the edit set or unset.
    unseen_arms : bool
        Detection's own is the one that proposes the arms nothing sees
        (:func:`propose_landmarks`).

    Returns
    -------
    dict of str to Landmark
        A new dict: ``landmarks`` with the followers placed again (detected, with their
        detected confidence).
    """
    out = dict(landmarks)
    names = [d for d, reads in FOLLOWS.items() if touched & set(reads)]
    if not names or model.analysis is None:
        return out
    follow, reset = [], []
    for d in names:
        cur = out.get(d)
        if (cur is None and d not in model.auto_landmarks) or \
                (cur is not None and cur.source != "auto"):
            continue
        reads = FOLLOWS[d]
        if any(r not in out for r in reads):
            continue
        (follow if any(out[r].source != "auto" for r in reads) else reset).append(d)
    if reset:
        # detection's own (or what it proposes from the placed hints): asked for only here,
        # so that a drag of a hint does not run detection again at every step
        placed = {n: lm.position for n, lm in out.items() if lm.source != "auto"}
        detected = propose_landmarks(model, placed, unseen_arms=unseen_arms)
        for d in reset:
            if d in detected:
                out[d] = detected[d]
    moved = followed_landmarks(model.analysis, {n: lm.position for n, lm in out.items()},
                               follow)
    for d, p in moved.items():
        conf = (out[d] if d in out else model.auto_landmarks[d]).confidence
        out[d] = Landmark(readonly(p), "auto", conf)
    return out


def hinted_arms(model: ScanModel, placed: Mapping[str, ArrayLike]) -> tuple[str, ...]:
    """The sides whose arm detection missed and whose armpit and fingertip are placed.

    Parameters
    ----------
    model : ScanModel
        The scan.
    placed : mapping of str to (3,) float64
        Placed landmarks by name.

    Returns
    -------
    tuple of str
        ``"left"`` and/or ``"right"``: the arms :func:`propose_landmarks` finds from them.
    """
    return tuple(side for side in SIDES
                 if f"{side}_elbow" in model.missing
                 and all(f"{side}_{a}" in placed for a in GIVEN_ARM_HINTS))


def propose_landmarks(model: ScanModel, placed: Mapping[str, ArrayLike], *,
                      unseen_arms: bool = False) -> dict[str, Landmark]:
    """What detection proposes once some landmarks are placed.

    An arm detection could not separate from the trunk (its landmarks missing) is found
    from its placed armpit and fingertip (:func:`hinted_arms`): detection runs again with
    them, and proposes that arm's other landmarks and everything that reads the arms
    (the neck, chest and waist heights).  Without such hints this is the model's own
    detection, unchanged.

    Parameters
    ----------
    model : ScanModel
        The scan.
    placed : mapping of str to (3,) float64
        Placed landmarks, internal frame, on the surface.
    unseen_arms : bool
        Also propose an arm that is missing and not hinted, whose trace from the fingertip
        stops where the mesh joins it to the trunk: its armpit at the trunk's share, at
        low confidence (``analyse_body``'s ``propose_arms``; the QA warns on it).

    Returns
    -------
    dict of str to Landmark
        The detected landmarks (``"auto"``), a new dict; the placed ones are not in it
        unless detection found them too.
    """
    sides = hinted_arms(model, placed)
    unseen = unseen_arms and model.analysis is not None and any(
        f"{s}_elbow" in model.missing and s not in sides for s in SIDES)
    if not sides and not unseen:
        return dict(model.auto_landmarks)
    hints = {f"{s}_{a}": np.asarray(placed[f"{s}_{a}"], dtype=np.float64)
             for s in sides for a in GIVEN_ARM_HINTS}
    key = (unseen,) + tuple((n, p.tobytes()) for n, p in sorted(hints.items()))
    cache = model._proposals
    if key not in cache:
        ns = model.scan
        _, found, _ = detect_landmarks(ns, model.edges,
                                       crossings=_slice_crossings(ns, model.edges),
                                       tree=model.vertex_tree, open_edges=model.open_edges,
                                       given=hints, propose_arms=unseen)
        cache.clear()                       # the last proposal only: one is made per click
        cache[key] = found
    return dict(cache[key])


def solve_rig(model: ScanModel, landmarks: Mapping[str, Landmark], *,
              previous: RigState | None = None,
              changed: frozenset[str] | None = None,
              weights: bool = True) -> tuple[RigState, frozenset[str], frozenset[str]]:
    """Joints, body parts, planes, regions and weights from a complete set of landmarks.

    With ``previous`` and ``changed`` (names of landmarks that moved), only the joints that
    use those landmarks are re-snapped, only their planes rebuilt, and only the regions
    whose growth can have changed are grown again (:func:`mapping.grow`).  With ``weights=False`` (an edit in a drag)
    the weights of the affected regions are left for :func:`refresh_weights` (the state's
    ``stale`` regions); the regions themselves are always current.

    Parameters
    ----------
    model : ScanModel
        The scan's precompute.
    landmarks : mapping of str to Landmark
        Every landmark of LANDMARK_NAMES, internal frame.
    previous : RigState, optional
        The state before the edit.
    changed : frozenset of str, optional
        The landmarks that moved since ``previous``; with both, the solve is incremental.
    weights : bool
        Recompute the affected weights now (False: leave them ``stale``).

    Returns
    -------
    state : RigState
        The new state.
    recomputed : frozenset of str
        The products recomputed (names from LANDMARK_PRODUCTS).
    moved : frozenset of str
        The joints that moved.

    Raises
    ------
    IncompleteRigError
        Naming the landmarks still missing.
    """
    lacking = missing_landmarks(landmarks)
    if lacking:
        # an arm with every landmark missing needs only its armpit and fingertip placed
        # (propose_landmarks finds the rest from them)
        whole = [s for s in SIDES if all(f"{s}_{a}" in lacking for a in ARM_LANDMARKS)]
        hint = ""
        if len(whole) == 1:
            hint = (f" (the {whole[0]} arm needs only its armpit and fingertip: detection "
                    "proposes the rest of it from them)")
        elif whole:
            hint = (" (each arm needs only its armpit and fingertip: detection proposes the "
                    "rest of it from them)")
        raise IncompleteRigError(
            f"cannot rig without the landmarks {', '.join(lacking)}: place them in "
            f"scanrig-gui, or give them with --landmarks FILE{hint}", missing=lacking)
    pos = {k: v.position for k, v in landmarks.items()}
    H = model.scan.height
    full = previous is None or changed is None
    record: dict = {}
    if full:
        joints = place_joints(pos, model.body, record=record)
        moved = frozenset(JOINT_NAMES)
        sections = record
    else:
        # JOINT_LANDMARKS lists for each joint every landmark it depends on, also through
        # the joints it is computed from, so this set is already complete
        need = set()
        for lm in changed:
            need |= joints_using(lm)
        joints = place_joints(pos, model.body, only=frozenset(need), previous=previous.joints,
                              record=record)
        moved = frozenset(n for i, n in enumerate(JOINT_NAMES)
                          if not np.array_equal(joints[i], previous.joints[i]))
        sections = dict(previous.sections)
        sections.update(record)
    tails = bone_tails(joints, pos)
    # the head's plane reads the scan's section at the head joint: only again when the
    # head or the neck joint, or the head's end, moved
    head_kept = not full and all(
        np.array_equal(a[JOINT_INDEX[n]], b[JOINT_INDEX[n]])
        for a, b, n in ((joints, previous.joints, "head"), (joints, previous.joints, "neck"),
                        (tails, previous.tails, "head")))
    new_planes = all_planes(joints, tails, pos, profile=None if head_kept else model.profile)
    if head_kept:
        new_planes["head"] = previous.planes["head"]
    parts = vertex_parts(model.simp_vertices, joints, pos, part_radii(sections, H),
                         ratios=model.segment_ratios)
    forbidden = forbidden_masks(parts)
    if full:
        planes = new_planes
        changed_planes: set[str] = set(new_planes)
    else:
        planes = dict(previous.planes)
        changed_planes = set()
        for key, pl in new_planes.items():
            old = previous.planes.get(key)
            if old is None or not (np.array_equal(old.origin, pl.origin) and
                                   np.array_equal(old.normal, pl.normal)):
                planes[key] = pl
                changed_planes.add(key)
    recomputed = {"landmarks", "joints", "parts"}
    seeds = region_seeds(model.simp_vertices, joints, tails, model.simp_main,
                         tree=model.seed_tree)
    # every region in order, the ones that provably come out as before taken from the
    # previous growth (mapping.grow): exactly the growth from scratch
    growth = grow(model.simp_vertices, model.adjacency, planes, seeds, forbidden=forbidden,
                  main=model.simp_main, previous=None if full else previous.growth,
                  nearest=model.simp_nearest)
    simp = growth.labels
    if full or growth.regrown:
        recomputed |= {"planes", "regions"}
    elif changed_planes or moved:
        recomputed.add("planes")
    seams = None
    if full:
        skin, seams = compute_skin(model, simp, joints, tails, planes=planes)
    else:
        moved_bones = {n for i, n in enumerate(JOINT_NAMES)
                       if not (np.array_equal(joints[i], previous.joints[i]) and
                               np.array_equal(tails[i], previous.tails[i]))}
        moved_vertices = simp != previous.simp_regions
        relabelled = np.unique(np.concatenate([simp[moved_vertices],
                                               previous.simp_regions[moved_vertices]]))
        # the regions whose weights read a moved bone or plane (weights.regions_affected_by
        # knows which bones each region's blend reads), and the vertices that changed region
        affected = regions_affected_by(moved_bones | changed_planes)
        affected |= {JOINT_NAMES[i] for i in relabelled if i >= 0}
        stale = frozenset(affected) | previous.stale
        if weights:
            skin, seams = compute_skin(model, simp, joints, tails, planes=planes,
                                       previous=previous.skin, affected=stale,
                                       seams=previous.seams)
            stale = frozenset()
        else:
            skin = replace(previous.skin, region=carry_regions(model, simp))
            seams = previous.seams
    if full or not stale:
        recomputed.add("weights")
        stale = frozenset()
    state = RigState(landmarks=dict(landmarks), joints=readonly(joints), tails=readonly(tails),
                     planes=planes, simp_regions=readonly(simp), skin=skin,
                     parts=readonly(parts), forbidden=forbidden, sections=sections,
                     stale=stale, seams=seams, growth=growth)
    return state, frozenset(recomputed), moved


def refresh_weights(model: ScanModel, state: RigState) -> RigState:
    """The state with the weights and (u, r, theta) of its stale regions recomputed.

    Parameters
    ----------
    model : ScanModel
        The scan.
    state : RigState
        A state whose ``stale`` regions wait for their weights.

    Returns
    -------
    RigState
        The same skin a full solve gives, with nothing stale; ``state`` itself when nothing
        is stale.
    """
    if not state.stale:
        return state
    skin, seams = compute_skin(model, state.simp_regions, state.joints, state.tails,
                               planes=state.planes, previous=state.skin, affected=state.stale,
                               seams=state.seams)
    return replace(state, skin=skin, stale=frozenset(), seams=seams)


def carry_regions(model: ScanModel, simp_regions: NDArray[np.int16]) -> NDArray[np.int16]:
    """The region of every source vertex, from the simplified mesh's labels.

    Parameters
    ----------
    model : ScanModel
        The scan (its ``full_to_simp`` map).
    simp_regions : (k,) int16
        Region labels of the simplified mesh's vertices.

    Returns
    -------
    (n,) int16
        The label of each source vertex's nearest simplified vertex; -1 for the vertices
        normalisation dropped.
    """
    f2s = model.full_to_simp
    return np.where(f2s >= 0, simp_regions[np.maximum(f2s, 0)], -1).astype(np.int16)


def compute_skin(model: ScanModel, simp_regions: NDArray[np.int16],
                 joints: NDArray[np.float64], tails: NDArray[np.float64], *,
                 planes: Mapping | None = None,
                 previous: Skin | None = None,
                 affected: frozenset[str] | None = None,
                 seams: SeamLimit | None = None) -> tuple[Skin, SeamLimit]:
    """The skin: regions carried to every source vertex, (u, r, theta), blended weights.

    The weights have the seam limit along the body's edges
    (:func:`scanrig.rigging.weights.limit_blend`).  With ``previous``, ``affected`` and
    ``seams``, only the vertices in those regions (before or after) get new (u, r, theta) and
    a new blend, and the limit measures again only the edges where the blend changed: the
    same skin as a full computation.

    Parameters
    ----------
    model : ScanModel
        The scan.
    simp_regions : (k,) int16
        Region labels of the simplified mesh's vertices.
    joints, tails : (19, 3) float64
        Joint positions and bone tails.
    planes : mapping of str to Plane, optional
        The separating planes the blend ramps across.
    previous : Skin, optional
        The skin to update.
    affected : frozenset of str, optional
        Region names whose vertices are recomputed.
    seams : SeamLimit, optional
        The seam limit ``previous`` came from.

    Returns
    -------
    skin : Skin
        The skin of every source vertex.
    seams : SeamLimit
        Its seam limit, for the next update.
    """
    V = model.scan.vertices
    region = carry_regions(model, simp_regions)
    edges = model.edge_incidence
    # the midline blend's width and floor come from where the mesh joins the legs
    contact = leg_contact(V, region, edges.first, edges.second, joints)
    # ... and how far down the arms their attachment off their regions holds
    arms = arm_contact(V, region, edges.first, edges.second, joints, tails)
    if previous is None or affected is None or seams is None:
        u, r, theta = bone_coordinates(V, region, joints, tails)
        seams, _ = limit_blend(dense_weights(V, region, joints, tails, planes=planes,
                                             contact=contact, arms=arms), edges,
                               contact=contact, arms=arms)
        bones, weights = capped_influences(seams.limited.astype(np.float64))
        return Skin(region=region, bones=bones, weights=weights, u=u, r=r, theta=theta), seams
    if contact != seams.contact:    # every region that evaluates the midline reads it
        affected = frozenset(affected) | EVALUATED["left_leg"] | EVALUATED["right_leg"]
    for i, s in enumerate(("left", "right")):    # ... and an arm's reach its attachment
        if seams.arms is None or not arms.same_side(seams.arms, i):
            affected = frozenset(affected) | EVALUATED[f"{s}_upperarm"]
    ids = [JOINT_INDEX[a] for a in affected]
    sel = np.flatnonzero(np.isin(region, ids) | np.isin(previous.region, ids))
    u, r, theta = (np.array(a, dtype=np.float32) for a in (previous.u, previous.r, previous.theta))
    bones, weights = np.array(previous.bones), np.array(previous.weights)
    if sel.size:
        su, sr, st = bone_coordinates(V[sel], region[sel], joints, tails)
        u[sel], r[sel], theta[sel] = su, sr, st
        seams, rows = limit_blend(dense_weights(V[sel], region[sel], joints, tails,
                                                planes=planes, contact=contact, arms=arms),
                                  edges, previous=seams, rows=sel, contact=contact, arms=arms)
        bones[rows], weights[rows] = capped_influences(seams.limited[rows].astype(np.float64))
    return Skin(region=region, bones=bones, weights=weights, u=u, r=r, theta=theta), seams


def planes_in_order(planes: Mapping[str, object]) -> tuple:
    """The planes of a state as a tuple, in JOINT_NAMES order.

    Parameters
    ----------
    planes : mapping of str to Plane
        Joint (or midline) name -> separating plane.

    Returns
    -------
    tuple of Plane
        The planes in JOINT_NAMES order, the names not in it (the midline planes) last, by
        name.
    """
    return tuple(planes[k] for k in sorted(planes, key=lambda k: (JOINT_INDEX.get(k, 99), k)))


def make_rig(model: ScanModel, state: RigState, *, qa: bool = True) -> Rig:
    """The Rig value of a model and its current state.

    A state with stale weights has them recomputed first (see :func:`refresh_weights`).

    Parameters
    ----------
    model : ScanModel
        The scan's precompute.
    state : RigState
        The landmarks' products.
    qa : bool
        Attach the QA warnings (:func:`scanrig.rigging.qa.with_warnings`, and
        :func:`scanrig.rigging.qa.check_proposed` for an arm proposed unseen).

    Returns
    -------
    Rig
        The rig.
    """
    state = refresh_weights(model, state)
    planes = planes_in_order(state.planes)
    rig = Rig(frame=model.frame, vertices=model.scan.vertices, faces=model.scan.faces,
              kept=model.scan.kept, joints=state.joints, tails=state.tails,
              landmarks=dict(state.landmarks), planes=planes, skin=state.skin,
              source_file=model.source_file, source_sha256=model.sha256,
              dropped=dict(model.scan.dropped))
    if not qa:
        return rig
    rig = with_warnings(rig, tree=model.vertex_tree, open_edges=model.open_edges)
    # an arm detection proposed without seeing it (propose_unseen_arms) says so
    proposed = check_proposed(model.missing, rig.landmarks)
    return replace(rig, warnings=rig.warnings + proposed) if proposed else rig
