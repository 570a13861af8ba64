//! The primitive's equations (SPEC.md §1): gate, goal function, kernels and forcing term of one
//! motion primitive, per degree of freedom, as small pure functions.
//!
//! Learning ([`crate::learn`]), regeneration ([`super::regen`]) and joining call these;
//! nothing else re-derives them. Times are in seconds; the kernels live on the normalised time
//! `u = t / T`, so they stretch with the duration `T`.

use serde::{Deserialize, Serialize};

/// The logistic function `sigma(u) = 1 / (1 + e^-u)`.
#[inline]
pub fn sigmoid(u: f64) -> f64 {
    // Beyond 40, e^-u < 4.3e-18 is below half an ulp of 1: the result is exactly 1.
    if u > 40.0 {
        return 1.0;
    }
    1.0 / (1.0 + (-u).exp())
}

/// The gate (canonical system) `z(t) = sigma(alpha_z (T + m dt - t) / dt)`: the one gate
/// evaluator of the crate. Learning, regeneration and joining all evaluate the gate through a
/// `Gate`; the forcing term ([`Forcing`]) holds one.
///
/// `m` is the gate delay in samples: `m = 0` is the paper's gate (`z(T) = 1/2`), `m = 2` keeps
/// `z(T) = 0.9975` so that a moving vehicle does not brake at the end of its primitive. It is
/// evaluated as `sigma(k (at - t))` with `at = T + m dt` and `k = alpha_z / dt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    /// Where the gate is 1/2: `T + m dt`.
    at: f64,
    /// Its steepness `alpha_z / dt`.
    k: f64,
    /// Its time constant `dt / alpha_z`.
    scale: f64,
}

impl Gate {
    /// The gate of steepness `alpha_z` and delay `m` (samples) at the end `T` of a primitive
    /// (or of a joined sequence) sampled every `dt`.
    pub fn new(alpha_z: f64, m: f64, duration: f64, dt: f64) -> Self {
        Gate {
            at: duration + m * dt,
            k: alpha_z / dt,
            scale: dt / alpha_z,
        }
    }

    /// The gate of one primitive of duration `T` with its model's `alpha_z`, `m` and
    /// `dt = T / C`.
    pub fn of(model: &Model, duration: f64) -> Self {
        let dt = duration / model.samples as f64;
        Gate::new(model.alpha_z, model.gate_delay, duration, dt)
    }

    /// The model's gate with time counted in samples (`dt = 1`, `T = C`): `z` at sample `c` is
    /// `sigma(alpha_z (C + m - c))`, the same for every duration (learning's design matrix).
    pub fn in_samples(model: &Model) -> Self {
        Gate::new(model.alpha_z, model.gate_delay, model.samples as f64, 1.0)
    }

    /// `z(t)`.
    #[inline]
    pub fn z(&self, t: f64) -> f64 {
        sigmoid(self.k * (self.at - t))
    }

    /// Where the gate falls, for the integrator's step plan.
    pub fn fall(&self) -> crate::model::dynamics::GateFall {
        crate::model::dynamics::GateFall {
            at: self.at,
            scale: self.scale,
        }
    }
}

/// The gate `z(t)` of duration `T`, sample interval `dt`, steepness `alpha_z` and delay `m`
/// (samples), evaluated by [`Gate`]. For one-off values; repeated evaluation builds a `Gate`.
#[inline]
pub fn gate(t: f64, duration: f64, dt: f64, alpha_z: f64, m: f64) -> f64 {
    Gate::new(alpha_z, m, duration, dt).z(t)
}

/// The goal function `r(t) = b + (g - b) clamp(t / T, 0, 1)` (the paper's eq. 8 integrated).
#[inline]
pub fn goal(t: f64, b: f64, g: f64, duration: f64) -> f64 {
    b + (g - b) * (t / duration).clamp(0.0, 1.0)
}

