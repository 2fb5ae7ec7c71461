"""The viewport's GL surface: VTK drawn straight into a native window, not composed by Qt.

pyvistaqt's ``QtInteractor`` is a ``QOpenGLWidget``: VTK renders into a framebuffer object,
which is blitted into the widget's own one, and then Qt composes the whole top-level window
(its backing store and every GL widget, as textures) into the window's surface on each frame.
Under software GL (Mesa llvmpipe: every headless, remote or GPU-less desktop) that
composition costs more than drawing the 100K-triangle scan: measured at 1600x1000 in a
2160x1070 window, an empty frame takes 34 ms of CPU through a ``QOpenGLWidget`` and 4 ms
through a ``QOpenGLWindow`` in a window container (``/usr/bin/time`` over 6 s of frames).

So the view is a ``QOpenGLWindow`` (``GLWindow``) that hosts a
``vtkGenericOpenGLRenderWindow``: VTK renders into its own framebuffer, that is copied into
the window's back buffer (same size: a nearest-pixel blit) and swapped. The widget tree holds
it through ``QWidget.createWindowContainer``. ``GLPlotter`` is the pyvista plotter around it
(``BasePlotter``: renderers, camera, lights, ``add_text``, ``screenshot``...), with the Qt
surface as ``plotter.interactor`` (the surface that receives the mouse and keyboard, and
emits ``frameSwapped``) and the widget to lay out as ``plotter.container``.

A native child window is not painted by ``QWidget.grab``; ``GLWindow.grab_frame`` renders
the view into an image, and ``scanrig_gui.main_window.MainWindow.snapshot`` composes the two.

A frame VTK has rendered reaches the screen at the window's next paint, which Qt schedules
(``QWindow.requestUpdate``) after an idle time of 5 ms by default, to coalesce requests. The
viewport already renders at most once per event-loop turn, so that wait only delays every
frame: an empty frame took 9.4-18 ms from the render to ``frameSwapped`` with it and 3.2-4.3
ms without it (``QT_QPA_UPDATE_IDLE_TIME=0``, set here unless the environment sets it; Qt
reads it when a window first asks for an update, after this module is imported).
"""
from __future__ import annotations

import ctypes
import os

import numpy as np
from PySide6.QtCore import QEvent, QPoint, QRect, Qt, QTimer
from PySide6.QtGui import QImage, QOpenGLContext, QSurfaceFormat
from PySide6.QtOpenGL import QOpenGLWindow
from PySide6.QtWidgets import QWidget
from pyvista import pyvista_ndarray
from pyvista.plotting.plotter import BasePlotter
from pyvista.plotting.render_window_interactor import RenderWindowInteractor
from shiboken6 import Shiboken
from vtkmodules.vtkRenderingOpenGL2 import vtkGenericOpenGLRenderWindow
from vtkmodules.vtkRenderingUI import vtkGenericRenderWindowInteractor

os.environ.setdefault("QT_QPA_UPDATE_IDLE_TIME", "0")

GL_COLOR_BUFFER_BIT = 0x4000
GL_NEAREST = 0x2600
GL_DRAW_FRAMEBUFFER = 0x8CA9
GL_SCISSOR_TEST = 0x0C11
GL_DEPTH_TEST = 0x0B71
GL_LEQUAL = 0x0203

_BUTTONS = {Qt.MouseButton.LeftButton: "Left", Qt.MouseButton.RightButton: "Right",
            Qt.MouseButton.MiddleButton: "Middle"}


def surface_format() -> QSurfaceFormat:
    """Desktop OpenGL 3.2 core, double-buffered, no multisampling (VTK's own framebuffer
    does any), as VTK needs."""
    fmt = QSurfaceFormat()
    fmt.setRenderableType(QSurfaceFormat.RenderableType.OpenGL)
    fmt.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    fmt.setVersion(3, 2)
    fmt.setSwapBehavior(QSurfaceFormat.SwapBehavior.DoubleBuffer)
    fmt.setRedBufferSize(8)
    fmt.setGreenBufferSize(8)
    fmt.setBlueBufferSize(8)
    fmt.setDepthBufferSize(24)
    fmt.setStencilBufferSize(0)
    fmt.setSamples(0)
    return fmt


