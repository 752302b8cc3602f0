#!/usr/bin/env bash
# Bit-identity of the engine's outputs: a restructuring of the code must not change a single bit
# of what a run writes. Runs fixed scenes and prints one digest per output file:
#   summary.toml without its timing keys (wall_time_s), and every dataset of series.h5 and
#   particles.h5, dumped at full precision (%.17g) without HDF5's own metadata.
#
#   bit_identity.sh [quick|full] digest SPH OUT    writes OUT/<case>.txt for each case
#   bit_identity.sh [quick|full] check  SPH OUT    also compares them with reference/<mode>/
#   bit_identity.sh [quick|full] update SPH OUT    rewrites reference/<mode>/ (only on purpose:
#                                                  a change of the physics or of an output)
# The bits depend on the code the compiler makes for this CPU (-march=native): each folder of
# reference/<mode>/ holds the digests of one compiler and target, named in its FINGERPRINT. With
# none for this one, `check` exits 77 (skipped) after digesting, since a mismatch would say
# nothing about the code.
# quick: the 2D flume and check dams at 20 mm, the small baffle scene's strip and 3 ranks, a restart (about a
#        minute of CPU in all; registered in ctest).
# full:  the 2D flume to 0.5 s and the baffle strip to 0.2 s at 10 mm, the small baffle scene on
#        3 ranks, a restart (about 10 minutes of CPU).
set -u
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
mode=${1:?mode quick|full}; action=${2:?digest|check|update}; sph=${3:?path to sph}; out=${4:?output folder}
sph=$(cd "$(dirname "$sph")" && pwd)/$(basename "$sph")
mkdir -p "$out"; out=$(cd "$out" && pwd)
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE  # passive: threads sleep instead of spinning on a busy machine
mpirun_cmd=(mpirun --oversubscribe)
[ "$(id -u)" = 0 ] && mpirun_cmd+=(--allow-run-as-root)
scenes=$root/designs/scenes

if [ "$mode" = quick ]; then
  f_dx=(--set resolution.dx=0.02); f_end=0.3
  strip_scene=flume-baffles-quick.toml; strip=(--set run.end_time=0.1); strip_threads=1
  mpi=(--set run.end_time=0.05)
else
  f_dx=(); f_end=0.5
  strip_scene=flume-baffles.toml; strip=(--set run.end_time=0.2); strip_threads=2
  mpi=(--set run.end_time=0.2)
fi

digest() {  # digest DIR: one line per file, sha256 of its canonical dump
  local d=$1
  grep -v '^wall_time_s' "$d/summary.toml" | sha256sum | sed "s|-|summary.toml|"
  for f in series.h5 particles.h5; do
    [ -e "$d/$f" ] || continue
    h5dump -m '%.17g' "$d/$f" | grep -v '^HDF5 "' | sha256sum | sed "s|-|$f|"
  done
}

run_case() {  # run_case NAME ARGS...: runs sph in out/NAME.run, writes out/NAME.txt
  local name=$1; shift
  "$@" >"$out/$name.log" 2>&1 || { echo "FAIL: $name exited with $? (see $out/$name.log)"; return 1; }
  digest "$out/$name.run" >"$out/$name.txt"
}

status=0
rm -rf "$out"/{flume2d,dams2d,strip,mpi3}.run
run_case flume2d "$sph" run "$scenes/flume.toml" --out "$out/flume2d.run" --quiet --threads 1 "${f_dx[@]}" --set run.end_time=$f_end || status=1
# The 2D check dams past the impact on dam 1 (about 0.4 s): structure loads and flow planes.
run_case dams2d "$sph" run "$scenes/flume-check-dams.toml" --out "$out/dams2d.run" --quiet --threads 1 --set resolution.dx=0.02 --set run.end_time=0.6 || status=1
run_case strip "$sph" run "$scenes/$strip_scene" --out "$out/strip.run" --quiet --threads $strip_threads "${strip[@]}" || status=1
run_case mpi3 "${mpirun_cmd[@]}" -np 3 "$sph" run "$scenes/flume-baffles-quick.toml" --out "$out/mpi3.run" --quiet --threads 1 "${mpi[@]}" || status=1
# The restart: the 2D flume with a checkpoint at half time, continued from it in a copy.
half=$(awk -v a=$f_end 'BEGIN { print a / 2 }')
rm -rf "$out/restart.src" "$out/restart.run"
if "$sph" run "$scenes/flume.toml" --out "$out/restart.src" --quiet --threads 1 "${f_dx[@]}" \
     --set run.end_time=$f_end --set run.checkpoint_interval=$half >"$out/restart.log" 2>&1; then
  cp -r "$out/restart.src" "$out/restart.run"
  run_case restart "$sph" run --restart "$out/restart.run/checkpoint.h5" --quiet --threads 1 || status=1
else
  echo "FAIL: the run to restart from exited with $?"; status=1
fi

# One reference per compiler and CPU target, each folder with its FINGERPRINT: the compiler, its
# -march/-mtune, and the SIMD macros that pick the pair loop's code path (engine/core/neighbours.hpp);
# g++ 12 names a Zen 5 znver3, as a Zen 3, but gives it AVX-512.
fingerprint() {
  g++ --version | head -1; g++ -march=native -Q --help=target 2>/dev/null | grep -E '^ +-m(arch|tune)='
  g++ -march=native -dM -E -x c++ /dev/null | grep -oE '__(AVX512F|AVX512VL|AVX2|FMA)__' | sort | tr '\n' ' '; echo
}
refs=$here/reference/$mode; ref=""
for d in "$refs"/*/; do
  [ -f "$d/FINGERPRINT" ] && [ "$(fingerprint)" = "$(cat "$d/FINGERPRINT")" ] && ref=${d%/}
done
case $action in
  digest) ;;
  update) if [ -z "$ref" ]; then
            ref=$refs/$(g++ -march=native -Q --help=target | awk '/^ +-march=/ { print $2; exit }')
            ref=$ref-$(g++ -march=native -dM -E -x c++ /dev/null | grep -q __AVX512F__ && echo avx512 || echo avx2)
          fi
          mkdir -p "$ref"; for c in flume2d dams2d strip mpi3 restart; do cp "$out/$c.txt" "$ref/$c.txt"; done
          fingerprint >"$ref/FINGERPRINT"; echo "updated $ref" ;;
  check)
    if [ -z "$ref" ]; then
      echo "SKIP: no reference for this compiler and CPU target:"; fingerprint; exit 77
    fi
    for c in flume2d dams2d strip mpi3 restart; do
      if ! diff -u "$ref/$c.txt" "$out/$c.txt"; then echo "FAIL: $c differs from the reference ($ref)"; status=1; fi
    done
    [ $status = 0 ] && echo "bit-identical: flume2d dams2d strip mpi3 restart ($mode, $(basename "$ref"))" ;;
esac
exit $status
