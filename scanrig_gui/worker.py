"""Open a scan or a rig in a worker thread, so the window stays responsive.

Each request is a frozen ``OpenRequest`` with a fresh id; only the newest request's result is
delivered (``loaded`` / ``failed``), an older one's is dropped when it arrives.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from . import one_line


def default_opener(path, *, progress=None):
    """``RigSession.open`` (imported late: the window can start before a session is asked),
    simplifying on the other core when one is free."""
    from scanrig.machine import has_free_core
    from scanrig.session import RigSession

    return RigSession.open(path, progress=progress, parallel=has_free_core())


@dataclass(frozen=True)
class OpenRequest:
    id: int
    path: Path


class _Relay(QObject):
    """Lives in the GUI thread; the worker emits through it (queued to the GUI thread)."""

    done = Signal(object, object)            # request, session
    error = Signal(object, str)              # request, message
    progress = Signal(object, float, str)    # request, fraction, text


class _OpenJob(QRunnable):
    def __init__(self, request: OpenRequest, opener: Callable, relay: _Relay) -> None:
        super().__init__()
        self.request, self.opener, self.relay = request, opener, relay
        self.setAutoDelete(True)

    def run(self) -> None:
        req = self.request
        try:
            session = self.opener(req.path,
                                  progress=lambda f, t="": self.relay.progress.emit(req, float(f), str(t)))
        except BaseException as exc:  # noqa: BLE001 - reported to the window, never raised here
            self.relay.error.emit(req, one_line(exc))
            return
        self.relay.done.emit(req, session)


class SessionLoader(QObject):
    """Runs ``opener(path, progress=...)`` off the GUI thread; delivers only the newest result."""

    loaded = Signal(object, object)          # OpenRequest, session
    failed = Signal(object, str)             # OpenRequest, one-line message
    progress = Signal(object, float, str)    # OpenRequest, fraction in [0, 1], text
    dropped = Signal(object)                 # OpenRequest whose result came too late

    def __init__(self, opener: Callable | None = None, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.opener = opener or default_opener
        self.pool = QThreadPool(self)
        self.pool.setMaxThreadCount(2)
        self._ids = itertools.count(1)
        self.latest: OpenRequest | None = None
        self.relay = _Relay(self)
        self.relay.done.connect(self._on_done)
        self.relay.error.connect(self._on_error)
        self.relay.progress.connect(self._on_progress)

    @property
    def busy(self) -> bool:
        return self.latest is not None

    def request(self, path) -> OpenRequest:
        req = OpenRequest(next(self._ids), Path(path))
        self.latest = req
        self.pool.start(_OpenJob(req, self.opener, self.relay))
        return req

    def cancel(self) -> None:
        """Forget the request in flight: its result will be dropped."""
        self.latest = None

    def wait(self, msecs: int = -1) -> bool:
        return self.pool.waitForDone(msecs)

    def _current(self, req: OpenRequest) -> bool:
        if req != self.latest:
            self.dropped.emit(req)
            return False
        self.latest = None
        return True

    def _on_done(self, req, session) -> None:
        if self._current(req):
            self.loaded.emit(req, session)

    def _on_error(self, req, message) -> None:
        if self._current(req):
            self.failed.emit(req, message)

    def _on_progress(self, req, fraction, text) -> None:
        if req == self.latest:
            self.progress.emit(req, fraction, text)