/// The default kernel width: neighbouring kernels cross at half height, `p = 4 ln 2 (N - 1)^2`.
pub fn default_width(n: usize) -> f64 {
    let d = (n.max(2) - 1) as f64;
    4.0 * std::f64::consts::LN_2 * d * d
}

/// Evenly spaced kernel centres `mu_i = (i - 1) / (N - 1)`, i = 1..N, on the normalised time.
pub fn default_centres(n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![0.0];
    }
    (0..n).map(|i| i as f64 / (n - 1) as f64).collect()
}

/// Normalised kernels `psi_i(u) / sum_l psi_l(u)` with `psi_i(u) = exp(-p_i (u - mu_i)^2)`.
///
/// The exponents are shifted by their largest value before `exp`, which leaves the quotient
/// unchanged and keeps it finite at any `u` (far outside `[0, 1]` every `psi_i` underflows).
/// `out` must have the length of `mu`.
pub fn normalised_kernels(u: f64, mu: &[f64], p: &[f64], out: &mut [f64]) {
    debug_assert_eq!(mu.len(), p.len());
    debug_assert_eq!(mu.len(), out.len());
    let mut emax = f64::NEG_INFINITY;
    for ((o, &m), &w) in out.iter_mut().zip(mu).zip(p) {
        let d = u - m;
        *o = -w * d * d;
        emax = emax.max(*o);
    }
    let mut sum = 0.0;
    for o in out.iter_mut() {
        // Kernels below e^-40 of the largest change the normalised values by less than
        // 5e-18 each: skip their exp.
        let e = *o - emax;
        *o = if e < -40.0 { 0.0 } else { e.exp() };
        sum += *o;
    }
    let inv = 1.0 / sum;
    for o in out.iter_mut() {
        *o *= inv;
    }
}

/// A kernel set prepared for fast evaluation of [`normalised_kernels`].
///
/// For evenly spaced centres of one width (the default layout) the ratios to the nearest kernel
/// `i0` follow `psi_{i0+k+1} / psi_{i0+k} = r b_k` with `r = exp(2 p D (u - mu_i0))` and
/// `b_k = exp(-p D^2 (2k + 1))` (D the spacing), so one `exp` gives every kernel; the walk
/// outwards stops where the ratio falls below 1e-18. Any other layout uses the direct formula.
#[derive(Clone, Debug, PartialEq)]
pub struct Kernels {
    centres: Vec<f64>,
    widths: Vec<f64>,
    uniform: Option<Uniform>,
}

#[derive(Clone, Debug, PartialEq)]
struct Uniform {
    mu0: f64,
    spacing: f64,
    /// `1 / spacing`.
    inv_spacing: f64,
    /// `2 p D`.
    two_pd: f64,
    width: f64,
    /// `b_k = exp(-p D^2 (2k + 1))`, k = 0..N-1.
    b: Vec<f64>,
}

impl Kernels {
    /// Prepares centres and widths (of equal length, at least one).
    pub fn new(centres: &[f64], widths: &[f64]) -> Self {
        let n = centres.len();
        let mut uniform = None;
        if n >= 2 {
            let d = (centres[n - 1] - centres[0]) / (n - 1) as f64;
            let even = d > 0.0
                && centres
                    .iter()
                    .enumerate()
                    .all(|(i, &c)| (c - (centres[0] + i as f64 * d)).abs() <= 1e-12 * d.max(1.0));
            let same = widths.iter().all(|&w| w == widths[0]);
            if even && same {
                let p = widths[0];
                uniform = Some(Uniform {
                    mu0: centres[0],
                    spacing: d,
                    inv_spacing: 1.0 / d,
                    two_pd: 2.0 * p * d,
                    width: p,
                    b: (0..n)
                        .map(|k| (-p * d * d * (2 * k + 1) as f64).exp())
                        .collect(),
                });
            }
        }
        Kernels {
            centres: centres.to_vec(),
            widths: widths.to_vec(),
            uniform,
        }
    }

