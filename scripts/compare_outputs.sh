#!/usr/bin/env bash
# Plans every shipped scenario and compares the outputs of two builds, timing aside.
#
#   scripts/compare_outputs.sh plan DIR [BINARY]   # BINARY defaults to target/release/primo
#   scripts/compare_outputs.sh diff DIR_A DIR_B    # exit 0 when identical, 1 with a diff
#
# `plan` runs, for each scenarios/*.toml and scenarios/ngsim/*.toml (NAME = path with / -> _):
#   BINARY plan S --out DIR/NAME.csv          > DIR/NAME.txt        (summary)
#   BINARY plan S --out DIR/NAME.json --json  > DIR/NAME.stdout.json
# and records each run's stderr and exit code in DIR/NAME.txt.err / DIR/NAME.stdout.json.err
# (a scenario that fails keeps its message and code there). Timing is then stripped in place:
# the JSON keys `run_time_s`, `setup_time`, `solve_time` and any `timing` value become "T",
# and every "<number> ms" of a summary line becomes "T ms". Everything else must be
# byte-identical. The output directory in stderr's "wrote PATH" lines becomes DIR.
set -euo pipefail
cd "$(dirname "$0")/.."

strip_timing() {
    sed -E -i \
        -e 's/"(run_time_s|setup_time|solve_time)": ?-?[0-9.]+([eE][-+]?[0-9]+)?/"\1":"T"/g' \
        -e 's/"timing": ?(\{[^}]*\}|-?[0-9.]+([eE][-+]?[0-9]+)?)/"timing":"T"/g' \
        -e 's/[0-9]+(\.[0-9]+)? ms\b/T ms/g' \
        "$@"
}

case "${1:-}" in
plan)
    dir=${2:?usage: $0 plan DIR [BINARY]}
    bin=${3:-target/release/primo}
    mkdir -p "$dir"
    for s in scenarios/*.toml scenarios/ngsim/*.toml; do
        name=$(echo "${s#scenarios/}" | sed 's#/#_#g; s#\.toml$##')
        rc=0
        "$bin" plan "$s" --out "$dir/$name.csv" >"$dir/$name.txt" 2>"$dir/$name.txt.err" || rc=$?
        echo "exit $rc" >>"$dir/$name.txt.err"
        rc=0
        "$bin" plan "$s" --out "$dir/$name.json" --json >"$dir/$name.stdout.json" \
            2>"$dir/$name.stdout.json.err" || rc=$?
        echo "exit $rc" >>"$dir/$name.stdout.json.err"
    done
    strip_timing "$dir"/*
    # The output directory is named in "wrote ..." lines: make it DIR so two runs compare.
    sed -i "s#$dir/#DIR/#g" "$dir"/*.err
    echo "planned $(ls scenarios/*.toml scenarios/ngsim/*.toml | wc -l) scenarios into $dir" >&2
    ;;
diff)
    a=${2:?usage: $0 diff DIR_A DIR_B}
    b=${3:?usage: $0 diff DIR_A DIR_B}
    if diff -r "$a" "$b"; then
        echo "identical: $(ls "$a" | wc -l) files" >&2
    else
        exit 1
    fi
    ;;
*)
    echo "usage: $0 plan DIR [BINARY] | diff DIR_A DIR_B" >&2
    exit 2
    ;;
esac
