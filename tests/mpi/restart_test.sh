#!/usr/bin/env bash
# Checkpoint and restart (registered in tests/CMakeLists.txt).
#
#   restart_test.sh restart SRC DST STEP SPH [LAUNCH...]
#     SRC is a finished run that wrote checkpoint.h5 at step STEP. Copies it to DST and
#     continues it there: LAUNCH SPH run --restart DST/checkpoint.h5 (the output folder is the
#     checkpoint's, so particles.h5 and series.h5 past the checkpoint are replaced). Expects
#     exit 0 and a log that says the run went on from step STEP. compare_runs then checks DST
#     against SRC.
#
#   restart_test.sh sigterm SCENE DST SPH [LAUNCH...]
#     Starts LAUNCH SPH run SCENE --out DST, waits until it runs (the t = 0 snapshot is written
#     just before the time loop), sends SIGTERM to one of its processes (one rank when LAUNCH
#     is mpirun), and expects exit 4, end_reason "terminated" before the end, checkpoint.h5 and
#     no checkpoint.h5.tmp. Then continues serially (SPH run --restart DST/checkpoint.h5) and
#     expects exit 0 from the step of the checkpoint. compare_runs then checks DST against an
#     uninterrupted run.
#
#   restart_test.sh kill9 SCENE DST SPH [LAUNCH...]
#     Starts LAUNCH SPH run SCENE --out DST (for far longer than the test waits), waits for its
#     second snapshot, sends SIGKILL to the process that writes series.h5 (rank 0 when LAUNCH is
#     mpirun), and expects h5ls to open DST/series.h5 with at least two samples in `time` and
#     every dataset of that length.
set -u
fail() { echo "FAIL: $*"; exit 1; }

mode=$1
shift
export OMP_NUM_THREADS=1

# The step the log of DIR says the restart went on from (empty if none).
restart_step() { sed -n 's/^restarted from the checkpoint of step \([0-9]*\) .*/\1/p' "$1/log.txt" | tail -1; }
summary_value() { sed -n "s/^$2 = \"\{0,1\}\([^\"]*\)\"\{0,1\}$/\1/p" "$1/summary.toml"; }

case $mode in
  restart)
    src=$1 dst=$2 step=$3 sph=$4
    shift 4
    rm -rf "$dst"
    cp -r "$src" "$dst" || fail "cannot copy $src"
    # as if an earlier launch had gone on past step/2 and appended its rows a second time
    awk -F, -v s=$((step / 2)) 'NR > 1 && $2 > s' "$src/timing.csv" >> "$dst/timing.csv"
    "$@" "$sph" run --restart "$dst/checkpoint.h5" --quiet
    rc=$?
    [ $rc -eq 0 ] || fail "restart exited with $rc"
    [ "$(restart_step "$dst")" = "$step" ] || fail "log.txt does not say the run went on from step $step"
    [ "$(summary_value "$dst" restarts)" = 1 ] || fail "summary.toml: restarts is not 1"
    # timing.csv: one row per output interval, as the uninterrupted run wrote it (the rows
    # past the checkpoint are run again, not appended twice)
    [ "$(cut -d, -f2 "$dst/timing.csv")" = "$(cut -d, -f2 "$src/timing.csv")" ] ||
      fail "timing.csv: its steps differ from the uninterrupted run's"
    echo "restarted from step $step: OK"
    ;;
  sigterm)
    scene=$1 dst=$2 sph=$3
    shift 3
    rm -rf "$dst"
    "$@" "$sph" run "$scene" --out "$dst" --quiet &
    pid=$!
    for _ in $(seq 600); do
      [ -e "$dst/particles.xdmf" ] && break
      kill -0 $pid 2>/dev/null || break
      sleep 0.02
    done
    [ -e "$dst/particles.xdmf" ] || fail "the run did not start"
    target=$pid
    if [ $# -gt 0 ]; then  # one rank of the launcher's job
      target=$(pgrep -P $pid -f "$sph run" | head -1)
      [ -n "$target" ] || fail "no rank process under the launcher"
    fi
    kill -TERM "$target"
    wait $pid
    rc=$?
    [ $rc -eq 4 ] || fail "the terminated run exited with $rc, expected 4"
    [ "$(summary_value "$dst" end_reason)" = terminated ] || fail "end_reason is not terminated"
    steps=$(summary_value "$dst" steps)
    grep -q '^runout_m' "$dst/summary.toml" && fail "a terminated run wrote metrics"
    [ -e "$dst/checkpoint.h5" ] || fail "no checkpoint.h5"
    [ -e "$dst/checkpoint.h5.tmp" ] && fail "checkpoint.h5.tmp left behind"
    echo "terminated at step $steps (exit 4)"
    "$sph" run --restart "$dst/checkpoint.h5" --quiet
    rc=$?
    [ $rc -eq 0 ] || fail "the restart exited with $rc"
    [ "$(restart_step "$dst")" = "$steps" ] || fail "log.txt does not say the run went on from step $steps"
    [ "$(summary_value "$dst" end_reason)" = end_time ] || fail "the restarted run did not reach its end time"
    echo "restarted from step $steps and finished: OK"
    ;;
  kill9)
    scene=$1 dst=$2 sph=$3
    shift 3
    rm -rf "$dst"
    "$@" "$sph" run "$scene" --out "$dst" --quiet --set run.end_time=100 &
    pid=$!
    snapshots() { grep -c 'Name="step_' "$dst/particles.xdmf" 2>/dev/null || echo 0; }
    for _ in $(seq 3000); do
      [ "$(snapshots)" -ge 2 ] && break
      kill -0 $pid 2>/dev/null || break
      sleep 0.02
    done
    [ "$(snapshots)" -ge 2 ] || fail "no second snapshot"
    target=$pid
    if [ $# -gt 0 ]; then  # rank 0 of the launcher's job
      target=
      for p in $(pgrep -P $pid -f "$sph run"); do
        tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx 'OMPI_COMM_WORLD_RANK=0' && target=$p
      done
      [ -n "$target" ] || fail "no rank 0 under the launcher"
    fi
    kill -KILL "$target"
    wait $pid
    listing=$(h5ls -r "$dst/series.h5" 2>&1) || fail "h5ls cannot open series.h5 after kill -9: $listing"
    lengths=$(echo "$listing" | sed -n 's/^\([^ ]*\) *Dataset {\([0-9]*\).*/\1 \2/p')
    n=$(echo "$lengths" | sed -n 's|^/time ||p')
    [ -n "$n" ] && [ "$n" -ge 2 ] || fail "series.h5 has ${n:-no} samples of time, expected at least 2"
    bad=$(echo "$lengths" | awk -v n="$n" '$2 != n')
    [ -z "$bad" ] || fail "datasets of another length than time ($n): $bad"
    echo "killed with SIGKILL: series.h5 holds $n whole samples in $(echo "$lengths" | wc -l) datasets: OK"
    ;;
  *) fail "unknown mode $mode" ;;
esac
