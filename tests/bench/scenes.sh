#!/usr/bin/env bash
# Wall time of each shipped flume scene at its own resolution (dx = 10 mm, the demo's), in the
# model `auto` picks (plane strain or the mirror strip) and in the full 3D width, over the first
# T seconds of simulated time (the release and the run down the slope, every particle still in
# the domain; later steps cost up to a quarter more: the strip of flume-baffles.toml took 46.7 ms
# per step from 0.87 s to rest against 36.7 ms here). Prints a markdown table; docs/performance.md
# ("Flume scenes at dx = 10 mm") holds the measured one.
#   make bench-scenes                 T=0.2 s, 2 threads, sph of build-bench
#   T=0.1 THREADS=1 tests/bench/scenes.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
SPH=${SPH:-build-bench/engine/sph}
T=${T:-0.2}
THREADS=${THREADS:-2}
OUT=${OUT:-$(mktemp -d)}
SCENES=${SCENES:-"flume flume-check-dams flume-baffles flume-baffles-tall"}

key() { sed -n "s/^$1 = \"\{0,1\}\([^\"]*\)\"\{0,1\}$/\1/p" "$2"; }

echo "sph: $SPH, to t = $T s, $THREADS threads, runs in $OUT, $(date -u '+%F %H:%M') UTC, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| scene | model | width fraction | material | virtual | steps | wall s | CPU s | ms per step | M particle-steps/s |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for scene in $SCENES; do
  for model in auto full; do
    dir="$OUT/$scene-$model"
    TIMEFORMAT='%R %U %S'
    { time "$SPH" run "designs/scenes/$scene.toml" --out "$dir" --threads "$THREADS" --quiet \
        --set run.end_time="$T" --set run.model="$model" >"$dir.log" 2>&1 ; } 2>"$dir.time"
    read -r wall user sys <"$dir.time"
    s="$dir/summary.toml"
    n=$(key particles "$s"); nb=$(key boundary_particles "$s"); steps=$(key steps "$s")
    printf "| %s | %s | %.4g | %s | %s | %s | %.1f | %.1f | %.1f | %.3f |\n" "$scene" \
      "$(key model.kind "$s")" "$(key model.width_fraction "$s")" "$n" "$nb" "$steps" "$wall" \
      "$(echo "$user + $sys" | bc)" "$(echo "1000 * $wall / $steps" | bc -l)" \
      "$(echo "$n * $steps / $wall / 1000000" | bc -l)"
  done
done
