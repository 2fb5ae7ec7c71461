"""The auto-rig pipeline, split the libigl way: a slow precompute once per scan
(:func:`build_scan_model`) and a fast solve per set of landmarks (:func:`solve_rig`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable, Mapping

import fast_simplification
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from scanrig.errors import LandmarkError, ScanError
from scanrig.frame import Frame
from scanrig.geometry import closest_points_on_triangles, kept_faces, ray_triangles_hit
from scanrig.rig import Landmark, Rig, Skin, readonly
from scanrig.rigging.landmarks import BodyAnalysis, analyse_body
from scanrig.rigging.mapping import (
    GROW_ORDER,
    PLANE_REGIONS,
    all_planes,
    bone_coordinates,
    forbidden_masks,
    grow_regions,
    main_component,
    region_seeds,
    vertex_adjacency,
)
from scanrig.rigging.normalize import NormalizedScan, normalize_scan
from scanrig.rigging.parts import part_radii, vertex_parts
from scanrig.rigging.qa import with_warnings
from scanrig.rigging.sections import BodySurface, mesh_edges, section_spacing
from scanrig.rigging.skeleton import bone_tails, joints_using, medial_axes, place_joints
from scanrig.rigging.slicing import PlaneCrossings, horizontal_crossings
from scanrig.rigging.weights import (
    EdgeIncidence,
    SeamLimit,
    capped_influences,
    dense_weights,
    limit_blend,
    regions_affected_by,
)
from scanrig.skeleton_def import JOINT_INDEX, JOINT_NAMES, LANDMARK_NAMES

Progress = Callable[[float, str], None] | None
DEFAULT_TRIANGLES = 5000

#: products computed once per scan: they depend on the mesh only, never on detection
SCAN_PRODUCTS: frozenset[str] = frozenset({
    "mesh", "frame", "body", "sections", "auto_landmarks", "simplified", "adjacency",
    "surface_index"})
#: products that depend on landmarks, in dependency order
LANDMARK_PRODUCTS: tuple[str, ...] = ("landmarks", "joints", "parts", "planes", "regions",
                                      "weights")
#: simplified-mesh pieces closer than this (fraction of stature) are joined for region
#: growing: a scan delivered in parts (trunk, arms, legs as separate meshes) is one body
BRIDGE_GAP = 0.02


def report_progress(progress: Progress, f: float, text: str) -> None:
    if progress is not None:
        progress(f, text)


@dataclass(frozen=True)
class ScanModel:
    """Everything that depends on the scan alone.

    scan      : NormalizedScan (vertices in the internal frame, kept mask, frame)
    edges     : (e, 2) int64 unique edges of the body's faces
    body      : BodySurface (cross-sections the skeleton reads)
    auto_landmarks : name -> Landmark detection proposed; missing : name -> reason for the
                rest (detection only proposes: the rig is built from whatever landmarks the
                session holds)
    analysis  : BodyAnalysis of the detection, or None where it failed outright
    simp_vertices : (k, 3) float64, simp_faces : (m, 3) int64 the simplified body
    adjacency : (k, k) csr vertex adjacency of the simplified body
    full_to_simp : (n,) int64 nearest simplified vertex of each source vertex (-1: dropped)
    source_file, sha256 : str
    """
    scan: NormalizedScan
    edges: np.ndarray
    body: BodySurface
    auto_landmarks: dict
    missing: dict
    analysis: BodyAnalysis | None
    simp_vertices: np.ndarray
    simp_faces: np.ndarray
    adjacency: sp.csr_matrix = field(repr=False)
    full_to_simp: np.ndarray = field(repr=False)
    vertex_tree: cKDTree = field(repr=False)
    kept_index: np.ndarray = field(repr=False)
    vertex_faces: sp.csr_matrix = field(repr=False)
    body_faces: np.ndarray = field(repr=False)
    simp_main: np.ndarray = field(repr=False, default=None)
    source_file: str = ""
    sha256: str = ""
    timings: dict = field(default_factory=dict)

    @property
    def frame(self) -> Frame:
        return self.scan.frame

    @cached_property
    def edge_incidence(self) -> EdgeIncidence:
        """The body's edges and the edges at each scan vertex (what the weights' seam limit
        works on), built on first use."""
        return EdgeIncidence.of_edges(self.edges, len(self.scan.vertices))

    def closest_surface_point(self, point: np.ndarray) -> np.ndarray:
        """(3,) exact closest point on the body's triangles to ``point`` (internal)."""
        x = np.asarray(point, dtype=np.float64)
        _, vi = self.vertex_tree.query(x, k=min(8, len(self.kept_index)))
        verts = self.kept_index[np.atleast_1d(vi)]
        faces = np.unique(self.vertex_faces[verts].indices)
        if faces.size == 0:
            return self.scan.vertices[verts[0]].copy()
        tri = self.scan.vertices[self.body_faces[faces]]
        q = closest_points_on_triangles(x, tri)
        d = np.linalg.norm(q - x, axis=1)
        return q[int(np.argmin(d))]


