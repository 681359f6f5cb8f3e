#!/usr/bin/env bash
# Headless rendering (MUJOCO_GL=egl) needs EGL and Mesa's software rasteriser. Install them when we can, else say how.
set -u
packages="libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libosmesa6"
if ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so'; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing GL libraries for headless rendering: $packages"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $packages) >/dev/null 2>&1 \
    && exit 0
  echo "warning: apt-get could not install $packages" >&2
fi
echo "note: headless rendering needs: sudo apt-get install $packages" >&2
exit 0