    /// Number of kernels.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Normalised kernels at normalised time `u` (as [`normalised_kernels`]).
    pub fn eval(&self, u: f64, out: &mut [f64]) {
        let w = self.eval_window(u, out);
        out[..w.start].iter_mut().for_each(|o| *o = 0.0);
        out[w.end..].iter_mut().for_each(|o| *o = 0.0);
    }

    /// Normalised kernels at `u`, written only inside the returned window of indices: every
    /// kernel outside it is below 1e-18 of the largest and counts as 0. Entries of `out` outside
    /// the window are left as they were.
    pub fn eval_window(&self, u: f64, out: &mut [f64]) -> std::ops::Range<usize> {
        let (win, _) = self.eval_raw(u, out);
        let sum: f64 = out[win.clone()].iter().sum();
        let inv = 1.0 / sum;
        for o in &mut out[win.clone()] {
            *o *= inv;
        }
        win
    }

    /// Unnormalised kernels at `u` relative to the largest one, `psi_i / psi_max`, written
    /// inside the returned window (as [`Kernels::eval_window`]), and `ln psi_max`. Joined
    /// sequences combine several sets with these before one normalisation.
    pub fn eval_raw(&self, u: f64, out: &mut [f64]) -> (std::ops::Range<usize>, f64) {
        let Some(un) = &self.uniform else {
            let mut emax = f64::NEG_INFINITY;
            for ((o, &m), &w) in out.iter_mut().zip(&self.centres).zip(&self.widths) {
                let d = u - m;
                *o = -w * d * d;
                emax = emax.max(*o);
            }
            for o in out.iter_mut() {
                let e = *o - emax;
                *o = if e < -40.0 { 0.0 } else { e.exp() };
            }
            return (0..out.len(), emax);
        };
        let n = out.len();
        // Nearest kernel; `(v + 0.5) as usize` rounds for v > 0 (and saturates), NaN and
        // v <= 0 give the first kernel.
        let v = (u - un.mu0) * un.inv_spacing;
        let i0 = if v > 0.0 {
            ((v + 0.5) as usize).min(n - 1)
        } else {
            0
        };
        let d0 = u - (un.mu0 + i0 as f64 * un.spacing);
        let r = (un.two_pd * d0).exp();
        let rinv = 1.0 / r;
        let (below, above) = out.split_at_mut(i0);
        above[0] = 1.0;
        let mut term = 1.0;
        let mut hi = i0 + 1;
        for (o, bk) in above[1..].iter_mut().zip(&un.b) {
            term *= r * bk;
            if term < 1e-18 {
                break;
            }
            *o = term;
            hi += 1;
        }
        term = 1.0;
        let mut lo = i0;
        for (o, bk) in below.iter_mut().rev().zip(&un.b) {
            term *= rinv * bk;
            if term < 1e-18 {
                break;
            }
            *o = term;
            lo -= 1;
        }
        (lo..hi, -un.width * d0 * d0)
    }
}

/// The narrowest kernel's standard deviation on the normalised time, `1 / sqrt(2 max p_i)`.
pub fn kernel_sigma(p: &[f64]) -> f64 {
    let pmax = p.iter().copied().fold(0.0_f64, f64::max);
    1.0 / (2.0 * pmax).sqrt()
}

/// The constants of one primitive type's equations, stored with each learned type and never
/// hard-wired in code (SPEC.md §1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Spring stiffness `alpha` of the transformation system, 1/s.
    pub alpha: f64,
    /// `beta`; primo's integrator requires critical damping, `beta = alpha / 4`.
    pub beta: f64,
    /// Gate steepness `alpha_z`.
    pub alpha_z: f64,
    /// Forcing amplitude `alpha_w`.
    pub alpha_w: f64,
    /// Gate delay `m`, in samples of `dt = T / C`.
    pub gate_delay: f64,
    /// Samples per primitive `C` (the paper's 100); the sample interval is `dt = T / C`.
    pub samples: usize,
    /// Kernel centres `mu_i` on the normalised time `t / T`.
    pub centres: Vec<f64>,
    /// Kernel widths `p_i`.
    pub widths: Vec<f64>,
}

