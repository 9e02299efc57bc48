#!/usr/bin/env bash
# Screenshot of a Rerun recording on a display-less machine (rerun-sdk 0.36.3).
# Usage: tools/screenshot.sh FILE.rrd OUT.png [WIDTHxHEIGHT]
# Needs: apt-get install -y xvfb mesa-vulkan-drivers   (lavapipe Vulkan, used by wgpu under Xvfb)
# The X screen is deliberately a thin strip: the viewer window (2x scale, larger than the
# screen) still renders in full, and the X pointer, which Xvfb parks at the screen centre and
# xdotool cannot move there, then lies on the empty top bar instead of over a plot (where it
# would leave a hover tooltip in the shot).
# The viewer opens the recording with its saved blueprint (its active tab, e.g. from
# `mountfrf ... --open-tab "Fig. 8"`), saves the PNG and quits. The viewer panics on quit
# ("Failed to take store hub from the Viewer", exit 102) after the PNG is written: harmless,
# so success is judged by the PNG existing. The PNG is at 2x the logical window size.
# `--port auto` makes every call its own viewer, so several can run at once (xvfb-run -a).
set -u
if [ $# -lt 2 ]; then
  echo "usage: $0 FILE.rrd OUT.png [WIDTHxHEIGHT]" >&2
  exit 2
fi
rrd=$1
out=$2
size=${3:-1600x1000}
w=${size%x*}
screen="$((w * 7 / 8))x24x24"   # centre = (w*7/16, 12) physical = (w*7/32, 6) logical: top bar
[ -f "$rrd" ] || { echo "no such recording: $rrd" >&2; exit 2; }
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: apt-get install -y xvfb mesa-vulkan-drivers" >&2; exit 2; }
mkdir -p "$(dirname "$out")"
rm -f "$out"
log=$(mktemp /tmp/rerun-shot.XXXXXX.log)
WGPU_BACKEND=${WGPU_BACKEND:-vulkan} timeout "${SHOT_TIMEOUT:-120}" \
  xvfb-run -a -s "-screen 0 ${screen}" \
  rerun "$rrd" --port auto --renderer vulkan --window-size "$size" --screenshot-to "$out" >"$log" 2>&1
if [ -s "$out" ]; then
  grep -E "ERROR|WARN" "$log" | sed 's/\x1b\[[0-9;]*m//g' | grep -v "Docker\|Software rasterizer\|winit" >&2 || true
  rm -f "$log"
  echo "$out"
else
  echo "screenshot failed; viewer log: $log" >&2
  tail -20 "$log" >&2
  exit 1
fi
