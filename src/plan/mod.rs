//! Planning a scenario: look up its primitives, round durations to the output interval, join
//! (proposed or simple), and judge the output with the independent checker. The result carries
//! every sample's kinematics and the Table 2 figures.

pub mod check;
pub mod collision;
pub mod drive;
pub mod goal;
pub mod join;
pub mod optimise;
pub mod planner;

use crate::model::dynamics::Integrator;
use crate::model::library::{Library, LibraryError, PrimitiveType};
use crate::scenario::{Limits, Protocol, Scenario};
pub use check::{compliance, Compliance, Violation};
use check::{norm, Metrics};
use join::{Aim, Basis, Entry, JoinError, JoinSettings, Joined, Start};
use serde::Serialize;
use std::fmt;

/// How primitives are joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum JoinMode {
    /// The paper's method (SPEC.md §3): one system, velocity continuous at the joins.
    Proposed,
    /// The paper's baseline: primitives regenerated alone and chained.
    Simple,
    /// The proposed joining with `s` and goals chosen by the optimiser under the scenario's
    /// limits (SPEC.md §4).
    Optimised,
    /// No primitives: braking along the start heading to a stop and standing
    /// ([`drive::braking`], a drive's last resort; [`plan`] brakes from the start at no
    /// acceleration).
    Braking,
    /// The executed trajectory of a closed-loop drive (`crate::eval::drive`), made of its
    /// steps' plans; not a mode one plan is made in.
    Driven,
}

/// An error of planning.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlanError {
    /// The scenario names a type the library lacks.
    Library(LibraryError),
    /// The scenario is unusable (key path and problem).
    Scenario(crate::scenario::Invalid),
    /// Joining failed.
    Join(JoinError),
    /// The optimiser found no compliant plan.
    Optimise(crate::plan::optimise::OptimiseError),
    /// Optimising needs limits.
    NoLimits,
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::Library(e) => e.fmt(f),
            PlanError::Scenario(inv) => write!(f, "scenario: {inv}"),
            PlanError::Join(e) => e.fmt(f),
            PlanError::Optimise(e) => e.fmt(f),
            PlanError::NoLimits => write!(
                f,
                "optimising needs limits: add a [limits] table with accel to the scenario"
            ),
        }
    }
}

impl std::error::Error for PlanError {
    /// The library, scenario, joining or optimiser error it wraps; `NoLimits` wraps none.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlanError::Library(e) => Some(e),
            PlanError::Scenario(e) => Some(e),
            PlanError::Join(e) => Some(e),
            PlanError::Optimise(e) => Some(e),
            PlanError::NoLimits => None,
        }
    }
}

/// One output sample's kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Direction of the velocity (while standing: the last one, at first the start heading), rad.
    pub heading: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Velocity x (integrator state), m/s.
    pub vx: f64,
    /// Velocity y, m/s.
    pub vy: f64,
    /// Acceleration x (the equations' right-hand side), m/s^2.
    pub ax: f64,
    /// Acceleration y, m/s^2.
    pub ay: f64,
    /// Acceleration along the velocity, m/s^2.
    pub a_lon: f64,
    /// Acceleration across the velocity, positive to the left, m/s^2.
    pub a_lat: f64,
    /// Norm of the acceleration's rate of change (central differences of `ax`, `ay`), m/s^3.
    pub jerk: f64,
    /// Curvature of the path, 1/m (0 when standing still).
    pub curvature: f64,
}

/// The names of [`Sample`]'s fields, in CSV column order.
pub const COLUMNS: [&str; 13] = [
    "t",
    "x",
    "y",
    "heading",
    "speed",
    "vx",
    "vy",
    "ax",
    "ay",
    "a_lon",
    "a_lat",
    "jerk",
    "curvature",
];

impl Sample {
    /// The values in [`COLUMNS`] order.
    pub fn values(&self) -> [f64; 13] {
        [
            self.t,
            self.x,
            self.y,
            self.heading,
            self.speed,
            self.vx,
            self.vy,
            self.ax,
            self.ay,
            self.a_lon,
            self.a_lat,
            self.jerk,
            self.curvature,
        ]
    }
}

/// A duration the planner rounded to the output interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rounded {
    /// Sequence entry (0-based).
    pub entry: usize,
    /// As given, s.
    pub given: f64,
    /// As used, s.
    pub used: f64,
}

/// The peaks of a plan's accelerations between its output samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BetweenSamples {
    /// The interval the trajectory was re-sampled at, s.
    pub interval: f64,
    /// The peak of `|a|`, with its margin to the limit the plan is judged against.
    pub peaks: Vec<check::LimitPeak>,
    /// The re-sampled positions, from the start every `interval` (the plan's samples among
    /// them), for an independent check of them (`primo plan --between-out`).
    #[serde(skip)]
    pub points: Vec<[f64; 2]>,
}

impl BetweenSamples {
    /// Whether every peak is within its limit.
    pub fn within(&self) -> bool {
        self.peaks.iter().all(|k| k.peak <= k.bound * (1.0 + 1e-6))
    }
}

