//! Building one convex program at fixed angles (SPEC.md §4): the quadratic objective (targets,
//! the drivers' prior, the goal regulariser, comfort) with its trust box, the acceleration rows
//! of a sample, the longitudinal/lateral rows along a heading, the collision half-planes and
//! the constraints of a program in the form the active-set solve reads.

use crate::model::library::PrimitiveType;
use crate::plan::check::norm;
use crate::plan::join::{Affine, Entry};
use crate::scenario::settings::OptimiseSettings;

/// The smallest spread of a demonstrated `s` component the trust box is widened from, so that
/// a component every demonstration shares still gets a box of non-zero width.
const MIN_TRUST_SPREAD: f64 = 1e-3;

/// Second-difference acceleration rows at sample `c` (SPEC.md §3): `a_c = a0 + G theta`.
pub(super) fn accel_rows(
    map: &Affine,
    v0: [f64; 2],
    h: f64,
    c: usize,
) -> ([f64; 2], Vec<f64>, Vec<f64>) {
    let n = map.n;
    let row = |i: usize| {
        (
            map.p0[i],
            &map.mx[i * n..(i + 1) * n],
            &map.my[i * n..(i + 1) * n],
        )
    };
    if c == 0 {
        second_difference(&[row(0), row(1)], v0, h)
    } else {
        second_difference(&[row(c - 1), row(c), row(c + 1)], v0, h)
    }
}

/// The one second-difference formula of the optimiser's rows (SPEC.md §3), from the affine
/// rows `(p0, d x / d theta, d y / d theta)` of consecutive samples every `h`: three around a
/// sample, or the first two with the start velocity `v0` (`2 (p_1 - p_0 - v0 h) / h^2`).
pub(super) fn second_difference<R: AsRef<[f64]>>(
    rows: &[([f64; 2], R, R)],
    v0: [f64; 2],
    h: f64,
) -> ([f64; 2], Vec<f64>, Vec<f64>) {
    let h2 = h * h;
    // Weights of the rows and the start velocity's term.
    let (w, start): (&[f64], [f64; 2]) = match rows.len() {
        2 => (&[-2.0, 2.0], [-2.0 * v0[0] * h, -2.0 * v0[1] * h]),
        _ => (&[1.0, -2.0, 1.0], [0.0, 0.0]),
    };
    let n = rows[0].1.as_ref().len();
    let mut gx = vec![0.0; n];
    let mut gy = vec![0.0; n];
    let mut a0 = start;
    for (wk, (p0, mx, my)) in w.iter().zip(rows) {
        for (g, m) in [(&mut gx, mx.as_ref()), (&mut gy, my.as_ref())] {
            for (gc, mc) in g.iter_mut().zip(m) {
                *gc += wk * mc;
            }
        }
        a0[0] += wk * p0[0];
        a0[1] += wk * p0[1];
    }
    for g in [&mut gx, &mut gy] {
        for v in g.iter_mut() {
            *v /= h2;
        }
    }
    ([a0[0] / h2, a0[1] / h2], gx, gy)
}

/// Inverse of a small symmetric positive definite matrix (J x J).
fn inverse(m: &[Vec<f64>], eps: f64) -> Vec<Vec<f64>> {
    let j = m.len();
    let mat = nalgebra::DMatrix::from_fn(j, j, |a, b| m[a][b] + if a == b { eps } else { 0.0 });
    let inv = mat
        .clone()
        .cholesky()
        .map(|c| c.inverse())
        .unwrap_or_else(|| nalgebra::DMatrix::identity(j, j) / eps);
    (0..j)
        .map(|a| (0..j).map(|b| inv[(a, b)]).collect())
        .collect()
}

/// The quadratic objective `theta^T H theta + 2 g^T theta` and the trust box.
pub(super) struct Objective {
    /// `H`, row-major `n x n`.
    pub(super) h: Vec<f64>,
    /// `g`.
    pub(super) g: Vec<f64>,
    /// The trust box's lower bounds (`-inf`: none).
    pub(super) lo: Vec<f64>,
    /// The trust box's upper bounds (`inf`: none).
    pub(super) hi: Vec<f64>,
}

