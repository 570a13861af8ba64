//! Benchmark of issue 3: planning a three-primitive scenario (151 output samples) with the
//! proposed joining and no optimisation, from a parsed scenario and a loaded library.

use criterion::{criterion_group, criterion_main, Criterion};
use primo::library::Library;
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
}

criterion_group!(group, benches);
criterion_main!(group);
