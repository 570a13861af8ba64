//! Joining K primitives into one sequence (SPEC.md §3, the paper's eqs. 13-25): one kernel set
//! over the whole sequence with one normalisation, a piecewise-linear goal function, one gate,
//! and each primitive's forcing rotated by its angle `delta_k`, found by iteration; and the
//! paper's simple joining, the baseline.
//!
//! The sequence is integrated once as `2 + 2K` channels: the goal function and start state per
//! axis, and each primitive's local x and y forcing. Every axis of every generation of the
//! `delta` iteration is then a linear combination of these responses (the rotation commutes
//! with the dynamics), so the iteration costs no further integration.

use crate::dynamics::{GateFall, Input, Integrator, Response};
use crate::library::PrimitiveType;
use crate::primitive::{self, Kernels};
use crate::regen::{self, Request};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// Kernel widths of the joined sequence (SPEC.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KernelWidth {
    /// `pbar = p (T'/T_k)^2`: every primitive's kernels keep their width in seconds (SPEC).
    #[default]
    Squared,
    /// `pbar = p T'/T_k`, the paper's eq. 15 as printed.
    Paper,
}

/// The vehicle's state where a sequence starts, in the sequence frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Start {
    /// Position, m.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
    /// Heading (the first primitive's local +x), rad.
    pub heading: f64,
}

/// One primitive of a sequence: its type, duration, goal point in the sequence frame and `s`.
#[derive(Clone, Debug)]
pub struct Entry<'a> {
    /// The primitive type.
    pub ty: &'a PrimitiveType,
    /// Duration `T_k`, s.
    pub duration: f64,
    /// Goal `g_k` (the target), sequence frame, m.
    pub goal: [f64; 2],
    /// Fine-tuning parameters, x axis.
    pub s_x: Vec<f64>,
    /// Fine-tuning parameters, y axis.
    pub s_y: Vec<f64>,
}

/// Settings of joining.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JoinSettings {
    /// Kernel-width variant.
    pub width: KernelWidth,
    /// Overrides the joined gate's delay (by default the last primitive's `m`).
    pub gate_delay: Option<f64>,
    /// Stop when no angle changes by this much, rad.
    pub tolerance: f64,
    /// Most generations of the angle iteration.
    pub max_iterations: usize,
}

impl Default for JoinSettings {
    fn default() -> Self {
        JoinSettings {
            width: KernelWidth::Squared,
            gate_delay: None,
            tolerance: 1e-6,
            max_iterations: 100,
        }
    }
}

/// An error of joining.
#[derive(Clone, Debug, PartialEq)]
pub enum JoinError {
    /// The sequence is empty.
    Empty,
    /// The primitives' equations differ where the joined system needs one value.
    Mismatch {
        /// What differs.
        what: String,
    },
    /// An entry is unusable.
    Entry {
        /// Entry index (0-based).
        index: usize,
        /// What is wrong.
        problem: String,
    },
    /// The angle iteration did not settle.
    NoConvergence {
        /// Generations run.
        iterations: usize,
        /// The last largest angle change, rad.
        last_change: f64,
    },
}

impl fmt::Display for JoinError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JoinError::Empty => write!(f, "the sequence has no primitives"),
            JoinError::Mismatch { what } => write!(
                f,
                "the primitives of one sequence must share {what}; relearn them with one setting"
            ),
            JoinError::Entry { index, problem } => {
                write!(f, "sequence entry {}: {problem}", index + 1)
            }
            JoinError::NoConvergence {
                iterations,
                last_change,
            } => write!(
                f,
                "the rotation angles did not settle within {iterations} generations (last change {last_change:.3e} rad); shorten the sequence or give targets the primitives can reach"
            ),
        }
    }
}

impl std::error::Error for JoinError {}

/// A joined or chained trajectory at the output times.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Joined {
    /// Output times, s.
    pub t: Vec<f64>,
    /// Positions, sequence frame, m.
    pub p: [Vec<f64>; 2],
    /// Velocities (integrator state), m/s.
    pub v: [Vec<f64>; 2],
    /// Accelerations (the equations' right-hand side), m/s^2.
    pub a: [Vec<f64>; 2],
    /// Rotation angles `delta_k` the output was made with, rad.
    pub deltas: Vec<f64>,
    /// Generations of the angle iteration (0 for the simple joining).
    pub iterations: usize,
    /// Angles of every generation.
    pub delta_history: Vec<Vec<f64>>,
    /// Largest angle change after each generation, rad.
    pub max_change: Vec<f64>,
    /// Start times `t0_k` of the primitives, s.
    pub t0: Vec<f64>,
}

