#!/usr/bin/env bash
# The project's whole test command (named in the README). Installs what it needs on a
# fresh Debian 12 machine with rustup, then runs every check. Safe to re-run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never
step() { printf '\n==== %s (%s)\n' "$1" "$(date +%T)"; }

step "toolchain"
rustup component add rustfmt clippy >/dev/null 2>&1 || true
rustup target add wasm32-unknown-unknown >/dev/null

# --- app (issue 3): system packages for rendering tests and the browser test ---
step "system packages (lavapipe, chromium, node)"
need=()
for p in mesa-vulkan-drivers libvulkan1 chromium xvfb; do
  dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
command -v node >/dev/null || need+=(nodejs npm)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi
npm ci --prefix web/tools --no-audit --no-fund --loglevel=error
# --- end app ---

step "fmt"
cargo fmt --check

step "clippy"
cargo clippy --all-targets -- -D warnings
cargo clippy --all-targets --all-features -- -D warnings
# --- app (issue 3) ---
cargo clippy --lib --bin iom-viz --no-default-features --features app --target wasm32-unknown-unknown -- -D warnings
# --- end app ---

step "tests"
cargo test

step "core builds for wasm32 (no default features)"
cargo check --lib --no-default-features --target wasm32-unknown-unknown

# --- app (issue 3): web bundle (wasm32 build of the app) and the browser test ---
step "web bundle (web/build.sh)"
# wasm-opt (binaryen's JS build) needs ~8 min on 2 cores; CI checks the unoptimised bundle,
# which is already under the 3 MB gzip goal (README). Releases use the default (Oz).
WASM_OPT_LEVEL="${WASM_OPT_LEVEL:-none}" bash web/build.sh

step "browser end-to-end (headless chromium, WebGL2 via SwiftShader)"
node tests/e2e/browser.mjs
# --- end app ---

step "done"
