#!/usr/bin/env bash
# The demo: a granlab server with a local pool of workers on a fresh
# database, a small sweep (mu in {0.1, 0.3, 0.6}, rotating and not, delta
# 0.5, a 30 x 60 Rmax box, where mu_M is within a few percent of the full
# box's; 3 cycles), watched live, then its Mohr-friction and
# bulk-modulus tables. Everything runs on loopback; the database is kept in $DEMO_DIR.
set -euo pipefail
BUILD=${1:-build}
BIN=$(cd "$BUILD/bin" && pwd)
DEMO_DIR=${DEMO_DIR:-$(mktemp -d /tmp/granlab-demo.XXXXXX)}
WORKERS=${WORKERS:-$(nproc)}
echo "demo: database and logs in $DEMO_DIR"

"$BIN/granlab-server" serve --listen 127.0.0.1:0 --port-file "$DEMO_DIR/port" \
  --db "$DEMO_DIR/granlab.db" --workers "$WORKERS" >"$DEMO_DIR/server.log" 2>&1 &
SERVER=$!
trap 'kill -TERM $SERVER 2>/dev/null; wait $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 1 100); do [ -s "$DEMO_DIR/port" ] && break; sleep 0.1; done
[ -s "$DEMO_DIR/port" ] || { echo "demo: the server did not start:"; cat "$DEMO_DIR/server.log"; exit 1; }
export GRANLAB_SERVER="127.0.0.1:$(cat "$DEMO_DIR/port")"
echo "demo: server on $GRANLAB_SERVER with $WORKERS workers"

SWEEP=$("$BIN/granlab" submit -q --name demo --mu 0.1,0.3,0.6 --delta 0.5 --angularity 0 --rotation both \
  --cycles 3 --seeds 1 --set width_rmax=30 --set height_rmax=60)
echo "demo: submitted sweep $SWEEP"
"$BIN/granlab" watch "$SWEEP"
echo
echo "== Mohr friction (granlab table mohr --sweep $SWEEP)"
"$BIN/granlab" table mohr --sweep "$SWEEP"
echo
echo "== Bulk modulus (granlab table bulk --sweep $SWEEP)"
"$BIN/granlab" table bulk --sweep "$SWEEP"
