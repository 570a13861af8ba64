//! Driving: a plan continued in a closed loop. A [`Drive`] owns the running plan of one
//! request; each cycle, [`Drive::step`] is given the executed state (position, velocity and
//! acceleration) at a time and the world then, and returns the plan from there on.
//!
//! A step continues the same joined system (SPEC.md §3) at the elapsed time: the running
//! primitive keeps its phase, kernels, gate and goal function ([`join::Basis::continued`]),
//! the primitives that ended are held at their parameters (their kernels' tails still act, as
//! in the running plan), and the running one's and the later ones' `s` and goals are planned
//! again from the executed state by the optimiser, started from the running plan's values. At
//! the step the plan's position, velocity and acceleration are the executed ones for every
//! decision vector: the acceleration is an affine equality on it, met by eliminating one goal
//! knot of the running segment ([`join::Tie`]). With perfect tracking and an unchanged world a
//! step reproduces the running plan (the tail of an optimal plan is optimal for the tail's
//! program, as long as none of its binding constraints lies in the past).
//!
//! The horizon ([`DriveSettings::horizon`]) is filled from the request's sequence: when the
//! sequence ends before the step's time plus the horizon, lane keeping follows (the library's
//! type for the speed then, its mean duration, its target straight on from the last goal along
//! the heading at the end of the running plan at the executed speed), so the vehicle keeps
//! driving instead of stopping at the last goal. That filling is a guess that knows no road:
//! where a step with it fails, needs the vehicle's own limit or misses a goal that is due, the
//! step plans the request's remaining sequence alone (as the first step does), and so do the
//! following steps while that holds (a filling that failed once mostly fails again, and each
//! failure costs the optimiser's whole work); past the request's last primitive the filling
//! is planned again. A step that cannot plan keeps the last plan while it is still
//! collision-free and compliant in the new world (within the limit it keeps), else returns a
//! braking plan (straight on to a stop within the vehicle's own limit, [`braking`]), and says
//! which ([`Stepped`]).

use crate::model::library::Library;
use crate::plan::check;
use crate::plan::collision::World;
use crate::plan::join::{self, Basis, Continuation, Entry, JoinSettings};
use crate::plan::optimise::Active;
use crate::plan::planner::Planner;
use crate::plan::{Continued, Memory, Plan, PlanError, PlanWith, Sample};
use crate::scenario::{
    Invalid, Key, Limits, Obstacle, Scenario, SequenceEntry, ShapeParams, StartState,
};
use std::sync::Arc;

/// Settings of a [`Drive`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveSettings {
    /// How far ahead a step plans at least, s (lane keeping fills what the request's
    /// sequence leaves; a step whose filling fails plans the sequence alone, see the module's
    /// documentation).
    pub horizon: f64,
    /// When a step optimises again.
    pub replan: Replan,
}

impl Default for DriveSettings {
    fn default() -> Self {
        DriveSettings {
            horizon: 5.0,
            replan: Replan::WhenNeeded,
        }
    }
}

/// The longest horizon, s.
pub const MAX_HORIZON: f64 = 60.0;

impl DriveSettings {
    /// Whether the settings are usable (else why not): a horizon above 0 and at most
    /// [`MAX_HORIZON`].
    pub fn check(&self) -> Result<(), String> {
        let h = self.horizon;
        if !(h.is_finite() && h > 0.0 && h <= MAX_HORIZON) {
            return Err(format!(
                "the horizon must be above 0 and at most {MAX_HORIZON} s, not {h}"
            ));
        }
        Ok(())
    }
}

/// When a step optimises the continued sequence again ([`DriveSettings::replan`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Replan {
    /// Only when the running parameters no longer do: the executed state is not the running
    /// plan's (by more than [`TRACKED`]), the horizon needed another primitive, or the running
    /// plan continued from there breaks a limit or touches an obstacle of the step's world.
    /// Otherwise the step is the running plan continued (no solve), so a step with perfect
    /// tracking in an unchanged world reproduces the running plan.
    WhenNeeded,
    /// Every step. The continuation's optimum is not the running plan's even when nothing
    /// changed: the running primitive's `s` and goals shaped the trajectory before the step
    /// too, which a continuation holds, and constraints before the step drop out, so the plan
    /// moves a little at every step (measured with perfect tracking, from one step's plan to
    /// the next: at most 5.2 mm on
    /// `scenarios/double_lane_change.toml`, 6.4 cm on `scenarios/overtaking.toml`, whose
    /// acceleration limit and slower car bind).
    Always,
}

/// How long a braking plan stands at its stop, s ([`Stepped::Braking`]).
pub const BRAKING_STAND: f64 = 2.0;

/// The executed state counts as the running plan's within this, in m, m/s and m/s^2
/// ([`Replan::WhenNeeded`]).
pub const TRACKED: f64 = 1e-6;

/// The executed state the vehicle reports at a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Position, m.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
    /// Acceleration, m/s^2.
    pub acc: [f64; 2],
}

