#!/usr/bin/env bash
# Installs everything corrkit needs on a fresh Debian machine: system libraries for Open3D's
# offscreen (EGL) rendering and Qt's offscreen platform, then the package in editable mode with its
# dev extra (the app, cholespy, the test tools, ruff and the documentation tools).
set -euo pipefail
cd "$(dirname "$0")"
SYSTEM_PACKAGES=(
  libusb-1.0-0 libudev1 libgomp1
  libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgles2
  libx11-6 libxext6 libxrender1 libxi6 libsm6 libice6 libx11-xcb1
  libxkbcommon0 libxkbcommon-x11-0 libfontconfig1 libfreetype6 libdbus-1-3 libglib2.0-0
  libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0 libxcb-render-util0
  libxcb-xinerama0 libxcb-randr0 libxcb-shape0 libxcb-xfixes0 libxcb-xkb1
  xvfb xauth
)
if command -v apt-get >/dev/null 2>&1; then
  SUDO=""
  if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
  missing=()
  for p in "${SYSTEM_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
fi
# A system Python under PEP 668 refuses pip; say what to do instead of failing halfway.
if python3 - <<'PY'
import os, subprocess, sys, sysconfig
def yes(value):  # pip's reading of a boolean option (strtobool): PIP_BREAK_SYSTEM_PACKAGES=0 is no
    return value.strip().strip("'\"").lower() in ("1", "y", "yes", "t", "true", "on")
def allowed():  # the override pip itself honours: the environment variable, else pip.conf's break-system-packages
    if "PIP_BREAK_SYSTEM_PACKAGES" in os.environ:
        return yes(os.environ["PIP_BREAK_SYSTEM_PACKAGES"])
    try:
        out = subprocess.run([sys.executable, "-m", "pip", "config", "list"], capture_output=True, text=True,
                             timeout=120).stdout
    except (OSError, subprocess.SubprocessError):
        return False
    rows = [line.split("=", 1) for line in out.splitlines() if "=" in line]
    return any(key.endswith(".break-system-packages") and yes(value) for key, value in rows)
managed = os.path.exists(os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED"))
in_venv = sys.prefix != sys.base_prefix
sys.exit(0 if managed and not in_venv and not allowed() else 1)
PY
then
  echo "setup.sh: $(command -v python3) is a system Python that refuses pip installs (PEP 668)." >&2
  echo "Create and activate a virtual environment, then run ./setup.sh again:" >&2
  echo "  sudo apt-get install python3-venv && python3 -m venv ~/.venvs/corrkit && . ~/.venvs/corrkit/bin/activate" >&2
  exit 1
fi
python3 -m pip install --quiet --upgrade pip setuptools wheel
python3 -m pip install --quiet -e ".[dev]"