class GLWindow(QOpenGLWindow):
    """A native GL window showing ``render_window`` and passing its input to ``interactor``.

    A VTK render (``render_window.Render()``, from anywhere) asks for a paint; the paint that
    follows only copies that frame to the screen. Any other paint (expose, resize) renders
    first.
    """

    def __init__(self, render_window: vtkGenericOpenGLRenderWindow,
                 interactor: vtkGenericRenderWindowInteractor) -> None:
        super().__init__(QOpenGLWindow.UpdateBehavior.NoPartialUpdate)
        self.setFormat(surface_format())
        self.rw = render_window
        self.iren = interactor
        self.rw.SetReadyForRendering(False)
        self.rw.SetFrameBlitModeToNoBlit()
        self._fresh = False                  # the pending paint only has to show a frame
        self._in_paint = False
        self._closed = False
        self._bind_framebuffer = None        # glBindFramebuffer, resolved in initializeGL
        self._last = (0, 0)
        self._timer = QTimer(self)           # VTK interactor timers
        self._timer.timeout.connect(lambda: self.iren.TimerEvent())
        self._tags = [(render_window, render_window.AddObserver(event, handler))
                      for event, handler in (("WindowMakeCurrentEvent", self._make_current),
                                             ("WindowIsCurrentEvent", self._is_current),
                                             ("WindowFrameEvent", self._frame))]
        self._tags += [(interactor, interactor.AddObserver(event, handler))
                       for event, handler in (("CreateTimerEvent", self._create_timer),
                                              ("DestroyTimerEvent", self._destroy_timer))]

    # -- VTK's render window asks ---------------------------------------------------------
    def _make_current(self, *_args) -> None:
        if self.context() is not None and not self._closed:
            self.makeCurrent()

    def _is_current(self, *_args) -> None:
        ctx = self.context()
        self.rw.SetIsCurrent(ctx is not None and QOpenGLContext.currentContext() is ctx)

    def _frame(self, *_args) -> None:
        if not self._in_paint and not self._closed:
            self._fresh = True
            self.update()

    def _create_timer(self, *_args) -> None:
        self._timer.start(10)

    def _destroy_timer(self, *_args) -> int:
        self._timer.stop()
        return 1

    # -- QOpenGLWindow ----------------------------------------------------------------------
    def initializeGL(self) -> None:
        ctx = self.context()
        address = ctypes.cast(ctypes.CDLL("libGL.so.1").glXGetProcAddressARB,
                              ctypes.c_void_p).value
        self.rw.SetOpenGLSymbolLoader2(int(address or 0), 0)
        self.rw.OpenGLInitContext()
        self.rw.OpenGLInit()
        state = self.rw.GetState()
        state.Reset()
        state.vtkglDepthFunc(GL_LEQUAL)
        state.vtkglEnable(GL_DEPTH_TEST)
        self.rw.SetForceMaximumHardwareLineWidth(1)
        self.rw.SetOwnContext(0)
        self.rw.SetReadyForRendering(True)
        bind = ctx.getProcAddress(b"glBindFramebuffer")
        self._bind_framebuffer = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint)(int(bind))
        ctx.aboutToBeDestroyed.connect(self.finalize)

    def resizeGL(self, w: int, h: int) -> None:
        ratio = self.devicePixelRatio()
        w, h = max(1, round(w * ratio)), max(1, round(h * ratio))
        self.iren.UpdateSize(w, h)
        self.rw.SetSize(w, h)
        self.iren.InvokeEvent("ConfigureEvent")

    def paintGL(self) -> None:
        if self._closed or not self.rw.GetReadyForRendering():
            return
        state = self.rw.GetState()
        state.Reset()                        # Qt touched GL since VTK's last call
        state.Push()
        fresh, self._fresh = self._fresh, False
        if not fresh and not self._in_paint:
            self._in_paint = True
            try:
                self.rw.Render()
            finally:
                self._in_paint = False
        self.makeCurrent()
        self._bind_framebuffer(GL_DRAW_FRAMEBUFFER, self.defaultFramebufferObject())
        state.vtkglDisable(GL_SCISSOR_TEST)
        w, h = self.rw.GetSize()
        self.rw.BlitDisplayFramebuffer(0, 0, 0, w, h, 0, 0, w, h, GL_COLOR_BUFFER_BIT,
                                       GL_NEAREST)
        state.Pop()

    def finalize(self) -> None:
        """Free VTK's GL objects while the context still exists (idempotent)."""
        if self._closed:
            return
        if self.context() is not None:
            self.makeCurrent()
            self.rw.Finalize()
        self._closed = True
        self.rw.SetReadyForRendering(False)
        for subject, tag in self._tags:
            subject.RemoveObserver(tag)
        self._tags = []
        self._timer.stop()

    def grab_frame(self) -> QImage:
        """The view as an image, rendered now (a native window is not in ``QWidget.grab``)."""
        self._fresh = False
        return self.grabFramebuffer()

    # -- what callers of a QWidget-based view use -----------------------------------------
    def devicePixelRatioF(self) -> float:
        """The window's device pixel ratio (as ``QWidget.devicePixelRatioF``)."""
        return float(self.devicePixelRatio())

    def rect(self) -> QRect:
        """The window's area in its own coordinates (as ``QWidget.rect``)."""
        return QRect(QPoint(0, 0), self.size())

    # -- input --------------------------------------------------------------------------------
    def _event_info(self, ev, x: float | None = None, y: float | None = None, key: str = "\0",
                    repeat: int = 0, keysym: str | None = None) -> None:
        if x is None:
            x, y = self._last
        mods = ev.modifiers()
        ratio = self.devicePixelRatio()
        self.iren.SetEventInformation(
            round(x * ratio), round((self.height() - y - 1) * ratio),
            bool(mods & Qt.KeyboardModifier.ControlModifier),
            bool(mods & Qt.KeyboardModifier.ShiftModifier), key, repeat, keysym)

    def _mouse(self, ev, kind: str) -> None:
        pos = ev.position()
        self._last = (pos.x(), pos.y())
        repeat = int(ev.type() == QEvent.Type.MouseButtonDblClick)
        self._event_info(ev, pos.x(), pos.y(), repeat=repeat)
        if kind == "Move":
            self.iren.MouseMoveEvent()
            return
        button = _BUTTONS.get(ev.button())
        if button is not None:
            getattr(self.iren, f"{button}Button{kind}Event")()

    def mousePressEvent(self, ev) -> None:
        self._mouse(ev, "Press")

    def mouseDoubleClickEvent(self, ev) -> None:
        self._mouse(ev, "Press")

    def mouseReleaseEvent(self, ev) -> None:
        self._mouse(ev, "Release")

    def mouseMoveEvent(self, ev) -> None:
        self._mouse(ev, "Move")

    def wheelEvent(self, ev) -> None:
        steps = ev.angleDelta().y()
        if steps:
            self._event_info(ev)
            (self.iren.MouseWheelForwardEvent if steps > 0 else
             self.iren.MouseWheelBackwardEvent)()

    def keyPressEvent(self, ev) -> None:
        text = ev.text()[:1]
        key = text if text.isprintable() and text else "\0"
        self._event_info(ev, key=key, keysym=key if key.isalnum() else None)
        self.iren.KeyPressEvent()
        self.iren.CharEvent()
        ev.ignore()                          # the window's shortcuts see it too

    def keyReleaseEvent(self, ev) -> None:
        text = ev.text()[:1]
        key = text if text.isprintable() and text else "\0"
        self._event_info(ev, key=key, keysym=key if key.isalnum() else None)
        self.iren.KeyReleaseEvent()
        ev.ignore()


