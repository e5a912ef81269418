#!/usr/bin/env bash
# Checks the systemd units offline (no running systemd needed):
#   deploy/systemd/test-units.sh BINDIR
# `systemd-analyze verify` must print nothing (it reports unknown keys and bad
# values as warnings with exit 0, so any output fails here), and
# `systemd-analyze security --offline` must rate each unit's exposure <= 2.0.
# A deliberately broken copy must be caught, so the check cannot pass vacuously.
# Exit 77 (ctest: skipped) without systemd-analyze.
set -euo pipefail
BIN=$(cd "${1:?usage: test-units.sh BINDIR}" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)
command -v systemd-analyze >/dev/null || { echo "SKIP: systemd-analyze not installed (apt-get install systemd)"; exit 77; }
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
for u in granlab-server.service granlab-worker@.service; do
  sed "s#/usr/local/bin/#$BIN/#g" "$HERE/$u" > "$T/$u"
done
cp "$T/granlab-worker@.service" "$T/granlab-worker@1.service"   # an instance of the template
fail=0
for u in granlab-server.service granlab-worker@1.service; do
  out=$(cd "$T" && systemd-analyze verify "./$u" 2>&1) || { echo "FAIL verify $u (exit code)"; fail=1; }
  if [ -n "$out" ]; then echo "FAIL verify $u:"; echo "$out"; fail=1; else echo "ok   verify $u"; fi
  if ! (cd "$T" && systemd-analyze security --offline=yes --threshold=20 "./$u" > "$T/sec.txt" 2>&1); then
    echo "FAIL security $u: exposure above 2.0"; grep -E "✗|Overall" "$T/sec.txt"; fail=1
  else
    echo "ok   security $u: $(grep -o 'Overall exposure level.*' "$T/sec.txt")"
  fi
done
# Negative control: a typo in a key and a bad value must be reported.
sed 's/^ProtectSystem=strict/ProtectSystem=stric/; s/^PrivateTmp=yes/PrivateTmpp=yes/' "$T/granlab-server.service" > "$T/broken.service"
out=$(cd "$T" && systemd-analyze verify ./broken.service 2>&1 || true)
if grep -q "PrivateTmpp" <<<"$out" && grep -q "stric" <<<"$out"; then echo "ok   a broken unit is caught"
else echo "FAIL the broken unit was not reported: $out"; fail=1; fi
exit $fail
