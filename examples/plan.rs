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
        StartState {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
            speed: 14.0,
        },
        vec![
            SequenceEntry {
                primitive: "lane_change_left".into(),
                duration: 4.5,
                target: [63.0, 3.5],
                s: None,
            },
            SequenceEntry {
                primitive: "lane_keep_high".into(),
                duration: 3.0,
                target: [105.0, 3.5],
                s: None,
            },
        ],
    );
    request.vehicle = Vehicle {
        length: 4.6,
        width: 1.9,
        margin: 0.2,
    };
    request.limits = Some(Limits {
        accel: 2.0,
        lon: None,
        lat: Some(1.8),
        jerk: None,
    });
    request.obstacles.push(Obstacle::Box {
        id: "slow_truck".into(),
        center: [0.0, 0.0],
        size: [12.0, 2.5],
        heading: 0.0,
        trajectory: vec![[0.0, 30.0, 0.0, 0.0], [10.0, 110.0, 0.0, 0.0]],
        hold: true,
    });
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