def ray_surface_hit(model: "ScanModel", origin: np.ndarray, direction: np.ndarray
                    ) -> np.ndarray | None:
    """First point where the ray ``origin + t * direction`` (t > 0) meets the body."""
    return ray_triangles_hit(model.scan.vertices[model.body_faces], origin, direction)


def detect_landmarks(scan: NormalizedScan, edges: np.ndarray, *, progress: Progress = None,
                     crossings: PlaneCrossings | None = None
                     ) -> tuple[BodyAnalysis | None, dict, dict]:
    """Run detection and split what it proposes from what it could not place.

    Returns (analysis or None, name -> Landmark found, name -> reason for the rest).  A body
    whose features detection cannot find is not an error: its landmarks are missing, and the
    operator or a landmark file places them.  crossings : the edges' crossings with the
    horizontal planes, when already computed (see :func:`build_scan_model`).
    """
    try:
        analysis = analyse_body(scan.vertices, edges, scan.kept, scan.height,
                                crossings=crossings)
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


def bridged_adjacency(vertices: np.ndarray, faces: np.ndarray, gap: float) -> sp.csr_matrix:
    """(k, k) vertex adjacency of a mesh, with its separate pieces joined where they come
    within ``gap`` of each other (a scan delivered as several part meshes is one body)."""
    adjacency = vertex_adjacency(len(vertices), faces)
    n_comp, comp = connected_components(adjacency, directed=False)
    if n_comp < 2:
        return adjacency
    pairs = cKDTree(vertices).query_pairs(gap, output_type="ndarray")
    pairs = pairs[comp[pairs[:, 0]] != comp[pairs[:, 1]]]
    if not len(pairs):
        return adjacency
    bridge = sp.coo_matrix((np.ones(2 * len(pairs), dtype=bool),
                            (np.concatenate([pairs[:, 0], pairs[:, 1]]),
                             np.concatenate([pairs[:, 1], pairs[:, 0]]))),
                           shape=adjacency.shape).tocsr()
    return (adjacency + bridge).tocsr()