impl Default for Model {
    /// SPEC.md's defaults: `alpha = 6`, `beta = alpha / 4`, `alpha_z = 3`, `alpha_w = 1`,
    /// gate delay `m = 2`, `C = 100`, `N = 20` kernels crossing at half height.
    fn default() -> Self {
        Model::new(6.0, 3.0, 1.0, 2.0, 100, 20)
    }
}

impl Model {
    /// A critically damped model with `n` evenly spaced kernels of the default width.
    pub fn new(
        alpha: f64,
        alpha_z: f64,
        alpha_w: f64,
        gate_delay: f64,
        samples: usize,
        n: usize,
    ) -> Self {
        Model {
            alpha,
            beta: alpha / 4.0,
            alpha_z,
            alpha_w,
            gate_delay,
            samples,
            centres: default_centres(n),
            widths: vec![default_width(n); n],
        }
    }

    /// Number of kernels `N`.
    pub fn kernels(&self) -> usize {
        self.centres.len()
    }

    /// Checks that every constant is usable; `Err` names the first field that is not.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be a positive finite number, got {v}"))
            }
        };
        pos("alpha", self.alpha)?;
        pos("alpha_z", self.alpha_z)?;
        if !self.alpha_w.is_finite() || self.alpha_w == 0.0 {
            return Err(format!(
                "alpha_w must be finite and non-zero, got {}",
                self.alpha_w
            ));
        }
        if !self.beta.is_finite() || (self.beta - self.alpha / 4.0).abs() > 1e-12 * self.alpha {
            return Err(format!(
                "beta must equal alpha / 4 = {} (critical damping), got {}",
                self.alpha / 4.0,
                self.beta
            ));
        }
        if !self.gate_delay.is_finite() || self.gate_delay < 0.0 || self.gate_delay > 50.0 {
            return Err(format!(
                "gate_delay must be in [0, 50] samples, got {}",
                self.gate_delay
            ));
        }
        if self.samples < 4 || self.samples > 100_000 {
            return Err(format!(
                "samples must be in [4, 100000], got {}",
                self.samples
            ));
        }
        if self.centres.is_empty() {
            return Err("centres must hold at least one kernel".into());
        }
        if self.centres.len() != self.widths.len() {
            return Err(format!(
                "centres has {} entries but widths has {}",
                self.centres.len(),
                self.widths.len()
            ));
        }
        for (i, &c) in self.centres.iter().enumerate() {
            if !c.is_finite() {
                return Err(format!("centres[{i}] is not finite"));
            }
        }
        for (i, &w) in self.widths.iter().enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(format!("widths[{i}] must be positive and finite, got {w}"));
            }
        }
        Ok(())
    }

    /// The gate of a primitive of duration `T` at time `t` (its own `alpha_z`, `C` and `m`).
    #[inline]
    pub fn gate(&self, t: f64, duration: f64) -> f64 {
        Gate::of(self, duration).z(t)
    }

    /// Where the gate of a primitive of duration `T` falls (for the integrator's step plan).
    pub fn gate_fall(&self, duration: f64) -> crate::model::dynamics::GateFall {
        Gate::of(self, duration).fall()
    }

    /// Normalised kernels at time `t` of a primitive of duration `T` (the direct formula).
    #[inline]
    pub fn kernels_at(&self, t: f64, duration: f64, out: &mut [f64]) {
        normalised_kernels(t / duration, &self.centres, &self.widths, out);
    }

    /// The kernel set prepared for fast evaluation.
    pub fn kernel_set(&self) -> Kernels {
        Kernels::new(&self.centres, &self.widths)
    }
}

/// Basis shapes `phi_j = sum_i w_ji psi_i / sum_i psi_i` from normalised kernels `k` and weights
/// `w` (J rows of N), written to `out` (J values).
#[inline]
pub fn basis(k: &[f64], w: &[Vec<f64>], out: &mut [f64]) {
    for (o, wj) in out.iter_mut().zip(w) {
        *o = wj.iter().zip(k).map(|(a, b)| a * b).sum();
    }
}

