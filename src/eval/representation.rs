//! Evaluation of the representation (the paper's Table 1, SPEC.md §2): how closely a type's
//! regenerations reproduce the demonstrations, for several J, on the demonstrations it was
//! learned from and, with fitted `s`, on demonstrations it was not.

use crate::learn::demo::{self, Demonstration, Prepared};
use crate::learn::{self, LearnError};
use crate::model::dynamics::Integrator;
use crate::model::library::PrimitiveType;
use crate::model::regen::{self, Request};
use serde::Serialize;

/// Representation accuracy over a set of demonstrations.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Accuracy {
    /// Mean Euclidean position error over every demonstration and sample, m.
    pub mean_d: f64,
    /// Mean Euclidean velocity error, m/s.
    pub mean_v: f64,
    /// Per demonstration: mean position error, m.
    pub per_demo_d: Vec<f64>,
    /// Per demonstration: mean velocity error, m/s.
    pub per_demo_v: Vec<f64>,
}

/// Regenerates demonstration `d` with its own `b = 0`, `g`, `T_q`, the given `s` and its
/// finite-difference initial velocity, on its sample grid.
pub fn regenerate_demo(
    ty: &PrimitiveType,
    d: &Prepared,
    s: &[Vec<f64>; 2],
    integrator: &Integrator,
) -> Result<regen::Trajectory, LearnError> {
    let req = Request {
        duration: d.duration,
        start: [0.0, 0.0],
        goal: d.goal,
        v0: d.v0(),
        s_x: s[0].clone(),
        s_y: s[1].clone(),
    };
    regen::regenerate(ty, &req, &d.t, integrator).map_err(|e| LearnError::Numerical(e.to_string()))
}

/// The accuracy of regenerating each demonstration with its `s` (SPEC.md §2): against the
/// unsmoothed resampled positions and their finite-difference velocities.
pub fn accuracy(
    ty: &PrimitiveType,
    demos: &[Prepared],
    s: &[[Vec<f64>; 2]],
    integrator: &Integrator,
) -> Result<Accuracy, LearnError> {
    let mut per_d = vec![];
    let mut per_v = vec![];
    let (mut sum_d, mut sum_v, mut count) = (0.0, 0.0, 0usize);
    for (d, s) in demos.iter().zip(s) {
        let tr = regenerate_demo(ty, d, s, integrator)?;
        let (mut dd, mut dv) = (0.0, 0.0);
        for c in 0..d.t.len() {
            dd += (tr.p[0][c] - d.p[0][c]).hypot(tr.p[1][c] - d.p[1][c]);
            dv += (tr.v[0][c] - d.v[0][c]).hypot(tr.v[1][c] - d.v[1][c]);
        }
        let n = d.t.len();
        per_d.push(dd / n as f64);
        per_v.push(dv / n as f64);
        sum_d += dd;
        sum_v += dv;
        count += n;
    }
    let count = count.max(1) as f64;
    Ok(Accuracy {
        mean_d: sum_d / count,
        mean_v: sum_v / count,
        per_demo_d: per_d,
        per_demo_v: per_v,
    })
}

/// The learned `s` of every demonstration of a type, row by row.
pub fn learned_s(ty: &PrimitiveType) -> Vec<[Vec<f64>; 2]> {
    ty.shape
        .s_x
        .iter()
        .zip(&ty.shape.s_y)
        .map(|(x, y)| [x.clone(), y.clone()])
        .collect()
}

/// One row of Table 1.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    /// Fine-tuning parameters per axis.
    pub j: usize,
    /// Mean position error, m.
    pub mean_d: f64,
    /// Mean velocity error, m/s.
    pub mean_v: f64,
}

/// Table 1 on the training set: relearn the type from `demos` with each J of `js` (its other
/// settings unchanged) and measure each demonstration's regeneration with its own `s`.
pub fn table1(
    ty: &PrimitiveType,
    demos: &[Demonstration],
    js: &[usize],
    integrator: &Integrator,
) -> Result<Vec<Row>, LearnError> {
    let mut rows = vec![];
    for &j in js {
        let learned = learn::learn(
            &ty.id,
            demos,
            &ty.learning.demos,
            &learn::settings_of(ty, Some(j)),
        )?;
        let acc = accuracy(
            &learned.ty,
            &learned.prepared,
            &learned_s(&learned.ty),
            integrator,
        )?;
        rows.push(Row {
            j,
            mean_d: acc.mean_d,
            mean_v: acc.mean_v,
        });
    }
    Ok(rows)
}