/// The prior's matrices `(Cov + eps I)^-1` of every primitive, per axis (factorised once per
/// optimisation, not per outer iteration).
pub(super) type Priors = Vec<[Vec<Vec<f64>>; 2]>;

/// The [`Priors`] of `entries`.
pub(super) fn priors(entries: &[Entry], eps: f64) -> Priors {
    entries
        .iter()
        .map(|e| {
            [
                inverse(&e.ty.shape.s_cov_x, eps),
                inverse(&e.ty.shape.s_cov_y, eps),
            ]
        })
        .collect()
}

/// The objective of the program at the affine map `map`: the target deviations at the end of
/// each primitive, the prior on `s` and the goal regulariser per primitive, the trust box on
/// `s`, and (with `comfort > 0`) the mean squared acceleration.
#[allow(clippy::too_many_arguments)]
pub(super) fn objective(
    map: &Affine,
    entries: &[Entry],
    priors: &[[Vec<Vec<f64>>; 2]],
    targets: &[[f64; 2]],
    v0: [f64; 2],
    dt: f64,
    st: &OptimiseSettings,
) -> Objective {
    let n = map.n;
    let mut h = vec![0.0; n * n];
    let mut g = vec![0.0; n];
    let mut lo = vec![f64::NEG_INFINITY; n];
    let mut hi = vec![f64::INFINITY; n];
    // Target deviations at the end of each primitive (its start time is the map's: a
    // continued sequence's first entry started before the map's first sample).
    for (k, e) in entries.iter().enumerate() {
        let i = ((map.t0[k] + e.duration) / dt).round() as usize;
        for (m, p0, tgt) in [
            (&map.mx, map.p0[i][0], targets[k][0]),
            (&map.my, map.p0[i][1], targets[k][1]),
        ] {
            let row = &m[i * n..(i + 1) * n];
            for a in 0..n {
                g[a] += st.target * row[a] * (p0 - tgt);
                for b in 0..n {
                    h[a * n + b] += st.target * row[a] * row[b];
                }
            }
        }
    }
    // Prior on s and goal regulariser, per primitive; the trust box on s.
    for (k, e) in entries.iter().enumerate() {
        let ty: &PrimitiveType = e.ty;
        let j = ty.j();
        let o = map.offsets[k];
        for (axis, (mean, rows)) in [
            (&ty.shape.s_mean_x, &ty.shape.s_x),
            (&ty.shape.s_mean_y, &ty.shape.s_y),
        ]
        .into_iter()
        .enumerate()
        {
            let inv = &priors[k][axis];
            let base = o + axis * j;
            for a in 0..j {
                for b in 0..j {
                    h[(base + a) * n + base + b] += st.prior * inv[a][b];
                    g[base + a] -= st.prior * inv[a][b] * mean[b];
                }
                let (mn, mx) = rows
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), r| {
                        (l.min(r[a]), u.max(r[a]))
                    });
                let wide = st.trust * (mx - mn).max(MIN_TRUST_SPREAD);
                lo[base + a] = mn - wide;
                hi[base + a] = mx + wide;
            }
        }
        for (axis, tgt) in targets[k].iter().enumerate() {
            let c = o + 2 * j + axis;
            h[c * n + c] += st.goal;
            g[c] -= st.goal * tgt;
        }
    }
    // A continued sequence's eliminated knot keeps its goal regulariser, as a function of theta.
    if let Some(tie) = map.tie.as_ref() {
        if let Some(tgt) = tie.target {
            for (row, off) in [(&tie.cx, tie.c0[0] - tgt[0]), (&tie.cy, tie.c0[1] - tgt[1])] {
                for a in 0..n {
                    g[a] += st.goal * row[a] * off;
                    for b in 0..n {
                        h[a * n + b] += st.goal * row[a] * row[b];
                    }
                }
            }
        }
    }
    if st.comfort > 0.0 {
        let m = map.t.len().saturating_sub(1).max(1);
        let w = st.comfort / m as f64;
        for c in 0..map.t.len() - 1 {
            let (a0, gx, gy) = accel_rows(map, v0, dt, c);
            for (row, a) in [(&gx, a0[0]), (&gy, a0[1])] {
                for x in 0..n {
                    g[x] += w * row[x] * a;
                    for y in 0..n {
                        h[x * n + y] += w * row[x] * row[y];
                    }
                }
            }
        }
    }
    Objective { h, g, lo, hi }
}

