"""The 3D view: the rig session drawn as layers in a pyvista plotter (``glview.GLPlotter``).

The viewport observes a ``RigSession``.  Every mesh and actor is made once per session and
then updated in place: a change notice only marks layers dirty, and one zero-delay
single-shot timer rewrites the dirty layers' point (or colour) arrays in dependency order and
renders once, so a burst of events in one event-loop turn costs one render.  Nothing is
rebuilt per frame: the scan keeps its points, its normals (computed once: the scan does not
move while landmarks are edited) and its region array, whose colours come from a lookup
table; the skeleton is one mesh of bone tubes and joint balls, the planes one mesh of discs,
the landmarks one mesh of spheres (one per landmark name, collapsed while the landmark is
missing).  Only a change of how many planes or axis points there are rebuilds that one mesh
(when the rig first appears).  Everything is drawn in the session's internal frame (metres,
+Y up, subject facing +Z, the subject's left on +X).

Layers (``LAYERS``, drawing order): ``scan`` (surface coloured by region), ``planes``
(separating planes as translucent discs coloured by kind), ``axes`` (medial axes),
``skeleton`` (bones and joints, drawn over the body) and ``landmarks`` (spheres on the
surface: auto, manual and QA-doubted ones look different).  While the session has no
rig yet (``session.rig is None``: landmarks missing) the scan and the placed landmarks are
drawn, and the skeleton and planes appear with the rig.

Speed under software GL (Mesa llvmpipe): the view is a native GL window, not composed by
Qt (``scanrig_gui.glview``); order-independent transparency is off (it costs more than the
whole scene at 1600x1000) unless the scan itself is made translucent; the background is
plain; a consistently wound scan's back faces are culled (not in a posed frame of a scan
that fuses limbs that part, whose webs fold and would show as holes); one headlight.
"""
from __future__ import annotations

import numpy as np
import pyvista as pv
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkLookupTable
from vtkmodules.vtkCommonDataModel import vtkStaticCellLocator
from vtkmodules.vtkRenderingCore import vtkCellPicker, vtkRenderer

from scanrig.geometry import locality_order, outward_oriented, vertex_normals
from scanrig.rigging.mapping import limbs_joined
from scanrig.rigging.skeleton import bone_tails
from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT_INDEX, LANDMARK_NAMES

from .glview import GLPlotter

LAYERS: tuple[str, ...] = ("scan", "planes", "axes", "skeleton", "landmarks")
#: layers drawn only in the rest pose (they are not skinned when a motion frame is shown)
POSED_HIDDEN: frozenset[str] = frozenset({"planes", "axes", "landmarks"})
#: layers that exist only once the session has a rig
NEEDS_RIG: frozenset[str] = frozenset({"planes", "skeleton"})
#: the meshes each layer draws (the planes' rims go over the body, their fill under it)
LAYER_PARTS: dict[str, tuple[str, ...]] = {"planes": ("planes", "plane_rims")}
LAYER_TITLES: dict[str, str] = {"scan": "Scan and regions", "planes": "Separating planes",
                                "axes": "Medial axes", "skeleton": "Skeleton",
                                "landmarks": "Landmarks"}

#: (19, 3) uint8, one colour per region (JOINT_NAMES order); left side cool, right side warm
REGION_COLOURS = np.array([
    (205, 140, 85), (232, 185, 120), (240, 215, 160), (180, 160, 205), (245, 200, 180),
    (140, 200, 235), (70, 135, 215), (95, 200, 175), (35, 115, 120),
    (245, 160, 160), (215, 75, 85), (245, 140, 60), (150, 55, 70),
    (110, 180, 85), (185, 225, 120), (60, 115, 55),
    (160, 110, 200), (210, 175, 235), (105, 65, 150),
], dtype=np.uint8)
DROPPED_COLOUR = np.array((150, 150, 150), np.uint8)
BACKGROUND = (0.24, 0.25, 0.29)

PLANE_COLOURS: dict[str, tuple[int, int, int]] = {
    "bisector": (40, 90, 255), "shoulder": (255, 0, 200), "three_fifths": (255, 150, 0),
    "jaw": (40, 200, 90)}
OTHER_PLANE_COLOUR = (235, 235, 235)     # any other kind (e.g. the legs' midline)
PLANE_OPACITY = 0.45
AXIS_COLOUR = (0.47, 1.0, 0.0)
BONE_COLOUR = (25, 25, 25)
JOINT_COLOUR = (15, 15, 15)

LANDMARK_COLOURS: dict[str, tuple[int, int, int]] = {
    "auto": (255, 255, 255), "manual": (0, 225, 255), "low": (255, 25, 25),
    "selected": (255, 255, 0)}
LANDMARK_RADIUS = 0.016          # metres, at a body height of 1.75 m
JOINT_RADIUS = 0.012
BONE_RADIUS = 0.005
BONE_SIDES = 8

#: camera presets: direction from the body to the camera, and the camera's up
CAMERA_PRESETS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)), "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "left": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), "right": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0))}
VIEW_ANGLE = 30.0                # degrees, vertical
FRAME_MARGIN = 1.12              # the framed body's extent times this fills the view
#: radius (fraction of the body scale, metres at 1.75 m) of the patch whose mean normal says
#: where a landmark faces
FACING_PATCH = 0.03

#: disc radius (metres, for a 1.75 m body) of the separating plane at each joint
_PLANE_RADIUS = {"hips": 0.2, "lowertrunk": 0.2, "uppertrunk": 0.22, "neck": 0.1, "head": 0.12,
                 "shoulder": 0.13, "upperarm": 0.1, "lowerarm": 0.07, "hand": 0.06,
                 "thigh": 0.15, "calf": 0.09, "foot": 0.08}


def plane_radius(joint: str, scale: float = 1.0) -> float:
    """Disc radius for the plane at ``joint`` (metres), scaled by body height / 1.75 m."""
    return scale * _PLANE_RADIUS.get(joint.split("_", 1)[-1], 0.1)


_SPHERE = pv.Sphere(radius=1.0, theta_resolution=14, phi_resolution=10)
SPHERE_POINTS = np.asarray(_SPHERE.points, np.float64)          # (p, 3) unit sphere
SPHERE_FACES = np.asarray(_SPHERE.regular_faces, np.int64)      # (t, 3)


