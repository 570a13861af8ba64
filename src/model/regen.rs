//! Regeneration of one primitive (SPEC.md §1) for a new start `b`, goal `g`, duration `T`,
//! fine-tuning parameters `s` and initial velocity, in the primitive's local frame.

use crate::model::dynamics::{Input, Integrator, Response};
use crate::model::library::PrimitiveType;
use crate::model::primitive::{self, Forcing, Model};
use std::fmt;

/// The longest duration a regeneration accepts, s.
pub const MAX_DURATION: f64 = 600.0;

/// What to regenerate: `gamma = [b, g, T, s]` and the initial velocity.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// Duration `T`, s.
    pub duration: f64,
    /// Start `b` (local frame), m.
    pub start: [f64; 2],
    /// Goal `g` (local frame), m.
    pub goal: [f64; 2],
    /// Initial velocity (local frame), m/s.
    pub v0: [f64; 2],
    /// Fine-tuning parameters, x axis (J values).
    pub s_x: Vec<f64>,
    /// Fine-tuning parameters, y axis (J values).
    pub s_y: Vec<f64>,
}

impl Request {
    /// The type's nominal request: mean duration, mean goal, mean `s`, mean initial velocity,
    /// from the origin.
    pub fn nominal(ty: &PrimitiveType) -> Self {
        Request {
            duration: ty.nominal.duration,
            start: [0.0, 0.0],
            goal: ty.nominal.goal,
            v0: ty.nominal.v0,
            s_x: ty.shape.s_mean_x.clone(),
            s_y: ty.shape.s_mean_y.clone(),
        }
    }
}

/// A bad regeneration request: the field and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct RegenError {
    /// The field.
    pub field: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl fmt::Display for RegenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

impl std::error::Error for RegenError {}

/// Samples of a trajectory: time, position, velocity (integrator state) and acceleration (the
/// equations' right-hand side at the sample).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Times, s.
    pub t: Vec<f64>,
    /// Positions, m.
    pub p: [Vec<f64>; 2],
    /// Velocities, m/s.
    pub v: [Vec<f64>; 2],
    /// Accelerations, m/s^2.
    pub a: [Vec<f64>; 2],
}

/// Output times `0, h, 2h, ...` up to `T`, with `T` itself as the last sample.
pub fn sample_times(duration: f64, h: f64) -> Vec<f64> {
    let n = (duration / h + 1e-9).floor() as usize;
    let mut t: Vec<f64> = (0..=n).map(|k| k as f64 * h).collect();
    if duration - n as f64 * h > 1e-9 * h.max(1.0) {
        t.push(duration);
    } else if let Some(last) = t.last_mut() {
        *last = duration;
    }
    t
}

/// The standalone primitive's input, both axes: `u = alpha beta r(t) + f(t)`.
pub(crate) struct PrimitiveInput<'a> {
    pub(crate) model: &'a Model,
    pub(crate) duration: f64,
    pub(crate) start: [f64; 2],
    pub(crate) goal: [f64; 2],
    /// The forcing of both axes: combined kernel weights `sum_j s_j w_ji` per axis.
    pub(crate) forcing: Forcing,
}

impl<'a> PrimitiveInput<'a> {
    pub(crate) fn new(ty: &'a PrimitiveType, req: &Request) -> Self {
        let rows = vec![
            primitive::combine(&ty.shape.w_x, &req.s_x, ty.model.kernels()),
            primitive::combine(&ty.shape.w_y, &req.s_y, ty.model.kernels()),
        ];
        PrimitiveInput {
            forcing: Forcing::primitive(&ty.model, req.duration, rows),
            model: &ty.model,
            duration: req.duration,
            start: req.start,
            goal: req.goal,
        }
    }

    /// The forcing term at `t`, both axes.
    pub(crate) fn forcing(&mut self, t: f64) -> [f64; 2] {
        let mut f = [0.0; 2];
        self.forcing.eval(t, &mut f);
        f
    }

