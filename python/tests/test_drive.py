"""The closed loop from Python: `primo.drive` is `primo drive`, and a loop of `Drive.step`
written here (perfect tracking, the recorded obstacles) drives as the crate's own loop."""

import numpy as np
import pytest

import primo
from conftest import ROOT

REPLAY = ROOT / "scenarios" / "ngsim" / "lane_change_008.toml"


def test_drive_is_the_command_lines_drive(cli, planner, tmp_path):
    out = tmp_path / "driven.csv"
    status, doc = cli("drive", REPLAY, "--library", ROOT / "library", "--prediction",
                      "recorded", "--out", out)
    assert status in (0, 1), doc
    run = primo.drive(planner, REPLAY, prediction="recorded")
    assert run.executed.to_csv() == out.read_text()
    assert run.ended == doc["drive"]["ended"]
    assert run.cycles == doc["drive"]["steps"]
    assert run.seams == doc["drive"]["seams"]
    assert run.deviation == doc["drive"]["deviation"]
    assert len(run.cycle_ms) == len(run.cycles)


def test_a_noisy_drive_is_the_command_lines(cli, planner, tmp_path):
    out = tmp_path / "noisy.csv"
    status, doc = cli("drive", REPLAY, "--library", ROOT / "library", "--noise-position",
                      "0.2", "--noise-speed", "0.3", "--seed", "7", "--out", out)
    assert status in (0, 1), doc
    run = primo.drive(planner, REPLAY, noise_position=0.2, noise_speed=0.3, seed=7)
    assert run.executed.to_csv() == out.read_text()
    calm = primo.drive(planner, REPLAY)
    assert calm.executed.to_csv() != run.executed.to_csv()
    with pytest.raises(primo.InputError, match="noise_speed"):
        primo.drive(planner, REPLAY, noise_speed=-1.0)


def test_the_prediction_horizon_is_the_command_lines(cli, planner, tmp_path):
    out = tmp_path / "short.csv"
    scenario = ROOT / "scenarios" / "ngsim" / "turn_027.toml"
    status, doc = cli("drive", scenario, "--library", ROOT / "library",
                      "--prediction-horizon", "1.5", "--out", out)
    assert status in (0, 1), doc
    assert doc["drive"]["prediction_horizon"] == 1.5
    run = primo.drive(planner, scenario, prediction_horizon=1.5)
    assert run.executed.to_csv() == out.read_text()
    assert run.cycles == doc["drive"]["steps"]
    default = primo.drive(planner, scenario)
    assert default.executed.to_csv() != run.executed.to_csv()
    for bad in (0.0, -1.0, float("nan"), 61.0):
        with pytest.raises(primo.InputError, match="prediction_horizon"):
            primo.drive(planner, scenario, prediction_horizon=bad)


def test_a_loop_of_steps_drives_as_the_crates_loop(planner):
    run = primo.drive(planner, REPLAY, prediction="recorded")
    executed = run.executed
    drive = primo.Drive(planner, REPLAY)
    request = primo.Request.load(REPLAY).to_dict()
    heading = request["start"]["heading"]
    speed = request["start"]["speed"]
    pos = (request["start"]["x"], request["start"]["y"])
    vel = (speed * np.cos(heading), speed * np.sin(heading))
    acc = (0.0, 0.0)
    per = 1  # 10 Hz at dt = 0.1 s: one output interval per cycle
    assert executed.dt == pytest.approx(0.1)
    cycles = len(run.cycles)
    assert cycles > 10
    for c in range(cycles):
        t = c * per * executed.dt
        step = drive.step(t, pos, vel, acc)
        assert step.how == run.cycles[c]["how"], c
        # The executed state at the cycle's start is the crate's loop's.
        assert (pos[0], pos[1]) == (executed.x[c], executed.y[c]), c
        assert (vel[0], vel[1]) == (executed.vx[c], executed.vy[c]), c
        plan = step.plan
        k = int(np.searchsorted(plan.t, t + per * executed.dt - 1e-9 * executed.dt))
        if k >= len(plan):
            break
        # Positions as tuples, velocities as lists, accelerations as numpy arrays: any pair.
        pos = (plan.x[k], plan.y[k])
        vel = [plan.vx[k], plan.vy[k]]
        acc = np.array([plan.ax[k], plan.ay[k]])


def test_a_step_of_bad_input_is_an_input_error(planner):
    drive = primo.Drive(planner, REPLAY)
    drive.step(0.0, (0.0, 0.0), (10.0, 0.0))
    with pytest.raises(primo.InputError, match="after the last step"):
        drive.step(0.0, (0.0, 0.0), (10.0, 0.0))
    with pytest.raises(primo.InputError, match="finite"):
        drive.step(0.1, (float("nan"), 0.0), (10.0, 0.0))
    with pytest.raises(primo.InputError, match="obstacles"):
        drive.step(0.1, (1.0, 0.0), (10.0, 0.0), obstacles=[{"shape": "triangle"}])


def test_a_step_sees_the_obstacles_it_is_given(planner):
    """A car parked on the path, given to the step, is avoided or braked for; the same step
    without it goes straight through where it stands."""
    request = ROOT / "scenarios" / "double_lane_change.toml"
    free = primo.Drive(planner, request).step(0.0, (0.0, 0.0), (15.0, 0.0))
    x_at = float(np.interp(3.0, free.plan.t, free.plan.x))
    y_at = float(np.interp(3.0, free.plan.t, free.plan.y))
    car = {"shape": "box", "id": "parked", "center": [x_at, y_at], "size": [4.5, 1.8]}
    step = primo.Drive(planner, request).step(0.0, (0.0, 0.0), (15.0, 0.0), obstacles=[car])
    assert free.plan.collision is None
    assert step.plan.collision is None, step.how
    near = np.hypot(step.plan.x - x_at, step.plan.y - y_at)
    assert near.min() > 1.8 / 2
