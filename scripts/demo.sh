#!/usr/bin/env bash
# The main job: the viewer on the bundled demo scene where a display exists; else a CLI still
# of the same view (precompute the overview, relight it under a 40° sun) written to demo.png.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-runtime-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"
if [ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]; then
    exec cargo run --release -p skyviewer -- assets/demo.glb "$@"
fi
echo "no display: writing a still of the demo scene to demo.png instead of opening the viewer" >&2
cargo run --release -p skycli -- precompute assets/demo.glb --camera overview --codebook 10000 -o demo.skyb
cargo run --release -p skycli -- render demo.skyb --sun-altitude 40 --sun-azimuth 200 --timings -o demo.png
