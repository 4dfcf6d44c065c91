#!/usr/bin/env bash
# The whole APS test suite, the same way locally and in CI:
# formatting, lints, docs, and every test of the workspace.
# It installs what it needs (the rustfmt and clippy components) and nothing by hand is assumed.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

if command -v rustup >/dev/null 2>&1; then
  for c in rustfmt clippy; do
    rustup component list --installed 2>/dev/null | grep -q "^$c" || rustup component add "$c"
  done
fi

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

# Tests run optimised: the solvers and the simulator are many times slower unoptimised, and the
# release artifacts are shared with `cargo run --release` and `cargo bench`.
step "cargo test (release)"
cargo test --workspace --release --locked

echo
echo "all checks passed"
