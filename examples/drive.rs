//! A planner embedded in a 10 Hz loop over an NGSIM replay: every cycle the vehicle reports
//! where it is (here it follows the plan perfectly), the other vehicles are predicted at
//! constant velocity from where they are now (3 s ahead), and `Drive::step` continues the
//! running plan from there (the running primitive keeps its phase; position, velocity and
//! acceleration are continuous at the step). At the end the executed trajectory is judged on
//! its own: the checker's limits from its positions and start state, the collision check
//! against the vehicles as they were recorded.
//! Run with `cargo run --release --example drive`.

use primo::eval::drive::{predicted, Prediction, PREDICTION_HORIZON};
use primo::model::library::Library;
use primo::plan::check;
use primo::plan::collision::World;
use primo::plan::drive::{Drive, State, Stepped};
use primo::plan::planner::Planner;
use primo::scenario::Scenario;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let planner = Planner::new(Library::load(Path::new("library"))?);
    let request = Scenario::load(Path::new("scenarios/ngsim/lane_change_008.toml"))?;
    let end: f64 = request.sequence.iter().map(|e| e.duration).sum();
    let mut drive = Drive::new(request.clone())?;
    let mut state = State {
        pos: request.start.position(),
        vel: request.start.velocity(),
        acc: [0.0; 2],
    };
    let mut executed = vec![];
    let (mut worst, mut optimised) = (0.0f64, 0);
    for cycle in 0.. {
        let t = cycle as f64 * 0.1;
        let world = predicted(
            &request.obstacles,
            t,
            Prediction::ConstantVelocity,
            PREDICTION_HORIZON,
        )?;
        let started = std::time::Instant::now();
        let step = drive.step(&planner, &state, t, &world)?;
        worst = worst.max(started.elapsed().as_secs_f64() * 1e3);
        optimised += usize::from(step.plan.optimiser.is_some());
        if step.how != Stepped::Planned {
            println!("t = {t:.1} s: {:?}", step.how);
        }
        let now = step.plan.samples[0];
        executed.push([now.t, now.x, now.y, now.heading]);
        if t >= end - 1e-9 {
            break;
        }
        // Perfect tracking: one output interval on along the plan.
        state = State::of(&step.plan.samples[1]);
    }
    let points: Vec<[f64; 2]> = executed.iter().map(|p| [p[1], p[2]]).collect();
    let limits = request.limits.expect("a replay has limits");
    let verdict = check::compliance(
        &points,
        request.dt,
        request.start.velocity(),
        request.start.heading,
        &limits,
    );
    let contact = World::new(&request)?.first_contact(&executed);
    println!(
        "{} cycles ({optimised} optimised), slowest {worst:.2} ms; executed: compliant {}, collision-free {}",
        executed.len(),
        verdict.compliant,
        contact.is_none()
    );
    Ok(())
}
