//! Learning primitive types from human driving (SPEC.md §2): [`demo`] reads and prepares
//! demonstrations (steps 1-3), this module learns one type from them (steps 3-6), and [`ngsim`]
//! turns the NGSIM segments into demonstration files.
//!
//! This module, learning one type from Q demonstrations (SPEC.md §2 steps 3-6): demonstrated
//! forcing, SVD with the sign convention, basis weights by ridge regression, every
//! demonstration's fine-tuning parameters `s` and their statistics; and fitting `s` of a
//! demonstration a type was not learned from.

pub mod demo;
pub mod ngsim;

use crate::model::library::{self, Learning, Nominal, PrimitiveType, RejectedDemo, Shape};
use crate::model::primitive::{self, Model};
use demo::{Demonstration, Preparation, Prepared};
use nalgebra::{DMatrix, DVector};
use std::fmt;

/// How J is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JChoice {
    /// A given number of fine-tuning parameters per axis.
    Given(usize),
    /// The smallest J whose leading singular values hold at least this fraction of the
    /// spectrum's energy (sum of squares) on both axes.
    Energy(f64),
}

/// Settings of learning.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnSettings {
    /// The equations' constants stored with the type.
    pub model: Model,
    /// How J is chosen (SPEC's shipped default: 5).
    pub j: JChoice,
    /// Ridge term of the weight regression (on the dimensionless design matrix).
    pub ridge: f64,
    /// Smoothing and rejection of demonstrations.
    pub preparation: Preparation,
}

impl Default for LearnSettings {
    /// SPEC.md's defaults: its [`Model`], J = 5, ridge 1e-6, no smoothing, no spike bound.
    fn default() -> Self {
        LearnSettings {
            model: Model::default(),
            j: JChoice::Given(5),
            ridge: 1e-6,
            preparation: Preparation::default(),
        }
    }
}

impl LearnSettings {
    /// Checks every setting; the error names the first unusable one.
    pub fn validate(&self) -> Result<(), LearnError> {
        self.model.validate().map_err(LearnError::Settings)?;
        self.preparation.validate().map_err(LearnError::Settings)?;
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(LearnError::Settings(format!(
                "ridge must be >= 0 and finite, got {}",
                self.ridge
            )));
        }
        Ok(())
    }
}

/// An error of learning.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum LearnError {
    /// A setting is unusable.
    Settings(String),
    /// Too few usable demonstrations.
    TooFew {
        /// Usable demonstrations.
        usable: usize,
        /// Needed.
        needed: usize,
        /// Rejections, as `segment: reason`.
        rejected: Vec<String>,
    },
    /// The linear algebra failed (a singular system).
    Numerical(String),
}

impl fmt::Display for LearnError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LearnError::Settings(s) => write!(f, "learning settings: {s}"),
            LearnError::TooFew {
                usable,
                needed,
                rejected,
            } => {
                write!(
                    f,
                    "{usable} usable demonstrations, learning needs at least {needed}"
                )?;
                if !rejected.is_empty() {
                    write!(f, "; rejected: {}", rejected.join("; "))?;
                }
                Ok(())
            }
            LearnError::Numerical(s) => write!(f, "learning failed numerically: {s}"),
        }
    }
}

impl std::error::Error for LearnError {}

/// The design matrix `A[c, i] = z(t_c) psi_i(t_c) / sum_l psi_l(t_c)` on the normalised grid
/// `u_c = c / C`: dimensionless and the same for every duration (C x N).
pub fn design_matrix(model: &Model) -> DMatrix<f64> {
    let c = model.samples;
    let n = model.kernels();
    let mut a = DMatrix::zeros(c, n);
    let mut k = vec![0.0; n];
    // z(t_c) with dt = T / C and t_c = c dt is sigma(alpha_z (C + m - c)), for any T.
    let gate = primitive::Gate::in_samples(model);
    for row in 0..c {
        let z = gate.z(row as f64);
        primitive::normalised_kernels(row as f64 / c as f64, &model.centres, &model.widths, &mut k);
        for i in 0..n {
            a[(row, i)] = z * k[i];
        }
    }
    a
}

