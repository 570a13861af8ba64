//! Shared helpers of the integration tests: golden-vector loading and comparisons, a small
//! deterministic generator, the sequences the joining tests combine.
#![allow(dead_code)]

use primo::model::library::{Learning, Nominal, PrimitiveType, Shape, FORMAT};
use primo::model::primitive::Model;
use serde_json::Value;

/// Loads a golden file from tests/golden.
pub fn golden(name: &str) -> Value {
    let path = format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

pub fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

pub fn vecf(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

pub fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

pub fn pair(v: &Value) -> [f64; 2] {
    let x = vecf(v);
    [x[0], x[1]]
}

/// Asserts `|a - b| <= abs` elementwise.
pub fn close(what: &str, a: &[f64], b: &[f64], abs: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let mut worst = (0.0_f64, 0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let d = (x - y).abs();
        if d.is_nan() || d > worst.0 {
            worst = (d, i);
        }
    }
    assert!(
        worst.0 <= abs,
        "{what}: |diff| {:.3e} at {} exceeds {abs:e} ({} vs {})",
        worst.0,
        worst.1,
        a[worst.1],
        b[worst.1]
    );
}

/// Asserts `|a - b| <= rel * max|b|` elementwise.
pub fn close_rel(what: &str, a: &[f64], b: &[f64], rel: f64) {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    close(what, a, b, rel * scale.max(f64::MIN_POSITIVE));
}

/// A primitive type from a golden `type` object.
pub fn golden_type(t: &Value) -> PrimitiveType {
    let r = &t["ranges"];
    PrimitiveType {
        format: FORMAT,
        id: t["name"].as_str().unwrap().into(),
        model: Model {
            alpha: f(&t["alpha"]),
            beta: f(&t["beta"]),
            alpha_z: f(&t["alpha_z"]),
            alpha_w: f(&t["alpha_w"]),
            gate_delay: f(&t["m"]),
            samples: t["C"].as_u64().unwrap() as usize,
            centres: vecf(&t["mu"]),
            widths: vecf(&t["p"]),
        },
        learning: Learning {
            demos: "golden".into(),
            j: t["J"].as_u64().unwrap() as usize,
            ridge: 1e-6,
            preparation: Default::default(),
            segments: vec![],
            rejected: vec![],
        },
        shape: Shape {
            singular_values_x: vec![],
            singular_values_y: vec![],
            w_x: mat(&t["w_x"]),
            w_y: mat(&t["w_y"]),
            s_x: vec![],
            s_y: vec![],
            s_mean_x: vecf(&t["s_mean_x"]),
            s_mean_y: vecf(&t["s_mean_y"]),
            s_cov_x: mat(&t["s_cov_x"]),
            s_cov_y: mat(&t["s_cov_y"]),
        },
        nominal: Nominal {
            duration: f(&t["T_mean"]),
            duration_range: pair(&r["T"]),
            v0: pair(&t["v0_mean"]),
            v0_x_range: pair(&r["v0_x"]),
            v0_y_range: pair(&r["v0_y"]),
            speed0_range: pair(&r["speed0"]),
            goal: pair(&t["g_mean"]),
            goal_x_range: pair(&r["g_x"]),
            goal_y_range: pair(&r["g_y"]),
        },
    }
}

/// A small deterministic generator (xorshift), so the tests need no crate.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform on [0, 1).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform on [-a, a).
    pub fn sym(&mut self, a: f64) -> f64 {
        a * (2.0 * self.next() - 1.0)
    }
}

/// Three sequences of the shipped types (type, duration, target from the start): a lane
/// change then lane keeping, a turn then lane keeping, lane keeping, a lane change and lane
/// keeping.
pub const SEQUENCES: [&[(&str, f64, [f64; 2])]; 3] = [
    &[
        ("lane_change_left", 4.0, [60.0, 3.5]),
        ("lane_keep_high", 5.0, [130.0, 3.6]),
    ],
    &[
        ("turn_left", 5.4, [27.0, 18.5]),
        ("lane_keep_low", 6.0, [42.0, 59.0]),
    ],
    &[
        ("lane_keep_high", 3.0, [40.0, 0.0]),
        ("lane_change_right", 4.5, [100.0, -3.5]),
        ("lane_keep_high", 4.0, [160.0, -3.4]),
    ],
];
