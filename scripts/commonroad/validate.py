#!/usr/bin/env python3
"""primo's solutions of CommonRoad planning problems, judged by CommonRoad's own code.

For every planning problem of every CommonRoad file given (files, or folders of *.xml /
*.xml.gz), runs `primo import commonroad` and `primo plan --commonroad-solution` (with `--drive`,
`primo drive --commonroad-solution`: the executed trajectory of a 10 Hz closed loop), then reads the
solution with commonroad-io's CommonRoadSolutionReader and judges it with the drivability
checker's functions, each on its own: `starts_at_correct_state`, `solution_feasible` (the
point-mass model's reconstruction), `obstacle_collision`, `boundary_collision`, `goal_reached`,
`valid_solution`, and the cost CommonRoad's CostFunctionEvaluator computes for the solution's
cost function. Each problem is judged as a planning problem set of its own (one ego vehicle);
for files with several problems, the file's solutions are also judged together
(`valid_solution` on all of them: every problem solved, no two egos colliding).

commonroad-io computes a point-mass state's orientation from |v| instead of the velocity vector
(GoalRegion._harmonize_state_types replaces `velocity` by |v| before PMState.orientation reads
atan2(velocity_y, velocity)). Where a goal has an orientation interval, the report gives
CommonRoad's `goal.is_reached` and the same call with the orientation read as atan2(vy, vx),
nothing else changed, side by side; `valid (vector)` is `valid_solution` with that goal call.

Asserts (exit 1 when broken): every solution primo writes parses; primo's own goal verdict is
CommonRoad's `goal.is_reached` (the vector call where it applies) on every solution; every plan
primo calls a success (exit 0: limits kept, no contact, the goal met) is feasible and free of
the obstacles by CommonRoad. Reported, not asserted: the road boundary (primo's boundaries are
the road's edges along the lanelets ahead, CommonRoad's the complement of every lanelet's
union, so a sliver of a gap between two lanelets is a collision to CommonRoad only; the summary
lists each such plan, and whether the trajectory after its initial state is clear: a standing
start's orientation reads 0, so its own footprint may cross the boundary) and `starts` (CommonRoad compares a point-mass start's orientation
atan2(vy, vx) with the initial state's without wrapping angles, so an initial orientation below
-pi never matches, and reads 0 at a standstill). Prints a table and a summary; `--json FILE` writes every row.
"""

import argparse
import copy
import dataclasses
import gzip
import json
import math
import os
import statistics
import subprocess
import sys
import time
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

warnings.filterwarnings("ignore")

from commonroad.common.file_reader import CommonRoadFileReader  # noqa: E402
from commonroad.common.solution import (  # noqa: E402
    CommonRoadSolutionReader,
    CostFunction,
    Solution,
)
from commonroad.planning.planning_problem import PlanningProblemSet  # noqa: E402
from commonroad.scenario.state import PMState  # noqa: E402
from commonroad.scenario.trajectory import Trajectory  # noqa: E402
from commonroad_dc.feasibility import solution_checker as sc  # noqa: E402


@dataclasses.dataclass(eq=False)
class VectorPMState(PMState):
    """A point-mass state whose orientation is its velocity vector's direction, kept through
    commonroad-io's goal check (which replaces `velocity` by |v| in a copy)."""

    direction: float = None

    @property
    def orientation(self):
        return self.direction


def vector_state(s):
    return VectorPMState(
        time_step=s.time_step,
        position=s.position,
        velocity=s.velocity,
        velocity_y=s.velocity_y,
        direction=math.atan2(s.velocity_y, s.velocity),
    )


def problem_ids(path):
    opener = gzip.open if path.name.endswith(".gz") else open
    with opener(path, "rb") as f:
        root = ET.parse(f).getroot()
    return [int(p.get("id")) for p in root.findall("planningProblem")]


def files_of(paths):
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(q for q in p.iterdir() if q.name.endswith((".xml", ".xml.gz")))
        else:
            out.append(p)
    return out


