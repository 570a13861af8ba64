#!/usr/bin/env bash
# The pictures README.md shows, regenerated: `scripts/pictures.sh` writes them to docs/pictures/
# (deterministic: regenerating leaves `git status` clean; tests/pictures.rs checks that the
# committed ones are what this writes). `scripts/pictures.sh DIR` writes them to DIR instead.
# PRIMO names the binary (default: cargo's release build, built first).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
out="${1:-docs/pictures}"
if [[ -z "${PRIMO:-}" ]]; then
    cargo build --release --quiet --bin primo
    PRIMO="${CARGO_TARGET_DIR:-target}/release/primo"
fi
mkdir -p "$out"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
plan() { "$PRIMO" plan "$@" --library library > /dev/null 2>&1; }
plan scenarios/double_lane_change.toml --svg "$out/double_lane_change.svg"
plan scenarios/parked_car.toml --svg "$out/parked_car.svg"
plan scenarios/select_lane_change.toml --svg "$out/select_lane_change.svg"
# A replay with the human's trajectory.
plan scenarios/ngsim/lane_change_008.toml --svg "$out/ngsim_lane_change_008.svg"
# A CommonRoad import (the plan that meets the goal).
"$PRIMO" import commonroad data/commonroad/USA_US101-3_3_T-1.xml.gz --library library \
    --out "$work/USA_US101-3_3_T-1.toml" > /dev/null 2>&1
plan "$work/USA_US101-3_3_T-1.toml" --svg "$out/commonroad_US101-3_3.svg"
# A closed loop: the executed trajectory of a drive past the slower car.
"$PRIMO" drive scenarios/overtaking.toml --library library --svg "$out/drive_overtaking.svg" \
    > /dev/null 2>&1
# Learned types: a lane change and a turn (`primo show`; the band's seed is the default).
"$PRIMO" show lane_change_left --library library --svg "$out/show_lane_change_left.svg" \
    > /dev/null 2>&1
"$PRIMO" show turn_left --library library --svg "$out/show_turn_left.svg" > /dev/null 2>&1
# A run without a plan (exit 3): the plan before optimising and the car that blocks it.
status=0
plan scenarios/blocked_lane.toml --svg "$out/blocked_lane.svg" || status=$?
[[ $status -eq 3 ]] || { echo "blocked_lane: exit $status, expected 3" >&2; exit 1; }
