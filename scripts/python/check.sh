#!/usr/bin/env bash
# The Python bindings (python/), from scratch: README.md's "Python" commands, line by line as
# README has them (a fresh venv in target/py, `pip install ./python`, the example scripts),
# then the tests' pins, the pytest suite (python/tests: every shipped scenario against the
# `primo` binary, the error classes, the closed loop, the commonroad-io round trip judged by
# CommonRoad's checker), mypy's stubtest of python/primo/_primo.pyi against the built module,
# and mypy over the package.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
cargo build --release --quiet --bin primo
target_dir="${CARGO_TARGET_DIR:-target}"
[[ "$target_dir" == /* ]] || target_dir="$root/$target_dir"
export PRIMO_BIN="$target_dir/release/primo"
rm -rf target/py
# README.md's "Python" section: its sh block's lines, each run as it stands.
block="$(awk '/^## /{on = ($0 == "## Python")} /^```/{inb = on && !inb && $0 == "```sh"; next} inb' README.md)"
[[ -n "$block" ]] || { echo "check.sh: README.md has no sh block under '## Python'" >&2; exit 1; }
while IFS= read -r line; do
    [[ -z "$line" || "$line" == \#* ]] && continue
    echo "+ $line" >&2
    bash -euo pipefail -c "$line"
done <<< "$block"
py=target/py/bin/python
"$py" -m pip install --quiet --disable-pip-version-check -r python/requirements-test.txt
"$py" -m pytest -q python/tests
# The stub is the module's: every name, class and signature (run outside python/, so that the
# installed package is the one checked).
(cd target && "$root/$py" -m mypy.stubtest primo._primo)
# The package's Python and the README's five lines type-check against the stub.
(cd python && "$root/$py" -m mypy primo examples/plan.py)
