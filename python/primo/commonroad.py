"""primo on commonroad-io's own objects: a ``Scenario`` and ``PlanningProblem`` in, a
``Trajectory`` and ``Solution`` out.

There is one CommonRoad importer, the crate's (``primo import commonroad``): the objects reach it
as the XML document commonroad-io's own writer makes of them, so a problem planned from Python
is the problem the command line plans from the file. The plan comes back as the solution
document primo writes (``primo plan --commonroad-solution``), read by commonroad-io's
``CommonRoadSolutionReader``: what CommonRoad's solution writer writes and its checker
validates.

Needs commonroad-io (``pip install -r scripts/commonroad/requirements.txt`` pins the versions
CI checks with).
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from typing import Literal, Optional, Union

from commonroad.common.file_writer import CommonRoadFileWriter  # type: ignore[import-untyped]
from commonroad.common.solution import CommonRoadSolutionReader, Solution  # type: ignore[import-untyped]
from commonroad.common.writer.file_writer_interface import OverwriteExistingFile  # type: ignore[import-untyped]
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet  # type: ignore[import-untyped]
from commonroad.scenario.scenario import Scenario  # type: ignore[import-untyped]
from commonroad.scenario.trajectory import Trajectory  # type: ignore[import-untyped]

from . import _primo

__all__ = ["CommonRoadPlan", "plan", "to_request", "to_xml"]


@dataclasses.dataclass(frozen=True)
class CommonRoadPlan:
    """A CommonRoad planning problem planned by primo."""

    #: primo's plan (samples, figures, verdict by primo's own checker).
    plan: _primo.Plan
    #: The ego vehicle's trajectory as commonroad-io reads it (point-mass states).
    trajectory: Trajectory
    #: The solution of the planning problem (vehicle model PM, vehicle 2, cost function JB1),
    #: ready for ``CommonRoadSolutionWriter`` and ``commonroad_dc``'s checks.
    solution: Solution
    #: The request primo planned (the import of the problem).
    request: _primo.Request
    #: The time taken to write the problem as XML (commonroad-io's writer, most of it for a
    #: large map), import and plan it, s (written into the solution).
    computation_time: float


def to_xml(scenario: Scenario, planning_problem: PlanningProblem) -> str:
    """The CommonRoad XML document commonroad-io's writer makes of ``scenario`` with
    ``planning_problem`` (every number at full precision)."""
    writer = CommonRoadFileWriter(
        scenario,
        PlanningProblemSet([planning_problem]),
        author="primo",
        affiliation="",
        source="primo.commonroad",
        tags=set(scenario.tags or ()),
        location=scenario.location,
        # float_to_str truncates to this many decimals: keep every digit of a double.
        decimal_precision=17,
    )
    with tempfile.TemporaryDirectory(prefix="primo-commonroad-") as d:
        path = os.path.join(d, "problem.xml")
        writer.write_to_file(path, OverwriteExistingFile.ALWAYS)
        with open(path, encoding="utf-8") as f:
            return f.read()


def _library_of(
    planner: Union[_primo.Planner, _primo.Library, str, os.PathLike],
) -> tuple[_primo.Planner, _primo.Library]:
    if isinstance(planner, _primo.Planner):
        return planner, planner.library
    if isinstance(planner, _primo.Library):
        return _primo.Planner(planner), planner
    library = _primo.Library.load(planner)
    return _primo.Planner(library), library


def to_request(
    scenario: Scenario,
    planning_problem: PlanningProblem,
    library: Union[_primo.Planner, _primo.Library, str, os.PathLike],
    search: Literal["proposals", "wide"] = "proposals",
) -> _primo.Request:
    """The primo request of ``planning_problem`` in ``scenario``, by the crate's CommonRoad
    import (``primo import commonroad``); ``search`` is ``"proposals"`` or ``"wide"``."""
    _, lib = _library_of(library)
    return _primo.import_commonroad(
        to_xml(scenario, planning_problem),
        lib,
        problem=int(planning_problem.planning_problem_id),
        search=search,
        name=f"{scenario.scenario_id} (commonroad-io)",
    )


def plan(
    scenario: Scenario,
    planning_problem: PlanningProblem,
    planner: Union[_primo.Planner, _primo.Library, str, os.PathLike],
    search: Literal["proposals", "wide"] = "proposals",
    computation_time: Optional[float] = None,
) -> CommonRoadPlan:
    """Plans ``planning_problem`` of ``scenario`` with ``planner`` (a ``primo.Planner``, a
    ``primo.Library`` or a library directory) as ``primo import commonroad`` then ``primo plan``
    do, and returns the plan with its CommonRoad ``Trajectory`` and ``Solution``.

    A returned plan may still miss the goal or a limit (``result.plan.ok``); no plan at all
    raises a ``primo.NoPlanError``, a problem primo cannot import a ``primo.InputError``.
    ``computation_time`` (s) is written into the solution; by default the time taken here.
    """
    pl, lib = _library_of(planner)
    started = time.perf_counter()
    request = to_request(scenario, planning_problem, lib, search)
    p = pl.plan(request)
    elapsed = time.perf_counter() - started
    if computation_time is None:
        computation_time = elapsed
    solution = CommonRoadSolutionReader.fromstring(p.commonroad_solution(computation_time))
    return CommonRoadPlan(
        plan=p,
        trajectory=solution.planning_problem_solutions[0].trajectory,
        solution=solution,
        request=request,
        computation_time=computation_time,
    )
