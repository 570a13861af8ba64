//! The one integrator of the transformation system `x'' = alpha (beta (r - x) - x') + f(t)`
//! (SPEC.md §1, critically damped: `beta = alpha / 4`), for any number of independent channels.
//!
//! The system is linear with constant coefficients, so each step is solved in Duhamel form:
//! `y(t + h) = E(h) y(t) + int_0^h E(h - tau) B u(t + tau) dtau` with the state `y = (x, x')`,
//! the input `u = alpha beta r + f`, the exact matrix exponential `E` of the critically damped
//! system, and the integral by Gauss–Lobatto quadrature. The spring is therefore exact; only the
//! quadrature of the input approximates, and the input is evaluated exactly at its quadrature
//! times (never a step early or late). Internal nodes are the output times and every kink of the
//! goal function, each gap split into equal steps no longer than the input's time scales allow
//! ([`Integrator::steps`]).
//!
//! Channels are independent scalar systems sharing one time grid; a caller that needs several
//! responses at once (both axes, or one response per basis shape) integrates them together so
//! that the input is evaluated once per quadrature point.

/// Gauss–Lobatto nodes and weights on `[-1, 1]` for 3 to 7 points, both ends included: a step
/// shares its first node with the previous step's last, so `n` points cost `n - 1` input
/// evaluations (as many as Gauss–Legendre with `n - 1` points, of the same degree `2n - 3`), and
/// the input at every node, output times included, comes for free.
fn gauss_lobatto(points: usize) -> (&'static [f64], &'static [f64]) {
    match points {
        3 => (&[-1.0, 0.0, 1.0], &[1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0]),
        4 => (
            &[-1.0, -0.447_213_595_499_958, 0.447_213_595_499_958, 1.0],
            &[1.0 / 6.0, 5.0 / 6.0, 5.0 / 6.0, 1.0 / 6.0],
        ),
        5 => (
            &[
                -1.0,
                -0.654_653_670_707_977_1,
                0.0,
                0.654_653_670_707_977_1,
                1.0,
            ],
            &[0.1, 49.0 / 90.0, 32.0 / 45.0, 49.0 / 90.0, 0.1],
        ),
        6 => (
            &[
                -1.0,
                -0.765_055_323_929_464_7,
                -0.285_231_516_480_645_1,
                0.285_231_516_480_645_1,
                0.765_055_323_929_464_7,
                1.0,
            ],
            &[
                1.0 / 15.0,
                0.378_474_956_297_847,
                0.554_858_377_035_486_4,
                0.554_858_377_035_486_4,
                0.378_474_956_297_847,
                1.0 / 15.0,
            ],
        ),
        _ => (
            &[
                -1.0,
                -0.830_223_896_278_567,
                -0.468_848_793_470_714_2,
                0.0,
                0.468_848_793_470_714_2,
                0.830_223_896_278_567,
                1.0,
            ],
            &[
                1.0 / 21.0,
                0.276_826_047_361_565_9,
                0.431_745_381_209_862_6,
                0.487_619_047_619_047_6,
                0.431_745_381_209_862_6,
                0.276_826_047_361_565_9,
                1.0 / 21.0,
            ],
        ),
    }
}

/// The input of a set of channels: `u_ch(t) = alpha beta r_ch(t) + f_ch(t)`.
pub trait Input {
    /// Number of channels.
    fn channels(&self) -> usize;
    /// Writes every channel's input at time `t` into `out` (length [`Input::channels`]).
    fn eval(&mut self, t: f64, out: &mut [f64]);
}

/// States of every channel at the output times: row-major, `x[i * channels + ch]`.
#[derive(Clone, Debug, Default)]
pub struct Response {
    /// Number of channels per output time.
    pub channels: usize,
    /// Positions.
    pub x: Vec<f64>,
    /// Velocities (the integrator's state, not differences of positions).
    pub v: Vec<f64>,
    /// The input `u` of every channel at the output times (evaluated there exactly).
    pub u: Vec<f64>,
}

impl Response {
    /// Position of channel `ch` at output time `i`.
    #[inline]
    pub fn x(&self, i: usize, ch: usize) -> f64 {
        self.x[i * self.channels + ch]
    }
    /// Velocity of channel `ch` at output time `i`.
    #[inline]
    pub fn v(&self, i: usize, ch: usize) -> f64 {
        self.v[i * self.channels + ch]
    }
    /// Input of channel `ch` at output time `i`.
    #[inline]
    pub fn u(&self, i: usize, ch: usize) -> f64 {
        self.u[i * self.channels + ch]
    }
}

/// Step coefficients for one step length.
#[derive(Clone, Copy, Debug)]
struct Step {
    h: f64,
    points: usize,
    e: [[f64; 2]; 2],
    tau: [f64; 7],
    c: [[f64; 2]; 7],
}

