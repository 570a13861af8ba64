//! Learning recovers what generated its demonstrations; the library round-trips through TOML
//! bit for bit; the shipped library meets the Table 1 targets of issue 2.

use primo::eval::representation as eval;
use primo::learn::demo::Prepared;
use primo::learn::{self, JChoice, LearnSettings};
use primo::model::dynamics::Integrator;
use primo::model::library::{Library, PrimitiveType};
use primo::model::primitive::Model;
use primo::model::regen::{self, Request};
use std::path::Path;

fn shipped() -> Library {
    Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap()
}

#[test]
fn demonstrations_made_by_the_model_are_recovered() {
    // A generating type: J = 2 smooth weight rows, random-looking but fixed.
    let model = Model::default();
    let n = model.kernels();
    let w = |a: f64, b: f64| -> Vec<f64> {
        (0..n)
            .map(|i| 40.0 * (a * i as f64).sin() + b * i as f64)
            .collect()
    };
    let mut gen = shipped().get("lane_change_left").unwrap().clone();
    gen.model = model.clone();
    gen.learning.j = 2;
    gen.shape.w_x = vec![w(0.3, 2.0), w(0.7, -1.0)];
    gen.shape.w_y = vec![w(0.5, 0.5), w(1.1, 0.2)];
    gen.shape.s_mean_x = vec![0.0; 2];
    gen.shape.s_mean_y = vec![0.0; 2];
    gen.shape.s_cov_x = vec![vec![0.0; 2]; 2];
    gen.shape.s_cov_y = vec![vec![0.0; 2]; 2];
    gen.shape.s_x = vec![];
    gen.shape.s_y = vec![];
    gen.learning.segments = vec![];
    // Four demonstrations with their own s, durations, goals and initial velocities.
    let cases = [
        (5.0, [80.0, 3.5], [16.0, 0.1], [0.5, 0.2], [0.4, -0.3]),
        (6.2, [95.0, 3.2], [15.0, 0.0], [0.45, -0.1], [0.5, 0.2]),
        (4.4, [60.0, 3.8], [13.5, -0.2], [0.55, 0.3], [0.35, 0.1]),
        (5.6, [88.0, 3.4], [15.5, 0.05], [0.5, 0.0], [0.42, -0.05]),
    ];
    let integ = Integrator::default();
    let mut prepared = vec![];
    for (q, (dur, goal, v0, sx, sy)) in cases.iter().enumerate() {
        let req = Request {
            duration: *dur,
            start: [0.0, 0.0],
            goal: *goal,
            v0: *v0,
            s_x: sx.to_vec(),
            s_y: sy.to_vec(),
        };
        let t: Vec<f64> = (0..100).map(|c| c as f64 * dur / 100.0).collect();
        let tr = regen::regenerate(&gen, &req, &t, &integ).unwrap();
        // The exact states and accelerations: the demonstrated forcing is the true one.
        prepared.push(Prepared {
            id: format!("gen{q}"),
            course: 0.0,
            course_index: 0,
            duration: *dur,
            goal: *goal,
            t,
            p: tr.p.clone(),
            v: tr.v.clone(),
            ps: tr.p.clone(),
            vs: tr.v.clone(),
            a: tr.a.clone(),
        });
    }
    let settings = LearnSettings {
        model,
        j: JChoice::Given(2),
        ridge: 0.0,
        preparation: Default::default(),
    };
    let learned = learn::learn_prepared("gen", prepared.clone(), vec![], "-", &settings).unwrap();
    let ty = &learned.ty;
    // Rank 2: the third singular value vanishes against the first.
    assert!(ty.shape.singular_values_x[2] < 1e-9 * ty.shape.singular_values_x[0]);
    let acc = eval::accuracy(ty, &prepared, &eval::learned_s(ty), &integ).unwrap();
    assert!(acc.mean_d < 1e-6, "mean_d {:e}", acc.mean_d);
    let mut worst = 0.0_f64;
    for (q, d) in prepared.iter().enumerate() {
        let tr = eval::regenerate_demo(ty, d, &eval::learned_s(ty)[q], &integ).unwrap();
        for axis in 0..2 {
            for c in 0..100 {
                worst = worst.max((tr.p[axis][c] - d.p[axis][c]).abs());
            }
        }
    }
    assert!(worst < 1e-6, "largest regeneration error {worst:e} m");
}

#[test]
fn library_files_round_trip_bit_for_bit() {
    let lib = shipped();
    assert!(lib.types.len() >= 5);
    for (id, ty) in &lib.types {
        let text = ty.to_toml();
        let again = PrimitiveType::from_toml(id, &text).unwrap();
        assert_eq!(&again, ty, "{id}");
        // Text equality also tells -0.0 from 0.0: every f64 came back with its bits.
        assert_eq!(again.to_toml(), text, "{id}");
        let file = std::fs::read_to_string(lib.dir.join(format!("{id}.toml"))).unwrap();
        assert_eq!(
            file, text,
            "{id}: the shipped file is what the writer writes"
        );
        let bits = |t: &PrimitiveType| -> Vec<u64> {
            t.shape
                .w_x
                .iter()
                .chain(&t.shape.w_y)
                .chain(&t.shape.s_x)
                .flatten()
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&again), bits(ty));
    }
}

#[test]
fn shipped_types_meet_the_table1_targets() {
    let lib = shipped();
    let integ = Integrator::default();
    for id in [
        "lane_change_left",
        "lane_change_right",
        "turn_left",
        "turn_right",
        "lane_keep",
        "lane_keep_low",
        "lane_keep_high",
    ] {
        let ty = lib.get(id).unwrap();
        assert_eq!(ty.j(), 5, "{id}: shipped with J = 5");
        assert_eq!(ty.model.gate_delay, 2.0, "{id}: shipped with m = 2");
        let demos = primo::learn::demo::read_file(&ty.demos_path(&lib.dir)).unwrap();
        let rows = eval::table1(ty, &demos, &[1, 3, 5], &integ).unwrap();
        assert!(
            rows[2].mean_d <= 0.10,
            "{id}: mean_d {} at J = 5",
            rows[2].mean_d
        );
        assert!(
            rows[2].mean_v <= 0.30,
            "{id}: mean_v {} at J = 5",
            rows[2].mean_v
        );
        assert!(
            rows[0].mean_d > rows[1].mean_d && rows[1].mean_d > rows[2].mean_d,
            "{id}: {rows:?}"
        );
        // Relearning with the stored settings reproduces the shipped type (to round-off: a
        // refactoring may change the last bits; more means the library is stale, so relearn
        // it with the commands of library/README.md).
        let again = learn::learn(
            id,
            &demos,
            &ty.learning.demos,
            &learn::settings_of(ty, None),
        )
        .unwrap();
        assert_eq!(again.ty.learning, ty.learning, "{id}");
        let flat = |t: &PrimitiveType| -> Vec<f64> {
            let s = &t.shape;
            s.w_x
                .iter()
                .chain(&s.w_y)
                .chain(&s.s_x)
                .chain(&s.s_y)
                .flatten()
                .copied()
                .collect()
        };
        for (a, b) in flat(&again.ty).iter().zip(flat(ty)) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{id}: relearned {a} vs shipped {b}"
            );
        }
        // And learning is deterministic: twice the same input, the same bits.
        let twice = learn::learn(
            id,
            &demos,
            &ty.learning.demos,
            &learn::settings_of(ty, None),
        )
        .unwrap();
        assert_eq!(twice.ty.to_toml(), again.ty.to_toml(), "{id}");
    }
}