/// The demonstrated forcing of one axis (eq. 10):
/// `f_dem = x'' - alpha (beta (r - x) - x')` with `r` from `b = 0`, the goal and `T_q`.
pub fn demonstrated_forcing(model: &Model, d: &Prepared, axis: usize) -> Vec<f64> {
    (0..d.t.len())
        .map(|c| {
            let r = primitive::goal(d.t[c], 0.0, d.goal[axis], d.duration);
            d.a[axis][c] - model.alpha * (model.beta * (r - d.ps[axis][c]) - d.vs[axis][c])
        })
        .collect()
}

/// Everything learning computed, beyond the type itself (for tests and reports).
#[derive(Clone, Debug)]
pub struct Learned {
    /// The learned type.
    pub ty: PrimitiveType,
    /// The prepared demonstrations learned from, in the order of the type's `s` rows.
    pub prepared: Vec<Prepared>,
}

fn mean_cov(s: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let q = s.len();
    let j = s[0].len();
    let mut mean = vec![0.0; j];
    for row in s {
        for (m, v) in mean.iter_mut().zip(row) {
            *m += v;
        }
    }
    mean.iter_mut().for_each(|m| *m /= q as f64);
    let mut cov = vec![vec![0.0; j]; j];
    for row in s {
        for a in 0..j {
            for b in 0..j {
                cov[a][b] += (row[a] - mean[a]) * (row[b] - mean[b]);
            }
        }
    }
    let div = (q - 1).max(1) as f64;
    cov.iter_mut().flatten().for_each(|c| *c /= div);
    (mean, cov)
}

fn range(v: impl Iterator<Item = f64>) -> [f64; 2] {
    v.fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], x| {
        [lo.min(x), hi.max(x)]
    })
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

/// Per-axis SVD result.
struct AxisSvd {
    singular: Vec<f64>,
    /// Q x J.
    s: Vec<Vec<f64>>,
    /// J x C.
    basis: DMatrix<f64>,
}

fn axis_svd(f: DMatrix<f64>, j: usize) -> Result<AxisSvd, LearnError> {
    let svd = nalgebra::SVD::try_new(f, true, true, 1e-15, 10_000)
        .ok_or_else(|| LearnError::Numerical("the SVD did not converge".into()))?;
    let mut u = svd.u.expect("u requested");
    let mut vt = svd.v_t.expect("v_t requested");
    let sv = svd.singular_values;
    for col in 0..u.ncols() {
        let mut big = 0.0_f64;
        for r in 0..u.nrows() {
            if u[(r, col)].abs() > big.abs() {
                big = u[(r, col)];
            }
        }
        if big < 0.0 {
            u.column_mut(col).neg_mut();
            vt.row_mut(col).neg_mut();
        }
    }
    let q = u.nrows();
    let s = (0..q)
        .map(|r| (0..j).map(|c| u[(r, c)]).collect())
        .collect();
    let mut basis = DMatrix::zeros(j, vt.ncols());
    for r in 0..j {
        for c in 0..vt.ncols() {
            basis[(r, c)] = sv[r] * vt[(r, c)];
        }
    }
    Ok(AxisSvd {
        singular: sv.iter().copied().collect(),
        s,
        basis,
    })
}

/// Chooses J from the spectra.
fn choose_j(choice: JChoice, sx: &[f64], sy: &[f64], q: usize) -> Result<usize, LearnError> {
    let rank = sx.len().min(sy.len());
    match choice {
        JChoice::Given(j) => {
            if j == 0 || j > rank {
                Err(LearnError::Settings(format!(
                    "j = {j} must be between 1 and the number of usable demonstrations ({q}) and samples"
                )))
            } else {
                Ok(j)
            }
        }
        JChoice::Energy(frac) => {
            if !(frac > 0.0 && frac <= 1.0) {
                return Err(LearnError::Settings(format!(
                    "energy fraction must be in (0, 1], got {frac}"
                )));
            }
            let need = |s: &[f64]| {
                let total: f64 = s.iter().map(|v| v * v).sum();
                let mut acc = 0.0;
                for (k, v) in s.iter().enumerate() {
                    acc += v * v;
                    if acc >= frac * total * (1.0 - 1e-12) {
                        return k + 1;
                    }
                }
                s.len()
            };
            Ok(need(sx).max(need(sy)).min(rank))
        }
    }
}

