//! Joining K primitives into one sequence (SPEC.md §3, the paper's eqs. 13-25): one kernel set
//! over the whole sequence with one normalisation, a piecewise-linear goal function, one gate,
//! and each primitive's forcing rotated by its angle `delta_k`, found by iteration; and the
//! paper's simple joining, the baseline.
//!
//! The sequence is integrated once as `2 + 2K` channels: the goal function and start state per
//! axis, and each primitive's local x and y forcing. Every axis of every generation of the
//! `delta` iteration is then a linear combination of these responses (the rotation commutes
//! with the dynamics), so the iteration costs no further integration.

use crate::model::dynamics::{Input, Integrator, Response};
use crate::model::library::PrimitiveType;
use crate::model::primitive::{self, Forcing, ForcingGroup, Gate, Kernels};
use crate::model::regen::{self, Request};
pub use crate::scenario::round_duration;
pub use crate::scenario::settings::KernelWidth;
use std::f64::consts::PI;
use std::fmt;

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
    /// Use the given angles as they are (one generation, no iteration).
    pub fixed_angles: bool,
}

impl Default for JoinSettings {
    fn default() -> Self {
        JoinSettings {
            width: KernelWidth::Squared,
            gate_delay: None,
            tolerance: 1e-6,
            max_iterations: 100,
            fixed_angles: false,
        }
    }
}

/// An error of joining.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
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

    /// The heading at every sample: the direction of the velocity, or, where the vehicle
    /// stands (speed below [`STANDING`]), the heading it last had (`start_heading` at first).
    pub fn headings(&self, start_heading: f64) -> Vec<f64> {
        let mut last = start_heading;
        (0..self.t.len())
            .map(|i| {
                let (vx, vy) = (self.v[0][i], self.v[1][i]);
                if vx.hypot(vy) > STANDING {
                    last = vy.atan2(vx);
                }
                last
            })
            .collect()
    }
}

/// Below this speed a vehicle stands and keeps its heading, m/s.
pub const STANDING: f64 = 1e-3;