/// A planned trajectory and its figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[non_exhaustive]
pub struct Plan {
    /// How it was joined.
    pub join: JoinMode,
    /// Output interval, s.
    pub dt: f64,
    /// Samples on `[0, T']`, both ends included.
    pub samples: Vec<Sample>,
    /// Start times of the primitives, s.
    pub t0: Vec<f64>,
    /// Rotation angles, rad.
    pub deltas: Vec<f64>,
    /// Generations of the angle iteration (0 for the simple joining).
    pub iterations: usize,
    /// Targets, scenario frame, m.
    pub targets: Vec<[f64; 2]>,
    /// The checker's figures.
    pub metrics: Metrics,
    /// Limit compliance (when the scenario has limits).
    pub compliance: Option<Compliance>,
    /// Durations that were rounded.
    pub rounded: Vec<Rounded>,
    /// The optimiser's report (optimised plans).
    pub optimiser: Option<crate::plan::optimise::Report>,
    /// The first contact with an obstacle (None: collision-free, or no obstacles); a road
    /// boundary from map data counts only deeper than it may be grazed
    /// ([`crate::plan::collision::MAP_GRAZE`]).
    pub collision: Option<crate::plan::collision::Hit>,
    /// The strict judgement beside it, where it differs: the first contact counting every
    /// graze of a map boundary (None: none, or no map boundaries).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub graze: Option<crate::plan::collision::Hit>,
    /// How far the plan's end point may be from the final target, m (the request's
    /// `[planner] target_tolerance`; [`Plan::missed_targets`]).
    pub target_tolerance: f64,
    /// The judgement against the request's goal region (None: the request has no `[[goal]]`);
    /// when given, it is the plan's verdict and the targets are guidance
    /// ([`Plan::missed_targets`]).
    pub goal: Option<goal::GoalReport>,
    /// The comfort limit (`[limits] accel`, m/s^2) that no plan could keep, when this plan keeps
    /// the vehicle's own limit ([`crate::scenario::Vehicle::max_accel`]) instead:
    /// [`Plan::accel_kept`], which its `compliance` is judged against.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beyond_comfort: Option<f64>,
    /// With [`Plan::beyond_comfort`], the acceleration limit this plan keeps and is judged
    /// against (the vehicle's own), m/s^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub accel_kept: Option<f64>,
    /// An optimised plan's accelerations between its output samples: the same trajectory
    /// re-sampled every [`check::fine_interval`] of the output interval, judged by the same
    /// second differences. With [`Limits::between_samples`] (the default) the optimiser
    /// keeps the limits there and a peak over one is a violation in `compliance`
    /// ([`Violation::between_samples`]); without it they are only measured
    /// ([`between_samples_of`], by [`plan_optimised`] and for the plan a selection returns).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub between_samples: Option<BetweenSamples>,
    /// What a re-plan of this plan's request reuses ([`crate::plan::planner::Planner::replan`]);
    /// plans of the planner carry it.
    #[serde(skip)]
    pub memory: Option<std::sync::Arc<Memory>>,
}

/// What a plan remembers for re-planning: its request, the last iterate (`s`, goals, angles)
/// and the constraints of the optimiser's last program.
#[derive(Clone, Debug, PartialEq)]
pub struct Memory {
    /// The request the plan answers.
    pub request: Scenario,
    /// The decision vector (`s` and goals of every primitive).
    pub theta: Vec<f64>,
    /// The rotation angles, rad.
    pub deltas: Vec<f64>,
    /// The optimiser's constraints (empty for a plan without limits).
    pub active: crate::plan::optimise::Active,
}

impl Plan {
    /// Judges the plan between its samples: `points`, its positions re-sampled every
    /// `interval` from its first sample (velocity `v0` there), are judged against `limits` and
    /// a peak over its limit is a violation in the verdict.
    pub(crate) fn judge_between(
        &mut self,
        interval: f64,
        points: Vec<[f64; 2]>,
        v0: [f64; 2],
        limits: &Limits,
    ) {
        let peaks = check::between_samples(&points, interval, v0, limits);
        if let Some(c) = self.compliance.as_mut() {
            c.violations
                .extend(check::between_samples_violations(&peaks));
            c.compliant = c.violations.is_empty();
        }
        self.between_samples = Some(BetweenSamples {
            interval,
            peaks,
            points,
        });
    }

    /// Why the plan is not a success, one sentence each (empty: it keeps every limit, touches
    /// no obstacle and meets its goal, or without one ends at its final target): what
    /// `primo plan` prints for its exit status 1.
    pub fn problems(&self) -> Vec<String> {
        let mut problems = vec![];
        for v in self.compliance.iter().flat_map(|c| &c.violations) {
            problems.push(format!(
                "breaks the {} limit {}: {:.4} at t = {:.2} s",
                v.limit, v.bound, v.worst, v.t
            ));
        }
        if let Some(h) = &self.collision {
            problems.push(format!(
                "touches obstacle {:?} at t = {:.2} s (by {:.3} m)",
                h.obstacle, h.t, h.depth
            ));
        }
        for m in self.missed_targets() {
            problems.push(format!(
                "misses its final target sequence[{}].target by {:.3} m, more than planner.target_tolerance = {} m",
                m.index, m.distance, m.tolerance
            ));
        }
        if let Some(g) = self.goal.as_ref().filter(|g| !g.met) {
            problems.push(g.to_string());
        }
        problems
    }

    /// Positions as points.
    pub fn points(&self) -> Vec<[f64; 2]> {
        self.samples.iter().map(|s| [s.x, s.y]).collect()
    }

    /// Sample poses `(t, x, y, heading)`, as the collision checker takes them.
    pub fn poses(&self) -> Vec<[f64; 4]> {
        self.samples
            .iter()
            .map(|s| [s.t, s.x, s.y, s.heading])
            .collect()
    }