/// Demonstrations a type was not learned from, prepared and with fitted `s`.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// The usable demonstrations, prepared with the type's settings.
    pub prepared: Vec<Prepared>,
    /// Their fitted `s` (x and y axis), in the same order.
    pub s: Vec<[Vec<f64>; 2]>,
    /// The others, as `segment: reason`.
    pub rejected: Vec<String>,
}

/// Prepares demonstrations with a type's settings and fits their `s`; rejected ones are
/// returned apart with their reasons.
pub fn fit_unseen(ty: &PrimitiveType, demos: &[Demonstration]) -> Result<Fitted, LearnError> {
    let mut prepared = vec![];
    let mut s = vec![];
    let mut rejected = vec![];
    for d in demos {
        match demo::prepare(d, ty.model.samples, &ty.learning.preparation) {
            Ok(p) => {
                s.push(learn::fit_s(ty, &p)?);
                prepared.push(p);
            }
            Err(r) => rejected.push(format!("{}: {r}", d.id)),
        }
    }
    Ok(Fitted {
        prepared,
        s,
        rejected,
    })
}

/// Table 1 on demonstrations a type was not learned from: for each J, relearn the type from
/// `train` and fit `s` of every demonstration of `unseen`.
pub fn table1_unseen(
    ty: &PrimitiveType,
    train: &[Demonstration],
    unseen: &[Demonstration],
    js: &[usize],
    integrator: &Integrator,
) -> Result<(Vec<Row>, usize), LearnError> {
    let mut rows = vec![];
    let mut used = 0;
    for &j in js {
        let learned = learn::learn(
            &ty.id,
            train,
            &ty.learning.demos,
            &learn::settings_of(ty, Some(j)),
        )?;
        let Fitted { prepared, s, .. } = fit_unseen(&learned.ty, unseen)?;
        if prepared.is_empty() {
            return Err(LearnError::TooFew {
                usable: 0,
                needed: 1,
                rejected: vec!["every unseen demonstration was rejected".into()],
            });
        }
        used = prepared.len();
        let acc = accuracy(&learned.ty, &prepared, &s, integrator)?;
        rows.push(Row {
            j,
            mean_d: acc.mean_d,
            mean_v: acc.mean_v,
        });
    }
    Ok((rows, used))
}

/// Splits the usable demonstrations of a type into `k` folds for hold-out tests: those its
/// settings would not reject are numbered in file order, and fold `f` holds out every one whose
/// number is `f` modulo `k` and trains on the others. Rejected ones go to neither side.
pub fn holdout_folds(
    ty: &PrimitiveType,
    demos: &[Demonstration],
    k: usize,
) -> Vec<(Vec<Demonstration>, Vec<Demonstration>)> {
    let usable: Vec<&Demonstration> = demos
        .iter()
        .filter(|d| demo::prepare(d, ty.model.samples, &ty.learning.preparation).is_ok())
        .collect();
    (0..k)
        .map(|f| {
            let (mut train, mut test) = (vec![], vec![]);
            for (i, d) in usable.iter().enumerate() {
                if i % k == f {
                    test.push((*d).clone());
                } else {
                    train.push((*d).clone());
                }
            }
            (train, test)
        })
        .filter(|(_, test)| !test.is_empty())
        .collect()
}

/// A `k`-fold hold-out test (cross-validation) of a type's representation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Holdout {
    /// Folds: each quarter (for `k = 4`) of the usable demonstrations is held out once.
    pub folds: usize,
    /// Usable demonstrations, each held out exactly once.
    pub q: usize,
    /// Training figures (learned `s`), averaged over the folds.
    pub train: Vec<Row>,
    /// Held-out figures (fitted `s`), over every held-out demonstration.
    pub test: Vec<Row>,
    /// J values left out because some fold trains on fewer demonstrations than J.
    pub skipped_j: Vec<usize>,
}

