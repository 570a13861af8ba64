//! Benchmarks of issue 2: learning one type from 25 demonstrations, regenerating one
//! 100-sample primitive.

use criterion::{criterion_group, criterion_main, Criterion};
use primo::learn;
use primo::learn::demo;
use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::model::regen::{self, Request};
use std::hint::black_box;
use std::path::Path;

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = Library::load(&root.join("library")).unwrap();

    // Learning: the shipped lane-keeping settings on its first 25 usable demonstrations.
    let ty = lib.get("lane_keep").unwrap();
    let all = demo::read_file(&ty.demos_path(&lib.dir)).unwrap();
    let usable: Vec<_> = all
        .into_iter()
        .filter(|d| demo::prepare(d, ty.model.samples, &ty.learning.preparation).is_ok())
        .take(25)
        .collect();
    assert_eq!(usable.len(), 25);
    let settings = learn::settings_of(ty, None);
    c.bench_function("learn_25_demos_smoothed", |b| {
        b.iter(|| learn::learn("lane_keep", black_box(&usable), "bench", &settings).unwrap())
    });
    let raw = learn::LearnSettings {
        preparation: demo::Preparation::default(),
        ..settings.clone()
    };
    c.bench_function("learn_25_demos_unsmoothed", |b| {
        b.iter(|| learn::learn("lane_keep", black_box(&usable), "bench", &raw).unwrap())
    });

    // Regeneration: the nominal lane change on its 100-sample grid, and every 0.1 s.
    let ty = lib.get("lane_change_left").unwrap();
    let req = Request::nominal(ty);
    let grid: Vec<f64> = (0..100).map(|k| k as f64 * req.duration / 100.0).collect();
    let integ = Integrator::default();
    c.bench_function("regen_100_samples", |b| {
        b.iter(|| regen::regenerate(ty, black_box(&req), &grid, &integ).unwrap())
    });
    let every = regen::sample_times(req.duration, 0.1);
    c.bench_function("regen_every_0.1s", |b| {
        b.iter(|| regen::regenerate(ty, black_box(&req), &every, &integ).unwrap())
    });
}

criterion_group!(group, benches);
criterion_main!(group);
