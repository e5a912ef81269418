#!/usr/bin/env bash
# Integration test on a real single-node Slurm (ctest `slurm_array`, label slurm):
#   deploy/slurm/test-slurm.sh BINDIR
# Needs root and Debian's slurmctld slurmd slurm-client munge (`deploy/setup.sh
# test-slurm` installs them); exit 77 (ctest: skipped) without them, exit 1
# instead with GRANLAB_SLURM_REQUIRED=1 (as setup.sh test-slurm sets it).
#
# 1. Starts munged (unless one answers already), slurmctld and slurmd on
#    127.0.0.1 with a generated slurm.conf and a fresh state directory, and
#    granlab-server on loopback with no local pool, tokens required.
# 2. Submits a small sweep and the project's batch script as a 2-task array.
# 3. When a job is past a checkpoint and mid-cycle, `scancel`s the array: the
#    workers must checkpoint, release the job and exit 0; the server queues
#    it again at once (attempts 0) keeping exactly the rows up to the checkpoint.
# 4. Submits the array again; the job must resume from that checkpoint (not
#    from state 0) and the sweep complete.
# 5. Checks the store: every job done, state indices 0..n-1 without gaps or
#    duplicates, and every state and cycle row equal (all but wall_s) to an
#    uninterrupted standalone run of the same scene.
# Every daemon it started is stopped by PID at exit.
set -euo pipefail
BIN=$(cd "${1:?usage: test-slurm.sh BINDIR}" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)
ms() { echo $(($(date +%s%N) / 1000000)); }
T0=$(ms)
say() { awk -v t="$(( $(ms) - T0 ))" -v m="$*" 'BEGIN { printf "%7.1fs  %s\n", t / 1000, m }'; }

skip() {  # exit 77 = ctest "Skipped"; a failure where the caller requires the test
  echo "SKIP: $*"
  [ "${GRANLAB_SLURM_REQUIRED:-0}" = 1 ] && { echo "FAIL: GRANLAB_SLURM_REQUIRED=1 but the test cannot run"; exit 1; }
  exit 77
}
for t in slurmctld slurmd sbatch squeue scancel scontrol munged python3; do
  command -v "$t" >/dev/null || skip "$t not installed (run: deploy/setup.sh test-slurm)"
done
[ "$(id -u)" = 0 ] || skip "the Slurm test starts slurmd and munged and must run as root"

