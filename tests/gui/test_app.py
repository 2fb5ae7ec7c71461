"""The console script: ``scanrig-gui [SCAN | NAME.rig.json]``."""
from __future__ import annotations

import os
import subprocess
import sys
import time

from scanrig_gui import app


def test_bundled_sample_is_the_first_ply_in_resources(tmp_path, monkeypatch):
    monkeypatch.setattr(app, "RESOURCE_DIRS", (tmp_path,))
    monkeypatch.setattr(app.importlib.resources, "files", lambda pkg: tmp_path / "nothing")
    assert app.bundled_sample() is None
    (tmp_path / "b.ply").write_bytes(b"")
    (tmp_path / "a.ply").write_bytes(b"")
    assert app.bundled_sample() == tmp_path / "a.ply"


def test_scanrig_gui_opens_a_scan_and_keeps_running(scan_path, tmp_path):
    """The console script in its own process: it opens the scan (its recent-files list says
    so) and is still running afterwards."""
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path / "config"),
               XDG_DATA_HOME=str(tmp_path / "data"), HOME=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "scanrig_gui.app", str(scan_path)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ini = tmp_path / "config" / "scanrig" / "scanrig-gui.ini"
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if ini.exists() and scan_path.name in ini.read_text():
                break
            time.sleep(0.5)
        assert proc.poll() is None, f"scanrig-gui exited: {proc.communicate()[1][-2000:]}"
        assert ini.exists() and scan_path.name in ini.read_text(), "the scan was opened"
        time.sleep(2)
        assert proc.poll() is None, "still running after opening"
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err, err[-2000:]