/// Ridge regression of the weights: `(A^T A + ridge I) w_j = A^T D_j / alpha_w` (J x N).
fn fit_weights(
    a: &DMatrix<f64>,
    basis: &DMatrix<f64>,
    ridge: f64,
    alpha_w: f64,
) -> Result<Vec<Vec<f64>>, LearnError> {
    let n = a.ncols();
    let ata = a.transpose() * a + DMatrix::identity(n, n) * ridge;
    let chol = ata.clone().cholesky();
    let mut w = vec![];
    for j in 0..basis.nrows() {
        let rhs = a.transpose() * basis.row(j).transpose() / alpha_w;
        let sol = match &chol {
            Some(c) => c.solve(&rhs),
            None => ata
                .clone()
                .svd(true, true)
                .solve(&rhs, 1e-14)
                .map_err(|e| LearnError::Numerical(e.to_string()))?,
        };
        w.push(sol.iter().copied().collect());
    }
    Ok(w)
}

/// Learns type `id` from demonstrations (SPEC.md §2). Unusable demonstrations are set aside with
/// their reason (kept in the type's `learning.rejected`); `demos_file` is stored as provenance.
pub fn learn(
    id: &str,
    demos: &[Demonstration],
    demos_file: &str,
    settings: &LearnSettings,
) -> Result<Learned, LearnError> {
    settings.validate()?;
    let mut prepared = vec![];
    let mut rejected = vec![];
    for d in demos {
        match demo::prepare(d, settings.model.samples, &settings.preparation) {
            Ok(p) => prepared.push(p),
            Err(r) => rejected.push(RejectedDemo {
                segment: d.id.clone(),
                reason: r.to_string(),
            }),
        }
    }
    learn_prepared(id, prepared, rejected, demos_file, settings)
}

