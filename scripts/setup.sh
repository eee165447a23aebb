#!/usr/bin/env bash
# Sets up everything ae-reorient needs on this machine: a Vulkan driver SAPIEN can render with, a
# virtual environment with the pinned dependencies, the project installed in it (editable).
# Idempotent: a second run checks and returns in about a second.
#
#   bash scripts/setup.sh          (what `make setup`, `make demo` and `make test` call)
#   AER_VENV=path PYTHON=python3.11 bash scripts/setup.sh
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${AER_VENV:-.venv}
PYTHON=${PYTHON:-$(command -v python3.11 || command -v python3)}
LAVAPIPE_ICD=/usr/share/vulkan/icd.d/lvp_icd.json

log() { printf '[setup] %s\n' "$*"; }

# --- 1. Vulkan driver -------------------------------------------------------------------------------
# An NVIDIA machine keeps its GPU driver. Otherwise SAPIEN needs Mesa's lavapipe >= 24 (Debian 12's stock
# Mesa 22.3 lacks descriptorBindingPartiallyBound; bookworm-backports has Mesa 25).
mesa_major() {
  dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^[0-9]+://; s/\..*//' || true
}

have_nvidia() { command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; }

ensure_vulkan() {
  if have_nvidia; then
    log "NVIDIA GPU found: rendering with its driver"
    return
  fi
  local major; major=$(mesa_major)
  if [ -n "$major" ] && [ "$major" -ge 24 ] && [ -f "$LAVAPIPE_ICD" ] && ldconfig -p | grep -q libvulkan.so.1; then
    return
  fi
  . /etc/os-release
  local cmd
  case "${ID:-}:${VERSION_CODENAME:-}" in
    debian:bookworm)
      cmd="echo 'deb http://deb.debian.org/debian bookworm-backports main' > /etc/apt/sources.list.d/bookworm-backports.list && apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1" ;;
    debian:*|ubuntu:*)
      cmd="apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1" ;;
    *)
      log "no Vulkan driver SAPIEN can use, and this is not Debian/Ubuntu: install Mesa >= 24 (lavapipe) or a GPU driver"
      return ;;
  esac
  if [ "$(id -u)" = 0 ]; then
    log "installing Mesa's lavapipe Vulkan driver (current mesa-vulkan-drivers: ${major:-none})"
    bash -c "$cmd"
  else
    log "SAPIEN needs Mesa's lavapipe >= 24 (found: ${major:-none}). Run as root:"
    log "  sudo bash -c \"$cmd\""
  fi
}

# --- 2. A Fortran compiler ---------------------------------------------------------------------------
# escnn (the equivariant FCN, in the test extra) needs py3nj, which PyPI has only as source: it builds with gfortran.
ensure_fortran() {
  command -v gfortran >/dev/null 2>&1 && return
  local cmd="apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gfortran"
  if [ "$(id -u)" = 0 ]; then
    log "installing gfortran (escnn's py3nj builds from source)"
    bash -c "$cmd"
  else
    log "escnn's py3nj builds from source and needs gfortran. Run as root:"
    log "  sudo bash -c \"$cmd\""
  fi
}

# --- 3. Python environment --------------------------------------------------------------------------
ensure_venv() {
  local stamp="$VENV/.aer-installed" want
  want=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return
  fi
  [ -x "$VENV/bin/python" ] || { log "creating $VENV with $PYTHON"; "$PYTHON" -m venv "$VENV"; }
  log "installing the pinned dependencies and the project (first time: a few minutes)"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  "$VENV/bin/python" -m pip install -q -e ".[test]"
  # opencv-python (pulled by sapien) and opencv-python-headless both own cv2/: the headless one goes last.
  "$VENV/bin/python" -m pip install -q --force-reinstall --no-deps "opencv-python-headless==4.10.0.84"
  echo "$want" > "$stamp"
}

ensure_vulkan
ensure_fortran
ensure_venv
log "ready: $VENV ($("$VENV/bin/python" -c 'import torch, mani_skill, numpy; print(f"torch {torch.__version__}, mani_skill {mani_skill.__version__}, numpy {numpy.__version__}")'))"