impl State {
    /// The state of a plan's sample (perfect tracking).
    pub fn of(s: &Sample) -> State {
        State {
            pos: [s.x, s.y],
            vel: [s.vx, s.vy],
            acc: [s.ax, s.ay],
        }
    }
}

/// How a step's plan came about.
#[derive(Clone, Debug, PartialEq)]
pub enum Stepped {
    /// Planned at this step.
    Planned,
    /// The step could not plan (`why`); the last plan, still collision-free and compliant in
    /// this step's world, goes on from here.
    Kept {
        /// The step's error.
        why: String,
    },
    /// The step could not plan (`why`) and the last plan no longer holds: braking to a stop
    /// within the vehicle's own limit ([`braking`]; its verdict says whether it clears the
    /// obstacles).
    Braking {
        /// The step's error.
        why: String,
    },
}

/// One step's result.
#[derive(Clone, Debug)]
pub struct Step {
    /// The plan from the step's time on (its samples' times are the request's clock).
    pub plan: Plan,
    /// How it came about.
    pub how: Stepped,
}

/// The running sequence: its entries with their current `s`, goals and angles, the knot its
/// goal function starts from and when it started.
#[derive(Clone, Debug)]
struct Running {
    sequence: Vec<SequenceEntry>,
    goals: Vec<[f64; 2]>,
    deltas: Vec<f64>,
    origin: [f64; 2],
    t_origin: f64,
    /// The last plan's constraints, at its output sample `at` of the sequence, its decision
    /// vector starting at entry `first`.
    active: Active,
    at: usize,
    first: usize,
    /// How many of the entries are the request's (the rest: lane keeping filling the horizon).
    own: usize,
    /// Whether the horizon's filling failed and the plan is the request's sequence alone.
    short: bool,
}

impl Running {
    fn end(&self) -> f64 {
        self.t_origin + self.sequence.iter().map(|e| e.duration).sum::<f64>()
    }
}

/// A request driven in a closed loop: owns the running plan; [`Drive::step`] every cycle.
#[derive(Clone, Debug)]
pub struct Drive {
    request: Scenario,
    settings: DriveSettings,
    running: Option<Running>,
    last: Option<Plan>,
    last_t: f64,
}

/// The request with its clock moved by `-t` (obstacles' trajectories and goal times), so that
/// the plan of a step at `t` starts at 0.
fn shifted(request: &Scenario, world: &[Obstacle], t: f64) -> Scenario {
    let mut sc = request.clone();
    sc.obstacles = world.to_vec();
    for o in &mut sc.obstacles {
        for pose in o.trajectory_mut().iter_mut() {
            pose[0] -= t;
        }
    }
    // Goal alternatives whose time has passed are not planned for (the verdict judges the
    // request's own goal on the plan in the request's clock, [`Drive::on_clock`]).
    sc.goal.retain(|g| g.time.is_none_or(|iv| iv[1] - t > 0.0));
    for g in &mut sc.goal {
        if let Some(iv) = g.time.as_mut() {
            iv[0] = (iv[0] - t).max(0.0);
            iv[1] -= t;
        }
    }
    sc
}

fn invalid(field: &'static str, problem: String) -> PlanError {
    PlanError::Scenario(Invalid::new(vec![Key::Name(field)], problem))
}

impl Drive {
    /// A drive of `request` (a sequence of its own: a `sequence = "auto"` request is selected
    /// first, [`crate::plan::planner::Selection::best_plan`]) with the default settings.
    pub fn new(request: Scenario) -> Result<Drive, PlanError> {
        Drive::with_settings(request, DriveSettings::default())
    }

    /// A drive with `settings`.
    pub fn with_settings(request: Scenario, settings: DriveSettings) -> Result<Drive, PlanError> {
        request.validate().map_err(PlanError::Scenario)?;
        if request.sequence.is_empty() {
            return Err(invalid(
                "sequence",
                "a drive needs a sequence of its own (select one first for sequence = \"auto\")"
                    .into(),
            ));
        }
        settings.check().map_err(|why| invalid("horizon", why))?;
        Ok(Drive {
            request,
            settings,
            running: None,
            last: None,
            last_t: f64::NEG_INFINITY,
        })
    }

    /// The request.
    pub fn request(&self) -> &Scenario {
        &self.request
    }

    /// The running plan (the last step's), if any.
    pub fn plan(&self) -> Option<&Plan> {
        self.last.as_ref()
    }

    /// The running sequence: the request's entries whose kernels still act (those that ended
    /// long enough ago dropped out), then the lane keeping the horizon added; and when it starts
    /// in the request's clock, s. Before the first step, the request's.
    pub fn sequence(&self) -> (&[SequenceEntry], f64) {
        match &self.running {
            Some(r) => (&r.sequence, r.t_origin),
            None => (&self.request.sequence, 0.0),
        }
    }

