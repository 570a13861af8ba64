//! The integrator against independent computations: closed-form responses of the critically
//! damped system, a forcing with a known solution (catches a forcing evaluated at the wrong
//! time within a step), and step halving on a real lane change.

use primo::model::dynamics::{free_response, Input, Integrator, Response};
use primo::model::library::Library;
use primo::model::regen::{self, Request};
use std::path::Path;

/// One channel with input `alpha beta g + c t` (constant goal `g`, ramp forcing `c t`).
struct Ramp {
    ab: f64,
    g: f64,
    c: f64,
}

impl Input for Ramp {
    fn channels(&self) -> usize {
        1
    }
    fn eval(&mut self, t: f64, out: &mut [f64]) {
        out[0] = self.ab * self.g + self.c * t;
    }
}

/// x'' + alpha x' + w^2 x = w^2 g + c t, solved by hand: particular solution
/// x_p = g + (c / w^2) t - 2 c / w^3 (since alpha = 2 w), plus the homogeneous part
/// (A + B t) e^{-w t} fitted to x(0), x'(0).
fn ramp_exact(alpha: f64, g: f64, c: f64, x0: f64, v0: f64, t: f64) -> (f64, f64) {
    let w = alpha / 2.0;
    let xp = |t: f64| g + c / (w * w) * t - 2.0 * c / (w * w * w);
    let vp = c / (w * w);
    let a = x0 - xp(0.0);
    let b = v0 - vp + w * a;
    let e = (-w * t).exp();
    (xp(t) + (a + b * t) * e, vp + (b - w * (a + b * t)) * e)
}

#[test]
fn zero_forcing_constant_goal_is_the_closed_form() {
    let alpha = 6.0;
    let times: Vec<f64> = (0..=80).map(|k| k as f64 * 0.1).collect();
    let mut input = Ramp {
        ab: alpha * alpha / 4.0,
        g: 3.5,
        c: 0.0,
    };
    let mut out = Response::default();
    let steps = Integrator::default().steps(0.02, &[]);
    Integrator::default().run(
        alpha,
        &[[0.2, 15.0]],
        &times,
        &[],
        &steps,
        &mut input,
        &mut out,
    );
    for (i, &t) in times.iter().enumerate() {
        // Written independently of the library's helper: x = g + (d + (v0 + w d) t) e^{-w t}.
        let (w, d) = (3.0_f64, 0.2 - 3.5);
        let x = 3.5 + (d + (15.0 + w * d) * t) * (-w * t).exp();
        assert!((out.x(i, 0) - x).abs() < 1e-12, "t = {t}");
        let (xl, vl) = free_response(alpha, 0.2, 15.0, 3.5, t);
        assert!((out.x(i, 0) - xl).abs() < 1e-12 && (out.v(i, 0) - vl).abs() < 1e-11);
    }
}

#[test]
fn forcing_is_evaluated_at_the_right_time() {
    // A ramp forcing: evaluating it one internal step (10 ms) late or early shifts the
    // response by c h / w^2 = 50 * 0.01 / 9 = 0.056 m; the tolerance is 1e-10 m.
    let alpha = 6.0;
    let times: Vec<f64> = (0..=50).map(|k| k as f64 * 0.1).collect();
    let mut input = Ramp {
        ab: alpha * alpha / 4.0,
        g: 1.0,
        c: 50.0,
    };
    let mut out = Response::default();
    let steps = Integrator::default().steps(0.02, &[]);
    Integrator::default().run(
        alpha,
        &[[0.0, 2.0]],
        &times,
        &[],
        &steps,
        &mut input,
        &mut out,
    );
    for (i, &t) in times.iter().enumerate() {
        let (x, v) = ramp_exact(alpha, 1.0, 50.0, 0.0, 2.0, t);
        assert!(
            (out.x(i, 0) - x).abs() < 1e-10,
            "x at t = {t}: {} vs {x}",
            out.x(i, 0)
        );
        assert!((out.v(i, 0) - v).abs() < 1e-10, "v at t = {t}");
    }
    // The same integration with the input shifted by one step must fail that tolerance, so
    // the test can tell the mistake apart.
    struct Late(Ramp);
    impl Input for Late {
        fn channels(&self) -> usize {
            1
        }
        fn eval(&mut self, t: f64, out: &mut [f64]) {
            self.0.eval(t + 0.01, out)
        }
    }
    let mut late = Late(Ramp {
        ab: alpha * alpha / 4.0,
        g: 1.0,
        c: 50.0,
    });
    Integrator::default().run(
        alpha,
        &[[0.0, 2.0]],
        &times,
        &[],
        &steps,
        &mut late,
        &mut out,
    );
    let (x, _) = ramp_exact(alpha, 1.0, 50.0, 0.0, 2.0, 5.0);
    assert!((out.x(50, 0) - x).abs() > 1e-3);
}

#[test]
fn halving_the_step_changes_a_lane_change_by_less_than_1e_5_m() {
    let lib = Library::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/library"))).unwrap();
    for id in ["lane_change_left", "turn_left"] {
        let ty = lib.get(id).unwrap();
        let req = Request::nominal(ty);
        let times = regen::sample_times(req.duration, 0.1);
        let coarse = Integrator::default();
        let fine = Integrator {
            kernel_fraction: coarse.kernel_fraction / 2.0,
            gate_fraction: coarse.gate_fraction / 2.0,
            max_step: coarse.max_step / 2.0,
            ..coarse
        };
        let a = regen::regenerate(ty, &req, &times, &coarse).unwrap();
        let b = regen::regenerate(ty, &req, &times, &fine).unwrap();
        let mut worst = (0.0_f64, 0.0_f64);
        for axis in 0..2 {
            for i in 0..times.len() {
                worst.0 = worst.0.max((a.p[axis][i] - b.p[axis][i]).abs());
                worst.1 = worst.1.max((a.v[axis][i] - b.v[axis][i]).abs());
            }
        }
        assert!(worst.0 < 1e-5 && worst.1 < 1e-5, "{id}: {worst:?}");
        // In fact far smaller: the spring is exact and the quadrature is of high order.
        assert!(worst.0 < 1e-9, "{id}: position change {:e}", worst.0);
        // And against a reference with 1 ms steps (independent of the step plan).
        let reference = Integrator {
            points: 6,
            kernel_fraction: 1e-3,
            gate_fraction: 0.05,
            max_step: 1e-3,
            reduce_below: 0.0,
        };
        let r = regen::regenerate(ty, &req, &times, &reference).unwrap();
        for axis in 0..2 {
            for i in 0..times.len() {
                assert!(
                    (a.p[axis][i] - r.p[axis][i]).abs() < 1e-9,
                    "{id}: p vs reference"
                );
                assert!(
                    (a.v[axis][i] - r.v[axis][i]).abs() < 1e-8,
                    "{id}: v vs reference"
                );
            }
        }
    }
}
