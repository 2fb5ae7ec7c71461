"""The open worker: the window stays responsive and a stale result is dropped."""
from __future__ import annotations

import threading
import time

from scanrig.errors import ScanError
from scanrig_gui.worker import SessionLoader


def test_only_the_newest_request_is_delivered(qtbot):
    release = threading.Event()

    def opener(path, *, progress=None):
        progress(0.5, "halfway")
        if str(path) == "slow":
            release.wait(10)
        return f"session:{path}"

    loader = SessionLoader(opener)
    got, dropped = [], []
    loader.loaded.connect(lambda req, s: got.append(s))
    loader.dropped.connect(dropped.append)
    slow = loader.request("slow")
    with qtbot.waitSignal(loader.loaded, timeout=5000):
        loader.request("fast")
    release.set()
    qtbot.waitUntil(lambda: bool(dropped), timeout=5000)
    assert got == ["session:fast"] and dropped == [slow]
    assert not loader.busy


def test_errors_arrive_as_one_line_and_the_gui_thread_is_free(qtbot):
    def opener(path, *, progress=None):
        time.sleep(0.3)
        raise ScanError("scan has no faces: got a point cloud of 12 points; mesh it first")

    loader = SessionLoader(opener)
    ticks = []
    timer_start = time.perf_counter()
    loader.request("cloud.ply")
    with qtbot.waitSignal(loader.failed, timeout=5000) as blocker:
        while time.perf_counter() - timer_start < 0.2:
            qtbot.wait(10)
            ticks.append(1)
    assert len(ticks) >= 5, "the event loop ran while the worker opened"
    assert blocker.args[1] == "scan has no faces: got a point cloud of 12 points; mesh it first"
