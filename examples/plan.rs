//! Plan a lane change among traffic from code, without a scenario file: build the request,
//! plan it with the optimiser (limits given), and read the samples and figures.
//! Run with `cargo run --release --example plan`.

use primo::model::library::Library;
use primo::plan::{self, COLUMNS};
use primo::scenario::{Limits, Obstacle, Scenario, SequenceEntry, StartState, Vehicle};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let lib = Library::load(Path::new("library"))?;
    let mut request = Scenario::new(
        StartState::new([0.0, 0.0], 0.0, 14.0),
        vec![
            SequenceEntry::new("lane_change_left", 4.5, [63.0, 3.5]),
            SequenceEntry::new("lane_keep_high", 3.0, [105.0, 3.5]),
        ],
    );
    request.vehicle = Vehicle::new(4.6, 1.9).with_margin(0.2);
    request.limits = Some(Limits::accel(2.0).with_lat(1.8));
    request.obstacles.push(
        Obstacle::oriented_box("slow_truck", [0.0, 0.0], [12.0, 2.5], 0.0)
            .with_trajectory(vec![[0.0, 30.0, 0.0, 0.0], [10.0, 110.0, 0.0, 0.0]])
            .with_hold(true),
    );
    let (p, unoptimised) = plan::plan_optimised(&request, &lib)?;
    println!(
        "unoptimised a_max {:.2} m/s^2, optimised {:.2} m/s^2 (limit 2.0), deviations {:?} m",
        unoptimised.metrics.a_max, p.metrics.a_max, p.metrics.delta_d
    );
    println!("collision-free: {}", p.collision.is_none());
    println!("{}", COLUMNS[..5].join("\t"));
    for s in p.samples.iter().step_by(10) {
        println!(
            "{:.1}\t{:.2}\t{:.2}\t{:.3}\t{:.2}",
            s.t, s.x, s.y, s.heading, s.speed
        );
    }
    Ok(())
}
