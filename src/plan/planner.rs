//! The planner a motion planner embeds: built once from a [`Library`], called every cycle.
//! It plans requests ([`Planner::plan`]), re-plans them from a new start
//! ([`Planner::replan`]) and chooses the best of many candidate sequences in parallel
//! ([`Planner::select`]).
//!
//! A request is a [`Scenario`], built in code ([`Scenario::new`]) or read from a file. What a
//! request's sequence integrates depends only on its types, durations, output interval and
//! join settings ([`crate::plan::join::Basis`]): the planner keeps these bases, so a new start,
//! new targets, limits or obstacles integrate nothing, and every affine map and joined output
//! of the optimiser is a combination of the kept responses. A re-plan also starts the
//! optimiser from the previous plan's iterate, angles and constraints.
//!
//! Selection plans every candidate (every combination of the durations of every
//! `[[select.candidates]]`) on rayon's thread pool and ranks the compliant, collision-free
//! ones by [`cost`]. Its cost is one optimised plan per candidate: a screening plan (the
//! optimiser's first compliant, collision-free output, usually one program and one collision
//! scan; a program is mostly solved without clarabel, by the objective's unconstrained
//! minimiser or the active-set method, see [`crate::plan::optimise`]), spread over rayon's threads;
//! the winner is then optimised on to convergence. All candidates share one collision world.
//! Every candidate is planned: nothing is screened out before planning except candidates
//! whose primitives cannot reach the goal's side. By callgrind, a candidate of
//! benches/planner.rs (two primitives, 20 moving cars) costs about 3 M instructions with its
//! bases kept and about 8.5 M more to integrate them the first time (the output samples' and,
//! for the limit between them, the one every 0.01 s, which is most of it). A candidate that must steer round an obstacle costs more (in
//! `scenarios/select_lane_change.toml` the ones that pass close behind the truck take several
//! outer iterations with collision half-planes). README.md has the measured figures.
//!
//! ```
//! use primo::model::library::Library;
//! use primo::plan::planner::Planner;
//! use primo::scenario::{Limits, Scenario, SequenceEntry, StartState};
//! # let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("library");
//! let planner = Planner::new(Library::load(&dir)?);
//! let start = StartState::new([0.0, 0.0], 0.0, 14.0);
//! let mut request = Scenario::new(
//!     start,
//!     vec![SequenceEntry::new("lane_change_left", 4.0, [58.0, 3.5])],
//! );
//! request.limits = Some(Limits::accel(2.0));
//! let plan = planner.plan(&request)?;
//! assert!(plan.compliance.as_ref().unwrap().compliant);
//! let moved = StartState::new([1.4, 0.0], start.heading, start.speed);
//! let again = planner.replan(&plan, moved)?;
//! assert_eq!(again.samples.len(), plan.samples.len());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::model::dynamics::Integrator;
use crate::model::library::Library;
use crate::plan::join::{self, Basis, Entry, JoinError, JoinSettings, KernelWidth};
use crate::plan::{self, Plan, PlanError, PlanWith};
use crate::scenario::{Key, Scenario, SequenceEntry, StartState};
#[cfg(feature = "parallel")]
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Settings of a [`Planner`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// How many sequence bases (one per distinct types + durations + output interval) are
    /// kept; when full, the store is emptied (plans do not depend on it, only their speed).
    pub max_bases: usize,
    /// Plan the candidates of a selection in parallel (rayon's global pool; needs the
    /// `parallel` feature, without which they are planned one after the other).
    pub parallel: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_bases: 4096,
            parallel: true,
        }
    }
}

/// What identifies a basis: type ids, durations (bits), output interval (bits), kernel width
/// and gate delay (bits).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct BasisKey {
    types: Vec<(String, u64)>,
    dt: u64,
    width: KernelWidth,
    gate_delay: Option<u64>,
}