def build_scan_model(vertices: np.ndarray, faces: np.ndarray, *, units: str | None = None,
                     up: str | None = None, target_triangles: int = DEFAULT_TRIANGLES,
                     source_file: str = "", sha256: str = "",
                     progress: Progress = None) -> ScanModel:
    """The once-per-scan precompute: normalise, cross-sections, simplification and adjacency
    (all from the mesh alone), and the landmarks detection proposes.

    vertices : (n, 3) float64 source frame; faces : (m, 3) int64.
    Raises ScanError for a mesh that is not one body; never for a body whose landmarks
    detection cannot find (see ``ScanModel.missing``).
    """
    t = {}
    t0 = time.perf_counter()
    report_progress(progress, 0.05, "normalising")
    ns = normalize_scan(vertices, faces, units=units, up=up)
    t["normalise"] = time.perf_counter() - t0
    V = ns.vertices
    body_faces = ns.faces[ns.kept[ns.faces].all(axis=1)]
    if len(body_faces) < 100:
        raise ScanError(f"body has only {len(body_faces)} triangles: not a body scan")
    t1 = time.perf_counter()
    edges, fe = mesh_edges(body_faces)
    # detection's slices and the skeleton's cross-sections cut the same horizontal planes,
    # from the body's lowest point: the edges' crossings with them are computed once, for
    # both.  Detection's planes start at the scan's lowest vertex, dropped pieces included
    # (a floor plate below the feet): there they are other planes, cut apart
    spacing = section_spacing(ns.height)
    crossings = horizontal_crossings(V, edges, spacing=spacing)
    lowest = float(V[:, 1].min())
    slice_crossings = crossings if lowest == crossings.origin else \
        horizontal_crossings(V, edges, spacing=spacing, origin=lowest)
    body = BodySurface.build(V, body_faces, edges, ns.height, fe=fe, crossings=crossings)
    t["sections"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    report_progress(progress, 0.25, "finding landmarks")
    analysis, found, missing = detect_landmarks(ns, edges, crossings=slice_crossings)
    t["landmarks"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    report_progress(progress, 0.6, "simplifying")
    kept_index = np.flatnonzero(ns.kept)
    local_faces = kept_faces(body_faces, ns.kept)
    if len(local_faces) > target_triangles * 1.2:
        sv, sf = fast_simplification.simplify(V[kept_index], local_faces.astype(np.int32),
                                              target_count=int(target_triangles))
    else:
        sv, sf = V[kept_index].copy(), local_faces
    sv = np.asarray(sv, dtype=np.float64)
    sf = np.asarray(sf, dtype=np.int64)
    used = np.unique(sf)
    if used.size < len(sv):                        # drop unreferenced vertices
        m = np.full(len(sv), -1, dtype=np.int64)
        m[used] = np.arange(used.size)
        sv, sf = sv[used], m[sf]
    adjacency = bridged_adjacency(sv, sf, BRIDGE_GAP * ns.height)
    simp_main = main_component(adjacency)
    simp_tree = cKDTree(sv)
    _, nearest = simp_tree.query(V[kept_index])
    full_to_simp = np.full(len(V), -1, dtype=np.int64)
    full_to_simp[kept_index] = nearest
    # the body's faces use every kept vertex (but where normalisation kept a loose one):
    # then the body surface's tree is already this one
    vertex_tree = body.tree if np.array_equal(body.point_index, kept_index) else \
        cKDTree(V[kept_index])
    nf = len(body_faces)
    vf = sp.csr_matrix((np.ones(3 * nf, dtype=np.int8),
                        (body_faces.ravel(), np.repeat(np.arange(nf), 3))), shape=(len(V), nf))
    t["simplify"] = time.perf_counter() - t2
    return ScanModel(scan=ns, edges=edges, body=body, auto_landmarks=found, missing=missing,
                     analysis=analysis, simp_vertices=readonly(sv),
                     simp_faces=readonly(sf), adjacency=adjacency, full_to_simp=full_to_simp,
                     vertex_tree=vertex_tree, kept_index=kept_index, vertex_faces=vf,
                     simp_main=simp_main, body_faces=body_faces, source_file=source_file,
                     sha256=sha256, timings=t)


@dataclass(frozen=True)
class RigState:
    """Everything that depends on the landmarks (internal frame).

    landmarks : name -> Landmark; joints, tails : (19, 3); planes : joint -> Plane;
    parts : (k,) int8 body part of each simplified vertex (-1 undecided); forbidden : region
    -> (k,) bool; simp_regions : (k,) int16 labels on the simplified mesh; skin : Skin (per
    source vertex); sections : joint -> what the skeleton measured there (see
    skeleton.place_joints ``record``); stale : see below (:func:`refresh_weights`);
    seams : the seam limit the skin's weights came from (its blend before the limit, kept so
    that an edit recomputes the blend of the regions it touches only), None before the first
    weights
    """
    landmarks: dict
    joints: np.ndarray
    tails: np.ndarray
    planes: dict
    simp_regions: np.ndarray
    skin: Skin
    parts: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, np.int8))
    forbidden: dict = field(repr=False, default_factory=dict)
    sections: dict = field(repr=False, default_factory=dict)
    #: regions whose weights and (u, r, theta) in ``skin`` are not yet recomputed for this
    #: state (``skin.region`` is always current); empty when the skin is whole
    stale: frozenset = frozenset()
    seams: SeamLimit | None = field(repr=False, default=None)

    @property
    def medial_axes(self) -> dict[str, np.ndarray]:
        pos = {k: v.position for k, v in self.landmarks.items()}
        return medial_axes(self.joints, pos)