/// The exponential Gauss–Lobatto integrator (see the module docs).
///
/// Step lengths follow the input's own time scales: at most [`Integrator::kernel_fraction`]
/// of the narrowest kernel's standard deviation in time, and inside the fall of a gate at most
/// [`Integrator::gate_fraction`] of its time constant `dt / alpha_z`. Both scale with the
/// primitive's duration, so the relative accuracy does not depend on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integrator {
    /// Gauss–Lobatto points per step, both ends included (3 to 7).
    pub points: usize,
    /// Largest step as a fraction of the narrowest kernel's standard deviation in time.
    pub kernel_fraction: f64,
    /// Largest step within a gate's fall, as a fraction of its time constant `dt / alpha_z`.
    pub gate_fraction: f64,
    /// Cap on any step, s.
    pub max_step: f64,
    /// Steps shorter than this fraction of the allowed length use two points fewer.
    pub reduce_below: f64,
}

impl Default for Integrator {
    /// Seven Lobatto points (six new input evaluations), steps of at most one kernel standard
    /// deviation, three gate time constants, and 0.1 s; six points below 0.9 and five below half
    /// of the allowed step. Against 1 ms steps, every shipped type at its shortest, mean and
    /// longest duration differs by less than 5e-10 m and 3e-9 m/s (measured; the tests check
    /// 1e-9 m and 1e-8 m/s), so the equations, not the integrator, decide the numbers.
    fn default() -> Self {
        Integrator {
            points: 7,
            kernel_fraction: 1.0,
            gate_fraction: 3.0,
            max_step: 0.1,
            reduce_below: 0.5,
        }
    }
}

/// Where a gate falls: `z = sigma((at - t) / scale)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GateFall {
    /// The time where the gate is 1/2 (`T + m dt`), s.
    pub at: f64,
    /// Its time constant `dt / alpha_z`, s.
    pub scale: f64,
}

/// Half-width of the refined window around a gate's fall, in time constants: beyond it the gate
/// differs from 0 or 1 by less than e^-20 (2e-9), which the coarse steps integrate as accurately as
/// any other smooth part of the input.
const GATE_WINDOW: f64 = 20.0;

/// The step plan of one integration: a coarse step, and finer ones in windows.
#[derive(Clone, Debug, PartialEq)]
pub struct Steps {
    /// Largest step outside the windows, s.
    pub coarse: f64,
    /// `(from, to, largest step)` windows.
    pub windows: Vec<(f64, f64, f64)>,
}

impl Integrator {
    /// The step plan for an input whose narrowest kernel has standard deviation `kernel_sigma`
    /// (s) and whose gates fall as given.
    pub fn steps(&self, kernel_sigma: f64, gates: &[GateFall]) -> Steps {
        let coarse = (self.kernel_fraction * kernel_sigma).min(self.max_step);
        Steps {
            coarse,
            windows: gates
                .iter()
                .map(|g| {
                    (
                        g.at - GATE_WINDOW * g.scale,
                        g.at + GATE_WINDOW * g.scale,
                        (self.gate_fraction * g.scale).min(coarse),
                    )
                })
                .collect(),
        }
    }

    fn step(&self, w: f64, h: f64, points: usize) -> Step {
        let (xi, wt) = gauss_lobatto(points);
        let eh = (-w * h).exp();
        let mut st = Step {
            h,
            points: xi.len(),
            e: [
                [eh * (1.0 + w * h), eh * h],
                [-eh * w * w * h, eh * (1.0 - w * h)],
            ],
            tau: [0.0; 7],
            c: [[0.0; 2]; 7],
        };
        for g in 0..xi.len() {
            let tau = 0.5 * h * (1.0 + xi[g]);
            let s = h - tau;
            let es = (-w * s).exp() * 0.5 * h * wt[g];
            st.tau[g] = tau;
            st.c[g] = [es * s, es * (1.0 - w * s)];
        }
        st
    }

