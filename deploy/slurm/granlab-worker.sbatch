#!/bin/bash
# granlab workers as a Slurm array job: one `granlab-worker serve` per array task.
#
#   export GRANLAB_SERVER=labserver.example.org:50551
#   export GRANLAB_TOKEN_FILE=$HOME/.config/granlab/worker.token   # chmod 600; from `granlab-server token add NAME --worker`
#   export GRANLAB_CA_CERT=$HOME/.config/granlab/ca.pem             # enables TLS
#   sbatch --array=0-63%16 deploy/slurm/granlab-worker.sbatch       # 64 workers, at most 16 at a time
#
# Settings come from the environment (sbatch exports it: --export=ALL is the
# default), never from the command line, so the token does not show in `ps`
# or `squeue`:
#   GRANLAB_SERVER             host:port of granlab-server (required)
#   GRANLAB_TOKEN_FILE         file holding the worker token (preferred), or
#   GRANLAB_TOKEN              the token itself
#   GRANLAB_CA_CERT            PEM file of the server's CA (TLS); GRANLAB_TLS=1 for TLS with system roots
#   GRANLAB_WORKER             the granlab-worker binary (default: granlab-worker on PATH)
#   GRANLAB_MAX_IDLE_S         exit after this long without work (default 600), so idle tasks free their CPUs
#   GRANLAB_CHECKPOINT_EVERY_S checkpoint at least this often (worker default 300; also after every cycle)
# Arguments after the script name are passed on to `granlab-worker serve`.
#
# Signals: the script execs the worker, so the worker IS the batch step and
# receives Slurm's signals itself. `scancel`, preemption and `scontrol requeue`
# send SIGTERM (then SIGKILL after the cluster's KillWait): the worker finishes
# the state it is relaxing, uploads a checkpoint and exits 0; the server
# re-leases the job when its lease expires and the next worker resumes from
# that checkpoint. --signal=B:TERM@300 does the same 5 minutes before the time
# limit. A SIGKILL only loses the work since the last checkpoint.
#SBATCH --job-name=granlab-worker
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --mem-per-cpu=1G
#SBATCH --time=1-00:00:00
#SBATCH --signal=B:TERM@300
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=granlab-worker-%A_%a.out
set -euo pipefail

: "${GRANLAB_SERVER:?set GRANLAB_SERVER=host:port of granlab-server}"
if [ -n "${GRANLAB_TOKEN_FILE:-}" ] && [ ! -r "$GRANLAB_TOKEN_FILE" ]; then
  echo "granlab-worker.sbatch: GRANLAB_TOKEN_FILE=$GRANLAB_TOKEN_FILE is not readable" >&2
  exit 2
fi
WORKER=${GRANLAB_WORKER:-$(command -v granlab-worker || true)}
if [ -z "$WORKER" ] || [ ! -x "$WORKER" ]; then
  echo "granlab-worker.sbatch: no granlab-worker binary (set GRANLAB_WORKER or put it on PATH)" >&2
  exit 2
fi

args=(serve --server "$GRANLAB_SERVER" --max-idle-s "${GRANLAB_MAX_IDLE_S:-600}")
[ -n "${GRANLAB_CHECKPOINT_EVERY_S:-}" ] && args+=(--checkpoint-every-s "$GRANLAB_CHECKPOINT_EVERY_S")
[ -n "${GRANLAB_CA_CERT:-}" ] && args+=(--ca-cert "$GRANLAB_CA_CERT")
[ "${GRANLAB_TLS:-0}" = 1 ] && args+=(--tls)
# The worker reads GRANLAB_TOKEN_FILE / GRANLAB_TOKEN itself.

echo "granlab-worker.sbatch: job ${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-?}} task ${SLURM_ARRAY_TASK_ID:-0}" \
     "on $(hostname -s), restart ${SLURM_RESTART_COUNT:-0}, server $GRANLAB_SERVER" >&2
exec "$WORKER" "${args[@]}" "$@"
