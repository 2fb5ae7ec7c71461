"""Play a motion capture file (BVH) on the rig shown, to judge the rig by moving it.

Loading retargets the BVH onto the current rig (``scanrig.motion.retarget``) and plans the scan's
skinning once (``scanrig.motion.skinning.SkinBinding`` for DQS and its ``plan`` for LBS, and
``scanrig.motion.cor.CorBinding`` for optimized centres of rotation, on its first CoR frame);
an LBS or CoR frame then writes the skinned points and normals straight into the viewport's
own scan arrays (``Viewport.pose_buffers``: one mesh, no copies), and a DQS frame is copied
into them.  LBS writes its rows in the plan's vertex order (``SkinningPlan.apply(...,
plan_order=True)``, the function ``scanrig bench`` times): the viewport renumbers the scan's
faces and region colours to that order once (``Viewport.set_vertex_order``), instead of
skinning moving every frame back to the scan's order; DQS, CoR and the rest pose use the
scan's own order.  Any edit of the rig stops playback and drops the motion's binding (the rig it was
made for is gone); press Play to retarget again.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFileDialog,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QVBoxLayout,
    QWidget,
)

from . import one_line

PLAYBACK_FPS = 30.0
SPEEDS = (0.25, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class PosedMotion:
    """A motion retargeted onto one rig, ready to play.

    rig      : the scanrig.rig.Rig it was made for
    matrices : (F, 19, 4, 4) float64 skinning matrices per frame
    joints, tails : (F, 19, 3) float64 posed joint and bone-tail positions, internal frame
    binding  : scanrig.motion.skinning.SkinBinding of the rig's vertices (DQS)
    plan     : its scanrig.motion.skinning.SkinningPlan (LBS into given arrays, in the plan's
               vertex order: the function ``scanrig bench`` times)
    fps      : frames per second
    """
    path: Path
    rig: object
    matrices: np.ndarray
    joints: np.ndarray
    tails: np.ndarray
    binding: object
    plan: object
    fps: float

    @property
    def n_frames(self) -> int:
        return len(self.matrices)


def pose_motion(path, rig, rest_normals: np.ndarray, *, fps: float = PLAYBACK_FPS,
                joint_map=None) -> PosedMotion:
    """Read the BVH at ``path`` and retarget it onto ``rig`` (resampled to ``fps``);
    ``joint_map``: a JSON file of {rig joint: BVH joint}, as ``scanrig animate --joint-map``
    reads, for names the automatic mapping does not know."""
    from scanrig.io.bvh import read_bvh
    from scanrig.motion.retarget import load_joint_map, pose_joints, pose_tails, retarget
    from scanrig.motion.skinning import SkinBinding, animation_transforms

    mapping = load_joint_map(joint_map) if joint_map is not None else None
    animation = retarget(read_bvh(path), rig, fps=fps, joint_map=mapping)
    binding = SkinBinding.build(rig.vertices, rest_normals, rig.skin.bones, rig.skin.weights)
    return PosedMotion(Path(path), rig, animation_transforms(animation, rig.joints),
                       pose_joints(animation, rig), pose_tails(animation, rig), binding,
                       binding.plan, animation.fps or fps)


class PlaybackPanel(QWidget):
    """Load motion, play / pause, scrub, loop, speed, LBS, DQS or CoR."""

    frame_shown = Signal(int)

    def __init__(self, viewport, on_error, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.viewport, self.on_error = viewport, on_error
        self.motion: PosedMotion | None = None
        self.motion_path: Path | None = None
        self.frame = 0
        self._started = 0.0
        self._start_frame = 0
        self._timer = QTimer(self)
        self._timer.setInterval(int(1000 / PLAYBACK_FPS))
        self._timer.timeout.connect(self._tick)
        self.load_button = QPushButton("Load motion...", self)
        self.load_button.clicked.connect(self.load_dialog)
        self.joint_map: Path | None = None
        self.map_button = QPushButton("Joint map...", self)
        self.map_button.setToolTip("a JSON file {rig joint: BVH joint} for a motion whose joint "
                                   "names the automatic mapping does not know")
        self.map_button.clicked.connect(self.joint_map_dialog)
        self.play_button = QPushButton("Play", self)
        self.play_button.clicked.connect(self.toggle)
        self.stop_button = QPushButton("Rest pose", self)
        self.stop_button.clicked.connect(self.stop)
        self.method = QComboBox(self)
        self.method.addItems(("LBS", "DQS", "CoR"))
        self.method.setToolTip("linear blend, dual-quaternion or optimized centres of rotation "
                               "skinning")
        self._cor: tuple[PosedMotion, object] | None = None
        self.method.currentIndexChanged.connect(lambda _: self._show_frame(self.frame))
        self.speed = QComboBox(self)
        self.speed.addItems([f"{s:g}x" for s in SPEEDS])
        self.speed.setCurrentIndex(SPEEDS.index(1.0))
        self.speed.setToolTip("playback speed")
        self.speed.currentIndexChanged.connect(self._restart_clock)
        self.loop = QCheckBox("Loop", self)
        self.loop.setChecked(True)
        self.slider = QSlider(Qt.Horizontal, self)
        self.slider.valueChanged.connect(self._on_slider)
        self.label = QLabel("No motion", self)
        row = QHBoxLayout()
        for w in (self.load_button, self.map_button, self.play_button, self.stop_button,
                  self.method, self.speed, self.loop):
            row.addWidget(w)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addLayout(row)
        layout.addWidget(self.slider)
        layout.addWidget(self.label)
        self._update_controls()

    @property
    def playing(self) -> bool:
        return self._timer.isActive()

    def _update_controls(self) -> None:
        has = self.motion_path is not None and self.viewport.session is not None
        self.play_button.setEnabled(has)
        self.stop_button.setEnabled(self.viewport.pose is not None)
        self.slider.setEnabled(self.motion is not None)
        self.play_button.setText("Pause" if self.playing else "Play")

    # -- loading -------------------------------------------------------------------------------
    def load_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Load motion", "",
                                              "BVH motion (*.bvh);;All files (*)")
        if path:
            self.load(path)

    def joint_map_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Joint map", "",
                                              "Joint map (*.json);;All files (*)")
        if path:
            self.set_joint_map(path)

    def set_joint_map(self, path) -> bool:
        """Use the joint map at ``path`` (None: automatic mapping only); the loaded motion
        is retargeted again with it.  True on success."""
        if path is not None:
            from scanrig.motion.retarget import load_joint_map
            try:
                load_joint_map(path)
            except Exception as exc:  # noqa: BLE001 - shown, the map stays as it was
                self.on_error(f"cannot use joint map {Path(path).name}: {one_line(exc)}")
                return False
        self.joint_map = None if path is None else Path(path)
        self.map_button.setText("Joint map: " + self.joint_map.name if self.joint_map
                                else "Joint map...")
        if self.motion_path is not None:
            return self.load(self.motion_path)
        return True

    def load(self, path) -> bool:
        """Retarget the BVH at ``path`` onto the current rig; True on success."""
        session = self.viewport.session
        if session is None:
            return False
        if session.rig is None:
            self.on_error(f"cannot play {Path(path).name}: place the missing landmarks first "
                          "(there is no rig yet)")
            return False
        try:
            motion = pose_motion(path, session.rig, self.viewport.rest_normals,
                                 joint_map=self.joint_map)
        except Exception as exc:  # noqa: BLE001 - shown, the rig stays as it was
            self.on_error(f"cannot play {Path(path).name}: {one_line(exc)}")
            return False
        self.stop()
        self.motion, self.motion_path = motion, Path(path)
        self.slider.blockSignals(True)
        self.slider.setRange(0, motion.n_frames - 1)
        self.slider.setValue(0)
        self.slider.blockSignals(False)
        self.label.setText(f"{self.motion_path.name}: {motion.n_frames} frames at "
                           f"{motion.fps:.0f} fps")
        self._update_controls()
        return True

    # -- playing -------------------------------------------------------------------------------
    def toggle(self) -> None:
        if self.playing:
            self.pause()
        else:
            self.play()

    def play(self) -> None:
        session = self.viewport.session
        if session is None or self.motion_path is None or session.rig is None:
            return
        if self.motion is None or self.motion.rig is not session.rig:
            if not self.load(self.motion_path):          # the rig changed: retarget again
                return
        self._started, self._start_frame = time.perf_counter(), self.frame
        self._timer.start()
        self._update_controls()

    def pause(self) -> None:
        self._timer.stop()
        self._update_controls()

    def stop(self) -> None:
        """Stop and put the rig back in its rest (scanned) pose."""
        self._timer.stop()
        self.frame = 0
        self.viewport.show_rest()
        self._update_controls()

    def rig_changed(self, *_) -> None:
        """The rig was edited or replaced: the posed motion no longer fits it."""
        if self.motion is not None or self.viewport.pose is not None:
            self.stop()
        self.motion = None
        self._cor = None
        self._update_controls()

    @property
    def speed_factor(self) -> float:
        return SPEEDS[self.speed.currentIndex()]

    def _restart_clock(self, *_) -> None:
        self._started, self._start_frame = time.perf_counter(), self.frame

    def _tick(self) -> None:
        m = self.motion
        if m is None:
            self._timer.stop()
            return
        elapsed = time.perf_counter() - self._started     # real time: frames drop, not slow
        frame = int(self._start_frame + elapsed * m.fps * self.speed_factor)
        if frame >= m.n_frames and not self.loop.isChecked():
            self._show_frame(m.n_frames - 1)
            self.pause()
            return
        self._show_frame(frame % m.n_frames)

    def _on_slider(self, value: int) -> None:
        if self.motion is not None and value != self.frame:
            self._started, self._start_frame = time.perf_counter(), value
            self._show_frame(value)

    def _cor_binding(self, m: PosedMotion):
        """The CoR binding of ``m``'s rig, built on first use: its centres of rotation take
        1-2 s per rig (``scanrig.motion.cor`` keeps them for the same skin)."""
        if self._cor is None or self._cor[0] is not m:
            from scanrig.motion.cor import CorBinding
            self._cor = (m, CorBinding.from_rig(m.rig, self.viewport.rest_normals))
        return self._cor[1]

    def _show_frame(self, frame: int) -> None:
        m = self.motion
        if m is None or self.viewport.session is None:
            return
        self.frame = frame
        order = None                   # the rows' vertex order: the scan's own
        if self.method.currentText() == "DQS":
            vertices, normals = m.binding.dqs(m.matrices[frame])
        elif self.method.currentText() == "CoR":
            vertices, normals = self._cor_binding(m).apply(m.matrices[frame],
                                                           out=self.viewport.pose_buffers())
        else:                          # straight into the scan's own arrays, in plan order
            vertices, normals = m.plan.apply(m.matrices[frame], plan_order=True,
                                             out=self.viewport.pose_buffers())
            order = m.plan.order
        self.viewport.show_pose(vertices, normals, m.joints[frame], m.tails[frame], order=order)
        self.slider.blockSignals(True)
        self.slider.setValue(frame)
        self.slider.blockSignals(False)
        self.stop_button.setEnabled(True)
        self.frame_shown.emit(frame)
        # render in this turn: the frame and the slider's repaint reach the screen in one
        # composition of the window, not two
        self.viewport.redraw()