def sphere_points(centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Points of ``k`` spheres, sphere after sphere: (k * p, 3) float64.

    centres : (k, 3) float64, radii : (k,) float64 (0 collapses a sphere to its centre)
    """
    centres = np.asarray(centres, float).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, float), (len(centres),))
    return (SPHERE_POINTS[None] * radii[:, None, None] + centres[:, None]).reshape(-1, 3)


def sphere_faces(k: int) -> np.ndarray:
    """Triangles of ``k`` spheres laid out as by :func:`sphere_points`: (k * t, 3) int64."""
    return (SPHERE_FACES[None] + (np.arange(k) * len(SPHERE_POINTS))[:, None, None]).reshape(-1, 3)


def spheres(centres: np.ndarray, radii: np.ndarray) -> pv.PolyData:
    """One mesh of ``k`` spheres; cell array ``index`` (k,) says which sphere a cell is in.

    centres : (k, 3) float64, radii : (k,) float64
    """
    centres = np.asarray(centres, float).reshape(-1, 3)
    mesh = (pv.PolyData.from_regular_faces(sphere_points(centres, radii),
                                           sphere_faces(len(centres)))
            if len(centres) else pv.PolyData())
    mesh.cell_data["index"] = np.repeat(np.arange(len(centres)), len(SPHERE_FACES))
    return mesh


def polylines(lines: list[np.ndarray]) -> pv.PolyData:
    """One mesh of polylines; lines : list of (k_i, 3) float64."""
    lines = [np.asarray(p, float).reshape(-1, 3) for p in lines if len(p) >= 2]
    if not lines:
        return pv.PolyData()
    pts = np.concatenate(lines)
    sizes = np.array([len(p) for p in lines])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    cells = np.concatenate([np.concatenate([[n], s + np.arange(n)]) for n, s in zip(sizes, starts)])
    return pv.PolyData(pts, lines=cells)


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (k, 3) each, orthogonal to each other and to each row of normals."""
    n = np.asarray(normals, float).reshape(-1, 3)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    ref = np.where((np.abs(n[:, 0]) < 0.9)[:, None], (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    a = np.cross(n, ref)
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    return a, np.cross(n, a)


_DISC_SIDES = 36
_RING = np.stack([np.cos(np.linspace(0.0, 2 * np.pi, _DISC_SIDES, endpoint=False)),
                  np.sin(np.linspace(0.0, 2 * np.pi, _DISC_SIDES, endpoint=False))], axis=1)


def _disc_rims(planes, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The rim of each plane's disc: (k, s, 3) float64 points and (k, 3) uint8 colours."""
    planes = list(planes)
    if not planes:
        return np.zeros((0, _DISC_SIDES, 3)), np.zeros((0, 3), np.uint8)
    origins = np.array([p.origin for p in planes], float)
    a, b = _frames(np.array([p.normal for p in planes], float))
    radii = np.array([plane_radius(p.joint, scale) for p in planes])
    rims = origins[:, None] + radii[:, None, None] * (
        _RING[None, :, :1] * a[:, None] + _RING[None, :, 1:] * b[:, None])
    colours = np.array([PLANE_COLOURS.get(p.kind, OTHER_PLANE_COLOUR) for p in planes], np.uint8)
    return rims, colours


def _disc_faces(k: int) -> np.ndarray:
    """Triangle fans of ``k`` discs stored as centre then rim: (k * s, 3) int64."""
    base = (np.arange(k) * (_DISC_SIDES + 1))[:, None]
    i = np.arange(_DISC_SIDES)[None]
    return np.stack([np.broadcast_to(base, (k, _DISC_SIDES)), base + 1 + i,
                     base + 1 + (i + 1) % _DISC_SIDES], axis=2).reshape(-1, 3)


def _disc_points(planes, rims: np.ndarray) -> np.ndarray:
    centres = np.array([p.origin for p in planes], float).reshape(-1, 1, 3)
    return np.concatenate([centres, rims], axis=1).reshape(-1, 3)


def discs(planes, scale: float) -> pv.PolyData:
    """One mesh of discs (triangle fans), one per ``scanrig.rig.Plane``.

    Cell array ``rgb`` (m, 3) uint8 colours each disc by its plane's kind.
    """
    rims, colours = _disc_rims(planes, scale)
    if not len(rims):
        return pv.PolyData()
    mesh = pv.PolyData.from_regular_faces(_disc_points(list(planes), rims), _disc_faces(len(rims)))
    mesh.cell_data["rgb"] = np.repeat(colours, _DISC_SIDES, axis=0)
    return mesh


def disc_rims(planes, scale: float) -> pv.PolyData:
    """The discs' rims as closed polylines, coloured by kind (cell array ``rgb``)."""
    rims, colours = _disc_rims(planes, scale)
    mesh = polylines([np.concatenate([r, r[:1]]) for r in rims])
    if len(rims):
        mesh.cell_data["rgb"] = colours
    return mesh


def region_colours(region: np.ndarray) -> np.ndarray:
    """region : (n,) int16 -> (n, 3) uint8 vertex colours (grey where -1)."""
    region = np.asarray(region)
    out = np.empty((len(region), 3), np.uint8)
    ok = (region >= 0) & (region < len(REGION_COLOURS))
    out[ok] = REGION_COLOURS[region[ok]]
    out[~ok] = DROPPED_COLOUR
    return out


def region_lookup_table() -> vtkLookupTable:
    """Region index -> colour: entry 0 is -1 (no region, grey), entry i + 1 region i, for the
    scalar range (-1.5, len(REGION_COLOURS) - 0.5), so every integer sits mid-bin."""
    lut = vtkLookupTable()
    lut.SetNumberOfTableValues(len(REGION_COLOURS) + 1)
    lut.SetTableRange(-1.5, len(REGION_COLOURS) - 0.5)
    for i, rgb in enumerate(np.concatenate([DROPPED_COLOUR[None], REGION_COLOURS])):
        lut.SetTableValue(i, *(rgb / 255.0), 1.0)
    lut.SetBelowRangeColor(*(DROPPED_COLOUR / 255.0), 1.0)
    lut.SetAboveRangeColor(*(DROPPED_COLOUR / 255.0), 1.0)
    lut.UseBelowRangeColorOn()
    lut.UseAboveRangeColorOn()
    lut.Build()
    return lut


def landmark_style(info, selected: bool, doubted: bool = False
                   ) -> tuple[tuple[int, int, int], float]:
    """Colour and radius factor of one ``scanrig.rig.Landmark``; ``doubted``: the QA warns
    about it (``session.doubted_landmarks``), drawn red and larger."""
    if selected:
        return LANDMARK_COLOURS["selected"], 1.35
    if info.source == "manual":
        return LANDMARK_COLOURS["manual"], 1.0
    if doubted:
        return LANDMARK_COLOURS["low"], 1.6
    return LANDMARK_COLOURS["auto"], 1.0


# ------------------------------------------------------------------------ skeleton geometry
def _bone_segments() -> tuple[np.ndarray, np.ndarray]:
    """Bone tubes as (from, to) indices into ``concatenate([joints, tails])`` (38, 3): one
    per child joint, plus the tail of every joint with no child and a named tail."""
    n = len(JOINT_NAMES)
    children = {p for p in JOINT_PARENT_INDEX if p >= 0}
    seg = [(p, i) for i, p in enumerate(JOINT_PARENT_INDEX) if p >= 0]
    seg += [(i, n + i) for i, name in enumerate(JOINT_NAMES)
            if i not in children and BONE_TAIL.get(name)]
    seg = np.array(seg, np.int64)
    return seg[:, 0], seg[:, 1]


SEGMENT_FROM, SEGMENT_TO = _bone_segments()


def tube_faces(k: int, sides: int = BONE_SIDES) -> np.ndarray:
    """Side triangles of ``k`` open tubes stored as (start ring, end ring) each:
    (k * 2 * sides, 3) int64."""
    j = np.arange(sides)
    jn = (j + 1) % sides
    one = np.concatenate([np.stack([j, jn, sides + j], 1),
                          np.stack([jn, sides + jn, sides + j], 1)])
    return (one[None] + (np.arange(k) * 2 * sides)[:, None, None]).reshape(-1, 3)


def tube_points(starts: np.ndarray, ends: np.ndarray, radius: float,
                sides: int = BONE_SIDES) -> np.ndarray:
    """Rings of ``k`` tubes from ``starts`` to ``ends`` (k, 3): (k * 2 * sides, 3) float64.
    A zero-length tube collapses to a ring around its point."""
    a, b = _frames(np.asarray(ends, float) - np.asarray(starts, float))
    angle = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = radius * (np.cos(angle)[None, :, None] * a[:, None] +
                     np.sin(angle)[None, :, None] * b[:, None])             # (k, s, 3)
    return np.concatenate([starts[:, None] + ring, ends[:, None] + ring], axis=1).reshape(-1, 3)


def skeleton_points(joints: np.ndarray, tails: np.ndarray, scale: float) -> np.ndarray:
    """Bone tubes then joint balls of the skeleton mesh: (q, 3) float64.

    joints, tails : (19, 3) float64 internal frame
    """
    ends = np.concatenate([np.asarray(joints, float), np.asarray(tails, float)])
    bones = tube_points(ends[SEGMENT_FROM], ends[SEGMENT_TO], BONE_RADIUS * scale)
    return np.concatenate([bones, sphere_points(joints, np.full(len(joints), JOINT_RADIUS * scale))])


def skeleton_mesh(joints: np.ndarray, tails: np.ndarray, scale: float) -> pv.PolyData:
    """The skeleton as one mesh with fixed topology; cell array ``rgb``."""
    k = len(SEGMENT_FROM)
    n_bone_points = k * 2 * BONE_SIDES
    faces = np.concatenate([tube_faces(k), sphere_faces(len(joints)) + n_bone_points])
    mesh = pv.PolyData.from_regular_faces(skeleton_points(joints, tails, scale), faces)
    n_bone_cells = k * 2 * BONE_SIDES
    rgb = np.empty((len(faces), 3), np.uint8)
    rgb[:n_bone_cells] = BONE_COLOUR
    rgb[n_bone_cells:] = JOINT_COLOUR
    mesh.cell_data["rgb"] = rgb
    return mesh


def scan_arrays(session) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64 internal, faces (m, 3) int64, kept (n,) bool) of the scan:
    ``session.mesh`` (always there), else the rig's own arrays."""
    mesh = getattr(session, "mesh", None)
    if mesh is not None:
        vertices, faces, kept = mesh
    else:
        rig = session.rig
        vertices, faces, kept = rig.vertices, rig.faces, rig.kept
    return np.asarray(vertices), np.asarray(faces), np.asarray(kept, bool)


def session_has_rig(session) -> bool:
    """Whether ``session`` has a rig, without asking for ``session.rig`` (whose QA runs once
    per edit when first asked for: a drag step must not pay for it)."""
    complete = getattr(session, "complete", None)
    return bool(complete) if complete is not None else session.rig is not None


def rest_skeleton(session) -> tuple[np.ndarray, np.ndarray] | None:
    """(joints, tails), (19, 3) float64 internal each, of the session's rig (None without
    one), from its joints and landmarks as the pipeline makes them (``bone_tails``), so
    that a drag step does not ask for ``session.rig``."""
    if not session_has_rig(session):
        return None
    if getattr(session, "complete", None) is None:         # an older session: no lazy QA
        return np.asarray(session.rig.joints), np.asarray(session.rig.tails)
    joints = session.joints
    internal = session.frame.to_internal(np.array([joints[n] for n in JOINT_NAMES], float))
    positions = {n: np.asarray(l.position, float) for n, l in session.landmark_info.items()}
    return internal, bone_tails(internal, positions)


def _write(array: np.ndarray, values: np.ndarray) -> None:
    """Write ``values`` into the VTK-backed ``array`` (same shape) in place."""
    np.copyto(np.asarray(array), np.asarray(values).reshape(np.shape(array)), casting="unsafe")


class Viewport(QWidget):
    """The rig drawn as togglable layers; redraws dirty layers on one single-shot timer."""

    redrawn = Signal(frozenset)        # the layers just redrawn
    surface_picked = Signal(object)    # (3,) float64 internal point clicked in pick mode

    REDRAW_MS = 0                      # one render per event-loop turn
    CLICK_PIXELS = 3.0                 # a press that moves less than this is a click
    PICK_PRIORITY = 20.0               # above the landmark handles' observers

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        # one headlight: the light kit's five lights cost about a quarter of a frame under
        # llvmpipe (measured at 1600x1000: 68 -> 54 ms a render, p50)
        self.plotter = GLPlotter(self, lighting="none")
        self.plotter.add_light(pv.Light(light_type="headlight"))
        # a plain background: a gradient is one more full-view shaded quad per frame
        # (12 ms of llvmpipe CPU at 1600x1000)
        self.plotter.set_background(BACKGROUND)
        self.plotter.enable_trackball_style()
        self.plotter.renderer.SetUseOIT(False)      # see the module's docstring
        # pyvista's and VTK's single-key shortcuts ('q' closes the view, 'w' wireframe...)
        # have no place in an editor (the window's View menu has "Reset view", R)
        self.plotter.iren.clear_key_event_callbacks()
        iren = self.plotter.iren.interactor
        self._char_tag = iren.AddObserver("CharEvent", self._swallow_char, 100.0)
        self._pick_tags = [iren.AddObserver(ev, getattr(self, f"_on_{ev}"), self.PICK_PRIORITY)
                           for ev in ("LeftButtonPressEvent", "LeftButtonReleaseEvent")]
        # a press the camera style takes grabs the mouse focus: its release then reaches only
        # the style, which ends its interaction; a pick-mode click is seen there
        iren.GetInteractorStyle().AddObserver(
            "EndInteractionEvent", lambda _obj, event: self._on_LeftButtonReleaseEvent(iren, event))
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.plotter.container)

        # skeleton and medial axes lie inside the body: draw them in an overlay renderer
        # that shares the camera, so they show through the opaque scan.
        self.overlay = vtkRenderer()
        self.overlay.SetLayer(1)
        self.overlay.InteractiveOff()
        self.overlay.SetUseOIT(False)
        rw = self.plotter.render_window
        rw.SetNumberOfLayers(2)
        rw.AddRenderer(self.overlay)

        self.session = None
        self.pose: tuple[np.ndarray, np.ndarray] | None = None    # (joints, tails) posed
        self.rest_vertices: np.ndarray | None = None              # (n, 3) float32 rest scan
        self.rest_normals: np.ndarray | None = None               # (n, 3) float32 rest normals
        #: (n,) int: the scan mesh's row r is scan vertex vertex_order[r] (a skinning plan's
        #: order while a posed frame in that order is shown); None: the scan's own order
        self.vertex_order: np.ndarray | None = None
        self._scan_faces: np.ndarray | None = None                # (3m,) rest connectivity
        self.selected: str | None = None
        self.pick_mode = False
        self.scan_opacity = 1.0
        self.body_scale = 1.0
        self.landmark_names: list[str] = list(LANDMARK_NAMES)
        self.meshes: dict[str, pv.PolyData] = {}
        self.actors: dict[str, list] = {}
        self.visible: dict[str, bool] = {name: True for name in LAYERS}
        self.renders = 0                                # renders so far (tests, benchmark)
        self._has_rig = False
        self._dirty: set[str] = set()
        self._dirty_landmarks: set[str] | None = None   # None: all of them
        self._render_wanted = False
        self._press: tuple[int, int] | None = None
        self._rest_camera = None
        self._lut = region_lookup_table()
        self._picker = vtkCellPicker()                  # the scan's surface
        self._picker.PickFromListOn()
        self._picker.SetTolerance(0.0)
        self._locator_for = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(self.REDRAW_MS)
        self._timer.timeout.connect(self.redraw)
        self._legend = self.plotter.add_text(
            "planes: blue bisector, magenta shoulder, orange 3/5, green jaw, white other\n"
            "landmarks: white auto, cyan manual, red doubted by the QA; skeleton black",
            position="lower_left", font_size=9, color="white")

    # -- session -------------------------------------------------------------------------------
    def set_session(self, session) -> None:
        """Show ``session`` (or nothing for None): build every layer and frame the body."""
        if self.session is not None:
            self.session.unsubscribe(self.on_change)
        self.session = session
        self.selected = None
        self.pose = None
        self.vertex_order = None
        self._rest_camera = None
        self._timer.stop()
        self._dirty.clear()
        self._render_wanted = False
        for actors in self.actors.values():
            for actor, renderer in actors:
                renderer.RemoveActor(actor)
        self.actors.clear()
        self.meshes.clear()
        self._locator_for = None
        self._picker.InitializePickList()
        self._picker.RemoveAllLocators()
        if session is None:
            self.rest_vertices = self.rest_normals = None
            self.render()
            return
        session.subscribe(self.on_change)
        vertices, faces, kept = scan_arrays(session)
        self.body_scale = self._body_scale(vertices, kept)   # the scan is fixed per session
        self._build_actors(vertices, faces)
        self.reset_camera()

    @staticmethod
    def _body_scale(vertices: np.ndarray, kept: np.ndarray) -> float:
        """Body height / 1.75 m (sizes of spheres and discs follow it)."""
        y = np.asarray(vertices)[np.asarray(kept), 1]
        return float(np.clip((y.max() - y.min()) / 1.75, 0.3, 3.0)) if len(y) else 1.0

    def on_change(self, change) -> None:
        """Session change notice: mark the layers it touches dirty and start the timer."""
        has_rig = self.session is not None and session_has_rig(self.session)
        if has_rig != self._has_rig:             # the rig appeared (or went): every layer
            self._has_rig = has_rig
            self._dirty.update(LAYERS)
            self._dirty_landmarks = None
            self._apply_visibility()
        if change.landmarks:
            self._dirty.update(("landmarks", "axes"))
            self._mark_landmarks(change.landmarks)
        if change.joints or change.landmarks:
            self._dirty.update(("skeleton", "planes"))
        if change.regions_changed:
            self._dirty.add("scan")
        self.mark_dirty()

    def _mark_landmarks(self, names) -> None:
        if self._dirty_landmarks is not None:
            self._dirty_landmarks.update(names)

    def mark_dirty(self, *layers: str) -> None:
        """Layers to redraw at the end of this event-loop turn."""
        self._dirty.update(layers)
        if "landmarks" in layers:
            self._dirty_landmarks = None
        if self._dirty and not self._timer.isActive():
            self._timer.start()

    def request_render(self) -> None:
        """Render at the end of this event-loop turn (once, whatever asks)."""
        self._render_wanted = True
        if not self._timer.isActive():
            self._timer.start()

    def redraw(self) -> frozenset:
        """Update the dirty layers in place (in LAYERS order) and render once."""
        self._timer.stop()
        dirty, self._dirty = frozenset(self._dirty), set()
        wanted, self._render_wanted = self._render_wanted, False
        if self.session is None or not (dirty or wanted):
            return frozenset()
        if "scan" in self.meshes:
            for layer in LAYERS:
                if layer in dirty:
                    self._update_layer(layer)
        self._dirty_landmarks = set()
        self.render()
        if dirty:
            self.redrawn.emit(dirty)
        return dirty

    # -- layers --------------------------------------------------------------------------------
    def _build_actors(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        session = self.session
        self._has_rig = session_has_rig(session)
        # own float32 copies: the scan is posed in place during playback, and the session's
        # arrays must stay as they are
        faces = np.asarray(faces, np.int64)
        self.rest_vertices = np.array(vertices, np.float32)
        self.rest_normals = vertex_normals(np.asarray(vertices, np.float64),
                                           faces).astype(np.float32)
        # the triangles in an order that keeps neighbours together (each cell is still one
        # of the scan's triangles; nothing reads the cells' order): the rasteriser's vertex
        # cache then holds, whatever order the scan's file had
        scan = pv.PolyData.from_regular_faces(self.rest_vertices.copy(),
                                              faces[locality_order(vertices, faces)])
        scan.point_data["Normals"] = self.rest_normals.copy()
        scan.GetPointData().SetActiveNormals("Normals")
        scan.point_data["region"] = np.array(session.vertex_regions, np.int16)
        self.meshes["scan"] = scan
        self._scan_faces = vtk_to_numpy(scan.GetPolys().GetConnectivityArray()).copy()
        self.meshes["landmarks"] = self._new_landmark_mesh()
        self.meshes["skeleton"] = pv.PolyData()
        self.meshes["planes"] = pv.PolyData()
        self.meshes["plane_rims"] = pv.PolyData()
        self.meshes["axes"] = pv.PolyData()
        for layer in ("planes", "axes", "skeleton", "landmarks"):
            self._update_layer(layer)
        main, over = self.plotter.renderer, self.overlay
        self.scan_actor = self._add("scan", "scan", main, colours=None, smooth=True,
                                    ambient=0.25, diffuse=0.8, specular=0.1)
        # back faces face inwards on a consistently wound scan: culling them halves what
        # the rasteriser draws (not on a scan whose winding would then lose visible faces).
        # In a pose too, unless the scan joins limbs that part (touching thighs, a forearm
        # against the trunk): there the posed skin stretches a web whose triangles turn
        # over, and culled they are holes (show_pose then draws back faces, lit two-sided)
        self._cull_at_rest = outward_oriented(vertices, faces)
        self.scan_actor.prop.SetBackfaceCulling(self._cull_at_rest)
        mapper = self.scan_actor.mapper
        mapper.SetLookupTable(self._lut)
        mapper.SetScalarModeToUsePointFieldData()
        mapper.SelectColorArray("region")
        mapper.SetColorModeToMapScalars()
        mapper.SetUseLookupTableScalarRange(True)
        mapper.InterpolateScalarsBeforeMappingOff()
        mapper.ScalarVisibilityOn()
        self._add("planes", "planes", main, opacity=PLANE_OPACITY, lit=False)
        self._add("planes", "plane_rims", over, line_width=2, lit=False)
        self._add("axes", "axes", over, colours=None, colour=AXIS_COLOUR, line_width=2)
        self._add("skeleton", "skeleton", over)
        self.handle_actor = self._add("landmarks", "landmarks", main, smooth=True, ambient=0.3)
        self._dirty_landmarks = set()
        self.set_scan_opacity(self.scan_opacity)

    def _add(self, layer: str, part: str, renderer, *, colours: str | None = "cell",
             colour: tuple[float, float, float] = (1.0, 1.0, 1.0), opacity: float = 1.0,
             line_width: float | None = None, lit: bool = True, smooth: bool = False,
             **lighting: float) -> pv.Actor:
        """An actor for mesh ``part`` of ``layer``, coloured by its ``rgb`` array (per cell or
        per point) or, with ``colours=None``, all in ``colour``."""
        actor = pv.Actor(mapper=pv.DataSetMapper(self.meshes[part]))
        mapper = actor.mapper
        mapper.scalar_visibility = colours is not None
        if colours is not None:
            mapper.SetColorModeToDirectScalars()
            if colours == "cell":
                mapper.SetScalarModeToUseCellFieldData()
            else:
                mapper.SetScalarModeToUsePointFieldData()
            mapper.SelectColorArray("rgb")
        prop = actor.prop
        prop.color = colour
        prop.opacity = opacity
        prop.lighting = lit
        if line_width is not None:
            prop.line_width = line_width
        if smooth:
            prop.interpolation = "gouraud"
        for key, value in lighting.items():
            setattr(prop, key, value)
        actor.visibility = self._shown(layer)
        renderer.AddActor(actor)
        self.actors.setdefault(layer, []).append((actor, renderer))
        return actor

    def _update_layer(self, layer: str) -> None:
        """Bring ``layer``'s meshes up to date with the session, in place."""
        if layer == "scan":
            scan = self.meshes["scan"]
            regions = np.asarray(self.session.vertex_regions)
            if self.vertex_order is not None:
                regions = regions[self.vertex_order]
            _write(scan.point_data["region"], regions)
            scan.GetPointData().GetArray("region").Modified()
        elif layer == "landmarks":
            self._update_landmarks()
        elif layer == "skeleton":
            self._update_skeleton()
        elif layer == "planes":
            self._update_planes()
        elif layer == "axes":
            self._update_axes()

    @staticmethod
    def _set_points(mesh: pv.PolyData, points: np.ndarray) -> bool:
        """Write ``points`` into ``mesh``'s point array in place; False if the count differs."""
        if mesh.n_points != len(points) or mesh.n_points == 0:
            return False
        _write(mesh.points, points)
        mesh.GetPoints().Modified()
        return True

    def _replace(self, name: str, new: pv.PolyData) -> None:
        """Give mesh ``name`` new topology (only when its size changes, not per frame)."""
        mesh = self.meshes[name]
        mesh.copy_from(new, deep=True)
        mesh.Modified()

    def _update_skeleton(self) -> None:
        rest = rest_skeleton(self.session) if self.pose is None else self.pose
        if rest is None:
            return                                   # hidden until the rig exists
        joints, tails = rest
        points = skeleton_points(np.asarray(joints), np.asarray(tails), self.body_scale)
        if not self._set_points(self.meshes["skeleton"], points):
            self._replace("skeleton", skeleton_mesh(np.asarray(joints), np.asarray(tails),
                                                    self.body_scale))

    def _update_planes(self) -> None:
        planes = list(self.session.planes) if self._has_rig else []
        rims, colours = _disc_rims(planes, self.body_scale)
        fill, rim = self.meshes["planes"], self.meshes["plane_rims"]
        if planes and fill.n_cells == len(planes) * _DISC_SIDES:
            self._set_points(fill, _disc_points(planes, rims))
            _write(fill.cell_data["rgb"], np.repeat(colours, _DISC_SIDES, axis=0))
            fill.GetCellData().GetArray("rgb").Modified()
            self._set_points(rim, np.concatenate([rims, rims[:, :1]], axis=1).reshape(-1, 3))
            _write(rim.cell_data["rgb"], colours)
            rim.GetCellData().GetArray("rgb").Modified()
        elif planes or fill.n_cells:
            self._replace("planes", discs(planes, self.body_scale))
            self._replace("plane_rims", disc_rims(planes, self.body_scale))

    def _update_axes(self) -> None:
        axes = [np.asarray(a, float).reshape(-1, 3)
                for a in getattr(self.session, "medial_axes", {}).values()]
        axes = [a for a in axes if len(a) >= 2]
        mesh = self.meshes["axes"]
        points = np.concatenate(axes) if axes else np.zeros((0, 3))
        if mesh.n_lines == len(axes) and self._set_points(mesh, points):
            return
        if len(points) or mesh.n_points:
            self._replace("axes", polylines(axes))

    def _new_landmark_mesh(self) -> pv.PolyData:
        """One sphere per landmark name (LANDMARK_NAMES, then any other name the session
        has), all collapsed until drawn; cell arrays ``index`` and ``rgb``."""
        info = self.session.landmark_info
        self.landmark_names = list(LANDMARK_NAMES) + sorted(set(info) - set(LANDMARK_NAMES))
        k = len(self.landmark_names)
        mesh = pv.PolyData.from_regular_faces(np.zeros((k * len(SPHERE_POINTS), 3)),
                                              sphere_faces(k))
        mesh.cell_data["index"] = np.repeat(np.arange(k), len(SPHERE_FACES))
        mesh.cell_data["rgb"] = np.zeros((mesh.n_cells, 3), np.uint8)
        self._dirty_landmarks = None
        return mesh

    def _update_landmarks(self) -> None:
        """Move, size and colour the landmarks marked dirty (all of them after a reset)."""
        info = self.session.landmark_info
        if set(info) - set(self.landmark_names):          # a landmark name never seen
            self._replace("landmarks", self._new_landmark_mesh())
        names = self.landmark_names if self._dirty_landmarks is None else \
            [n for n in self.landmark_names if n in self._dirty_landmarks]
        for name in names:
            self._draw_landmark(name, info.get(name))

    def _draw_landmark(self, name: str, landmark, position: np.ndarray | None = None) -> None:
        """Write landmark ``name``'s sphere (at ``position`` if given, else its own; collapsed
        when ``landmark`` is None, i.e. missing) into the landmark mesh in place."""
        mesh = self.meshes["landmarks"]
        i = self.landmark_names.index(name)
        p, t = len(SPHERE_POINTS), len(SPHERE_FACES)
        points = np.asarray(mesh.points)
        if landmark is None:                          # missing: a sphere of radius 0
            colour, radius = LANDMARK_COLOURS["auto"], 0.0
            centre = np.zeros(3)
        else:
            colour, factor = landmark_style(landmark, name == self.selected,
                                            name in self.session.doubted_landmarks)
            radius = factor * LANDMARK_RADIUS * self.body_scale
            centre = np.asarray(landmark.position if position is None else position, float)
        points[i * p:(i + 1) * p] = SPHERE_POINTS * radius + centre
        mesh.GetPoints().Modified()
        rgb = np.asarray(mesh.cell_data["rgb"])
        rgb[i * t:(i + 1) * t] = colour
        mesh.GetCellData().GetArray("rgb").Modified()

    def move_handle(self, name: str, point: np.ndarray) -> None:
        """Draw landmark ``name``'s sphere at internal ``point`` at once (the dragged sphere
        follows the cursor before the session's edit returns)."""
        if self.session is None or "landmarks" not in self.meshes:
            return
        info = self.session.landmark_info
        if name not in self.landmark_names:
            return
        landmark = info.get(name)
        if landmark is None:
            from scanrig.rig import Landmark
            landmark = Landmark(np.asarray(point, float), "manual", 1.0)
        self._draw_landmark(name, landmark, np.asarray(point, float))
        self.request_render()

    def sphere_centre(self, name: str) -> np.ndarray:
        """(3,) centre of landmark ``name``'s sphere as drawn."""
        p = len(SPHERE_POINTS)
        i = self.landmark_names.index(name)
        return np.asarray(self.meshes["landmarks"].points)[i * p:(i + 1) * p].mean(axis=0)

    # -- view ----------------------------------------------------------------------------------
    def set_layer_visible(self, layer: str, visible: bool) -> None:
        self.visible[layer] = bool(visible)
        self._apply_visibility()
        self.request_render()

    def _shown(self, layer: str) -> bool:
        if layer in NEEDS_RIG and not self._has_rig and self.pose is None:
            return False
        return self.visible[layer] and not (self.pose is not None and layer in POSED_HIDDEN)

    def _apply_visibility(self) -> None:
        for layer, actors in self.actors.items():
            for actor, _ in actors:
                actor.visibility = self._shown(layer)

    def set_scan_opacity(self, alpha: float) -> None:
        """Scan opacity in [0.05, 1]; below 1 the landmarks behind the body can be grabbed
        through it (and order-independent transparency keeps the see-through body right)."""
        self.scan_opacity = float(np.clip(alpha, 0.05, 1.0))
        translucent = self.scan_opacity < 1.0
        self.plotter.renderer.SetUseOIT(translucent)
        if "scan" in self.actors:
            self.scan_actor.prop.opacity = self.scan_opacity
            self.request_render()

    def set_pick_mode(self, on: bool) -> None:
        """While on, a click (press and release without moving) on the scan emits
        ``surface_picked`` with the internal (3,) point under the cursor; a drag still turns
        the camera, and landmark spheres are not dragged."""
        self.pick_mode = bool(on)
        self._press = None
        self.plotter.interactor.setCursor(Qt.CrossCursor if self.pick_mode else Qt.ArrowCursor)

    def _on_LeftButtonPressEvent(self, obj, event) -> None:
        self._press = obj.GetEventPosition() if self.pick_mode else None

    def _on_LeftButtonReleaseEvent(self, obj, event) -> None:
        press, self._press = self._press, None
        if not self.pick_mode or press is None:
            return
        x, y = obj.GetEventPosition()
        if np.hypot(x - press[0], y - press[1]) >= self.CLICK_PIXELS:
            return                                   # it turned the camera
        hit = self.surface_at(x, y)
        if hit is not None:
            self.surface_picked.emit(hit)

    # -- picking -------------------------------------------------------------------------------
    def scan_locator(self) -> vtkStaticCellLocator | None:
        """The scan's cell locator (built on first use, once per session)."""
        if "scan" not in self.meshes:
            return None
        if self._locator_for is not self.scan_actor:
            self._picker.InitializePickList()
            self._picker.RemoveAllLocators()
            self._picker.AddPickList(self.scan_actor)
            locator = vtkStaticCellLocator()
            locator.SetDataSet(self.meshes["scan"])
            locator.BuildLocator()
            # the scan's triangles never move while it can be picked (only its region
            # array changes, and a posed body is not picked): never rebuild on Modified
            # (a rebuild cost 9 ms a drag step)
            locator.UseExistingSearchStructureOn()
            self._picker.AddLocator(locator)
            self._locator = locator
            self._locator_for = self.scan_actor
        return self._locator

    def surface_at(self, x: float, y: float) -> np.ndarray | None:
        """(3,) internal-frame point of the scan's triangle exactly under display point
        (x, y) (VTK pixels, origin bottom left), or None (background, or a posed body)."""
        if self.pose is not None or self.scan_locator() is None:
            return None
        if not self._picker.Pick(x, y, 0.0, self.plotter.renderer):
            return None
        if self._picker.GetActor() is not self.scan_actor:
            return None
        return np.array(self._picker.GetPickPosition(), float)

    # -- motion --------------------------------------------------------------------------------
    def pose_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """The scan's own point and normal arrays, (n, 3) float32 C-contiguous each: skinning
        writes a frame straight into them, then :meth:`show_pose` shows it."""
        scan = self.meshes["scan"]
        return np.asarray(scan.points), np.asarray(scan.point_data["Normals"])

    def show_pose(self, vertices: np.ndarray, normals: np.ndarray, joints: np.ndarray,
                  tails: np.ndarray, *, order: np.ndarray | None = None) -> None:
        """Show one posed frame: vertices, normals (n, 3) (the :meth:`pose_buffers`
        themselves, or arrays copied into them); joints, tails (19, 3) internal; ``order``
        (n,) int: row r of vertices and normals is scan vertex ``order[r]`` (a skinning
        plan's order, ``SkinningPlan.order``, which spares skinning the move back to the
        scan's order), None: the scan's own order (see :meth:`set_vertex_order`)."""
        if "scan" not in self.meshes:
            return
        first = self.pose is None
        self.pose = (np.asarray(joints, float), np.asarray(tails, float))
        self.set_vertex_order(order)
        self._set_scan_geometry(vertices, normals)
        if first:
            rig = self.session.rig
            joined = rig is not None and limbs_joined(
                self.rest_vertices, self.session.vertex_regions,
                self._scan_faces.reshape(-1, 3),
                float(np.asarray(rig.landmarks["crotch"].position)[1]),
                float(np.ptp(self.rest_vertices[np.asarray(rig.kept), 1])))
            self.scan_actor.prop.SetBackfaceCulling(self._cull_at_rest and not joined)
            self._apply_visibility()
            cam = self.plotter.camera
            self._rest_camera = (np.asarray(cam.focal_point), np.asarray(cam.position))
        rig = self.session.rig
        if rig is not None:
            self._follow(self.pose[0][0] - np.asarray(rig.joints[0]))
        self.mark_dirty("skeleton")

    def _follow(self, shift: np.ndarray) -> None:
        """Keep a travelling body in view: the camera moves with the hips' horizontal travel."""
        if self._rest_camera is None:
            return
        focal, position = self._rest_camera
        move = np.array([shift[0], 0.0, shift[2]])
        cam = self.plotter.camera
        cam.focal_point = tuple(focal + move)
        cam.position = tuple(position + move)
        self.plotter.renderer.ResetCameraClippingRange()

    def show_rest(self) -> None:
        """Back to the scanned (rest) pose, with every layer as the View menu says."""
        if self.pose is None or "scan" not in self.meshes:
            self.pose = None
            return
        self.pose = None
        self._follow(np.zeros(3))                       # the camera back where it was
        self._rest_camera = None
        self.set_vertex_order(None)
        self._set_scan_geometry(self.rest_vertices, self.rest_normals)
        self.scan_actor.prop.SetBackfaceCulling(self._cull_at_rest)
        # _follow fitted the clipping range to the posed (travelled) body: fit it to the rest
        # body, or a walk that ended far away leaves the view blank until the camera moves
        self.plotter.renderer.ResetCameraClippingRange()
        self._apply_visibility()
        self.mark_dirty("skeleton")

    def set_vertex_order(self, order: np.ndarray | None) -> None:
        """Keep the scan mesh's rows in ``order`` ((n,) int, row r is scan vertex
        ``order[r]``; None: the scan's own order): its faces are renumbered and its region
        colours permuted, in place, once per new order (an identical array object is the same
        order).  The points and normals are the caller's to write in that order.  Each cell
        stays the same triangle, so the picking locator stays valid."""
        if order is self.vertex_order or "scan" not in self.meshes:
            return
        scan = self.meshes["scan"]
        polys = scan.GetPolys()
        connectivity = vtk_to_numpy(polys.GetConnectivityArray())
        if order is None:
            connectivity[:] = self._scan_faces
        else:
            order = np.asarray(order)
            if order.shape != (scan.n_points,):
                raise ValueError(f"a vertex order of the scan's {scan.n_points} vertices "
                                 f"was expected, got shape {order.shape}")
            inverse = np.empty(len(order), connectivity.dtype)
            inverse[order] = np.arange(len(order), dtype=connectivity.dtype)
            np.take(inverse, self._scan_faces, out=connectivity)
        polys.GetConnectivityArray().Modified()
        polys.Modified()
        self.vertex_order = order
        self._update_layer("scan")
        scan.Modified()

    def scan_points(self) -> np.ndarray:
        """(n, 3) float32 copy of the scan mesh's points in the scan's own vertex order,
        whatever order the mesh holds them in (:meth:`set_vertex_order`)."""
        points = np.asarray(self.meshes["scan"].points)
        if self.vertex_order is None:
            return points.copy()
        out = np.empty_like(points)
        out[self.vertex_order] = points
        return out

    def _set_scan_geometry(self, vertices: np.ndarray, normals: np.ndarray) -> None:
        """Move the scan's points and normals in place (same mesh, same arrays, same actor)."""
        scan = self.meshes["scan"]
        points, point_normals = self.pose_buffers()
        if vertices is not points:
            _write(points, vertices)
        if normals is not point_normals:
            _write(point_normals, normals)
        scan.GetPoints().Modified()
        scan.GetPointData().GetArray("Normals").Modified()

    # -- camera --------------------------------------------------------------------------------
    def select_landmark(self, name: str | None, *, centre: bool = True) -> None:
        """Highlight landmark ``name`` and (optionally) turn the camera to face it."""
        previous, self.selected = self.selected, name
        if self.session is None:
            return
        if centre and name in self.session.landmark_info:
            self.face_landmark(name)
        self._dirty.add("landmarks")
        self._mark_landmarks({n for n in (previous, name) if n is not None})
        self.mark_dirty()

    def _body_points(self) -> np.ndarray:
        vertices, _, kept = scan_arrays(self.session)
        return vertices[kept] if kept.any() else vertices

    def set_camera_preset(self, name: str) -> None:
        """Frame the whole body from ``name``: "front" (camera on +Z, where the subject
        faces), "back", "left" (the subject's left, +X), "right" or "top" (front down)."""
        if name not in CAMERA_PRESETS:
            raise ValueError(f"camera preset must be one of {', '.join(CAMERA_PRESETS)}: "
                             f"got {name!r}")
        if self.session is None:
            return
        direction, up = (np.array(v, float) for v in CAMERA_PRESETS[name])
        v = self._body_points()
        lo, hi = v.min(0), v.max(0)
        centre = (lo + hi) / 2
        right = np.cross(-direction, up)
        extent = hi - lo
        tall, wide = abs(extent @ up), abs(extent @ right)
        size = self.plotter.interactor.size()
        aspect = max(size.width(), 1) / max(size.height(), 1)
        half = FRAME_MARGIN * max(tall, wide / aspect, 1e-3) / 2
        distance = half / np.tan(np.radians(VIEW_ANGLE / 2)) + abs(extent @ direction) / 2
        cam = self.plotter.camera
        cam.view_angle = VIEW_ANGLE
        cam.focal_point = tuple(centre)
        cam.position = tuple(centre + distance * direction)
        cam.up = tuple(up)
        self.plotter.renderer.ResetCameraClippingRange()
        self.request_render()

    def reset_camera(self) -> None:
        """Front view (camera on +Z, +Y up) framing the whole body."""
        self.set_camera_preset("front")

    def landmark_normal(self, name: str) -> np.ndarray:
        """(3,) unit outward normal of the scan around landmark ``name`` (the mean normal of
        the patch within FACING_PATCH of it)."""
        p = np.asarray(self.session.landmark_info[name].position, float)
        vertices = self.rest_vertices
        d = np.linalg.norm(vertices - p, axis=1)
        near = d < FACING_PATCH * self.body_scale
        if not near.any():
            near = d == d.min()
        n = self.rest_normals[near].astype(float).sum(axis=0)
        length = np.linalg.norm(n)
        return n / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])

    def face_landmark(self, name: str) -> None:
        """Turn the camera to look at landmark ``name`` from outside the body, along the
        surface's outward normal there, keeping the camera's distance."""
        if self.session is None or name not in self.session.landmark_info:
            return
        p = np.asarray(self.session.landmark_info[name].position, float)
        n = self.landmark_normal(name)
        cam = self.plotter.camera
        distance = float(np.linalg.norm(np.subtract(cam.position, cam.focal_point))) or 1.0
        up = np.array([0.0, 1.0, 0.0])
        if abs(n @ up) > 0.9:                          # looking along the vertical
            up = np.array([0.0, 0.0, -1.0 if n[1] > 0 else 1.0])
        cam.focal_point = tuple(p)
        cam.position = tuple(p + distance * n)
        cam.up = tuple(up)
        self.plotter.renderer.ResetCameraClippingRange()
        self.request_render()

    def render(self) -> None:
        """Render now (one render; the timer coalesces what the session asks for)."""
        self.overlay.SetActiveCamera(self.plotter.renderer.GetActiveCamera())
        self.renders += 1
        self.plotter.render()

    def world_to_display(self, point: np.ndarray) -> tuple[float, float]:
        """(3,) internal-frame point -> VTK display coordinates (pixels, origin bottom left)."""
        ren = self.plotter.renderer
        ren.SetWorldPoint(*np.asarray(point, float), 1.0)
        ren.WorldToDisplay()
        x, y, _ = ren.GetDisplayPoint()
        return x, y

    def _swallow_char(self, obj, event) -> None:
        obj.GetCommand(self._char_tag).SetAbortFlag(1)

    def close_view(self) -> None:
        """Release the session and the VTK window (call once, when the window closes)."""
        if self.session is not None:
            self.session.unsubscribe(self.on_change)
        self.session = None
        self._timer.stop()
        self.plotter.close()
