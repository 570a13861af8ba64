"""The bindings against the command line: every shipped scenario planned from Python gives
the samples, figures and verdict `primo plan` gives, and every failure the exception class of
the command line's error kind."""

import json
import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import primo
from conftest import ROOT

SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml")) + sorted(
    (ROOT / "scenarios" / "ngsim").glob("*.toml")
)
COLUMNS = ["t", "x", "y", "heading", "speed", "vx", "vy", "ax", "ay", "a_lon", "a_lat", "jerk",
           "curvature"]
# What `primo plan --json` adds to a plan's figures, or varies between runs.
NOT_FIGURES = {"scenario", "library", "outcome", "timing", "unoptimised", "optimiser"}


def cli_plan(cli, scenario, tmp_path):
    """`primo plan` of a scenario: exit status, JSON document, the samples file's text."""
    out = tmp_path / "plan.csv"
    status, doc = cli("plan", scenario, "--library", ROOT / "library", "--out", out)
    return status, doc, (out.read_text() if out.exists() else None)


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.stem)
def test_a_shipped_scenario_plans_as_the_command_line_plans_it(cli, planner, scenario, tmp_path):
    status, doc, samples = cli_plan(cli, scenario, tmp_path)
    if status == 3:
        with pytest.raises(primo.NoPlanError) as e:
            planner.plan(scenario)
        assert e.value.kind == doc["error"]["kind"]
        assert e.value.status == doc["error"]["status"] == 3
        assert str(e.value) == doc["error"]["message"]
        return
    assert status in (0, 1), doc
    plan = planner.plan(scenario)
    # The samples, digit for digit (the CSV writes every double's shortest round trip).
    assert plan.to_csv() == samples
    figures = doc["plan"] if "ranking" in doc else doc
    assert plan.verdict == doc["outcome"]
    assert plan.ok == (status == 0)
    want = {k: v for k, v in figures.items() if k not in NOT_FIGURES}
    assert json.loads(json.dumps(plan.figures)) == want
    # The numpy columns are the samples' columns.
    table = np.loadtxt(samples.splitlines(), delimiter=",", skiprows=1, ndmin=2)
    for k, name in enumerate(COLUMNS):
        column = getattr(plan, name)
        assert isinstance(column, np.ndarray) and column.dtype == np.float64
        assert column.shape == (len(plan),)
        np.testing.assert_array_equal(column, table[:, k], err_msg=name)


def test_a_request_is_a_path_toml_text_a_dict_or_a_request(planner, tmp_path):
    path = ROOT / "scenarios" / "parked_car.toml"
    text = path.read_text()
    with open(path, "rb") as f:
        d = tomllib.load(f)
    want = planner.plan(path).to_csv()
    # A file whose path has a `=` in it is a path, not TOML text.
    odd = tmp_path / "lr=0.1" / "scenario.toml"
    odd.parent.mkdir()
    odd.write_text(text.replace('library = "../library"', f'library = "{ROOT / "library"}"'))
    for form in (str(path), path, text, d, primo.Request(d), primo.Request.load(path),
                 primo.Request.from_toml(text), str(odd)):
        assert planner.plan(form).to_csv() == want, type(form)
    # A request made in code: the scenario's own start moved 1 m to the left.
    d["start"]["y"] = d["start"]["y"] + 1.0
    moved = planner.plan(d)
    assert moved.y[0] == pytest.approx(d["start"]["y"], abs=1e-12)
    assert primo.Request(d).to_dict()["start"]["y"] == d["start"]["y"]