impl Joined {
    /// Positions as points.
    pub fn points(&self) -> Vec<[f64; 2]> {
        (0..self.t.len())
            .map(|i| [self.p[0][i], self.p[1][i]])
            .collect()
    }
}

/// Output times `0, h, ..., T'` for durations that are multiples of `h`.
pub fn output_times(total: f64, h: f64) -> Vec<f64> {
    let n = (total / h).round() as usize;
    (0..=n).map(|i| i as f64 * h).collect()
}

/// A duration rounded to the output interval: `h floor(T / h + 1/2)` (SPEC.md §3).
pub fn round_duration(t: f64, h: f64) -> f64 {
    h * (t / h + 0.5).floor()
}

fn rot(d: f64, v: [f64; 2]) -> [f64; 2] {
    let (c, s) = (d.cos(), d.sin());
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// `a` moved by a multiple of 2 pi to the branch nearest `near`.
fn nearest_branch(a: f64, near: f64) -> f64 {
    a + 2.0 * PI * ((near - a) / (2.0 * PI)).round()
}

fn check_entries(entries: &[Entry], h: f64) -> Result<(), JoinError> {
    if entries.is_empty() {
        return Err(JoinError::Empty);
    }
    let alpha = entries[0].ty.model.alpha;
    for (index, e) in entries.iter().enumerate() {
        let n_steps = e.duration / h;
        if !(e.duration.is_finite() && e.duration > 0.0) || (n_steps - n_steps.round()).abs() > 1e-6
        {
            return Err(JoinError::Entry {
                index,
                problem: format!(
                    "duration {} s must be a positive multiple of the output interval {h} s",
                    e.duration
                ),
            });
        }
        if e.ty.model.alpha != alpha {
            return Err(JoinError::Mismatch {
                what: format!(
                    "alpha ({} has {}, {} has {})",
                    entries[0].ty.id, alpha, e.ty.id, e.ty.model.alpha
                ),
            });
        }
        if e.goal.iter().any(|v| !v.is_finite()) {
            return Err(JoinError::Entry {
                index,
                problem: "goal is not finite".into(),
            });
        }
        let j = e.ty.j();
        for (name, s) in [("s.x", &e.s_x), ("s.y", &e.s_y)] {
            if s.len() != j || s.iter().any(|v| !v.is_finite()) {
                return Err(JoinError::Entry {
                    index,
                    problem: format!("{name} needs {j} finite values for type {}", e.ty.id),
                });
            }
        }
    }
    Ok(())
}

/// How a simple-joining primitive is aimed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Aim {
    /// At the entry's goal in the sequence frame, from where the primitive actually starts:
    /// local goal `R(-delta_k)(g_k - start_k)`.
    Target,
    /// At this goal in the primitive's local frame.
    Local([f64; 2]),
}

/// The paper's simple joining: each primitive regenerated alone in its local frame, rotated by
/// `delta_k` (`delta_1` = start heading, `delta_{k+1}` = the course of the integrator velocity at
/// the end of primitive k) and placed at the previous end. The first primitive starts with
/// `first_velocity` (local frame; `None`: its type's mean), every later one with its type's mean
/// initial velocity. A sample at a join belongs to the later primitive.
pub fn simple(
    start: &Start,
    entries: &[Entry],
    aims: &[Aim],
    first_velocity: Option<[f64; 2]>,
    h: f64,
    integrator: &Integrator,
) -> Result<Joined, JoinError> {
    chain(start, entries, aims, first_velocity, h, integrator, true)
}

/// The simple joining's angles only (as [`simple`], without its samples): the start of the
/// proposed joining's angle iteration.
pub fn simple_angles(
    start: &Start,
    entries: &[Entry],
    aims: &[Aim],
    first_velocity: Option<[f64; 2]>,
    h: f64,
    integrator: &Integrator,
) -> Result<Vec<f64>, JoinError> {
    Ok(chain(start, entries, aims, first_velocity, h, integrator, false)?.deltas)
}

