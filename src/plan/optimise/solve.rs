//! Solving one convex program ([`Program`]): the objective's unconstrained minimiser when it
//! meets every constraint, else a primal active-set method certified by the KKT conditions
//! ([`direct_solve`]), else clarabel's interior-point method ([`solve`]), which also decides
//! every infeasibility.

use super::program::{accel_rows, cone_at, dot, Con, Key, Objective, Program};
use super::OptimiseError;
use crate::plan::check::norm;
use crate::plan::join::Affine;
use crate::scenario::settings::TimeLimit;
use clarabel::algebra::{CscMatrix, TriangularMatrixChecks};
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// clarabel's iteration cap for one program (an interior-point method converges in tens of
/// iterations; a program that needs more is ill-conditioned, and the optimiser reports
/// clarabel's status as [`OptimiseError::Solver`]).
pub const CLARABEL_MAX_ITER: u32 = 200;

/// clarabel's gap and feasibility tolerances: the planner keeps a 2 % margin inside every limit
/// and the checker has the final word, so 1e-7 is ample and saves iterations.
const CLARABEL_TOL: f64 = 1e-7;

/// clarabel's iterative refinement of each KKT solve stops at this residual (its default,
/// 1e-13 relative, spends a third of a solve's instructions refining far below the 1e-7 the
/// program is solved to).
const REFINE_TOL: f64 = 1e-10;

/// The objective's weight in a program that minimises `tau`: a tiny pull towards the objective
/// so that `theta` is determined, too small to move the smallest limit.
const TAU_PULL: f64 = 2e-6;

/// A constraint counts as broken when its relative excess is above this (round-off).
const MET_TOL: f64 = 1e-12;

/// A multiplier below `-NEGATIVE_MULTIPLIER` times the largest one means that constraint does
/// not bind (round-off aside).
const NEGATIVE_MULTIPLIER: f64 = 1e-9;

/// The most working-set changes of one active-set solve before clarabel takes the program.
const MAX_WORKING_SET_CHANGES: usize = 24;

/// The regularisation of the multipliers' block, relative to the objective's largest diagonal
/// entry, when the working constraints depend on each other.
const DEPENDENT_REGULARISATION: f64 = 1e-10;

/// Newton steps of one equality-constrained solve before it gives up (it converges
/// quadratically from the previous working set's point, in a handful).
const NEWTON_STEPS: usize = 30;

/// Newton's convergence: the step below this relative to `theta`...
const NEWTON_STEP_TOL: f64 = 1e-10;

/// ... and the KKT residual below this relative to the program's scale.
const NEWTON_RESIDUAL_TOL: f64 = 1e-6;

/// A KKT residual below this relative to the program's scale is converged without a further
/// step (round-off of an exact solve).
const NEWTON_EXACT_TOL: f64 = 1e-12;

/// Solves the program with clarabel within `time_limit`: `theta` (and `tau` last when the
/// program has it), clarabel's status and its solve time, s.
pub(super) fn solve(
    prog: &Program,
    time_limit: TimeLimit,
) -> Result<(Vec<f64>, SolverStatus, f64), OptimiseError> {
    solve_with_duals(prog, time_limit).map(|(x, _, status, time)| (x, status, time))
}

