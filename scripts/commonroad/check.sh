#!/usr/bin/env bash
# primo's solutions of CommonRoad files judged by CommonRoad's own code: builds primo (release)
# and the pinned venv (venv.sh), then runs validate.py on the given files or folders (default:
# data/commonroad). Extra options after `--` go to validate.py (e.g. `-- --json rows.json`).
# Exit status: validate.py's (0: every assertion holds; 1: one is broken).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
paths=()
while [[ $# -gt 0 && "$1" != "--" ]]; do paths+=("$1"); shift; done
[[ "${1:-}" == "--" ]] && shift
[[ ${#paths[@]} -eq 0 ]] && paths=(data/commonroad)
cargo build --release --quiet --bin primo
py="$(scripts/commonroad/venv.sh)"
# cargo's target directory (CARGO_TARGET_DIR when set, as cargo reads it).
exec "$py" scripts/commonroad/validate.py --primo "${CARGO_TARGET_DIR:-target}/release/primo" \
    --library library "$@" "${paths[@]}"
