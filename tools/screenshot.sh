#!/usr/bin/env bash
# Screenshot of a Rerun recording on a display-less machine (rerun-sdk 0.36.3, `rerun` on PATH).
#
# Usage: tools/screenshot.sh FILE.rrd OUT.png [WIDTHxHEIGHT]      (default 1600x1000)
#
# Needs once: apt-get install -y mesa-vulkan-drivers   (lavapipe: Vulkan on the CPU; with only
# llvmpipe GL, `rerun --headless` panics "Failed to get render context")
#
# How: a headless viewer (WGPU_BACKEND=vulkan) on a free port; the file is streamed into it by
# `rerun FILE.rrd --port P` (which finds the viewer there and forwards the file to it, then exits);
# after SHOT_WAIT seconds (default 4) the PNG is requested over gRPC with
# rerun.experimental.ViewerClient.save_screenshot; then that viewer is stopped (its own process
# group only). The recording opens with its own blueprint (active tab, e.g. from
# `mountfrf ... --open-tab "Fig. 8"`, and selected timeline).
#
# Why not `xvfb-run rerun FILE.rrd --screenshot-to OUT.png`: it works (with xvfb installed) but
# shoots after a fixed few frames, before a multi-MB file has finished loading, so a recording
# whose blueprint comes at its end (mountfrf paper) is shown with the viewer's default layout.
#
# Env: SHOT_WAIT (s, default 4), SHOT_TIMEOUT (s, default 120), SHOT_VIEWER_LOG (keep log there).
set -u
if [ $# -lt 2 ]; then
  echo "usage: $0 FILE.rrd OUT.png [WIDTHxHEIGHT]" >&2
  exit 2
fi
rrd=$(readlink -f "$1")
out=$2
size=${3:-1600x1000}
wait_s=${SHOT_WAIT:-4}
limit=${SHOT_TIMEOUT:-120}
[ -f "$rrd" ] || { echo "no such recording: $1" >&2; exit 2; }
command -v rerun >/dev/null || { echo "rerun missing: pip install rerun-sdk==0.36.3" >&2; exit 2; }
mkdir -p "$(dirname "$out")"
out=$(readlink -f "$out")
rm -f "$out"
log=${SHOT_VIEWER_LOG:-$(mktemp /tmp/rerun-shot.XXXXXX.log)}

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
url="rerun+http://127.0.0.1:$port/proxy"

# The viewer in its own process group, so that exactly it (and its children) can be stopped.
WGPU_BACKEND=vulkan setsid timeout "$limit" rerun --headless --port "$port" --window-size "$size" \
  --hide-welcome-screen >"$log" 2>&1 &
viewer=$!
stop_viewer() { kill -- -"$viewer" 2>/dev/null; wait "$viewer" 2>/dev/null; }
trap stop_viewer EXIT

# Wait for the viewer's gRPC port.
for _ in $(seq 1 100); do
  python3 -c "import socket,sys; s=socket.socket(); sys.exit(s.connect_ex(('127.0.0.1',$port)))" && break
  kill -0 "$viewer" 2>/dev/null || break
  sleep 0.2
done

status=0
if ! timeout "$limit" rerun "$rrd" --port "$port" >>"$log" 2>&1; then
  echo "streaming $rrd to the viewer failed" >&2
  status=1
fi
if [ $status -eq 0 ]; then
  sleep "$wait_s"
  timeout "$limit" python3 - "$url" "$out" <<'EOF' >>"$log" 2>&1 || status=1
import sys, time, os
from rerun.experimental import ViewerClient
url, out = sys.argv[1], sys.argv[2]
ViewerClient.connect(url).save_screenshot(out)
for _ in range(100):
    if os.path.exists(out) and os.path.getsize(out) > 0:
        break
    time.sleep(0.1)
EOF
fi
sleep 0.5
if [ $status -eq 0 ] && [ -s "$out" ]; then
  # Viewer errors worth knowing about (e.g. an unknown view class in the blueprint).
  sed 's/\x1b\[[0-9;]*m//g' "$log" | grep -E " (ERROR|WARN) " \
    | grep -v "Docker\|Software rasterizer\|software rasterizer\|loss of performance" \
    | sed 's/^[^ ]* *//' | sort | uniq -c >&2 || true
  [ -z "${SHOT_VIEWER_LOG:-}" ] && rm -f "$log"
  echo "$out"
else
  echo "screenshot failed; viewer log: $log" >&2
  tail -20 "$log" >&2
  exit 1
fi