    /// Integrates every channel of `input` from its initial state `init[ch] = (x0, v0)` at
    /// `t = 0` and records the states at `times` (non-decreasing, `>= 0`) into `out`.
    ///
    /// `kinks` are times where the input is not smooth (the goal function's corners); each
    /// becomes a node so that no step straddles one. `steps` bounds the step lengths.
    #[allow(clippy::too_many_arguments)]
    pub fn run<I: Input + ?Sized>(
        &self,
        alpha: f64,
        init: &[[f64; 2]],
        times: &[f64],
        kinks: &[f64],
        steps: &Steps,
        input: &mut I,
        out: &mut Response,
    ) {
        let nch = input.channels();
        debug_assert_eq!(init.len(), nch);
        let w = omega(alpha);
        out.channels = nch;
        out.x.clear();
        out.v.clear();
        out.u.clear();
        out.x.reserve(times.len() * nch);
        out.v.reserve(times.len() * nch);
        out.u.reserve(times.len() * nch);

        let mut x: Vec<f64> = init.iter().map(|s| s[0]).collect();
        let mut v: Vec<f64> = init.iter().map(|s| s[1]).collect();
        let mut u = vec![0.0; nch];
        // The input at the current time (t = 0 first).
        let mut u_here = vec![0.0; nch];
        input.eval(0.0, &mut u_here);
        let mut acc_x = vec![0.0; nch];
        let mut acc_v = vec![0.0; nch];
        let me = Integrator {
            points: self.points.clamp(3, 7),
            ..*self
        };
        let npts = me.points;
        let mut cache: Option<Step> = None;
        // Breakpoints: kinks and window bounds, sorted.
        let mut breaks: Vec<f64> = kinks
            .iter()
            .copied()
            .chain(steps.windows.iter().flat_map(|w| [w.0, w.1]))
            .filter(|&k| k > 0.0 && k.is_finite())
            .collect();
        breaks.sort_by(f64::total_cmp);
        let max_step = |a: f64, b: f64| {
            let mid = 0.5 * (a + b);
            steps
                .windows
                .iter()
                .filter(|w| w.0 <= mid && mid <= w.1)
                .fold(steps.coarse, |h, w| h.min(w.2))
        };

        let mut t = 0.0_f64;
        let mut next_break = 0;
        for &target in times {
            // Advance from t to target, stopping at every breakpoint on the way.
            loop {
                while next_break < breaks.len() && breaks[next_break] <= t + 1e-12 {
                    next_break += 1;
                }
                let node = match breaks.get(next_break) {
                    Some(&k) if k < target - 1e-12 => k,
                    _ => target,
                };
                let gap = node - t;
                if gap > 1e-12 {
                    let hmax = max_step(t, node);
                    let n = ((gap / hmax) - 1e-9).ceil().max(1.0) as usize;
                    let h = gap / n as f64;
                    // A step well below the allowed length needs fewer points for the same
                    // accuracy (the quadrature error falls like (h / scale)^(2 points)): one
                    // fewer below 0.9 of it, two fewer below `reduce_below` of it.
                    let pts = if h <= me.reduce_below * hmax {
                        npts.saturating_sub(2).max(3)
                    } else if h <= 0.9 * hmax && me.reduce_below > 0.0 {
                        npts.saturating_sub(1).max(3)
                    } else {
                        npts
                    };
                    if !matches!(&cache, Some(s) if s.h == h && s.points == pts) {
                        cache = Some(me.step(w, h, pts));
                    }
                    let st = cache.as_ref().expect("set just above");
                    let inv_n = 1.0 / n as f64;
                    for k in 0..n {
                        let t0 = t + gap * (k as f64 * inv_n);
                        // The first node is the previous step's last: its input is known.
                        let [cx, cv] = st.c[0];
                        for ch in 0..nch {
                            acc_x[ch] = cx * u_here[ch];
                            acc_v[ch] = cv * u_here[ch];
                        }
                        for g in 1..st.points {
                            // The last node falls exactly on the next step's start.
                            let tg = if g + 1 == st.points {
                                if k + 1 == n {
                                    node
                                } else {
                                    t + gap * ((k + 1) as f64 * inv_n)
                                }
                            } else {
                                t0 + st.tau[g]
                            };
                            input.eval(tg, &mut u);
                            let [cx, cv] = st.c[g];
                            for ch in 0..nch {
                                acc_x[ch] += cx * u[ch];
                                acc_v[ch] += cv * u[ch];
                            }
                        }
                        std::mem::swap(&mut u, &mut u_here);
                        for ch in 0..nch {
                            let (x0, v0) = (x[ch], v[ch]);
                            x[ch] = st.e[0][0] * x0 + st.e[0][1] * v0 + acc_x[ch];
                            v[ch] = st.e[1][0] * x0 + st.e[1][1] * v0 + acc_v[ch];
                        }
                    }
                }
                t = node;
                if node >= target - 1e-12 {
                    break;
                }
            }
            out.x.extend_from_slice(&x);
            out.v.extend_from_slice(&v);
            out.u.extend_from_slice(&u_here);
        }
    }
}

/// The critically damped system's `omega = sqrt(alpha beta) = alpha / 2`.
#[inline]
fn omega(alpha: f64) -> f64 {
    0.5 * alpha
}

/// The closed-form response of the critically damped system to a constant goal `g` with no
/// forcing: `x(t) = g + (x0 - g + (v0 + omega (x0 - g)) t) e^(-omega t)`, `omega = alpha / 2`.
pub fn free_response(alpha: f64, x0: f64, v0: f64, g: f64, t: f64) -> (f64, f64) {
    let w = omega(alpha);
    let d = x0 - g;
    let c = v0 + w * d;
    let e = (-w * t).exp();
    let x = g + (d + c * t) * e;
    let v = (c - w * (d + c * t)) * e;
    (x, v)
}