    /// The targets the plan misses: the final target when the plan's end point is farther
    /// from it than [`Plan::target_tolerance`] (the checker's [`Metrics::end_distance`]). A
    /// plan with a miss is not a success. Intermediate targets do not count (docs/scenario.md,
    /// "Target verdicts": the joining blends through them, so their end distances are
    /// reported, not judged). A request with a goal region judges the goal instead
    /// ([`Plan::goal`]): its targets are guidance, and none is missed.
    pub fn missed_targets(&self) -> Vec<TargetMiss> {
        if self.goal.is_some() {
            return vec![];
        }
        let Some(k) = self.targets.len().checked_sub(1) else {
            return vec![];
        };
        let d = self
            .metrics
            .end_distance
            .get(k)
            .copied()
            .unwrap_or(f64::NAN);
        // NaN (no samples) is a miss, never a silent pass.
        if d <= self.target_tolerance {
            return vec![];
        }
        let end = self
            .samples
            .last()
            .map(|s| [s.x, s.y])
            .unwrap_or([f64::NAN; 2]);
        vec![TargetMiss {
            index: k,
            target: self.targets[k],
            end,
            distance: d,
            tolerance: self.target_tolerance,
        }]
    }
}

/// A target a plan misses by more than its tolerance ([`Plan::missed_targets`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TargetMiss {
    /// The sequence entry whose target it is (0-based).
    pub index: usize,
    /// The target, scenario frame, m.
    pub target: [f64; 2],
    /// Where the plan is at the end of that entry's primitive (the final target: the plan's
    /// end point), m.
    pub end: [f64; 2],
    /// Their distance, m.
    pub distance: f64,
    /// The tolerance, m (`[planner] target_tolerance`).
    pub tolerance: f64,
}

impl fmt::Display for TargetMiss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the plan misses its final target sequence[{}].target = [{}, {}] by {:.3} m (it ends at ({:.3}, {:.3})), more than planner.target_tolerance = {} m",
            self.index,
            self.target[0],
            self.target[1],
            self.distance,
            self.end[0],
            self.end[1],
            self.tolerance
        )
    }
}

/// The resolved parts of a scenario.
struct Resolved<'a> {
    start: Start,
    entries: Vec<Entry<'a>>,
    rounded: Vec<Rounded>,
    world: std::sync::Arc<crate::plan::collision::World>,
}

/// The entries of a request's sequence (types looked up, durations rounded to the output
/// interval, `s` given or the type's mean) and the roundings made.
fn entries_of<'a>(
    sc: &Scenario,
    lib: &'a Library,
) -> Result<(Vec<Entry<'a>>, Vec<Rounded>), PlanError> {
    let mut entries = vec![];
    let mut rounded = vec![];
    for (i, e) in sc.sequence.iter().enumerate() {
        let ty: &PrimitiveType = lib.get(&e.primitive).map_err(PlanError::Library)?;
        let used = join::round_duration(e.duration, sc.dt);
        if (used - e.duration).abs() > 1e-12 {
            rounded.push(Rounded {
                entry: i,
                given: e.duration,
                used,
            });
        }
        let (s_x, s_y) = match &e.s {
            Some(s) => (s.x.clone(), s.y.clone()),
            None => (ty.shape.s_mean_x.clone(), ty.shape.s_mean_y.clone()),
        };
        entries.push(Entry {
            ty,
            duration: used,
            goal: e.target,
            s_x,
            s_y,
        });
    }
    Ok((entries, rounded))
}

fn resolve<'a>(sc: &Scenario, lib: &'a Library) -> Result<Resolved<'a>, PlanError> {
    resolve_in(sc, lib, None)
}

/// [`resolve`], with the request's world given when the caller has built it from the same
/// obstacles and vehicle (a selection's candidates share one).
fn resolve_in<'a>(
    sc: &Scenario,
    lib: &'a Library,
    world: Option<&std::sync::Arc<crate::plan::collision::World>>,
) -> Result<Resolved<'a>, PlanError> {
    sc.validate().map_err(PlanError::Scenario)?;
    let (entries, rounded) = entries_of(sc, lib)?;
    let st = &sc.start;
    let start = Start {
        pos: [st.x, st.y],
        vel: st.velocity(),
        heading: st.heading,
    };
    let world = match world {
        Some(w) => w.clone(),
        None => std::sync::Arc::new(
            crate::plan::collision::World::new(sc).map_err(PlanError::Scenario)?,
        ),
    };
    if let Some(h) = world.at(0.0, [st.x, st.y, st.heading]) {
        let i = sc
            .obstacles
            .iter()
            .position(|o| o.id() == h.obstacle)
            .unwrap_or(0);
        return Err(PlanError::Scenario(crate::scenario::Invalid {
            path: vec![
                crate::scenario::Key::Name("obstacles"),
                crate::scenario::Key::Index(i),
            ],
            problem: format!(
                "obstacle {:?} overlaps the vehicle at its start pose (by {:.2} m)",
                h.obstacle, h.depth
            ),
        }));
    }
    Ok(Resolved {
        start,
        entries,
        rounded,
        world,
    })
}

