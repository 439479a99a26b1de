#!/usr/bin/env bash
# The README's screenshot of the live view (docs/viewer.png): the small preset (seed 0) run with
# the KLD method, recorded with `gtslam run --rerun`, opened in the real rerun viewer on a
# virtual X display (Xvfb, Mesa's software Vulkan) and captured by the viewer itself
# (`rerun --screenshot-to`), then scaled to 1600 px wide.
#
#   scripts/viewer_screenshot.sh [WORK_DIR]      (about 3 minutes)
#
# Needs gtslam[view] in .venv and Debian's xvfb, xdotool, mesa-vulkan-drivers and imagemagick:
#   apt-get install xvfb xdotool mesa-vulkan-drivers imagemagick
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
WORK=${1:-$(mktemp -d)}
OUT=docs/viewer.png
for tool in Xvfb xdotool convert; do
    command -v "$tool" > /dev/null || { echo "needs $tool (see this script's header)" >&2; exit 1; }
done
[ -d "$WORK/small" ] || "$BIN/gtslam" synth --preset small "$WORK/small" --no-progress
[ -f "$WORK/small.rrd" ] || "$BIN/gtslam" run "$WORK/small" --method kld --out "$WORK/run" --rerun "$WORK/small.rrd" \
    --overwrite --no-progress

# The viewer plays a recording from its first frame: a blueprint that plays it fast, so that
# the screenshot shows the whole map (the viewer stops at the last frame).
"$BIN/python" -c "import sys; from gtslam.view import blueprint; blueprint(playback_speed=6).save('gtslam', sys.argv[1])" \
    "$WORK/end.rbl"

DISPLAY_NUMBER=97
Xvfb ":$DISPLAY_NUMBER" -screen 0 1700x1100x24 > "$WORK/xvfb.log" 2>&1 &
XVFB=$!
trap 'kill $XVFB 2> /dev/null || true' EXIT
sleep 2
mkdir -p "$WORK/xdg" && chmod 700 "$WORK/xdg"
rm -f "$WORK/viewer.png"
DISPLAY=":$DISPLAY_NUMBER" XDG_RUNTIME_DIR="$WORK/xdg" timeout 300 "$BIN/rerun" "$WORK/small.rrd" \
    "$WORK/end.rbl" --window-size 1600x1000 --screenshot-to "$WORK/viewer.png" \
    > "$WORK/viewer.log" 2>&1 &
VIEWER=$!
# The pointer onto the blank middle of the viewer's top bar once its window is up, so that no
# hover tooltip covers a view.
for _ in $(seq 50); do
    WINDOW=$(DISPLAY=":$DISPLAY_NUMBER" xdotool search --onlyvisible --name rerun 2> /dev/null | head -1) \
        && [ -n "$WINDOW" ] && break
    sleep 0.2
done
DISPLAY=":$DISPLAY_NUMBER" xdotool mousemove --window "${WINDOW:?no viewer window appeared}" 1000 12
wait $VIEWER
convert "$WORK/viewer.png" -resize 1400x -colors 128 -define png:compression-level=9 "$OUT"
echo "wrote $OUT ($(stat -c %s "$OUT") bytes) from the viewer on $WORK/small.rrd"