def missing_landmarks(landmarks: Mapping[str, Landmark]) -> tuple[str, ...]:
    """The landmarks a full rig needs that ``landmarks`` lacks, in LANDMARK_NAMES order."""
    return tuple(n for n in LANDMARK_NAMES if n not in landmarks)


def landmarks_from_model(model: ScanModel, given: Mapping[str, np.ndarray] | None = None
                         ) -> dict[str, Landmark]:
    """The automatic landmarks, with ``given`` ones (internal frame) snapped onto the
    surface and marked manual.  A given landmark overrides the detected one."""
    out = dict(model.auto_landmarks)
    for name, pos in (given or {}).items():
        if name not in LANDMARK_NAMES:
            raise LandmarkError(f"unknown landmark {name!r}: expected one of "
                                f"{', '.join(LANDMARK_NAMES)}")
        p = np.asarray(pos, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise LandmarkError(f"landmark {name!r} must be 3 finite numbers, got {pos!r}")
        out[name] = Landmark(model.closest_surface_point(p), "manual", 1.0)
    return out


def solve_rig(model: ScanModel, landmarks: Mapping[str, Landmark], *,
              previous: RigState | None = None,
              changed: frozenset[str] | None = None,
              weights: bool = True) -> tuple[RigState, frozenset[str], frozenset[str]]:
    """Joints, body parts, planes, regions and weights from a complete set of landmarks.

    With ``previous`` and ``changed`` (names of landmarks that moved), only the joints that
    use those landmarks are re-snapped, only their planes rebuilt and only the regions those
    planes (or the body parts) bound regrown.  With ``weights=False`` (an edit in a drag)
    the weights of the affected regions are left for :func:`refresh_weights` (the state's
    ``stale`` regions); the regions themselves are always current.  Returns (state, products
    recomputed, joints that moved).  Raises LandmarkError naming the landmarks still missing.
    """
    lacking = missing_landmarks(landmarks)
    if lacking:
        raise LandmarkError(
            f"cannot rig without the landmarks {', '.join(lacking)}: place them in "
            "scanrig-gui, or give them with --landmarks FILE")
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
    new_planes = all_planes(joints, tails, pos)
    parts = vertex_parts(model.simp_vertices, joints, pos, part_radii(sections, H))
    forbidden = forbidden_masks(parts)
    if full:
        regrow = GROW_ORDER
        planes = new_planes
    else:
        planes = dict(previous.planes)
        regrow_set: set[str] = set()
        changed_planes: set[str] = set()
        for key, pl in new_planes.items():
            old = previous.planes.get(key)
            if old is None or not (np.array_equal(old.origin, pl.origin) and
                                   np.array_equal(old.normal, pl.normal)):
                planes[key] = pl
                changed_planes.add(key)
                base = key.replace("midline", "thigh")
                regrow_set.update(PLANE_REGIONS.get(base, ()))
        regrow = tuple(r for r in GROW_ORDER if r in regrow_set)
        if any(not np.array_equal(previous.forbidden.get(r), m) for r, m in forbidden.items()):
            # the body parts moved: growing in order is exact only from scratch (a few ms
            # on the simplified mesh)
            regrow = GROW_ORDER
    recomputed = {"landmarks", "joints", "parts"}
    seeds = region_seeds(model.simp_vertices, joints, tails, model.simp_main)
    if full:
        simp = grow_regions(model.simp_vertices, model.adjacency, planes, seeds,
                            forbidden=forbidden, main=model.simp_main)
        recomputed |= {"planes", "regions"}
    elif regrow:
        simp = grow_regions(model.simp_vertices, model.adjacency, planes, seeds,
                            regions=regrow, labels=previous.simp_regions,
                            forbidden=forbidden, main=model.simp_main)
        recomputed |= {"planes", "regions"}
    else:
        simp = previous.simp_regions
        if moved:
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
                     stale=stale, seams=seams)
    return state, frozenset(recomputed), moved


