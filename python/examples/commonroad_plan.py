"""Plans every planning problem of a CommonRoad file with primo, on commonroad-io's objects, and
judges each solution with CommonRoad's own checker (valid_solution).

    python python/examples/commonroad_plan.py FILE.xml [--library library] [--out DIR]
"""

import argparse
import gzip
import tempfile
import warnings
from pathlib import Path

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.solution import CommonRoadSolutionWriter
from commonroad.planning.planning_problem import PlanningProblemSet
from commonroad_dc.feasibility.solution_checker import valid_solution

import primo
import primo.commonroad

warnings.filterwarnings("ignore", module="commonroad")  # a lanelet without a type, each

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("file", type=Path, help="a CommonRoad XML file (.xml or .xml.gz)")
ap.add_argument("--library", default="library")
ap.add_argument("--out", type=Path, help="write each solution here (CommonRoad's writer)")
a = ap.parse_args()

with tempfile.TemporaryDirectory() as d:
    path = a.file
    if path.name.endswith(".gz"):  # commonroad-io reads plain XML
        path = Path(d) / path.name[: -len(".gz")]
        path.write_bytes(gzip.decompress(a.file.read_bytes()))
    scenario, problems = CommonRoadFileReader(str(path)).open()

planner = primo.Planner(a.library)
for pid, problem in sorted(problems.planning_problem_dict.items()):
    result = primo.commonroad.plan(scenario, problem, planner)
    valid = valid_solution(scenario, PlanningProblemSet([problem]), result.solution)[0]
    print(f"{scenario.scenario_id} problem {pid}: {len(result.trajectory.state_list)} states, "
          f"{result.computation_time * 1e3:.1f} ms, primo ok {result.plan.ok}, "
          f"CommonRoad valid_solution {valid}")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        CommonRoadSolutionWriter(result.solution).write_to_file(str(a.out), overwrite=True)