/// Output times `0, h, ..., T'` for durations that are multiples of `h`.
pub fn output_times(total: f64, h: f64) -> Vec<f64> {
    let n = (total / h).round() as usize;
    (0..=n).map(|i| i as f64 * h).collect()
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

/// What the goal channels of a sequence input carry.
#[derive(Clone, Copy, Debug, PartialEq)]
enum GoalChannels {
    /// Two channels: `alpha beta r(t)` per axis with the goal function of the given points.
    Combined,
    /// For the affine map, with a unit start: channel 0 carries `alpha beta hat_0(t)`
    /// from the state (1, 0), channel 1 no input from the state (0, 1), so that any start's
    /// part is `pos * ch0 + vel * ch1` (the system is linear); then one channel
    /// `alpha beta hat_k(t)` per goal knot k = 1..K (unit goal): the start-free [`Basis`].
    Unit,
}

/// The joined sequence's input: goal channels, then every group's weight rows.
struct SeqInput {
    /// Goal function knots: times and points.
    knots_t: Vec<f64>,
    knots_p: Vec<[f64; 2]>,
    goal: GoalChannels,
    ab: f64,
    /// Every primitive's forcing rows under the joined gate, with one normalisation.
    forcing: Forcing,
}

impl SeqInput {
    fn goal_channels(&self) -> usize {
        match self.goal {
            GoalChannels::Combined => 2,
            GoalChannels::Unit => 2 + self.forcing.groups(),
        }
    }

    /// Weight of goal knot `j` (0 = start) at `t`: the piecewise-linear hat functions.
    fn hat(&self, j: usize, t: f64) -> f64 {
        let kt = &self.knots_t;
        let n = kt.len();
        if j + 1 == n && t >= kt[n - 1] {
            return 1.0;
        }
        if j == 0 && t <= kt[0] {
            return 1.0;
        }
        if j > 0 && t > kt[j - 1] && t <= kt[j] {
            return (t - kt[j - 1]) / (kt[j] - kt[j - 1]);
        }
        if j + 1 < n && t > kt[j] && t < kt[j + 1] {
            return (kt[j + 1] - t) / (kt[j + 1] - kt[j]);
        }
        if t == kt[j] {
            return 1.0;
        }
        0.0
    }

    fn goal(&self, t: f64) -> [f64; 2] {
        let n = self.knots_t.len();
        if t <= self.knots_t[0] {
            return self.knots_p[0];
        }
        if t >= self.knots_t[n - 1] {
            return self.knots_p[n - 1];
        }
        let mut k = 1;
        while k < n - 1 && self.knots_t[k] <= t {
            k += 1;
        }
        let (t0, t1) = (self.knots_t[k - 1], self.knots_t[k]);
        let w = (t - t0) / (t1 - t0);
        let (a, b) = (self.knots_p[k - 1], self.knots_p[k]);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }
}

impl Input for SeqInput {
    fn channels(&self) -> usize {
        self.goal_channels() + self.forcing.channels()
    }
    fn eval(&mut self, t: f64, out: &mut [f64]) {
        let gc = self.goal_channels();
        match self.goal {
            GoalChannels::Combined => {
                let r = self.goal(t);
                out[0] = self.ab * r[0];
                out[1] = self.ab * r[1];
            }
            GoalChannels::Unit => {
                out[0] = self.ab * self.hat(0, t);
                out[1] = 0.0;
                for j in 1..self.knots_t.len() {
                    out[1 + j] = self.ab * self.hat(j, t);
                }
            }
        }
        self.forcing.eval(t, &mut out[gc..]);
    }
}

/// How far beyond its primitive's span a kernel group of a joined sequence acts, s: the group
/// holding t has a kernel within half a spacing (exponent > -p D^2 / 4 > -1 for the default
/// widths); beyond this every kernel of a group of these `widths` over `duration` is below
/// e^-42 of that: p_min (d / T_k)^2 > 43.
pub fn reach(duration: f64, widths: &[f64]) -> f64 {
    let pmin = widths.iter().copied().fold(f64::INFINITY, f64::min);
    duration * (43.0 / pmin).sqrt()
}

/// A sequence set up for integration.
struct System {
    input: SeqInput,
    times: Vec<f64>,
    t0: Vec<f64>,
    steps: crate::model::dynamics::Steps,
    alpha: f64,
    beta: f64,
    init: Vec<[f64; 2]>,
}

/// Sets up the joined system; `rows(k, entry)` gives primitive k's weight rows.
fn system(
    start: &Start,
    entries: &[Entry],
    h: f64,
    settings: &JoinSettings,
    integrator: &Integrator,
    goal: GoalChannels,
    rows: impl Fn(&Entry) -> Vec<Vec<f64>>,
) -> System {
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
    let groups: Vec<ForcingGroup> = entries
        .iter()
        .zip(&t0)
        .map(|(e, &t0k)| {
            let factor = match settings.width {
                KernelWidth::Squared => 1.0,
                KernelWidth::Paper => e.duration / total,
            };
            let widths: Vec<f64> = e.ty.model.widths.iter().map(|p| p * factor).collect();
            min_sigma = min_sigma.min(e.duration * primitive::kernel_sigma(&widths));
            ForcingGroup::new(
                Kernels::new(&e.ty.model.centres, &widths),
                t0k,
                e.duration,
                e.ty.model.alpha_w,
                rows(e),
            )
            .with_reach(reach(e.duration, &widths))
        })
        .collect();
    let gate = Gate::new(last.model.alpha_z, m, total, dt_k);
    let input = SeqInput {
        forcing: Forcing::new(groups, gate),
        knots_t,
        knots_p,
        goal,
        ab: last.model.alpha * last.model.beta,
    };
    let mut init = vec![[start.pos[0], start.vel[0]], [start.pos[1], start.vel[1]]];
    init.extend(std::iter::repeat_n([0.0, 0.0], input.channels() - 2));
    System {
        steps: integrator.steps(min_sigma, &[gate.fall()]),
        input,
        times,
        t0,
        alpha: last.model.alpha,
        beta: last.model.beta,
        init,
    }
}

impl System {
    /// Integrates every channel at the output times; the goal function's knots are the kinks.
    fn run(&mut self, integrator: &Integrator) -> Response {
        let mut resp = Response::default();
        let kinks = self.input.knots_t.clone();
        integrator.run(
            self.alpha,
            &self.init,
            &self.times,
            &kinks,
            &self.steps,
            &mut self.input,
            &mut resp,
        );
        resp
    }
}

fn combined_rows(e: &Entry) -> Vec<Vec<f64>> {
    let combine = |w: &[Vec<f64>], s: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; e.ty.model.kernels()];
        for (wj, sj) in w.iter().zip(s) {
            for (o, v) in out.iter_mut().zip(wj) {
                *o += sj * v;
            }
        }
        out
    };
    vec![
        combine(&e.ty.shape.w_x, &e.s_x),
        combine(&e.ty.shape.w_y, &e.s_y),
    ]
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
/// `settings.tolerance`; the output is the last generation. With `settings.max_iterations = 1`
/// and `settings.fixed_angles`, the output is made with `initial` as given.
pub fn join(
    start: &Start,
    entries: &[Entry],
    initial: &[f64],
    h: f64,
    settings: &JoinSettings,
    integrator: &Integrator,
) -> Result<Joined, JoinError> {
    check_entries(entries, h)?;
    let mut sys = system(
        start,
        entries,
        h,
        settings,
        integrator,
        GoalChannels::Combined,
        combined_rows,
    );
    let resp = sys.run(integrator);
    angles_and_output(
        start.heading,
        &resp,
        &sys.t0,
        &sys.times,
        h,
        initial,
        settings,
        [sys.alpha, sys.beta],
    )
}

