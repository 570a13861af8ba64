//! A plan as a CommonRoad solution file (what commonroad-io's `CommonRoadSolutionReader` and
//! the benchmark's evaluation read): the point-mass model's states of the ego vehicle.

use crate::plan::Plan;
use crate::scenario::{Scenario, SourceKind};
use std::fmt;

/// The vehicle model, vehicle type and cost function in the solution's benchmark id
/// (`PM2:JB1:...`): the point-mass model (PM) of vehicle 2 (the BMW 320i), and the cost function
/// JB1, one of the three (JB1, WX1, MW1) that commonroad-io accepts for the point-mass model;
/// JB1 weighs acceleration and jerk, which is what primo's plans are shaped by.
pub const SOLUTION_VEHICLE_COST: &str = "PM2:JB1";

/// The speed a standing sample (at most [`crate::plan::join::STANDING`], where the plan
/// keeps its heading) is written with, m/s, along the plan's heading (the direction of travel
/// carried over the standstill, which primo's collision check turns the footprint to): a
/// point-mass state has no orientation, and CommonRoad reads it as `atan2(vy, vx)`, which for
/// a velocity of zero or of a millimetre per second is 0 or any angle, turning the vehicle's
/// footprint on the spot in its collision checks and its start check. No position changes.
pub const STANDING_SPEED: f64 = 1e-9;

/// Why a plan cannot be written as a CommonRoad solution (the message says what to change).
#[derive(Clone, Debug, PartialEq)]
pub struct SolutionError(pub String);

impl fmt::Display for SolutionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SolutionError {}

/// The plan as a CommonRoad solution (point-mass model states: position, velocity, time step;
/// a standing sample's velocity [`STANDING_SPEED`] along its heading),
/// for the scenario it was planned from, which must have been imported from CommonRoad with
/// the file's time step as its `dt`. `computation_time` is in seconds.
pub fn solution(
    sc: &Scenario,
    plan: &Plan,
    computation_time: f64,
) -> Result<String, SolutionError> {
    let src = sc
        .source
        .as_ref()
        .filter(|s| s.kind == SourceKind::Commonroad)
        .ok_or_else(|| {
            SolutionError(
                "--commonroad-solution: the scenario was not imported from CommonRoad (`primo import commonroad`), so it names no benchmark and planning problem".into(),
            )
        })?;
    let (Some(pp), Some(step), Some(t0), Some(version)) = (
        src.planning_problem,
        src.time_step,
        src.initial_time_step,
        src.version.as_deref(),
    ) else {
        return Err(SolutionError(
            "--commonroad-solution: the scenario's [source] lacks planning_problem, time_step, initial_time_step or version".into(),
        ));
    };
    if (plan.dt - step).abs() > 1e-9 * step {
        return Err(SolutionError(format!(
            "--commonroad-solution: the plan's output interval {} s is not the file's time step {step} s; set dt = {step}",
            plan.dt
        )));
    }
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
    out.push_str(&format!(
        "<CommonRoadSolution benchmark_id=\"{SOLUTION_VEHICLE_COST}:{}:{version}\" computation_time=\"{computation_time:.4}\">\n",
        xml_escape(&src.name)
    ));
    out.push_str(&format!("  <pmTrajectory planningProblem=\"{pp}\">\n"));
    for (k, s) in plan.samples.iter().enumerate() {
        let (vx, vy) = if s.vx.hypot(s.vy) <= crate::plan::join::STANDING {
            (
                STANDING_SPEED * s.heading.cos(),
                STANDING_SPEED * s.heading.sin(),
            )
        } else {
            (s.vx, s.vy)
        };
        out.push_str(&format!(
            "    <pmState>\n      <x>{:?}</x>\n      <y>{:?}</y>\n      <xVelocity>{:?}</xVelocity>\n      <yVelocity>{:?}</yVelocity>\n      <time>{}</time>\n    </pmState>\n",
            s.x,
            s.y,
            vx,
            vy,
            t0 + k as i64
        ));
    }
    out.push_str("  </pmTrajectory>\n</CommonRoadSolution>\n");
    Ok(out)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
