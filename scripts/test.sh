#!/usr/bin/env bash
# Install everything the tests need on a fresh Debian/Ubuntu machine, then run the whole suite.
#   bash scripts/test.sh [pytest args]
# System packages: Xvfb and Mesa GL (the window's tests render under a virtual X server),
# Blender (the glTF import check), Node.js (the Khronos glTF-Validator), python3-venv.
# Needs root or sudo.  Python packages go into the active venv, else into .venv here (made
# if missing): stock Debian/Ubuntu Python refuses a system-wide pip install.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
PKGS="xvfb xauth libgl1 libglx-mesa0 libegl1 libgl1-mesa-dri libglib2.0-0 libdbus-1-3
      libfontconfig1 libfreetype6 libxkbcommon0 libxkbcommon-x11-0 libxcb-cursor0 libxcb-glx0
      libxcb-icccm4 libxcb-image0 libxcb-keysyms1 libxcb-render-util0 libxcb-render0
      libxcb-shape0 libxcb-shm0 libxcb-util1 libxcb-xkb1 blender python3-numpy python3-venv"
command -v npm >/dev/null 2>&1 || PKGS="$PKGS nodejs npm"
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $PKGS >/dev/null
if [ -z "${VIRTUAL_ENV:-}" ]; then
    [ -x .venv/bin/python ] || python3 -m venv .venv
    # shellcheck disable=SC1091
    . .venv/bin/activate
fi
python -m pip install -q --disable-pip-version-check -e ".[test]"
npm install --prefix tests/tools --no-audit --no-fund --loglevel=error
export QT_API=pyside6 PYVISTA_MULTI_SAMPLES=0
# pytest-xvfb starts a virtual screen for the whole run (the GUI tests render with VTK)
exec python -m pytest -q "$@"