/// The name of one constraint, the same in every program of one optimisation (the programs of
/// successive solves and outer iterations differ in their rows, not in what each one means), so
/// that the constraints binding at one solution start the next solve's working set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Key {
    /// The trust box's upper bound on a column.
    Hi(usize),
    /// The trust box's lower bound on a column.
    Lo(usize),
    /// The `j`-th longitudinal/lateral row of sample `c` (`lon +`, `lon -`, `lat +`, `lat -`).
    LonLat(usize, u8),
    /// The collision half-plane of this index in the working set.
    Plane(usize),
    /// A linear row without a name of its own (its index).
    Row(usize),
    /// The jerk cone of sample `c`.
    Jerk(usize),
    /// The acceleration cone of sample `c`.
    Cone(usize),
    /// The `i`-th row of the goal region's constraints ([`super::EndGoal`]).
    Goal(usize),
    /// The acceleration cone of sample `c` of the trajectory between the output samples.
    Fine(usize),
    /// The `j`-th row of output sample `c`'s forward wedge (its velocity's and its step's
    /// sides, [`forward_rows`]).
    Forward(usize, u8),
}

/// Constraints beyond the box and the output samples' acceleration cones (including the cones
/// between the samples, `cones`).
#[derive(Default)]
pub(super) struct Extra {
    /// `r . theta <= rhs`.
    pub(super) linear: Vec<(Vec<f64>, f64)>,
    /// The [`Key`] of each row of `linear` (empty: [`Key::Row`] of its index).
    pub(super) keys: Vec<Key>,
    /// Samples with a jerk cone.
    pub(super) jerk: Vec<usize>,
    /// The jerk bound, m/s^3.
    pub(super) jerk_bound: f64,
    /// Rows `r . theta - tau <= rhs` of the smallest-limit program ([`super::solve::solve`]
    /// minimises the extra variable `tau`).
    pub(super) tau_rows: Vec<(Vec<f64>, f64)>,
    /// The jerk cones' bound is `tau` (the smallest jerk limit), not `jerk_bound`.
    pub(super) jerk_tau: bool,
    /// Acceleration cones `|a0 + (gx, gy) theta| <= bound` beyond those of the output samples
    /// (between them), with the program's bound (`tau` where that is free).
    pub(super) cones: Vec<ExtraCone>,
}

/// An acceleration cone `|a0 + (gx, gy) theta| <= bound` of [`Extra::cones`].
pub(super) struct ExtraCone {
    /// Its name.
    pub(super) key: Key,
    /// The acceleration at `theta = 0`.
    pub(super) a0: [f64; 2],
    /// Its x row.
    pub(super) gx: Vec<f64>,
    /// Its y row.
    pub(super) gy: Vec<f64>,
}

impl Extra {
    /// Whether the program has the extra variable `tau` (minimised) in these constraints.
    pub(super) fn has_tau(&self) -> bool {
        self.jerk_tau || !self.tau_rows.is_empty()
    }
}

