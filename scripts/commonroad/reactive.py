#!/usr/bin/env python
"""Run the CommonRoad reactive planner 2025.1 closed loop on every planning problem of a folder of
gzipped CommonRoad XML files and judge each result with CommonRoad's own checks.

Usage: scripts/commonroad/reactive.sh [FOLDER] (a venv of reactive-requirements.txt in
target/reactive-venv; rows.json and summary.auto.md go to target/reactive, or
$PRIMO_REACTIVE_OUT). Not run by .ci/run: it takes minutes (README.md, "CommonRoad's own
checks", has its figures).

Configuration (the benchmark's reference run): reference path from commonroad-route-planner
(via commonroad_rp.utility.utils_coordinate_system.create_initial_ref_path), extended by 30 m of
straight line at each end; dt = 0.1 s; re-plan every 3 steps; 2 s horizon
(time_steps_computation = 20); everything else the package defaults except
debug.multiproc = False (single process, as required) and logging at ERROR.

Closed loop: the loop of the package's easy API (run_planner_from_rp_config): the planned
states are followed perfectly; it stops when the goal is reached, when the time step reaches the
latest goal time step, or when the planner fails (no trajectory / exception / timeout). The
solution is what was driven so far.

Each planning problem is judged as a planning-problem set of its own: a Solution with
KS / BMW_320i / JB1, trajectory of KSState (positions shifted from rear axle to centre).

Writes rows.json (one row per problem) and summary.auto.md to the output folder.
"""
import copy
import gzip
import json
import math
import os
import signal
import sys
import time
import traceback
import logging
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import numpy as np

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import (Solution, PlanningProblemSolution, VehicleModel,
                                        VehicleType, CostFunction)
from commonroad.planning.planning_problem import PlanningProblemSet
from commonroad.scenario.state import KSState
from commonroad.scenario.trajectory import Trajectory

from commonroad_dc.feasibility import solution_checker as sc_mod
from commonroad_dc.feasibility.solution_checker import valid_solution

import commonroad_clcs.pycrccosy as pycrccosy
from commonroad_rp.reactive_planner import ReactivePlanner
from commonroad_rp.state import ReactivePlannerState
from commonroad_rp.utility.config import (ReactivePlannerConfiguration, PlanningConfiguration)
from commonroad_rp.utility import utils_coordinate_system as ucs

HERE = Path(os.environ.get("PRIMO_REACTIVE_OUT", "target/reactive")).resolve()
TMP = HERE / "tmp"
PROBLEM_TIMEOUT_S = 180      # closed-loop planning of one problem
CHECK_TIMEOUT_S = 180        # CommonRoad checks of one problem
EXTENSION_M = 30.0           # straight extension of the reference path at each end
EXTENSION_STEP_M = 1.0

# ---------------------------------------------------------------------------------------------
# Fix 3: _check_kinematics expects None from convert_to_cartesian_coords outside the projection
# domain; commonroad-clcs 2025.1.1 raises instead. Wrap it (only used there in commonroad_rp).
_DOMAIN_ERRORS = (pycrccosy.CurvilinearProjectionDomainLongitudinalError,
                  pycrccosy.CurvilinearProjectionDomainLateralError,
                  pycrccosy.CartesianProjectionDomainError)
_orig_to_cart = ucs.CoordinateSystem.convert_to_cartesian_coords


def _safe_to_cart(self, s, d):
    try:
        return _orig_to_cart(self, s, d)
    except _DOMAIN_ERRORS:
        return None


ucs.CoordinateSystem.convert_to_cartesian_coords = _safe_to_cart


class ProblemTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise ProblemTimeout("time limit exceeded")


signal.signal(signal.SIGALRM, _alarm)


def extend_ref_path(ref: np.ndarray, length: float = EXTENSION_M, step: float = EXTENSION_STEP_M):
    """Add a straight extension of `length` metres at both ends of a polyline."""
    ref = np.asarray(ref, dtype=float)
    # drop duplicate consecutive points
    keep = np.concatenate([[True], np.linalg.norm(np.diff(ref, axis=0), axis=1) > 1e-6])
    ref = ref[keep]
    d0 = ref[0] - ref[1]
    d0 /= np.linalg.norm(d0)
    d1 = ref[-1] - ref[-2]
    d1 /= np.linalg.norm(d1)
    n = int(round(length / step))
    head = np.array([ref[0] + d0 * step * k for k in range(n, 0, -1)])
    tail = np.array([ref[-1] + d1 * step * k for k in range(1, n + 1)])
    return np.vstack([head, ref, tail])