/// The planner: a library, settings and the bases it has integrated. `Send + Sync`: one
/// planner serves every thread.
#[derive(Debug)]
pub struct Planner {
    lib: Library,
    settings: Settings,
    integrator: Integrator,
    bases: Mutex<HashMap<BasisKey, Arc<Basis>>>,
}

impl Planner {
    /// A planner of `lib`'s primitives with the default [`Settings`].
    pub fn new(lib: Library) -> Planner {
        Planner::with_settings(lib, Settings::default())
    }

    /// A planner with `settings`.
    pub fn with_settings(lib: Library, settings: Settings) -> Planner {
        Planner {
            lib,
            settings,
            integrator: Integrator::default(),
            bases: Mutex::new(HashMap::new()),
        }
    }

    /// The library.
    pub fn library(&self) -> &Library {
        &self.lib
    }

    /// Forgets every kept basis (the next plans integrate theirs again, as a cold start).
    pub fn clear(&self) {
        if let Ok(mut m) = self.bases.lock() {
            m.clear();
        }
    }

    /// How many bases are kept now.
    pub fn cached_bases(&self) -> usize {
        self.bases.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// The basis of `entries` at the interval `dt`: kept, or integrated and kept.
    pub(crate) fn basis(
        &self,
        entries: &[Entry],
        dt: f64,
        js: &JoinSettings,
    ) -> Result<Arc<Basis>, JoinError> {
        let key = BasisKey {
            types: entries
                .iter()
                .map(|e| (e.ty.id.clone(), e.duration.to_bits()))
                .collect(),
            dt: dt.to_bits(),
            width: js.width,
            gate_delay: js.gate_delay.map(f64::to_bits),
        };
        if let Some(b) = self.bases.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return Ok(b);
        }
        // Integrated outside the lock: other threads go on meanwhile (two threads may
        // integrate the same basis once each; the results are the same bits).
        let b = Arc::new(Basis::new(entries, dt, js, &self.integrator)?);
        if let Ok(mut m) = self.bases.lock() {
            if m.len() >= self.settings.max_bases {
                m.clear();
            }
            m.insert(key, b.clone());
        }
        Ok(b)
    }

    /// Plans `request`: with `[limits]` the optimiser's plan (checked by the independent
    /// checker, collision-free), otherwise the proposed joining. The plan remembers what a
    /// [`Planner::replan`] reuses. An infeasible limit's smallest feasible value is the
    /// optimiser's estimate ([`Planner::plan_verified`] verifies it).
    pub fn plan(&self, request: &Scenario) -> Result<Plan, PlanError> {
        let bases = |e: &[Entry], h: f64, js: &JoinSettings| self.basis(e, h, js);
        Ok(plan::plan_with(request, &self.lib, &bases, PlanWith::default())?.0)
    }

    /// [`Planner::plan`], and on an infeasible limit its smallest feasible value verified as
    /// [`crate::plan::plan_optimised`] (`primo plan`) verifies it: planned again at the value
    /// until one plans (a few more plans, only on that error; a planning loop that only needs
    /// to know that no plan exists calls [`Planner::plan`]).
    pub fn plan_verified(&self, request: &Scenario) -> Result<Plan, PlanError> {
        self.plan(request)
            .map_err(|e| plan::verified(e, request, &self.lib))
    }

    /// Re-plans `previous`'s request from `start`, once (the vehicle moved on; sequence, targets,
    /// limits and obstacles unchanged; the sequence starts anew there, its running primitive's
    /// phase not carried over: a closed loop that continues the running plan is
    /// [`crate::plan::drive::Drive`]): the kept basis, and the previous plan's `s`, goals,
    /// angles and active constraints start the optimiser, which returns its first compliant,
    /// collision-free output (one linearisation when that passes: the real-time iteration of
    /// a planning loop, [`crate::plan::optimise::Warm::first_compliant`]), so the proposed joining,
    /// screening and re-solving rounds are skipped. Should that start fail, the request is
    /// planned afresh, so a re-plan fails only where [`Planner::plan`] fails. A plan without
    /// memory (not made by a planner) is an error.
    pub fn replan(&self, previous: &Plan, start: StartState) -> Result<Plan, PlanError> {
        let mut request = memory_of(previous)?.request.clone();
        request.start = start;
        self.replan_request(previous, &request)
    }