    /// One cycle at time `t` (the request's clock; steps after the first must fall on the
    /// output interval `dt` from it): the executed `state` and the obstacles of the `world`
    /// then (their predicted trajectories in the same clock). The first step plans the
    /// request from `state`'s position and velocity (its acceleration is the plan's own: a
    /// plan's start acceleration is not a variable of it); every later one continues the
    /// running plan ([`Drive`]) with the acceleration too. On an
    /// error of planning the step keeps the last plan or brakes ([`Stepped`]); it is an error
    /// itself only for bad input, or when not even a braking plan exists.
    pub fn step(
        &mut self,
        planner: &Planner,
        state: &State,
        t: f64,
        world: &[Obstacle],
    ) -> Result<Step, PlanError> {
        let finite = state
            .pos
            .iter()
            .chain(&state.vel)
            .chain(&state.acc)
            .all(|v| v.is_finite());
        if !finite || !t.is_finite() {
            return Err(invalid(
                "state",
                format!("the executed state and time must be finite ({state:?} at {t} s)"),
            ));
        }
        if t <= self.last_t {
            return Err(invalid(
                "t",
                format!(
                    "a step's time must come after the last step's ({t} s after {} s)",
                    self.last_t
                ),
            ));
        }
        let planned = match self.running.clone() {
            None => {
                let first = self.first(planner, state, t, world);
                if first.is_err() {
                    // Later steps continue the request's sequence as proposed from here, so
                    // that their start acceleration is the executed one (a fresh plan's
                    // start acceleration is its primitives', a step of it at the restart).
                    self.running = self.proposed(planner, state, t);
                }
                first
            }
            Some(run) => self.continued(planner, run, state, t, world),
        };
        let step = match planned {
            Ok((plan, run)) => {
                self.running = Some(run);
                Step {
                    plan,
                    how: Stepped::Planned,
                }
            }
            Err(e) => self.fallback(state, t, world, e)?,
        };
        self.last_t = t;
        self.last = Some(step.plan.clone());
        Ok(step)
    }

    /// The executed start as a request's start: heading along the velocity (the last plan's
    /// heading, or the request's, where the vehicle stands).
    fn start_of(&self, state: &State, t: f64) -> StartState {
        let speed = check::norm(state.vel[0], state.vel[1]);
        let heading = if speed > join::STANDING {
            state.vel[1].atan2(state.vel[0])
        } else {
            self.last
                .as_ref()
                .and_then(|p| p.samples.iter().rev().find(|s| s.t <= t + 1e-9))
                .map_or(self.request.start.heading, |s| s.heading)
        };
        StartState::new(state.pos, heading, speed)
    }

    /// Lane keeping appended while the running sequence ends before `t` plus the horizon: the
    /// library's type for the executed speed, its mean duration, its target straight on from
    /// the last goal along `heading` (the running plan's at its end) at that speed.
    fn fill(
        &self,
        lib: &Library,
        run: &mut Running,
        state: &State,
        t: f64,
        heading: f64,
    ) -> Result<(), PlanError> {
        let speed = check::norm(state.vel[0], state.vel[1]);
        let dt = self.request.dt;
        while run.end() < t + self.settings.horizon - 1e-9 {
            let id = lib.lane_keeping(speed).ok_or_else(|| {
                invalid(
                    "sequence",
                    "the horizon needs lane keeping after the sequence, and the library has no lane keeping type".into(),
                )
            })?;
            let ty = lib.get(id).map_err(PlanError::Library)?;
            // The type's mean duration: a filling as long as the horizon needs (2 s at least)
            // was re-filled so often that the CommonRoad benchmark's closed loop took 2.4 times
            // the work (its slowest cycle 1.96 s against 0.38 s).
            let duration = join::round_duration(ty.nominal.duration, dt).max(dt);
            let from = run.goals.last().copied().unwrap_or(state.pos);
            let reach = speed * duration;
            let target = [
                from[0] + reach * heading.cos(),
                from[1] + reach * heading.sin(),
            ];
            run.sequence.push(SequenceEntry::new(id, duration, target));
            run.goals.push(target);
            run.deltas.push(heading);
        }
        Ok(())
    }

    /// The first step: the request planned from the executed state, then, where it ends before
    /// the horizon, with lane keeping appended along its end heading (the request's own plan
    /// when that fails, or does not [`holds`] where the request's own plan does: a later step
    /// extends it again).
    fn first(
        &self,
        planner: &Planner,
        state: &State,
        t: f64,
        world: &[Obstacle],
    ) -> Result<(Plan, Running), PlanError> {
        let run = self.fresh(state, t);
        let mut sc = shifted(&self.request, world, t);
        sc.start = self.start_of(state, t);
        let plan = planner.plan(&sc)?;
        if run.end() < t + self.settings.horizon - 1e-9 {
            let mut longer = run.clone();
            let heading = plan.samples.last().map_or(sc.start.heading, |s| s.heading);
            if self
                .fill(planner.library(), &mut longer, state, t, heading)
                .is_ok()
            {
                sc.sequence = longer.sequence.clone();
                match planner.plan(&sc) {
                    // Plans in the step's clock.
                    Ok(p)
                        if holds(&p, self.goal_due(&p, t))
                            || !holds(&plan, self.goal_due(&plan, t)) =>
                    {
                        return self.adopt(planner.library(), p, longer, 0, None, t);
                    }
                    _ => {}
                }
            }
        }
        let short = run.end() < t + self.settings.horizon - 1e-9;
        self.adopt(
            planner.library(),
            plan,
            Running { short, ..run },
            0,
            None,
            t,
        )
    }

