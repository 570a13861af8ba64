//! Benchmark of issue 6: an NGSIM replay among 72 recorded vehicles, imported from the data
//! files and planned with the optimiser at the human's limit (in process: what `primo import
//! ngsim` and `primo plan` do, without process start and file writes), and the CommonRoad
//! import of a shipped file.

use criterion::{criterion_group, criterion_main, Criterion};
use primo::import::{commonroad, ngsim::Data};
use primo::model::library::Library;
use primo::plan;
use primo::scenario::Scenario;
use std::hint::black_box;
use std::path::Path;

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = Library::load(&root.join("library")).unwrap();
    let data = root.join("data/ngsim");
    let (name, segment) = ("USA_Lanker-2_13_T-1", "lane_change_029");
    let sc = Data::load_scenario(&data, name)
        .unwrap()
        .replay(name, segment)
        .unwrap();
    let vehicles = sc
        .obstacles
        .iter()
        .filter(|o| !o.trajectory().is_empty())
        .count();
    eprintln!(
        "{segment}: {vehicles} moving obstacles, {} in all",
        sc.obstacles.len()
    );
    c.bench_function("ngsim_import_72_vehicles", |b| {
        b.iter(|| {
            Data::load_scenario(black_box(&data), name)
                .unwrap()
                .replay(name, segment)
                .unwrap()
        })
    });
    c.bench_function("ngsim_replay_toml_round_trip", |b| {
        b.iter(|| Scenario::from_toml("replay.toml", &black_box(&sc).to_toml()).unwrap())
    });
    c.bench_function("ngsim_replay_plan_optimised_72_vehicles", |b| {
        b.iter(|| plan::plan_optimised(black_box(&sc), &lib).unwrap())
    });
    let file = root.join("data/commonroad/USA_Peach-4_8_T-1.xml.gz");
    c.bench_function("commonroad_import_peach", |b| {
        b.iter(|| commonroad::import(black_box(&file), None, None, &lib).unwrap())
    });
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(group);