/// The longitudinal and lateral rows at sample `c` for the heading `u` (unit vector):
/// `|u . a_c| <= lon`, `|n . a_c| <= lat` with `n` = `u` turned left.
pub(super) fn lon_lat_rows(
    map: &Affine,
    v0: [f64; 2],
    dt: f64,
    c: usize,
    u: [f64; 2],
    lon: Option<f64>,
    lat: Option<f64>,
) -> Vec<(Vec<f64>, f64)> {
    let (a0, gx, gy) = accel_rows(map, v0, dt, c);
    let mut out = vec![];
    for (dir, bound) in [(u, lon), ([-u[1], u[0]], lat)] {
        let Some(bd) = bound else { continue };
        let r: Vec<f64> = gx
            .iter()
            .zip(&gy)
            .map(|(x, y)| dir[0] * x + dir[1] * y)
            .collect();
        let r0 = dir[0] * a0[0] + dir[1] * a0[1];
        out.push((r.clone(), bd - r0));
        out.push((r.iter().map(|v| -v).collect(), bd + r0));
    }
    out
}

/// The forward wedge at output sample `c` about the direction of travel `u` (unit vector) with
/// half-angle `atan(k)`: `(k u + n) . w >= 0` and `(k u - n) . w >= 0` with `n` = `u` turned
/// left, for `w` the velocity at `c` (what a point-mass reader takes the orientation from) and
/// the step `p_{c+1} - p_c` (what the checker judges, [`crate::plan::check::backwards`]; only
/// where `c + 1` is a sample), so that both point within the wedge (or are zero).
pub(super) fn forward_rows(map: &Affine, c: usize, u: [f64; 2], k: f64) -> Vec<(Vec<f64>, f64)> {
    let n = map.n;
    let samples = map.t.len();
    let mut out = Vec::with_capacity(4);
    for sign in [1.0, -1.0] {
        let d = [k * u[0] - sign * u[1], k * u[1] + sign * u[0]];
        let row: Vec<f64> = (0..n)
            .map(|col| -(d[0] * map.mvx[c * n + col] + d[1] * map.mvy[c * n + col]))
            .collect();
        out.push((row, d[0] * map.v0[c][0] + d[1] * map.v0[c][1]));
        if c + 1 < samples {
            let (i, j) = (c * n, (c + 1) * n);
            let row: Vec<f64> = (0..n)
                .map(|col| {
                    -(d[0] * (map.mx[j + col] - map.mx[i + col])
                        + d[1] * (map.my[j + col] - map.my[i + col]))
                })
                .collect();
            let step = [
                map.p0[c + 1][0] - map.p0[c][0],
                map.p0[c + 1][1] - map.p0[c][1],
            ];
            out.push((row, d[0] * step[0] + d[1] * step[1]));
        }
    }
    out
}

/// The collision half-plane `away . p_c >= reach` as a row `-(away . M_c) theta <= away . p0_c
/// - reach`.
pub(super) fn plane_row(map: &Affine, c: usize, away: [f64; 2], reach: f64) -> (Vec<f64>, f64) {
    let n = map.n;
    let row: Vec<f64> = (0..n)
        .map(|col| -(away[0] * map.mx[c * n + col] + away[1] * map.my[c * n + col]))
        .collect();
    (row, away[0] * map.p0[c][0] + away[1] * map.p0[c][1] - reach)
}

/// One constraint of a program as the active-set solve sees it: `|a0 + G theta| <= b` (an
/// acceleration or jerk cone; smooth where it binds, since `b > 0`) or `r . theta <= rhs`.
pub(super) enum Con {
    /// `|a0 + (gx, gy) theta| <= b`.
    Cone {
        a0: [f64; 2],
        gx: Vec<f64>,
        gy: Vec<f64>,
        b: f64,
    },
    /// `r . theta <= rhs`.
    Row { r: Vec<f64>, rhs: f64 },
}

impl Con {
    /// How far `theta` violates it, relative to its bound (<= 0: met).
    pub(super) fn excess(&self, theta: &[f64]) -> f64 {
        match self {
            Con::Cone { a0, gx, gy, b } => {
                let (ax, ay) = cone_at(a0, gx, gy, theta);
                (norm(ax, ay) - b) / b
            }
            Con::Row { r, rhs } => (dot(r, theta) - rhs) / rhs.abs().max(1.0),
        }
    }
}

