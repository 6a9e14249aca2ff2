#!/usr/bin/env bash
# Set up (once) a Debian 13 folder for the tests that need more than this machine has: Blender 4.3
# and Xvfb for the real-window tests (make ui-test), Python 3.13 for bpy 5.2 and 5.3 (make test-latest).
# The folder is cached outside the checkout: $TLTC_UI_ROOT, default ~/.cache/tltc/ui-root. Needs root
# (debootstrap, chroot, mount).
set -euo pipefail
ROOT_DIR="${TLTC_UI_ROOT:-$HOME/.cache/tltc/ui-root}"
# What the folder holds; a folder made with an older list is brought up to date.
PACKAGES="blender xvfb xauth imagemagick python3-numpy python3.13-venv libegl1 libgl1-mesa-dri libegl-mesa0 ca-certificates"
READY="$ROOT_DIR/.tltc-ready"
if [ -x "$ROOT_DIR/usr/bin/blender" ] && [ -f "$READY" ] && [ "$(cat "$READY")" = "$PACKAGES" ]; then
  echo "$ROOT_DIR"
  exit 0
fi
if ! command -v debootstrap >/dev/null; then
  apt-get update -qq >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >&2
fi
mkdir -p "$ROOT_DIR"
if [ ! -x "$ROOT_DIR/usr/bin/apt-get" ]; then
  debootstrap --variant=minbase trixie "$ROOT_DIR" >&2
fi
cp /etc/resolv.conf "$ROOT_DIR/etc/resolv.conf"
mountpoint -q "$ROOT_DIR/proc" || mount -t proc proc "$ROOT_DIR/proc"
chroot "$ROOT_DIR" /bin/sh -c "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $PACKAGES" >&2
echo "$PACKAGES" > "$READY"
echo "$ROOT_DIR"
