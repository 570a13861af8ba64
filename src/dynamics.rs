//! The one integrator of the transformation system `x'' = alpha (beta (r - x) - x') + f(t)`
//! (SPEC.md §1, critically damped: `beta = alpha / 4`), for any number of independent channels.
//!
//! The system is linear with constant coefficients, so each step is solved in Duhamel form:
//! `y(t + h) = E(h) y(t) + int_0^h E(h - tau) B u(t + tau) dtau` with the state `y = (x, x')`,
//! the input `u = alpha beta r + f`, the exact matrix exponential `E` of the critically damped
//! system, and the integral by Gauss–Legendre quadrature. The spring is therefore exact; only the
//! quadrature of the input approximates, and the input is evaluated exactly at its quadrature
//! times (never a step early or late). Internal nodes are the output times and every kink of the
//! goal function, each gap split into equal steps of at most [`Integrator::max_step`].
//!
//! Channels are independent scalar systems sharing one time grid; a caller that needs several
//! responses at once (both axes, or one response per basis shape) integrates them together so
//! that the input is evaluated once per quadrature point.

/// Gauss–Legendre nodes and weights on `[-1, 1]` for 2 to 6 points (positive half and centre).
fn gauss_legendre(points: usize) -> (&'static [f64], &'static [f64]) {
    match points {
        2 => (
            &[-0.577_350_269_189_625_8, 0.577_350_269_189_625_8],
            &[1.0, 1.0],
        ),
        3 => (
            &[-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4],
            &[
                0.555_555_555_555_555_6,
                0.888_888_888_888_888_9,
                0.555_555_555_555_555_6,
            ],
        ),
        4 => (
            &[
                -0.861_136_311_594_052_6,
                -0.339_981_043_584_856_3,
                0.339_981_043_584_856_3,
                0.861_136_311_594_052_6,
            ],
            &[
                0.347_854_845_137_453_8,
                0.652_145_154_862_546_1,
                0.652_145_154_862_546_1,
                0.347_854_845_137_453_8,
            ],
        ),
        5 => (
            &[
                -0.906_179_845_938_664,
                -0.538_469_310_105_683_1,
                0.0,
                0.538_469_310_105_683_1,
                0.906_179_845_938_664,
            ],
            &[
                0.236_926_885_056_189_1,
                0.478_628_670_499_366_5,
                0.568_888_888_888_888_9,
                0.478_628_670_499_366_5,
                0.236_926_885_056_189_1,
            ],
        ),
        _ => (
            &[
                -0.932_469_514_203_152,
                -0.661_209_386_466_264_5,
                -0.238_619_186_083_196_9,
                0.238_619_186_083_196_9,
                0.661_209_386_466_264_5,
                0.932_469_514_203_152,
            ],
            &[
                0.171_324_492_379_170_3,
                0.360_761_573_048_138_6,
                0.467_913_934_572_691,
                0.467_913_934_572_691,
                0.360_761_573_048_138_6,
                0.171_324_492_379_170_3,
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
}

/// Step coefficients for one step length.
#[derive(Clone, Copy, Debug)]
struct Step {
    h: f64,
    e: [[f64; 2]; 2],
    tau: [f64; 6],
    c: [[f64; 2]; 6],
}

/// The exponential Gauss–Legendre integrator (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Integrator {
    /// Largest internal step, s.
    pub max_step: f64,
    /// Gauss–Legendre points per step (2 to 6).
    pub points: usize,
}

impl Default for Integrator {
    /// 10 ms steps with 4 points: halving the step changes a lane change by far less than
    /// 1e-9 m (see the tests), so the equations, not the integrator, decide the numbers.
    fn default() -> Self {
        Integrator {
            max_step: 0.01,
            points: 4,
        }
    }
}

/// The critically damped system's `omega = sqrt(alpha beta) = alpha / 2`.
#[inline]
fn omega(alpha: f64) -> f64 {
    0.5 * alpha
}

impl Integrator {
    fn step(&self, w: f64, h: f64) -> Step {
        let (xi, wt) = gauss_legendre(self.points);
        let eh = (-w * h).exp();
        let mut st = Step {
            h,
            e: [
                [eh * (1.0 + w * h), eh * h],
                [-eh * w * w * h, eh * (1.0 - w * h)],
            ],
            tau: [0.0; 6],
            c: [[0.0; 2]; 6],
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
    /// becomes a node so that no step straddles one.
    pub fn run<I: Input + ?Sized>(
        &self,
        alpha: f64,
        init: &[[f64; 2]],
        times: &[f64],
        kinks: &[f64],
        input: &mut I,
        out: &mut Response,
    ) {
        let nch = input.channels();
        debug_assert_eq!(init.len(), nch);
        let w = omega(alpha);
        out.channels = nch;
        out.x.clear();
        out.v.clear();
        out.x.reserve(times.len() * nch);
        out.v.reserve(times.len() * nch);

        let mut x: Vec<f64> = init.iter().map(|s| s[0]).collect();
        let mut v: Vec<f64> = init.iter().map(|s| s[1]).collect();
        let mut u = vec![0.0; nch];
        let mut acc_x = vec![0.0; nch];
        let mut acc_v = vec![0.0; nch];
        let npts = self.points.clamp(2, 6);
        let me = Integrator {
            max_step: self.max_step,
            points: npts,
        };
        let mut cache: Option<Step> = None;

        let mut t = 0.0_f64;
        let mut kink = kinks.iter().copied().filter(|&k| k > 0.0).peekable();
        for &target in times {
            // Advance from t to target, stopping at every kink on the way.
            loop {
                while let Some(&k) = kink.peek() {
                    if k <= t + 1e-12 {
                        kink.next();
                    } else {
                        break;
                    }
                }
                let node = match kink.peek() {
                    Some(&k) if k < target - 1e-12 => k,
                    _ => target,
                };
                let gap = node - t;
                if gap > 1e-12 {
                    let n = ((gap / me.max_step) - 1e-9).ceil().max(1.0) as usize;
                    let h = gap / n as f64;
                    let st = match cache {
                        Some(s) if s.h == h => s,
                        _ => {
                            let s = me.step(w, h);
                            cache = Some(s);
                            s
                        }
                    };
                    for k in 0..n {
                        let t0 = t + gap * (k as f64) / (n as f64);
                        acc_x.iter_mut().for_each(|a| *a = 0.0);
                        acc_v.iter_mut().for_each(|a| *a = 0.0);
                        for g in 0..npts {
                            input.eval(t0 + st.tau[g], &mut u);
                            let [cx, cv] = st.c[g];
                            for ch in 0..nch {
                                acc_x[ch] += cx * u[ch];
                                acc_v[ch] += cv * u[ch];
                            }
                        }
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
        }
    }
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