fn chain(
    start: &Start,
    entries: &[Entry],
    aims: &[Aim],
    first_velocity: Option<[f64; 2]>,
    h: f64,
    integrator: &Integrator,
    samples: bool,
) -> Result<Joined, JoinError> {
    check_entries(entries, h)?;
    let mut out = Joined::default();
    let mut delta = start.heading;
    let mut pos = start.pos;
    let mut t0 = 0.0;
    let k_last = entries.len() - 1;
    for (k, e) in entries.iter().enumerate() {
        let local_goal = match aims.get(k).copied().unwrap_or(Aim::Target) {
            Aim::Target => rot(-delta, [e.goal[0] - pos[0], e.goal[1] - pos[1]]),
            Aim::Local(g) => g,
        };
        let v0 = match (k, first_velocity) {
            (0, Some(v)) => v,
            _ => e.ty.nominal.v0,
        };
        let req = Request {
            duration: e.duration,
            start: [0.0, 0.0],
            goal: local_goal,
            v0,
            s_x: e.s_x.clone(),
            s_y: e.s_y.clone(),
        };
        let times = if samples {
            output_times(e.duration, h)
        } else {
            vec![e.duration]
        };
        let tr =
            regen::regenerate(e.ty, &req, &times, integrator).map_err(|err| JoinError::Entry {
                index: k,
                problem: err.to_string(),
            })?;
        out.deltas.push(delta);
        out.t0.push(t0);
        let n = times.len();
        let take = match (samples, k == k_last) {
            (false, _) => 0,
            (true, true) => n,
            (true, false) => n - 1,
        };
        for (i, &ti) in times.iter().enumerate().take(take) {
            let p = rot(delta, [tr.p[0][i], tr.p[1][i]]);
            let v = rot(delta, [tr.v[0][i], tr.v[1][i]]);
            let a = rot(delta, [tr.a[0][i], tr.a[1][i]]);
            out.t.push(t0 + ti);
            for axis in 0..2 {
                out.p[axis].push(pos[axis] + p[axis]);
                out.v[axis].push(v[axis]);
                out.a[axis].push(a[axis]);
            }
        }
        let end = rot(delta, [tr.p[0][n - 1], tr.p[1][n - 1]]);
        pos = [pos[0] + end[0], pos[1] + end[1]];
        delta += tr.v[1][n - 1].atan2(tr.v[0][n - 1]);
        t0 += e.duration;
    }
    if samples {
        // Exact output times (the sum of rounded durations is a multiple of h).
        out.t = output_times(t0, h);
    }
    Ok(out)
}

/// One primitive's kernel group in the joined sequence.
struct Group {
    kernels: Kernels,
    t0: f64,
    duration: f64,
    /// Outside `[t0 - reach, t0 + duration + reach]` every kernel of the group is below e^-42
    /// of the nearest kernel of the group that holds `t`, so the group is skipped there.
    reach: f64,
    alpha_w: f64,
    wx: Vec<f64>,
    wy: Vec<f64>,
}

/// The joined sequence's input: channels `[x, y, fx_1, fy_1, ..., fx_K, fy_K]`.
struct JoinedInput {
    groups: Vec<Group>,
    /// Goal function knots: times and points.
    knots_t: Vec<f64>,
    knots_p: Vec<[f64; 2]>,
    ab: f64,
    gate_at: f64,
    gate_dt: f64,
    alpha_z: f64,
    buf: Vec<Vec<f64>>,
    /// Per group: `(sum psi, sum psi wx, sum psi wy)` at the current time.
    sums: Vec<[f64; 3]>,
    scale: Vec<f64>,
}

