//! The optimiser (SPEC.md §4, the project's extension of the paper): one convex program
//! (clarabel) chooses every primitive's fine-tuning parameters `s` and goal point so that the
//! joined plan passes as close to the targets as the limits allow and stays like the drivers'
//! own demonstrations; an outer loop re-linearises the rotation angles and headings.
//!
//! With the angles fixed, every output position is affine in `theta`
//! ([`crate::plan::join::affine`]), so the second-difference accelerations the checker judges are
//! affine too and the Euclidean limit is one second-order cone per sample. Cones are added
//! lazily: the program starts with the samples whose acceleration is near the limit and
//! re-solves with every sample it violates.
//!
//! A program is strictly convex (the prior and goal terms) with smooth constraints (a cone
//! binds only at `|a| = bound > 0`), so a point meeting the KKT conditions is its minimiser.
//! Each program is first tried without the interior-point solver: the objective's
//! unconstrained minimiser (one Cholesky factorisation) when it meets every constraint, else a
//! primal active-set method (Newton's method on each working set's equality-constrained
//! problem) whose result is accepted only when it meets the KKT conditions; clarabel solves
//! the others and decides every infeasibility. The certified point is the exact minimiser,
//! where clarabel stops within its tolerances (1e-7): in the objective's flat directions its
//! interior point can lie centimetres away and keep the binding acceleration below the bound,
//! where the exact minimiser reaches it (`a_max = margin * accel`). Nothing is trusted from
//! either: a plan is returned only when the independent checker passes its output.

use crate::plan::check::norm;
use crate::model::dynamics::Integrator;
use crate::model::library::PrimitiveType;
pub use crate::scenario::settings::{OptimiseSettings, Solver, TimeLimit};
use crate::scenario::Limits;
use crate::plan::join::{self, Affine, Basis, Entry, JoinSettings, Joined, Start};
use clarabel::algebra::{CscMatrix, TriangularMatrixChecks};
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::Serialize;
use std::fmt;

/// clarabel's iteration cap for one program (an interior-point method converges in tens of
/// iterations; a program that needs more is ill-conditioned, and the optimiser reports
/// clarabel's status as [`OptimiseError::Solver`]).
pub const CLARABEL_MAX_ITER: u32 = 200;

/// Why the optimiser returned no plan.
#[derive(Clone, Debug, PartialEq)]
pub enum OptimiseError {
    /// No plan keeps the limit (with the sequence's durations and the trust region).
    Infeasible {
        /// The limit: `accel`, `lon`, `lat` or `jerk`.
        limit: &'static str,
        /// Its value.
        bound: f64,
        /// The smallest value of that limit that is feasible (the other limits as given),
        /// when it was found, in the limit's unit.
        smallest: Option<f64>,
        /// Where the smallest limit binds, s.
        at: Option<f64>,
        /// What in the request most likely makes it infeasible ([`crate::scenario::Warning`];
        /// the planner fills it in from [`crate::scenario::Scenario::warnings`]).
        likely_causes: Vec<crate::scenario::Warning>,
    },
    /// The wall-clock deadline (`optimiser.time_limit`, off by default) ran out before a plan
    /// was found.
    TimeLimit {
        /// The limit, s.
        limit: f64,
        /// Solves run.
        solves: usize,
    },
    /// A work budget (`optimiser.max_outer` or `optimiser.max_solves`) ran out before a plan
    /// passed the checker; the same request runs out the same way on every machine.
    Budget {
        /// The setting to raise: `max_outer` or `max_solves`.
        setting: &'static str,
        /// Its value.
        limit: usize,
        /// Outer iterations run.
        outer_iterations: usize,
        /// Solves run.
        solves: usize,
        /// What was still wrong.
        problem: String,
    },
    /// The solver stopped without a solution.
    Solver {
        /// clarabel's status.
        status: String,
    },
    /// Joining failed while regenerating.
    Join(join::JoinError),
    /// The plan cannot avoid an obstacle within the limits.
    Collision {
        /// The obstacle.
        obstacle: String,
        /// When the plan touches it, s.
        t: f64,
        /// Why it cannot avoid it.
        problem: String,
    },
}

impl fmt::Display for OptimiseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OptimiseError::Infeasible {
                limit,
                bound,
                smallest,
                at,
                likely_causes,
            } => {
                write!(
                    f,
                    "infeasible: no plan of this sequence keeps the {limit} limit {bound}"
                )?;
                for w in likely_causes {
                    write!(f, "; likely cause: {w}")?;
                }
                if let (Some(s), Some(t)) = (smallest, at) {
                    let (name, unit) = match *limit {
                        "lon" => ("longitudinal acceleration", "m/s^2"),
                        "lat" => ("lateral acceleration", "m/s^2"),
                        "jerk" => ("jerk", "m/s^3"),
                        _ => ("acceleration", "m/s^2"),
                    };
                    // Rounded up, so that the value shown is feasible.
                    let shown = (s * 1e3).ceil() / 1e3;
                    write!(
                        f,
                        "; {}the smallest feasible {name} limit is {shown:.3} {unit} (binding at t = {t:.1} s): {}",
                        if likely_causes.is_empty() { "" } else { "as requested, " },
                        if likely_causes.is_empty() {
                            "raise the limit or lengthen the durations"
                        } else {
                            "fix the request first"
                        }
                    )?;
                }
                Ok(())
            }
            OptimiseError::TimeLimit { limit, solves } => write!(
                f,
                "the optimiser hit its wall-clock deadline optimiser.time_limit = {limit} s after {solves} solves: raise the limit, set it to \"off\" (the default) or shorten the sequence"
            ),
            OptimiseError::Solver { status } => write!(
                f,
                "the convex solver stopped without a solution (clarabel status {status})"
            ),
            OptimiseError::Budget {
                setting,
                limit,
                outer_iterations,
                solves,
                problem,
            } => {
                write!(
                    f,
                    "the optimiser used its whole work budget optimiser.{setting} = {limit} ({solves} solves in {outer_iterations} outer iterations) without a plan"
                )?;
                if !problem.is_empty() {
                    write!(f, " ({problem})")?;
                }
                write!(f, ": raise optimiser.{setting} or shorten the sequence")
            }
            OptimiseError::Join(e) => e.fmt(f),
            OptimiseError::Collision {
                obstacle,
                t,
                problem,
            } => write!(
                f,
                "the plan cannot avoid obstacle {obstacle:?} at t = {t:.1} s: {problem}"
            ),
        }
    }
}

impl std::error::Error for OptimiseError {}

