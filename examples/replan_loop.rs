//! A 10 Hz planning loop on the shipped overtaking scenario. Every cycle the vehicle moves one
//! output interval along the previous plan, the obstacles' predictions move 0.1 s on, and the
//! planner re-plans the sequence (same types, durations and targets) from there, starting from
//! the previous plan's iterate, angles and constraints. Prints each cycle's time and verdicts.
//!
//! These are one-shot re-plans: the primitives restart at every cycle (a re-plan is a new
//! sequence from the new start; the phase of the running primitive is not carried over), so the
//! loop runs for the first second of the manoeuvre, not through all of it. A closed loop that
//! continues the running plan (its phase carried, the acceleration continuous) is
//! `primo::plan::drive::Drive`: `examples/drive.rs`.
//! Run with `cargo run --release --example replan_loop`.

use primo::model::library::Library;
use primo::plan::planner::Planner;
use primo::scenario::{Scenario, StartState};
use std::path::Path;

/// The request one cycle later: the obstacles' clocks on by one output interval.
fn one_cycle_on(mut req: Scenario) -> Scenario {
    let dt = req.dt;
    for o in &mut req.obstacles {
        for pose in o.trajectory_mut().iter_mut() {
            pose[0] -= dt;
        }
    }
    req
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let planner = Planner::new(Library::load(Path::new("library"))?);
    let mut request = Scenario::load(Path::new("scenarios/overtaking.toml"))?;
    let t = std::time::Instant::now();
    let mut plan = planner.plan(&request)?;
    println!(
        "cold plan: {:.2} ms, {} samples",
        t.elapsed().as_secs_f64() * 1e3,
        plan.samples.len()
    );
    let (mut total, mut cycles) = (0.0, 0);
    for _ in 0..10 {
        let s = plan.samples[1];
        request = one_cycle_on(request);
        request.start = StartState::new([s.x, s.y], s.heading, s.speed);
        let t = std::time::Instant::now();
        plan = planner.replan_request(&plan, &request)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        total += ms;
        cycles += 1;
        let r = plan.optimiser.as_ref().expect("the scenario has limits");
        println!(
            "cycle {cycles:3}: {} primitives, start ({:6.1}, {:5.2}) m, {ms:5.2} ms, {} solves, compliant {}, collision-free {}, a_max {:.2} m/s^2",
            request.sequence.len(),
            s.x,
            s.y,
            r.solves,
            plan.compliance.as_ref().is_some_and(|c| c.compliant),
            plan.collision.is_none(),
            plan.metrics.a_max
        );
    }
    println!(
        "mean re-plan {:.2} ms over {cycles} cycles",
        total / cycles as f64
    );
    Ok(())
}
