//! Benchmark of issue 3: planning a three-primitive scenario (151 output samples) with the
//! proposed joining and no optimisation, from a parsed scenario and a loaded library.

use criterion::{criterion_group, criterion_main, Criterion};
use primo::model::library::Library;
use primo::plan::{self, JoinMode};
use primo::scenario::Scenario;
use std::hint::black_box;
use std::path::Path;

const SCENARIO: &str = r#"
dt = 0.1
[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 14.0

[[sequence]]
primitive = "lane_keep_high"
duration = 5.0
target = [70.0, 0.0]

[[sequence]]
primitive = "lane_change_left"
duration = 5.0
target = [140.0, 3.5]

[[sequence]]
primitive = "lane_keep_high"
duration = 5.0
target = [210.0, 3.5]

[limits]
accel = 4.0
"#;

fn benches(c: &mut Criterion) {
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    let sc = Scenario::from_toml("bench.toml", SCENARIO).unwrap();
    let p = plan::plan(&sc, &lib, JoinMode::Proposed).unwrap();
    assert_eq!(p.samples.len(), 151);
    c.bench_function("plan_3_primitives_151_samples_proposed", |b| {
        b.iter(|| plan::plan(black_box(&sc), &lib, JoinMode::Proposed).unwrap())
    });
    c.bench_function("plan_3_primitives_151_samples_simple", |b| {
        b.iter(|| plan::plan(black_box(&sc), &lib, JoinMode::Simple).unwrap())
    });

    // Issue 4: an optimised two-primitive plan, 101 samples, acceleration-norm limit (the
    // shipped high-speed Table 2 scenario: lane change then lane keeping, limit 1.5 m/s^2).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table2_high_speed.toml");
    let opt = Scenario::load(&path).unwrap();
    let (p, _) = plan::plan_optimised(&opt, &lib).unwrap();
    let r = p.optimiser.as_ref().unwrap();
    eprintln!(
        "optimised plan: {} samples, {} outer iterations, {} solves, {} cones, setup {:.3} ms, solve {:.3} ms",
        p.samples.len(),
        r.outer_iterations,
        r.solves,
        r.cones,
        r.setup_time * 1e3,
        r.solve_time * 1e3
    );
    c.bench_function("plan_2_primitives_101_samples_optimised", |b| {
        b.iter(|| plan::plan_optimised(black_box(&opt), &lib).unwrap())
    });

    // Issue 5: the collision check of a 101-sample plan against 50 moving cars (in the lanes
    // beside and behind, never touching), and an optimised plan among 20 obstacles.
    let mut traffic = opt.clone();
    traffic.limits = Some(primo::scenario::Limits::accel(3.0));
    for k in 0..50 {
        let lane = [-3.5, 7.0, 10.5, -7.0][k % 4];
        let x0 = -60.0 + 9.0 * k as f64;
        let v = 8.0 + (k % 7) as f64;
        traffic.obstacles.push(
            primo::scenario::Obstacle::oriented_box(format!("car{k}"), [0.0, 0.0], [4.5, 1.8], 0.0)
                .with_trajectory(vec![[0.0, x0, lane, 0.0], [12.0, x0 + 12.0 * v, lane, 0.0]])
                .with_hold(true),
        );
    }
    let world = primo::plan::collision::World::new(&traffic).unwrap();
    let poses = p.poses();
    assert!(world.contacts(&poses).is_empty());
    c.bench_function("collision_check_101_samples_50_moving", |b| {
        b.iter(|| world.first_contact(black_box(&poses)))
    });
    let mut twenty = traffic.clone();
    twenty.obstacles.truncate(20);
    let (p20, _) = plan::plan_optimised(&twenty, &lib).unwrap();
    assert!(p20.collision.is_none());
    c.bench_function("plan_optimised_20_obstacles", |b| {
        b.iter(|| plan::plan_optimised(black_box(&twenty), &lib).unwrap())
    });
}

criterion_group!(group, benches);
criterion_main!(group);
