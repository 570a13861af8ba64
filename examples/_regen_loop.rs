use primo::dynamics::Integrator;
use primo::library::Library;
use primo::regen::{self, Request};
fn main() {
    let lib = Library::load(std::path::Path::new("library")).unwrap();
    let ty = lib.get("lane_change_left").unwrap();
    let req = Request::nominal(ty);
    let grid: Vec<f64> = (0..100).map(|k| k as f64 * req.duration / 100.0).collect();
    let integ = Integrator::default();
    let mut s = 0.0;
    for _ in 0..2000 {
        s += regen::regenerate(ty, &req, &grid, &integ).unwrap().p[0][99];
    }
    println!("{s}");
}