impl JoinedInput {
    fn goal(&self, t: f64) -> [f64; 2] {
        let n = self.knots_t.len();
        if t <= self.knots_t[0] {
            return self.knots_p[0];
        }
        if t >= self.knots_t[n - 1] {
            return self.knots_p[n - 1];
        }
        let k = self.knots_t.partition_point(|&v| v <= t).clamp(1, n - 1);
        let (t0, t1) = (self.knots_t[k - 1], self.knots_t[k]);
        let w = (t - t0) / (t1 - t0);
        let (a, b) = (self.knots_p[k - 1], self.knots_p[k]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// Each primitive's local forcing `(fx_k, fy_k)` at `t`, written to `out[2k], out[2k+1]`.
    fn forcing(&mut self, t: f64, out: &mut [f64]) {
        let z = primitive::sigmoid(self.alpha_z * (self.gate_at - t) / self.gate_dt);
        // Per active group: ln of its largest kernel, and (sum psi, sum psi wx, sum psi wy)
        // over its window, relative to that kernel.
        let mut emax = f64::NEG_INFINITY;
        for (k, g) in self.groups.iter().enumerate() {
            if t < g.t0 - g.reach || t > g.t0 + g.duration + g.reach {
                self.scale[k] = f64::NEG_INFINITY;
                continue;
            }
            let (win, e) = g
                .kernels
                .eval_raw((t - g.t0) / g.duration, &mut self.buf[k]);
            let (mut s0, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for ((v, wx), wy) in self.buf[k][win.clone()]
                .iter()
                .zip(&g.wx[win.clone()])
                .zip(&g.wy[win])
            {
                s0 += v;
                sx += v * wx;
                sy += v * wy;
            }
            self.sums[k] = [s0, sx, sy];
            self.scale[k] = e;
            emax = emax.max(e);
        }
        // One normalisation over all groups; a lone group's scale cancels (no exp).
        let mut sum = 0.0;
        for k in 0..self.groups.len() {
            let e = self.scale[k] - emax;
            let sc = if e == 0.0 {
                1.0
            } else if e.is_nan() || e < -40.0 {
                0.0
            } else {
                e.exp()
            };
            self.scale[k] = sc;
            sum += sc * self.sums[k][0];
        }
        let inv = z / sum;
        for (k, g) in self.groups.iter().enumerate() {
            let c = g.alpha_w * self.scale[k] * inv;
            if c == 0.0 {
                out[2 * k] = 0.0;
                out[2 * k + 1] = 0.0;
            } else {
                out[2 * k] = c * self.sums[k][1];
                out[2 * k + 1] = c * self.sums[k][2];
            }
        }
    }
}

impl Input for JoinedInput {
    fn channels(&self) -> usize {
        2 + 2 * self.groups.len()
    }
    fn eval(&mut self, t: f64, out: &mut [f64]) {
        let r = self.goal(t);
        out[0] = self.ab * r[0];
        out[1] = self.ab * r[1];
        self.forcing(t, &mut out[2..]);
    }
}

/// The position at output `i` for the rotations `cs = (cos delta_k, sin delta_k)`.
fn combine(y: &Response, i: usize, cs: &[[f64; 2]]) -> [f64; 2] {
    let mut p = [y.x(i, 0), y.x(i, 1)];
    for (k, c) in cs.iter().enumerate() {
        let (fx, fy) = (y.x(i, 2 + 2 * k), y.x(i, 3 + 2 * k));
        p[0] += c[0] * fx - c[1] * fy;
        p[1] += c[1] * fx + c[0] * fy;
    }
    p
}

/// The velocity at output `i` for the rotations `cs`.
fn combine_v(y: &Response, i: usize, cs: &[[f64; 2]]) -> [f64; 2] {
    let mut v = [y.v(i, 0), y.v(i, 1)];
    for (k, c) in cs.iter().enumerate() {
        let (fx, fy) = (y.v(i, 2 + 2 * k), y.v(i, 3 + 2 * k));
        v[0] += c[0] * fx - c[1] * fy;
        v[1] += c[1] * fx + c[0] * fy;
    }
    v
}

/// The proposed joining (SPEC.md §3) sampled every `h` on `[0, T']`: the rotation angles are
/// iterated from `initial` (`delta_1` is always the start heading) until no angle changes by
/// `settings.tolerance`; the output is the last generation.
pub fn join(
    start: &Start,
    entries: &[Entry],
    initial: &[f64],
    h: f64,
    settings: &JoinSettings,
    integrator: &Integrator,
) -> Result<Joined, JoinError> {
    check_entries(entries, h)?;
    let kk = entries.len();
    let last = entries[kk - 1].ty;
    let mut t0 = Vec::with_capacity(kk);
    let mut total = 0.0;
    for e in entries {
        t0.push(total);
        total += e.duration;
    }
    let times = output_times(total, h);
    let dt_k = entries[kk - 1].duration / last.model.samples as f64;
    let m = settings.gate_delay.unwrap_or(last.model.gate_delay);
    let mut knots_t = t0.clone();
    knots_t.push(total);
    let mut knots_p = vec![start.pos];
    knots_p.extend(entries.iter().map(|e| e.goal));
    let mut min_sigma = f64::INFINITY;
    let groups: Vec<Group> = entries
        .iter()
        .zip(&t0)
        .map(|(e, &t0k)| {
            let factor = match settings.width {
                KernelWidth::Squared => 1.0,
                KernelWidth::Paper => e.duration / total,
            };
            let widths: Vec<f64> = e.ty.model.widths.iter().map(|p| p * factor).collect();
            min_sigma = min_sigma.min(e.duration * primitive::kernel_sigma(&widths));
            let combine = |w: &[Vec<f64>], s: &[f64]| -> Vec<f64> {
                let mut out = vec![0.0; e.ty.model.kernels()];
                for (wj, sj) in w.iter().zip(s) {
                    for (o, v) in out.iter_mut().zip(wj) {
                        *o += sj * v;
                    }
                }
                out
            };
            // The group holding t has a kernel within half a spacing (exponent > -p D^2 / 4 >
            // -1 for the default widths); beyond `reach` every kernel of this group is below
            // e^-42 of that: p_min (d / T_k)^2 > 43.
            let pmin = widths.iter().copied().fold(f64::INFINITY, f64::min);
            let reach = e.duration * (43.0 / pmin).sqrt();
            Group {
                reach,
                kernels: Kernels::new(&e.ty.model.centres, &widths),
                t0: t0k,
                duration: e.duration,
                alpha_w: e.ty.model.alpha_w,
                wx: combine(&e.ty.shape.w_x, &e.s_x),
                wy: combine(&e.ty.shape.w_y, &e.s_y),
            }
        })
        .collect();
    let mut input = JoinedInput {
        buf: entries
            .iter()
            .map(|e| vec![0.0; e.ty.model.kernels()])
            .collect(),
        scale: vec![0.0; kk],
        sums: vec![[0.0; 3]; kk],
        groups,
        knots_t,
        knots_p,
        ab: last.model.alpha * last.model.beta,
        gate_at: total + m * dt_k,
        gate_dt: dt_k,
        alpha_z: last.model.alpha_z,
    };
    let steps = integrator.steps(
        min_sigma,
        &[GateFall {
            at: total + m * dt_k,
            scale: dt_k / last.model.alpha_z,
        }],
    );
    let mut init = vec![[start.pos[0], start.vel[0]], [start.pos[1], start.vel[1]]];
    init.extend(std::iter::repeat_n([0.0, 0.0], 2 * kk));
    let mut resp = Response::default();
    integrator.run(
        last.model.alpha,
        &init,
        &times,
        &input.knots_t.clone(),
        &steps,
        &mut input,
        &mut resp,
    );
    let join_idx: Vec<usize> = t0.iter().map(|&t| (t / h).round() as usize).collect();
    let mut deltas: Vec<f64> = (0..kk)
        .map(|k| {
            if k == 0 {
                start.heading
            } else {
                initial.get(k).copied().unwrap_or(start.heading)
            }
        })
        .collect();
    let mut out = Joined {
        t0: t0.clone(),
        ..Joined::default()
    };
    let mut cs: Vec<[f64; 2]>;
    loop {
        cs = deltas.iter().map(|d| [d.cos(), d.sin()]).collect();
        let mut change: f64 = 0.0;
        let mut next = deltas.clone();
        for k in 1..kk {
            let v = combine_v(&resp, join_idx[k], &cs);
            let d = nearest_branch(v[1].atan2(v[0]), deltas[k]);
            change = change.max((d - deltas[k]).abs());
            next[k] = d;
        }
        out.delta_history.push(deltas.clone());
        out.max_change.push(change);
        out.iterations += 1;
        if change < settings.tolerance {
            break;
        }
        if out.iterations >= settings.max_iterations {
            return Err(JoinError::NoConvergence {
                iterations: out.iterations,
                last_change: change,
            });
        }
        deltas = next;
    }
    out.deltas = deltas.clone();
    let (al, be) = (last.model.alpha, last.model.beta);
    let mut f = vec![0.0; 2 * kk];
    out.t = times.clone();
    for (i, &t) in times.iter().enumerate() {
        let p = combine(&resp, i, &cs);
        let v = combine_v(&resp, i, &cs);
        input.forcing(t, &mut f);
        let r = input.goal(t);
        let mut fr = [0.0, 0.0];
        for (k, c) in cs.iter().enumerate() {
            fr[0] += c[0] * f[2 * k] - c[1] * f[2 * k + 1];
            fr[1] += c[1] * f[2 * k] + c[0] * f[2 * k + 1];
        }
        for axis in 0..2 {
            out.p[axis].push(p[axis]);
            out.v[axis].push(v[axis]);
            out.a[axis].push(al * (be * (r[axis] - p[axis]) - v[axis]) + fr[axis]);
        }
    }
    Ok(out)
}