/// The angle iteration and the output of a joined sequence from its integrated channels
/// (`2 + 2K`: goal and start per axis, then each primitive's local x and y forcing); the first
/// primitive's angle is `first` (the start heading, or a continued sequence's held angle).
#[allow(clippy::too_many_arguments)]
fn angles_and_output(
    first: f64,
    resp: &Response,
    t0: &[f64],
    times: &[f64],
    h: f64,
    initial: &[f64],
    settings: &JoinSettings,
    [al, be]: [f64; 2],
) -> Result<Joined, JoinError> {
    let kk = t0.len();
    let join_idx: Vec<usize> = t0.iter().map(|&t| (t / h).round() as usize).collect();
    let mut deltas: Vec<f64> = (0..kk)
        .map(|k| {
            if k == 0 {
                first
            } else {
                initial.get(k).copied().unwrap_or(first)
            }
        })
        .collect();
    let mut out = Joined {
        t0: t0.to_vec(),
        ..Joined::default()
    };
    let mut cs: Vec<[f64; 2]>;
    loop {
        cs = deltas.iter().map(|d| [d.cos(), d.sin()]).collect();
        let mut change: f64 = 0.0;
        let mut next = deltas.clone();
        for k in 1..kk {
            let v = combine_v(resp, join_idx[k], &cs);
            let d = nearest_branch(v[1].atan2(v[0]), deltas[k]);
            change = change.max((d - deltas[k]).abs());
            next[k] = d;
        }
        out.delta_history.push(deltas.clone());
        out.max_change.push(change);
        out.iterations += 1;
        if change < settings.tolerance || settings.fixed_angles {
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
    out.t = times.to_vec();
    for i in 0..times.len() {
        let p = combine(resp, i, &cs);
        let v = combine_v(resp, i, &cs);
        // x'' = u_goal - alpha beta x - alpha x' + rotated forcing, from the inputs the
        // integrator evaluated at the output time.
        let mut a = [resp.u(i, 0), resp.u(i, 1)];
        for (k, c) in cs.iter().enumerate() {
            let (fx, fy) = (resp.u(i, 2 + 2 * k), resp.u(i, 3 + 2 * k));
            a[0] += c[0] * fx - c[1] * fy;
            a[1] += c[1] * fx + c[0] * fy;
        }
        for axis in 0..2 {
            out.p[axis].push(p[axis]);
            out.v[axis].push(v[axis]);
            out.a[axis].push(a[axis] - al * be * p[axis] - al * v[axis]);
        }
    }
    Ok(out)
}

/// The affine map of a joined sequence with its angles fixed (SPEC.md §4): positions and
/// velocities at the output samples are `p0 + M theta` with the decision vector
/// `theta = (s^x_1, s^y_1, g_1, ..., s^x_K, s^y_K, g_K)`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Affine {
    /// Output times, s.
    pub t: Vec<f64>,
    /// Start times of the primitives, s.
    pub t0: Vec<f64>,
    /// Number of decision variables.
    pub n: usize,
    /// Offset of each primitive's block in `theta` (`s^x`, then `s^y`, then `g`).
    pub offsets: Vec<usize>,
    /// `p0[i] = [x, y]` at output `i` (theta = 0).
    pub p0: Vec<[f64; 2]>,
    /// `v0[i]` likewise for the velocities.
    pub v0: Vec<[f64; 2]>,
    /// `mx[i * n + col]`: d x_i / d theta_col; `my` likewise.
    pub mx: Vec<f64>,
    /// d y_i / d theta.
    pub my: Vec<f64>,
    /// Velocity sensitivities, x.
    pub mvx: Vec<f64>,
    /// Velocity sensitivities, y.
    pub mvy: Vec<f64>,
    /// A continued sequence's eliminated goal knot as a function of `theta`
    /// ([`Basis::continued`]); None otherwise.
    pub tie: Option<Tie>,
}

/// The goal knot that a continued sequence ([`Basis::continued`]) determines from the rest of
/// its decision vector, so that the acceleration at the continuation is the executed one:
/// `g = c0 + (cx, cy) theta`.
#[derive(Clone, Debug, PartialEq)]
pub struct Tie {
    /// The knot of the goal function (0: the sequence's origin, k: entry k-1's goal) in the
    /// whole sequence's numbering.
    pub knot: usize,
    /// Its value at `theta = 0`, m.
    pub c0: [f64; 2],
    /// `d g_x / d theta`.
    pub cx: Vec<f64>,
    /// `d g_y / d theta`.
    pub cy: Vec<f64>,
    /// The target its goal regulariser pulls it to (None for the origin, which has none).
    pub target: Option<[f64; 2]>,
}

impl Tie {
    /// The knot's value at `theta`.
    pub fn at(&self, theta: &[f64]) -> [f64; 2] {
        let dot = |m: &[f64]| -> f64 { m.iter().zip(theta).map(|(a, b)| a * b).sum() };
        [self.c0[0] + dot(&self.cx), self.c0[1] + dot(&self.cy)]
    }
}

impl Affine {
    /// Positions `p0 + M theta` at every output.
    pub fn positions(&self, theta: &[f64]) -> Vec<[f64; 2]> {
        (0..self.t.len())
            .map(|i| {
                let row = &self.mx[i * self.n..(i + 1) * self.n];
                let rowy = &self.my[i * self.n..(i + 1) * self.n];
                let x: f64 = row.iter().zip(theta).map(|(a, b)| a * b).sum();
                let y: f64 = rowy.iter().zip(theta).map(|(a, b)| a * b).sum();
                [self.p0[i][0] + x, self.p0[i][1] + y]
            })
            .collect()
    }

    /// Velocities `v0 + M_v theta` at every output.
    pub fn velocities(&self, theta: &[f64]) -> Vec<[f64; 2]> {
        let n = self.n;
        let dot = |m: &[f64], i: usize| -> f64 {
            m[i * n..(i + 1) * n]
                .iter()
                .zip(theta)
                .map(|(a, b)| a * b)
                .sum()
        };
        (0..self.t.len())
            .map(|i| {
                [
                    self.v0[i][0] + dot(&self.mvx, i),
                    self.v0[i][1] + dot(&self.mvy, i),
                ]
            })
            .collect()
    }
}

/// The decision vector of a sequence's entries (their `s` and goals).
pub fn theta_of(entries: &[Entry]) -> Vec<f64> {
    let mut th = vec![];
    for e in entries {
        th.extend(&e.s_x);
        th.extend(&e.s_y);
        th.extend(e.goal);
    }
    th
}

/// Builds the affine map of the sequence at the angles `deltas` with the same integrator as
/// [`join`]: one scalar response per basis shape and axis of every primitive, one per goal
/// knot, and the start state ([`Basis::new`] then [`Basis::affine`]).
pub fn affine(
    start: &Start,
    entries: &[Entry],
    deltas: &[f64],
    h: f64,
    settings: &JoinSettings,
    integrator: &Integrator,
) -> Result<Affine, JoinError> {
    Ok(Basis::new(entries, h, settings, integrator)?.affine(start, deltas))
}

/// The integrated responses of a sequence that depend only on its types, durations, output
/// interval and join settings, not on the start state, `s`, goals or angles: the unit start
/// (position and velocity), one unit goal hat per knot, and one response per basis shape and
/// axis of every primitive. Every affine map ([`Basis::affine`]) and every joined output
/// ([`Basis::join`]) of such a sequence is a linear combination of them, so a planner that
/// keeps a `Basis` integrates nothing more for new starts, parameters or angles.
#[derive(Clone, Debug)]
pub struct Basis {
    resp: Response,
    times: Vec<f64>,
    t0: Vec<f64>,
    /// `J` of each primitive.
    js: Vec<usize>,
    offsets: Vec<usize>,
    n: usize,
    h: f64,
    alpha: f64,
    beta: f64,
    /// What a continued basis adds ([`Basis::continued`]); None for a sequence's own.
    cont: Option<Box<Continued>>,
}

/// The parts of a continued basis ([`Basis::continued`]) beyond its channels.
#[derive(Clone, Debug)]
struct Continued {
    /// The first entry's angle, held from the running sequence.
    first_angle: f64,
    /// Per sample and axis: position, velocity and input of what the decision vector does not
    /// hold (the executed state, the ended primitives, the held knots).
    x: Vec<[f64; 2]>,
    v: Vec<[f64; 2]>,
    u: Vec<[f64; 2]>,
    /// The eliminated knot: its number, value at `theta = 0`, the channels' weights in it (laid
    /// out as the channels) and its target.
    knot: usize,
    c0: [f64; 2],
    weights: Vec<f64>,
    target: Option<[f64; 2]>,
    /// The whole sequence's entry this basis' first entry is.
    first: usize,
}

/// What continues a running sequence at one of its output samples ([`Basis::continued`]).
#[derive(Clone, Copy, Debug)]
pub struct Continuation<'c, 'a> {
    /// Where the running sequence's goal function starts (its knot 0: the first start
    /// position), m.
    pub origin: [f64; 2],
    /// The running sequence's entries with their `s` and goals (those that ended are held at
    /// theirs).
    pub entries: &'c [Entry<'a>],
    /// Their targets (the goal regulariser's, for the eliminated knot).
    pub targets: &'c [[f64; 2]],
    /// Their angles, rad.
    pub deltas: &'c [f64],
    /// The output sample it continues from.
    pub at: usize,
    /// The executed position, velocity and acceleration there.
    pub state: [[f64; 2]; 3],
}