    /// The request's sequence, not yet planned, from `state` at `t`.
    fn fresh(&self, state: &State, t: f64) -> Running {
        Running {
            sequence: self.request.sequence.clone(),
            goals: self.request.sequence.iter().map(|e| e.target).collect(),
            deltas: vec![0.0; self.request.sequence.len()],
            origin: state.pos,
            t_origin: t,
            active: Active::default(),
            at: 0,
            first: 0,
            own: self.request.sequence.len(),
            short: false,
        }
    }

    /// The request's sequence as proposed from `state` at `t` (joined with its own `s`, no
    /// limits, no obstacles): the running sequence of a drive whose first step has no plan.
    fn proposed(&self, planner: &Planner, state: &State, t: f64) -> Option<Running> {
        let mut sc = shifted(&self.request, &[], t);
        sc.start = self.start_of(state, t);
        sc.limits = None;
        let plan = planner.plan(&sc).ok()?;
        self.adopt(planner.library(), plan, self.fresh(state, t), 0, None, t)
            .ok()
            .map(|(_, run)| run)
    }

    /// Whether some goal alternative's time has come by the end of `plan`, whose clock is the
    /// request's moved by `-t`.
    fn goal_due(&self, plan: &Plan, t: f64) -> bool {
        let end = t + plan.samples.last().map_or(0.0, |s| s.t);
        self.request
            .goal
            .iter()
            .any(|g| g.time.is_none_or(|[lo, _]| lo <= end + 1e-9))
    }

    /// A later step: the running sequence continued at `t` from `state`.
    fn continued(
        &self,
        planner: &Planner,
        mut run: Running,
        state: &State,
        t: f64,
        world: &[Obstacle],
    ) -> Result<(Plan, Running), PlanError> {
        let req = &self.request;
        let dt = req.dt;
        let steps = (t - run.t_origin) / dt;
        let at = steps.round();
        if (steps - at).abs() > 1e-6 {
            return Err(invalid(
                "t",
                format!(
                    "a step's time must fall on the output interval dt = {dt} s from the first step's ({t} s is {steps:.4} intervals after {} s)",
                    run.t_origin
                ),
            ));
        }
        let mut at = at as usize;
        // The entries whose kernels no longer reach the step drop out: the sequence starts anew
        // at the next one's start, from its goal function's knot there (the same system after
        // the step, every kernel of them below e^-42; with the paper's kernel widths, which
        // depend on the whole sequence's duration, they stay).
        let squared = req.planner.kernel_width == join::KernelWidth::Squared;
        while squared && run.sequence.len() > 1 && run.first > 0 {
            let e = &run.sequence[0];
            let ty = planner
                .library()
                .get(&e.primitive)
                .map_err(PlanError::Library)?;
            let d = join::round_duration(e.duration, dt);
            let steps = (d / dt).round() as usize;
            if t - (run.t_origin + d) <= join::reach(d, &ty.model.widths) || steps > at {
                break;
            }
            run.t_origin += d;
            run.origin = run.goals[0];
            run.sequence.remove(0);
            run.goals.remove(0);
            run.deltas.remove(0);
            run.first -= 1;
            run.own = run.own.saturating_sub(1);
            run.at = run.at.saturating_sub(steps);
            at -= steps;
        }
        let before = run.sequence.len();
        // The last step planned the sequence without the filling (the filling failed): this
        // one tries that first (a filling that failed once mostly fails again, and each
        // failure costs the optimiser's whole work).
        let was_short = run.short;
        run.short = false;
        let heading = self
            .last
            .as_ref()
            .and_then(|p| p.samples.last())
            .map_or(self.request.start.heading, |s| s.heading);
        self.fill(planner.library(), &mut run, state, t, heading)?;
        let extended = run.sequence.len() > before;
        // A horizon filled with lane keeping past the request's sequence may fail where the
        // sequence alone does not (straight on past the goal, across a curving road's edge):
        // then the running sequence without the filling, as the first step plans.
        let unfilled = (run.own > run.first && run.own < run.sequence.len()).then(|| {
            let mut short = run.clone();
            short.sequence.truncate(run.own);
            short.goals.truncate(run.own);
            short.deltas.truncate(run.own);
            short.short = true;
            short
        });
        if was_short {
            if let Some(short) = unfilled.clone() {
                // The last step's sequence: its plan continued where it still holds.
                match self.planned(planner, short, state, t, world, at, false) {
                    Ok(p) if holds(&p.0, self.goal_due(&p.0, 0.0)) => return Ok(p),
                    _ => {}
                }
            }
        }
        let filled = self.planned(planner, run, state, t, world, at, extended);
        match unfilled.filter(|_| !was_short) {
            // Plans in the request's clock.
            Some(short)
                if !filled
                    .as_ref()
                    .is_ok_and(|(p, _)| holds(p, self.goal_due(p, 0.0))) =>
            {
                match self.planned(planner, short, state, t, world, at, true) {
                    Ok(p) if filled.is_err() || holds(&p.0, self.goal_due(&p.0, 0.0)) => Ok(p),
                    _ => filled,
                }
            }
            _ => filled,
        }
    }