/// Combined kernel weights `sum_j s_j w_ji` (`n` values, one per kernel) of the weight rows `w`
/// (J rows of N) and the fine-tuning parameters `s`:
/// `sum_j s_j phi_j = sum_i (sum_j s_j w_ji) psi_i / sum psi`.
pub fn combine(w: &[Vec<f64>], s: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n];
    for (wj, sj) in w.iter().zip(s) {
        for (o, v) in out.iter_mut().zip(wj) {
            *o += sj * v;
        }
    }
    out
}

/// One primitive's part of a [`Forcing`]: its kernel set on its own time window
/// `[t0, t0 + T]`, its `alpha_w`, and kernel weight rows, one output channel each (combined
/// weights `sum_j s_j w_j` give the forcing of one axis; a basis row `w_j` gives `phi_j`'s part).
#[derive(Clone, Debug)]
pub struct ForcingGroup {
    kernels: Kernels,
    t0: f64,
    duration: f64,
    /// `1 / duration`.
    inv_duration: f64,
    /// Outside `[t0 - reach, t0 + duration + reach]` the group is skipped (infinite: never).
    reach: f64,
    alpha_w: f64,
    rows: Vec<Vec<f64>>,
}

impl ForcingGroup {
    /// A group of kernels starting at `t0` with duration `T`; every row has one weight per
    /// kernel.
    pub fn new(
        kernels: Kernels,
        t0: f64,
        duration: f64,
        alpha_w: f64,
        rows: Vec<Vec<f64>>,
    ) -> Self {
        ForcingGroup {
            kernels,
            t0,
            duration,
            inv_duration: 1.0 / duration,
            reach: f64::INFINITY,
            alpha_w,
            rows,
        }
    }

    /// Skips the group at times more than `reach` outside its window: the caller guarantees
    /// that every kernel of it is negligible there against the group that holds the time.
    pub fn with_reach(mut self, reach: f64) -> Self {
        self.reach = reach;
        self
    }

    /// Number of weight rows (output channels).
    pub fn rows(&self) -> usize {
        self.rows.len()
    }

    /// Number of kernels.
    pub fn kernels(&self) -> usize {
        self.kernels.len()
    }
}

/// The forcing term `f(t) = alpha_w z(t) sum_j s_j phi_j(t)` (SPEC.md §1 eq. 9): the one
/// forcing evaluator of the crate, called by regeneration (one primitive, [`Forcing::primitive`])
/// and joining (SPEC.md §3: every primitive's kernels with one normalisation over the whole
/// sequence and one gate, [`Forcing::new`]). Learning fits the weights of the same term through
/// its design matrix `z(t_c) psi_i(t_c) / sum psi`, built from [`Gate`] and [`normalised_kernels`].
///
/// For output channel `r` of group `k`: `f_kr(t) = alpha_w_k z(t) sum_i psi_ki(t) w_kri /
/// sum_l sum_i psi_li(t)`. Kernels are evaluated by [`Kernels::eval_raw`], relative to each
/// group's largest; groups are then scaled to a common reference (a lone group needs no `exp`).
#[derive(Clone, Debug)]
pub struct Forcing {
    groups: Vec<ForcingGroup>,
    gate: Gate,
    /// Per group: kernel values at the current time.
    buf: Vec<Vec<f64>>,
    /// Per group: `sum psi` and `sum psi w` for each row, at the current time.
    sums: Vec<Vec<f64>>,
    scale: Vec<f64>,
}

impl Forcing {
    /// The forcing of groups under one gate.
    pub fn new(groups: Vec<ForcingGroup>, gate: Gate) -> Self {
        Forcing {
            buf: groups.iter().map(|g| vec![0.0; g.kernels()]).collect(),
            sums: groups.iter().map(|g| vec![0.0; g.rows() + 1]).collect(),
            scale: vec![0.0; groups.len()],
            groups,
            gate,
        }
    }

