#!/usr/bin/env bash
# Sets up animacy on a fresh Debian/Ubuntu machine: system packages, the Python
# environment in .venv/ (pinned by constraints.txt), and the npm tools.
# Usage: bash setup.sh            (idempotent; safe to re-run)
set -euo pipefail
cd "$(dirname "$0")"

SYSTEM_PACKAGES=(
  libegl1 libgl1-mesa-dri libegl-mesa0   # offscreen OpenGL (EGL on Mesa llvmpipe) for rendering
  libsuitesparse-dev                      # CHOLMOD for scikit-sparse (fast sparse solves in skinning)
  blender python3-numpy                   # headless Blender: glTF/BVH import checks, baseline weights, FBX/OBJ in and FBX out
  assimp-utils                            # ASCII FBX 7.x in (Blender 3.4 reads binary FBX only)
  xvfb xauth                              # a virtual display (xvfb-run) for the Blender add-on's user-interface test
  chromium                                # browser end-to-end tests of the web app (Playwright)
)

# Node.js runs the Khronos glTF-Validator and builds the web front end; any Node >= 18 will do.
command -v npm >/dev/null 2>&1 || SYSTEM_PACKAGES+=(nodejs npm)

if command -v apt-get >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  missing=()
  for p in "${SYSTEM_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ "${#missing[@]}" -gt 0 ]; then
    echo "==> installing system packages: ${missing[*]}"
    $sudo apt-get -o DPkg::Lock::Timeout=600 update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq "${missing[@]}" >/dev/null
  fi
else
  echo "warning: apt-get not found; install these yourself: ${SYSTEM_PACKAGES[*]}" >&2
fi

if command -v blender >/dev/null 2>&1; then
  # Debian's blender ships its Python scripts without bytecode and Blender never writes any,
  # so every headless run compiled its start-up modules and add-ons again (0.4 of its 1.0 CPU s
  # to start, more with the FBX and glTF add-ons: bench/fbx_readers.py --speed). Compile them once.
  echo "==> compiling Blender's Python scripts to bytecode"
  compile="import bpy, compileall; compileall.compile_dir(bpy.utils.system_resource('SCRIPTS'), quiet=1, workers=2)"
  [ "$(id -u)" -eq 0 ] && root="" || root="sudo"
  $root blender -b --factory-startup --python-expr "$compile" >/dev/null 2>&1 \
    || echo "warning: could not compile Blender's scripts; FBX conversions start slower" >&2
fi

PYTHON="${PYTHON:-python3}"
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
  echo "error: animacy needs Python 3.11 (mediapipe 0.10.21 wheels); set PYTHON=/path/to/python3.11" >&2
  exit 2
fi

if [ ! -x .venv/bin/python ]; then
  echo "==> creating .venv"
  "$PYTHON" -m venv .venv
fi
echo "==> installing Python packages (pinned by constraints.txt)"
.venv/bin/python -m pip install -q --upgrade pip setuptools wheel cython
.venv/bin/python -m pip install -q -c constraints.txt -e ".[test,cholmod,batch]"

echo "==> installing npm tools (glTF validator)"
(cd tools && npm ci --silent --no-audit --no-fund)

if [ -f animacy/web/frontend/package.json ]; then
  echo "==> building the web front end"
  (cd animacy/web/frontend && npm ci --silent --no-audit --no-fund && npm run build --silent)
fi
echo "==> ready: .venv/bin/animacy --help"
