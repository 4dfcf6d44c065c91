#!/usr/bin/env bash
# The repository must stand alone: a user clones only it. This copies the working tree (tracked
# and untracked files that git does not ignore) into a fresh temporary directory with no
# sibling folders, then runs the quick forms of the README's two commands there:
#   cargo run --release -- mission --flowers 5     (the main job, small)
#   cargo test --release --test tests              (one test binary: the system tests)
# Anything that reads outside the repository (a sibling folder, say) fails here.
#
# It reuses this checkout's target directory so that only the workspace's own crates are
# compiled again (their paths changed); the dependencies are not.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
target=${CARGO_TARGET_DIR:-$root/target}

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
clone="$tmp/aps"
mkdir "$clone"
# Tracked files that exist (a file deleted in the working tree is left out) and untracked ones.
git ls-files -z --cached --others --exclude-standard |
  while IFS= read -r -d '' f; do [ -e "$f" ] && printf '%s\0' "$f"; done |
  tar --null -T - -cf - | tar -xf - -C "$clone"
echo "copied $(git ls-files --cached --others --exclude-standard | wc -l) files to $clone (no sibling folders)"
ls -A "$tmp"

cd "$clone"
CARGO_TARGET_DIR="$target" cargo run --release --locked --quiet -- \
  mission --flowers 5 --quiet --out "$tmp/out"
test -s "$tmp/out/summary.json"
CARGO_TARGET_DIR="$target" cargo test --release --locked --test tests
echo "standalone: the clone ran its mission and its system tests"
