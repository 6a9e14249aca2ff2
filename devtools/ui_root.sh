#!/usr/bin/env bash
# Set up (once) a Debian 13 folder holding Blender 4.3 and Xvfb for the real-window tests.
# The folder is cached outside the checkout: $TLTC_UI_ROOT, default ~/.cache/tltc/ui-root.
set -euo pipefail
ROOT_DIR="${TLTC_UI_ROOT:-$HOME/.cache/tltc/ui-root}"
if [ -x "$ROOT_DIR/usr/bin/blender" ] && [ -x "$ROOT_DIR/usr/bin/xvfb-run" ] && [ -f "$ROOT_DIR/.tltc-ready" ]; then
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
chroot "$ROOT_DIR" /bin/sh -c 'apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends blender xvfb xauth imagemagick python3-numpy' >&2
touch "$ROOT_DIR/.tltc-ready"
echo "$ROOT_DIR"