    /// The goal function at `t`, both axes.
    pub(crate) fn goal_at(&self, t: f64) -> [f64; 2] {
        [
            primitive::goal(t, self.start[0], self.goal[0], self.duration),
            primitive::goal(t, self.start[1], self.goal[1], self.duration),
        ]
    }
}

impl Input for PrimitiveInput<'_> {
    fn channels(&self) -> usize {
        2
    }
    fn eval(&mut self, t: f64, out: &mut [f64]) {
        let f = self.forcing(t);
        let r = self.goal_at(t);
        let ab = self.model.alpha * self.model.beta;
        out[0] = ab * r[0] + f[0];
        out[1] = ab * r[1] + f[1];
    }
}

fn check_vec(field: &'static str, v: &[f64]) -> Result<(), RegenError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(RegenError {
            field,
            problem: format!("entry {i} is not a finite number"),
        }),
        None => Ok(()),
    }
}

/// Checks a request against a type.
pub fn validate(ty: &PrimitiveType, req: &Request) -> Result<(), RegenError> {
    if !(req.duration.is_finite() && req.duration > 0.0 && req.duration <= MAX_DURATION) {
        return Err(RegenError {
            field: "duration",
            problem: format!(
                "must be a finite number in (0, {MAX_DURATION}] s, got {}",
                req.duration
            ),
        });
    }
    check_vec("start", &req.start)?;
    check_vec("goal", &req.goal)?;
    check_vec("v0", &req.v0)?;
    check_vec("s_x", &req.s_x)?;
    check_vec("s_y", &req.s_y)?;
    for (field, s) in [("s_x", &req.s_x), ("s_y", &req.s_y)] {
        if s.len() != ty.j() {
            return Err(RegenError {
                field,
                problem: format!(
                    "{} values given, type {} has J = {}",
                    s.len(),
                    ty.id,
                    ty.j()
                ),
            });
        }
    }
    Ok(())
}

/// Regenerates a primitive at `times` (non-decreasing, from 0) with `integrator`.
pub fn regenerate(
    ty: &PrimitiveType,
    req: &Request,
    times: &[f64],
    integrator: &Integrator,
) -> Result<Trajectory, RegenError> {
    validate(ty, req)?;
    if let Some(i) = times
        .iter()
        .enumerate()
        .position(|(i, &t)| !t.is_finite() || t < 0.0 || (i > 0 && t < times[i - 1]))
    {
        return Err(RegenError {
            field: "times",
            problem: format!("sample {i} is negative, not finite or out of order"),
        });
    }
    let mut input = PrimitiveInput::new(ty, req);
    let mut resp = Response::default();
    let steps = integrator.steps(
        req.duration * primitive::kernel_sigma(&ty.model.widths),
        &[input.forcing.gate().fall()],
    );
    integrator.run(
        ty.model.alpha,
        &[[req.start[0], req.v0[0]], [req.start[1], req.v0[1]]],
        times,
        &[req.duration],
        &steps,
        &mut input,
        &mut resp,
    );
    let n = times.len();
    let mut tr = Trajectory {
        t: times.to_vec(),
        p: [Vec::with_capacity(n), Vec::with_capacity(n)],
        v: [Vec::with_capacity(n), Vec::with_capacity(n)],
        a: [Vec::with_capacity(n), Vec::with_capacity(n)],
    };
    let (al, be) = (ty.model.alpha, ty.model.beta);
    for i in 0..times.len() {
        for axis in 0..2 {
            // x'' = alpha (beta (r - x) - x') + f = u - alpha beta x - alpha x', with the input
            // u = alpha beta r + f the integrator evaluated at the output time.
            let (x, v, u) = (resp.x(i, axis), resp.v(i, axis), resp.u(i, axis));
            tr.p[axis].push(x);
            tr.v[axis].push(v);
            tr.a[axis].push(u - al * be * x - al * v);
        }
    }
    Ok(tr)
}
