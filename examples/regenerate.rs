//! Load the shipped library once, regenerate a lane change for a new goal and duration, and
//! read its samples. Run with `cargo run --example regenerate`.

use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::model::regen::{self, Request};
use std::path::Path;

fn main() -> Result<(), primo::Error> {
    let lib = Library::load(Path::new("library"))?;
    let ty = lib.get("lane_change_left")?;
    println!(
        "{}: learned from {} demonstrations, J = {}, mean duration {:.2} s",
        ty.id,
        ty.q(),
        ty.j(),
        ty.nominal.duration
    );
    // A 5 s lane change 3.5 m to the left, 80 m ahead, starting at 16 m/s.
    let req = Request {
        duration: 5.0,
        goal: [80.0, 3.5],
        v0: [16.0, 0.0],
        ..Request::nominal(ty)
    };
    let times = regen::sample_times(req.duration, 0.5);
    let tr = regen::regenerate(ty, &req, &times, &Integrator::default())?;
    println!("   t (s)     x (m)     y (m)   vx (m/s)  vy (m/s)");
    for i in 0..tr.t.len() {
        println!(
            "{:8.2} {:9.3} {:9.3} {:9.3} {:9.3}",
            tr.t[i], tr.p[0][i], tr.p[1][i], tr.v[0][i], tr.v[1][i]
        );
    }
    Ok(())
}