    /// Plans `request` once, a later cycle's request of `previous`'s sequence (its start, targets,
    /// durations, limits or obstacles may have changed; the sequence starts anew at its start,
    /// as [`Planner::replan`]'s does), started from `previous` as
    /// [`Planner::replan`] does where the sequence's types still fit (else a cold plan). The
    /// basis is reused when types and durations are unchanged.
    pub fn replan_request(&self, previous: &Plan, request: &Scenario) -> Result<Plan, PlanError> {
        let memory = memory_of(previous)?;
        let bases = |e: &[Entry], h: f64, js: &JoinSettings| self.basis(e, h, js);
        let warm = PlanWith {
            warm: Some(memory),
            first_compliant: true,
            ..PlanWith::default()
        };
        match plan::plan_with(request, &self.lib, &bases, warm) {
            Ok((p, _)) => Ok(p),
            Err(PlanError::Optimise(_)) => {
                Ok(plan::plan_with(request, &self.lib, &bases, PlanWith::default())?.0)
            }
            Err(e) => Err(e),
        }
    }

    /// Chooses the sequence of a `sequence = "auto"` request: the candidates of its `[select]`
    /// table are planned (in parallel) stage by stage ([`crate::scenario::Candidate::stage`]),
    /// a later stage only when no earlier one has an accepted candidate (its candidates are
    /// then [`Outcome::NotPlanned`]), and the compliant, collision-free ones are ranked by
    /// [`cost`]; the others say why they failed. Candidates are screened with the
    /// optimiser's first compliant, collision-free output (one linearisation of the angles
    /// when that passes, [`crate::plan::optimise::Warm::first_compliant`]); the winner is then
    /// optimised on to convergence. Errors only when the request
    /// itself is unusable; no compliant candidate is `Selection::best == None`.
    pub fn select(&self, request: &Scenario) -> Result<Selection, PlanError> {
        request.validate().map_err(PlanError::Scenario)?;
        let sel = request.select.as_ref().ok_or_else(|| {
            PlanError::Scenario(crate::scenario::Invalid {
                path: vec![Key::Name("select")],
                problem: "selection needs sequence = \"auto\" and a [select] table".into(),
            })
        })?;
        let reqs = candidates(request, &self.lib)?;
        let bases = |e: &[Entry], h: f64, js: &JoinSettings| self.basis(e, h, js);
        let limit = request.limits.map(|l| l.accel).unwrap_or(1.0);
        // Every candidate has the request's obstacles and vehicle: one world serves them all.
        let world = std::sync::Arc::new(
            crate::plan::collision::World::new(request).map_err(PlanError::Scenario)?,
        );
        let screen = PlanWith {
            first_compliant: true,
            world: Some(&world),
            ..PlanWith::default()
        };
        let choices = |seq: &[SequenceEntry]| -> Vec<Choice> {
            seq.iter()
                .map(|e| Choice {
                    primitive: e.primitive.clone(),
                    duration: e.duration,
                    target: e.target,
                })
                .collect()
        };
        let run = |(index, (seq, req, _)): (usize, CandidateRequest)| {
            let outcome = match req {
                Err(why) => Outcome::Failed { why },
                Ok(r) => match plan::plan_with(&r, &self.lib, &bases, screen) {
                    Err(e) => Outcome::Failed { why: e.to_string() },
                    Ok((p, _)) => match verdict(&p) {
                        Some(why) => Outcome::Rejected { why, plan: p },
                        None => Outcome::Accepted {
                            cost: cost(&p, limit),
                            plan: p,
                        },
                    },
                },
            };
            Ranked {
                index,
                sequence: choices(&seq),
                outcome,
            }
        };
        // Stage by stage (in order of their numbers); a stage with an accepted candidate ends
        // the search, and the later stages' candidates are listed as not planned.
        let mut stages: Vec<u32> = reqs.iter().map(|r| r.2).collect();
        stages.sort_unstable();
        stages.dedup();
        let mut pending: Vec<(usize, CandidateRequest)> = reqs.into_iter().enumerate().collect();
        let mut ranking: Vec<Ranked> = vec![];
        for stage in stages {
            let won = ranking
                .iter()
                .filter_map(|r| r.cost().map(|c| (c, r.index)))
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            if let Some((_, won)) = won {
                let why = format!(
                    "not planned: candidate {won} (0-based, in [select] order) of an earlier stage is accepted"
                );
                ranking.extend(pending.drain(..).map(|(index, (seq, _, _))| Ranked {
                    index,
                    sequence: choices(&seq),
                    outcome: Outcome::NotPlanned { why: why.clone() },
                }));
                break;
            }
            let (now, later): (Vec<_>, Vec<_>) =
                pending.into_iter().partition(|(_, r)| r.2 == stage);
            pending = later;
            // In parallel with the `parallel` feature (rayon keeps the order); one after the
            // other without it: the same results in the same order.
            #[cfg(feature = "parallel")]
            let planned: Vec<Ranked> = if self.settings.parallel {
                now.into_par_iter().map(run).collect()
            } else {
                now.into_iter().map(run).collect()
            };
            #[cfg(not(feature = "parallel"))]
            let planned: Vec<Ranked> = now.into_iter().map(run).collect();
            ranking.extend(planned);
        }
        // Compliant ones by cost (ties by index), then those that miss only the goal by how
        // far they miss it, then the others in candidate order, those not planned last.
        let key = |r: &Ranked| match (r.cost(), r.goal_miss(), &r.outcome) {
            (Some(c), _, _) => (0, c),
            (None, Some(m), _) => (1, m),
            (None, None, Outcome::NotPlanned { .. }) => (3, 0.0),
            (None, None, _) => (2, 0.0),
        };
        ranking.sort_by(|a, b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0)
                .then(ka.1.total_cmp(&kb.1))
                .then(a.index.cmp(&b.index))
        });
        let best = ranking.first().filter(|r| r.cost().is_some()).map(|_| 0);
        let closest = match best {
            Some(_) => None,
            None => ranking
                .first()
                .filter(|r| r.goal_miss().is_some())
                .map(|_| 0),
        };
        // The winner (or, without one, the closest) is optimised on to convergence from its
        // screening plan; it keeps its place (the ranking is of the screening plans). A closest
        // one that then meets the goal becomes the best.
        let (mut best, mut closest) = (best, closest);
        if let Some(w) = ranking.first_mut().filter(|_| best.or(closest).is_some()) {
            if let Some(m) = w.plan().and_then(|p| p.memory.clone()) {
                let refine = PlanWith {
                    warm: Some(&m),
                    world: Some(&world),
                    beyond_comfort: w.plan().is_some_and(|p| p.beyond_comfort.is_some()),
                    ..PlanWith::default()
                };
                if let Ok((p, _)) = plan::plan_with(&m.request, &self.lib, &bases, refine) {
                    match verdict(&p) {
                        None => {
                            w.outcome = Outcome::Accepted {
                                cost: cost(&p, limit),
                                plan: p,
                            };
                            (best, closest) = (Some(0), None);
                        }
                        Some(why) if best.is_none() => {
                            let refined = Ranked {
                                outcome: Outcome::Rejected { why, plan: p },
                                ..w.clone()
                            };
                            if refined
                                .goal_miss()
                                .is_some_and(|m| w.goal_miss().is_some_and(|before| m <= before))
                            {
                                *w = refined;
                            }
                        }
                        Some(_) => {}
                    }
                }
            }
        }
        // The returned plan's accelerations between its samples (judged by the optimiser
        // unless the request's limits say otherwise; then measured here).
        if best.or(closest).is_some() {
            if let Some(w) = ranking.first_mut() {
                w.measure_between_samples(&self.lib);
            }
        }
        Ok(Selection {
            offset: sel.offset,
            best,
            closest,
            ranking,
        })
    }
}

