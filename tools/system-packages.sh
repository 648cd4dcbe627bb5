#!/usr/bin/env bash
# The Debian packages BlanketGen needs outside the venv, installed where missing:
# Mesa's EGL for the raster renderer's headless OpenGL, and chromium, which the HTML
# report's browser test drives through playwright (playwright's own browser download
# cannot work offline). As root they are installed with apt-get; otherwise one line
# names them, and the make target goes on.
set -euo pipefail
missing=()
ldconfig -p 2>/dev/null | grep libEGL_mesa > /dev/null || missing+=(libegl1 libegl-mesa0 libgl1-mesa-dri)
command -v chromium > /dev/null || missing+=(chromium)
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get > /dev/null; then
    echo "installing system packages: ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -o DPkg::Lock::Timeout=600 "${missing[@]}" > /dev/null
else
    echo "blanketgen: missing system packages, install them with: sudo apt-get install ${missing[*]}" >&2
fi
