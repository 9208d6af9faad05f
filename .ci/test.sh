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

step "fmt"
cargo fmt --check

step "clippy"
cargo clippy --all-targets -- -D warnings

step "tests"
cargo test

step "core builds for wasm32 (no default features)"
cargo check --lib --no-default-features --target wasm32-unknown-unknown

step "done"
