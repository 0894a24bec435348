#!/usr/bin/env bash
# Install hairgen for use on a Debian machine (idempotent): Mesa's EGL/OSMesa for the offscreen
# preview, a virtual environment at .venv with the project (no test tools), its sources compiled
# and its numba kernels warmed, so that the first build does not wait for them.
#   bash install.sh            install, one line of progress per phase
#   bash install.sh --check    only check what the install needs; exit 0 if it has it all
# Every check runs before anything is installed: a missing tool stops the script at once, with one
# line naming what to install. The test rig (.ci/setup) runs this script, then adds its own tools.
set -euo pipefail
cd "$(dirname "$0")"

say() { echo "hairgen install: $*"; }
need() { echo "hairgen install: $*" >&2; exit 1; }

check=0
case "${1-}" in
  "") ;;
  --check) check=1 ;;
  *) need "unknown option ${1}: use no option to install, or --check" ;;
esac

debs=(libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)

# The Debian packages of `debs` not installed (all of them where dpkg is missing).
missing_debs() {
  local p
  for p in "$@"; do
    command -v dpkg >/dev/null 2>&1 && dpkg -s "$p" >/dev/null 2>&1 || echo "$p"
  done
}

# Installing `missing` needs apt-get, and root or sudo: checked before anything is installed.
check_apt() {
  [ $# -eq 0 ] && return 0
  command -v apt-get >/dev/null 2>&1 ||
    need "needs apt-get (Debian) to install $*; install them by hand, then rerun"
  [ "$(id -u)" -eq 0 ] || command -v sudo >/dev/null 2>&1 ||
    need "needs root or sudo (Debian: apt-get install sudo) to install $*"
}

apt_install() {
  [ $# -eq 0 ] && return 0
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "$@"
}

mapfile -t missing < <(missing_debs "${debs[@]}")
check_apt "${missing[@]}"
if [ ! -x .venv/bin/python ]; then
  command -v python3 >/dev/null 2>&1 ||
    need "needs python3 >= 3.11 (Debian: apt-get install python3 python3-venv)"
  python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' ||
    need "needs python3 >= 3.11, found $(python3 -V 2>&1); install a newer one, then rerun"
  # Debian ships venv's pip bootstrap (ensurepip) apart, in python3-venv.
  python3 -c 'import venv, ensurepip' >/dev/null 2>&1 ||
    need "needs python3's venv and ensurepip (Debian: apt-get install python3-venv)"
fi
[ $check -eq 1 ] && exit 0

if [ ${#missing[@]} -gt 0 ]; then
  say "system packages (Mesa for the preview): ${missing[*]} ..."
  apt_install "${missing[@]}"
else
  say "system packages (Mesa for the preview): installed already"
fi
if [ ! -x .venv/bin/python ]; then
  say "virtual environment .venv ..."
  python3 -m venv .venv
else
  say "virtual environment .venv: there already"
fi
say "hairgen and its dependencies into .venv (pip) ..."
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e .
# An editable install compiles nothing, and where PYTHONDONTWRITEBYTECODE is set every run would
# recompile hairgen's sources.
say "compiling hairgen's sources ..."
.venv/bin/python -m compileall -q hairgen
say "compiling numba's kernels (hairgen warm) ..."
.venv/bin/hairgen warm >/dev/null
say "done: .venv/bin/hairgen build configs/default.yaml"
