//! `primo eval commonroad`: every planning problem of CommonRoad files imported
//! ([`crate::import::commonroad`]) and planned at the import's limit, each judged by primo's
//! own checker: whether a plan came back (else why not), its goal parts, its limit peaks and
//! contact, and its planning time. A problem is a success when its plan keeps the limit, is
//! collision-free and meets the goal (for an imported problem, which always has a goal,
//! `primo plan`'s exit 0). CommonRoad's own verdict on the
//! same solutions is `scripts/commonroad/validate.py`'s.

use crate::import::commonroad;
use crate::model::library::Library;
use crate::plan::goal::GoalReport;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One planning problem's result.
#[derive(Clone, Debug, Serialize)]
pub struct Problem {
    /// The CommonRoad file.
    pub file: String,
    /// The planning problem's id.
    pub problem: u64,
    /// What became of it.
    pub outcome: Outcome,
}

/// What became of one planning problem.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The import failed: why.
    NotImported {
        /// The import's error.
        error: String,
    },
    /// Imported, but no plan came back: why.
    NoPlan {
        /// The planner's error.
        error: String,
        /// The planning time, s.
        plan_time_s: f64,
        /// The candidate sequences planned.
        candidates: usize,
    },
    /// A plan came back.
    Planned(Box<Planned>),
}

/// A returned plan's figures.
#[derive(Clone, Debug, Serialize)]
pub struct Planned {
    /// Kept the limit, collision-free and met the goal.
    pub success: bool,
    /// The judgement against the goal.
    pub goal: Option<GoalReport>,
    /// The limit kept, by the checker.
    pub compliant: bool,
    /// No contact with an obstacle or road boundary.
    pub collision_free: bool,
    /// The acceleration limit, m/s^2.
    pub limit: f64,
    /// Peak acceleration, m/s^2, and its longitudinal and lateral parts.
    pub a_max: f64,
    /// Peak longitudinal acceleration, m/s^2.
    pub a_lon_max: f64,
    /// Peak lateral acceleration, m/s^2.
    pub a_lat_max: f64,
    /// Peak acceleration between the output samples (the trajectory re-sampled every 0.01
    /// s), m/s^2, and whether the limit holds there too (in `success` where the scenario judges
    /// it there, `[limits] between_samples`, as imports do).
    pub between_samples: Option<(f64, bool)>,
    /// The planning time (the optimised plan alone, after the import), s.
    pub plan_time_s: f64,
    /// The candidate sequences planned (the import's proposals).
    pub candidates: usize,
}

/// The CommonRoad files among `paths` (files as given; folders: their `.xml` and `.xml.gz`
/// files, sorted by name).
pub fn files_of(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = vec![];
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| {
                    let n = q.file_name().and_then(|n| n.to_str()).unwrap_or("");
                    n.ends_with(".xml") || n.ends_with(".xml.gz")
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(format!(
                    "{}: no CommonRoad files (*.xml, *.xml.gz) in this folder",
                    p.display()
                ));
            }
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Every planning problem of `file`, imported and planned. A file that cannot be read counts
/// as one problem not imported.
pub fn evaluate_file(file: &Path, lib: &Library) -> Vec<Problem> {
    evaluate_file_with(file, lib, commonroad::Search::Proposals)
}

/// [`evaluate_file`] with the import's search `search`.
pub fn evaluate_file_with(file: &Path, lib: &Library, search: commonroad::Search) -> Vec<Problem> {
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.display().to_string());
    let ids = match commonroad::problem_ids(file) {
        Ok(ids) if !ids.is_empty() => ids,
        Ok(_) => {
            return vec![Problem {
                file: name,
                problem: 0,
                outcome: Outcome::NotImported {
                    error: "the file has no planning problem".into(),
                },
            }]
        }
        Err(e) => {
            return vec![Problem {
                file: name,
                problem: 0,
                outcome: Outcome::NotImported {
                    error: e.to_string(),
                },
            }]
        }
    };
    ids.into_iter()
        .map(|id| Problem {
            file: name.clone(),
            problem: id,
            outcome: evaluate_problem(file, id, lib, search),
        })
        .collect()
}

