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

# --- net (issue 6) ---
# roslibpy (PyPI) runs unchanged against `iom-viz serve` in tests/net_roslibpy.rs.
step "roslibpy for the rosbridge compatibility test"
VENV="${IOM_VIZ_VENV:-$PWD/target/ci-venv}"
if ! "$VENV/bin/python" -c "import roslibpy" >/dev/null 2>&1; then
  if ! python3 -m venv --help >/dev/null 2>&1 || ! python3 -c "import ensurepip" >/dev/null 2>&1; then
    apt-get update -qq && apt-get install -y -qq python3 python3-venv >/dev/null
  fi
  rm -rf "$VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q roslibpy==2.1.0
fi
export IOM_VIZ_PYTHON="$VENV/bin/python" IOM_VIZ_REQUIRE_ROSLIBPY=1
# --- end net ---

step "fmt"
cargo fmt --check

step "clippy"
cargo clippy --all-targets -- -D warnings

step "tests"
cargo test

# --- net (issue 6) ---
step "net: ws-client (ewebsock) clippy, test and wasm32 build"
cargo clippy --all-targets --features ws-client -- -D warnings
cargo test --features ws-client --test net_client
cargo check --lib --no-default-features --features ws-client --target wasm32-unknown-unknown
# --- end net ---

step "core builds for wasm32 (no default features)"
cargo check --lib --no-default-features --target wasm32-unknown-unknown

step "done"