/// Runs a `k`-fold hold-out test: for each fold, learn on the rest with the type's settings and
/// each J of `js`, and fit `s` of the held-out demonstrations.
pub fn holdout(
    ty: &PrimitiveType,
    demos: &[Demonstration],
    k: usize,
    js: &[usize],
    integrator: &Integrator,
) -> Result<Holdout, LearnError> {
    let folds = holdout_folds(ty, demos, k);
    let smallest = folds.iter().map(|(tr, _)| tr.len()).min().unwrap_or(0);
    let (js, skipped_j): (Vec<usize>, Vec<usize>) = js.iter().partition(|&&j| j.max(2) <= smallest);
    let js = &js[..];
    let mut train = vec![(0.0, 0.0); js.len()];
    let mut test = vec![(0.0, 0.0, 0usize); js.len()];
    for (tr, te) in &folds {
        for (r, row) in table1(ty, tr, js, integrator)?.iter().enumerate() {
            train[r].0 += row.mean_d / folds.len() as f64;
            train[r].1 += row.mean_v / folds.len() as f64;
        }
        for (r, &j) in js.iter().enumerate() {
            let learned = learn::learn(
                &ty.id,
                tr,
                &ty.learning.demos,
                &learn::settings_of(ty, Some(j)),
            )?;
            let Fitted { prepared, s, .. } = fit_unseen(&learned.ty, te)?;
            let acc = accuracy(&learned.ty, &prepared, &s, integrator)?;
            test[r].0 += acc.per_demo_d.iter().sum::<f64>();
            test[r].1 += acc.per_demo_v.iter().sum::<f64>();
            test[r].2 += prepared.len();
        }
    }
    let q = test.first().map(|t| t.2).unwrap_or(0);
    Ok(Holdout {
        folds: folds.len(),
        q,
        train: js
            .iter()
            .zip(&train)
            .map(|(&j, t)| Row {
                j,
                mean_d: t.0,
                mean_v: t.1,
            })
            .collect(),
        test: js
            .iter()
            .zip(&test)
            .map(|(&j, t)| Row {
                j,
                mean_d: t.0 / t.2.max(1) as f64,
                mean_v: t.1 / t.2.max(1) as f64,
            })
            .collect(),
        skipped_j,
    })
}

/// `primo learn`'s overwrite rule, part one: the mean position error of the type already at `path` on `demos` (fitted `s`), or why
/// it cannot be had (the file does not load, or represents none of them).
pub fn existing_accuracy(path: &std::path::Path, demos: &[Demonstration]) -> Result<f64, String> {
    let old = PrimitiveType::load(path).map_err(|e| format!("it does not load ({e})"))?;
    let fitted = fit_unseen(&old, demos)
        .map_err(|e| format!("it cannot represent these demonstrations ({e})"))?;
    if fitted.prepared.is_empty() {
        return Err("its settings reject every one of these demonstrations".into());
    }
    let acc = accuracy(&old, &fitted.prepared, &fitted.s, &Integrator::default())
        .map_err(|e| format!("it cannot be evaluated ({e})"))?;
    if acc.mean_d.is_finite() {
        Ok(acc.mean_d)
    } else {
        Err(format!("its mean_d is {}", acc.mean_d))
    }
}

/// How much larger a new type's mean position error may be than the existing type's before
/// the new one counts as worse: 1 % (relative) and 0.1 mm (absolute), so that refitting the
/// same demonstrations with the same settings never counts as worse.
pub const WORSE_RELATIVE: f64 = 0.01;
/// See [`WORSE_RELATIVE`], m.
pub const WORSE_ABSOLUTE: f64 = 1e-4;

/// `primo learn`'s overwrite rule, part two: whether a new type with mean position error
/// `new` represents the demonstrations worse than the existing type's `old` (then `learn`
/// does not overwrite it without `--force`).
pub fn represents_worse(new: f64, old: f64) -> bool {
    new > old * (1.0 + WORSE_RELATIVE) + WORSE_ABSOLUTE
}
