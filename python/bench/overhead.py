"""The bindings' overhead: the median time of `planner.plan(request)` from Python against the
Rust call's, in the same process, on the same pre-built request (issue 18: at most the Rust
median + 50 us).

    python python/bench/overhead.py [SCENARIO] [--calls 1000] [--json]

Both sides plan with a warm planner (its bases kept, as a planning loop does), in alternating
rounds of 10 calls so that the machine's load falls on both alike. The Rust side is timed in
Rust (`primo._primo._time_rust_plans`: `Instant` around each `Planner::plan`); the Python side
with `time.perf_counter_ns` around each call, which includes the argument check, the GIL's
release and re-acquisition and the `Plan` object's creation (its numpy columns are made only
when read). Prints the medians, p90s and their differences; wall-clock figures, so run it on
an idle machine.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import primo
from primo import _primo

ROOT = Path(__file__).resolve().parents[2]

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "double_lane_change.toml"))
ap.add_argument("--library", default=str(ROOT / "library"))
ap.add_argument("--calls", type=int, default=1000)
ap.add_argument("--json", action="store_true")
a = ap.parse_args()

planner = primo.Planner(a.library)
request = primo.Request.load(a.scenario)
planner.plan(request)  # the basis is integrated once, then kept

python_s, rust_s = [], []
rounds = max(1, a.calls // 10)
for _ in range(rounds):
    for _ in range(10):
        t0 = time.perf_counter_ns()
        planner.plan(request)
        python_s.append((time.perf_counter_ns() - t0) * 1e-9)
    rust_s += _primo._time_rust_plans(planner, request, 10)


def q(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p * len(v)))]


r = {
    "scenario": a.scenario,
    "calls": len(python_s),
    "python_median_us": statistics.median(python_s) * 1e6,
    "rust_median_us": statistics.median(rust_s) * 1e6,
    "python_p90_us": q(python_s, 0.9) * 1e6,
    "rust_p90_us": q(rust_s, 0.9) * 1e6,
}
r["overhead_median_us"] = r["python_median_us"] - r["rust_median_us"]
# Reading the nine columns the issue names as numpy arrays, per plan.
plan = planner.plan(request)
names = ["t", "x", "y", "vx", "vy", "ax", "ay", "heading", "speed"]
columns_s = []
for _ in range(a.calls):
    t0 = time.perf_counter_ns()
    for n in names:
        getattr(plan, n)
    columns_s.append((time.perf_counter_ns() - t0) * 1e-9)
r["columns_median_us"] = statistics.median(columns_s) * 1e6
r["samples"] = len(plan)
if a.json:
    print(json.dumps(r))
else:
    print(f"{Path(a.scenario).name}: {r['calls']} calls each, warm planner")
    print(f"  Rust   Planner::plan   median {r['rust_median_us']:8.1f} us   p90 {r['rust_p90_us']:8.1f} us")
    print(f"  Python planner.plan    median {r['python_median_us']:8.1f} us   p90 {r['python_p90_us']:8.1f} us")
    print(f"  overhead (median)      {r['overhead_median_us']:8.1f} us")
    print(f"  the nine columns of a {r['samples']}-sample plan as numpy arrays: median {r['columns_median_us']:.1f} us")
sys.exit(0)
