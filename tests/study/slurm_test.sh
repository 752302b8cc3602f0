#!/bin/bash
# study --launcher slurm against a real Slurm: munged, slurmctld and slurmd started here on
# localhost, on their own socket, ports and state
# folder; stopped again on any exit. Exit 77 (ctest: skipped) only when the daemons cannot
# start. Usage: slurm_test.sh STUDY SOURCE_DIR WORK_DIR
set -u
STUDY=$(realpath "$1"); SRC=$(realpath "$2"); W=$(realpath -m "$3")
skip() { echo "SKIP: $*"; exit 77; }
for b in munged slurmctld slurmd sbatch squeue scontrol sinfo; do
  command -v $b > /dev/null || skip "$b is not installed (make deps installs slurm-wlm and munge)"
done
[ "$(id -u)" = 0 ] || skip "the daemons need root here"
rm -rf "$W"; D=$W/slurm; mkdir -p $D/spool $D/state $D/munge
chown munge:munge $D/munge 2> /dev/null
H=$(hostname)
MUNGE_PID=
cleanup() {
  scontrol shutdown > /dev/null 2>&1
  sleep 1
  for f in $D/slurmctld.pid $D/slurmd.pid; do [ -f $f ] && kill "$(cat $f)" 2> /dev/null; done
  [ -f $D/munge/munged.pid ] && kill "$(cat $D/munge/munged.pid)" 2> /dev/null
}
trap cleanup EXIT
SOCK=$D/munge/munge.socket
runuser -u munge -- /usr/sbin/munged --socket=$SOCK --pid-file=$D/munge/munged.pid \
  --log-file=$D/munge/munged.log --seed-file=$D/munge/munged.seed --force \
  || skip "munged did not start: $(tail -1 $D/munge/munged.log 2> /dev/null)"
cat > $D/slurm.conf <<CONF
ClusterName=studytest
SlurmctldHost=$H
SlurmctldPort=6917
SlurmdPort=6918
AuthType=auth/munge
AuthInfo=socket=$SOCK
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmdSpoolDir=$D/spool
StateSaveLocation=$D/state
SlurmctldLogFile=$D/ctld.log
SlurmdLogFile=$D/d.log
SlurmUser=root
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
NodeName=$H CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=$H Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$D/slurm.conf
slurmctld -f $SLURM_CONF || skip "slurmctld did not start: $(tail -2 $D/ctld.log)"
sleep 2
slurmd -f $SLURM_CONF || skip "slurmd did not start: $(tail -2 $D/d.log)"
for i in $(seq 40); do sinfo -h -o %T 2> /dev/null | grep -q idle && break; sleep 0.5; done
sinfo -h -o %T | grep -q idle || skip "the node did not come up idle: $(sinfo 2>&1 | tail -1); $(tail -2 $D/ctld.log)"

fail() { echo "FAIL: $*"; exit 1; }
# design NAME END_TIME [MORE]: a study of the 50-particle column collapse.
design() {
  printf '[study]\nname = "%s"\nscene = "%s"\n[set]\n"resolution.dx" = 0.02\n"run.end_time" = %s\n"run.snapshot_interval" = 0.0\n%b' \
    "$1" "$SRC/designs/scenes/column-collapse.toml" "$2" "${3:-}" > "$W/$1.toml"
}
design slurm 0.2 '[sweep]\n"material.friction_angle" = [26.0, 30.0, 34.0]\n'
cd $W
"$STUDY" run slurm.toml --db results/results.db --launcher slurm > submit.txt 2>&1 || fail "study run: $(cat submit.txt)"
grep -q "3 cases submitted as job" submit.txt || fail "no submission: $(cat submit.txt)"
[ -f results/slurm/slurm/array.sh ] || fail "no array script"
grep -q "^srun --ntasks=1 " results/slurm/slurm/array.sh || fail "the script does not launch with srun"
grep -q "^#SBATCH --signal=TERM@120$" results/slurm/slurm/array.sh || fail "no SIGTERM before the time limit"
q() { "$STUDY" query --db results/results.db --format csv "$1" | tail -n +2; }
[ "$(q "select count(*) from runs where status = 'submitted' and job_id like '%\_%' escape '\\'")" = 3 ] || fail "runs not recorded as submitted"
# a second run submits nothing while the jobs are in flight
"$STUDY" run slurm.toml --db results/results.db --launcher slurm | grep -q "nothing to submit" || fail "resubmitted cases in flight"
for i in $(seq 120); do [ -z "$(squeue -h 2> /dev/null)" ] && break; sleep 0.5; done
[ -z "$(squeue -h)" ] || fail "jobs still queued after 60 s: $(squeue)"
"$STUDY" collect --db results/results.db | tee collect.txt | grep -q "collected 3 runs, 0 still" || fail "collect: $(cat collect.txt)"
[ "$(q "select count(*) from runs where status = 'done' and launcher = 'slurm' and wall_time_s > 0")" = 3 ] || fail "$(q 'select * from runs')"
[ "$(q "select count(*) from v_slurm where front_position_m > 0")" = 3 ] || fail "the view lacks metrics"
"$STUDY" collect --db results/results.db | grep -q "collected 0 runs" || fail "collected twice"

