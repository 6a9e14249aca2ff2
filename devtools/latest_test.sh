#!/usr/bin/env bash
# make test-latest: the extension's tests on Blender 5.2 LTS and 5.3, and the core tests on their
# numpy 2, inside the Debian 13 folder of devtools/ui_root.sh (bpy 5.1 and later need Python 3.13,
# which this machine lacks). One venv per Blender, pinned by requirements-5.2.txt and
# requirements-5.3.txt, cached in the folder (/opt/tltc/venv-<version>). Needs root.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT_DIR="$(bash devtools/ui_root.sh | tail -n 1)"
NAME="tltc-latest-$$"  # one folder per run: runs from several checkouts may share the cached root
WORK="$ROOT_DIR/tmp/$NAME"
EXTERNAL="${TLTC_EXTERNAL_DATA:-$(cd .. && pwd)/shared/external}"
mountpoint -q "$ROOT_DIR/proc" || mount -t proc proc "$ROOT_DIR/proc"
cleanup() {
  mountpoint -q "$WORK/external" && umount "$WORK/external"
  rm -rf "$WORK"
}
trap cleanup EXIT

# pip inside the folder goes out as pip does here: this machine's CA bundle (apt-get rewrites the
# folder's own) and its pip configuration.
cp /etc/ssl/certs/ca-certificates.crt "$ROOT_DIR/etc/ssl/certs/ca-certificates.crt"
for conf in /etc/pip.conf /etc/xdg/pip "$HOME/.config/pip" "$HOME/.pip"; do
  if [ -e "$conf" ]; then
    mkdir -p "$ROOT_DIR$(dirname "$conf")"
    rm -rf "${ROOT_DIR:?}$conf"
    cp -r "$conf" "$ROOT_DIR$conf"
  fi
done

# The checkout as it is (tracked and new files), copied in; the real data bound in, read-only.
mkdir -p "$WORK/src" "$WORK/home"
git ls-files -co --exclude-standard -z | xargs -0 cp --parents -t "$WORK/src"
# The core the regression tests compare with, extracted here (there is no git in the folder).
REF="$(sed -n 's/^REFERENCE = "\(.*\)".*/\1/p' devtools/reference_core.py)"
mkdir -p "$WORK/reference"
if git archive "$REF" core | tar -x -C "$WORK/reference" 2>/dev/null; then
  mv "$WORK/reference/core" "$WORK/reference/core_$REF"
fi
DATA_ENV="TLTC_REFERENCE_CORES=/tmp/$NAME/reference"
if [ -d "$EXTERNAL" ]; then
  mkdir -p "$WORK/external"
  mount --bind "$EXTERNAL" "$WORK/external"
  mount -o remount,bind,ro "$WORK/external"
  DATA_ENV="$DATA_ENV TLTC_EXTERNAL_DATA=/tmp/$NAME/external"
fi

status=0
first=1
for REQ in requirements-5.2.txt requirements-5.3.txt; do
  VERSION="$(sed -n 's/^bpy==//p' "$REQ")"
  VENV="/opt/tltc/venv-$VERSION"
  STAMP="$(sha256sum "$REQ" | cut -c1-16)"
  if [ "$(cat "$ROOT_DIR$VENV/.installed" 2>/dev/null)" != "$STAMP" ]; then
    echo "test-latest: installing $REQ into $VENV (about 400 MB the first time)"
    cp "$REQ" "$WORK/$REQ"
    rm -rf "${ROOT_DIR:?}$VENV"
    chroot "$ROOT_DIR" /bin/sh -c "python3 -m venv $VENV && $VENV/bin/pip install --quiet --disable-pip-version-check -r /tmp/$NAME/$REQ"
    echo "$STAMP" > "$ROOT_DIR$VENV/.installed"
  fi
  run() {
    chroot "$ROOT_DIR" /usr/bin/env HOME="/tmp/$NAME/home" $DATA_ENV /bin/sh -c "cd /tmp/$NAME/src && $*"
  }
  if [ "$first" = 1 ]; then
    echo "test-latest: core tests on $(run "$VENV/bin/python -c 'import numpy, sys; print(\"numpy\", numpy.__version__, \"Python\", sys.version.split()[0])'")"
    run "$VENV/bin/python -m pytest tests --ignore=tests/blender -p no:cacheprovider" || status=1
    first=0
  fi
  echo "test-latest: Blender tests on bpy $VERSION"
  run "$VENV/bin/python -m pytest tests/blender -p no:cacheprovider" || status=1
done
exit $status
