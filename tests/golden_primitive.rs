//! SPEC.md §1 and §2.1/§2.3 closed forms against the golden vectors of an independent
//! implementation (tests/golden/primitive_functions.json).

mod common;
use common::*;
use primo::learn::demo;
use primo::model::primitive;

#[test]
fn gate_goal_kernels_forcing() {
    let g = golden("primitive_functions.json");
    let inp = &g["inputs"];
    let (t_dur, c, dt, az) = (
        f(&inp["T"]),
        f(&inp["C"]),
        f(&inp["dt"]),
        f(&inp["alpha_z"]),
    );
    assert_eq!(dt, t_dur / c);
    let times = vecf(&inp["t"]);
    let mu = vecf(&inp["mu"]);
    let p = vecf(&inp["p"]);
    close("mu", &mu, &primitive::default_centres(20), 1e-15);
    close("p", &p, &[primitive::default_width(20); 20], 1e-9);
    for m in [0.0, 2.0] {
        let want = vecf(&g["gate"][format!("m={}", m as i32)]);
        let got: Vec<f64> = times
            .iter()
            .map(|&t| primitive::gate(t, t_dur, dt, az, m))
            .collect();
        close("gate", &got, &want, 1e-13);
    }
    let (b, gg) = (pair(&inp["goal_b"]), pair(&inp["goal_g"]));
    for (axis, key) in ["x", "y"].iter().enumerate() {
        let got: Vec<f64> = times
            .iter()
            .map(|&t| primitive::goal(t, b[axis], gg[axis], t_dur))
            .collect();
        close("goal", &got, &vecf(&g["goal"][key]), 1e-12);
    }
    let want_k = mat(&g["normalised_kernels"]);
    let mut k = vec![0.0; 20];
    for (i, &t) in times.iter().enumerate() {
        primitive::normalised_kernels(t / t_dur, &mu, &p, &mut k);
        close("kernels", &k, &want_k[i], 1e-13);
    }
    let fo = &g["forcing"];
    for m in [0.0, 2.0] {
        let mut model =
            primo::model::primitive::Model::new(6.0, az, f(&fo["alpha_w"]), m, c as usize, 20);
        model.centres = mu.clone();
        model.widths = p.clone();
        for (key, w, s) in [("x", "w_x", "s_x"), ("y", "w_y", "s_y")] {
            let (w, s) = (mat(&fo[w]), vecf(&fo[s]));
            let got: Vec<f64> = times
                .iter()
                .map(|&t| primitive::forcing(&model, t, t_dur, &w, &s))
                .collect();
            close_rel(
                "forcing",
                &got,
                &vecf(&fo[format!("m={}", m as i32)][key]),
                1e-12,
            );
        }
    }
}

#[test]
fn finite_differences() {
    let g = golden("primitive_functions.json");
    let fd = &g["finite_differences"];
    let (d1, d2) = demo::differences(&vecf(&fd["x"]), f(&fd["h"]));
    close("first", &d1, &vecf(&fd["first"]), 1e-10);
    close("second", &d2, &vecf(&fd["second"]), 1e-10);
}

#[test]
fn reframing_cases() {
    let g = golden("primitive_functions.json");
    for case in g["reframe_cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let d = demo::Demonstration {
            id: name.into(),
            t: vecf(&case["t"]),
            x: vecf(&case["x"]),
            y: vecf(&case["y"]),
        };
        let got = demo::initial_course(&d.t, &d.x, &d.y);
        if case["rejected"].as_bool().unwrap() {
            assert!(got.is_err(), "{name} must be rejected");
            let err = demo::prepare(&d, 10, &Default::default()).unwrap_err();
            assert!(
                matches!(err, demo::Rejection::NoInitialCourse { .. }),
                "{name}: {err}"
            );
            continue;
        }
        let (course, idx) = got.unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(idx as u64, case["course_index"].as_u64().unwrap(), "{name}");
        assert!(
            (course - f(&case["course"])).abs() <= 1e-12,
            "{name}: course"
        );
        let (c, s) = (course.cos(), course.sin());
        let lx: Vec<f64> = (0..d.t.len())
            .map(|k| c * (d.x[k] - d.x[0]) + s * (d.y[k] - d.y[0]))
            .collect();
        let ly: Vec<f64> = (0..d.t.len())
            .map(|k| -s * (d.x[k] - d.x[0]) + c * (d.y[k] - d.y[0]))
            .collect();
        close("local_x", &lx, &vecf(&case["local_x"]), 1e-12);
        close("local_y", &ly, &vecf(&case["local_y"]), 1e-12);
    }
}

#[test]
fn fast_kernels_equal_the_direct_formula() {
    // The one-exp recurrence against the direct formula, inside and far outside [0, 1].
    for n in [2, 5, 20, 31] {
        let mu = primitive::default_centres(n);
        let p = vec![primitive::default_width(n); n];
        let set = primitive::Kernels::new(&mu, &p);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..=4000 {
            let u = -1.0 + 3.0 * k as f64 / 4000.0;
            set.eval(u, &mut a);
            primitive::normalised_kernels(u, &mu, &p, &mut b);
            close("fast kernels", &a, &b, 1e-14);
        }
    }
    // An uneven layout falls back to the direct formula.
    let mu = [0.0, 0.1, 0.5, 1.0];
    let p = [50.0, 60.0, 70.0, 80.0];
    let set = primitive::Kernels::new(&mu, &p);
    let (mut a, mut b) = (vec![0.0; 4], vec![0.0; 4]);
    set.eval(0.3, &mut a);
    primitive::normalised_kernels(0.3, &mu, &p, &mut b);
    assert_eq!(a, b);
}