/// `a . b`.
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The cone's vector `a0 + (gx, gy) theta`.
pub(super) fn cone_at(a0: &[f64; 2], gx: &[f64], gy: &[f64], theta: &[f64]) -> (f64, f64) {
    (a0[0] + dot(gx, theta), a0[1] + dot(gy, theta))
}

/// One convex program at fixed angles: the objective and its trust box (the columns `boxed`
/// bounded), acceleration cones `|a_c| <= bound` at `samples` (with `bound = None` the smallest
/// common bound `tau`, an extra variable that is minimised, for the infeasibility report) and
/// the constraints of `extra` (whose cones between the samples share that bound).
pub(super) struct Program<'p> {
    /// The affine map of the output positions at these angles.
    pub(super) map: &'p Affine,
    /// The objective and the trust box.
    pub(super) obj: &'p Objective,
    /// The start velocity, m/s.
    pub(super) v0: [f64; 2],
    /// The sample step, s.
    pub(super) dt: f64,
    /// Samples with an acceleration cone.
    pub(super) samples: &'p [usize],
    /// The cones' bound, m/s^2 (None: `tau`).
    pub(super) bound: Option<f64>,
    /// The other constraints.
    pub(super) extra: &'p Extra,
    /// Columns of `theta` with trust-box bounds.
    pub(super) boxed: &'p [usize],
}

impl Program<'_> {
    /// Every constraint of the program with the cones' bound `bound`, in [`Con`] form, with
    /// its [`Key`].
    pub(super) fn constraints(&self, bound: f64) -> Vec<(Key, Con)> {
        let (map, v0, dt, extra, obj) = (self.map, self.v0, self.dt, self.extra, self.obj);
        let n = map.n;
        let mut out = vec![];
        for &col in self.boxed {
            let unit = |v: f64| (0..n).map(|k| if k == col { v } else { 0.0 }).collect();
            if obj.hi[col].is_finite() {
                out.push((
                    Key::Hi(col),
                    Con::Row {
                        r: unit(1.0),
                        rhs: obj.hi[col],
                    },
                ));
            }
            if obj.lo[col].is_finite() {
                out.push((
                    Key::Lo(col),
                    Con::Row {
                        r: unit(-1.0),
                        rhs: -obj.lo[col],
                    },
                ));
            }
        }
        for (i, (r, rhs)) in extra.linear.iter().enumerate() {
            out.push((
                extra.keys.get(i).copied().unwrap_or(Key::Row(i)),
                Con::Row {
                    r: r.clone(),
                    rhs: *rhs,
                },
            ));
        }
        for &c in &extra.jerk {
            let (a0, gx, gy) = accel_rows(map, v0, dt, c);
            let (a1, hx, hy) = accel_rows(map, v0, dt, c + 1);
            out.push((
                Key::Jerk(c),
                Con::Cone {
                    a0: [(a1[0] - a0[0]) / dt, (a1[1] - a0[1]) / dt],
                    gx: hx.iter().zip(&gx).map(|(p, q)| (p - q) / dt).collect(),
                    gy: hy.iter().zip(&gy).map(|(p, q)| (p - q) / dt).collect(),
                    b: extra.jerk_bound,
                },
            ));
        }
        for &c in self.samples {
            let (a0, gx, gy) = accel_rows(map, v0, dt, c);
            out.push((
                Key::Cone(c),
                Con::Cone {
                    a0,
                    gx,
                    gy,
                    b: bound,
                },
            ));
        }
        for k in &extra.cones {
            out.push((
                k.key,
                Con::Cone {
                    a0: k.a0,
                    gx: k.gx.clone(),
                    gy: k.gy.clone(),
                    b: bound,
                },
            ));
        }
        out
    }
}