/// Samples with kinematics from a joined trajectory.
fn samples(j: &Joined, h: f64, start_heading: f64) -> Vec<Sample> {
    let n = j.t.len();
    let headings = j.headings(start_heading);
    (0..n)
        .map(|i| {
            let (vx, vy) = (j.v[0][i], j.v[1][i]);
            let (ax, ay) = (j.a[0][i], j.a[1][i]);
            let speed = norm(vx, vy);
            let (a_lon, a_lat, curvature) = if speed > 1e-9 {
                let (ux, uy) = (vx / speed, vy / speed);
                (
                    ax * ux + ay * uy,
                    -ax * uy + ay * ux,
                    (vx * ay - vy * ax) / (speed * speed * speed),
                )
            } else {
                (norm(ax, ay), 0.0, 0.0)
            };
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let span = (hi - lo) as f64 * h;
            let jerk = if span > 0.0 {
                norm(j.a[0][hi] - j.a[0][lo], j.a[1][hi] - j.a[1][lo]) / span
            } else {
                0.0
            };
            Sample {
                t: j.t[i],
                x: j.p[0][i],
                y: j.p[1][i],
                heading: headings[i],
                speed,
                vx,
                vy,
                ax,
                ay,
                a_lon,
                a_lat,
                jerk,
                curvature,
            }
        })
        .collect()
}

/// The simple joining of a scenario, as its baseline: for a Table 2 protocol scenario the
/// protocol's own chain (each type's mean goal), otherwise every primitive aimed at its target.
fn simple_of(sc: &Scenario, r: &Resolved, integrator: &Integrator) -> Result<Joined, JoinError> {
    let aims: Vec<Aim> = match sc.protocol {
        Some(Protocol::Table2) => r
            .entries
            .iter()
            .map(|e| Aim::Local(e.ty.nominal.goal))
            .collect(),
        None => vec![Aim::Target; r.entries.len()],
    };
    let local_v0 = [sc.start.speed, 0.0];
    join::simple(
        &r.start,
        &r.entries,
        &aims,
        Some(local_v0),
        sc.dt,
        integrator,
    )
}

fn finish(sc: &Scenario, r: &Resolved, joined: &Joined, mode: JoinMode) -> Plan {
    let mut p = finish_kinematics(sc, r, joined, mode);
    (p.collision, p.graze) = r.world.verdict(&p.poses());
    p
}

/// The strict judgement of a plan's poses where the relaxed one finds no contact and the world
/// has map boundaries ([`Plan::graze`]).
fn grazed(world: &crate::plan::collision::World, p: &Plan) -> Option<crate::plan::collision::Hit> {
    if p.collision.is_some() || !world.has_map_boundaries() {
        return None;
    }
    world.first_contact_strict(&p.poses())
}

fn finish_kinematics(sc: &Scenario, r: &Resolved, joined: &Joined, mode: JoinMode) -> Plan {
    let pts = joined.points();
    let targets: Vec<[f64; 2]> = sc.sequence.iter().map(|e| e.target).collect();
    // The join times from the durations used (the rounded ones), not from the joining: the
    // checker reads only the output positions, the start state and the request.
    let joins: Vec<f64> = r
        .entries
        .iter()
        .zip(&joined.t0)
        .map(|(e, t0)| t0 + e.duration)
        .take(r.entries.len().saturating_sub(1))
        .collect();
    let metrics = check::metrics(&pts, sc.dt, r.start.vel, &joins, &targets);
    let compliance = sc
        .limits
        .as_ref()
        .map(|l| compliance(&pts, sc.dt, r.start.vel, r.start.heading, l));
    let samples = samples(joined, sc.dt, sc.start.heading);
    Plan {
        join: mode,
        dt: sc.dt,
        goal: goal::judge(&sc.goal, &samples),
        samples,
        t0: joined.t0.clone(),
        deltas: joined.deltas.clone(),
        iterations: joined.iterations,
        targets,
        metrics,
        compliance,
        rounded: r.rounded.clone(),
        optimiser: None,
        collision: None,
        graze: None,
        target_tolerance: sc.planner.target_tolerance,
        beyond_comfort: None,
        accel_kept: None,
        between_samples: None,
        memory: None,
    }
}

fn proposed(sc: &Scenario, r: &Resolved, integrator: &Integrator) -> Result<Joined, PlanError> {
    // The angle iteration starts from the simple joining aimed at the targets, every
    // primitive with its type's mean initial velocity (SPEC.md §3).
    let aims = vec![Aim::Target; r.entries.len()];
    let init = join::simple_angles(&r.start, &r.entries, &aims, None, sc.dt, integrator)
        .map_err(PlanError::Join)?;
    join::join(
        &r.start,
        &r.entries,
        &init,
        sc.dt,
        &join_settings(sc),
        integrator,
    )
    .map_err(PlanError::Join)
}

fn join_settings(sc: &Scenario) -> JoinSettings {
    JoinSettings {
        width: sc.planner.kernel_width,
        gate_delay: sc.planner.gate_delay,
        ..JoinSettings::default()
    }
}

/// Plans a scenario with the primitives of `lib`.
pub fn plan(sc: &Scenario, lib: &Library, mode: JoinMode) -> Result<Plan, PlanError> {
    match mode {
        JoinMode::Optimised => Ok(plan_optimised(sc, lib)?.0),
        JoinMode::Simple => {
            let integrator = Integrator::default();
            let r = resolve(sc, lib)?;
            let joined = simple_of(sc, &r, &integrator).map_err(PlanError::Join)?;
            Ok(finish(sc, &r, &joined, mode))
        }
        JoinMode::Proposed => {
            let integrator = Integrator::default();
            let r = resolve(sc, lib)?;
            let joined = proposed(sc, &r, &integrator)?;
            Ok(finish(sc, &r, &joined, mode))
        }
        JoinMode::Braking => drive::braking(sc, [0.0; 2]),
        JoinMode::Driven => Err(PlanError::Scenario(crate::scenario::Invalid::new(
            vec![crate::scenario::Key::Name("join")],
            "a driven trajectory comes from a closed loop (primo drive), not from one plan",
        ))),
    }
}