impl Basis {
    /// Integrates the basis of `entries` (their types and durations; `s` and goals are not
    /// read) sampled every `h`.
    pub fn new(
        entries: &[Entry],
        h: f64,
        settings: &JoinSettings,
        integrator: &Integrator,
    ) -> Result<Basis, JoinError> {
        check_entries(entries, h)?;
        let unit = Start {
            pos: [0.0, 0.0],
            vel: [0.0, 0.0],
            heading: 0.0,
        };
        let mut sys = system(
            &unit,
            entries,
            h,
            settings,
            integrator,
            GoalChannels::Unit,
            |e| {
                e.ty.shape
                    .w_x
                    .iter()
                    .chain(&e.ty.shape.w_y)
                    .cloned()
                    .collect()
            },
        );
        sys.init[0] = [1.0, 0.0];
        sys.init[1] = [0.0, 1.0];
        let resp = sys.run(integrator);
        let mut offsets = vec![];
        let mut n = 0;
        for e in entries {
            offsets.push(n);
            n += 2 * e.ty.j() + 2;
        }
        Ok(Basis {
            resp,
            times: sys.times,
            t0: sys.t0,
            js: entries.iter().map(|e| e.ty.j()).collect(),
            offsets,
            n,
            h,
            alpha: sys.alpha,
            beta: sys.beta,
            cont: None,
        })
    }