    /// The forcing of one primitive of duration `T` with its model's kernels, `alpha_w` and
    /// gate; `rows` are kernel weight rows (for example [`combine`]d weights per axis).
    pub fn primitive(model: &Model, duration: f64, rows: Vec<Vec<f64>>) -> Self {
        let group = ForcingGroup::new(model.kernel_set(), 0.0, duration, model.alpha_w, rows);
        Forcing::new(vec![group], Gate::of(model, duration))
    }

    /// Number of output channels: every group's rows.
    pub fn channels(&self) -> usize {
        self.groups.iter().map(ForcingGroup::rows).sum()
    }

    /// Number of groups.
    pub fn groups(&self) -> usize {
        self.groups.len()
    }

    /// The gate.
    pub fn gate(&self) -> &Gate {
        &self.gate
    }

    /// Every group's rows at `t`, group after group, written to `out` ([`Forcing::channels`]
    /// values).
    #[inline]
    pub fn eval(&mut self, t: f64, out: &mut [f64]) {
        let z = self.gate.z(t);
        // Fast path, one group of two rows (a regenerated primitive's x and y, or a joined
        // sequence of one primitive): the sums in one pass. The same arithmetic as below with
        // the lone group's scale 1: `alpha_w * 1 * (z / sum)` is `alpha_w * (z / sum)`.
        if let [g] = &self.groups[..] {
            if g.rows.len() == 2 && t >= g.t0 - g.reach && t <= g.t0 + g.duration + g.reach {
                let buf = &mut self.buf[0];
                let (win, _) = g.kernels.eval_raw((t - g.t0) * g.inv_duration, buf);
                let (mut s0, mut s1, mut s2) = (0.0, 0.0, 0.0);
                for ((v, a), b) in buf[win.clone()]
                    .iter()
                    .zip(&g.rows[0][win.clone()])
                    .zip(&g.rows[1][win])
                {
                    s0 += v;
                    s1 += v * a;
                    s2 += v * b;
                }
                let c = g.alpha_w * (z / s0);
                out[0] = if c == 0.0 { 0.0 } else { c * s1 };
                out[1] = if c == 0.0 { 0.0 } else { c * s2 };
                return;
            }
        }
        let mut emax = f64::NEG_INFINITY;
        for (k, g) in self.groups.iter().enumerate() {
            if t < g.t0 - g.reach || t > g.t0 + g.duration + g.reach {
                self.scale[k] = f64::NEG_INFINITY;
                continue;
            }
            let (win, e) = g
                .kernels
                .eval_raw((t - g.t0) * g.inv_duration, &mut self.buf[k]);
            let v = &self.buf[k][win.clone()];
            let sums = &mut self.sums[k];
            sums[0] = v.iter().sum();
            for (r, row) in g.rows.iter().enumerate() {
                sums[r + 1] = v.iter().zip(&row[win.clone()]).map(|(a, b)| a * b).sum();
            }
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
            if sc != 0.0 {
                sum += sc * self.sums[k][0];
            }
        }
        let inv = z / sum;
        let mut o = 0;
        for (k, g) in self.groups.iter().enumerate() {
            let c = g.alpha_w * self.scale[k] * inv;
            for r in 0..g.rows.len() {
                out[o] = if c == 0.0 {
                    0.0
                } else {
                    c * self.sums[k][r + 1]
                };
                o += 1;
            }
        }
    }
}

/// The forcing term `f(t) = alpha_w z(t) sum_j s_j phi_j(t)` of one axis, evaluated by
/// [`Forcing`]. For one-off values; repeated evaluation builds a `Forcing` once.
pub fn forcing(model: &Model, t: f64, duration: f64, w: &[Vec<f64>], s: &[f64]) -> f64 {
    let mut out = [0.0];
    Forcing::primitive(model, duration, vec![combine(w, s, model.kernels())]).eval(t, &mut out);
    out[0]
}