def goal_time_end(pp) -> int:
    ends = [s.time_step.end for s in pp.goal.state_list
            if getattr(s, "time_step", None) is not None and hasattr(s.time_step, "end")]
    return int(max(ends)) if ends else 200


def to_ks_states(state_list, wb_rear_axle):
    out = []
    for st in state_list:
        c = ReactivePlannerState.shift_state_to_center(st, wb_rear_axle)
        out.append(KSState(time_step=int(c.time_step), position=np.array(c.position, dtype=float),
                           steering_angle=float(c.steering_angle), velocity=float(c.velocity),
                           orientation=float(c.orientation)))
    return out


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else None


def run_closed_loop(scenario, pp_orig, row, holder):
    """Plans closed loop; fills holder['states'], holder['plan_times']; may raise."""
    pp = copy.deepcopy(pp_orig)   # the planner mutates the initial state (slip angle, accel.)
    config = ReactivePlannerConfiguration(
        planning=PlanningConfiguration(dt=0.1, time_steps_computation=20, replanning_frequency=3))
    config.debug.multiproc = False
    config.debug.logging_level = "ERROR"
    config.debug.show_plots = False
    config.debug.save_plots = False
    config.debug.show_evaluation_plots = False
    config.update(scenario=scenario, planning_problem=pp)
    config.planning_problem_set = PlanningProblemSet([pp])
    holder["wb_rear_axle"] = config.vehicle.wb_rear_axle

    # reference path (route planner) + straight extension + CLCS (fix 1: create_coordinate_system)
    t0 = time.perf_counter()
    ref = ucs.create_initial_ref_path(scenario.lanelet_network, pp)
    row["ref_path_points"] = int(len(ref))
    ref_ext = extend_ref_path(ref)
    cosys = ucs.create_coordinate_system(ref_ext)
    row["setup_s"] = time.perf_counter() - t0

    planner = ReactivePlanner(config)
    planner.set_reference_path(coordinate_system=cosys)
    holder["planner"] = planner
    planner.record_state_and_input(planner.x_0)

    t_end = goal_time_end(pp_orig)
    row["goal_time_end"] = t_end
    optimal = None
    while True:
        if planner.goal_reached():
            row["stop_reason"] = "goal reached (planner's own check)"
            break
        if planner.x_0.time_step >= t_end:
            row["stop_reason"] = "goal time ran out"
            break
        current_count = len(planner.record_state_list) - 1
        if current_count % config.planning.replanning_frequency == 0:
            planner.set_desired_velocity(current_speed=planner.x_0.velocity)
            tp = time.perf_counter()
            try:
                optimal = planner.plan()   # fix 2: 3-tuple (trajectory, lon list, lat list)
            finally:
                holder["plan_times"].append(time.perf_counter() - tp)
            if not optimal:
                row["stop_reason"] = "planner failed"
                row["error"] = f"plan() returned no trajectory at time step {planner.x_0.time_step}"
                break
            planner.record_state_and_input(optimal[0].state_list[1])
            planner.reset(initial_state_cart=planner.record_state_list[-1],
                          initial_state_curv=(optimal[1][1], optimal[2][1]),
                          collision_checker=planner.collision_checker,
                          coordinate_system=planner.coordinate_system)
        else:
            temp = current_count % config.planning.replanning_frequency
            planner.record_state_and_input(optimal[0].state_list[1 + temp])
            planner.reset(initial_state_cart=planner.record_state_list[-1],
                          initial_state_curv=(optimal[1][1 + temp], optimal[2][1 + temp]),
                          collision_checker=planner.collision_checker,
                          coordinate_system=planner.coordinate_system)