W=$(mktemp -d /tmp/granlab-slurm.XXXXXX)
export SLURM_CONF=$W/slurm.conf
LOG=$W/logs
mkdir -p "$W/spool/ctld" "$W/spool/d" "$LOG"
PIDS=() NAMES=()
die() {
  echo "FAIL: $*"
  for f in "$W"/slurmctld.log "$W"/slurmd.log "$W"/server.log "$LOG"/*.out; do
    [ -f "$f" ] && { echo "---- $f"; tail -n 25 "$f"; }
  done
  exit 1
}
stopwait() { # pid name
  kill -TERM "$1" 2>/dev/null || return 0
  for _ in $(seq 1 60); do kill -0 "$1" 2>/dev/null || return 0; sleep 0.25; done
  echo "  $2 (pid $1) ignored SIGTERM for 15 s: SIGKILL"; kill -KILL "$1" 2>/dev/null || true
}
cleanup() {
  local rc=$?
  scancel --quiet --full "${JOBS[@]}" 2>/dev/null || true
  for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do stopwait "${PIDS[i]}" "${NAMES[i]}"; say "stopped ${NAMES[i]} (pid ${PIDS[i]})"; done
  if [ "$rc" = 0 ]; then rm -rf "$W"; else echo "kept $W for inspection"; fi
}
JOBS=()
trap cleanup EXIT
pid_from_file() { for _ in $(seq 1 80); do [ -s "$1" ] && { cat "$1"; return 0; }; sleep 0.25; done; return 1; }

for port in 6817 6818; do
  if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then die "port $port is in use: another slurmctld/slurmd runs here"; fi
done

# ---- munge ---------------------------------------------------------------
if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  say "munged already running: using it (not ours to stop)"
else
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/log/munge /var/lib/munge
  [ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
  chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
  rm -f /run/munge/munged.pid
  runuser -u munge -- /usr/sbin/munged
  PIDS+=("$(pid_from_file /run/munge/munged.pid)") NAMES+=(munged)
  munge -n | unmunge >/dev/null || die "munge round trip"
  say "munged up"
fi

# ---- slurm (fresh state: a new StateSaveLocation every run) ---------------
H=$(hostname -s)
cat > "$SLURM_CONF" <<CONF
ClusterName=granlabci
SlurmctldHost=${H}(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/pgid
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SlurmdParameters=config_overrides
ReturnToService=2
KillWait=5
MinJobAge=600
MailProg=/bin/true
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
StateSaveLocation=$W/spool/ctld
SlurmdSpoolDir=$W/spool/d
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
NodeName=${H} NodeAddr=127.0.0.1 CPUs=4 RealMemory=4096 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
/usr/sbin/slurmctld -f "$SLURM_CONF"
PIDS+=("$(pid_from_file "$W/slurmctld.pid")") NAMES+=(slurmctld) || die "slurmctld did not start"
/usr/sbin/slurmd -f "$SLURM_CONF"
PIDS+=("$(pid_from_file "$W/slurmd.pid")") NAMES+=(slurmd) || die "slurmd did not start"
ok=
for _ in $(seq 1 120); do sinfo -h -o %t 2>/dev/null | grep -qx idle && { ok=1; break; }; sleep 0.25; done
[ -n "$ok" ] || die "the node never became idle"
say "slurm up: $(sinfo -h -o '%P %a %D %t %N')  ($(slurmd -V))"

# ---- granlab-server on loopback, no local pool, tokens required -----------
DB=$W/granlab.db
install -m 0600 /dev/null "$W/worker.token"
"$BIN/granlab-server" token add slurm-ci --worker --db "$DB" > "$W/worker.token" 2>/dev/null
USER_TOKEN=$("$BIN/granlab-server" token add ci-user --db "$DB" 2>/dev/null)
"$BIN/granlab-server" serve --listen 127.0.0.1:0 --port-file "$W/port" --db "$DB" --workers 0 \
  --lease-seconds 4 --auth required > "$W/server.log" 2>&1 &
PIDS+=($!) NAMES+=(granlab-server)
for _ in $(seq 1 80); do [ -s "$W/port" ] && break; sleep 0.25; done
[ -s "$W/port" ] || die "granlab-server did not start"
ADDR=127.0.0.1:$(cat "$W/port")
say "granlab-server on $ADDR"

sql() { python3 - "$DB" "$@" <<'PY'
import sqlite3, sys
con = sqlite3.connect(f"file:{sys.argv[1]}?mode=ro", uri=True, timeout=10)
for row in con.execute(sys.argv[2], sys.argv[3:]):
    print("|".join("" if v is None else str(v) for v in row))
PY
}

# A small sweep: 3 jobs of a 10 x 30 Rmax box, 8 cycles (~1900 states each).
# Damped dynamics at the pre-study numerics keep a job running ~4 s of a
# core (FIRE would finish it in 0.4 s, before the scancel could land).
GRANLAB_TOKEN=$USER_TOKEN "$BIN/granlab" submit --server "$ADDR" --quiet --name slurm-ci \
  --mu 0.1,0.3,0.6 --delta 0.5 --angularity 0 --rotation off --cycles 8 \
  --set width_rmax=10 --set height_rmax=30 --set relaxation=damped --set relax_check_every=200 \
  --set dt_safety=0.05 --set relax_criterion=kinetic_ratio --set relax_tol=1e-6 > "$W/sweep_id" \
  || die "submit failed"
NJOBS=$(sql "select count(*) from jobs")
[ "$NJOBS" = 3 ] || die "expected 3 jobs, got $NJOBS"
say "sweep $(cat "$W/sweep_id") submitted: $NJOBS jobs"

# ---- the project's batch script as an array -------------------------------
export GRANLAB_SERVER=$ADDR GRANLAB_TOKEN_FILE=$W/worker.token GRANLAB_WORKER=$BIN/granlab-worker
export GRANLAB_MAX_IDLE_S=3 GRANLAB_CHECKPOINT_EVERY_S=1
unset GRANLAB_TOKEN
# Batches of 16 rows: a cycle's rows reach the store before its end, so a
# job can be caught with rows past its last checkpoint (by default a cycle
# of this box is one batch, stored with its checkpoint).
submit_array() { sbatch --parsable --array=0-1 --chdir="$W" --output="$LOG/w-%A_%a.out" \
  "$HERE/granlab-worker.sbatch" --quiet --batch-rows 16; }
J1=$(submit_array) || die "sbatch failed"
JOBS+=("$J1")
say "array $J1 submitted"
if ps -eo args | grep -v grep | grep -q -- "$(head -c 12 "$W/worker.token")"; then die "the token shows in ps"; fi

# Wait for a running job that has a checkpoint and rows past it (mid-cycle).
VICTIM=
for _ in $(seq 1 600); do
  VICTIM=$(sql "select j.id from jobs j join checkpoints c on c.job_id = j.id
                where j.status = 'running' and c.next_index >= 50 and j.states_done > c.next_index + 5
                  and j.states_done < 700 order by j.id limit 1")
  [ -n "$VICTIM" ] && break
  sleep 0.1
done
[ -n "$VICTIM" ] || die "no job reached a mid-run checkpoint"
BEFORE=$(sql "select states_done from jobs where id = ?" "$VICTIM")
say "job $VICTIM running with $BEFORE states stored: scancel $J1"
scancel "$J1"
for _ in $(seq 1 120); do squeue -h -j "$J1" 2>/dev/null | grep -q . || break; sleep 0.25; done
squeue -h -j "$J1" 2>/dev/null | grep -q . && die "array $J1 still queued 30 s after scancel"
say "array $J1 gone from the queue"
grep -h "stopping\|stopped at state" "$LOG"/w-"$J1"_*.out | sed 's/^/    /'
grep -q "stopped at state" "$LOG"/w-"$J1"_*.out || die "no worker reported a checkpointed stop"
for t in 0 1; do
  st=$(scontrol -o show job "${J1}_$t" | grep -o 'JobState=[A-Z]*')
  [ "$st" = JobState=CANCELLED ] || die "task $t: $st, expected CANCELLED"
done
grep -q "SIGKILL\|Killed" "$LOG"/w-"$J1"_*.out && die "a worker needed SIGKILL"

# The stopping worker hands the job back (Release): queued at once, no attempt
# counted, the rows kept up to the checkpoint. (Its 4 s lease would requeue it
# too, but as attempt 1: the attempts column tells which happened.)
for _ in $(seq 1 100); do [ "$(sql "select status from jobs where id = ?" "$VICTIM")" = queued ] && break; sleep 0.2; done
read -r STATUS ATTEMPTS STORED CKPT < <(sql "select j.status, j.attempts, (select count(*) from states s where s.job_id = j.id),
                                             c.next_index from jobs j join checkpoints c on c.job_id = j.id where j.id = ?" "$VICTIM" | tr '|' ' ')
say "job $VICTIM after scancel: status $STATUS, attempts $ATTEMPTS, $STORED states stored, checkpoint at $CKPT"
[ "$STATUS" = queued ] || die "job $VICTIM is $STATUS, expected queued (requeued)"
[ "$ATTEMPTS" = 0 ] || die "job $VICTIM attempts $ATTEMPTS, expected 0 (released by its worker, not expired)"
grep -q "released: the server queues it again" "$LOG"/w-"$J1"_*.out || die "no worker reported a release"
[ "$STORED" = "$CKPT" ] || die "job $VICTIM keeps $STORED states, its checkpoint is at $CKPT"
[ "$CKPT" -ge "$BEFORE" ] || die "checkpoint $CKPT is before the $BEFORE states stored at scancel"
[ "$(sql "select count(*) from jobs where status = 'done'")" -lt 3 ] || die "the sweep finished before the interruption"

# ---- resubmit: the job resumes from its checkpoint -------------------------
J2=$(submit_array) || die "sbatch failed"
JOBS+=("$J2")
say "array $J2 submitted"
# Preemption-style requeue of one task (`scontrol requeue`, what PreemptMode=REQUEUE
# does): the task's worker checkpoints and exits, Slurm runs the task again.
for _ in $(seq 1 300); do
  [ "$(squeue -h -j "${J2}_0" -t R 2>/dev/null | wc -l)" = 1 ] && grep -q "leased" "$LOG/w-${J2}_0.out" 2>/dev/null && break
  sleep 0.1
done
scontrol requeue "${J2}_0" || die "scontrol requeue ${J2}_0 failed"
# Slurm 22.05 holds a requeued job for 120 s (BeginTime); an admin may release it at once.
for _ in $(seq 1 100); do squeue -h -j "${J2}_0" -t PD -o %r 2>/dev/null | grep -q BeginTime && break; sleep 0.1; done
scontrol update JobId="${J2}_0" StartTime=now || die "cannot release the requeued task"
say "task ${J2}_0 requeued with scontrol requeue (and released from Slurm's 120 s requeue delay)"
ok=
for _ in $(seq 1 1800); do
  [ "$(sql "select count(*) from jobs where status = 'done'")" = 3 ] && { ok=1; break; }
  [ "$(sql "select count(*) from jobs where status in ('failed', 'cancelled')")" = 0 ] || die "a job failed"
  sleep 0.2
done
[ -n "$ok" ] || die "the sweep did not finish"
say "all 3 jobs done"
for _ in $(seq 1 120); do squeue -h -j "$J2" 2>/dev/null | grep -q . || break; sleep 0.25; done
squeue -h -j "$J2" 2>/dev/null | grep -q . && die "array $J2 still running after the sweep (idle exit)"
for t in 0 1; do
  st=$(scontrol -o show job "${J2}_$t" | grep -oE 'JobState=[A-Z]+|ExitCode=[0-9:]+' | tr '\n' ' ')
  [ "$st" = "JobState=COMPLETED ExitCode=0:0 " ] || die "task $t of $J2: $st"
done
say "array $J2: both tasks COMPLETED (exit 0 after idling)"
RESTARTS=$(scontrol -o show job "${J2}_0" | grep -o 'Restarts=[0-9]*')
[ "$RESTARTS" = Restarts=1 ] || die "task ${J2}_0: $RESTARTS, expected Restarts=1"
grep -q "restart 1," "$LOG/w-${J2}_0.out" || die "the requeued task did not run again"
grep -h "stopped at state\|restart 1," "$LOG/w-${J2}_0.out" | sed 's/^/    /'
say "task ${J2}_0 ran twice (Restarts=1, one log with --open-mode=append)"
grep -h "job $VICTIM: leased" "$LOG"/w-"$J2"_*.out | sed 's/^/    /'
grep -q "job $VICTIM: leased .*resuming at state $CKPT\$" "$LOG"/w-"$J2"_*.out || die "job $VICTIM was not resumed at state $CKPT"
read -r RESUMED FROM < <(sql "select json_extract(profile_json, '\$.resumed'), json_extract(profile_json, '\$.resumed_from_index')
                              from jobs where id = ?" "$VICTIM" | tr '|' ' ')
# The profile names the job's last resumption: the scancel checkpoint, or a
# later one when the requeued task (scontrol requeue above) was the one
# running the victim and stopped it again.
LAST=$(grep -h "job $VICTIM: leased .*resuming at state" "$LOG"/w-"$J2"_*.out | sed 's/.*resuming at state //' | sort -n | tail -1)
[ "$RESUMED" = 1 ] && [ "$FROM" = "$LAST" ] && [ "$FROM" -ge "$CKPT" ] ||
  die "job $VICTIM profile: resumed=$RESUMED from $FROM, expected from its last resumption $LAST (>= $CKPT)"
say "job $VICTIM resumed from state $CKPT after scancel (profile: last resumed_from_index $FROM), attempts $(sql "select attempts from jobs where id = ?" "$VICTIM")"

# ---- the store: contiguous, no duplicates, equal to uninterrupted runs ----
for id in $(sql "select id from jobs order by id"); do
  sql "select scene_json from jobs where id = ?" "$id" > "$W/scene_$id.json"
  "$BIN/granlab-worker" run "$W/scene_$id.json" --json > "$W/ref_$id.jsonl" 2>/dev/null || die "reference run of job $id"
done
python3 - "$DB" "$W" "$VICTIM" <<'PY' || die "the stored rows are not those of uninterrupted runs"
import json, sqlite3, sys
db, w, victim = sys.argv[1], sys.argv[2], int(sys.argv[3])
con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
strip = lambda r: {k: v for k, v in r.items() if k != "wall_s"}
bad = 0
for (jid,) in con.execute("select id from jobs order by id"):
    idx = [i for (i,) in con.execute("select idx from states where job_id = ? order by idx", (jid,))]
    ok_idx = idx == list(range(len(idx)))
    rows = {i: json.loads(j) for i, j in con.execute("select idx, json from states where job_id = ?", (jid,))}
    cyc = {c: json.loads(j) for c, j in con.execute("select cycle, json from cycles where job_id = ?", (jid,))}
    ref = [json.loads(l) for l in open(f"{w}/ref_{jid}.jsonl")]
    ref_s = {r["index"]: r for r in ref if r["type"] == "state"}
    ref_c = {r["cycle"]: r for r in ref if r["type"] == "cycle"}
    same_s = rows.keys() == ref_s.keys() and all(strip(rows[i]) == strip(ref_s[i]) for i in rows)
    same_c = cyc.keys() == ref_c.keys() and all(strip(cyc[c]) == strip(ref_c[c]) for c in cyc)
    (states_done,) = con.execute("select states_done from jobs where id = ?", (jid,)).fetchone()
    good = ok_idx and same_s and same_c and states_done == len(idx) and all(rows[i]["index"] == i for i in rows)
    bad += not good
    (attempts,) = con.execute("select attempts from jobs where id = ?", (jid,)).fetchone()
    print(f"    job {jid}{f' ({attempts} expired lease(s))' if attempts else ''}: {len(idx)} states 0..{idx[-1]} "
          f"{'contiguous' if ok_idx else 'NOT contiguous'}, {len(cyc)} cycles, "
          f"{'identical to' if same_s and same_c else 'DIFFERENT from'} an uninterrupted run (all fields but wall_s)")
sys.exit(1 if bad else 0)
PY
say "OK: scancel mid-job -> checkpoint, requeue, resume from state $CKPT; no row lost or duplicated"