def refresh_weights(model: ScanModel, state: RigState) -> RigState:
    """The state with the weights and (u, r, theta) of its stale regions recomputed (the
    same skin a full solve gives); the state itself when nothing is stale."""
    if not state.stale:
        return state
    skin, seams = compute_skin(model, state.simp_regions, state.joints, state.tails,
                               planes=state.planes, previous=state.skin, affected=state.stale,
                               seams=state.seams)
    return replace(state, skin=skin, stale=frozenset(), seams=seams)


def carry_regions(model: ScanModel, simp_regions: np.ndarray) -> np.ndarray:
    """(n,) int16 region of every source vertex from the simplified mesh's labels (-1 for
    the vertices normalisation dropped)."""
    f2s = model.full_to_simp
    return np.where(f2s >= 0, simp_regions[np.maximum(f2s, 0)], -1).astype(np.int16)


def compute_skin(model: ScanModel, simp_regions: np.ndarray, joints: np.ndarray,
                 tails: np.ndarray, *, planes: Mapping | None = None,
                 previous: Skin | None = None,
                 affected: frozenset[str] | None = None,
                 seams: SeamLimit | None = None) -> tuple[Skin, SeamLimit]:
    """Carry simplified-mesh regions to every source vertex and compute (u, r, theta) and
    blending weights there (with the seam limit along the body's edges,
    :func:`scanrig.rigging.weights.limit_blend`).  With ``previous``, ``affected`` (region
    names) and ``seams`` (the SeamLimit ``previous`` came from), only the vertices in those
    regions (before or after) get new (u, r, theta) and a new blend, and the limit measures
    again only the edges where the blend changed: the same skin as a full computation.
    Returns the Skin and its SeamLimit."""
    V = model.scan.vertices
    region = carry_regions(model, simp_regions)
    edges = model.edge_incidence
    if previous is None or affected is None or seams is None:
        u, r, theta = bone_coordinates(V, region, joints, tails)
        seams, _ = limit_blend(dense_weights(V, region, joints, tails, planes=planes), edges)
        bones, weights = capped_influences(seams.limited.astype(np.float64))
        return Skin(region=region, bones=bones, weights=weights, u=u, r=r, theta=theta), seams
    ids = [JOINT_INDEX[a] for a in affected]
    sel = np.flatnonzero(np.isin(region, ids) | np.isin(previous.region, ids))
    u, r, theta = (np.array(a, dtype=np.float32) for a in (previous.u, previous.r, previous.theta))
    bones, weights = np.array(previous.bones), np.array(previous.weights)
    if sel.size:
        su, sr, st = bone_coordinates(V[sel], region[sel], joints, tails)
        u[sel], r[sel], theta[sel] = su, sr, st
        seams, rows = limit_blend(dense_weights(V[sel], region[sel], joints, tails,
                                                planes=planes), edges, previous=seams, rows=sel)
        bones[rows], weights[rows] = capped_influences(seams.limited[rows].astype(np.float64))
    return Skin(region=region, bones=bones, weights=weights, u=u, r=r, theta=theta), seams


def planes_in_order(planes: Mapping[str, object]) -> tuple:
    """The planes of a state as a tuple, in JOINT_NAMES order (the midline planes last)."""
    return tuple(planes[k] for k in sorted(planes, key=lambda k: (JOINT_INDEX.get(k, 99), k)))


def make_rig(model: ScanModel, state: RigState, *, qa: bool = True) -> Rig:
    """The Rig value of a model and its current state, with its QA warnings (``qa``); a
    state with stale weights has them recomputed first (see :func:`refresh_weights`)."""
    state = refresh_weights(model, state)
    planes = planes_in_order(state.planes)
    rig = Rig(frame=model.frame, vertices=model.scan.vertices, faces=model.scan.faces,
              kept=model.scan.kept, joints=state.joints, tails=state.tails,
              landmarks=dict(state.landmarks), planes=planes, skin=state.skin,
              source_file=model.source_file, source_sha256=model.sha256,
              dropped=dict(model.scan.dropped))
    return with_warnings(rig) if qa else rig
