#!/usr/bin/env bash
# Every published study (docs/validation/STUDY/results.db) regenerates to the same bytes: its
# report, CSV and plots, written by `study report` from the committed database and the series
# beside it, as docs/validation/README.md documents:
#   study report STUDY --db docs/validation/STUDY/results.db --out docs/validation/STUDY
# and so does the interim report of each study still running (docs/validation/running/STUDY/,
# written with --partial).
#   validation_reports.sh SOURCE_DIR STUDY_BINARY WORK_DIR
set -u
src=${1:?source dir}; study=${2:?study binary}; work=${3:?work dir}
cd "$src" || exit 1
status=0; n=0
for db in docs/validation/*/results.db docs/validation/running/*/results.db; do
  [ -e "$db" ] || continue
  dir=$(dirname "$db"); name=$(basename "$dir"); partial=()
  case "$dir" in docs/validation/running/*) partial=(--partial); out="$work/running-$name" ;;
                 *) out="$work/$name" ;; esac
  copy="$out.db"
  # a copy: study report refreshes the database's views, which must not touch the committed file
  rm -rf "$out" "$copy"; mkdir -p "$out"; cp -r "$dir" "$copy"
  if ! "$study" report "$name" --db "$copy/results.db" --out "$out" "${partial[@]}" >"$out.log" 2>&1; then
    echo "FAIL: study report $name exited with $? ($(cat "$out.log"))"; status=1; continue
  fi
  n=$((n + 1))
  # every file the report wrote must be committed, byte for byte, and every committed report
  # file must be one it wrote
  for f in $(cd "$out" && find . -type f | sort); do
    if ! cmp -s "$out/$f" "$dir/$f"; then echo "FAIL: $dir/$f differs from the regenerated one ($out/$f)"; status=1; fi
  done
  for f in $(cd "$dir" && { find . -maxdepth 1 -name "$name.*" -type f; find plots -type f 2>/dev/null; }); do
    [ -e "$out/$f" ] || { echo "FAIL: $dir/$f is committed but the report no longer writes it"; status=1; }
  done
  echo "$dir: regenerated $(cd "$out" && find . -type f | wc -l) files"
done
[ "$n" -gt 0 ] || { echo "FAIL: no published study under docs/validation/"; status=1; }
exit $status
