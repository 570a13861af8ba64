//! Choose the best way into the left lane behind a slow truck: load the shipped selection
//! scenario (`sequence = "auto"` with candidate sequences and durations), plan every candidate
//! in parallel, and print the ranking with the reasons of the rejected ones.
//! Run with `cargo run --release --example select`.

use primo::model::library::Library;
use primo::plan::planner::{Outcome, Planner};
use primo::scenario::Scenario;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let planner = Planner::new(Library::load(Path::new("library"))?);
    let request = Scenario::load(Path::new("scenarios/select_lane_change.toml"))?;
    // The first call integrates every candidate's basis; a second one (the next cycle of a
    // planning loop) reuses them.
    for cycle in 0..2 {
        let t = std::time::Instant::now();
        let sel = planner.select(&request)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "cycle {cycle}: {} candidates in {ms:.1} ms",
            sel.ranking.len()
        );
        if cycle == 1 {
            for r in &sel.ranking {
                let seq: Vec<String> = r
                    .sequence
                    .iter()
                    .map(|c| format!("{} {:.1} s", c.primitive, c.duration))
                    .collect();
                match &r.outcome {
                    Outcome::Accepted { cost, .. } => {
                        println!("  cost {cost:.4}: {}", seq.join(" + "))
                    }
                    Outcome::Rejected { why, .. } | Outcome::Failed { why } => {
                        println!("  rejected: {} ({why})", seq.join(" + "))
                    }
                    _ => {}
                }
            }
            if let Some(p) = sel.best_plan() {
                println!(
                    "best: a_max {:.2} m/s^2, target deviations {:?} m",
                    p.metrics.a_max, p.metrics.delta_d
                );
            }
        }
    }
    Ok(())
}
