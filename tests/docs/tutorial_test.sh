#!/bin/bash
# Runs the quick commands of docs/user/tutorial-baffles.md: every fenced block that opens with
# ```sh and whose first line is `# quick`, in order, as one bash script (set -euo pipefail)
# in an empty folder, with REPO, SPH and STUDY set as the tutorial asks the reader to set
# them. Fails when a command exits non-zero or when no quick block is found.
# Usage: tutorial_test.sh REPO_ROOT SPH_BINARY STUDY_BINARY WORK_DIR
set -u
root=${1:?usage: tutorial_test.sh REPO_ROOT SPH STUDY WORK_DIR}
sph=$(realpath "${2:?}")
study=$(realpath "${3:?}")
work=$(realpath -m "${4:?}")
root=$(realpath "$root")
tutorial="$root/docs/user/tutorial-baffles.md"
rm -rf "$work" && mkdir -p "$work" || exit 2
script="$work/quick.sh"
awk '
  /^```sh[ \t]*$/ { open = 1; first = 1; next }
  open && first { first = 0; if ($0 ~ /^# quick[ \t]*$/) { quick = 1; blocks++; print "# --- quick block " blocks; next } }
  /^```[ \t]*$/ { open = 0; quick = 0; next }
  open && quick { print }
  END { if (!blocks) exit 1 }
' "$tutorial" > "$script" || { echo "no '# quick' block in $tutorial"; exit 1; }
echo "running $(grep -c '^# --- quick block' "$script") quick blocks of $tutorial in $work"
mkdir -p "$work/home"
cd "$work/home" || exit 2
REPO="$root" SPH="$sph" STUDY="$study" OMP_NUM_THREADS=1 bash -euo pipefail -x "$script"
rc=$?
[ $rc -ne 0 ] && echo "a quick command of the tutorial failed (exit $rc): see the trace above"
exit $rc
