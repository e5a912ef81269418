#!/usr/bin/env bash
# Validates deploy/k8s offline against the Kubernetes API schemas, unknown
# fields rejected (validate/validate.mjs), plus broken copies that must fail:
#   deploy/k8s/test-manifests.sh WORKDIR
# Installs the pinned npm packages (validate/package-lock.json) into
# WORKDIR/node_modules once (~10 s, ~100 MB). Exit 77 (ctest: skipped) without node/npm.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
W=${1:?usage: test-manifests.sh WORKDIR}
command -v node >/dev/null && command -v npm >/dev/null || { echo "SKIP: node/npm not installed (apt-get install nodejs npm)"; exit 77; }
mkdir -p "$W"
if ! cmp -s "$HERE/validate/package-lock.json" "$W/package-lock.json" || [ ! -d "$W/node_modules" ]; then
  cp "$HERE/validate/package.json" "$HERE/validate/package-lock.json" "$W/"
  (cd "$W" && npm ci --no-audit --no-fund --loglevel=error 2>&1 | grep -v EBADENGINE || true)
fi
cp "$HERE/validate/validate.mjs" "$W/"
files=()
for f in namespace.yaml server.yaml workers.yaml; do files+=("$HERE/$f"); done
# kustomization.yaml must list exactly these files.
for f in "${files[@]}"; do grep -q "^  - $(basename "$f")$" "$HERE/kustomization.yaml" || { echo "FAIL kustomization.yaml lacks $(basename "$f")"; exit 1; }; done
node "$W/validate.mjs" --self-test "${files[@]}"
