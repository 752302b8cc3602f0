#!/usr/bin/env bash
# The run folder in ParaView: a short run of the quick baffle scene (a 3D strip), then
# `xvfb-run -a pvbatch paraview_view.py`, which loads the run's view.py, saves a picture and
# checks the arrays, the rotation, the reflection to the whole width and the picture itself.
#   paraview_test.sh SPH SOURCE_DIR OUT
# Exit 77 (skipped) when pvbatch or xvfb-run is missing (make deps installs them).
set -u
sph=${1:?sph}; src=${2:?source dir}; out=${3:?output folder}
command -v pvbatch >/dev/null && command -v xvfb-run >/dev/null || { echo "SKIP: no pvbatch or xvfb-run"; exit 77; }
rm -rf "$out"; mkdir -p "$out"
OMP_NUM_THREADS=1 "$sph" run "$src/designs/scenes/flume-baffles-quick.toml" --out "$out/run" --quiet --threads 1 \
  --set run.end_time=0.04 --set run.snapshot_interval=0.02 --set run.output_interval=0.02 || { echo "FAIL: sph run"; exit 1; }
for f in particles.xdmf boundary.xdmf view.py; do
  [ -s "$out/run/$f" ] || { echo "FAIL: the run folder has no $f"; exit 1; }
done
# -noreset: pvbatch's first X connection (its OpenGL check) closes before its render window
# opens the second, and an X server resets when its last client leaves; a connection during
# the reset is refused ("bad X server connection", pvbatch aborts), about every other time on
# a loaded machine. pvbatch's own exit status decides: xvfb-run's is sometimes its failure to
# clean up its temporary folder.
rm -f "$out/status"
xvfb-run -a -s -noreset sh -c 'pvbatch "$@"; echo $? >"$0"' "$out/status" \
  "$src/tests/integration/paraview_view.py" "$out/run" "$out/view.png" >"$out/pvbatch.log" 2>&1
status=$(cat "$out/status" 2>/dev/null || echo "none (xvfb-run failed)")
grep -E '^(ok|FAIL) ' "$out/pvbatch.log"
[ "$status" = 0 ] && grep -q '^every check holds' "$out/pvbatch.log" ||
  { echo "FAIL: pvbatch exited with $status (see $out/pvbatch.log)"; tail -20 "$out/pvbatch.log"; exit 1; }
echo "picture: $out/view.png"
