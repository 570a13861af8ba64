//! Embedding primo in a motion planner: load the library once, build a planner, plan a request
//! made in code, and read the samples, figures and compliance verdict.
//! Run with `cargo run --release --example embed`.

use primo::model::library::Library;
use primo::plan::planner::Planner;
use primo::scenario::{Limits, Scenario, SequenceEntry, StartState};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Once, at start-up.
    let planner = Planner::new(Library::load(Path::new("library"))?);
    // Every cycle: a request (the same types a scenario file deserialises into).
    let mut request = Scenario::new(
        StartState::new([0.0, 0.0], 0.0, 14.0),
        vec![
            SequenceEntry::new("lane_change_left", 4.0, [58.0, 3.5]),
            SequenceEntry::new("lane_keep_high", 4.0, [114.0, 3.5]),
        ],
    );
    request.limits = Some(Limits::accel(2.0).with_lat(1.5));
    let plan = planner.plan(&request)?;
    let verdict = plan.compliance.as_ref().map(|c| c.compliant);
    println!(
        "{} samples every {} s; compliant: {verdict:?}; a_max {:.2} m/s^2; target deviations {:?} m",
        plan.samples.len(),
        plan.dt,
        plan.metrics.a_max,
        plan.metrics.delta_d
    );
    println!("t\tx\ty\theading\tspeed\ta_lat");
    for s in plan.samples.iter().step_by(10) {
        println!(
            "{:.1}\t{:.2}\t{:.2}\t{:.3}\t{:.2}\t{:.2}",
            s.t, s.x, s.y, s.heading, s.speed, s.a_lat
        );
    }
    // A bad request is a typed error naming the field, never a panic.
    request.start.speed = f64::NAN;
    if let Err(e) = planner.plan(&request) {
        println!("bad request: {e}");
    }
    Ok(())
}
