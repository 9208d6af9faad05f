#!/usr/bin/env bash
# The project's whole test command (the README names it; .ci/run calls it). Installs what
# it needs on a fresh Debian 12 machine with rustup, then runs every check. Safe to re-run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never
# winit/lavapipe complain on every test process without a runtime dir; CI has none.
if [ -z "${XDG_RUNTIME_DIR:-}" ] || [ ! -d "$XDG_RUNTIME_DIR" ]; then
  export XDG_RUNTIME_DIR="$(mktemp -d)"
  chmod 700 "$XDG_RUNTIME_DIR"
fi
step() { printf '\n==== %s (%s)\n' "$1" "$(date +%T)"; }
# A clean build here is built once: incremental state would only add ~2 GB of disk.
if [ -n "${CI:-}" ]; then export CARGO_INCREMENTAL=0; fi

step "toolchain"
# A full debug build of all tests takes ~10 GB; say what there is, so a link that dies for
# want of disk (ld's "Bus error") reads as that.
df -h . | tail -1
rustup component add rustfmt clippy >/dev/null 2>&1 || true
rustup target add wasm32-unknown-unknown >/dev/null

# roslibpy (PyPI) runs unchanged against `iom-viz serve` in tests/net_roslibpy.rs; a venv
# keeps it off the system Python, and IOM_VIZ_REQUIRE_ROSLIBPY makes that test fail rather
# than skip when it is missing.
step "Python venv: roslibpy, rosbags, mcap, mcap-ros2-support (the other sides of the interop tests)"
VENV="${IOM_VIZ_VENV:-$PWD/target/ci-venv}"
# The recordings tests read bags written by rosbags and mcap-ros2-support and check our
# MCAP with the PyPI mcap reader (and jsonschema for its schemas): the other side's code.
PY_PINS="roslibpy==2.1.0 rosbags==0.11.9 mcap==1.6.0 mcap-ros2-support==0.6.0 jsonschema==4.25.1 rerun-sdk==0.36.3"
if ! "$VENV/bin/python" -c "import roslibpy, rosbags, mcap, mcap_ros2, jsonschema, rerun" >/dev/null 2>&1; then
  if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c "import ensurepip" >/dev/null 2>&1; then
    apt-get update -qq && apt-get install -y -qq python3 python3-venv >/dev/null
  fi
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  # shellcheck disable=SC2086
  "$VENV/bin/pip" install -q $PY_PINS
fi
export IOM_VIZ_PYTHON="$VENV/bin/python" IOM_VIZ_REQUIRE_ROSLIBPY=1 IOM_VIZ_REQUIRE_PY_RECORDINGS=1

# The snapshot tests render on lavapipe (Mesa's software Vulkan); the browser test drives
# Debian's chromium with playwright-core from web/tools (no browser download).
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

step "fmt"
cargo fmt --check

step "clippy"
cargo clippy --all-targets -- -D warnings
cargo clippy --all-targets --all-features -- -D warnings
# The web build compiles code the native build does not (web glue, cfg(wasm32) paths).
cargo clippy --lib --bin iom-viz --no-default-features --features app --target wasm32-unknown-unknown -- -D warnings

step "tests"
cargo test

# The fuzz tests ran above; print their case counts (stderr, captured by the harness there).
step "fuzz case counts"
cargo test -q --test fuzz_protocol --test fuzz_jsonl --test fuzz_url_query --test fuzz_tuning \
  --test fuzz_server --test fuzz_urdf --test fuzz_cdr -- --nocapture --test-threads=1 2>&1 | grep -oE 'fuzz [^.].*' || { echo "no fuzz counts printed"; exit 1; }

# The node for 60 s under ten subscribers (one slow, one reconnecting), on the debug build
# `cargo test` made: RSS growth <= 1 MB after warm-up, no frame lost by a normal subscriber,
# a clean exit on SIGTERM. The 1 h run for the docs is the release build (docs/benchmarks.md).
step "soak: serve + master-sim at 1 kHz, 60 s"
cargo bench --profile dev --bench soak -- --duration-s 60 --check

# The client alone, without the server or the app, natively and for the browser (its
# clippy run is the --all-features one above).
step "net: ws-client (ewebsock) test and wasm32 build (clippy: --all-features above)"
cargo test --features ws-client --test net_client
cargo check --lib --no-default-features --features ws-client --target wasm32-unknown-unknown

# The pure core must stay free of egui, tokio and platform code.
step "core builds for wasm32 (no default features)"
cargo check --lib --no-default-features --target wasm32-unknown-unknown

step "web bundle (web/build.sh)"
# The bundle as released (no wasm-opt: it gains nothing after the size-optimised build,
# docs/benchmarks.md#web-bundle).
bash web/build.sh | tee target/web-build.log
# The bundle's budget (docs/benchmarks.md#web-bundle): 2.5 MB gzip, the whole bundle.
total_gz=$(sed -n 's/.*whole bundle gzip \([0-9]*\) B.*/\1/p' target/web-build.log)
[ -n "$total_gz" ] || { echo "web/build.sh printed no bundle size"; exit 1; }
if [ "$total_gz" -gt 2500000 ]; then
  echo "web bundle ${total_gz} B gzip is over its 2.5 MB budget"; exit 1
fi
echo "web bundle ${total_gz} B gzip, within the 2.5 MB budget"

step "browser end-to-end (headless chromium, WebGL2 via SwiftShader)"
# The live-pose scenario runs target/debug/iom-viz (serve, master-sim), which `cargo test`
# above already built; no extra build.
node tests/e2e/browser.mjs

step "done"
