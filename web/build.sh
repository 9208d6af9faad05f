#!/usr/bin/env bash
# Build the web bundle into target/web/: index.html, iom-viz.js (wasm-bindgen glue),
# iom-viz_bg.wasm. Installs the wasm32 target and wasm-bindgen-cli (version locked to
# Cargo.lock's wasm-bindgen) if missing. The module's name section (function names for
# stack traces, 1.1 MB) is removed unless WASM_KEEP_NAMES=1. wasm-opt from npm's binaryen
# (web/tools, `npm ci --prefix web/tools`; never Debian's binaryen 108, whose output fails
# to load) runs only when asked: after the size-optimised, LTO'd build it took the module
# from 2.705 to 2.714 MB gzip in ~4-8 min (docs/benchmarks.md#web-bundle).
#   WEB_PROFILE=web-release (default, size-optimised) | release
#   WASM_OPT_LEVEL=none (default) | Oz | O2
set -euo pipefail
cd "$(dirname "$0")/.."
PROFILE="${WEB_PROFILE:-web-release}"
OUT=target/web
BG_VERSION=$(awk '/^name = "wasm-bindgen"$/{getline; gsub(/version = |"/, ""); print; exit}' Cargo.lock)

rustup target list --installed 2>/dev/null | grep -q wasm32-unknown-unknown \
  || rustup target add wasm32-unknown-unknown
if ! command -v wasm-bindgen >/dev/null || [ "$(wasm-bindgen --version | awk '{print $2}')" != "$BG_VERSION" ]; then
  echo "installing wasm-bindgen-cli $BG_VERSION"
  cargo install wasm-bindgen-cli --version "$BG_VERSION"
fi

cargo build --target wasm32-unknown-unknown --profile "$PROFILE" \
  --no-default-features --features app --bin iom-viz
WASM=target/wasm32-unknown-unknown/$PROFILE/iom-viz.wasm

rm -rf "$OUT" && mkdir -p "$OUT"
NAMES=(--remove-name-section)
[ "${WASM_KEEP_NAMES:-0}" = 1 ] && NAMES=()
wasm-bindgen "$WASM" --out-dir "$OUT" --target web --no-typescript --out-name iom-viz \
  "${NAMES[@]}" --remove-producers-section
WASM_OPT=web/tools/node_modules/.bin/wasm-opt
LEVEL="${WASM_OPT_LEVEL:-none}"
if [ "$LEVEL" != none ] && [ ! -x "$WASM_OPT" ]; then
  echo "note: wasm-opt not found at $WASM_OPT (npm ci --prefix web/tools); bundle not optimised"
elif [ "$LEVEL" != none ]; then
  "$WASM_OPT" "-$LEVEL" --enable-bulk-memory --enable-nontrapping-float-to-int \
    --enable-sign-ext --enable-mutable-globals --enable-reference-types --enable-multivalue \
    "$OUT/iom-viz_bg.wasm" -o "$OUT/iom-viz_bg.opt.wasm"
  mv "$OUT/iom-viz_bg.opt.wasm" "$OUT/iom-viz_bg.wasm"
fi
raw=$(stat -c %s "$OUT/iom-viz_bg.wasm")
# The page shows the download's progress against the module's real size.
sed "s/__IOM_WASM_BYTES__/${raw}/" web/index.html > "$OUT/index.html"
gz=$(gzip -9 -c "$OUT/iom-viz_bg.wasm" | wc -c)
total_gz=$(cat "$OUT"/* | gzip -9 -c | wc -c)
echo "bundle: $OUT  wasm raw ${raw} B, wasm gzip ${gz} B, whole bundle gzip ${total_gz} B"
