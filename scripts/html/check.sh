#!/usr/bin/env bash
# The animated pages (`primo plan|drive ... --html F`) in a real browser: Debian's chromium,
# installed when missing (as root with apt-get, else with sudo), headless. check.py loads each
# page with `#selftest` (the page moves its own slider and records what it draws in the DOM:
# `--dump-dom`), compares the positions read back with the plan's samples file and the
# scenario's obstacle trajectories, requires no script error, and takes a screenshot that must
# not be blank (read with Pillow, from the pinned CommonRoad venv).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
cargo build --release --quiet --bin primo
if ! command -v chromium > /dev/null; then
    # Debian's package (Ubuntu's is a snap stub); never waits for a password.
    sudo=""
    [[ "$(id -u)" -eq 0 ]] || sudo="sudo -n"
    timeout 300 $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive timeout 600 $sudo apt-get install -y -qq chromium > /dev/null
fi
py="$(scripts/commonroad/venv.sh)"
target_dir="${CARGO_TARGET_DIR:-target}"
[[ "$target_dir" == /* ]] || target_dir="$root/$target_dir"
exec "$py" scripts/html/check.py --primo "$target_dir/release/primo" --browser "$(command -v chromium)"
