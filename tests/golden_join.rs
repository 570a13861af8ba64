//! Joining (SPEC.md §3) against the golden vectors of an independent implementation
//! (tests/golden/join.json): simple joining, proposed joining with both kernel widths, the
//! angle iteration and the Table 2 metrics; and the issue-3 properties of joined plans.

mod common;
use common::*;
use primo::model::dynamics::Integrator;
use primo::model::library::PrimitiveType;
use primo::plan::check;
use primo::plan::join::{self, Aim, Entry, JoinSettings, KernelWidth, Start};
use serde_json::Value;
use std::collections::BTreeMap;

fn types(g: &Value) -> BTreeMap<String, PrimitiveType> {
    g["types"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), golden_type(v)))
        .collect()
}

fn entries<'a>(case: &Value, tys: &'a BTreeMap<String, PrimitiveType>) -> Vec<Entry<'a>> {
    let i = &case["inputs"];
    let names = i["types"].as_array().unwrap();
    let durations = vecf(&i["T"]);
    let goals = i["goals"].as_array().unwrap();
    names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let ty = &tys[n.as_str().unwrap()];
            let (s_x, s_y) = if i["s"].is_string() {
                (ty.shape.s_mean_x.clone(), ty.shape.s_mean_y.clone())
            } else {
                (vecf(&i["s"][k]["x"]), vecf(&i["s"][k]["y"]))
            };
            Entry {
                ty,
                duration: durations[k],
                goal: pair(&goals[k]),
                s_x,
                s_y,
            }
        })
        .collect()
}

fn start(case: &Value) -> Start {
    let i = &case["inputs"];
    Start {
        pos: pair(&i["start_pos"]),
        vel: pair(&i["start_vel"]),
        heading: f(&i["start_heading"]),
    }
}

fn check_metrics(what: &str, m: &check::Metrics, want: &Value) {
    for (got, key) in [
        (m.a_max, "a_max"),
        (m.a_lon_max, "a_lon_max"),
        (m.a_lat_max, "a_lat_max"),
        (m.a_max_join, "a_max_join"),
        (m.a_lon_max_join, "a_lon_max_join"),
        (m.a_lat_max_join, "a_lat_max_join"),
    ] {
        assert!(
            (got - f(&want[key])).abs() <= 1e-4,
            "{what} {key}: {got} vs {}",
            want[key]
        );
    }
    assert!(
        (m.a_max_t - f(&want["a_max_t"])).abs() < 1e-9,
        "{what} a_max_t"
    );
    close(
        &format!("{what} a_max_per_join"),
        &m.a_max_per_join,
        &vecf(&want["a_max_per_join"]),
        1e-4,
    );
    close(
        &format!("{what} delta_d"),
        &m.delta_d,
        &vecf(&want["delta_d"]),
        1e-6,
    );
}

#[test]
fn simple_joining_of_the_table2_protocol() {
    let g = golden("join.json");
    let tys = types(&g);
    let case = &g["cases"][0];
    let es = entries(case, &tys);
    let st = start(case);
    // The protocol's chain: each type's mean goal in its local frame.
    let aims: Vec<Aim> = es.iter().map(|e| Aim::Local(e.ty.nominal.goal)).collect();
    let first_v = Some(st.vel);
    let out = join::simple(&st, &es, &aims, first_v, 0.1, &Integrator::default()).unwrap();
    let want = &case["simple"];
    close("t", &out.t, &vecf(&want["t"]), 1e-12);
    for (axis, key) in ["x", "y"].iter().enumerate() {
        close("simple p", &out.p[axis], &vecf(&want["p"][key]), 1e-6);
        close("simple v", &out.v[axis], &vecf(&want["v"][key]), 1e-6);
    }
    close("simple deltas", &out.deltas, &vecf(&want["deltas"]), 1e-6);
    let joins: Vec<f64> = out.t0[1..].to_vec();
    let targets: Vec<[f64; 2]> = es.iter().map(|e| e.goal).collect();
    let m = check::metrics(&out.points(), 0.1, st.vel, &joins, &targets);
    check_metrics("simple", &m, &want["metrics"]);
}

#[test]
fn proposed_joining_both_widths_both_cases() {
    let g = golden("join.json");
    let tys = types(&g);
    let integ = Integrator::default();
    for case in g["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let es = entries(case, &tys);
        let st = start(case);
        // The iteration starts from the simple joining aimed at the targets, every primitive
        // with its type's mean initial velocity.
        let aims = vec![Aim::Target; es.len()];
        let init = join::simple(&st, &es, &aims, None, 0.1, &integ).unwrap();
        for want in case["proposed"].as_array().unwrap() {
            let width = match want["width"].as_str().unwrap() {
                "squared" => KernelWidth::Squared,
                _ => KernelWidth::Paper,
            };
            let what = format!("{name} {width:?}");
            let settings = JoinSettings {
                width,
                ..Default::default()
            };
            let out = join::join(&st, &es, &init.deltas, 0.1, &settings, &integ).unwrap();
            assert_eq!(
                out.iterations as u64,
                want["iterations"].as_u64().unwrap(),
                "{what} iterations: {:?}",
                out.max_change
            );
            close(
                &format!("{what} deltas"),
                &out.deltas,
                &vecf(&want["deltas"]),
                1e-8,
            );
            for (axis, key) in ["x", "y"].iter().enumerate() {
                close(
                    &format!("{what} p"),
                    &out.p[axis],
                    &vecf(&want["p"][key]),
                    1e-6,
                );
                close(
                    &format!("{what} v"),
                    &out.v[axis],
                    &vecf(&want["v"][key]),
                    1e-6,
                );
            }
            for (gen, hist) in want["delta_history"].as_array().unwrap().iter().enumerate() {
                close(
                    &format!("{what} history {gen}"),
                    &out.delta_history[gen],
                    &vecf(hist),
                    1e-8,
                );
            }
            let joins: Vec<f64> = out.t0[1..].to_vec();
            let targets: Vec<[f64; 2]> = es.iter().map(|e| e.goal).collect();
            let m = check::metrics(&out.points(), 0.1, st.vel, &joins, &targets);
            check_metrics(&what, &m, &want["metrics"]);
        }
    }
}