/// Where the basis of a sequence comes from (a planner's cache, or integrated on the spot).
pub(crate) type BasisSource<'s> =
    dyn Fn(&[Entry], f64, &JoinSettings) -> Result<std::sync::Arc<join::Basis>, JoinError> + 's;

/// The entries of `entries` with `s` and goals from `theta`.
fn with_theta<'a>(entries: &[Entry<'a>], theta: &[f64]) -> Option<Vec<Entry<'a>>> {
    let mut out = vec![];
    let mut o = 0;
    for e in entries {
        let j = e.ty.j();
        let block = theta.get(o..o + 2 * j + 2)?;
        out.push(Entry {
            s_x: block[..j].to_vec(),
            s_y: block[j..2 * j].to_vec(),
            goal: [block[2 * j], block[2 * j + 1]],
            ..e.clone()
        });
        o += 2 * j + 2;
    }
    (o == theta.len()).then_some(out)
}

/// How [`plan_with`] plans a request; the default is a cold start optimised to convergence,
/// the proposed joining not returned, the world built from the request.
#[derive(Clone, Copy, Default)]
pub(crate) struct PlanWith<'a> {
    /// The iterate, angles and constraints of an earlier plan of the same sequence start the
    /// optimiser instead of the proposed joining.
    pub warm: Option<&'a Memory>,
    /// The proposed joining is returned as a plan too (cold starts only).
    pub with_proposed: bool,
    /// The optimiser returns its first compliant, collision-free output
    /// ([`crate::plan::optimise::Warm::first_compliant`]) instead of optimising on.
    pub first_compliant: bool,
    /// The collision world the caller built from the request's obstacles and vehicle
    /// ([`crate::plan::collision::World::new`]), so that requests sharing them build it once.
    pub world: Option<&'a std::sync::Arc<crate::plan::collision::World>>,
    /// An earlier plan of this request found no plan within its comfort limit (it is
    /// [`Plan::beyond_comfort`]): plan within the vehicle's own limit from the start.
    pub beyond_comfort: bool,
    /// The request continues a running sequence: its bases are that sequence's continued at
    /// the request's start ([`join::Basis::continued`]; the output interval's and, for the
    /// limit between the samples, the finer one's), and a warm start's first angle is held.
    pub continued: Option<&'a Continued>,
}

/// The continued bases of a request that continues a running sequence ([`PlanWith::continued`]).
pub(crate) struct Continued {
    /// At the output interval.
    pub basis: std::sync::Arc<Basis>,
    /// At [`check::fine_interval`] of it, when the limit holds between the samples.
    pub fine: Option<std::sync::Arc<Basis>>,
}