/// [`solve`], with the constraints' dual values: one per constraint of
/// [`Program::constraints`] (in its order; a cone's is its dual's first component), for a
/// program without `tau`.
pub(super) fn solve_with_duals(
    prog: &Program,
    time_limit: TimeLimit,
) -> Result<(Vec<f64>, Vec<f64>, SolverStatus, f64), OptimiseError> {
    let (map, obj, v0, dt, extra) = (prog.map, prog.obj, prog.v0, prog.dt, prog.extra);
    let bound = prog.bound;
    let n = map.n;
    let tau = bound.is_none() || extra.has_tau();
    let nv = if tau { n + 1 } else { n };
    // P (upper triangle), q: clarabel minimises x^T P x / 2 + q^T x, so the objective
    // theta^T H theta + 2 g^T theta is P = 2 H, q = 2 g.
    let w = if tau { TAU_PULL } else { 2.0 };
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
    for &col in prog.boxed {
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
    // The output samples' cones, then those between them.
    let sample_cones = prog
        .samples
        .iter()
        .map(|&c| accel_rows(map, v0, dt, c))
        .chain(
            extra
                .cones
                .iter()
                .map(|k| (k.a0, k.gx.clone(), k.gy.clone())),
        );
    for (a0, gx, gy) in sample_cones {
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
        .tol_gap_abs(CLARABEL_TOL)
        .tol_gap_rel(CLARABEL_TOL)
        .tol_feas(CLARABEL_TOL)
        .iterative_refinement_reltol(REFINE_TOL)
        .iterative_refinement_abstol(REFINE_TOL)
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
    // The rows are the constraints' in order: `n_box` rows of one value each, then 3-row cones.
    let mut duals: Vec<f64> = sol.z.iter().take(n_box).copied().collect();
    duals.extend(sol.z[n_box.min(sol.z.len())..].iter().step_by(3).copied());
    Ok((sol.x.clone(), duals, sol.status, sol.solve_time))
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

/// Whether `theta` meets every constraint of the program with the cones' bound `bound`: the
/// acceleration cones at its samples (`|a_c| <= bound`) and between them (`extra.cones`), the
/// linear rows, the jerk cones and the trust-box bounds of its boxed columns.
fn meets(prog: &Program, bound: f64, theta: &[f64]) -> bool {
    let (map, dt, v0, extra, obj) = (prog.map, prog.dt, prog.v0, prog.extra, prog.obj);
    let in_box = prog
        .boxed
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
    let extra_ok = extra.cones.iter().all(|k| {
        let (ax, ay) = super::program::cone_at(&k.a0, &k.gx, &k.gy, theta);
        norm(ax, ay) <= bound
    });
    jerk_ok
        && extra_ok
        && prog
            .samples
            .iter()
            .all(|&c| c < acc.len() && norm(acc[c][0], acc[c][1]) <= bound)
}

/// The program's minimiser without the interior-point solver, when it can be certified: the
/// objective's unconstrained minimiser if it meets every constraint, else the result of a
/// primal active-set method (each working set's equality-constrained problem solved by
/// Newton's method) that meets the KKT conditions: stationarity, every constraint met, the
/// working set's binding and its multipliers non-negative. The program is convex, so such a
/// point is its minimiser, whatever the working set started from. `hint` is where the last
/// solve of the same optimisation ended, its point and the constraints binding there: a
/// re-solve with a few more constraints, or at slightly moved angles, starts its working set
/// with them and needs a change or two (without a hint, or when the hint's working set has no
/// solution, it starts from the unconstrained minimiser's most violated constraint). The
/// point and the constraints binding at it; None: not certified within
/// [`MAX_WORKING_SET_CHANGES`] (clarabel decides, including infeasibility), or a program that
/// minimises `tau`.
pub(super) fn direct_solve(prog: &Program, hint: Option<&Hint>) -> Option<(Vec<f64>, Vec<Key>)> {
    let (obj, extra) = (prog.obj, prog.extra);
    let bound = prog.bound?;
    let n = prog.map.n;
    let x0 = minimiser(obj, n)?;
    if meets(prog, bound, &x0) {
        return Some((x0, vec![]));
    }
    if !extra.jerk_bound.is_finite() && !extra.jerk.is_empty() {
        return None;
    }
    let keyed = prog.constraints(bound);
    let (keys, cons): (Vec<Key>, Vec<Con>) = keyed.into_iter().unzip();
    if let Some(h) = hint.filter(|h| !h.binding.is_empty() && h.theta.len() == n) {
        let working: Vec<usize> = h
            .binding
            .iter()
            .filter_map(|k| keys.iter().position(|q| q == k))
            .collect();
        if !working.is_empty() {
            if let Some(x) = active_set(obj, n, &cons, working, &h.theta) {
                return Some(binding_keys(&cons, &keys, x));
            }
        }
    }
    let first = most_violated(&cons, &x0, &[])?.0;
    let x = active_set(obj, n, &cons, vec![first], &x0)?;
    Some(binding_keys(&cons, &keys, x))
}

/// Where a solve ended: its point and the constraints binding there ([`direct_solve`]'s hint).
#[derive(Clone, Debug, Default)]
pub(super) struct Hint {
    /// The point.
    pub(super) theta: Vec<f64>,
    /// The constraints binding at it.
    pub(super) binding: Vec<Key>,
}

/// A constraint binds at a point when its relative excess is above this (the working set of an
/// active-set solve binds to Newton's tolerance; an interior point's binding constraints come
/// within its tolerance).
const BINDING_TOL: f64 = 1e-6;

/// The point `x` with the keys of the constraints binding at it.
fn binding_keys(cons: &[Con], keys: &[Key], x: Vec<f64>) -> (Vec<f64>, Vec<Key>) {
    let binding = binding_of(cons, keys, &x);
    (x, binding)
}

/// The keys of the constraints whose dual value is above [`BINDING_DUAL`] of the largest (an
/// interior point's binding constraints; `duals` as [`solve_with_duals`] returns them).
pub(super) fn binding_of_duals(keys: &[Key], duals: &[f64]) -> Vec<Key> {
    let top = duals.iter().fold(0.0f64, |m, v| m.max(*v));
    keys.iter()
        .zip(duals)
        .filter(|(_, &z)| top > 0.0 && z > BINDING_DUAL * top)
        .map(|(k, _)| *k)
        .collect()
}

/// A dual value above this fraction of the largest marks a binding constraint.
const BINDING_DUAL: f64 = 1e-3;

/// The keys of the constraints of `cons` that bind at `x` ([`BINDING_TOL`]).
pub(super) fn binding_of(cons: &[Con], keys: &[Key], x: &[f64]) -> Vec<Key> {
    cons.iter()
        .zip(keys)
        .filter(|(c, _)| c.excess(x) > -BINDING_TOL)
        .map(|(_, k)| *k)
        .collect()
}

/// The constraint `x` violates most (not in `skip`), with its excess.
fn most_violated(cons: &[Con], x: &[f64], skip: &[usize]) -> Option<(usize, f64)> {
    cons.iter()
        .enumerate()
        .filter(|(i, _)| !skip.contains(i))
        .map(|(i, c)| (i, c.excess(x)))
        .filter(|&(_, e)| e > MET_TOL)
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The active-set iteration from the working set `working` and the point `x`: each working
/// set's equality-constrained problem solved, its most negative multiplier dropped, else the
/// most violated constraint added, until none is violated and every multiplier is
/// non-negative (the KKT conditions: the point is the minimiser). None: a working set without
/// a solution, or more than [`MAX_WORKING_SET_CHANGES`] changes.
fn active_set(
    obj: &Objective,
    n: usize,
    cons: &[Con],
    mut working: Vec<usize>,
    x: &[f64],
) -> Option<Vec<f64>> {
    let mut x = x.to_vec();
    for _ in 0..=MAX_WORKING_SET_CHANGES {
        let (y, lambda) = equality_solve(obj, n, cons, &working, &x)?;
        // A negative multiplier: that constraint does not bind; drop the most negative.
        let scale = lambda.iter().fold(1.0f64, |m, l| m.max(l.abs()));
        if let Some((k, _)) = lambda
            .iter()
            .enumerate()
            .filter(|(_, &l)| l < -NEGATIVE_MULTIPLIER * scale)
            .min_by(|a, b| a.1.total_cmp(b.1))
        {
            working.remove(k);
            x = y;
            continue;
        }
        match most_violated(cons, &y, &working) {
            Some((i, _)) => {
                working.push(i);
                x = y;
            }
            None => {
                // Certified: the working set binds (Newton's tolerance), every other
                // constraint is met, the multipliers are non-negative.
                return meets_relaxed(cons, &y).then_some(y);
            }
        }
    }
    None
}

/// Every constraint met to round-off (the working set's ones bind to Newton's tolerance).
fn meets_relaxed(cons: &[Con], x: &[f64]) -> bool {
    cons.iter().all(|c| c.excess(x) <= MET_TOL)
}

/// Newton's method on the KKT system of `min f` subject to the working constraints as
/// equalities (a cone as `(|a|^2 - b^2) / 2 = 0`), from `x`: the point and its multipliers,
/// None when it does not converge in [`NEWTON_STEPS`] steps. Converged: the residual at the
/// point below [`NEWTON_EXACT_TOL`] (a linear working set after its one step), or below
/// [`NEWTON_RESIDUAL_TOL`] with a step from it below [`NEWTON_STEP_TOL`] (that step taken).
/// Each step solves the KKT system by the Schur complement of the Lagrangian's Hessian `W`
/// (Cholesky of `W`, then of `A W^-1 A^T`), else, where `W` is indefinite (a negative
/// multiplier on the way) or the working constraints depend on each other, by LU of the
/// whole system ([`kkt_step_lu`]).
fn equality_solve(
    obj: &Objective,
    n: usize,
    cons: &[Con],
    working: &[usize],
    x: &[f64],
) -> Option<(Vec<f64>, Vec<f64>)> {
    use nalgebra::{DMatrix, DVector, DVectorView};
    let m = working.len();
    let mut x = DVector::from_column_slice(x);
    let mut lambda = DVector::<f64>::zeros(m);
    let h2 = DMatrix::from_row_slice(n, n, &obj.h) * 2.0;
    let g2 = DVector::from_column_slice(&obj.g) * 2.0;
    let mut a = DMatrix::<f64>::zeros(m, n);
    let mut c = DVector::<f64>::zeros(m);
    for _ in 0..NEWTON_STEPS {
        // The working constraints' gradients (rows of `a`) and values at `x`.
        let grad = &h2 * &x + &g2;
        let mut size = grad.amax().max(1.0);
        for (k, &i) in working.iter().enumerate() {
            match &cons[i] {
                Con::Cone { a0, gx, gy, b } => {
                    let (ax, ay) = cone_at(a0, gx, gy, x.as_slice());
                    for j in 0..n {
                        a[(k, j)] = gx[j] * ax + gy[j] * ay;
                    }
                    c[k] = 0.5 * (ax * ax + ay * ay - b * b);
                    size = size.max(b * b);
                }
                Con::Row { r, rhs } => {
                    for j in 0..n {
                        a[(k, j)] = r[j];
                    }
                    c[k] = dot(r, x.as_slice()) - rhs;
                    size = size.max(rhs.abs());
                }
            }
        }
        let f = grad + a.tr_mul(&lambda);
        let residual = f.amax().max(c.amax());
        if residual <= NEWTON_EXACT_TOL * size {
            return Some((x.as_slice().to_vec(), lambda.as_slice().to_vec()));
        }
        // The Lagrangian's Hessian: the objective's plus each cone's multiplier times its
        // curvature `gx gx^T + gy gy^T`.
        let mut w = h2.clone();
        for (k, &i) in working.iter().enumerate() {
            if let Con::Cone { gx, gy, .. } = &cons[i] {
                let l = lambda[k];
                if l != 0.0 {
                    let (gx, gy) = (
                        DVectorView::from_slice(gx, n),
                        DVectorView::from_slice(gy, n),
                    );
                    w.ger(l, &gx, &gx, 1.0);
                    w.ger(l, &gy, &gy, 1.0);
                }
            }
        }
        let (dx, dl) = match kkt_step_schur(&w, &a, &f, &c) {
            Some(s) => s,
            None => kkt_step_lu(&w, &a, &f, &c)?,
        };
        if !(dx.iter().all(|v| v.is_finite()) && dl.iter().all(|v| v.is_finite())) {
            return None;
        }
        x += &dx;
        lambda += &dl;
        let xs = x.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        if dx.amax() <= NEWTON_STEP_TOL * xs && residual <= NEWTON_RESIDUAL_TOL * size {
            return Some((x.as_slice().to_vec(), lambda.as_slice().to_vec()));
        }
    }
    None
}

/// The smallest pivot of the Schur complement's Cholesky factor, squared, relative to its
/// largest diagonal entry, below which the working constraints count as dependent.
const SCHUR_PIVOT_TOL: f64 = 1e-12;

/// The Newton step `(dx, dl)` of `[[W, A^T], [A, 0]] (dx, dl) = -(f, c)` by the Schur
/// complement: with `W = L L^T`, `B = L^-1 A^T` and `u = L^-1 f`, `S = B^T B`,
/// `S dl = c - B^T u` and `dx = -L^-T (u + B dl)`. None where `W` is not positive definite,
/// `S` is (nearly) singular or the step is not finite.
fn kkt_step_schur(
    w: &nalgebra::DMatrix<f64>,
    a: &nalgebra::DMatrix<f64>,
    f: &nalgebra::DVector<f64>,
    c: &nalgebra::DVector<f64>,
) -> Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)> {
    let cw = w.clone().cholesky()?;
    let l = cw.l_dirty();
    let u = l.solve_lower_triangular(f)?;
    if a.nrows() == 0 {
        return Some((
            -l.tr_solve_lower_triangular(&u)?,
            nalgebra::DVector::zeros(0),
        ));
    }
    let b = l.solve_lower_triangular(&a.transpose())?;
    let s = b.tr_mul(&b);
    let top = s.diagonal().amax();
    let cs = s.cholesky()?;
    let pivot = cs
        .l_dirty()
        .diagonal()
        .iter()
        .fold(f64::INFINITY, |m, v| m.min(v * v));
    if !(top > 0.0 && pivot > SCHUR_PIVOT_TOL * top) {
        return None;
    }
    let dl = cs.solve(&(c - b.tr_mul(&u)));
    let dx = -l.tr_solve_lower_triangular(&(u + &b * &dl))?;
    // A tiny pivot of W that Cholesky accepted can still overflow: then LU decides.
    (dx.iter().chain(dl.iter()).all(|v| v.is_finite())).then_some((dx, dl))
}

/// The Newton step of [`kkt_step_schur`]'s system by LU of the whole matrix. Working
/// constraints that depend on each other (three limits on one sample's two-dimensional
/// acceleration, neighbouring jerk cones) make it singular: then a small regularisation of
/// the multipliers' block picks one of the multiplier vectors (the residual is the exact one,
/// so the point still meets the equations).
fn kkt_step_lu(
    w: &nalgebra::DMatrix<f64>,
    a: &nalgebra::DMatrix<f64>,
    f: &nalgebra::DVector<f64>,
    c: &nalgebra::DVector<f64>,
) -> Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)> {
    let (n, m) = (w.nrows(), a.nrows());
    let mut jac = nalgebra::DMatrix::<f64>::zeros(n + m, n + m);
    jac.view_mut((0, 0), (n, n)).copy_from(w);
    jac.view_mut((n, 0), (m, n)).copy_from(a);
    jac.view_mut((0, n), (n, m)).copy_from(&a.transpose());
    let mut rhs = nalgebra::DVector::<f64>::zeros(n + m);
    rhs.rows_mut(0, n).copy_from(&(-f));
    rhs.rows_mut(n, m).copy_from(&(-c));
    let reg = DEPENDENT_REGULARISATION * (0..n).fold(1e-300f64, |mx, k| mx.max(w[(k, k)].abs()));
    let step = match jac.clone().lu().solve(&rhs) {
        Some(s) if s.iter().all(|v| v.is_finite()) => s,
        _ => {
            for k in 0..m {
                jac[(n + k, n + k)] = -reg;
            }
            jac.lu().solve(&rhs)?
        }
    };
    Some((step.rows(0, n).into_owned(), step.rows(n, m).into_owned()))
}

/// Accelerations `|a_c|` of `theta` at every judged sample (from the affine map).
pub(super) fn accel_norms(map: &Affine, theta: &[f64], v0: [f64; 2], dt: f64) -> Vec<f64> {
    let p = map.positions(theta);
    crate::plan::check::accelerations(&p, dt, v0)
        .a
        .iter()
        .map(|a| norm(a[0], a[1]))
        .collect()
}

/// clarabel found a solution (to its tolerances or nearly).
pub(super) fn status_ok(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// clarabel found the program infeasible (or nearly).
pub(super) fn infeasible_status(s: SolverStatus) -> bool {
    matches!(
        s,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
    )
}

#[cfg(test)]
mod tests {
    use super::super::program::Extra;
    use super::*;

    #[test]
    fn the_schur_complement_step_is_the_whole_systems_step() {
        // A positive definite W (n = 6) and m = 3 independent constraint rows, filled by a
        // fixed linear congruential sequence: the Schur complement's step solves the same
        // KKT system as LU of the whole matrix; dependent rows are left to LU.
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (n, m) = (6, 3);
        let g = nalgebra::DMatrix::from_fn(n, n, |_, _| next());
        let w = &g * g.transpose() + nalgebra::DMatrix::identity(n, n) * 0.5;
        let a = nalgebra::DMatrix::from_fn(m, n, |_, _| next());
        let f = nalgebra::DVector::from_fn(n, |_, _| next());
        let c = nalgebra::DVector::from_fn(m, |_, _| next());
        let (dx, dl) = kkt_step_schur(&w, &a, &f, &c).expect("positive definite, independent");
        let (ex, el) = kkt_step_lu(&w, &a, &f, &c).unwrap();
        assert!((&dx - &ex).amax() < 1e-10 && (&dl - &el).amax() < 1e-10);
        // The step meets the system: W dx + A^T dl = -f, A dx = -c.
        assert!((&w * &dx + a.transpose() * &dl + &f).amax() < 1e-10);
        assert!((&a * &dx + &c).amax() < 1e-10);
        // A row repeated: the Schur complement is singular, and the step is LU's.
        let mut dep = a.clone().insert_row(m, 0.0);
        let first = a.row(0).into_owned();
        dep.row_mut(m).copy_from(&first);
        let c2 = c.clone().insert_row(m, c[0]);
        assert!(kkt_step_schur(&w, &dep, &f, &c2).is_none());
        // An indefinite W: not its case either.
        let neg = -&w;
        assert!(kkt_step_schur(&neg, &a, &f, &c).is_none());
    }

    /// A program of `map` and `obj` with the cones at `samples` and the box on `boxed`.
    fn program<'p>(
        map: &'p Affine,
        obj: &'p Objective,
        dt: f64,
        samples: &'p [usize],
        bound: f64,
        extra: &'p Extra,
        boxed: &'p [usize],
    ) -> Program<'p> {
        Program {
            map,
            obj,
            v0: [0.0; 2],
            dt,
            samples,
            bound: Some(bound),
            extra,
            boxed,
        }
    }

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
            tie: None,
        };
        let x = minimiser(&obj, n).unwrap();
        let boxed: Vec<usize> = (0..n).collect();
        let extra = Extra {
            jerk_bound: f64::INFINITY,
            ..Extra::default()
        };
        let prog = program(&map, &obj, 0.1, &[], 1.0, &extra, &boxed);
        assert!(meets(&prog, 1.0, &x));
        let (y, status, _) = solve(&prog, TimeLimit::Off).unwrap();
        assert!(status_ok(status), "{status:?}");
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-5 * (1.0 + b.abs()), "{x:?} vs {y:?}");
        }
        // A box that cuts the minimiser off: it does not meet the program.
        let mut tight = obj;
        tight.hi[2] = x[2] - 0.1;
        let prog = program(&map, &tight, 0.1, &[], 1.0, &extra, &boxed);
        assert!(!meets(&prog, 1.0, &x));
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
            tie: None,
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
        let prog = program(&map, &obj, dt, &samples, bound, &extra, &[]);
        let (x, binding) = direct_solve(&prog, None).unwrap();
        let (y, duals, status, _) = solve_with_duals(&prog, TimeLimit::Off).unwrap();
        assert!(status_ok(status), "{status:?}");
        // The constraints binding at the active-set solution are those with clarabel's
        // dual values, and a solve started from them (as a re-solve is) is the same point.
        let keys: Vec<Key> = prog
            .constraints(bound)
            .into_iter()
            .map(|(k, _)| k)
            .collect();
        assert_eq!(duals.len(), keys.len());
        let mut by_duals = binding_of_duals(&keys, &duals);
        let mut sorted = binding.clone();
        by_duals.sort_by_key(|k| format!("{k:?}"));
        sorted.sort_by_key(|k| format!("{k:?}"));
        assert_eq!(by_duals, sorted);
        let hint = Hint {
            theta: y.clone(),
            binding,
        };
        let (z, _) = direct_solve(&prog, Some(&hint)).unwrap();
        for (a, b) in x.iter().zip(&z) {
            assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{x:?} vs {z:?}");
        }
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