    /// A later step's plan of the running sequence `run` continued at output sample `at`
    /// (time `t`) from `state`: the running plan itself where the state tracks it, the world
    /// lets it and nothing was `extended`, else optimised (warm from the running plan, cold
    /// when that fails).
    #[allow(clippy::too_many_arguments)]
    fn planned(
        &self,
        planner: &Planner,
        mut run: Running,
        state: &State,
        t: f64,
        world: &[Obstacle],
        at: usize,
        extended: bool,
    ) -> Result<(Plan, Running), PlanError> {
        let req = &self.request;
        let dt = req.dt;
        let tracked = self
            .last
            .as_ref()
            .and_then(|p| p.samples.iter().find(|s| (s.t - t).abs() < 1e-6 * dt))
            .is_some_and(|s| {
                let here = State::of(s);
                [
                    (here.pos, state.pos),
                    (here.vel, state.vel),
                    (here.acc, state.acc),
                ]
                .iter()
                .all(|(a, b)| (a[0] - b[0]).abs() <= TRACKED && (a[1] - b[1]).abs() <= TRACKED)
            });
        let lib = planner.library();
        let js = super::join_settings(req);
        let entries = entries_of(lib, &run, dt)?;
        let targets: Vec<[f64; 2]> = run.sequence.iter().map(|e| e.target).collect();
        let st = [state.pos, state.vel, state.acc];
        let continuation = |b: &Basis, at: usize| {
            b.continued(&Continuation {
                origin: run.origin,
                entries: &entries,
                targets: &targets,
                deltas: &run.deltas,
                at,
                state: st,
            })
            .map(Arc::new)
            .map_err(PlanError::Join)
        };
        let whole = planner.basis(&entries, dt, &js).map_err(PlanError::Join)?;
        let basis = continuation(&whole, at)?;
        let h_fine = check::fine_interval(dt);
        let fine = match req.limits {
            Some(Limits {
                between_samples: true,
                ..
            }) if h_fine < dt => {
                let per = (dt / h_fine).round() as usize;
                let b = planner
                    .basis(&entries, h_fine, &js)
                    .map_err(PlanError::Join)?;
                Some(continuation(&b, at * per)?)
            }
            _ => None,
        };
        let (first, _) = basis.continued_from().unwrap_or((0, 0));
        let mut sc = shifted(req, world, t);
        sc.start = self.start_of(state, t);
        sc.sequence = run.sequence[first..].to_vec();
        let columns: usize = entries[run.first.min(first)..first]
            .iter()
            .map(|e| 2 * e.ty.j() + 2)
            .sum();
        let per = (dt / h_fine).round().max(1.0) as usize;
        let memory = Memory {
            request: sc.clone(),
            theta: join::theta_of(&entries[first..]),
            deltas: run.deltas[first..].to_vec(),
            active: run.active.shifted(at - run.at.min(at), per, columns),
        };
        let cont = Continued {
            basis: basis.clone(),
            fine,
        };
        run.at = at;
        if self.settings.replan == Replan::WhenNeeded && tracked && !extended {
            if let Some(p) = held(&sc, lib, &cont, &memory) {
                return self.adopt(lib, p, run, first, Some(&basis), t);
            }
        }
        let bases = |e: &[Entry], h: f64, js: &JoinSettings| planner.basis(e, h, js);
        let warm = PlanWith {
            warm: Some(&memory),
            first_compliant: true,
            continued: Some(&cont),
            ..PlanWith::default()
        };
        let plan = match super::plan_with(&sc, lib, &bases, warm) {
            Err(PlanError::Optimise(_)) => {
                let cold = PlanWith {
                    continued: Some(&cont),
                    ..PlanWith::default()
                };
                super::plan_with(&sc, lib, &bases, cold)?.0
            }
            other => other?.0,
        };
        self.adopt(lib, plan, run, first, Some(&basis), t)
    }