/// Plans `sc` with bases from `bases`: the optimiser under the scenario's limits (else the
/// proposed joining alone), as `how` says ([`PlanWith`]); the second plan is the proposed
/// joining when `how.with_proposed` asks for it.
pub(crate) fn plan_with(
    sc: &Scenario,
    lib: &Library,
    bases: &BasisSource,
    how: PlanWith,
) -> Result<(Plan, Option<Plan>), PlanError> {
    let PlanWith {
        warm: from,
        with_proposed: unoptimised,
        first_compliant: quick,
        world,
        beyond_comfort: known_beyond,
        continued,
    } = how;
    let r = resolve_in(sc, lib, world)?;
    let js = join_settings(sc);
    let basis = match continued {
        Some(c) => c.basis.clone(),
        None => bases(&r.entries, sc.dt, &js).map_err(PlanError::Join)?,
    };
    let warm = from.and_then(|m| Some((with_theta(&r.entries, &m.theta)?, m)));
    let (init_entries, init_deltas, active, cold_joined) = match &warm {
        Some((e, m)) if m.deltas.len() == r.entries.len() => {
            let mut d = m.deltas.clone();
            // The first angle is always the start heading (a continued sequence's is held);
            // the others keep their turn relative to it.
            let turn = match continued {
                Some(_) => 0.0,
                None => r.start.heading - d[0],
            };
            for v in &mut d {
                *v += turn;
            }
            (e.clone(), d, Some(&m.active), None)
        }
        _ => {
            let aims = vec![Aim::Target; r.entries.len()];
            let init = join::simple_angles(
                &r.start,
                &r.entries,
                &aims,
                None,
                sc.dt,
                &Integrator::default(),
            )
            .map_err(PlanError::Join)?;
            let joined = basis
                .join(&r.start, &r.entries, &init, &js)
                .map_err(PlanError::Join)?;
            (r.entries.clone(), joined.deltas.clone(), None, Some(joined))
        }
    };
    // The proposed joining: made above on a cold start, else from the warm start's iterate.
    let proposed = || -> Result<Joined, PlanError> {
        match &cold_joined {
            Some(j) => Ok(j.clone()),
            None => basis
                .join(&r.start, &init_entries, &init_deltas, &js)
                .map_err(PlanError::Join),
        }
    };
    let Some(limits) = sc.limits.as_ref() else {
        let joined = proposed()?;
        let mut p = finish(sc, &r, &joined, JoinMode::Proposed);
        p.memory = Some(std::sync::Arc::new(Memory {
            request: sc.clone(),
            theta: join::theta_of(&init_entries),
            deltas: joined.deltas.clone(),
            active: Default::default(),
        }));
        return Ok((p, None));
    };
    let unopt = if unoptimised && from.is_none() {
        Some(finish(sc, &r, &proposed()?, JoinMode::Proposed))
    } else {
        None
    };
    let targets: Vec<[f64; 2]> = r.entries.iter().map(|e| e.goal).collect();
    // The limits hold between the samples too: the sequence's basis at the finer interval.
    let h_fine = check::fine_interval(sc.dt);
    let fine = if limits.between_samples && h_fine < sc.dt {
        match continued {
            Some(c) => c.fine.clone(),
            None => Some(bases(&r.entries, h_fine, &js).map_err(PlanError::Join)?),
        }
    } else {
        None
    };
    // The goal region's convex sufficient conditions, at the last sample in its time interval.
    let ends: Vec<([f64; 2], f64)> = r
        .entries
        .iter()
        .zip(basis.start_times())
        .map(|(e, t0)| (e.goal, t0 + e.duration))
        .collect();
    let end_goal = goal::end_goal(&sc.goal, &ends, basis.samples(), sc.dt);
    let optimise = |goal: Option<&crate::plan::optimise::EndGoal>, limits: &Limits, diagnose| {
        crate::plan::optimise::optimise_with(
            &crate::plan::optimise::Problem {
                basis: &basis,
                start: &r.start,
                entries: &r.entries,
                targets: &targets,
                limits,
                dt: sc.dt,
                join: &js,
                settings: &sc.optimiser,
                world: (!r.world.is_empty()).then_some(&r.world),
                goal,
                fine: fine.as_deref(),
                diagnose,
            },
            &crate::plan::optimise::Warm {
                entries: &init_entries,
                deltas: &init_deltas,
                active,
                first_compliant: quick,
            },
        )
    };
    // The vehicle's own limit, when a plan that keeps no plan within the comfort limit is
    // tried within it.
    let vehicle = sc.vehicle.max_accel.filter(|m| *m > limits.accel);
    // `last`: no other attempt follows a failure, so its error is the one reported (only
    // then is an infeasible program diagnosed, which takes more solves).
    let attempt = |limits: &Limits, last: bool| match end_goal.as_ref() {
        None => optimise(None, limits, last),
        Some(g) => match optimise(Some(g), limits, false) {
            // No plan of this sequence meets the goal's conditions within the limits: the
            // best plan without them, whose verdict says how far it misses the goal, or why
            // there is no plan at all (the limits or an obstacle, not the goal).
            Err(e) if !matches!(e, crate::plan::optimise::OptimiseError::TimeLimit { .. }) => {
                optimise(None, limits, last)
            }
            other => other,
        },
    };
    // No plan keeps the comfort limit (proven infeasible, or an obstacle that every plan
    // within it touches): within the vehicle's own limit, when it has a higher one.
    let mut beyond_comfort = None;
    let first = match vehicle.filter(|_| known_beyond) {
        // An earlier plan of this request found none within the comfort limit: not tried
        // again (from that plan's angles it might, rarely, find one; the refinement keeps
        // the screening's limit instead).
        Some(m) => Err(crate::plan::optimise::OptimiseError::Infeasible {
            limit: "accel",
            bound: m,
            smallest: None,
            at: None,
            likely_causes: vec![],
        }),
        None => attempt(limits, vehicle.is_none()),
    };
    let opt = match first {
        Err(
            e @ (crate::plan::optimise::OptimiseError::Infeasible { .. }
            | crate::plan::optimise::OptimiseError::Collision { .. }),
        ) => match vehicle {
            Some(m) => {
                beyond_comfort = Some(Limits {
                    accel: m,
                    ..*limits
                });
                attempt(beyond_comfort.as_ref().unwrap_or(limits), true)
            }
            None => Err(e),
        },
        other => other,
    }
    .map_err(|e| PlanError::Optimise(with_likely_causes(e, sc)))?;
    // The optimiser returns only an output whose exact poses touch no obstacle (it checked
    // these very samples), so the collision verdict is not computed twice. Beyond the comfort
    // limit, the plan is judged against the vehicle's own.
    let mut plan = match beyond_comfort {
        None => finish_kinematics(sc, &r, &opt.joined, JoinMode::Optimised),
        Some(used) => {
            let mut within = sc.clone();
            within.limits = Some(used);
            let mut p = finish_kinematics(&within, &r, &opt.joined, JoinMode::Optimised);
            p.beyond_comfort = Some(limits.accel);
            p.accel_kept = Some(used.accel);
            p
        }
    };
    plan.optimiser = Some(opt.report);
    plan.graze = grazed(&r.world, &plan);
    if let Some(BetweenSamples {
        interval,
        peaks,
        points,
    }) = opt.between_samples
    {
        // In the verdict: a peak over its limit there is a violation (the optimiser returns
        // only outputs that keep them, so this holds the checker to its word).
        if let Some(c) = plan.compliance.as_mut() {
            c.violations
                .extend(check::between_samples_violations(&peaks));
            c.compliant = c.violations.is_empty();
        }
        plan.between_samples = Some(BetweenSamples {
            interval,
            peaks,
            points,
        });
    }
    plan.memory = Some(std::sync::Arc::new(Memory {
        request: sc.clone(),
        theta: opt.theta,
        deltas: opt.joined.deltas.clone(),
        active: opt.active,
    }));
    Ok((plan, unopt))
}

