#!/usr/bin/env bash
# The whole APS test suite, the same way locally and in CI:
# formatting, lints, docs, every test of the workspace, the Python log-reader tests and the
# Python package (built, installed, tested, stub-checked).
# It installs what it needs (the rustfmt and clippy components, a .venv with the Python mcap
# reader, pytest, maturin, numpy and mypy) and nothing installed by hand is assumed.
#
# Expected duration: 30-65 min from a clean clone on a 2-core machine (most of it the first
# release build, the two aps-py wheel builds and the system tests, run twice: here and in the
# stand-alone copy), a few minutes when built. It fails loudly past a cap of 85 min
# (APS_TEST_CAP_MIN; CI allows 90): a hang is a failure, not a stalled CI.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -z "${APS_TEST_CAPPED:-}" ] && command -v timeout >/dev/null 2>&1; then
  cap=${APS_TEST_CAP_MIN:-85}
  started=$(date +%s)
  set +e
  APS_TEST_CAPPED=1 timeout --foreground --kill-after=30 "${cap}m" "$0" "$@"
  rc=$?
  set -e
  took=$(( $(date +%s) - started ))
  if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
    echo "error: the test command ran past its ${cap} min cap (after ${took} s) and was stopped" >&2
  else
    echo "test command: ${took} s (expected 30-65 min from a clean clone, cap ${cap} min)"
  fi
  exit "$rc"
fi

t0=$(date +%s)
# Each step with the seconds since the start: where a slow run spends its time.
step() { printf '\n==> [%4d s] %s\n' "$(( $(date +%s) - t0 ))" "$*"; }

if command -v rustup >/dev/null 2>&1; then
  for c in rustfmt clippy; do
    rustup component list --installed 2>/dev/null | grep -q "^$c" || rustup component add "$c"
  done
fi

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets --locked -- -D warnings

# forbid CRATE PATTERN WHY: fails when CRATE's normal dependency tree holds a package whose
# name matches the extended regex PATTERN.
forbid() {
  local bad
  bad=$(cargo tree --locked -p "$1" -e normal --prefix none | grep -E "^($2) " || true)
  if [ -n "$bad" ]; then
    echo "$1 depends on $3:" >&2
    echo "$bad" | sort -u >&2
    exit 1
  fi
  echo "$1: ok"
}

# The onboard crates must build for a companion computer: no physics engine, log writer, IPC or
# Python in their dependency trees (ARCHITECTURE.md).
step "onboard crates: no simulator, log, IPC or Python dependency"
for crate in aps-core aps-plan aps-control aps-autopilot aps-vision; do
  forbid "$crate" 'aps-sim|rapier3d|rapier3d-f64|parry3d|mcap|foxglove|iceoryx2|pyo3|numpy' \
    "what must stay off the vehicle"
done
# The simulator has no IPC (aps-runtime has); the Python wheel links the libraries, never the
# CLI package with its clap and iceoryx2 (ARCHITECTURE.md).
forbid aps-sim 'iceoryx2|aps-runtime|aps' "what it must not"
forbid aps-py 'iceoryx2|aps-runtime|aps|clap' "what it must not"

step "layout: no module circles within a crate, no long file without its reason"
"${PYTHON:-python3}" scripts/check_layout.py

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked

# Tests run optimised: the solvers and the simulator are many times slower unoptimised, and the
# release artifacts are shared with `cargo run --release` and `cargo bench`.
step "cargo test (release)"
cargo test --workspace --release --locked

# A fresh copy with no sibling folders runs the main job and the system tests: nothing in the
# repository may read outside it.
step "stand-alone: a copy of the repository in an empty directory"
./scripts/standalone-check.sh

# The MCAP log read back by an independent reader (the Python mcap package), in a venv of its own.
step "python: the mission log through the independent MCAP reader"
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
[ -x target/release/aps ] || cargo build --release --locked
# Every Python test has a timeout (pytest-timeout): a hang fails it with its traceback.
APS_BIN="$PWD/target/release/aps" .venv/bin/python -m pytest -q --timeout=600 tests/python

# The Python package as a user installs it (`pip install ./crates/aps-py`), its tests, its
# stubs checked against the compiled module (from outside the source tree, so that the
# installed package is the one checked) and its Python layer type-checked.
step "python: a fresh venv, pip install ./crates/aps-py (nothing else), import aps"
fresh=$(mktemp -d)
"$PY" -m venv "$fresh/venv"
"$fresh/venv/bin/python" -m pip install --quiet --disable-pip-version-check ./crates/aps-py
(cd "$fresh" && "$fresh/venv/bin/python" -c \
  "import aps; r = aps.plan(aps.generate_map(10, seed=1), start=(0, 5), method='exact'); assert r.status == 'optimal'; print('aps', aps.__version__, 'imports and plans in a fresh venv')")
rm -rf "$fresh"

step "python: pip install ./crates/aps-py, pytest, stubtest, mypy"
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r crates/aps-py/requirements-test.txt
# (maturin, the build backend, is the venv's: its bin on PATH.)
PATH="$PWD/.venv/bin:$PATH" .venv/bin/python -m pip install --quiet --disable-pip-version-check \
  --no-build-isolation ./crates/aps-py
APS_BIN="$PWD/target/release/aps" .venv/bin/python -m pytest -q --timeout=600 crates/aps-py/tests
(cd "$(mktemp -d)" && "$OLDPWD/.venv/bin/python" -m pytest -q --timeout=600 --doctest-modules --pyargs aps \
  && "$OLDPWD/.venv/bin/python" -m mypy.stubtest aps._aps)
.venv/bin/python -m mypy crates/aps-py/python/aps
# The example script (plan, hop, mission, 20-mission campaign, four figures) as a user runs it.
.venv/bin/python crates/aps-py/examples/paper_figures.py --out "$(mktemp -d)" --workers 2

echo
echo "all checks passed ($(( $(date +%s) - t0 )) s)"
