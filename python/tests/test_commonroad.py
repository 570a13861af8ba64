"""commonroad-io in and out: every planning problem of the CommonRoad files in data/commonroad,
read by commonroad-io, planned by `primo.commonroad.plan` and judged by CommonRoad's own
checker; the trajectory is the one `primo import commonroad` + `primo plan
--commonroad-solution` make of the file."""

import gzip

import pytest

commonroad = pytest.importorskip("commonroad", reason="primo.commonroad needs commonroad-io")

from commonroad.common.file_reader import CommonRoadFileReader  # noqa: E402
from commonroad.common.solution import CommonRoadSolutionReader, CommonRoadSolutionWriter  # noqa: E402
from commonroad.planning.planning_problem import PlanningProblemSet  # noqa: E402
from commonroad_dc.feasibility import solution_checker  # noqa: E402

import primo  # noqa: E402
import primo.commonroad  # noqa: E402
from conftest import ROOT  # noqa: E402


FILES = sorted((ROOT / "data" / "commonroad").glob("*.xml*"))


def problems():
    for f in FILES:
        yield f


def read(path, tmp_path):
    plain = tmp_path / path.name.removesuffix(".gz")
    opener = gzip.open if path.name.endswith(".gz") else open
    with opener(path, "rb") as f:
        plain.write_bytes(f.read())
    return CommonRoadFileReader(str(plain)).open()


def states(trajectory):
    return [
        (s.time_step, s.position[0], s.position[1], s.velocity, s.velocity_y)
        for s in trajectory.state_list
    ]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name.split(".")[0])
def test_a_commonroad_problem_round_trip_is_valid_by_commonroads_checker(
    cli, planner, path, tmp_path
):
    assert FILES, "data/commonroad has no CommonRoad files"
    scenario, pps = read(path, tmp_path)
    for pid, problem in sorted(pps.planning_problem_dict.items()):
        result = primo.commonroad.plan(scenario, problem, planner)
        pset = PlanningProblemSet([problem])
        solution = result.solution
        assert result.trajectory is solution.planning_problem_solutions[0].trajectory
        assert solution.planning_problem_solutions[0].planning_problem_id == pid
        # CommonRoad's own checks, on commonroad-io's objects.
        assert solution_checker.starts_at_correct_state(solution, pset)
        feasible = solution_checker.solution_feasible(solution, scenario.dt, pset)
        assert all(r[0] for r in feasible.values())
        assert not solution_checker.obstacle_collision(scenario, pset, solution)
        assert not solution_checker.boundary_collision(scenario, pset, solution)
        assert solution_checker.valid_solution(scenario, pset, solution)[0]
        assert result.plan.ok, result.plan.problems
        # CommonRoad's writer writes it, its reader reads it back.
        CommonRoadSolutionWriter(solution).write_to_file(str(tmp_path), overwrite=True)
        written = list(tmp_path.glob("solution_*.xml"))
        assert len(written) == 1
        again = CommonRoadSolutionReader.open(str(written[0]))
        assert states(again.planning_problem_solutions[0].trajectory) == states(
            result.trajectory
        )
        written[0].unlink()
        # The command line on the file itself: the same trajectory.
        toml = tmp_path / f"{pid}.toml"
        xml = tmp_path / f"{pid}.solution.xml"
        status, doc = cli("import", "commonroad", path, "--planning-problem", pid,
                          "--library", ROOT / "library", "--out", toml)
        assert status == 0, doc
        status, doc = cli("plan", toml, "--library", ROOT / "library",
                          "--commonroad-solution", xml)
        assert status == 0, doc
        cli_solution = CommonRoadSolutionReader.open(str(xml))
        assert states(cli_solution.planning_problem_solutions[0].trajectory) == states(
            result.trajectory
        )


def test_a_problem_primo_cannot_import_is_an_input_error(planner, tmp_path):
    scenario, pps = read(FILES[0], tmp_path)
    problem = next(iter(pps.planning_problem_dict.values()))
    with pytest.raises(primo.InputError, match="search"):
        primo.commonroad.plan(scenario, problem, planner, search="everywhere")
    with pytest.raises(primo.InputError, match="not XML"):
        primo._primo.import_commonroad("<commonRoad", planner.library)