fn evaluate_problem(file: &Path, id: u64, lib: &Library, search: commonroad::Search) -> Outcome {
    let sc = match commonroad::import_with(file, None, Some(id), search, lib) {
        Ok(sc) => sc,
        Err(e) => {
            return Outcome::NotImported {
                error: e.to_string(),
            }
        }
    };
    let candidates = sc.select.as_ref().map_or(1, |s| s.candidates.len());
    let planner = crate::plan::planner::Planner::new(lib.clone());
    let started = Instant::now();
    // An import with several proposals is a selection (`primo plan`'s: the best plan, or the
    // closest to the goal); one proposal is planned as it is.
    let result = match &sc.select {
        None => crate::plan::plan_optimised(&sc, lib)
            .map(|(p, _)| p)
            .map_err(|e| e.to_string()),
        Some(_) => match planner.select(&sc) {
            Err(e) => Err(e.to_string()),
            Ok(sel) => match sel.best.or(sel.closest) {
                Some(i) => Ok(sel.ranking[i].plan().expect("ranked").clone()),
                None => Err(format!(
                    "no candidate of {}: {}",
                    sel.ranking.len(),
                    sel.ranking
                        .iter()
                        .map(|r| r.rejected().unwrap_or("?"))
                        .collect::<Vec<_>>()
                        .join("; ")
                )),
            },
        },
    };
    let plan_time_s = started.elapsed().as_secs_f64();
    match result {
        Err(error) => Outcome::NoPlan {
            error,
            plan_time_s,
            candidates,
        },
        Ok(p) => {
            let compliant = p.compliance.as_ref().is_some_and(|c| c.compliant);
            let collision_free = p.collision.is_none();
            let goal_met = p.goal.as_ref().is_none_or(|g| g.met);
            Outcome::Planned(Box::new(Planned {
                success: compliant && collision_free && goal_met,
                goal: p.goal.clone(),
                compliant,
                collision_free,
                limit: sc.limits.as_ref().map_or(f64::NAN, |l| l.accel),
                a_max: p.metrics.a_max,
                a_lon_max: p.metrics.a_lon_max,
                a_lat_max: p.metrics.a_lat_max,
                between_samples: p
                    .between_samples
                    .as_ref()
                    .map(|b| (b.peaks.first().map_or(f64::NAN, |k| k.peak), b.within())),
                plan_time_s,
                candidates,
            }))
        }
    }
}

/// The summary of an evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Planning problems in all (a file that cannot be read counts as one).
    pub problems: usize,
    /// Imported.
    pub imported: usize,
    /// A plan came back.
    pub planned: usize,
    /// Plans that meet their goal.
    pub goal_met: usize,
    /// Successes (compliant, collision-free, goal met).
    pub success: usize,
    /// `success / problems`.
    pub rate: f64,
    /// Returned plans that exceed the limit between their output samples (every 0.01 s; such
    /// a plan is no success where its scenario judges the limit there, as imports do).
    pub over_between_samples: usize,
    /// Median planning time of the imported problems, s.
    pub plan_time_median_s: f64,
    /// Largest planning time, s.
    pub plan_time_max_s: f64,
}

/// The summary of `rows`.
pub fn summary(rows: &[Problem]) -> Summary {
    let mut times = vec![];
    let (mut imported, mut planned, mut goal_met, mut success, mut over) = (0, 0, 0, 0, 0);
    for r in rows {
        match &r.outcome {
            Outcome::NotImported { .. } => {}
            Outcome::NoPlan { plan_time_s, .. } => {
                imported += 1;
                times.push(*plan_time_s);
            }
            Outcome::Planned(p) => {
                imported += 1;
                planned += 1;
                times.push(p.plan_time_s);
                goal_met += usize::from(p.goal.as_ref().is_none_or(|g| g.met));
                success += usize::from(p.success);
                over += usize::from(p.between_samples.is_some_and(|b| !b.1));
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let median = match times.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => times[n / 2],
        n => (times[n / 2 - 1] + times[n / 2]) / 2.0,
    };
    Summary {
        problems: rows.len(),
        imported,
        planned,
        goal_met,
        success,
        rate: success as f64 / rows.len().max(1) as f64,
        over_between_samples: over,
        plan_time_median_s: median,
        plan_time_max_s: times.last().copied().unwrap_or(f64::NAN),
    }
}
