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
//!
//! The module is in three parts: `program` builds one convex program at fixed angles (the
//! objective, the acceleration, longitudinal/lateral, jerk and collision rows), `solve`
//! solves one (directly, by the active-set method, or by clarabel) and `outer` is the outer
//! loop: linearise, screen, solve the working set until no constraint is broken, regenerate
//! exactly, check, and accept or go round again.

use crate::plan::collision::World;
use crate::plan::join::{self, Basis, Entry, JoinSettings, Joined, Start};
use crate::scenario::Limits;
use serde::Serialize;
use std::fmt;

pub use crate::scenario::settings::{OptimiseSettings, Solver, TimeLimit};
pub use solve::CLARABEL_MAX_ITER;

mod outer;
mod program;
mod solve;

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
    /// The accepted output re-sampled between its samples ([`Problem::fine`]): the interval,
    /// the acceleration's peak there and the positions (None without a finer basis).
    pub between_samples: Option<crate::plan::BetweenSamples>,
}

/// The constraints of a program that were found to matter: the samples with acceleration
/// cones, longitudinal/lateral rows and jerk cones, the trust-box bounds and the collision
/// half-planes. A re-plan of the same sequence starts with them, so that the rounds of solving,
/// finding violated samples and solving again are skipped when nothing changed much. While the
/// optimiser runs, this is its working set: every constraint of the current program.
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
    /// Samples between the output samples (of [`Problem::fine`]) with an acceleration cone.
    pub fine_cones: Vec<usize>,
    /// Output samples whose velocity is kept within the forward wedge
    /// ([`crate::scenario::Limits::forward`]).
    pub forward: Vec<usize>,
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

/// What is optimised: a sequence (its entries, start and targets, with its [`Basis`], which a
/// planner keeps between calls), the limits, the sample step and the settings.
#[derive(Clone, Copy)]
pub struct Problem<'p, 'a> {
    /// The responses of the sequence's types and durations: every affine map and joined
    /// output is a combination of them, so nothing is integrated in the optimiser.
    pub basis: &'p Basis,
    /// The start state.
    pub start: &'p Start,
    /// The entries optimised: their types and durations (the first iterate's `s` and goals
    /// are [`Warm::entries`]).
    pub entries: &'p [Entry<'a>],
    /// The target of each entry, in the sequence frame.
    pub targets: &'p [[f64; 2]],
    /// The limits the plan must keep.
    pub limits: &'p Limits,
    /// The sample step, s.
    pub dt: f64,
    /// How entries are joined.
    pub join: &'p JoinSettings,
    /// The optimiser's settings.
    pub settings: &'p OptimiseSettings,
    /// The obstacles to avoid, if any.
    pub world: Option<&'p World>,
    /// Constraints from the request's goal region, if any ([`EndGoal`]).
    pub goal: Option<&'p EndGoal>,
    /// The same sequence's basis at a finer interval (`dt` divided into equal steps), when the
    /// acceleration limit holds between the output samples too ([`Limits::between_samples`]):
    /// its samples get the acceleration cones instead of the output samples (an output
    /// sample's second difference is a weighted mean of the finer ones, so their cones hold it
    /// too), screened and added where a solution breaks them (the largest of each run of
    /// consecutive samples at a time), and every output is judged on it as well.
    pub fine: Option<&'p Basis>,
    /// Whether an infeasible program's error names the smallest feasible value of the limit
    /// that makes it so, or the obstacle last touched (some more solves); false for a caller
    /// that discards that error (it tries again within other limits or without the goal):
    /// then the error is `Infeasible` for the acceleration limit without a smallest value,
    /// and no solve of the diagnosis can fail.
    pub diagnose: bool,
}

/// Linear constraints on the plan's state at one sample, from a goal region
/// ([`crate::plan::goal::end_goal`]): convex sufficient conditions for the goal's parts (a
/// convex piece of the position region, the velocity in a wedge around the goal's direction
/// with its component along it within the speed interval), each with a margin inside, so that
/// the exact output (whose angles differ slightly from the linearisation's) still meets the
/// goal. The verdict is judged exactly on the output, never by these rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EndGoal {
    /// The sample they hold at.
    pub sample: usize,
    /// Half-planes `n . p <= d` on its position, m.
    pub position: Vec<([f64; 2], f64)>,
    /// Half-planes `n . v <= d` on its velocity, m/s.
    pub velocity: Vec<([f64; 2], f64)>,
    /// A lower bound on the velocity's component along its direction at each linearisation
    /// (a lower speed bound where the goal gives no direction), m/s.
    pub along_min: Option<f64>,
    /// Whether `velocity` holds the velocity within a direction interval (a goal orientation):
    /// there the goal's rows, not the forward wedge ([`crate::scenario::Limits::forward`]),
    /// say where the velocity points.
    pub directed: bool,
}

/// Optimises a sequence under the limits of `problem` (SPEC.md §4) from the first iterate
/// `from`: the entries' `s` and goals and the angles of the first linearisation, with, for a
/// re-plan, the previous program's constraints.
pub fn optimise_with<'a>(
    problem: &Problem<'_, 'a>,
    from: &Warm<'_, 'a>,
) -> Result<Optimised, OptimiseError> {
    outer::run(problem, from)
}
