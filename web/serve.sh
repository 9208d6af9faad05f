#!/usr/bin/env bash
# Serve target/web/ (built by web/build.sh) on http://127.0.0.1:${PORT:-8080}/ (loopback only).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f target/web/index.html ] || { echo "no bundle: run web/build.sh first" >&2; exit 1; }
exec python3 -m http.server "${PORT:-8080}" --bind 127.0.0.1 --directory target/web