/// The optimised trajectory's positions every [`check::fine_interval`] of the output interval,
/// with that interval: the same joined system (the plan's `s`, goals and angles) integrated at
/// the finer interval, whose samples at the output times are the plan's. None where the output
/// interval is already that fine, or the joining fails.
fn fine_points(
    sc: &Scenario,
    start: &Start,
    entries: &[Entry],
    theta: &[f64],
    deltas: &[f64],
) -> Option<(Vec<[f64; 2]>, f64)> {
    let h = check::fine_interval(sc.dt);
    if h >= sc.dt {
        return None;
    }
    let js = join_settings(sc);
    let entries = with_theta(entries, theta)?;
    let st = JoinSettings {
        fixed_angles: true,
        max_iterations: 1,
        ..js
    };
    join::join(start, &entries, deltas, h, &st, &Integrator::default())
        .ok()
        .map(|j| (j.points(), h))
}

/// The accelerations of an optimised plan between its output samples (its trajectory
/// re-sampled every [`check::fine_interval`] of the output interval), judged against the
/// limits its verdict uses; None for a plan without the planner's memory of it (a plan of
/// [`plan_optimised`] has it filled in there), without limits, with an output interval of
/// [`check::FINE_DT`] or less (nothing lies between its samples), or whose re-joining fails.
pub fn between_samples_of(p: &Plan, lib: &Library) -> Option<BetweenSamples> {
    let m = p.memory.as_ref()?;
    let sc = &m.request;
    let mut limits = sc.limits?;
    if let Some(kept) = p.accel_kept {
        limits.accel = kept;
    }
    let (entries, _) = entries_of(sc, lib).ok()?;
    let st = &sc.start;
    let start = Start {
        pos: [st.x, st.y],
        vel: st.velocity(),
        heading: st.heading,
    };
    let (f, h) = fine_points(sc, &start, &entries, &m.theta, &m.deltas)?;
    Some(BetweenSamples {
        interval: h,
        peaks: check::between_samples(&f, h, start.vel, &limits),
        points: f,
    })
}

/// An infeasibility error with the request's warnings as its likely causes (an implausible
/// speed, not the limit, is what a person should fix first).
fn with_likely_causes(
    e: crate::plan::optimise::OptimiseError,
    sc: &Scenario,
) -> crate::plan::optimise::OptimiseError {
    match e {
        crate::plan::optimise::OptimiseError::Infeasible {
            limit,
            bound,
            smallest,
            at,
            ..
        } => crate::plan::optimise::OptimiseError::Infeasible {
            limit,
            bound,
            smallest,
            at,
            likely_causes: sc
                .warnings()
                .into_iter()
                .filter(|w| w.is_mistake())
                .collect(),
        },
        e => e,
    }
}

/// The most re-plans [`verified`] makes while it looks for a feasible value.
const VERIFY_ROUNDS: usize = 8;

/// The most re-plans [`verified`] makes that do not settle before it gives up.
const MAX_UNSETTLED: usize = 3;

/// The most re-plans [`verified`] makes to narrow the value down from above.
const NARROW_ROUNDS: usize = 6;

/// The value shown for a smallest feasible limit: rounded up to 3 decimals.
fn shown(v: f64) -> f64 {
    (v * 1e3).ceil() / 1e3
}

