"""The 3D view: the rig session drawn as layers in a pyvistaqt QtInteractor.

The viewport observes a ``RigSession``: every change notice only marks layers dirty, and one
single-shot timer redraws the dirty layers in dependency order, updating the existing meshes
in place (their actors stay).  Everything is drawn in the session's internal frame (metres,
+Y up, subject facing +Z).

Layers (``LAYERS``, drawing order): ``scan`` (surface coloured by region), ``planes``
(separating planes as translucent discs coloured by kind), ``axes`` (medial axes),
``skeleton`` (bones and joints, drawn over the body) and ``landmarks`` (spheres on the
surface: auto, manual and low-confidence ones look different).
"""
from __future__ import annotations

import numpy as np
import pyvista as pv
from pyvistaqt import QtInteractor
from vtkmodules.vtkRenderingCore import vtkRenderer
from PySide6.QtCore import QTimer, Signal
from PySide6.QtWidgets import QVBoxLayout, QWidget

from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT_INDEX

LAYERS: tuple[str, ...] = ("scan", "planes", "axes", "skeleton", "landmarks")
#: layers drawn only in the rest pose (they are not skinned when a motion frame is shown)
POSED_HIDDEN: frozenset[str] = frozenset({"planes", "axes", "landmarks"})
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

PLANE_COLOURS: dict[str, tuple[int, int, int]] = {
    "bisector": (40, 90, 255), "shoulder": (255, 0, 200), "three_fifths": (255, 150, 0)}
OTHER_PLANE_COLOUR = (235, 235, 235)     # any other kind (e.g. the legs' midline)
PLANE_OPACITY = 0.45
AXIS_COLOUR = (0.47, 1.0, 0.0)

LANDMARK_COLOURS: dict[str, tuple[int, int, int]] = {
    "auto": (255, 255, 255), "manual": (0, 225, 255), "low": (255, 25, 25),
    "selected": (255, 255, 0)}
LOW_CONFIDENCE = 0.5
LANDMARK_RADIUS = 0.016          # metres, at a body height of 1.75 m
JOINT_RADIUS = 0.012
BONE_RADIUS = 0.005

#: disc radius (metres, for a 1.75 m body) of the separating plane at each joint
_PLANE_RADIUS = {"hips": 0.2, "lowertrunk": 0.2, "uppertrunk": 0.22, "neck": 0.1, "head": 0.12,
                 "shoulder": 0.13, "upperarm": 0.1, "lowerarm": 0.07, "hand": 0.06,
                 "thigh": 0.15, "calf": 0.09, "foot": 0.08}


def plane_radius(joint: str, scale: float = 1.0) -> float:
    """Disc radius for the plane at ``joint`` (metres), scaled by body height / 1.75 m."""
    return scale * _PLANE_RADIUS.get(joint.split("_", 1)[-1], 0.1)


_SPHERE = pv.Sphere(radius=1.0, theta_resolution=14, phi_resolution=10)


def spheres(centres: np.ndarray, radii: np.ndarray) -> pv.PolyData:
    """One mesh of ``k`` spheres; cell array ``index`` (k,) says which sphere a cell is in.

    centres : (k, 3) float64, radii : (k,) float64
    """
    centres = np.asarray(centres, float).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, float), (len(centres),))
    tp, tf = np.asarray(_SPHERE.points), _SPHERE.regular_faces
    pts = (tp[None] * radii[:, None, None] + centres[:, None]).reshape(-1, 3)
    faces = (tf[None] + (np.arange(len(centres)) * len(tp))[:, None, None]).reshape(-1, 3)
    mesh = pv.PolyData.from_regular_faces(pts, faces) if len(centres) else pv.PolyData()
    mesh.cell_data["index"] = np.repeat(np.arange(len(centres)), len(tf))
    return mesh


def polylines(lines: list[np.ndarray]) -> pv.PolyData:
    """One mesh of polylines; lines : list of (k_i, 3) float64."""
    lines = [np.asarray(p, float).reshape(-1, 3) for p in lines if len(p) >= 2]
    if not lines:
        return pv.PolyData()
    pts = np.concatenate(lines)
    cells, start = [], 0
    for p in lines:
        cells += [len(p), *range(start, start + len(p))]
        start += len(p)
    return pv.PolyData(pts, lines=np.array(cells))


_DISC_SIDES = 36


