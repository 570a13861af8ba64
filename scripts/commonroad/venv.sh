#!/usr/bin/env bash
# Builds the pinned Python venv with CommonRoad's own tools (requirements.txt) and prints its
# python's path on stdout. The venv lives in target/commonroad-venv (or $PRIMO_COMMONROAD_VENV)
# and is rebuilt when requirements.txt changes. Needs python3.11 (the drivability checker's
# wheels are cp311) and the Python package registry.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${PRIMO_COMMONROAD_VENV:-$root/target/commonroad-venv}"
py="${PYTHON:-python3.11}"
stamp="$venv/.requirements"
if [[ -x "$venv/bin/python" && -f "$stamp" ]] && cmp -s "$stamp" "$here/requirements.txt"; then
    echo "$venv/bin/python"
    exit 0
fi
command -v "$py" >/dev/null || { echo "venv.sh: $py not found (CommonRoad's drivability checker needs Python 3.11)" >&2; exit 1; }
rm -rf "$venv"
"$py" -m venv "$venv" >&2
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt" >&2
cp "$here/requirements.txt" "$stamp"
echo "$venv/bin/python"