fn memory_of(p: &Plan) -> Result<&Arc<plan::Memory>, PlanError> {
    p.memory.as_ref().ok_or_else(|| {
        PlanError::Scenario(crate::scenario::Invalid {
            path: vec![Key::Name("start")],
            problem: "this plan was not made by a Planner (it has no memory to re-plan from): plan the request with Planner::plan".into(),
        })
    })
}

/// Why a planned candidate is not acceptable (None: compliant, collision-free and, for a
/// request with a goal region, meeting it).
fn verdict(p: &Plan) -> Option<String> {
    if let Some(c) = &p.compliance {
        if let Some(v) = c.violations.first() {
            return Some(v.to_string());
        }
    }
    if let Some(h) = &p.collision {
        return Some(format!(
            "touches obstacle {:?} at {:.1} s by {:.3} m",
            h.obstacle, h.t, h.depth
        ));
    }
    p.goal.as_ref().filter(|g| !g.met).map(|g| g.to_string())
}

/// The selection cost of a plan, from the independent checker's figures: the squared
/// distances of its targets to the sampled path plus its squared peak acceleration relative
/// to the limit, `sum_k (d_k / 1 m)^2 + (a_max / accel)^2`: a plan that meets its targets
/// and uses less of the acceleration limit is better.
pub fn cost(p: &Plan, accel_limit: f64) -> f64 {
    let d: f64 = p.metrics.delta_d.iter().map(|d| d * d).sum();
    let a = p.metrics.a_max / accel_limit;
    d + a * a
}