def check(fn, *args):
    """A checker function's verdict: (passed, message). They raise on failure."""
    try:
        r = fn(*args)
        return bool(r), ""
    except Exception as e:  # the checker's exceptions are its verdicts
        return False, f"{type(e).__name__}: {e}"[:200]


def run(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    return p, time.perf_counter() - t


def judge_problem(args, path, pid, scenario, pps, work):
    row = {"file": path.name, "problem": pid}
    stem = f"{path.name.split('.')[0]}_{pid}"
    toml = work / f"{stem}.toml"
    xml = work / f"{stem}.solution.xml"
    for f in (toml, xml):
        f.unlink(missing_ok=True)
    imp, _ = run(
        [args.primo, "import", "commonroad", str(path), "--planning-problem", str(pid),
         "--out", str(toml), "--library", args.library, "--json"] + args.import_arg
    )
    row["import_exit"] = imp.returncode
    if imp.returncode != 0:
        row["why"] = "import: " + (imp.stderr.strip().splitlines() or ["?"])[-1][:200]
        return row, None
    row["import_ms"] = json.loads(imp.stdout)["timing"]["run_time_s"] * 1e3
    pl, _ = run(
        [args.primo, "drive" if args.drive else "plan", str(toml), "--library", args.library,
         "--json", "--commonroad-solution", str(xml)]
        + (["--prediction", args.prediction] if args.drive else [])
        + (["--prediction-horizon", str(args.prediction_horizon)]
           if args.drive and args.prediction_horizon is not None else [])
    )
    row["plan_exit"] = pl.returncode
    try:
        out = json.loads(pl.stdout)
    except json.JSONDecodeError:
        out = {}
    row["plan_ms"] = (out.get("timing") or {}).get("run_time_s", math.nan) * 1e3
    if "cycle_ms" in (out.get("timing") or {}):
        # primo drive: the closed loop's planning cycles (p50, p99, max), ms.
        row["cycle_ms"] = out["timing"]["cycle_ms"]
    if pl.returncode not in (0, 1):
        row["why"] = "plan: " + (pl.stderr.strip().splitlines() or ["?"])[-1][:200]
        return row, None
    # A selection (an import with several proposals) reports the returned plan under "plan".
    if "ranking" in out:
        row["candidates"] = len(out["ranking"])
        out = {**out, **(out.get("plan") or {})}
    goal = out.get("goal") or {}
    row["primo_goal_met"] = goal.get("met")
    row["primo_problems"] = (out.get("outcome") or {}).get("problems", [])
    row["a_max"] = out.get("a_max")
    if not xml.exists():
        row["why"] = "plan wrote no solution file"
        return row, None
    try:
        sol = CommonRoadSolutionReader.open(str(xml))
    except Exception as e:
        row["parsed"] = False
        row["why"] = f"CommonRoadSolutionReader: {type(e).__name__}: {e}"[:200]
        return row, None
    row["parsed"] = True
    pset = PlanningProblemSet([pps.planning_problem_dict[pid]])
    row["starts"], m1 = check(sc.starts_at_correct_state, sol, pset)
    try:
        res = sc.solution_feasible(sol, scenario.dt, pset)
        row["feasible"] = all(r[0] for r in res.values())
        m2 = ""
    except Exception as e:
        row["feasible"], m2 = False, f"{type(e).__name__}: {e}"[:200]
    ok, m3 = check(sc.obstacle_collision, scenario, pset, sol)
    row["obstacle_free"] = not ok and not m3
    ok, m4 = check(sc.boundary_collision, scenario, pset, sol)
    row["boundary_free"] = not ok and not m4
    if not row["boundary_free"]:
        # Whether the trajectory after its first state (the planning problem's initial state)
        # is clear: commonroad-io reads a point-mass state's orientation as atan2(vy, vx), 0 at
        # a standstill, so a standing start's own footprint can cross the boundary.
        rest = copy.deepcopy(sol.planning_problem_solutions[0])
        states = rest.trajectory.state_list
        if len(states) > 1:
            rest.trajectory = Trajectory(states[1].time_step, states[1:])
            ok, m = check(
                sc.boundary_collision, scenario, pset, Solution(sol.scenario_id, [rest])
            )
            row["boundary_free_after_start"] = not ok and not m
    row["goal_cr"], m5 = check(sc.goal_reached, scenario, pset, sol)
    pp = pps.planning_problem_dict[pid]
    traj = sol.planning_problem_solutions[0].trajectory
    has_orientation = any(g.has_value("orientation") for g in pp.goal.state_list)
    row["goal_has_orientation"] = has_orientation
    if has_orientation:
        vec = Trajectory(traj.initial_time_step, [vector_state(s) for s in traj.state_list])
        row["goal_vector"] = bool(pp.goal_reached(vec)[0])
    else:
        row["goal_vector"] = row["goal_cr"]
    row["valid"], m6 = check(lambda: sc.valid_solution(scenario, pset, sol)[0])
    row["valid_vector"] = bool(
        row["starts"] and row["feasible"] and row["obstacle_free"] and row["boundary_free"]
        and row["goal_vector"]
    )
    try:
        from commonroad_dc.costs.evaluation import CostFunctionEvaluator

        pps_sol = sol.planning_problem_solutions[0]
        ev = CostFunctionEvaluator(pps_sol.cost_function, pps_sol.vehicle_type)
        r = ev.evaluate_solution(scenario, pset, sol)
        row["cost_function"] = pps_sol.cost_function.name
        row["cost"] = r.total_costs
    except Exception as e:
        row["cost"] = None
        row["cost_error"] = f"{type(e).__name__}: {e}"[:200]
    msgs = [m for m in (m1, m2, m3, m4, m5, m6) if m]
    if msgs:
        row["checker"] = msgs
    return row, sol


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", help="CommonRoad files or folders of them")
    ap.add_argument("--primo", default="target/release/primo")
    ap.add_argument("--library", default="library")
    ap.add_argument("--work", default="target/commonroad-validate")
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--import-arg", action="append", default=[],
                    help="an extra argument of `primo import commonroad` (repeatable)")
    ap.add_argument("--drive", action="store_true",
                    help="judge `primo drive`'s executed trajectory (a closed loop at 10 Hz) "
                         "instead of `primo plan`'s plan")
    ap.add_argument("--prediction", default="recorded",
                    choices=["recorded", "constant-velocity"],
                    help="with --drive, how the planner predicts the obstacles (default "
                         "recorded: a CommonRoad planning problem gives each dynamic obstacle's "
                         "predicted trajectory, the one the checker judges against)")
    ap.add_argument("--prediction-horizon", type=float, default=None,
                    help="with --drive and constant-velocity predictions, how far ahead a moving "
                         "obstacle's prediction reaches, s (default: primo drive's, 3)")
    a = ap.parse_args()
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    rows, broken, road = [], [], []
    for path in files_of(a.paths):
        plain = path
        if path.name.endswith(".gz"):
            # commonroad-io reads plain XML only.
            plain = work / path.name[: -len(".gz")]
            with gzip.open(path, "rb") as f:
                plain.write_bytes(f.read())
        try:
            scenario, pps = CommonRoadFileReader(str(plain)).open()
        except Exception as e:
            for pid in problem_ids(path) or [None]:
                rows.append({"file": path.name, "problem": pid,
                             "why": f"commonroad-io cannot read the file: {e}"[:200]})
            continue
        sols = []
        for pid in sorted(pps.planning_problem_dict):
            row, sol = judge_problem(a, path, pid, scenario, pps, work)
            rows.append(row)
            if sol is not None:
                sols.append(sol)
            if row.get("parsed") is False:
                broken.append(f"{path.name} {pid}: CommonRoad cannot read the solution")
            if row.get("parsed") and row.get("primo_goal_met") != row.get("goal_vector"):
                broken.append(
                    f"{path.name} {pid}: primo's goal verdict {row.get('primo_goal_met')} is not "
                    f"CommonRoad's goal.is_reached (vector orientation) {row.get('goal_vector')}"
                )
            if row.get("plan_exit") == 0 and not (row.get("feasible") and row.get("obstacle_free")):
                broken.append(
                    f"{path.name} {pid}: primo calls the plan a success, CommonRoad finds it "
                    f"infeasible or colliding with an obstacle: {row.get('checker')}"
                )
            if row.get("plan_exit") == 0 and row.get("parsed") and not row.get("boundary_free"):
                road.append(
                    f"{path.name} {pid}"
                    + (" (only its initial state, at a standstill read as facing 0 rad)"
                       if row.get("boundary_free_after_start") else "")
                )
        if len(pps.planning_problem_dict) > 1:
            together = None
            if len(sols) == len(pps.planning_problem_dict):
                merged = Solution(
                    sols[0].scenario_id,
                    [s.planning_problem_solutions[0] for s in sols],
                )
                together, _ = check(lambda: sc.valid_solution(scenario, pps, merged)[0])
            for r in rows:
                if r["file"] == path.name:
                    r["file_valid_together"] = together
    show(rows)
    print(
        f"road boundary: {len(road)} plans that primo calls clear of its road boundaries touch "
        f"CommonRoad's (the complement of the lanelets' union, gaps between lanelets included)"
        + (": " + ", ".join(road) if road else "")
    )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=str))
    if broken:
        print("\n".join(["BROKEN:"] + broken), file=sys.stderr)
        return 1
    return 0