/// Learns type `id` from demonstrations that are already prepared (SPEC.md §2 steps 3-6);
/// `rejected` are kept in the type's provenance.
pub fn learn_prepared(
    id: &str,
    prepared: Vec<Prepared>,
    rejected: Vec<RejectedDemo>,
    demos_file: &str,
    settings: &LearnSettings,
) -> Result<Learned, LearnError> {
    settings.validate()?;
    let model = &settings.model;
    if let Some(p) = prepared.iter().find(|p| p.t.len() != model.samples) {
        return Err(LearnError::Settings(format!(
            "demonstration {} has {} samples, the model uses {}",
            p.id,
            p.t.len(),
            model.samples
        )));
    }
    let q = prepared.len();
    let needed = match settings.j {
        JChoice::Given(j) => j.max(2),
        JChoice::Energy(_) => 2,
    };
    if q < needed {
        return Err(LearnError::TooFew {
            usable: q,
            needed,
            rejected: rejected
                .iter()
                .map(|r| format!("{}: {}", r.segment, r.reason))
                .collect(),
        });
    }
    let c = model.samples;
    let mut fx = DMatrix::zeros(q, c);
    let mut fy = DMatrix::zeros(q, c);
    for (row, p) in prepared.iter().enumerate() {
        for (col, v) in demonstrated_forcing(model, p, 0).into_iter().enumerate() {
            fx[(row, col)] = v;
        }
        for (col, v) in demonstrated_forcing(model, p, 1).into_iter().enumerate() {
            fy[(row, col)] = v;
        }
    }
    if fx.iter().chain(fy.iter()).any(|v| !v.is_finite()) {
        return Err(LearnError::Numerical(
            "the demonstrated forcing is not finite".into(),
        ));
    }
    let full = q.min(c);
    let sx = axis_svd(fx, full)?;
    let sy = axis_svd(fy, full)?;
    let j = choose_j(settings.j, &sx.singular, &sy.singular, q)?;
    let take = |a: &AxisSvd| -> (Vec<Vec<f64>>, DMatrix<f64>) {
        (
            a.s.iter().map(|r| r[..j].to_vec()).collect(),
            a.basis.rows(0, j).into_owned(),
        )
    };
    let (s_x, bx) = take(&sx);
    let (s_y, by) = take(&sy);
    let a = design_matrix(model);
    let w_x = fit_weights(&a, &bx, settings.ridge, model.alpha_w)?;
    let w_y = fit_weights(&a, &by, settings.ridge, model.alpha_w)?;
    let (s_mean_x, s_cov_x) = mean_cov(&s_x);
    let (s_mean_y, s_cov_y) = mean_cov(&s_y);

    let v0: Vec<[f64; 2]> = prepared.iter().map(|p| p.v0_learned()).collect();
    let nominal = Nominal {
        duration: mean(prepared.iter().map(|p| p.duration)),
        duration_range: range(prepared.iter().map(|p| p.duration)),
        v0: [mean(v0.iter().map(|v| v[0])), mean(v0.iter().map(|v| v[1]))],
        v0_x_range: range(v0.iter().map(|v| v[0])),
        v0_y_range: range(v0.iter().map(|v| v[1])),
        speed0_range: range(v0.iter().map(|v| v[0].hypot(v[1]))),
        goal: [
            mean(prepared.iter().map(|p| p.goal[0])),
            mean(prepared.iter().map(|p| p.goal[1])),
        ],
        goal_x_range: range(prepared.iter().map(|p| p.goal[0])),
        goal_y_range: range(prepared.iter().map(|p| p.goal[1])),
    };
    let ty = PrimitiveType {
        format: library::FORMAT,
        id: id.to_string(),
        model: model.clone(),
        learning: Learning {
            demos: demos_file.to_string(),
            j,
            ridge: settings.ridge,
            preparation: settings.preparation,
            segments: prepared.iter().map(|p| p.id.clone()).collect(),
            rejected,
        },
        shape: Shape {
            singular_values_x: sx.singular,
            singular_values_y: sy.singular,
            w_x,
            w_y,
            s_x,
            s_y,
            s_mean_x,
            s_mean_y,
            s_cov_x,
            s_cov_y,
        },
        nominal,
    };
    ty.validate(id)
        .map_err(|e| LearnError::Numerical(e.to_string()))?;
    Ok(Learned { ty, prepared })
}

/// The settings a type was learned with, with another J (for relearning).
pub fn settings_of(ty: &PrimitiveType, j: Option<usize>) -> LearnSettings {
    LearnSettings {
        model: ty.model.clone(),
        j: JChoice::Given(j.unwrap_or(ty.learning.j)),
        ridge: ty.learning.ridge,
        preparation: ty.learning.preparation,
    }
}

/// Fits `s` of a demonstration the type was not learned from, per axis, by least squares of its
/// demonstrated forcing against the learned basis `alpha_w z(t_c) phi_j(t_c)` (SPEC.md §2).
pub fn fit_s(ty: &PrimitiveType, d: &Prepared) -> Result<[Vec<f64>; 2], LearnError> {
    let model = &ty.model;
    if d.t.len() != model.samples {
        return Err(LearnError::Settings(format!(
            "demonstration {} has {} samples, the type uses {}",
            d.id,
            d.t.len(),
            model.samples
        )));
    }
    let a = design_matrix(model);
    let mut out: [Vec<f64>; 2] = [vec![], vec![]];
    for (axis, w) in [&ty.shape.w_x, &ty.shape.w_y].into_iter().enumerate() {
        let j = w.len();
        let wm = DMatrix::from_fn(model.kernels(), j, |i, jj| w[jj][i]);
        let b = &a * wm * model.alpha_w;
        let f = DVector::from_vec(demonstrated_forcing(model, d, axis));
        let svd = b.svd(true, true);
        let s = svd
            .solve(&f, 1e-12)
            .map_err(|e| LearnError::Numerical(e.to_string()))?;
        out[axis] = s.iter().copied().collect();
    }
    Ok(out)
}