# A case stopped on its way, as 120 s before a job's time limit (the script's --signal=TERM@120:
# SIGTERM to the job step's tasks, i.e. sph), is collected as terminated with its checkpoint; --retry-failed submits it again, and the task
# goes on from the checkpoint.
design long 8.0 '"run.stop_at_rest" = false\n'
wait_idle() {
  for i in $(seq 240); do [ -z "$(squeue -h 2> /dev/null)" ] && return; sleep 0.5; done
  fail "jobs still queued after 120 s: $(squeue)"
}
"$STUDY" run long.toml --db results/results.db --launcher slurm > submit2.txt 2>&1 || fail "study run: $(cat submit2.txt)"
JOB=$(sed -n 's/.* as job \([0-9]*\) .*/\1/p' submit2.txt)
[ -n "$JOB" ] || fail "no job id: $(cat submit2.txt)"
LDIR=$(q "select out_dir from runs where study = 'long'")
for i in $(seq 240); do grep -q "^decomposition" "$LDIR/log.txt" 2> /dev/null && break; sleep 0.25; done
sleep 1.5
scancel --signal=TERM "$JOB" || fail "scancel"
wait_idle
"$STUDY" collect --db results/results.db > collect2.txt
[ "$(q "select status || ' ' || end_reason from runs where study = 'long'")" = "failed terminated" ] ||
  fail "the stopped case: $(q "select * from runs where study = 'long'"); $(cat $LDIR/stderr.txt)"
[ -f "$LDIR/checkpoint.h5" ] || fail "no checkpoint in $LDIR"
"$STUDY" run long.toml --db results/results.db --launcher slurm > submit3.txt 2>&1 || fail "retry: $(cat submit3.txt)"
grep -q "nothing to submit" submit3.txt || fail "a failed case was resubmitted without --retry-failed"
"$STUDY" run long.toml --db results/results.db --launcher slurm --retry-failed > submit3.txt 2>&1 ||
  fail "retry: $(cat submit3.txt)"
wait_idle
"$STUDY" collect --db results/results.db > collect3.txt
[ "$(q "select status from runs where study = 'long' order by id desc limit 1")" = done ] ||
  fail "the resumed case: $(q "select * from runs where study = 'long'"); $(cat $LDIR/stderr.txt)"
grep -q "restarted from the checkpoint of step" "$LDIR/log.txt" || fail "not resumed: $(cat $LDIR/log.txt)"
[ "$(q "select m.value from metrics m join runs r on r.id = m.run_id where r.study = 'long' and r.status = 'done' and m.key = 'restarts'")" = 1 ] ||
  fail "restarts: $(q "select m.key, m.value from metrics m join runs r on r.id = m.run_id where r.study = 'long'")"
echo "PASS: 3 Slurm array tasks run with srun and collected; a terminated task goes on from its checkpoint"