def yn(v):
    return {True: "yes", False: "no", None: "-"}.get(v, str(v))


def show(rows):
    cols = ["file", "problem", "plan_exit", "primo_goal_met", "feasible", "obstacle_free",
            "boundary_free", "goal_cr", "goal_vector", "valid", "valid_vector", "cost",
            "plan_ms"]
    print("\t".join(cols + ["why"]))
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c)
            cells.append(f"{v:.1f}" if isinstance(v, float) else yn(v) if v is None or
                         isinstance(v, bool) else str(v))
        cells.append(r.get("why", ""))
        print("\t".join(cells))
    n = len(rows)
    files = {r["file"] for r in rows}
    planned = [r for r in rows if r.get("parsed")]
    count = lambda k: sum(1 for r in rows if r.get(k))  # noqa: E731
    times = [r["plan_ms"] for r in planned if isinstance(r.get("plan_ms"), float)
             and not math.isnan(r["plan_ms"])]
    print(
        f"summary: {n} planning problems in {len(files)} files; solution written {len(planned)}; "
        f"feasible {count('feasible')}, obstacle-free {count('obstacle_free')}, "
        f"boundary-free {count('boundary_free')} (of those written); goal reached: CommonRoad "
        f"{count('goal_cr')}, vector orientation {count('goal_vector')}; valid_solution "
        f"{count('valid')} ({100 * count('valid') / max(n, 1):.1f} %), with the vector "
        f"orientation {count('valid_vector')} ({100 * count('valid_vector') / max(n, 1):.1f} %)"
    )
    if times:
        print(
            f"planning time per problem (primo's run_time_s, a drive's whole loop): median "
            f"{statistics.median(times):.1f} ms, max {max(times):.1f} ms"
        )
    cycles = [r["cycle_ms"] for r in planned if r.get("cycle_ms")]
    if cycles:
        print(
            f"closed loop, per planning cycle: median of the problems' p50 "
            f"{statistics.median(c['p50'] for c in cycles):.1f} ms, of their p99 "
            f"{statistics.median(c['p99'] for c in cycles):.1f} ms; slowest cycle "
            f"{max(c['max'] for c in cycles):.1f} ms"
        )


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # Without the interpreter's teardown: the drivability checker's bindings (nanobind) print
    # hundreds of "leaked instance" lines there, which say nothing of the solutions.
    os._exit(code)