    /// The basis of a running sequence continued from its output sample `c.at`: SPEC.md §3's
    /// joined system unchanged (every primitive's phase, kernels, gate and goal function as
    /// they are), its state there the executed one. The system is linear, so the continuation
    /// is each channel's response from a zero state at `c.at` (its own response less the free
    /// response, [`crate::model::dynamics::free_response`], to its state there) plus the free
    /// response to the executed state. Its entries are the sequence's from the one running at
    /// `c.at` on (that is the last starting at or before it): their `s` and goals are the
    /// decision vector, the first one's angle is held at `c.deltas`', and the ended entries and
    /// the knots before the running segment are held at their values in `c`. It is sampled from
    /// `c.at` on, at times `0, h, ...` from there (its entries' start times are relative to it,
    /// the first one's not after 0).
    ///
    /// The acceleration at `c.at` is the executed one for every decision vector: of the running
    /// segment's two goal knots, the one with the larger weight there (at least 1/2; in the
    /// first segment always its goal, since the origin is held at the start position) is not
    /// free but the affine function of the rest that makes it so (the equality eliminated,
    /// [`Affine::tie`], [`Basis::tie`]); when that knot is the running entry's own goal, its
    /// column of the decision vector has no effect.
    pub fn continued(&self, c: &Continuation) -> Result<Basis, JoinError> {
        self.fits(c.entries)?;
        let kk = self.js.len();
        let nt = self.times.len();
        let i0 = c.at;
        if self.cont.is_some() || i0 + 1 >= nt || c.deltas.len() != kk || c.targets.len() != kk {
            return Err(JoinError::Mismatch {
                what: format!(
                    "a continuation at output sample {i0} of {nt}, with {} angles and {} targets for {kk} entries (of a sequence's own basis)",
                    c.deltas.len(),
                    c.targets.len()
                ),
            });
        }
        let tau = self.times[i0];
        let r0 = self
            .t0
            .iter()
            .rposition(|&t| t <= tau + 1e-9 * self.h)
            .unwrap_or(0);
        let (al, ab) = (self.alpha, self.alpha * self.beta);
        let src = &self.resp;
        let knot_ch = |q: usize| if q == 0 { 0 } else { 1 + q };
        let mut shapes_at = Vec::with_capacity(kk);
        let mut ch = 2 + kk;
        for &j in &self.js {
            shapes_at.push(ch);
            ch += 2 * j;
        }
        // The running segment's knots' weights there: their inputs are alpha beta hat. The
        // origin is never eliminated: the sequence's own plan holds it at the start position,
        // where every goal is free, so that the continuation's plans are a subset of the
        // running sequence's (a step reproduces the running plan).
        let j = if r0 == 0 || src.u(i0, knot_ch(r0 + 1)) >= src.u(i0, knot_ch(r0)) {
            r0 + 1
        } else {
            r0
        };
        let cj = knot_ch(j);
        if src.u(i0, cj) < 1e-9 * ab {
            return Err(JoinError::Mismatch {
                what: format!(
                    "a continuation at the sequence's start (output sample {i0}): plan it instead"
                ),
            });
        }
        let kappa = 1.0 / src.u(i0, cj);
        // Each sample's free responses to a unit position and a unit velocity at `i0`.
        let free: Vec<[(f64, f64); 2]> = (i0..nt)
            .map(|i| {
                let s = self.times[i] - tau;
                [
                    crate::model::dynamics::free_response(al, 1.0, 0.0, 0.0, s),
                    crate::model::dynamics::free_response(al, 0.0, 1.0, 0.0, s),
                ]
            })
            .collect();
        // Channel `ch`'s response from a zero state at `i0` (position, velocity, input).
        let zero_state = |i: usize, ch: usize| -> [f64; 3] {
            let [(pp, pv), (vp, vv)] = free[i - i0];
            let (x0, v0) = (src.x(i0, ch), src.v(i0, ch));
            [
                src.x(i, ch) - pp * x0 - vp * v0,
                src.v(i, ch) - pv * x0 - vv * v0,
                src.u(i, ch),
            ]
        };
        // ... with the eliminated knot's part that keeps the acceleration there.
        let z = |i: usize, ch: usize| -> [f64; 3] {
            let (a, b) = (zero_state(i, ch), zero_state(i, cj));
            let w = kappa * src.u(i0, ch);
            [a[0] - w * b[0], a[1] - w * b[1], a[2] - w * b[2]]
        };
        // The new channels: none for the start (the executed state is held), the free knots'
        // and the planned entries' shapes.
        let kn = kk - r0;
        let mut map: Vec<Option<usize>> = vec![None, None];
        map.extend((0..kn).map(|k| (r0 + k + 1 != j).then_some(knot_ch(r0 + k + 1))));
        for (&at, &jn) in shapes_at.iter().zip(&self.js).skip(r0) {
            map.extend((0..2 * jn).map(|jj| Some(at + jj)));
        }
        let nch = map.len();
        let n_out = nt - i0;
        let mut resp = Response {
            channels: nch,
            x: vec![0.0; n_out * nch],
            v: vec![0.0; n_out * nch],
            u: vec![0.0; n_out * nch],
        };
        let [p, v, a] = c.state;
        let mut cont = Continued {
            first_angle: c.deltas[r0],
            x: Vec::with_capacity(n_out),
            v: Vec::with_capacity(n_out),
            u: Vec::with_capacity(n_out),
            knot: j,
            c0: [0.0; 2],
            weights: map
                .iter()
                .map(|m| m.map_or(0.0, |ch| -kappa * src.u(i0, ch)))
                .collect(),
            target: j.checked_sub(1).map(|k| c.targets[k]),
            first: r0,
        };
        // The held part as (value per axis, channel): knots up to the running segment's start,
        // and the ended entries' rotated forcing.
        let mut held: Vec<([f64; 2], usize)> = (0..=r0)
            .filter(|&q| q != j)
            .map(|q| {
                let g = if q == 0 {
                    c.origin
                } else {
                    c.entries[q - 1].goal
                };
                (g, knot_ch(q))
            })
            .collect();
        for (((e, d), &at), &jn) in c
            .entries
            .iter()
            .zip(c.deltas)
            .zip(&shapes_at)
            .zip(&self.js)
            .take(r0)
        {
            let (cs, sn) = (d.cos(), d.sin());
            for jj in 0..jn {
                held.push(([cs * e.s_x[jj], sn * e.s_x[jj]], at + jj));
                held.push(([-sn * e.s_y[jj], cs * e.s_y[jj]], at + jn + jj));
            }
        }
        // The executed state's weight on the eliminated knot's response.
        let drive = [
            kappa * (a[0] + ab * p[0] + al * v[0]),
            kappa * (a[1] + ab * p[1] + al * v[1]),
        ];
        let mut c0 = drive;
        for (g, ch) in &held {
            let w = kappa * src.u(i0, *ch);
            c0[0] -= w * g[0];
            c0[1] -= w * g[1];
        }
        cont.c0 = c0;
        for i in i0..nt {
            let o = (i - i0) * nch;
            for (k, m) in map.iter().enumerate() {
                if let Some(ch) = m {
                    let [x, vv, u] = z(i, *ch);
                    resp.x[o + k] = x;
                    resp.v[o + k] = vv;
                    resp.u[o + k] = u;
                }
            }
            let [(pp, pv), (vp, vv)] = free[i - i0];
            let e = zero_state(i, cj);
            let mut sum = [[0.0; 2]; 3];
            for axis in 0..2 {
                sum[0][axis] = pp * p[axis] + vp * v[axis] + drive[axis] * e[0];
                sum[1][axis] = pv * p[axis] + vv * v[axis] + drive[axis] * e[1];
                sum[2][axis] = drive[axis] * e[2];
            }
            for (g, ch) in &held {
                let zc = z(i, *ch);
                for (part, zv) in sum.iter_mut().zip(zc) {
                    part[0] += g[0] * zv;
                    part[1] += g[1] * zv;
                }
            }
            cont.x.push(sum[0]);
            cont.v.push(sum[1]);
            cont.u.push(sum[2]);
        }
        let js = self.js[r0..].to_vec();
        let mut offsets = vec![];
        let mut n = 0;
        for &jn in &js {
            offsets.push(n);
            n += 2 * jn + 2;
        }
        Ok(Basis {
            resp,
            times: (0..n_out).map(|i| i as f64 * self.h).collect(),
            t0: self.t0[r0..].iter().map(|t| t - tau).collect(),
            js,
            offsets,
            n,
            h: self.h,
            alpha: self.alpha,
            beta: self.beta,
            cont: Some(Box::new(cont)),
        })
    }