    /// Takes a step's plan (its clock from 0): the running sequence's parameters from its
    /// memory (entries from `first` on; the eliminated knot from `basis`' tie), the plan in
    /// the request's clock.
    fn adopt(
        &self,
        lib: &Library,
        mut plan: Plan,
        mut run: Running,
        first: usize,
        basis: Option<&Basis>,
        t: f64,
    ) -> Result<(Plan, Running), PlanError> {
        let memory = plan.memory.clone().ok_or_else(|| {
            invalid(
                "sequence",
                "the plan has no memory of its parameters".into(),
            )
        })?;
        let unfit = || {
            invalid(
                "sequence",
                "the plan's parameters do not fit its sequence".into(),
            )
        };
        let mut o = 0;
        for (k, e) in run.sequence.iter_mut().enumerate().skip(first) {
            let j = lib.get(&e.primitive).map_err(PlanError::Library)?.j();
            let block = memory.theta.get(o..o + 2 * j + 2).ok_or_else(unfit)?;
            e.s = Some(ShapeParams::new(
                block[..j].to_vec(),
                block[j..2 * j].to_vec(),
            ));
            run.goals[k] = [block[2 * j], block[2 * j + 1]];
            o += 2 * j + 2;
        }
        if run.deltas.len() < run.sequence.len() {
            run.deltas.resize(run.sequence.len(), 0.0);
        }
        if memory.deltas.len() != run.deltas.len() - first {
            return Err(unfit());
        }
        run.deltas[first..].copy_from_slice(&memory.deltas);
        run.active = memory.active.clone();
        run.first = first;
        if let Some(b) = basis {
            let s0 = plan.samples.first().ok_or_else(unfit)?;
            let start = join::Start {
                pos: [s0.x, s0.y],
                vel: [s0.vx, s0.vy],
                heading: s0.heading,
            };
            if let Some(tie) = b.tie(&start, &memory.deltas) {
                let g = tie.at(&memory.theta);
                match tie.knot {
                    0 => run.origin = g,
                    k => run.goals[k - 1] = g,
                }
            }
        }
        self.on_clock(&mut plan, t);
        Ok((plan, run))
    }

    /// A step's plan (its clock from 0) in the request's clock from `t`: its samples, start
    /// times and contacts moved on, its goal judged against the request's goal.
    fn on_clock(&self, plan: &mut Plan, t: f64) {
        for s in &mut plan.samples {
            s.t += t;
        }
        for t0 in &mut plan.t0 {
            *t0 += t;
        }
        for h in plan.collision.iter_mut().chain(plan.graze.iter_mut()) {
            h.t += t;
        }
        for v in plan
            .compliance
            .iter_mut()
            .flat_map(|c| c.violations.iter_mut())
        {
            v.t += t;
        }
        plan.metrics.a_max_t += t;
        plan.metrics.a_max_join_t += t;
        plan.goal = crate::plan::goal::judge(&self.request.goal, &plan.samples);
    }

    /// A step that could not plan: the last plan from `t` on while it holds in `world`, else
    /// a braking plan.
    fn fallback(
        &self,
        state: &State,
        t: f64,
        world: &[Obstacle],
        error: PlanError,
    ) -> Result<Step, PlanError> {
        let why = error.to_string();
        let last = self.last.as_ref().and_then(|p| self.rejudged(p, t, world));
        match last {
            Some((kept, true)) => {
                return Ok(Step {
                    plan: kept,
                    how: Stepped::Kept { why },
                })
            }
            // A braking plan goes on as it was, though it no longer holds: a new one from its
            // own trajectory would start its ramp again, braking less hard, along the
            // velocity of the moment (re-headed so every cycle, a vehicle near a standstill
            // was turned round by its stale lateral acceleration).
            Some((braking, false)) if braking.join == super::JoinMode::Braking => {
                return Ok(Step {
                    plan: braking,
                    how: Stepped::Braking { why },
                })
            }
            _ => {}
        }
        match self.braking(state, t, world) {
            Some(plan) => Ok(Step {
                plan,
                how: Stepped::Braking { why },
            }),
            None => Err(error),
        }
    }

    /// The last plan from `t` on, judged again (collisions in `world`, the limits from its
    /// sample at `t`), and whether it is still collision-free and compliant; None where less
    /// than two of its intervals remain.
    fn rejudged(&self, last: &Plan, t: f64, world: &[Obstacle]) -> Option<(Plan, bool)> {
        let i = last.samples.iter().position(|s| s.t >= t - 1e-9)?;
        if i + 2 >= last.samples.len() {
            return None;
        }
        let mut p = last.clone();
        p.samples.drain(..i);
        let s0 = p.samples[0];
        // The world at t (a map boundary's allowance from the pose there), in the request's
        // clock.
        let mut sc = shifted(&self.request, world, t);
        for o in &mut sc.obstacles {
            for pose in o.trajectory_mut().iter_mut() {
                pose[0] += t;
            }
        }
        sc.start = StartState::new([s0.x, s0.y], s0.heading, s0.speed);
        let w = World::new(&sc).ok()?;
        p.optimiser = None;
        (p.collision, p.graze) = w.verdict(&p.poses());
        // Judged within the limit it keeps (the vehicle's own where it was planned beyond the
        // comfort limit).
        if let Some(l) = self.request.limits.as_ref() {
            let l = Limits {
                accel: p
                    .accel_kept
                    .filter(|_| p.beyond_comfort.is_some())
                    .unwrap_or(l.accel),
                ..*l
            };
            let pts = p.points();
            p.compliance = Some(check::compliance(
                &pts,
                p.dt,
                [s0.vx, s0.vy],
                s0.heading,
                &l,
            ));
            // Between the samples too, from t on (its re-sampled positions with its samples).
            if let Some(b) = p.between_samples.take() {
                let m = (p.dt / b.interval).round() as usize;
                let points = b.points[(i * m).min(b.points.len())..].to_vec();
                p.judge_between(b.interval, points, [s0.vx, s0.vy], &l);
            }
        } else if let Some(b) = p.between_samples.as_mut() {
            let m = (p.dt / b.interval).round() as usize;
            b.points.drain(..(i * m).min(b.points.len()));
        }
        let ok = p.collision.is_none() && p.compliance.as_ref().is_none_or(|c| c.compliant);
        p.goal = crate::plan::goal::judge(&self.request.goal, &p.samples);
        p.memory = None;
        Some((p, ok))
    }