/// What the optimiser did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// Outer iterations (re-linearisations).
    pub outer_iterations: usize,
    /// Convex solves in all.
    pub solves: usize,
    /// Acceleration cones in the last program.
    pub cones: usize,
    /// Time in setting up programs (affine maps and matrices), s.
    pub setup_time: f64,
    /// Time in the solver, s.
    pub solve_time: f64,
    /// Whether the angles settled within the tolerance (else the cap was reached with a
    /// compliant plan).
    pub converged: bool,
    /// The last outer iteration's largest angle change, rad.
    pub angle_change: f64,
    /// Collision half-planes in the last program.
    pub collision_planes: usize,
    /// Of `solves`, the programs solved without clarabel: by the objective's unconstrained
    /// minimiser or the active-set method, certified by the KKT conditions.
    pub direct_solves: usize,
}

/// The optimised sequence.
#[derive(Clone, Debug)]
pub struct Optimised {
    /// The joined output with the optimised `theta`.
    pub joined: Joined,
    /// The optimised entries (their `s` and goals).
    pub theta: Vec<f64>,
    /// What it took.
    pub report: Report,
    /// The constraints in the last program, to start a re-plan with.
    pub active: Active,
}

/// The constraints of a program that were found to matter: the samples with acceleration
/// cones, longitudinal/lateral rows and jerk cones, the trust-box bounds and the collision
/// half-planes. A re-plan of the same sequence starts with them, so that the rounds of solving,
/// finding violated samples and solving again are skipped when nothing changed much.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Active {
    /// Samples with an acceleration cone.
    pub cones: Vec<usize>,
    /// Samples with longitudinal/lateral rows.
    pub lon_lat: Vec<usize>,
    /// Samples with a jerk cone.
    pub jerk: Vec<usize>,
    /// Columns of `theta` with trust-box bounds.
    pub boxed: Vec<usize>,
    /// Collision half-planes `away . p_c >= reach`: sample, direction, reach.
    pub planes: Vec<(usize, [f64; 2], f64)>,
}