class GLPlotter(BasePlotter):
    """A pyvista plotter drawn in a ``GLWindow``; ``container`` is the widget to lay out.

    Parameters
    ----------
    parent
        The container widget's parent.
    **kwargs
        Passed to ``pyvista.BasePlotter`` (``lighting=``...).
    """

    def __init__(self, parent: QWidget | None = None, **kwargs) -> None:
        super().__init__(**kwargs)
        rw = vtkGenericOpenGLRenderWindow()
        rw.SetMultiSamples(0)
        for renderer in self.renderers:
            rw.AddRenderer(renderer)
        self.ren_win = rw                    # BasePlotter.render_window
        vtk_iren = vtkGenericRenderWindowInteractor()
        vtk_iren.SetRenderWindow(rw)
        self.interactor = GLWindow(rw, vtk_iren)
        self.container = QWidget.createWindowContainer(self.interactor, parent)
        self.container.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.container.setMinimumSize(64, 64)
        self.iren = RenderWindowInteractor(self, interactor=vtk_iren)
        self.iren.interactor.RemoveObservers("MouseMoveEvent")
        self.iren.initialize()
        self.enable_trackball_style()
        self._first_time = False             # BasePlotter: rendering is safe from now on

    def _check_has_ren_win(self) -> None:
        if self.interactor.context() is None:
            self.interactor.grab_frame()     # realise the GL context of a never-shown view
        self.render_window.MakeCurrent()
        super()._check_has_ren_win()

    @property
    def image(self) -> pyvista_ndarray:
        """The view rendered now, (h, w, 3) uint8, top row first (what pyvista's
        ``screenshot`` saves), through Qt's framebuffer grab: ``vtkWindowToImageFilter``
        reads black from a render window whose context Qt owns."""
        self._check_has_ren_win()
        image = self.interactor.grab_frame().convertToFormat(QImage.Format.Format_RGB888)
        h, w, stride = image.height(), image.width(), image.bytesPerLine()
        rows = np.frombuffer(image.constBits(), np.uint8, h * stride).reshape(h, stride)
        return pyvista_ndarray(rows[:, : 3 * w].reshape(h, w, 3).copy())

    def render(self) -> None:
        """Render now; the frame reaches the screen at the next paint."""
        if self.render_window is None or getattr(self, "_closed", False):
            return
        self._rendered = True
        super().render()

    def close(self) -> None:
        """Free the GL resources and the render window, then the container and its window
        (idempotent)."""
        if getattr(self, "_closed", False):
            return
        if Shiboken.isValid(self.interactor):
            self.interactor.finalize()
        super().close()
        # The container owns the GL window in C++, but PySide counts the window as Python's:
        # delete both now, from the container, so that neither side frees it twice (a window
        # freed by Python's GC leaves the container a dangling pointer that the application's
        # exit then follows)
        if Shiboken.isValid(self.container):
            Shiboken.delete(self.container)