def _disc_rims(planes, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The rim of each plane's disc: (k, s, 3) float64 points and (k, 3) uint8 colours."""
    angle = np.linspace(0.0, 2 * np.pi, _DISC_SIDES, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=1)              # (s, 2)
    rims, colours = [], []
    for plane in planes:
        n = np.asarray(plane.normal, float)
        n = n / (np.linalg.norm(n) or 1.0)
        a = np.cross(n, (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0))
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        r = plane_radius(plane.joint, scale)
        rims.append(np.asarray(plane.origin, float) + r * (ring[:, :1] * a + ring[:, 1:] * b))
        colours.append(PLANE_COLOURS.get(plane.kind, OTHER_PLANE_COLOUR))
    return (np.array(rims).reshape(-1, _DISC_SIDES, 3),
            np.array(colours, np.uint8).reshape(-1, 3))


def discs(planes, scale: float) -> pv.PolyData:
    """One mesh of discs (triangle fans), one per ``scanrig.rig.Plane``.

    Cell array ``rgb`` (m, 3) uint8 colours each disc by its plane's kind.
    """
    rims, colours = _disc_rims(planes, scale)
    if not len(rims):
        return pv.PolyData()
    k, sides = len(rims), _DISC_SIDES
    centres = np.array([p.origin for p in planes], float).reshape(k, 1, 3)
    points = np.concatenate([centres, rims], axis=1).reshape(-1, 3)      # centre, then rim
    base = (np.arange(k) * (sides + 1))[:, None]
    i = np.arange(sides)[None]
    faces = np.stack([np.broadcast_to(base, (k, sides)), base + 1 + i,
                      base + 1 + (i + 1) % sides], axis=2).reshape(-1, 3)
    mesh = pv.PolyData.from_regular_faces(points, faces)
    mesh.cell_data["rgb"] = np.repeat(colours, sides, axis=0)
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


def landmark_style(info, selected: bool) -> tuple[tuple[int, int, int], float]:
    """Colour and radius factor of one ``scanrig.rig.Landmark``."""
    if selected:
        return LANDMARK_COLOURS["selected"], 1.35
    if info.source == "manual":
        return LANDMARK_COLOURS["manual"], 1.0
    if info.confidence < LOW_CONFIDENCE:
        return LANDMARK_COLOURS["low"], 1.6
    return LANDMARK_COLOURS["auto"], 1.0


class Viewport(QWidget):
    """The rig drawn as togglable layers; redraws dirty layers on one single-shot timer."""

    redrawn = Signal(frozenset)        # the layers just redrawn

    REDRAW_MS = 20

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.plotter = QtInteractor(self, auto_update=False, multi_samples=0)
        self.plotter.set_background((0.16, 0.17, 0.2), top=(0.36, 0.38, 0.43))
        self.plotter.enable_trackball_style()
        # pyvista's and VTK's single-key shortcuts ('q' closes the view, 'w' wireframe...)
        # have no place in an editor (the window's View menu has "Reset view", R)
        self.plotter.iren.clear_key_event_callbacks()
        iren = self.plotter.iren.interactor
        self._char_tag = iren.AddObserver("CharEvent", self._swallow_char, 100.0)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.plotter.interactor)

        # skeleton and medial axes lie inside the body: draw them in an overlay renderer
        # that shares the camera, so they show through the opaque scan.
        self.overlay = vtkRenderer()
        self.overlay.SetLayer(1)
        self.overlay.InteractiveOff()
        rw = self.plotter.render_window
        rw.SetNumberOfLayers(2)
        rw.AddRenderer(self.overlay)

        self.session = None
        self.pose: tuple[np.ndarray, np.ndarray] | None = None    # (joints, tails) posed
        self.rest_normals: np.ndarray | None = None               # (n, 3) of the rest scan
        self.selected: str | None = None
        self.body_scale = 1.0
        self.landmark_names: list[str] = []
        self.meshes: dict[str, pv.PolyData] = {}
        self.actors: dict[str, list] = {}
        self.visible: dict[str, bool] = {name: True for name in LAYERS}
        self._dirty: set[str] = set()
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(self.REDRAW_MS)
        self._timer.timeout.connect(self.redraw)
        self._legend = self.plotter.add_text(
            "planes: blue bisector, magenta shoulder, orange 3/5, white other\n"
            "landmarks: white auto, cyan manual, red low confidence; skeleton black",
            position="lower_left", font_size=9, color="white")

    # -- session -------------------------------------------------------------------------------
    def set_session(self, session) -> None:
        """Show ``session`` (or nothing for None): rebuild every layer and frame the body."""
        if self.session is not None:
            self.session.unsubscribe(self.on_change)
        self.session = session
        self.selected = None
        self.pose = None
        self._timer.stop()
        self._dirty.clear()
        for actors in self.actors.values():
            for actor, renderer in actors:
                renderer.RemoveActor(actor)
        self.actors.clear()
        self.meshes.clear()
        if session is None:
            self.render()
            return
        session.subscribe(self.on_change)
        self.body_scale = self._body_scale(session.rig)    # the scan is fixed per session
        self._build_actors()
        self.reset_camera()

    @staticmethod
    def _body_scale(rig) -> float:
        """Body height / 1.75 m (sizes of spheres and discs follow it)."""
        y = np.asarray(rig.vertices)[np.asarray(rig.kept), 1]
        return float(np.clip((y.max() - y.min()) / 1.75, 0.3, 3.0)) if len(y) else 1.0

    def on_change(self, change) -> None:
        """Session change notice: mark the layers it touches dirty and start the timer."""
        if change.landmarks:
            self._dirty.add("landmarks")
        if change.joints or change.landmarks:
            self._dirty.update(("skeleton", "planes"))
        if change.regions_changed:
            self._dirty.add("scan")
        self.mark_dirty()

    def mark_dirty(self, *layers: str) -> None:
        self._dirty.update(layers)
        if self._dirty and not self._timer.isActive():
            self._timer.start()

    def redraw(self) -> frozenset:
        """Redraw the dirty layers (in LAYERS order) and render once."""
        self._timer.stop()
        dirty, self._dirty = frozenset(self._dirty), set()
        if self.session is None or not dirty:
            return frozenset()
        for layer in LAYERS:
            if layer in dirty:
                for part in LAYER_PARTS.get(layer, (layer,)):
                    if part in self.meshes:
                        self._update_mesh(part, self.meshes[part])
        self.render()
        self.redrawn.emit(dirty)
        return dirty

    # -- layers --------------------------------------------------------------------------------
    def _build_actors(self) -> None:
        rig = self.session.rig
        # own copies: pyvista may wrap an array without copying, and posing the scan writes
        # into these points (the session's rig must stay as it is)
        scan = pv.PolyData.from_regular_faces(np.array(rig.vertices, np.float64),
                                              np.array(rig.faces, np.int64))
        scan.point_data["rgb"] = region_colours(rig.skin.region)
        scan.point_data["Normals"] = scan.point_normals
        scan.GetPointData().SetActiveNormals("Normals")
        self.rest_normals = np.array(scan.point_data["Normals"])
        self.meshes["scan"] = scan
        for name in ("planes", "plane_rims", "axes", "skeleton", "landmarks"):
            self.meshes[name] = pv.PolyData()
            self._update_mesh(name, self.meshes[name])
        main, over = self.plotter.renderer, self.overlay
        self._add("scan", "scan", main, colours="point", smooth=True, ambient=0.25,
                  diffuse=0.8, specular=0.1)
        self._add("planes", "planes", main, opacity=PLANE_OPACITY, lit=False)
        self._add("planes", "plane_rims", over, line_width=2, lit=False)
        self._add("axes", "axes", over, colours=None, colour=AXIS_COLOUR, line_width=2)
        self._add("skeleton", "skeleton", over)
        self._add("landmarks", "landmarks", main, smooth=True, ambient=0.3)
        self.handle_actor = self.actors["landmarks"][0][0]
        self.scan_actor = self.actors["scan"][0][0]

    def _add(self, layer: str, part: str, renderer, *, colours: str | None = "cell",
             colour: tuple[float, float, float] = (1.0, 1.0, 1.0), opacity: float = 1.0, line_width: float | None = None, lit: bool = True,
             smooth: bool = False, **lighting: float) -> pv.Actor:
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

    def _update_mesh(self, name: str, mesh: pv.PolyData) -> None:
        """Rebuild layer ``name`` from the session into ``mesh`` in place."""
        rig = self.session.rig
        if name == "scan":                  # only the colours change: upload only them
            mesh.point_data["rgb"][:] = region_colours(rig.skin.region)
            mesh.GetPointData().GetArray("rgb").Modified()
            return
        if name == "planes":
            new = discs(rig.planes, self.body_scale)
        elif name == "plane_rims":
            new = disc_rims(rig.planes, self.body_scale)
        elif name == "axes":
            new = polylines(list(getattr(self.session, "medial_axes", {}).values()))
        elif name == "skeleton":
            new = self._skeleton_mesh(rig)
        else:
            new = self._landmark_mesh()
        mesh.copy_from(new, deep=True)
        mesh.Modified()

    def _skeleton_mesh(self, rig) -> pv.PolyData:
        joints, tails = (rig.joints, rig.tails) if self.pose is None else self.pose
        joints, tails = np.asarray(joints), np.asarray(tails)
        segs = [(joints[p], joints[i]) for i, p in enumerate(JOINT_PARENT_INDEX) if p >= 0]
        children = {p for p in JOINT_PARENT_INDEX if p >= 0}
        for i, name in enumerate(JOINT_NAMES):
            if i not in children and BONE_TAIL.get(name) and not np.allclose(tails[i], joints[i]):
                segs.append((joints[i], tails[i]))
        s = self.body_scale
        bones = polylines([np.array(seg) for seg in segs]).tube(radius=BONE_RADIUS * s,
                                                                  n_sides=8)
        bones.cell_data["rgb"] = np.tile(np.array((25, 25, 25), np.uint8), (bones.n_cells, 1))
        balls = spheres(joints, JOINT_RADIUS * s)
        balls.cell_data["rgb"] = np.tile(np.array((15, 15, 15), np.uint8), (balls.n_cells, 1))
        del balls.cell_data["index"]
        return pv.merge([bones, balls])

    def _landmark_mesh(self) -> pv.PolyData:
        info = self.session.landmark_info
        self.landmark_names = list(info)
        styles = [landmark_style(info[n], n == self.selected) for n in self.landmark_names]
        centres = np.array([info[n].position for n in self.landmark_names]).reshape(-1, 3)
        radii = np.array([f for _, f in styles]) * LANDMARK_RADIUS * self.body_scale
        mesh = spheres(centres, radii)
        colours = np.array([c for c, _ in styles], np.uint8).reshape(-1, 3)
        mesh.cell_data["rgb"] = colours[np.asarray(mesh.cell_data["index"])]
        return mesh

    # -- view ----------------------------------------------------------------------------------
    def set_layer_visible(self, layer: str, visible: bool) -> None:
        self.visible[layer] = bool(visible)
        self._apply_visibility()
        self.render()

    def _shown(self, layer: str) -> bool:
        return self.visible[layer] and not (self.pose is not None and layer in POSED_HIDDEN)

    def _apply_visibility(self) -> None:
        for layer, actors in self.actors.items():
            for actor, _ in actors:
                actor.visibility = self._shown(layer)

    # -- motion --------------------------------------------------------------------------------
    def show_pose(self, vertices: np.ndarray, normals: np.ndarray, joints: np.ndarray,
                  tails: np.ndarray) -> None:
        """Show one posed frame: vertices, normals (n, 3); joints, tails (19, 3) internal."""
        if "scan" not in self.meshes:
            return
        first = self.pose is None
        self.pose = (np.asarray(joints, float), np.asarray(tails, float))
        self._set_scan_geometry(vertices, normals)
        if first:
            self._apply_visibility()
            cam = self.plotter.camera
            self._rest_camera = (np.asarray(cam.focal_point), np.asarray(cam.position))
        self._follow(self.pose[0][0] - np.asarray(self.session.rig.joints[0]))
        self.mark_dirty("skeleton")

    def _follow(self, shift: np.ndarray) -> None:
        """Keep a travelling body in view: the camera moves with the hips' horizontal travel."""
        if getattr(self, "_rest_camera", None) is None:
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
        self._set_scan_geometry(self.session.rig.vertices, self.rest_normals)
        self._apply_visibility()
        self.mark_dirty("skeleton")

    def _set_scan_geometry(self, vertices: np.ndarray, normals: np.ndarray) -> None:
        """Move the scan's points and normals in place (same mesh, same actor)."""
        scan = self.meshes["scan"]
        np.copyto(scan.points, np.asarray(vertices), casting="same_kind")
        scan.GetPoints().Modified()
        np.copyto(scan.point_data["Normals"], np.asarray(normals), casting="same_kind")
        scan.GetPointData().GetArray("Normals").Modified()

    def select_landmark(self, name: str | None, *, centre: bool = True) -> None:
        """Highlight landmark ``name`` and (optionally) turn the camera's focus onto it."""
        self.selected = name
        if self.session is None:
            return
        if centre and name in self.session.landmark_info:
            p = np.asarray(self.session.landmark_info[name].position)
            cam = self.plotter.camera
            shift = p - np.asarray(cam.focal_point)
            cam.focal_point = tuple(p)
            cam.position = tuple(np.asarray(cam.position) + shift)
            self.plotter.renderer.ResetCameraClippingRange()
        self.mark_dirty("landmarks")

    def reset_camera(self) -> None:
        """Front view (camera on +Z, +Y up) framing the whole body."""
        if self.session is None:
            return
        v = np.asarray(self.session.rig.vertices)[np.asarray(self.session.rig.kept)]
        if len(v) == 0:
            v = np.asarray(self.session.rig.vertices)
        lo, hi = v.min(0), v.max(0)
        centre = (lo + hi) / 2
        height = max(hi[1] - lo[1], hi[0] - lo[0], 1e-3)
        cam = self.plotter.camera
        cam.view_angle = 30.0
        distance = 1.12 * height / 2 / np.tan(np.radians(15.0))
        cam.focal_point = tuple(centre)
        cam.position = tuple(centre + np.array([0.0, 0.0, distance]))
        cam.up = (0.0, 1.0, 0.0)
        self.plotter.renderer.ResetCameraClippingRange()
        self.render()

    def render(self) -> None:
        self.overlay.SetActiveCamera(self.plotter.renderer.GetActiveCamera())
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
