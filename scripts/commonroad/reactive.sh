#!/usr/bin/env bash
# The peer: CommonRoad's reactive planner 2025.1 run closed loop on every planning problem of a
# folder of CommonRoad files (default ../shared/data/commonroad), each judged by CommonRoad's own
# checks (reactive.py). Builds target/reactive-venv from reactive-requirements.txt (pip freeze of
# the run in README.md); writes target/reactive/{rows.json,summary.auto.md}. Needs python3.11.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
venv="target/reactive-venv"
if [[ ! -x "$venv/bin/python" ]] || ! cmp -s "$venv/.requirements" scripts/commonroad/reactive-requirements.txt; then
    rm -rf "$venv"
    python3.11 -m venv "$venv" >&2
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r scripts/commonroad/reactive-requirements.txt >&2
    cp scripts/commonroad/reactive-requirements.txt "$venv/.requirements"
fi
exec "$venv/bin/python" scripts/commonroad/reactive.py "${1:-../shared/data/commonroad}"