def judge(scenario, pp, ks_states, row):
    pps = PlanningProblemSet([pp])
    traj = Trajectory(initial_time_step=ks_states[0].time_step, state_list=ks_states)
    sol = Solution(scenario.scenario_id, [PlanningProblemSolution(
        planning_problem_id=pp.planning_problem_id,
        vehicle_model=VehicleModel.KS, vehicle_type=VehicleType.BMW_320i,
        cost_function=CostFunction.JB1, trajectory=traj)])
    row["benchmark_id"] = sol.benchmark_id
    errs = {}

    # goal
    row["goal_reached_last_state"] = bool(pp.goal.is_reached(ks_states[-1]))
    row["goal_reached_any_state"] = any(bool(pp.goal.is_reached(s)) for s in ks_states)
    try:
        row["goal_reached"] = bool(sc_mod.goal_reached(scenario, pps, sol))
    except Exception as e:  # GoalNotReachedException
        row["goal_reached"] = False
        errs["goal_reached"] = f"{type(e).__name__}: {e}"

    # starts at the right state
    try:
        row["starts_at_correct_state"] = bool(sc_mod.starts_at_correct_state(sol, pps))
    except Exception as e:
        row["starts_at_correct_state"] = False
        errs["starts_at_correct_state"] = f"{type(e).__name__}: {e}"

    # feasibility (KS input reconstruction)
    try:
        res = sc_mod.solution_feasible(sol, scenario.dt, pps)
        row["feasible"] = all(bool(r[0]) for r in res.values())
        if not row["feasible"]:
            # the checker stops at the first infeasible transition: its inputs end there
            inputs = list(res.values())[0][1].state_list
            k = len(inputs) - 1
            x0, x1 = ks_states[k], ks_states[k + 1]
            u = inputs[-1]
            row["infeasible_transition"] = {
                "from_time_step": int(x0.time_step), "of_states": len(ks_states),
                "v0": round(x0.velocity, 3), "v1": round(x1.velocity, 3),
                "delta0": round(x0.steering_angle, 4), "delta1": round(x1.steering_angle, 4),
                "d_orientation": round(x1.orientation - x0.orientation, 4),
                "reconstructed_u": [round(float(u.steering_angle_speed), 4),
                                    round(float(u.acceleration), 4)]}
    except Exception as e:
        row["feasible"] = False
        cause = e.__cause__
        errs["feasible"] = f"{type(e).__name__}: {e}" + (f" <- {type(cause).__name__}: {cause}"
                                                          if cause else "")

    # collisions
    try:
        row["obstacle_collision_free"] = not sc_mod.obstacle_collision(scenario, pps, sol)
    except Exception as e:
        row["obstacle_collision_free"] = False
        errs["obstacle_collision"] = f"{type(e).__name__}: {e}"
    try:
        row["boundary_collision_free"] = not sc_mod.boundary_collision(scenario, pps, sol)
    except Exception as e:
        row["boundary_collision_free"] = False
        errs["boundary_collision"] = f"{type(e).__name__}: {e}"
    row["collision_free"] = row["obstacle_collision_free"] and row["boundary_collision_free"]

    # CommonRoad's overall verdict
    try:
        v = valid_solution(scenario, pps, sol)
        row["valid_solution"] = bool(v[0])
    except Exception as e:
        row["valid_solution"] = False
        cause = e.__cause__
        errs["valid_solution"] = f"{type(e).__name__}: {e}" + (f" <- {type(cause).__name__}: {cause}"
                                                                if cause else "")
    row["check_errors"] = errs


def run_problem(fname, scenario, pp):
    row = {"file": fname, "planning_problem_id": int(pp.planning_problem_id),
           "scenario_id": str(scenario.scenario_id), "scenario_dt": float(scenario.dt),
           "trajectory": False, "cycles": 0, "n_states": 0, "final_time_step": None,
           "stop_reason": None, "error": None, "timeout": False,
           "goal_reached": None, "goal_reached_last_state": None, "goal_reached_any_state": None,
           "starts_at_correct_state": None, "feasible": None, "obstacle_collision_free": None,
           "boundary_collision_free": None, "collision_free": None, "valid_solution": None,
           "check_errors": {}, "check_timeout": False}
    holder = {"plan_times": [], "planner": None}
    t0 = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, PROBLEM_TIMEOUT_S)
    try:
        run_closed_loop(scenario, pp, row, holder)
    except ProblemTimeout:
        row["timeout"] = True
        row["stop_reason"] = "timeout"
        row["error"] = f"closed loop stopped after {PROBLEM_TIMEOUT_S} s"
    except Exception as e:
        row["stop_reason"] = "exception"
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc(limit=6)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    row["total_s"] = time.perf_counter() - t0

    pt = holder["plan_times"]
    row["cycles"] = len(pt)
    row["plan_times_ms"] = [round(x * 1000, 3) for x in pt]
    row["plan_ms_p50"] = pct(pt, 50) * 1000 if pt else None
    row["plan_ms_p95"] = pct(pt, 95) * 1000 if pt else None
    row["plan_ms_max"] = max(pt) * 1000 if pt else None

    planner = holder["planner"]
    states = planner.record_state_list if planner is not None else []
    row["n_states"] = len(states)
    if len(states) >= 2:
        row["trajectory"] = True
        row["final_time_step"] = int(states[-1].time_step)
        ks = to_ks_states(states, holder["wb_rear_axle"])
        tc = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, CHECK_TIMEOUT_S)
        try:
            judge(scenario, pp, ks, row)
        except ProblemTimeout:
            row["check_timeout"] = True
        except Exception as e:
            row["check_errors"]["judge"] = f"{type(e).__name__}: {e}"
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        row["check_s"] = time.perf_counter() - tc
    return row


