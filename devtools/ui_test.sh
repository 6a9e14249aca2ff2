#!/usr/bin/env bash
# make ui-test: the Through-the-Lens tool in a real Blender 4.3 window (Debian 13 under Xvfb).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT_DIR="$(bash devtools/ui_root.sh | tail -n 1)"
ZIP="$(ls -t dist/tltc-*.zip | head -n 1)"
NAME="tltc-ui-$$"  # one folder per run: runs from several checkouts may share the cached root
WORK="$ROOT_DIR/tmp/$NAME"
rm -rf "$WORK"
mkdir -p "$WORK/out" "$WORK/user"
cp "$ZIP" "$WORK/tltc.zip"
cp devtools/ui_scenarios.py "$WORK/"
mountpoint -q "$ROOT_DIR/proc" || mount -t proc proc "$ROOT_DIR/proc"
status=0
timeout 900 chroot "$ROOT_DIR" /usr/bin/env BLENDER_USER_RESOURCES=/tmp/$NAME/user HOME=/tmp/$NAME \
  TLTC_UI_ONLY="${TLTC_UI_ONLY:-}" xvfb-run -a -s "-screen 0 1280x800x24" \
  blender --factory-startup --enable-event-simulate --python /tmp/$NAME/ui_scenarios.py \
  -- /tmp/$NAME/tltc.zip /tmp/$NAME/out > "$WORK/log.txt" 2>&1 || status=$?
# Match Photo in the window: two of the real sample photos, copied (never written to where they live).
SAMPLES="${TLTC_EXTERNAL_DATA:-$(cd .. && pwd)/shared/external}/exif-samples"
photo_status=0
if [ -n "${TLTC_UI_ONLY:-}" ]; then
  echo "ui photo: skipped, TLTC_UI_ONLY=$TLTC_UI_ONLY" > "$WORK/log-photo.txt"
elif [ -f "$SAMPLES/gps_DSCN0021.jpg" ] && [ -f "$SAMPLES/hdr_canon_hdr_NO.jpg" ]; then
  mkdir -p "$WORK/photos" "$WORK/user-photo"
  cp "$SAMPLES/gps_DSCN0021.jpg" "$SAMPLES/hdr_canon_hdr_NO.jpg" "$WORK/photos/"
  cp devtools/ui_photo.py "$WORK/"
  timeout 300 chroot "$ROOT_DIR" /usr/bin/env BLENDER_USER_RESOURCES=/tmp/$NAME/user-photo HOME=/tmp/$NAME \
    xvfb-run -a -s "-screen 0 1280x800x24" \
    blender --factory-startup --enable-event-simulate --python /tmp/$NAME/ui_photo.py \
    -- /tmp/$NAME/tltc.zip /tmp/$NAME/out /tmp/$NAME/photos > "$WORK/log-photo.txt" 2>&1 || photo_status=$?
else
  echo "ui photo: skipped, the sample photos are not in $SAMPLES" > "$WORK/log-photo.txt"
fi
mkdir -p out/ui
cp "$WORK"/out/* out/ui/ 2>/dev/null || true
cp "$WORK/log.txt" out/ui/log.txt
cp "$WORK/log-photo.txt" out/ui/log-photo.txt
grep -E "^(PASS|FAIL)|ui scenarios:" "$WORK/log.txt" || tail -n 30 "$WORK/log.txt"
grep -E "^(PASS|FAIL)|ui photo" "$WORK/log-photo.txt" || tail -n 30 "$WORK/log-photo.txt"
rm -rf "$WORK"
[ "$status" -ne 0 ] && exit $status
exit $photo_status