/// Second-difference acceleration rows at sample `c` (SPEC.md §3): `a_c = a0 + G theta`.
fn accel_rows(map: &Affine, v0: [f64; 2], h: f64, c: usize) -> ([f64; 2], Vec<f64>, Vec<f64>) {
    let n = map.n;
    let h2 = h * h;
    let mut gx = vec![0.0; n];
    let mut gy = vec![0.0; n];
    let a0;
    if c == 0 {
        for col in 0..n {
            gx[col] = 2.0 * (map.mx[n + col] - map.mx[col]) / h2;
            gy[col] = 2.0 * (map.my[n + col] - map.my[col]) / h2;
        }
        a0 = [
            2.0 * (map.p0[1][0] - map.p0[0][0] - v0[0] * h) / h2,
            2.0 * (map.p0[1][1] - map.p0[0][1] - v0[1] * h) / h2,
        ];
    } else {
        for col in 0..n {
            gx[col] = (map.mx[(c + 1) * n + col] - 2.0 * map.mx[c * n + col]
                + map.mx[(c - 1) * n + col])
                / h2;
            gy[col] = (map.my[(c + 1) * n + col] - 2.0 * map.my[c * n + col]
                + map.my[(c - 1) * n + col])
                / h2;
        }
        a0 = [
            (map.p0[c + 1][0] - 2.0 * map.p0[c][0] + map.p0[c - 1][0]) / h2,
            (map.p0[c + 1][1] - 2.0 * map.p0[c][1] + map.p0[c - 1][1]) / h2,
        ];
    }
    (a0, gx, gy)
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
struct Objective {
    h: Vec<f64>,
    g: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// The prior's matrices `(Cov + eps I)^-1` of every primitive, per axis (factorised once per
/// optimisation, not per outer iteration).
fn priors(entries: &[Entry], eps: f64) -> Vec<[Vec<Vec<f64>>; 2]> {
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

#[allow(clippy::too_many_arguments)]
fn objective(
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
    // Target deviations at the end of each primitive.
    let mut t_end = 0.0;
    for (k, e) in entries.iter().enumerate() {
        t_end += e.duration;
        let i = (t_end / dt).round() as usize;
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
                let wide = st.trust * (mx - mn).max(1e-3);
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

/// One convex program: the objective, the box, and acceleration cones at `samples`
/// (`||a_c|| <= bound`), or with `bound = None` the smallest common bound `tau` (an extra
/// variable, minimised) for the infeasibility report; `tau` bounds instead the jerk cones or
/// the rows of `extra` that say so ([`Extra::has_tau`]).
#[allow(clippy::too_many_arguments)]
fn solve(
    map: &Affine,
    obj: &Objective,
    v0: [f64; 2],
    dt: f64,
    samples: &[usize],
    bound: Option<f64>,
    extra: &Extra,
    boxed: &[usize],
    time_limit: TimeLimit,
) -> Result<(Vec<f64>, SolverStatus, f64), OptimiseError> {
    let n = map.n;
    let tau = bound.is_none() || extra.has_tau();
    let nv = if tau { n + 1 } else { n };
    // P (upper triangle), q. Minimising tau keeps a tiny pull towards the objective so that
    // theta is determined.
    let w = if tau { 2e-6 } else { 2.0 };
    let (mut pi, mut pj, mut pv) = (vec![], vec![], vec![]);
    let mut q = vec![0.0; nv];
    for (a, qa) in q.iter_mut().enumerate().take(n) {
        for b in a..n {
            let v = w * obj.h[a * n + b];
            if v != 0.0 {
                pi.push(a);
                pj.push(b);
                pv.push(v);
            }
        }
        *qa = w * obj.g[a];
    }
    if tau {
        q[n] = 1.0;
    }
    let p = CscMatrix::new_from_triplets(nv, nv, pi, pj, pv);
    // Only entries with a <= b were pushed: clarabel reads the upper triangle only.
    debug_assert!(p.is_triu(), "P must be upper triangular for clarabel");
    // Rows: box (nonnegative), then one 3-dimensional cone per sample.
    let (mut ai, mut aj, mut av) = (vec![], vec![], vec![]);
    let mut b = vec![];
    let mut row = 0;
    for &col in boxed {
        if obj.hi[col].is_finite() {
            ai.push(row);
            aj.push(col);
            av.push(1.0);
            b.push(obj.hi[col]);
            row += 1;
        }
        if obj.lo[col].is_finite() {
            ai.push(row);
            aj.push(col);
            av.push(-1.0);
            b.push(-obj.lo[col]);
            row += 1;
        }
    }
    // Linear rows r . theta <= rhs (longitudinal and lateral limits along fixed headings).
    for (r, rhs) in &extra.linear {
        for (col, &v) in r.iter().enumerate() {
            if v != 0.0 {
                ai.push(row);
                aj.push(col);
                av.push(v);
            }
        }
        b.push(*rhs);
        row += 1;
    }
    for (r, rhs) in &extra.tau_rows {
        for (col, &v) in r.iter().enumerate() {
            if v != 0.0 {
                ai.push(row);
                aj.push(col);
                av.push(v);
            }
        }
        ai.push(row);
        aj.push(n);
        av.push(-1.0);
        b.push(*rhs);
        row += 1;
    }
    let n_box = row;
    let mut cones: Vec<SupportedConeT<f64>> = vec![SupportedConeT::NonnegativeConeT(n_box)];
    // Jerk cones: ||(a_{c+1} - a_c) / h|| <= bound.
    for &c in &extra.jerk {
        let (a0, gx, gy) = accel_rows(map, v0, dt, c);
        let (a1, hx, hy) = accel_rows(map, v0, dt, c + 1);
        if extra.jerk_tau {
            ai.push(row);
            aj.push(n);
            av.push(-1.0);
            b.push(0.0);
        } else {
            b.push(extra.jerk_bound);
        }
        row += 1;
        for (g0, g1, z0, z1) in [(&gx, &hx, a0[0], a1[0]), (&gy, &hy, a0[1], a1[1])] {
            for col in 0..n {
                let v = (g1[col] - g0[col]) / dt;
                if v != 0.0 {
                    ai.push(row);
                    aj.push(col);
                    av.push(-v);
                }
            }
            b.push((z1 - z0) / dt);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    for &c in samples {
        let (a0, gx, gy) = accel_rows(map, v0, dt, c);
        // (t; a0 + G theta) in SOC: rows [0; -G] theta + s = [bound; a0].
        match bound {
            Some(bd) => b.push(bd),
            None => {
                ai.push(row);
                aj.push(n);
                av.push(-1.0);
                b.push(0.0);
            }
        }
        row += 1;
        for (grow, a) in [(&gx, a0[0]), (&gy, a0[1])] {
            for (col, &v) in grow.iter().enumerate() {
                if v != 0.0 {
                    ai.push(row);
                    aj.push(col);
                    av.push(-v);
                }
            }
            b.push(a);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    let a = CscMatrix::new_from_triplets(row, nv, ai, aj, av);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .time_limit(time_limit.seconds())
        .max_iter(CLARABEL_MAX_ITER)
        // The planner keeps a 2 % margin inside every limit and the checker has the final
        // word, so 1e-7 is ample and saves iterations.
        .tol_gap_abs(1e-7)
        .tol_gap_rel(1e-7)
        .tol_feas(1e-7)
        .build()
        .map_err(|e| OptimiseError::Solver {
            status: format!("settings: {e:?}"),
        })?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| {
        OptimiseError::Solver {
            status: format!("setup: {e:?}"),
        }
    })?;
    solver.solve();
    let sol = &solver.solution;
    Ok((sol.x.clone(), sol.status, sol.solve_time))
}

/// Constraints beyond the box and the acceleration cones.
#[derive(Default)]
struct Extra {
    /// `r . theta <= rhs`.
    linear: Vec<(Vec<f64>, f64)>,
    /// Samples with a jerk cone.
    jerk: Vec<usize>,
    /// The jerk bound, m/s^3.
    jerk_bound: f64,
    /// Rows `r . theta - tau <= rhs` of the smallest-limit program ([`solve`] minimises the
    /// extra variable `tau`).
    tau_rows: Vec<(Vec<f64>, f64)>,
    /// The jerk cones' bound is `tau` (the smallest jerk limit), not `jerk_bound`.
    jerk_tau: bool,
}

impl Extra {
    /// Whether the program has the extra variable `tau` (minimised) in these constraints.
    fn has_tau(&self) -> bool {
        self.jerk_tau || !self.tau_rows.is_empty()
    }
}

/// The longitudinal and lateral rows at sample `c` for the heading `u` (unit vector):
/// `|u . a_c| <= lon`, `|n . a_c| <= lat` with `n` = `u` turned left.
fn lon_lat_rows(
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

/// The minimiser of the objective `theta^T H theta + 2 g^T theta` without constraints,
/// `H theta = -g` (Cholesky; None when `H` is not positive definite).
fn minimiser(obj: &Objective, n: usize) -> Option<Vec<f64>> {
    let h = nalgebra::DMatrix::from_row_slice(n, n, &obj.h);
    let g = nalgebra::DVector::from_column_slice(&obj.g);
    let x = h.cholesky()?.solve(&(-g));
    x.iter()
        .all(|v| v.is_finite())
        .then(|| x.iter().copied().collect())
}

/// Whether `theta` meets every constraint of the program [`solve`] would be given: the
/// acceleration cones at `samples` (`|a_c| <= bound`), the linear rows, the jerk cones and the
/// trust-box bounds of the columns `boxed`.
#[allow(clippy::too_many_arguments)]
fn meets(
    map: &Affine,
    theta: &[f64],
    v0: [f64; 2],
    dt: f64,
    samples: &[usize],
    bound: f64,
    extra: &Extra,
    boxed: &[usize],
    obj: &Objective,
) -> bool {
    let in_box = boxed
        .iter()
        .all(|&c| theta[c] <= obj.hi[c] && theta[c] >= obj.lo[c]);
    let rows_ok = extra
        .linear
        .iter()
        .all(|(r, rhs)| r.iter().zip(theta).map(|(a, b)| a * b).sum::<f64>() <= *rhs);
    if !(in_box && rows_ok) {
        return false;
    }
    let acc = crate::plan::check::accelerations(&map.positions(theta), dt, v0).a;
    let jerk_ok = extra.jerk.iter().all(|&c| {
        c + 1 < acc.len()
            && norm(acc[c + 1][0] - acc[c][0], acc[c + 1][1] - acc[c][1]) / dt <= extra.jerk_bound
    });
    jerk_ok
        && samples
            .iter()
            .all(|&c| c < acc.len() && norm(acc[c][0], acc[c][1]) <= bound)
}

/// One constraint of a program as the active-set solve sees it: `|a0 + G theta| <= b` (an
/// acceleration or jerk cone; smooth where it binds, since `b > 0`) or `r . theta <= rhs`.
enum Con {
    Cone {
        a0: [f64; 2],
        gx: Vec<f64>,
        gy: Vec<f64>,
        b: f64,
    },
    Row {
        r: Vec<f64>,
        rhs: f64,
    },
}

impl Con {
    /// How far `theta` violates it, relative to its bound (<= 0: met).
    fn excess(&self, theta: &[f64]) -> f64 {
        match self {
            Con::Cone { a0, gx, gy, b } => {
                let (ax, ay) = cone_at(a0, gx, gy, theta);
                (norm(ax, ay) - b) / b
            }
            Con::Row { r, rhs } => (dot(r, theta) - rhs) / rhs.abs().max(1.0),
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn cone_at(a0: &[f64; 2], gx: &[f64], gy: &[f64], theta: &[f64]) -> (f64, f64) {
    (a0[0] + dot(gx, theta), a0[1] + dot(gy, theta))
}

/// Every constraint of the program [`solve`] would be given, in [`Con`] form.
#[allow(clippy::too_many_arguments)]
fn constraints(
    map: &Affine,
    v0: [f64; 2],
    dt: f64,
    samples: &[usize],
    bound: f64,
    extra: &Extra,
    boxed: &[usize],
    obj: &Objective,
) -> Vec<Con> {
    let n = map.n;
    let mut out = vec![];
    for &col in boxed {
        let unit = |v: f64| (0..n).map(|k| if k == col { v } else { 0.0 }).collect();
        if obj.hi[col].is_finite() {
            out.push(Con::Row {
                r: unit(1.0),
                rhs: obj.hi[col],
            });
        }
        if obj.lo[col].is_finite() {
            out.push(Con::Row {
                r: unit(-1.0),
                rhs: -obj.lo[col],
            });
        }
    }
    for (r, rhs) in &extra.linear {
        out.push(Con::Row {
            r: r.clone(),
            rhs: *rhs,
        });
    }
    for &c in &extra.jerk {
        let (a0, gx, gy) = accel_rows(map, v0, dt, c);
        let (a1, hx, hy) = accel_rows(map, v0, dt, c + 1);
        out.push(Con::Cone {
            a0: [(a1[0] - a0[0]) / dt, (a1[1] - a0[1]) / dt],
            gx: hx.iter().zip(&gx).map(|(p, q)| (p - q) / dt).collect(),
            gy: hy.iter().zip(&gy).map(|(p, q)| (p - q) / dt).collect(),
            b: extra.jerk_bound,
        });
    }
    for &c in samples {
        let (a0, gx, gy) = accel_rows(map, v0, dt, c);
        out.push(Con::Cone {
            a0,
            gx,
            gy,
            b: bound,
        });
    }
    out
}

/// The program's minimiser without the interior-point solver, when it can be certified: the
/// objective's unconstrained minimiser if it meets every constraint, else the result of a
/// primal active-set method (each working set's equality-constrained problem solved by
/// Newton's method) that meets the KKT conditions: stationarity, every constraint met, the
/// working set's binding and its multipliers non-negative. The program is convex, so such a
/// point is its minimiser. None: not certified (clarabel decides, including infeasibility).
#[allow(clippy::too_many_arguments)]
fn direct_solve(
    map: &Affine,
    obj: &Objective,
    v0: [f64; 2],
    dt: f64,
    samples: &[usize],
    bound: f64,
    extra: &Extra,
    boxed: &[usize],
) -> Option<Vec<f64>> {
    let n = map.n;
    let x0 = minimiser(obj, n)?;
    if meets(map, &x0, v0, dt, samples, bound, extra, boxed, obj) {
        return Some(x0);
    }
    let cons = constraints(map, v0, dt, samples, bound, extra, boxed, obj);
    if !extra.jerk_bound.is_finite() && !extra.jerk.is_empty() {
        return None;
    }
    let most_violated = |x: &[f64], skip: &[usize]| -> Option<(usize, f64)> {
        cons.iter()
            .enumerate()
            .filter(|(i, _)| !skip.contains(i))
            .map(|(i, c)| (i, c.excess(x)))
            .filter(|&(_, e)| e > 1e-12)
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    let mut working: Vec<usize> = vec![most_violated(&x0, &[])?.0];
    let mut x = x0;
    // A few working-set changes certify the programs of a warm or lightly constrained start;
    // beyond that clarabel is faster than dense Newton solves of a growing working set.
    for _ in 0..(2 * cons.len() + 4).min(MAX_WORKING_SET_CHANGES) {
        let (y, lambda) = equality_solve(obj, n, &cons, &working, &x)?;
        // A negative multiplier: that constraint does not bind; drop the most negative.
        let scale = lambda.iter().fold(1.0f64, |m, l| m.max(l.abs()));
        if let Some((k, _)) = lambda
            .iter()
            .enumerate()
            .filter(|(_, &l)| l < -1e-9 * scale)
            .min_by(|a, b| a.1.total_cmp(b.1))
        {
            working.remove(k);
            x = y;
            if working.is_empty() {
                return None;
            }
            continue;
        }
        match most_violated(&y, &working) {
            Some((i, _)) => {
                working.push(i);
                x = y;
            }
            None => {
                // Certified: the working set binds (Newton's tolerance), every other
                // constraint is met, the multipliers are non-negative.
                return meets_relaxed(&cons, &y).then_some(y);
            }
        }
    }
    None
}

/// The most working-set changes of one active-set solve before clarabel takes the program.
const MAX_WORKING_SET_CHANGES: usize = 16;

/// Every constraint met to round-off (the working set's ones bind to Newton's tolerance).
fn meets_relaxed(cons: &[Con], x: &[f64]) -> bool {
    cons.iter().all(|c| c.excess(x) <= 1e-12)
}

/// Newton's method on the KKT system of `min f` subject to the working constraints as
/// equalities (a cone as `(|a|^2 - b^2) / 2 = 0`), from `x`: the point and its multipliers,
/// None when it does not converge to 1e-12 (relative) in 30 steps.
fn equality_solve(
    obj: &Objective,
    n: usize,
    cons: &[Con],
    working: &[usize],
    x: &[f64],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let m = working.len();
    let mut x = x.to_vec();
    let mut lambda = vec![0.0; m];
    for _ in 0..30 {
        let mut jac = nalgebra::DMatrix::<f64>::zeros(n + m, n + m);
        let mut f = nalgebra::DVector::<f64>::zeros(n + m);
        for a in 0..n {
            let mut grad = 2.0 * obj.g[a];
            for b in 0..n {
                jac[(a, b)] = 2.0 * obj.h[a * n + b];
                grad += 2.0 * obj.h[a * n + b] * x[b];
            }
            f[a] = grad;
        }
        let mut size = f.amax().max(1.0);
        for (k, &i) in working.iter().enumerate() {
            let l = lambda[k];
            match &cons[i] {
                Con::Cone { a0, gx, gy, b } => {
                    let (ax, ay) = cone_at(a0, gx, gy, &x);
                    for a in 0..n {
                        let da = gx[a] * ax + gy[a] * ay;
                        f[a] += l * da;
                        jac[(a, n + k)] = da;
                        jac[(n + k, a)] = da;
                        if l != 0.0 {
                            for c in 0..n {
                                jac[(a, c)] += l * (gx[a] * gx[c] + gy[a] * gy[c]);
                            }
                        }
                    }
                    f[n + k] = 0.5 * (ax * ax + ay * ay - b * b);
                    size = size.max(b * b);
                }
                Con::Row { r, rhs } => {
                    for a in 0..n {
                        f[a] += l * r[a];
                        jac[(a, n + k)] = r[a];
                        jac[(n + k, a)] = r[a];
                    }
                    f[n + k] = dot(r, &x) - rhs;
                    size = size.max(rhs.abs());
                }
            }
        }
        let step = jac.lu().solve(&(-&f))?;
        if !step.iter().all(|v| v.is_finite()) {
            return None;
        }
        for a in 0..n {
            x[a] += step[a];
        }
        for k in 0..m {
            lambda[k] += step[n + k];
        }
        let xs = x.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let dx = step.rows(0, n).amax();
        if dx <= 1e-10 * xs && f.amax() <= 1e-6 * size {
            return Some((x, lambda));
        }
    }
    None
}

/// Accelerations `|a_c|` of `theta` at every judged sample (from the affine map).
fn accel_norms(map: &Affine, theta: &[f64], v0: [f64; 2], dt: f64) -> Vec<f64> {
    let p = map.positions(theta);
    crate::plan::check::accelerations(&p, dt, v0)
        .a
        .iter()
        .map(|a| norm(a[0], a[1]))
        .collect()
}

fn entries_of<'a>(entries: &[Entry<'a>], map: &Affine, theta: &[f64]) -> Vec<Entry<'a>> {
    entries
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let j = e.ty.j();
            let o = map.offsets[k];
            Entry {
                s_x: theta[o..o + j].to_vec(),
                s_y: theta[o + j..o + 2 * j].to_vec(),
                goal: [theta[o + 2 * j], theta[o + 2 * j + 1]],
                ..e.clone()
            }
        })
        .collect()
}

fn status_ok(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

fn infeasible_status(s: SolverStatus) -> bool {
    matches!(
        s,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
    )
}

/// Margin-scaled limits of one program.
#[derive(Clone, Copy)]
struct Bounds {
    accel: f64,
    lon: Option<f64>,
    lat: Option<f64>,
    jerk: Option<f64>,
}

/// The smallest value of the limit `free` (`accel`, `lon`, `lat` or `jerk`) for which the
/// program at these angles and headings `heads` is feasible, over every judged sample, with the
/// other limits of `b` (margin-scaled) and the collision rows `planes`, and the time where it
/// binds: one program that minimises the limit as a variable `tau`. The value is the limit a
/// scenario states (`tau / margin`, so the planner aims at `tau`). None: infeasible whatever
/// its value, or the solver failed.
#[allow(clippy::too_many_arguments)]
fn smallest_limit(
    map: &Affine,
    obj: &Objective,
    start: &Start,
    dt: f64,
    heads: &[[f64; 2]],
    planes: &[(Vec<f64>, f64)],
    b: Bounds,
    free: &'static str,
    st: &OptimiseSettings,
) -> Result<Option<(f64, f64)>, OptimiseError> {
    let v0 = start.vel;
    let judged = map.t.len() - 1;
    let all: Vec<usize> = (0..judged).collect();
    let (lon, lat) = match free {
        "lon" => (None, b.lat),
        "lat" => (b.lon, None),
        _ => (b.lon, b.lat),
    };
    let linear: Vec<(Vec<f64>, f64)> = all
        .iter()
        .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], lon, lat))
        .chain(planes.iter().cloned())
        .collect();
    // `|d . a_c| <= tau` as rows `r . theta - tau <= rhs`: the rows of a zero bound.
    let tau_rows: Vec<(Vec<f64>, f64)> = match free {
        "lon" => all
            .iter()
            .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], Some(0.0), None))
            .collect(),
        "lat" => all
            .iter()
            .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], None, Some(0.0)))
            .collect(),
        _ => vec![],
    };
    let jerk_on = free == "jerk" || b.jerk.is_some();
    let extra = Extra {
        linear,
        jerk: if jerk_on {
            (0..judged.saturating_sub(1)).collect()
        } else {
            vec![]
        },
        jerk_bound: b.jerk.unwrap_or(f64::INFINITY),
        tau_rows,
        jerk_tau: free == "jerk",
    };
    let cols: Vec<usize> = (0..map.n).collect();
    let accel = (free != "accel").then_some(b.accel);
    let (y, status, _) = solve(map, obj, v0, dt, &all, accel, &extra, &cols, st.time_limit)?;
    if !status_ok(status) {
        return Ok(None);
    }
    // The free limit's largest value at the solution, and where.
    let acc = crate::plan::check::accelerations(&map.positions(&y[..map.n]), dt, v0).a;
    let value = |c: usize| -> f64 {
        let a = acc[c];
        let u = heads[c];
        match free {
            "lon" => (u[0] * a[0] + u[1] * a[1]).abs(),
            "lat" => (-u[1] * a[0] + u[0] * a[1]).abs(),
            "jerk" if c + 1 < acc.len() => norm(acc[c + 1][0] - a[0], acc[c + 1][1] - a[1]) / dt,
            "jerk" => 0.0,
            _ => norm(a[0], a[1]),
        }
    };
    let (c, v) = (0..acc.len().min(judged))
        .map(|c| (c, value(c)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    Ok(Some((v.max(y[map.n]) / st.margin, c as f64 * dt)))
}

/// Optimises a sequence under the acceleration limit of `limits` (SPEC.md §4). `joined` is the
/// unoptimised proposed joining (its angles start the outer loop); `targets` are the targets.
#[allow(clippy::too_many_arguments)]
pub fn optimise(
    start: &Start,
    entries: &[Entry],
    targets: &[[f64; 2]],
    joined: &Joined,
    limits: &Limits,
    dt: f64,
    join: &JoinSettings,
    st: &OptimiseSettings,
    integrator: &Integrator,
    world: Option<&crate::plan::collision::World>,
) -> Result<Optimised, OptimiseError> {
    let basis = Basis::new(entries, dt, join, integrator).map_err(OptimiseError::Join)?;
    let from = Warm {
        entries,
        deltas: &joined.deltas,
        active: None,
        first_compliant: false,
    };
    optimise_with(
        &basis, start, entries, targets, &from, limits, dt, join, st, world,
    )
}

/// Where an optimisation starts: the entries whose `s` and goals are the first iterate, the
/// angles of the first linearisation and, for a re-plan, the previous program's constraints.
#[derive(Clone, Copy, Debug)]
pub struct Warm<'e, 'a> {
    /// The first iterate's entries (same types and durations as the optimised ones).
    pub entries: &'e [Entry<'a>],
    /// The first linearisation's angles.
    pub deltas: &'e [f64],
    /// Constraints to start the program with.
    pub active: Option<&'e Active>,
    /// Return the first outer iteration's output that the checker passes and that touches no
    /// obstacle, even before the angles settle (the real-time iteration of a re-plan or of a
    /// candidate's screening: the output is the exact joining of its `theta` whatever the
    /// angles did, so only optimality is at stake).
    pub first_compliant: bool,
}

/// [`optimise`] with the sequence's [`Basis`] given (a planner keeps it between calls) and a
/// chosen first iterate: every affine map and joined output is a combination of the basis
/// responses, so nothing is integrated here.
#[allow(clippy::too_many_arguments)]
pub fn optimise_with(
    basis: &Basis,
    start: &Start,
    entries: &[Entry],
    targets: &[[f64; 2]],
    from: &Warm,
    limits: &Limits,
    dt: f64,
    join: &JoinSettings,
    st: &OptimiseSettings,
    world: Option<&crate::plan::collision::World>,
) -> Result<Optimised, OptimiseError> {
    let bound = limits.accel * st.margin;
    let prior = priors(entries, st.cov_eps);
    let lon = limits.lon.map(|v| v * st.margin);
    let lat = limits.lat.map(|v| v * st.margin);
    let jerk = limits.jerk.map(|v| v * st.margin);
    let mut warm = from.active.cloned().unwrap_or_default();
    // A re-plan's constraints are kept only where they fit this sequence.
    let judged = basis.samples().saturating_sub(1);
    let n_cols = join::theta_of(from.entries).len();
    warm.cones.retain(|&c| c < judged);
    warm.lon_lat.retain(|&c| c < judged);
    warm.jerk.retain(|&c| c + 1 < judged);
    warm.boxed.retain(|&c| c < n_cols);
    warm.planes.retain(|p| p.0 < basis.samples());
    let mut active_ll: Vec<usize> = warm.lon_lat;
    // Collision half-planes: sample c must move along `away` to at least `reach`
    // (`away . p_c >= reach`), from contacts found at earlier iterates.
    let mut planes: Vec<(usize, [f64; 2], f64)> = warm.planes;
    let mut last_hit: Option<crate::plan::collision::Hit> = None;
    // Trust-region bounds in the program: added when crossed (they rarely bind).
    let mut active_box: Vec<usize> = warm.boxed;
    let mut active_jerk: Vec<usize> = warm.jerk;
    let mut deltas = from.deltas.to_vec();
    let mut current: Vec<Entry> = from.entries.to_vec();
    let mut report = Report {
        outer_iterations: 0,
        solves: 0,
        cones: 0,
        setup_time: 0.0,
        solve_time: 0.0,
        converged: false,
        angle_change: f64::NAN,
        collision_planes: 0,
        direct_solves: 0,
    };
    let mut active: Vec<usize> = warm.cones;
    let mut last_problem = String::new();
    // Only for the wall-clock deadline (off by default) and the report's timings.
    let started = std::time::Instant::now();
    for outer in 0..st.max_outer {
        report.outer_iterations = outer + 1;
        let t_setup = std::time::Instant::now();
        let map = basis.affine(start, &deltas);
        let obj = objective(&map, entries, &prior, targets, start.vel, dt, st);
        let all_cols: Vec<usize> = (0..map.n).collect();
        report.setup_time += t_setup.elapsed().as_secs_f64();
        // Screen: start with the samples near or over the limit at the current theta.
        let theta0 = join::theta_of(&current);
        let norms0 = accel_norms(&map, &theta0, start.vel, dt);
        for (c, &a) in norms0.iter().enumerate() {
            if a > 0.7 * bound && !active.contains(&c) {
                active.push(c);
            }
        }
        active.sort_unstable();
        // Headings for the longitudinal and lateral limits, from the current iterate (SPEC.md
        // §3: the central-difference velocity, the start velocity at the first sample).
        let pts0 = map.positions(&theta0);
        let heads: Vec<[f64; 2]> = (0..map.t.len() - 1)
            .map(|c| {
                let d = if c == 0 {
                    start.vel
                } else {
                    [
                        pts0[c + 1][0] - pts0[c - 1][0],
                        pts0[c + 1][1] - pts0[c - 1][1],
                    ]
                };
                let l = norm(d[0], d[1]);
                if l > 0.0 {
                    [d[0] / l, d[1] / l]
                } else {
                    [1.0, 0.0]
                }
            })
            .collect();
        let extra_for = |ll: &[usize], jk: &[usize]| Extra {
            linear: ll
                .iter()
                .flat_map(|&c| lon_lat_rows(&map, start.vel, dt, c, heads[c], lon, lat))
                .chain(planes.iter().map(|&(c, away, reach)| {
                    // -(away . M_c) theta <= away . p0_c - reach
                    let n = map.n;
                    let row: Vec<f64> = (0..n)
                        .map(|col| -(away[0] * map.mx[c * n + col] + away[1] * map.my[c * n + col]))
                        .collect();
                    (row, away[0] * map.p0[c][0] + away[1] * map.p0[c][1] - reach)
                }))
                .collect(),
            jerk: jk.to_vec(),
            jerk_bound: jerk.unwrap_or(f64::INFINITY),
            ..Extra::default()
        };
        // Samples near or over the longitudinal, lateral and jerk limits.
        let lon_lat_jerk = |theta: &[f64]| -> (Vec<usize>, Vec<usize>) {
            if lon.is_none() && lat.is_none() && jerk.is_none() {
                return (vec![], vec![]);
            }
            let acc = crate::plan::check::accelerations(&map.positions(theta), dt, start.vel);
            let mut ll = vec![];
            let mut jk = vec![];
            for (c, &u) in heads.iter().enumerate().take(acc.t.len()) {
                let a = acc.a[c];
                let (al, at) = (u[0] * a[0] + u[1] * a[1], -u[1] * a[0] + u[0] * a[1]);
                if lon.is_some_and(|b| al.abs() > 0.7 * b)
                    || lat.is_some_and(|b| at.abs() > 0.7 * b)
                {
                    ll.push(c);
                }
                if c + 1 < acc.t.len() {
                    let j = norm(acc.a[c + 1][0] - a[0], acc.a[c + 1][1] - a[1]) / dt;
                    if jerk.is_some_and(|b| j > 0.7 * b) {
                        jk.push(c);
                    }
                }
            }
            (ll, jk)
        };
        let (ll0, jk0) = lon_lat_jerk(&theta0);
        for c in ll0 {
            if !active_ll.contains(&c) {
                active_ll.push(c);
            }
        }
        for c in jk0 {
            if !active_jerk.contains(&c) {
                active_jerk.push(c);
            }
        }
        let mut theta;
        loop {
            let extra = extra_for(&active_ll, &active_jerk);
            let time_out = |report: &Report| OptimiseError::TimeLimit {
                limit: st.time_limit.seconds(),
                solves: report.solves,
            };
            // The work budget first: it is the same on every machine.
            if report.solves >= st.max_solves {
                return Err(OptimiseError::Budget {
                    setting: "max_solves",
                    limit: st.max_solves,
                    outer_iterations: report.outer_iterations,
                    solves: report.solves,
                    problem: last_problem,
                });
            }
            let remaining = match st.time_limit {
                TimeLimit::Off => TimeLimit::Off,
                TimeLimit::Seconds(limit) => {
                    let left = limit - started.elapsed().as_secs_f64();
                    if left <= 0.0 {
                        return Err(time_out(&report));
                    }
                    TimeLimit::Seconds(left)
                }
            };
            // The program is strictly convex with smooth constraints: a point that meets the
            // KKT conditions is its minimiser. Tried first (unless `solver = "clarabel"`): the
            // objective's unconstrained minimiser, then an active-set solve; clarabel when
            // neither is certified.
            let t_direct = std::time::Instant::now();
            let direct = if st.solver == Solver::Auto {
                direct_solve(
                    &map,
                    &obj,
                    start.vel,
                    dt,
                    &active,
                    bound,
                    &extra,
                    &active_box,
                )
            } else {
                None
            };
            let (x, status, time) = match direct {
                Some(x) => {
                    report.direct_solves += 1;
                    (x, SolverStatus::Solved, t_direct.elapsed().as_secs_f64())
                }
                None => solve(
                    &map,
                    &obj,
                    start.vel,
                    dt,
                    &active,
                    Some(bound),
                    &extra,
                    &active_box,
                    remaining,
                )?,
            };
            report.solves += 1;
            report.solve_time += time;
            if status == SolverStatus::MaxTime {
                return Err(time_out(&report));
            }
            if infeasible_status(status) && !planes.is_empty() {
                if let Some(h) = &last_hit {
                    return Err(OptimiseError::Collision {
                        obstacle: h.obstacle.clone(),
                        t: h.t,
                        problem: format!(
                            "every plan that clears it breaks the limits (accel {})",
                            limits.accel
                        ),
                    });
                }
            }
            // The smallest feasible value of one limit at these angles and headings, over
            // every judged sample, with the others as given (`others`) or off.
            let smallest = |free: &'static str, others: bool| {
                let given = |v: Option<f64>| v.filter(|_| others);
                smallest_limit(
                    &map,
                    &obj,
                    start,
                    dt,
                    &heads,
                    &extra_for(&[], &[]).linear,
                    Bounds {
                        accel: bound,
                        lon: given(lon),
                        lat: given(lat),
                        jerk: given(jerk),
                    },
                    free,
                    st,
                )
            };
            if infeasible_status(status) && !(active_ll.is_empty() && active_jerk.is_empty()) {
                // Which limit makes it infeasible: the acceleration cones alone, or with one
                // of the other limits.
                let alone = |e: &Extra| -> Result<bool, OptimiseError> {
                    let (_, s, _) = solve(
                        &map,
                        &obj,
                        start.vel,
                        dt,
                        &active,
                        Some(bound),
                        e,
                        &all_cols,
                        st.time_limit,
                    )?;
                    Ok(infeasible_status(s))
                };
                if !alone(&Extra::default())? {
                    let jerk_only = Extra {
                        jerk: active_jerk.clone(),
                        jerk_bound: jerk.unwrap_or(f64::INFINITY),
                        ..Extra::default()
                    };
                    // The smallest feasible value of the limit that is the cause, every other
                    // limit as given.
                    let (limit, value, found) = if !active_jerk.is_empty() && alone(&jerk_only)? {
                        ("jerk", limits.jerk, smallest("jerk", true)?)
                    } else if limits.lat.is_some() && limits.lon.is_none() {
                        ("lat", limits.lat, smallest("lat", true)?)
                    } else if limits.lat.is_none() {
                        ("lon", limits.lon, smallest("lon", true)?)
                    } else {
                        // Both: the one that needs the smaller raise, relative to its value.
                        let by_lon = smallest("lon", true)?;
                        let by_lat = smallest("lat", true)?;
                        let rel = |f: Option<(f64, f64)>, v: Option<f64>| {
                            f.zip(v).map_or(f64::INFINITY, |(f, v)| f.0 / v)
                        };
                        if rel(by_lon, limits.lon) <= rel(by_lat, limits.lat) {
                            ("lon", limits.lon, by_lon)
                        } else {
                            ("lat", limits.lat, by_lat)
                        }
                    };
                    return Err(OptimiseError::Infeasible {
                        limit,
                        bound: value.unwrap_or(f64::NAN),
                        smallest: found.map(|f| f.0),
                        at: found.map(|f| f.1),
                        likely_causes: vec![],
                    });
                }
            }
            if infeasible_status(status) {
                // The smallest feasible acceleration limit with the other limits as given;
                // when they are infeasible whatever it is, without them.
                let found = match smallest("accel", true)? {
                    Some(f) => Some(f),
                    None => smallest("accel", false)?,
                };
                return Err(OptimiseError::Infeasible {
                    limit: "accel",
                    bound: limits.accel,
                    smallest: found.map(|f| f.0),
                    at: found.map(|f| f.1),
                    likely_causes: vec![],
                });
            }
            if !status_ok(status) {
                return Err(OptimiseError::Solver {
                    status: format!("{status:?}"),
                });
            }
            theta = x;
            // Add every violated sample and solve again.
            let norms = accel_norms(&map, &theta, start.vel, dt);
            let mut added = false;
            for (c, &a) in norms.iter().enumerate() {
                if a > bound * (1.0 + 1e-9) && !active.contains(&c) {
                    active.push(c);
                    added = true;
                }
            }
            // The trust region: add every bound theta crosses.
            for (col, &v) in theta.iter().enumerate().take(map.n) {
                if (v < obj.lo[col] - 1e-9 || v > obj.hi[col] + 1e-9) && !active_box.contains(&col)
                {
                    active_box.push(col);
                    added = true;
                }
            }
            let (ll, jk) = lon_lat_jerk(&theta);
            for c in ll {
                if !active_ll.contains(&c) {
                    active_ll.push(c);
                    added = true;
                }
            }
            for c in jk {
                if !active_jerk.contains(&c) {
                    active_jerk.push(c);
                    added = true;
                }
            }
            if !added {
                break;
            }
            active.sort_unstable();
        }
        report.cones = active.len();
        // Regenerate exactly with the new theta and re-read the angles.
        let next = entries_of(entries, &map, &theta);
        let out = basis
            .join(start, &next, &deltas, join)
            .map_err(OptimiseError::Join)?;
        let moved = out
            .deltas
            .iter()
            .zip(&deltas)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        current = next;
        deltas = out.deltas.clone();
        let pts = out.points();
        let check = crate::plan::check::compliance(&pts, dt, start.vel, limits);
        report.angle_change = moved;
        // Collisions of the exact output: a half-plane on each touching sample's position.
        let mut colliding = false;
        if let Some(w) = world {
            let headings = out.headings(start.heading);
            let poses: Vec<[f64; 4]> = (0..out.t.len())
                .map(|i| [out.t[i], out.p[0][i], out.p[1][i], headings[i]])
                .collect();
            let hits = w.contacts(&poses);
            colliding = !hits.is_empty();
            for (c, h) in &hits {
                let reach = h.away[0] * pts[*c][0] + h.away[1] * pts[*c][1] + h.depth + 0.05;
                planes.push((*c, h.away, reach));
            }
            if let Some((_, h)) = hits.first() {
                last_hit = Some(h.clone());
            }
            report.collision_planes = planes.len();
        }
        // Converged; or, at the cap, a plan the checker passes (the output is the exact
        // joining of its theta whatever the angles did, so only optimality is at stake).
        if check.compliant
            && !colliding
            && (moved <= st.angle_tol || outer + 1 == st.max_outer || from.first_compliant)
        {
            report.converged = moved <= st.angle_tol;
            return Ok(Optimised {
                joined: out,
                theta: join::theta_of(&current),
                report,
                active: Active {
                    cones: active,
                    lon_lat: active_ll,
                    jerk: active_jerk,
                    boxed: active_box,
                    planes,
                },
            });
        }
        last_problem = if colliding {
            let h = last_hit.as_ref().expect("colliding has a hit");
            format!(
                "still touches obstacle {:?} at {:.1} s by {:.3} m",
                h.obstacle, h.t, h.depth
            )
        } else if check.compliant {
            format!("the angles still move by {moved:.2e} rad")
        } else {
            let v = &check.violations[0];
            format!(
                "{} {} exceeded: {:.4} at {:.1} s",
                v.limit, v.bound, v.worst, v.t
            )
        };
    }
    if let Some(h) = last_hit.filter(|_| last_problem.starts_with("still touches")) {
        return Err(OptimiseError::Collision {
            obstacle: h.obstacle,
            t: h.t,
            problem: format!("not cleared in {} outer iterations", st.max_outer),
        });
    }
    Err(OptimiseError::Budget {
        setting: "max_outer",
        limit: st.max_outer,
        outer_iterations: report.outer_iterations,
        solves: report.solves,
        problem: last_problem,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unconstrained minimiser (Cholesky) against clarabel's interior-point solution of
    /// the same program with a trust box that does not bind.
    #[test]
    fn the_direct_minimiser_is_clarabels_solution() {
        let n = 7;
        // H = B^T B + 0.1 I (positive definite, dense), g arbitrary.
        let b: Vec<f64> = (0..n * n)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) / 3.0)
            .collect();
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                    + if i == j { 0.1 } else { 0.0 };
            }
        }
        let g: Vec<f64> = (0..n).map(|i| (i as f64 - 3.0) * 0.7).collect();
        let obj = Objective {
            h,
            g,
            lo: vec![-1e3; n],
            hi: vec![1e3; n],
        };
        let map = Affine {
            t: vec![0.0, 0.1],
            t0: vec![0.0],
            n,
            offsets: vec![0],
            p0: vec![[0.0; 2]; 2],
            v0: vec![[0.0; 2]; 2],
            mx: vec![0.0; 2 * n],
            my: vec![0.0; 2 * n],
            mvx: vec![0.0; 2 * n],
            mvy: vec![0.0; 2 * n],
        };
        let x = minimiser(&obj, n).unwrap();
        let boxed: Vec<usize> = (0..n).collect();
        let extra = Extra {
            jerk_bound: f64::INFINITY,
            ..Extra::default()
        };
        assert!(meets(
            &map,
            &x,
            [0.0; 2],
            0.1,
            &[],
            1.0,
            &extra,
            &boxed,
            &obj
        ));
        let (y, status, _) = solve(
            &map,
            &obj,
            [0.0; 2],
            0.1,
            &[],
            Some(1.0),
            &extra,
            &boxed,
            TimeLimit::Off,
        )
        .unwrap();
        assert!(status_ok(status), "{status:?}");
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-5 * (1.0 + b.abs()), "{x:?} vs {y:?}");
        }
        // A box that cuts the minimiser off: it does not meet the program.
        let mut tight = obj;
        tight.hi[2] = x[2] - 0.1;
        assert!(!meets(
            &map,
            &x,
            [0.0; 2],
            0.1,
            &[],
            1.0,
            &extra,
            &boxed,
            &tight
        ));
    }

    /// The active-set solve against clarabel on a program whose unconstrained minimiser
    /// breaks several acceleration cones (a well-conditioned objective, so that both points
    /// are close, not only their objective values).
    #[test]
    fn the_active_set_solve_is_clarabels_solution() {
        let (n, nt, dt) = (6, 14, 0.1);
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut h = vec![0.0; n * n];
        let b: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let g: Vec<f64> = (0..n).map(|_| 4.0 * rnd()).collect();
        let obj = Objective {
            h,
            g,
            lo: vec![-1e3; n],
            hi: vec![1e3; n],
        };
        let scale = dt * dt;
        let map = Affine {
            t: (0..nt).map(|i| i as f64 * dt).collect(),
            t0: vec![0.0],
            n,
            offsets: vec![0],
            p0: (0..nt).map(|_| [scale * rnd(), scale * rnd()]).collect(),
            v0: vec![[0.0; 2]; nt],
            mx: (0..nt * n).map(|_| scale * rnd()).collect(),
            my: (0..nt * n).map(|_| scale * rnd()).collect(),
            mvx: vec![0.0; nt * n],
            mvy: vec![0.0; nt * n],
        };
        let extra = Extra {
            jerk_bound: f64::INFINITY,
            ..Extra::default()
        };
        let samples: Vec<usize> = (0..nt - 1).collect();
        let free = minimiser(&obj, n).unwrap();
        let peak = accel_norms(&map, &free, [0.0; 2], dt)
            .into_iter()
            .fold(0.0, f64::max);
        let bound = 0.6 * peak;
        let broken = accel_norms(&map, &free, [0.0; 2], dt)
            .iter()
            .filter(|&&a| a > bound)
            .count();
        assert!(broken >= 2, "{broken}");
        let x = direct_solve(&map, &obj, [0.0; 2], dt, &samples, bound, &extra, &[]).unwrap();
        let (y, status, _) = solve(
            &map,
            &obj,
            [0.0; 2],
            dt,
            &samples,
            Some(bound),
            &extra,
            &[],
            TimeLimit::Off,
        )
        .unwrap();
        assert!(status_ok(status), "{status:?}");
        let f = |z: &[f64]| {
            (0..n)
                .map(|a| {
                    2.0 * obj.g[a] * z[a]
                        + (0..n).map(|b| z[a] * obj.h[a * n + b] * z[b]).sum::<f64>()
                })
                .sum::<f64>()
        };
        assert!(
            f(&x) <= f(&y) + 1e-9 * f(&y).abs(),
            "{} vs {}",
            f(&x),
            f(&y)
        );
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{x:?} vs {y:?}");
        }
        let worst = accel_norms(&map, &x, [0.0; 2], dt)
            .into_iter()
            .fold(0.0, f64::max);
        assert!(
            worst <= bound * (1.0 + 1e-12) && worst >= bound * (1.0 - 1e-9),
            "{worst} {bound}"
        );
    }
}
