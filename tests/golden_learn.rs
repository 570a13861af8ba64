//! Learning, regeneration and fitted s (SPEC.md §1-2) against the golden vectors of an
//! independent implementation: learn_synthetic.json, regenerate.json, fit_s.json.

mod common;
use common::*;
use primo::eval::representation as eval;
use primo::learn::demo::{self, Demonstration};
use primo::learn::{self, JChoice, LearnSettings};
use primo::model::dynamics::Integrator;
use primo::model::primitive::Model;
use primo::model::regen::{self, Request};
use serde_json::Value;

fn demos(v: &Value) -> Vec<Demonstration> {
    v.as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(q, d)| Demonstration {
            id: format!("q{q}"),
            t: vecf(&d["t"]),
            x: vecf(&d["x"]),
            y: vecf(&d["y"]),
        })
        .collect()
}

fn settings(s: &Value, j: usize, m: f64) -> LearnSettings {
    LearnSettings {
        model: Model::new(
            f(&s["alpha"]),
            f(&s["alpha_z"]),
            f(&s["alpha_w"]),
            m,
            100,
            20,
        ),
        j: JChoice::Given(j),
        ridge: f(&s["ridge"]),
        preparation: Default::default(),
    }
}

#[test]
fn learn_synthetic_lane_changes() {
    let g = golden("learn_synthetic.json");
    let s = &g["settings"];
    let ds = demos(&g["inputs"]["demonstrations"]);
    let learned = learn::learn("lanechange", &ds, "golden", &settings(s, 3, 2.0)).unwrap();
    let ty = &learned.ty;
    assert!((ty.model.widths[0] - f(&s["p"])).abs() < 1e-9);
    for (q, want) in g["per_demonstration"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let d = &learned.prepared[q];
        assert_eq!(
            d.course_index as u64,
            want["course_index"].as_u64().unwrap()
        );
        assert!((d.course - f(&want["course"])).abs() <= 1e-11);
        assert!((d.duration - f(&want["T"])).abs() <= 1e-9);
        close("g", &d.goal, &pair(&want["g"]), 1e-9);
        close("v0", &d.v0(), &pair(&want["v0"]), 1e-9);
        close("t_grid", &d.t, &vecf(&want["t_grid"]), 1e-9);
        for (axis, key) in ["x", "y"].iter().enumerate() {
            close("p", &d.p[axis], &vecf(&want["p"][key]), 1e-9);
            close("v", &d.v[axis], &vecf(&want["v"][key]), 1e-9);
            close("a", &d.a[axis], &vecf(&want["a"][key]), 1e-6);
            let fd = learn::demonstrated_forcing(&ty.model, d, axis);
            close("f_dem", &fd, &vecf(&want["f_dem"][key]), 1e-6);
        }
    }
    let l = &g["learned"];
    let sh = &ty.shape;
    for (got, key) in [
        (&sh.singular_values_x, "singular_values_x"),
        (&sh.singular_values_y, "singular_values_y"),
    ] {
        let want = vecf(&l[key]);
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "{key}: {a} vs {b}");
        }
    }
    for (got, key) in [(&sh.s_x, "s_x"), (&sh.s_y, "s_y")] {
        for (a, b) in got.iter().zip(mat(&l[key])) {
            close(key, a, &b, 1e-7);
        }
    }
    for (got, key) in [(&sh.w_x, "w_x"), (&sh.w_y, "w_y")] {
        let want = mat(&l[key]);
        let scale = want.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (a, b) in got.iter().zip(&want) {
            close(key, a, b, 1e-7 * scale);
        }
    }
    close("s_mean_x", &sh.s_mean_x, &vecf(&l["s_mean_x"]), 1e-8);
    close("s_mean_y", &sh.s_mean_y, &vecf(&l["s_mean_y"]), 1e-8);
    for (got, key) in [(&sh.s_cov_x, "s_cov_x"), (&sh.s_cov_y, "s_cov_y")] {
        for (a, b) in got.iter().zip(mat(&l[key])) {
            close(key, a, &b, 1e-8);
        }
    }
    let nm = &ty.nominal;
    assert!((nm.duration - f(&l["T_mean"])).abs() < 1e-9);
    close("v0_mean", &nm.v0, &pair(&l["v0_mean"]), 1e-9);
    close("g_mean", &nm.goal, &pair(&l["g_mean"]), 1e-9);
    let r = &l["ranges"];
    close("T range", &nm.duration_range, &pair(&r["T"]), 1e-9);
    close("speed0 range", &nm.speed0_range, &pair(&r["speed0"]), 1e-9);
    close("g_y range", &nm.goal_y_range, &pair(&r["g_y"]), 1e-9);

    // Table 1 on the training set, for the learned type and relearned variants.
    let integ = Integrator::default();
    let t1 = &g["table1"]["learned_type"];
    let acc = eval::accuracy(ty, &learned.prepared, &eval::learned_s(ty), &integ).unwrap();
    assert!((acc.mean_d - f(&t1["mean_d"])).abs() <= 1e-6);
    assert!((acc.mean_v - f(&t1["mean_v"])).abs() <= 1e-6);
    close(
        "per_demo_d",
        &acc.per_demo_d,
        &vecf(&t1["per_demo_mean_d"]),
        1e-6,
    );
    for (q, d) in learned.prepared.iter().enumerate() {
        let tr = eval::regenerate_demo(ty, d, &eval::learned_s(ty)[q], &integ).unwrap();
        for (axis, key) in ["x", "y"].iter().enumerate() {
            close("p_gen", &tr.p[axis], &vecf(&t1["p_gen"][q][key]), 1e-6);
            close("v_gen", &tr.v[axis], &vecf(&t1["v_gen"][q][key]), 1e-6);
        }
    }
    for row in g["table1"]["rows"].as_array().unwrap() {
        let (j, m) = (row["J"].as_u64().unwrap() as usize, f(&row["m"]));
        let l = learn::learn("lanechange", &ds, "golden", &settings(s, j, m)).unwrap();
        let acc = eval::accuracy(&l.ty, &l.prepared, &eval::learned_s(&l.ty), &integ).unwrap();
        assert!(
            (acc.mean_d - f(&row["mean_d"])).abs() <= 1e-6,
            "J={j} m={m}: {} vs {}",
            acc.mean_d,
            row["mean_d"]
        );
        assert!(
            (acc.mean_v - f(&row["mean_v"])).abs() <= 1e-6,
            "J={j} m={m}"
        );
        close(
            "per_demo_v",
            &acc.per_demo_v,
            &vecf(&row["per_demo_mean_v"]),
            1e-6,
        );
    }
}