    /// A braking plan from `state` at `t` in `world` ([`braking`]), in the request's clock.
    fn braking(&self, state: &State, t: f64, world: &[Obstacle]) -> Option<Plan> {
        let mut sc = shifted(&self.request, world, t);
        sc.start = self.start_of(state, t);
        let mut plan = braking(&sc, state.acc).ok()?;
        self.on_clock(&mut plan, t);
        Some(plan)
    }
}

/// Whether a step's plan is all a request asks within the comfort limit: free of the
/// obstacles, compliant, not planned within the vehicle's own limit
/// ([`Plan::beyond_comfort`]), and the goal met where `goal_due` (some alternative's time has
/// come by the plan's end); a horizon filled past the request's sequence is taken only where it
/// holds or the sequence alone does not either.
fn holds(p: &Plan, goal_due: bool) -> bool {
    p.collision.is_none()
        && p.compliance.as_ref().is_none_or(|c| c.compliant)
        && (!goal_due || p.goal.as_ref().is_some_and(|g| g.met))
        && p.beyond_comfort.is_none()
}

/// The mean deceleration of a braking plan as a share of the vehicle's own limit.
pub const BRAKING_SHARE: f64 = 0.8;

/// How long a braking plan takes to reach its deceleration from the start acceleration, s.
pub const BRAKING_RAMP: f64 = 0.5;

/// The limit a braking plan keeps where the request gives none (neither `[vehicle] max_accel`
/// nor `[limits] accel`), m/s^2.
pub const BRAKING_DEFAULT: f64 = 4.0;

/// A braking plan of `sc` from its start with the acceleration `acc0` ([`super::JoinMode::Braking`]):
/// no primitives, the acceleration going linearly in [`BRAKING_RAMP`] from `acc0` to
/// [`BRAKING_SHARE`] of the vehicle's own limit (`[vehicle] max_accel`, else `[limits] accel`,
/// else [`BRAKING_DEFAULT`]) against the start heading, until the vehicle stands, then standing
/// for [`BRAKING_STAND`]; integrated exactly (the acceleration is linear within each step).
/// Judged as every plan is: by the checker within that limit, the collision check against the
/// obstacles, the goal; the request's targets are not aimed at (their distances are reported).
pub fn braking(sc: &Scenario, acc0: [f64; 2]) -> Result<Plan, PlanError> {
    let mut sc = sc.clone();
    let comfort = sc.limits.map(|l| l.accel);
    let hard = sc.vehicle.max_accel.or(comfort).unwrap_or(BRAKING_DEFAULT);
    sc.limits = Some(match sc.limits {
        Some(l) => Limits { accel: hard, ..l },
        None => Limits::accel(hard),
    });
    let j = braked(&sc.start, acc0, hard, sc.dt);
    let world = Arc::new(World::new(&sc).map_err(PlanError::Scenario)?);
    let r = super::Resolved {
        start: join::Start {
            pos: sc.start.position(),
            vel: sc.start.velocity(),
            heading: sc.start.heading,
        },
        entries: vec![],
        rounded: vec![],
        world,
    };
    let mut plan = super::finish(&sc, &r, &j, super::JoinMode::Braking);
    // Between the samples, as an optimised plan is judged: the same closed form every
    // fine interval (padded with its standing end to the plan's span).
    let interval = check::fine_interval(sc.dt);
    if let (true, Some(limits), Some(last)) = (
        interval < sc.dt,
        sc.limits.as_ref(),
        j.t.len().checked_sub(1),
    ) {
        let m = (sc.dt / interval).round() as usize;
        let mut points = braked(&sc.start, acc0, hard, interval).points();
        let end = points
            .last()
            .copied()
            .unwrap_or_else(|| sc.start.position());
        points.resize(last * m + 1, end);
        plan.judge_between(interval, points, sc.start.velocity(), limits);
    }
    // Beyond a comfort limit below the vehicle's own, said as an optimised plan says it.
    if let Some(comfort) = comfort.filter(|c| *c < hard) {
        plan.beyond_comfort = Some(comfort);
        plan.accel_kept = Some(hard);
    }
    Ok(plan)
}