/// One entry of a candidate sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Choice {
    /// Primitive type id.
    pub primitive: String,
    /// Duration, s.
    pub duration: f64,
    /// Target, scenario frame, m.
    pub target: [f64; 2],
}

/// One candidate of a selection: planned, or why not.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Ranked {
    /// Its place among the candidates (0-based, in the order of the `[select]` table, the
    /// last entry's durations varying fastest).
    pub index: usize,
    /// Its sequence.
    pub sequence: Vec<Choice>,
    /// What became of it.
    pub outcome: Outcome,
}

/// What became of a candidate of a selection.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Outcome {
    /// Planned, compliant and collision-free: ranked by its [`cost`].
    Accepted {
        /// Its [`cost`].
        cost: f64,
        /// Its plan.
        plan: Plan,
    },
    /// Planned, but the plan exceeds a limit or touches an obstacle.
    Rejected {
        /// Which limit or obstacle, where and by how much.
        why: String,
        /// The plan.
        plan: Plan,
    },
    /// Not planned: its request is unusable or the planner failed on it.
    Failed {
        /// The error.
        why: String,
    },
    /// Not planned: a candidate of an earlier stage of the search is accepted
    /// ([`crate::scenario::Candidate::stage`]).
    NotPlanned {
        /// Which one.
        why: String,
    },
}

/// In JSON a candidate is `{index, sequence, cost, rejected}` (`cost` of an accepted one,
/// `rejected` the reason of the others, the missing one `null`); the plan is not written.
impl Serialize for Ranked {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Row<'a> {
            index: usize,
            sequence: &'a [Choice],
            cost: Option<f64>,
            rejected: Option<&'a str>,
        }
        Row {
            index: self.index,
            sequence: &self.sequence,
            cost: self.cost(),
            rejected: self.rejected(),
        }
        .serialize(s)
    }
}

