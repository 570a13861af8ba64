//! Profiling harness for instruction counts: the workloads of benches/planner.rs with a
//! sequential planner (`Settings::parallel = false`), N times in `measured` after one warm-up.
//! MODE is `cold0`, `replan0`, `cold20`, `replan20`, `selectwarm0`, `selectcold0`,
//! `selectwarm20` or `selectcold20` (the number: obstacles). With `SHOW` set it prints the
//! first plan's figures and the selection's ranking to stderr.
//!
//! `cargo build --profile profiling --example prof_planner` (release code with line tables) and
//! `valgrind --tool=callgrind --toggle-collect='prof_planner::measured' target/profiling/examples/prof_planner MODE N`:
//! the collected count divided by N is one call's.
use primo::model::library::Library;
use primo::plan::planner::{Planner, Settings};
use primo::scenario::{Candidate, Limits, Obstacle, Scenario, Select, StartState};
use std::path::Path;

fn traffic(sc: &mut Scenario, n: usize) {
    for k in 0..n {
        let lane = [-3.5, 7.0, 10.5, -7.0][k % 4];
        let x0 = -60.0 + 9.0 * k as f64;
        let v = 8.0 + (k % 7) as f64;
        sc.obstacles.push(
            Obstacle::oriented_box(format!("car{k}"), [0.0, 0.0], [4.5, 1.8], 0.0)
                .with_trajectory(vec![[0.0, x0, lane, 0.0], [12.0, x0 + 12.0 * v, lane, 0.0]])
                .with_hold(true),
        );
    }
}

fn selection(speed: f64) -> Scenario {
    let mut sc = Scenario::new(StartState::new([0.0, 0.0], 0.0, speed), vec![]);
    sc.limits = Some(Limits::accel(3.0));
    let change: Vec<f64> = (0..10).map(|i| 3.0 + 0.3 * i as f64).collect();
    let keep: Vec<f64> = (0..5).map(|i| 3.0 + 0.5 * i as f64).collect();
    sc.select = Some(Select::new(
        3.5,
        vec![
            Candidate::new(
                vec!["lane_change_left".into(), "lane_keep_high".into()],
                vec![change.clone(), keep.clone()],
            ),
            Candidate::new(
                vec!["lane_keep_high".into(), "lane_change_left".into()],
                vec![keep, change],
            ),
        ],
    ));
    sc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args[1].as_str();
    let n: usize = args[2].parse().unwrap();
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    let planner = Planner::with_settings(
        lib,
        Settings {
            parallel: false,
            ..Settings::default()
        },
    );
    let base = Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table2_high_speed.toml"),
    )
    .unwrap();
    let mut req = base.clone();
    let n_obs: usize = if mode.ends_with("20") { 20 } else { 0 };
    if n_obs > 0 {
        req.limits = Some(Limits::accel(3.0));
        traffic(&mut req, n_obs);
    }
    let mut sreq = selection(14.0);
    traffic(&mut sreq, n_obs);
    let mut other = sreq.clone();
    other.start.x = 1.4;
    let p = planner.plan(&req).unwrap();
    if std::env::var("SHOW").is_ok() {
        eprintln!(
            "plan: delta_d {:?} a_max {} report {:?}",
            p.metrics.delta_d, p.metrics.a_max, p.optimiser
        );
    }
    let s = p.samples[1];
    let moved = StartState::new([s.x, s.y], s.heading, s.speed);
    let mut acc = 0.0;
    if mode.starts_with("select") {
        let sel = planner.select(&sreq).unwrap();
        let ok = sel.ranking.iter().filter(|r| r.cost().is_some()).count();
        eprintln!("ok {ok}, best {:?}", sel.ranking[0].cost());
        if std::env::var("SHOW").is_ok() {
            for r in &sel.ranking {
                let rep = r.plan().and_then(|p| p.optimiser.clone());
                eprintln!(
                    "{} {:?} {:?} {:?}",
                    r.index,
                    r.cost(),
                    r.rejected(),
                    rep.map(|o| (
                        o.outer_iterations,
                        o.solves,
                        o.cones,
                        o.collision_planes,
                        o.direct_solves
                    ))
                );
            }
        }
    }
    measured(&planner, mode, n, &req, &p, moved, &sreq, &other, &mut acc);
    println!("{acc}");
}

#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn measured(
    planner: &Planner,
    mode: &str,
    n: usize,
    req: &Scenario,
    p: &primo::plan::Plan,
    moved: StartState,
    sreq: &Scenario,
    other: &Scenario,
    acc: &mut f64,
) {
    for i in 0..n {
        match mode {
            m if m.starts_with("cold") => {
                planner.clear();
                *acc += planner.plan(req).unwrap().metrics.a_max;
            }
            m if m.starts_with("replan") => *acc += planner.replan(p, moved).unwrap().metrics.a_max,
            m if m.starts_with("selectcold") => {
                planner.clear();
                *acc += planner.select(sreq).unwrap().ranking.len() as f64;
            }
            m if m.starts_with("selectwarm") => {
                *acc += planner
                    .select(if i % 2 == 0 { other } else { sreq })
                    .unwrap()
                    .ranking
                    .len() as f64;
            }
            _ => panic!("mode"),
        }
    }
    println!("{acc}");
}