    /// A continued basis' first entry in the whole sequence's numbering and its eliminated goal
    /// knot (0: the origin, k: entry k-1's goal), see [`Basis::continued`]; None for a
    /// sequence's own basis.
    pub fn continued_from(&self) -> Option<(usize, usize)> {
        self.cont.as_ref().map(|c| (c.first, c.knot))
    }

    /// A continued basis' eliminated knot as a function of the decision vector at the angles
    /// `deltas` ([`Basis::continued`]); None for a sequence's own basis.
    pub fn tie(&self, start: &Start, deltas: &[f64]) -> Option<Tie> {
        let c = self.cont.as_ref()?;
        let (mut cx, mut cy) = (vec![0.0; self.n], vec![0.0; self.n]);
        let rot = self.rotations(start, deltas);
        self.row(start, &rot, &|ch| c.weights[ch], &mut cx, &mut cy);
        Some(Tie {
            knot: c.knot,
            c0: c.c0,
            cx,
            cy,
            target: c.target,
        })
    }

    /// The held part of a continued basis at sample `i`: position, velocity, input.
    fn held(&self, i: usize) -> [[f64; 2]; 3] {
        match &self.cont {
            Some(c) => [c.x[i], c.v[i], c.u[i]],
            None => [[0.0; 2]; 3],
        }
    }