/// An infeasibility error whose smallest feasible value is verified by the planner itself. The
/// value of the one program at the angles where the optimiser stopped ([`crate::plan::optimise`]) can
/// be a little low: at another linearisation the plan binds elsewhere, and near the boundary of
/// a longitudinal or lateral limit the outer loop may not settle. So the request is planned
/// with the limit at the value shown (usually it plans: one extra plan); while that fails, at
/// the failing error's own smallest value or 1 % higher (2 % when the optimiser did not settle;
/// at most [`VERIFY_ROUNDS`] times, at most [`MAX_UNSETTLED`] of them unsettled), and
/// then the gap between the last failing and the passing value is halved, at most
/// [`NARROW_ROUNDS`] times, to 0.25 %. The value returned is the smallest with which the
/// planner returned a compliant plan (when none did, the last one tried).
pub(crate) fn verified(e: PlanError, sc: &Scenario, lib: &Library) -> PlanError {
    use crate::plan::optimise::OptimiseError::Infeasible;
    let PlanError::Optimise(Infeasible {
        limit,
        bound,
        smallest: Some(first),
        at: Some(mut t),
        likely_causes,
    }) = e
    else {
        return e;
    };
    // Every trial has the request's types and durations: one basis per interval (the output
    // samples' and the finer one between them) serves them all.
    type Cached = Vec<(u64, std::sync::Arc<join::Basis>)>;
    let cache: std::cell::RefCell<Cached> = Default::default();
    let fresh = |e: &[Entry], h: f64, js: &JoinSettings| {
        if let Some((_, b)) = cache.borrow().iter().find(|(k, _)| *k == h.to_bits()) {
            return Ok(b.clone());
        }
        let b = std::sync::Arc::new(join::Basis::new(e, h, js, &Integrator::default())?);
        cache.borrow_mut().push((h.to_bits(), b.clone()));
        Ok(b)
    };
    // Ok(()) when the request with the limit at `v` plans and passes the checker, else the
    // next value to try.
    let trial = |v: f64| -> Result<(), Option<(f64, f64)>> {
        let mut trial = sc.clone();
        // The trial's limit is the one tried: no fallback to the vehicle's own.
        trial.vehicle.max_accel = None;
        let l = trial.limits.as_mut().ok_or(None)?;
        match limit {
            "accel" => l.accel = v,
            "lon" => l.lon = Some(v),
            "lat" => l.lat = Some(v),
            "jerk" => l.jerk = Some(v),
            _ => return Err(None),
        }
        // As the request itself is planned (not `quick`: the first compliant output of the
        // outer loop is not always where it ends).
        match plan_with(&trial, lib, &fresh, PlanWith::default()) {
            Ok((p, _)) if p.compliance.as_ref().is_some_and(|c| c.compliant) => Ok(()),
            Err(PlanError::Optimise(Infeasible {
                limit: l2,
                smallest: Some(s2),
                at: Some(t2),
                ..
            })) if l2 == limit => Err(Some((s2.max(v * 1.01), t2))),
            _ => Err(Some((v * 1.02, f64::INFINITY))),
        }
    };
    let mut lo = bound;
    let mut s = shown(first);
    let mut hi = None;
    let mut raised = false;
    let mut unsettled = 0;
    for _ in 0..VERIFY_ROUNDS {
        match trial(s) {
            Ok(()) => {
                hi = Some(s);
                break;
            }
            Err(Some((next, t2))) => {
                lo = s;
                raised = true;
                if t2.is_finite() {
                    t = t2;
                } else {
                    // The optimiser did not settle (or another error): it may not at any value
                    // nearby either, so only a few such plans are tried.
                    unsettled += 1;
                    if unsettled > MAX_UNSETTLED {
                        s = shown(next);
                        break;
                    }
                }
                s = shown(next);
            }
            Err(None) => break,
        }
    }
    if let Some(mut h) = hi.filter(|_| raised) {
        for _ in 0..NARROW_ROUNDS {
            let mid = shown((lo + h) / 2.0);
            if mid >= h || h - lo <= 2.5e-3 * h {
                break;
            }
            match trial(mid) {
                Ok(()) => h = mid,
                Err(_) => lo = mid,
            }
        }
        s = h;
    }
    PlanError::Optimise(Infeasible {
        limit,
        bound,
        smallest: Some(s),
        at: Some(t),
        likely_causes,
    })
}

/// Plans a scenario with the optimiser: returns the optimised plan, which the independent
/// checker has passed, and the unoptimised proposed joining it started from.
pub fn plan_optimised(sc: &Scenario, lib: &Library) -> Result<(Plan, Plan), PlanError> {
    if sc.limits.is_none() {
        // The scenario's own errors first, as every plan reports them.
        resolve(sc, lib)?;
        return Err(PlanError::NoLimits);
    }
    let fresh = |e: &[Entry], h: f64, js: &JoinSettings| {
        join::Basis::new(e, h, js, &Integrator::default()).map(std::sync::Arc::new)
    };
    let how = PlanWith {
        with_proposed: true,
        ..PlanWith::default()
    };
    let (mut plan, unopt) = plan_with(sc, lib, &fresh, how).map_err(|e| verified(e, sc, lib))?;
    if plan.between_samples.is_none() {
        // Not judged there (`limits.between_samples = false`): measured.
        plan.between_samples = between_samples_of(&plan, lib);
    }
    plan.memory = None;
    let unopt = unopt.ok_or(PlanError::NoLimits)?;
    Ok((plan, unopt))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trajectory re-sampled between the samples is the plan's own: at the output times
    /// its positions are the plan's samples.
    #[test]
    fn the_resampled_trajectory_passes_through_the_plan_samples() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let lib = Library::load(&root.join("library")).unwrap();
        let sc = Scenario::load(&root.join("scenarios/turn_then_lane_change.toml")).unwrap();
        let fresh = |e: &[Entry], h: f64, js: &JoinSettings| {
            join::Basis::new(e, h, js, &Integrator::default()).map(std::sync::Arc::new)
        };
        let (p, _) = plan_with(&sc, &lib, &fresh, PlanWith::default()).unwrap();
        let m = p.memory.as_ref().unwrap();
        let r = resolve(&sc, &lib).unwrap();
        let (fine, h) = fine_points(&sc, &r.start, &r.entries, &m.theta, &m.deltas).unwrap();
        let k = (sc.dt / h).round() as usize;
        assert_eq!(k, 10);
        let pts = p.points();
        assert_eq!((pts.len() - 1) * k + 1, fine.len());
        for (i, q) in pts.iter().enumerate() {
            let f = fine[i * k];
            assert!(
                (f[0] - q[0]).hypot(f[1] - q[1]) < 1e-8,
                "sample {i}: {f:?} vs {q:?}"
            );
        }
        // The optimiser judged the same trajectory between the samples (from its finer basis):
        // the same peaks as the direct re-integration, within the limit.
        let by_optimiser = p.between_samples.as_ref().unwrap();
        let b = between_samples_of(&p, &lib).unwrap();
        assert_eq!(b.interval, h);
        assert_eq!(by_optimiser.interval, h);
        assert_eq!(b.peaks[0].limit, "accel");
        for (x, y) in by_optimiser.peaks.iter().zip(&b.peaks) {
            assert_eq!(x.limit, y.limit);
            assert!((x.peak - y.peak).abs() < 1e-6, "{x:?} vs {y:?}");
        }
        assert!(b.within(), "{b:?}");
        assert!(p.compliance.as_ref().unwrap().compliant);
    }
}
