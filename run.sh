#!/usr/bin/env bash
# depthpuppet set-up and entry points. Everything a fresh Debian/Ubuntu machine with Python 3.11
# needs is installed on the way: system libraries (when root; otherwise the one apt command to run
# is printed), a virtual environment in .venv, and the project with its dependencies.
#
#   bash run.sh demo [name:=value ...]   the full graph on a bundled take (no camera, no display needed)
#   bash run.sh test [pytest args ...]   the test suite
#   bash run.sh shell                    a shell with the venv on PATH
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"

# Open3D: OpenMP, GL/EGL, X11 client and udev libraries; headless rendering through Mesa's EGL
# (llvmpipe). OpenNI2 and its drivers (Dummy device, .oni files, PrimeSense) for the sensor node,
# which also need libusb.
APT_PACKAGES=(libgomp1 libgl1 libegl1 libegl-mesa0 libgl1-mesa-dri libx11-6 libudev1 libusb-1.0-0 libopenni2-0)
VENV=.venv

log() { printf '[run.sh] %s\n' "$*" >&2; }

ensure_apt() {
  local missing=()
  for p in "${APT_PACKAGES[@]}" "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    log "installing system packages: ${missing[*]}"
    apt_wait update -qq
    apt_wait install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    log "missing system packages; run this once, then try again:"
    echo "sudo apt-get install -y ${missing[*]}"
    exit 1
  fi
}

# apt-get, waiting (up to 10 min) while another apt/dpkg process holds its lock instead of failing
apt_wait() {
  local out i
  for i in $(seq 1 120); do
    if out=$(DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=5 "$@" 2>&1); then
      [ -n "$out" ] && printf '%s\n' "$out"
      return 0
    fi
    if ! grep -qiE 'could not get lock|unable to acquire|is another process using it|lock-frontend' <<<"$out"; then
      printf '%s\n' "$out" >&2; return 1
    fi
    [ "$i" -eq 1 ] && log "another apt process holds the package lock; waiting for it"
    sleep 5
  done
  printf '%s\n' "$out" >&2; return 1
}

find_python() {
  for py in python3.11 python3.12 python3.13 python3; do
    if command -v "$py" >/dev/null && "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
      echo "$py"; return 0
    fi
  done
  log "Python 3.11 or newer is needed (apt-get install python3.11)"; exit 1
}

ensure_venv() {
  local py; py=$(find_python)
  if [ ! -x "$VENV/bin/python" ]; then
    if ! "$py" -m venv "$VENV" 2>/dev/null; then
      rm -rf "$VENV"
      ensure_apt python3-venv "$(basename "$py")-venv"
      "$py" -m venv "$VENV"
    fi
  fi
  # reinstall only when the project's requirements changed
  local stamp="$VENV/.installed" want
  want=$(sha256sum pyproject.toml | cut -d' ' -f1)
  if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    log "installing depthpuppet and its dependencies into $VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip
    "$VENV/bin/python" -m pip install -q -e ".[test]"
    echo "$want" > "$stamp"
  fi
}

cmd=${1:-help}
[ $# -gt 0 ] && shift
case "$cmd" in
  demo)
    ensure_apt; ensure_venv
    exec "$VENV/bin/depthpuppet" launch launch/demo.yaml "$@" ;;
  test)
    ensure_apt; ensure_venv
    exec "$VENV/bin/python" -m pytest "$@" ;;
  shell)
    ensure_apt; ensure_venv
    PATH="$PWD/$VENV/bin:$PATH" exec "${SHELL:-bash}" ;;
  *)
    sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; [ "$cmd" = help ] ;;
esac
