//! Benchmarks of issue 7: the embedded planner. A cold plan (no kept basis) against a re-plan
//! from the next sample of the previous plan, without and with 20 moving obstacles; and the
//! selection of the best of 100 candidate two-primitive sequences (every one optimised), cold
//! (bases integrated) and warm (bases kept from the previous cycle, the start moved), without
//! and with 20 obstacles; a closed loop's step ([`primo::plan::drive::Drive::step`]) with
//! perfect tracking and from a disturbed state.

use criterion::{criterion_group, criterion_main, Criterion};
use primo::model::library::Library;
use primo::plan::drive::{Drive, State};
use primo::plan::planner::Planner;
use primo::scenario::{Candidate, Limits, Obstacle, Scenario, Select, StartState};
use std::hint::black_box;
use std::path::Path;

/// 20 cars in the lanes beside (never in the ego's lanes 0 and 3.5 m), as in
/// benches/planning.rs.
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

fn next_start(p: &primo::plan::Plan) -> StartState {
    let s = p.samples[1];
    StartState::new([s.x, s.y], s.heading, s.speed)
}

/// 100 candidates: lane change then lane keeping and lane keeping then lane change, 10 x 5
/// durations each.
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

fn benches(c: &mut Criterion) {
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    let planner = Planner::new(lib);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table2_high_speed.toml");
    let base = Scenario::load(&path).unwrap();
    for n_obs in [0, 20] {
        let mut req = base.clone();
        if n_obs > 0 {
            req.limits = Some(Limits::accel(3.0));
            traffic(&mut req, n_obs);
        }
        let p = planner.plan(&req).unwrap();
        let moved = next_start(&p);
        let q = planner.replan(&p, moved).unwrap();
        let (rp, rq) = (p.optimiser.as_ref().unwrap(), q.optimiser.as_ref().unwrap());
        eprintln!(
            "{n_obs} obstacles: cold {} outer / {} solves, replan {} outer / {} solves",
            rp.outer_iterations, rp.solves, rq.outer_iterations, rq.solves
        );
        c.bench_function(&format!("planner_cold_plan_{n_obs}_obstacles"), |b| {
            b.iter(|| {
                planner.clear();
                planner.plan(black_box(&req)).unwrap()
            })
        });
        c.bench_function(&format!("planner_replan_{n_obs}_obstacles"), |b| {
            b.iter(|| planner.replan(black_box(&p), moved).unwrap())
        });
        // A closed loop's step at 1 s: the running plan continued (perfect tracking: no
        // solve), and from a disturbed state (optimised again from the running iterate).
        let mut drive = Drive::new(req.clone()).unwrap();
        let start = State {
            pos: req.start.position(),
            vel: req.start.velocity(),
            acc: [0.0; 2],
        };
        let running = drive
            .step(&planner, &start, 0.0, &req.obstacles)
            .unwrap()
            .plan;
        let on = State::of(&running.samples[10]);
        let mut off = on;
        off.pos[1] += 0.05;
        for (name, state) in [("tracked", on), ("disturbed", off)] {
            c.bench_function(&format!("drive_step_{name}_{n_obs}_obstacles"), |b| {
                b.iter(|| {
                    let mut d = drive.clone();
                    d.step(&planner, black_box(&state), 1.0, &req.obstacles)
                        .unwrap()
                })
            });
        }
        drive.step(&planner, &on, 1.0, &req.obstacles).unwrap();
    }
    let mut group = c.benchmark_group("select");
    group.sample_size(20);
    for n_obs in [0, 20] {
        let mut req = selection(14.0);
        traffic(&mut req, n_obs);
        let sel = planner.select(&req).unwrap();
        let ok = sel.ranking.iter().filter(|r| r.cost().is_some()).count();
        eprintln!(
            "select, {n_obs} obstacles: {} candidates, {ok} compliant and collision-free, threads {}",
            sel.ranking.len(),
            rayon::current_num_threads()
        );
        assert_eq!(sel.ranking.len(), 100);
        group.bench_function(format!("select_100_cold_{n_obs}_obstacles"), |b| {
            b.iter(|| {
                planner.clear();
                planner.select(black_box(&req)).unwrap()
            })
        });
        let mut other = req.clone();
        other.start.x = 1.4;
        let mut flip = false;
        group.bench_function(format!("select_100_warm_{n_obs}_obstacles"), |b| {
            b.iter(|| {
                flip = !flip;
                planner
                    .select(black_box(if flip { &req } else { &other }))
                    .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