def summarize(rows, out):
    n = len(rows)

    def cnt(key):
        return sum(1 for r in rows if r.get(key) is True)

    lines = [f"Problems: {n}", "", "| measure | count | % of {} |".format(n), "|---|---|---|"]
    for label, key in [("trajectory came back (planned)", "trajectory"),
                       ("goal reached (CommonRoad goal_reached, any state)", "goal_reached"),
                       ("goal reached on the last state", "goal_reached_last_state"),
                       ("starts at correct state", "starts_at_correct_state"),
                       ("feasible (solution_feasible, KS)", "feasible"),
                       ("free of obstacle collision", "obstacle_collision_free"),
                       ("free of road-boundary collision", "boundary_collision_free"),
                       ("collision-free (both)", "collision_free"),
                       ("valid_solution", "valid_solution"),
                       ("timeout (closed loop > 180 s)", "timeout")]:
        c = cnt(key)
        lines.append(f"| {label} | {c} | {100.0 * c / n:.1f} % |")
    allc = [t for r in rows for t in r.get("plan_times_ms", [])]
    tot = [r["total_s"] for r in rows]
    lines += ["", f"Planning cycles: {len(allc)} in all",
              f"Per-cycle plan() wall time: median {pct(allc, 50):.1f} ms, p95 {pct(allc, 95):.1f} ms,"
              f" max {max(allc):.1f} ms" if allc else "no cycles",
              f"Per-problem total time (route + CLCS + planner init + closed loop, checks excluded):"
              f" median {pct(tot, 50):.2f} s, max {max(tot):.2f} s",
              f"Per-problem check time: median {pct([r.get('check_s', 0) for r in rows if 'check_s' in r], 50):.2f} s",
              "", "Valid problems:"]
    for r in rows:
        if r.get("valid_solution"):
            lines.append(f"- {r['file']} / {r['planning_problem_id']}")
    files = sorted({r["file"] for r in rows})
    vf = [f for f in files if all(r.get("valid_solution") for r in rows if r["file"] == f)]
    pf = [f for f in files if all(r.get("trajectory") for r in rows if r["file"] == f)]
    lines += ["", f"Per file (all problems of the file): planned {len(pf)} / {len(files)},"
              f" valid {len(vf)} / {len(files)}"]
    Path(out).write_text("\n".join(lines) + "\n")
    return "\n".join(lines)


def main():
    data = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/data/commonroad")
    TMP.mkdir(parents=True, exist_ok=True)
    logging.getLogger().setLevel(logging.ERROR)
    rows = []
    files = sorted(data.glob("*.xml.gz"))
    only = sys.argv[2] if len(sys.argv) > 2 else None   # optional name filter, for trials
    out_rows = HERE / "rows.json"
    out_sum = HERE / "summary.auto.md"
    if only:
        files = [f for f in files if only in f.name]
        out_rows = TMP / "rows_trial.json"
        out_sum = TMP / "summary_trial.md"
    t_all = time.perf_counter()
    for f in files:
        xml = TMP / f.name[:-3]
        xml.write_bytes(gzip.decompress(f.read_bytes()))
        try:
            scenario, pps = CommonRoadFileReader(str(xml)).open()
        except Exception as e:
            rows.append({"file": f.name, "planning_problem_id": None, "trajectory": False,
                         "error": f"read failed: {type(e).__name__}: {e}", "total_s": 0.0,
                         "plan_times_ms": []})
            xml.unlink()
            continue
        for pid, pp in pps.planning_problem_dict.items():
            row = run_problem(f.name, scenario, pp)
            rows.append(row)
            print(f"{f.name} {pid}: traj={row['trajectory']} cycles={row['cycles']} "
                  f"stop={row['stop_reason']} goal={row['goal_reached']} feas={row['feasible']} "
                  f"cf={row['collision_free']} valid={row['valid_solution']} "
                  f"p50={row['plan_ms_p50'] and round(row['plan_ms_p50'], 1)} ms "
                  f"total={row['total_s']:.1f}s err={row['error']}", flush=True)
            out_rows.write_text(json.dumps(rows, indent=1, default=float))
        xml.unlink()
    print(f"all done in {time.perf_counter() - t_all:.1f} s")
    print(summarize(rows, out_sum))


if __name__ == "__main__":
    main()