/// The result of a selection.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct Selection {
    /// The goal's lateral offset, m.
    pub offset: f64,
    /// The position of the best candidate in `ranking` (always 0 when there is one).
    pub best: Option<usize>,
    /// Without a best one, the position of the candidate that keeps the limits and clears
    /// every obstacle but misses the goal the least ([`Ranked::goal_miss`]; always 0 when
    /// there is one): the plan to return when no plan meets the goal.
    pub closest: Option<usize>,
    /// Every candidate: the accepted ones (compliant, collision-free, goal met) by cost, then
    /// those that miss only the goal by how far ([`Ranked::goal_miss`]), then the rest in
    /// candidate order.
    pub ranking: Vec<Ranked>,
}

impl Ranked {
    /// Fills in its plan's [`Plan::between_samples`].
    fn measure_between_samples(&mut self, lib: &Library) {
        if let Outcome::Accepted { plan, .. } | Outcome::Rejected { plan, .. } = &mut self.outcome {
            if plan.between_samples.is_none() {
                plan.between_samples = plan::between_samples_of(plan, lib);
            }
        }
    }

    /// Its [`cost`] when it is accepted.
    pub fn cost(&self) -> Option<f64> {
        match &self.outcome {
            Outcome::Accepted { cost, .. } => Some(*cost),
            Outcome::Rejected { .. } | Outcome::Failed { .. } | Outcome::NotPlanned { .. } => None,
        }
    }

    /// Why it was rejected or failed (`None` when accepted).
    pub fn rejected(&self) -> Option<&str> {
        match &self.outcome {
            Outcome::Accepted { .. } => None,
            Outcome::Rejected { why, .. }
            | Outcome::Failed { why }
            | Outcome::NotPlanned { why } => Some(why),
        }
    }

    /// How far its plan misses the goal when that is all that is wrong with it (compliant,
    /// collision-free, a goal region not met): the least, over the goal's alternatives, of the
    /// sum of the parts' misses (m, s, m/s and rad added as numbers). None otherwise.
    pub fn goal_miss(&self) -> Option<f64> {
        let Outcome::Rejected { plan, .. } = &self.outcome else {
            return None;
        };
        if plan.collision.is_some()
            || plan
                .compliance
                .as_ref()
                .is_some_and(|c| !c.violations.is_empty())
        {
            return None;
        }
        let g = plan.goal.as_ref().filter(|g| !g.met)?;
        g.alternatives
            .iter()
            .map(|a| a.parts.iter().map(|p| p.off_by).sum::<f64>())
            .min_by(f64::total_cmp)
    }

    /// Its plan, when planning it succeeded (accepted or rejected).
    pub fn plan(&self) -> Option<&Plan> {
        match &self.outcome {
            Outcome::Accepted { plan, .. } | Outcome::Rejected { plan, .. } => Some(plan),
            Outcome::Failed { .. } | Outcome::NotPlanned { .. } => None,
        }
    }

    /// The request of this candidate: `base` (the `sequence = "auto"` request) with its
    /// sequence and no `[select]` table.
    pub fn request(&self, base: &Scenario) -> Scenario {
        let mut r = base.clone();
        r.select = None;
        r.sequence = self
            .sequence
            .iter()
            .map(|c| SequenceEntry::new(c.primitive.clone(), c.duration, c.target))
            .collect();
        r
    }
}

impl Selection {
    /// The best candidate's plan.
    pub fn best_plan(&self) -> Option<&Plan> {
        self.best.and_then(|i| self.ranking[i].plan())
    }
}

/// A primitive type moves sideways when its mean goal is more than this far from its start
/// heading's line, m.
const SIDEWAYS: f64 = 1.0;

/// A candidate's sequence, its request (or why it has none) and its stage.
type CandidateRequest = (Vec<SequenceEntry>, Result<Scenario, String>, u32);