    /// Number of output samples.
    pub fn samples(&self) -> usize {
        self.times.len()
    }

    /// The primitives' start times on the output clock, s (a continued sequence's first one
    /// started before its first sample: negative).
    pub fn start_times(&self) -> &[f64] {
        &self.t0
    }

    /// The output interval, s.
    pub fn dt(&self) -> f64 {
        self.h
    }

    /// Whether `entries` fit this basis (count and `J` of each; the caller keys bases by
    /// type and duration).
    fn fits(&self, entries: &[Entry]) -> Result<(), JoinError> {
        if entries.len() != self.js.len()
            || entries.iter().zip(&self.js).any(|(e, &j)| e.ty.j() != j)
        {
            return Err(JoinError::Mismatch {
                what: "the types and durations of the basis they are combined with".into(),
            });
        }
        Ok(())
    }

    /// The affine map (positions and velocities `p0 + M theta`) from `start` at the angles
    /// `deltas` (one per entry; the first entry's angle is always `start.heading`, so
    /// `deltas[0]` is not read).
    pub fn affine(&self, start: &Start, deltas: &[f64]) -> Affine {
        let (n, nt) = (self.n, self.times.len());
        let mut a = Affine {
            t: self.times.clone(),
            t0: self.t0.clone(),
            n,
            offsets: self.offsets.clone(),
            p0: Vec::with_capacity(nt),
            v0: Vec::with_capacity(nt),
            mx: vec![0.0; nt * n],
            my: vec![0.0; nt * n],
            mvx: vec![0.0; nt * n],
            mvy: vec![0.0; nt * n],
            tie: None,
        };
        let rot = self.rotations(start, deltas);
        let resp = &self.resp;
        for i in 0..nt {
            let r = i * n..(i + 1) * n;
            let [hx, hv, _] = self.held(i);
            let (mx, my) = (&mut a.mx[r.clone()], &mut a.my[r.clone()]);
            let p0 = self.row(start, &rot, &|ch| resp.x(i, ch), mx, my);
            a.p0.push([p0[0] + hx[0], p0[1] + hx[1]]);
            let (mvx, mvy) = (&mut a.mvx[r.clone()], &mut a.mvy[r]);
            let v0 = self.row(start, &rot, &|ch| resp.v(i, ch), mvx, mvy);
            a.v0.push([v0[0] + hv[0], v0[1] + hv[1]]);
        }
        a.tie = self.tie(start, deltas);
        a
    }

    /// The first entry's angle: the start heading, or a continued basis' held angle.
    fn first_angle(&self, start: &Start) -> f64 {
        self.cont.as_ref().map_or(start.heading, |c| c.first_angle)
    }

    /// `(cos, sin)` of each primitive's angle (the first is [`Basis::first_angle`]).
    fn rotations(&self, start: &Start, deltas: &[f64]) -> Vec<(f64, f64)> {
        (0..self.js.len())
            .map(|k| {
                let first = self.first_angle(start);
                let d = match k {
                    0 => first,
                    _ => deltas.get(k).copied().unwrap_or(first),
                };
                (d.cos(), d.sin())
            })
            .collect()
    }

    /// One sample's row of the affine map from the channels' responses `at(channel)` (positions
    /// or velocities) at the rotations `rot`: its `d / d theta` into `mx`, `my` (zeroed), and
    /// its value at `theta = 0`.
    fn row(
        &self,
        start: &Start,
        rot: &[(f64, f64)],
        at: &dyn Fn(usize) -> f64,
        mx: &mut [f64],
        my: &mut [f64],
    ) -> [f64; 2] {
        let (p, v) = (start.pos, start.vel);
        let (xp, xv) = (at(0), at(1));
        let mut ch = 2 + self.js.len();
        for (k, &(c, s)) in rot.iter().enumerate() {
            let (j, o) = (self.js[k], self.offsets[k]);
            for jj in 0..j {
                // s^x_kj rotates the local x forcing: (c, s); s^y_kj the local y: (-s, c).
                let (fx, fy) = (at(ch + jj), at(ch + j + jj));
                mx[o + jj] = c * fx;
                my[o + jj] = s * fx;
                mx[o + j + jj] = -s * fy;
                my[o + j + jj] = c * fy;
            }
            ch += 2 * j;
            let h = at(2 + k);
            mx[o + 2 * j] = h;
            my[o + 2 * j + 1] = h;
        }
        [p[0] * xp + v[0] * xv, p[1] * xp + v[1] * xv]
    }