#[test]
fn regenerate_cases() {
    let g = golden("regenerate.json");
    let ty = golden_type(&g["type"]);
    ty.validate("golden").unwrap();
    let integ = Integrator::default();
    for case in g["cases"].as_array().unwrap() {
        let i = &case["inputs"];
        let req = Request {
            duration: f(&i["T"]),
            start: pair(&i["b"]),
            goal: pair(&i["g"]),
            v0: pair(&i["v0"]),
            s_x: vecf(&i["s_x"]),
            s_y: vecf(&i["s_y"]),
        };
        let t = vecf(&case["t"]);
        close(
            "sample times",
            &regen::sample_times(req.duration, 0.1),
            &t,
            1e-12,
        );
        let tr = regen::regenerate(&ty, &req, &t, &integ).unwrap();
        for (axis, key) in ["x", "y"].iter().enumerate() {
            close("p", &tr.p[axis], &vecf(&case["p"][key]), 1e-6);
            close("v", &tr.v[axis], &vecf(&case["v"][key]), 1e-6);
            let (w, s) = if axis == 0 {
                (&ty.shape.w_x, &req.s_x)
            } else {
                (&ty.shape.w_y, &req.s_y)
            };
            let fo: Vec<f64> = t
                .iter()
                .map(|&tt| primo::model::primitive::forcing(&ty.model, tt, req.duration, w, s))
                .collect();
            close_rel("forcing", &fo, &vecf(&case["forcing"][key]), 1e-12);
            let go: Vec<f64> = t
                .iter()
                .map(|&tt| {
                    primo::model::primitive::goal(tt, req.start[axis], req.goal[axis], req.duration)
                })
                .collect();
            close_rel("goal", &go, &vecf(&case["goal"][key]), 1e-12);
        }
    }
}

#[test]
fn fitted_s_of_unseen_demonstrations() {
    let g = golden("fit_s.json");
    let ty = golden_type(&g["type"]);
    let ds: Vec<Demonstration> = demos(&g["demonstrations"]);
    let integ = Integrator::default();
    let eval::Fitted {
        prepared,
        s,
        rejected,
    } = eval::fit_unseen(&ty, &ds).unwrap();
    assert!(rejected.is_empty());
    for (q, want) in g["demonstrations"].as_array().unwrap().iter().enumerate() {
        let d = &prepared[q];
        assert_eq!(
            d.course_index as u64,
            want["course_index"].as_u64().unwrap()
        );
        assert!((d.duration - f(&want["T"])).abs() <= 1e-9);
        close("s_x", &s[q][0], &vecf(&want["s_x"]), 1e-8);
        close("s_y", &s[q][1], &vecf(&want["s_y"]), 1e-8);
        let tr = eval::regenerate_demo(&ty, d, &s[q], &integ).unwrap();
        for (axis, key) in ["x", "y"].iter().enumerate() {
            close(
                "f_dem",
                &learn::demonstrated_forcing(&ty.model, d, axis),
                &vecf(&want["f_dem"][key]),
                1e-6,
            );
            close("p_gen", &tr.p[axis], &vecf(&want["p_gen"][key]), 1e-6);
            close("v_gen", &tr.v[axis], &vecf(&want["v_gen"][key]), 1e-6);
        }
        let acc = eval::accuracy(&ty, std::slice::from_ref(d), &[s[q].clone()], &integ).unwrap();
        assert!((acc.mean_d - f(&want["mean_d"])).abs() <= 1e-6);
        assert!((acc.mean_v - f(&want["mean_v"])).abs() <= 1e-6);
    }
    let acc = eval::accuracy(&ty, &prepared, &s, &integ).unwrap();
    assert!((acc.mean_d - f(&g["figures"]["mean_d"])).abs() <= 1e-6);
    assert!((acc.mean_v - f(&g["figures"]["mean_v"])).abs() <= 1e-6);
}

#[test]
fn raw_speed_and_course_integrate_like_positions() {
    // A straight run at constant speed along 0.3 rad: trapezoidal integration is exact.
    let t: Vec<f64> = (0..30).map(|k| k as f64 * 0.1).collect();
    let text: String = std::iter::once("segment_id,t,speed,course,other\n".to_string())
        .chain(t.iter().map(|tt| format!("a,{tt},12.5,0.3,x\n")))
        .collect();
    let table = primo::csv::parse("raw.csv", &text).unwrap();
    let d = &demo::from_table(&table).unwrap()[0];
    for (k, tt) in t.iter().enumerate() {
        assert!((d.x[k] - 12.5 * tt * 0.3f64.cos()).abs() < 1e-12);
        assert!((d.y[k] - 12.5 * tt * 0.3f64.sin()).abs() < 1e-12);
    }
}