/// Every candidate's request: the sequence of one combination of durations, with targets from
/// the goal. The last target lies `distance` (default: start speed times the total duration)
/// along the start heading; every earlier one at the same fraction of it as its end time is of
/// the total duration. The lateral offset is shared among the entries whose type moves
/// sideways (mean goal more than 1 m off its line) in proportion to their mean lateral goal;
/// the others keep it. A candidate that cannot reach the offset's side (no such entry, or
/// one that moves the other way, or one that moves sideways when the offset is 0) is
/// rejected without planning. A candidate with its own targets keeps them.
fn candidates(sc: &Scenario, lib: &Library) -> Result<Vec<CandidateRequest>, PlanError> {
    let sel = sc.select.as_ref().expect("checked by the caller");
    let mut out = vec![];
    for c in &sel.candidates {
        let mut lat = vec![];
        for id in &c.primitives {
            let ty = lib.get(id).map_err(PlanError::Library)?;
            let gy = ty.nominal.goal[1];
            lat.push(if gy.abs() > SIDEWAYS { gy } else { 0.0 });
        }
        let total_lat: f64 = lat.iter().map(|v| v.abs()).sum();
        let problem = if c.targets.is_some() {
            None
        } else if sel.offset.abs() < 1e-9 && total_lat > 0.0 {
            Some("moves sideways, but the goal keeps the lane (offset 0)".to_string())
        } else if sel.offset.abs() >= 1e-9 && total_lat == 0.0 {
            Some(format!(
                "no primitive moves sideways, but the goal is offset {} m",
                sel.offset
            ))
        } else {
            c.primitives
                .iter()
                .zip(&lat)
                .find(|(_, &g)| g != 0.0 && g.signum() != sel.offset.signum())
                .map(|(id, _)| {
                    format!(
                        "{id} moves to the {}, the goal is to the {}",
                        if sel.offset > 0.0 { "right" } else { "left" },
                        if sel.offset > 0.0 { "left" } else { "right" }
                    )
                })
        };
        // Every combination, the last entry's durations varying fastest.
        let n = c.count();
        for mut idx in 0..n {
            let mut picks = vec![0.0; c.durations.len()];
            for (k, ds) in c.durations.iter().enumerate().rev() {
                picks[k] = join::round_duration(ds[idx % ds.len()], sc.dt);
                idx /= ds.len();
            }
            let total: f64 = picks.iter().sum();
            let reach = sel.distance.unwrap_or(sc.start.speed * total);
            let (ch, sh) = (sc.start.heading.cos(), sc.start.heading.sin());
            let mut t_end = 0.0;
            let mut y = 0.0;
            let seq: Vec<SequenceEntry> = c
                .primitives
                .iter()
                .zip(&picks)
                .zip(&lat)
                .enumerate()
                .map(|(k, ((id, &d), &g))| {
                    if let Some(ts) = &c.targets {
                        return SequenceEntry::new(id.clone(), d, ts[k]);
                    }
                    t_end += d;
                    if total_lat > 0.0 {
                        y += sel.offset * g.abs() / total_lat;
                    }
                    let x = reach * t_end / total;
                    SequenceEntry::new(
                        id.clone(),
                        d,
                        [sc.start.x + ch * x - sh * y, sc.start.y + sh * x + ch * y],
                    )
                })
                .collect();
            let req = match &problem {
                Some(p) => Err(p.clone()),
                None => {
                    let mut r = sc.clone();
                    r.select = None;
                    r.sequence = seq.clone();
                    r.validate()
                        .map(|_| r)
                        .map_err(|inv| PlanError::Scenario(inv).to_string())
                }
            };
            out.push((seq, req, c.stage));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_types_are_send_and_sync() {
        fn both<T: Send + Sync>() {}
        both::<Library>();
        both::<Planner>();
        both::<Plan>();
        both::<Selection>();
        both::<Basis>();
    }
}