    /// The affine map's position row at sample `i` (`p0`, `d x / d theta`, `d y / d theta`)
    /// from `start` at the angles `deltas`, without the rest of the map.
    pub fn position_row(
        &self,
        start: &Start,
        deltas: &[f64],
        i: usize,
    ) -> ([f64; 2], Vec<f64>, Vec<f64>) {
        let (mut mx, mut my) = (vec![0.0; self.n], vec![0.0; self.n]);
        let rot = self.rotations(start, deltas);
        let p0 = self.row(start, &rot, &|ch| self.resp.x(i, ch), &mut mx, &mut my);
        let hx = self.held(i)[0];
        ([p0[0] + hx[0], p0[1] + hx[1]], mx, my)
    }

    /// The positions `p0 + M theta` at every sample from `start` at the angles `deltas` held
    /// fixed, without building the map (the positions of [`Basis::join`] with `fixed_angles`
    /// for the entries whose `s` and goals `theta` holds).
    pub fn positions(&self, start: &Start, deltas: &[f64], theta: &[f64]) -> Vec<[f64; 2]> {
        let rot = self.rotations(start, deltas);
        let (p, v) = (start.pos, start.vel);
        (0..self.times.len())
            .map(|i| {
                let at = |ch: usize| self.resp.x(i, ch);
                let hx = self.held(i)[0];
                let mut q = [
                    hx[0] + p[0] * at(0) + v[0] * at(1),
                    hx[1] + p[1] * at(0) + v[1] * at(1),
                ];
                let mut ch = 2 + self.js.len();
                for (k, &(c, s)) in rot.iter().enumerate() {
                    let (j, o) = (self.js[k], self.offsets[k]);
                    let (mut fx, mut fy) = (0.0, 0.0);
                    for jj in 0..j {
                        fx += theta[o + jj] * at(ch + jj);
                        fy += theta[o + j + jj] * at(ch + j + jj);
                    }
                    ch += 2 * j;
                    let h = at(2 + k);
                    q[0] += c * fx - s * fy + theta[o + 2 * j] * h;
                    q[1] += s * fx + c * fy + theta[o + 2 * j + 1] * h;
                }
                q
            })
            .collect()
    }

    /// The proposed joining ([`join`]) of `entries` (their `s` and goals) from `start`, as the
    /// same linear combination of the basis responses that [`join`] integrates directly: equal
    /// to it to round-off, with no integration.
    pub fn join(
        &self,
        start: &Start,
        entries: &[Entry],
        initial: &[f64],
        settings: &JoinSettings,
    ) -> Result<Joined, JoinError> {
        check_entries(entries, self.h)?;
        self.fits(entries)?;
        let kk = self.js.len();
        let nt = self.times.len();
        let src = &self.resp;
        let ch = 2 + 2 * kk;
        let mut r = Response {
            channels: ch,
            x: vec![0.0; nt * ch],
            v: vec![0.0; nt * ch],
            u: vec![0.0; nt * ch],
        };
        let (p, v) = (start.pos, start.vel);
        for i in 0..nt {
            let (si, di) = (i * src.channels, i * ch);
            let held = self.held(i);
            for ((from, to), hd) in [(&src.x, &mut r.x), (&src.v, &mut r.v), (&src.u, &mut r.u)]
                .into_iter()
                .zip(held)
            {
                let row = &from[si..si + src.channels];
                let out = &mut to[di..di + ch];
                // Goal and start per axis (and a continued basis' held part).
                for axis in 0..2 {
                    let mut g = hd[axis] + p[axis] * row[0] + v[axis] * row[1];
                    for (k, e) in entries.iter().enumerate() {
                        g += e.goal[axis] * row[2 + k];
                    }
                    out[axis] = g;
                }
                // Each primitive's local forcing: its s times the basis shapes' responses.
                let mut c = 2 + kk;
                for (k, e) in entries.iter().enumerate() {
                    let j = self.js[k];
                    let fx: f64 = e.s_x.iter().zip(&row[c..c + j]).map(|(a, b)| a * b).sum();
                    let fy: f64 = e
                        .s_y
                        .iter()
                        .zip(&row[c + j..c + 2 * j])
                        .map(|(a, b)| a * b)
                        .sum();
                    out[2 + 2 * k] = fx;
                    out[3 + 2 * k] = fy;
                    c += 2 * j;
                }
            }
        }
        angles_and_output(
            self.first_angle(start),
            &r,
            &self.t0,
            &self.times,
            self.h,
            initial,
            settings,
            [self.alpha, self.beta],
        )
    }
}
