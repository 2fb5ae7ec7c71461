"""The window renders under Xvfb: a screenshot that is not blank and shows the regions."""
from __future__ import annotations

import colorsys
import importlib.util
from pathlib import Path

import numpy as np
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QApplication

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "screenshots.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("screenshots", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def read_png(path) -> np.ndarray:
    image = QImage(str(path)).convertToFormat(QImage.Format_RGB888)
    h, w, bpl = image.height(), image.width(), image.bytesPerLine()
    raw = np.frombuffer(image.constBits(), np.uint8, h * bpl).reshape(h, bpl)
    return raw[:, : 3 * w].reshape(h, w, 3).copy()


def saturated_hues(rgb: np.ndarray, *, bins: int = 24, min_share: float = 0.002) -> int:
    """How many of ``bins`` hue bins hold at least ``min_share`` of the pixels (saturated ones)."""
    px = rgb.reshape(-1, 3)[::7] / 255.0
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in px])
    keep = (hsv[:, 1] > 0.3) & (hsv[:, 2] > 0.2)
    counts = np.bincount((hsv[keep, 0] * bins).astype(int) % bins, minlength=bins)
    return int(np.count_nonzero(counts >= min_share * len(px)))


def test_viewport_screenshot_is_not_blank(window):
    window.viewport.render()
    shot = np.asarray(window.viewport.plotter.screenshot(return_img=True))[..., :3]
    assert shot.shape[0] > 300 and shot.std() > 20, "the render is not blank"
    assert saturated_hues(shot) >= 6, "several distinct region colours show"
    h, w = shot.shape[:2]
    centre = shot[h // 4: 3 * h // 4, w // 3: 2 * w // 3].reshape(-1, 3).astype(int)
    assert (np.ptp(centre, axis=1) > 40).mean() > 0.3, "the body fills the middle of the view"


def test_screenshot_script_renders_both_pictures(window, tmp_path):
    paths = _load_script().render_screenshots(QApplication.instance(), window, tmp_path)
    before, after = read_png(paths["window"]), read_png(paths["after_drag"])
    assert before.shape == after.shape and before.shape[1] >= 1200
    assert before.std() > 20 and saturated_hues(before) >= 6
    assert window.session.can_undo, "the script's drag went through the session"
    assert np.abs(before.astype(int) - after.astype(int)).max(axis=2).astype(bool).mean() > 0.001