def test_the_five_lines_of_the_readme_are_the_example_and_print_the_plans_shape(cli, tmp_path):
    readme = (ROOT / "README.md").read_text()
    section = readme.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    block = section.split("```python\n", 1)[1].split("```", 1)[0]
    example = ROOT / "python" / "examples" / "plan.py"
    assert block == example.read_text()
    assert len(block.strip().splitlines()) == 5
    printed = subprocess.run([sys.executable, example], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout
    status, doc = cli("plan", ROOT / "scenarios" / "double_lane_change.toml")
    assert status == 0
    assert printed == f"({doc['samples']},)\n"
    assert f"prints `({doc['samples']},)`" in section


def test_library_types_and_figures(library):
    ids = library.types()
    files = sorted(p.stem for p in (ROOT / "library").glob("*.toml"))
    assert ids == files
    for i in ids:
        ty = library.get(i)
        with open(ROOT / "library" / f"{i}.toml", "rb") as f:
            raw = tomllib.load(f)
        assert ty.id == i == raw["id"]
        assert ty.j == raw["learning"]["j"]
        assert ty.q == len(raw["shape"]["s_x"]) == len(raw["learning"]["segments"])
        assert ty.kernels == len(raw["model"]["centres"])
        assert ty.duration == raw["nominal"]["duration"]
        assert ty.duration_range == tuple(raw["nominal"]["duration_range"])
        assert ty.goal == tuple(raw["nominal"]["goal"])
        assert list(ty.singular_values[0]) == raw["shape"]["singular_values_x"]
        assert ty.to_dict()["nominal"] == raw["nominal"]
    with pytest.raises(primo.InputError, match="lane_keep"):
        library.get("no_such_type")


def test_selection_ranks_the_candidates_as_the_command_line(cli, planner, tmp_path):
    scenario = ROOT / "scenarios" / "select_lane_change.toml"
    status, doc, samples = cli_plan(cli, scenario, tmp_path)
    sel = planner.select(scenario)
    assert sel.ranking == doc["ranking"]
    assert sel.best.to_csv() == samples == sel.plan.to_csv()


def test_a_replan_starts_where_it_is_asked(planner):
    first = planner.plan(ROOT / "scenarios" / "double_lane_change.toml")
    again = planner.replan(first, (first.x[1], first.y[1]), first.heading[1], first.speed[1])
    assert (again.x[0], again.y[0]) == (first.x[1], first.y[1])
    assert again.compliant


# ---------------------------------------------------------------------------------------------
# Errors: one exception class per kind, the command line's kind, status and message.

def scenario_with(tmp_path, name, base, extra="", replace=None):
    text = (ROOT / "scenarios" / base).read_text()
    if replace:
        text = text.replace(*replace)
        assert replace[1] in text
    f = tmp_path / name
    f.write_text(text + extra)
    return f


def errors(tmp_path):
    """Inputs that fail, each as a scenario file: (name, file)."""
    return [
        ("malformed", scenario_with(tmp_path, "malformed.toml", "parked_car.toml", "[start\n")),
        ("unknown type", scenario_with(tmp_path, "unknown.toml", "double_lane_change.toml",
                                       replace=('"lane_change_left"', '"lane_change_up"'))),
        ("missing file", tmp_path / "nothere.toml"),
        ("infeasible", scenario_with(tmp_path, "infeasible.toml", "double_lane_change.toml",
                                     replace=("accel = 4.0", "accel = 0.1"))),
        ("budget", scenario_with(tmp_path, "budget.toml", "double_lane_change.toml",
                                 "\n[optimiser]\nmax_solves = 1\n")),
        ("blocked", ROOT / "scenarios" / "blocked_lane.toml"),
        ("no candidate", scenario_with(tmp_path, "nocandidate.toml", "select_lane_change.toml",
                                       replace=("accel = 2.5", "accel = 0.05"))),
    ]


CLASSES = {
    "input": primo.InputError,
    "output": primo.OutputError,
    "infeasible": primo.InfeasibleError,
    "blocked": primo.BlockedError,
    "budget": primo.BudgetError,
    "no_convergence": primo.NoConvergenceError,
    "solver": primo.SolverError,
    "no_candidate": primo.NoCandidateError,
}


def test_every_error_kind_of_the_contract_has_its_class():
    table = (ROOT / "docs" / "errors.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| 3 |"))
    for kind, cls in CLASSES.items():
        assert issubclass(cls, primo.PrimoError)
        assert cls.kind == kind
        assert cls.status == {"input": 2, "output": 4}.get(kind, 3)
        assert issubclass(cls, primo.NoPlanError) == (cls.status == 3)
        if cls.status == 3:
            assert f"`{kind}`" in row, kind


def test_a_failure_raises_the_class_of_the_command_lines_kind(cli, planner, tmp_path):
    seen = set()
    for name, f in errors(tmp_path):
        status, doc = cli("plan", f, "--library", ROOT / "library")
        assert status in (2, 3), (name, doc)
        kind = doc["error"]["kind"]
        with pytest.raises(primo.PrimoError) as e:
            planner.plan(f)
        assert type(e.value) is CLASSES[kind], name
        assert (e.value.kind, e.value.status) == (kind, status), name
        details = {k: v for k, v in doc["error"].items() if k not in ("kind", "message", "status")}
        if kind == "no_candidate":
            # The command line's message points at the ranking it printed; the exception
            # carries the selection.
            assert e.value.selection.ranking == doc["ranking"]
            assert e.value.selection.plan is None
        else:
            assert str(e.value) == doc["error"]["message"], name
            assert e.value.details == details, name
        seen.add(kind)
    assert seen == {"input", "infeasible", "budget", "blocked", "no_candidate"}


def test_an_output_that_cannot_be_written_is_an_output_error(planner, tmp_path):
    plan = planner.plan(ROOT / "scenarios" / "parked_car.toml")
    missing = tmp_path / "no" / "such" / "dir" / "plan.csv"
    with pytest.raises(primo.OutputError, match="cannot write") as e:
        plan.write(missing)
    assert e.value.details == {"path": str(missing)}
    assert not missing.parent.exists()
    with pytest.raises(primo.InputError, match="extension"):
        plan.write(tmp_path / "plan.txt")
    plan.write(tmp_path / "plan.json")
    written = json.loads((tmp_path / "plan.json").read_text())
    assert written["samples"]["x"] == plan.x.tolist()


def test_bad_requests_name_what_is_wrong(planner):
    with pytest.raises(primo.InputError, match="TOML text or a dict, not int"):
        planner.plan(42)
    with pytest.raises(primo.InputError, match="None is no TOML value"):
        planner.plan({"dt": None})
    with pytest.raises(primo.InputError, match="no NaN"):
        planner.plan({"dt": float("nan")})
    with pytest.raises(primo.InputError, match="start"):
        planner.plan({"dt": 0.1})
    with pytest.raises(primo.InputError, match="replan"):
        primo.Drive(planner, ROOT / "scenarios" / "parked_car.toml", replan="sometimes")
    assert not math.isnan(planner.plan(ROOT / "scenarios" / "parked_car.toml").x[-1])