/// The braking trajectory of [`braking`] from `start` with the acceleration `acc0` to
/// [`BRAKING_SHARE`] of `hard`, sampled every `h` (exact at every interval: the acceleration is
/// linear within each).
fn braked(start: &StartState, acc0: [f64; 2], hard: f64, h: f64) -> join::Joined {
    let dir = [start.heading.cos(), start.heading.sin()];
    let decel = [
        -BRAKING_SHARE * hard * dir[0],
        -BRAKING_SHARE * hard * dir[1],
    ];
    let acc_at = |t: f64| {
        let w = (t / BRAKING_RAMP).min(1.0);
        [
            acc0[0] + w * (decel[0] - acc0[0]),
            acc0[1] + w * (decel[1] - acc0[1]),
        ]
    };
    let mut j = join::Joined {
        deltas: vec![start.heading],
        t0: vec![0.0],
        ..Default::default()
    };
    let (mut p, mut v) = (start.position(), start.velocity());
    let mut a = acc0;
    let mut stood: Option<f64> = None;
    for i in 0.. {
        let t = i as f64 * h;
        j.t.push(t);
        for axis in 0..2 {
            j.p[axis].push(p[axis]);
            j.v[axis].push(v[axis]);
            j.a[axis].push(a[axis]);
        }
        if stood.is_some_and(|s| t >= s + BRAKING_STAND - 1e-9) || i > 100_000 {
            break;
        }
        if stood.is_some() {
            a = [0.0; 2];
            continue;
        }
        // One step of the linear acceleration from `a` to `a1`, cut where the velocity along
        // the heading reaches 0 (the step's part until then, by bisection of that time).
        let a1 = acc_at(t + h);
        let along = |dt: f64| {
            let aa = [
                a[0] + (a1[0] - a[0]) * dt / h,
                a[1] + (a1[1] - a[1]) * dt / h,
            ];
            let vv = [
                v[0] + 0.5 * (a[0] + aa[0]) * dt,
                v[1] + 0.5 * (a[1] + aa[1]) * dt,
            ];
            let pp = [
                p[0] + v[0] * dt + (2.0 * a[0] + aa[0]) * dt * dt / 6.0,
                p[1] + v[1] * dt + (2.0 * a[1] + aa[1]) * dt * dt / 6.0,
            ];
            (pp, vv, aa)
        };
        let (pp, vv, aa) = along(h);
        if vv[0] * dir[0] + vv[1] * dir[1] > 0.0 {
            (p, v, a) = (pp, vv, aa);
            continue;
        }
        let (mut lo, mut hi) = (0.0, h);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let (_, vm, _) = along(mid);
            if vm[0] * dir[0] + vm[1] * dir[1] > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        p = along(lo).0;
        v = [0.0; 2];
        a = [0.0; 2];
        stood = Some(t + h);
    }
    j
}

/// The running parameters (`memory`'s iterate and angles) continued in `sc` without
/// optimising: joined on the continued basis, judged by the checker (between the samples too,
/// where the limit holds there) and the collision check; None when it breaks a limit or touches
/// an obstacle.
fn held(sc: &Scenario, lib: &Library, cont: &Continued, memory: &Memory) -> Option<Plan> {
    let r = super::resolve_in(sc, lib, None).ok()?;
    let entries = super::with_theta(&r.entries, &memory.theta)?;
    let js = super::join_settings(sc);
    let joined = cont
        .basis
        .join(&r.start, &entries, &memory.deltas, &js)
        .ok()?;
    let mut plan = super::finish(sc, &r, &joined, super::JoinMode::Optimised);
    if let (Some(fine), Some(limits)) = (cont.fine.as_ref(), sc.limits.as_ref()) {
        let interval = check::fine_interval(sc.dt);
        let points = fine.positions(&r.start, &joined.deltas, &memory.theta);
        plan.judge_between(interval, points, r.start.vel, limits);
    }
    let valid = plan.collision.is_none() && plan.compliance.as_ref().is_none_or(|c| c.compliant);
    plan.memory = Some(Arc::new(Memory {
        deltas: joined.deltas.clone(),
        ..memory.clone()
    }));
    valid.then_some(plan)
}

/// The running sequence's entries for joining.
fn entries_of<'a>(lib: &'a Library, run: &Running, dt: f64) -> Result<Vec<Entry<'a>>, PlanError> {
    run.sequence
        .iter()
        .zip(&run.goals)
        .map(|(e, g)| {
            let ty = lib.get(&e.primitive).map_err(PlanError::Library)?;
            let (s_x, s_y) = match &e.s {
                Some(s) => (s.x.clone(), s.y.clone()),
                None => (ty.shape.s_mean_x.clone(), ty.shape.s_mean_y.clone()),
            };
            Ok(Entry {
                ty,
                duration: join::round_duration(e.duration, dt),
                goal: *g,
                s_x,
                s_y,
            })
        })
        .collect()
}
