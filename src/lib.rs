//! # primo: motion primitives learned from human driving
//!
//! primo learns motion primitives (lane change, turn, lane keeping, ...) from human driving
//! demonstrations, regenerates them for new start points, goals and durations, and joins
//! several into one smooth trajectory under acceleration limits, among obstacles. It follows
//! Wang, Gong, Liang and Chen, *Regeneration and Joining of the Learned Motion Primitives for
//! Automated Vehicle Motion Planning Applications*, as restated without ambiguity in the
//! project's SPEC.md.
//!
//! ## Notation (one place for the whole crate)
//!
//! | symbol | meaning | paper |
//! |---|---|---|
//! | `b`, `g` | start and goal of a primitive, local frame (m) | eq. 8 |
//! | `T` | duration (s); `C` samples, `dt = T / C` | |
//! | `z(t)` | gate `sigma(alpha_z (T + m dt - t) / dt)`, gate delay `m` | eq. 5 |
//! | `r(t)` | goal function `b + (g - b) clamp(t / T, 0, 1)` | eq. 8 |
//! | `psi_i` | kernels `exp(-p_i (t/T - mu_i)^2)`, i = 1..N | eq. 9 |
//! | `w_ji` | weights of basis shape j | eqs. 9, 12 |
//! | `s_j` | fine-tuning parameters, j = 1..J | eq. 11 |
//! | `f(t)` | forcing `alpha_w z(t) sum_j s_j phi_j(t)` | eq. 9 |
//! | `alpha`, `beta` | spring `x'' = alpha (beta (r - x) - x') + f`, `beta = alpha / 4` | eqs. 6-7 |
//! | `delta_k` | rotation angle of primitive k in a joined sequence | eqs. 20-24 |
//! | `theta` | the optimiser's decision vector (`s` and goal points) | |
//!
//! Units are SI (m, s, rad); headings are counter-clockwise from +x.
//!
//! ## Modules, in the order data flows
//!
//! Each top-level module uses only those before it (`tests/architecture.rs` checks that the
//! graph has no cycle):
//!
//! - [`csv`]: the one CSV table reader and writer.
//! - [`model`] is SPEC §1: [`model::primitive`] holds the equations (one gate and forcing
//!   evaluator), [`model::dynamics`] the one integrator, [`model::library`] stores a
//!   [`PrimitiveType`] as TOML and [`model::regen`] regenerates a primitive.
//! - [`learn`] is SPEC §2: [`learn::demo`] reads and prepares demonstrations, [`learn`] learns a
//!   [`PrimitiveType`] from them and [`learn::ngsim`] turns NGSIM segments into demonstrations.
//! - [`scenario`]: the request ([`Scenario`]) and every setting it carries; it depends on
//!   nothing else of the crate.
//! - [`plan`] is SPEC §3-5: [`plan::join`] joins primitives, [`plan::optimise`] keeps the
//!   limits (program, solve, outer loop), [`plan::collision`] the obstacles, [`plan::check`]
//!   judges (metrics and verdict), [`plan::planner`] is what a motion planner embeds
//!   ([`Planner`]: plan, re-plan and select among candidate sequences).
//! - [`eval`]: what `primo eval` computes, as typed results: [`eval::representation`] (Table 1),
//!   [`eval::joining`] (Table 2), [`eval::replay`] (plans against the recorded human).
//! - [`import`] (feature `import`): scenarios of recorded traffic (NGSIM replays, CommonRoad).
//! - [`output`]: formats out ([`output::samples`] CSV/JSON and their reader, [`output::svg`]).
//!
//! The `primo` binary (`src/bin/primo`, feature `cli`) only parses arguments, calls these and
//! prints.
//!
//! ## Embedding
//!
//! The crate root holds what an embedder reaches for: [`Library`], [`PrimitiveType`],
//! [`Scenario`], [`Planner`], [`Plan`] and [`Error`]. Requests are built with constructors,
//! not struct literals (the request types are `#[non_exhaustive]`, so new settings can be
//! added without breaking callers):
//!
//! ```
//! use primo::scenario::{Limits, Obstacle, SequenceEntry, StartState};
//! use primo::{Library, Planner, Scenario};
//! # let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("library");
//! let planner = Planner::new(Library::load(&dir)?);
//! let mut request = Scenario::new(
//!     StartState::new([0.0, 0.0], 0.0, 14.0),
//!     vec![SequenceEntry::new("lane_change_left", 4.0, [58.0, 3.5])],
//! );
//! request.limits = Some(Limits::accel(2.0).with_lat(2.5));
//! request.obstacles.push(Obstacle::circle("cone", [30.0, -4.0], 0.5));
//! let plan = planner.plan(&request)?;
//! assert!(plan.compliance.as_ref().is_some_and(|c| c.compliant));
//! # Ok::<(), primo::Error>(())
//! ```
//!
//! ```
//! use primo::model::{dynamics::Integrator, regen::{self, Request}};
//! use primo::Library;
//! let lib = Library::load(std::path::Path::new("library")).unwrap();
//! let ty = lib.get("lane_change_left").unwrap();
//! let req = Request::nominal(ty);
//! let times = regen::sample_times(req.duration, 0.1);
//! let tr = regen::regenerate(ty, &req, &times, &Integrator::default()).unwrap();
//! assert!((tr.p[1].last().unwrap() - req.goal[1]).abs() < 0.5);
//! ```

pub mod csv;
pub mod eval;
#[cfg(feature = "import")]
pub mod import;
pub mod learn;
pub mod model;
pub mod output;
pub mod plan;
pub mod scenario;

pub use model::library::{Library, PrimitiveType};
pub use plan::planner::Planner;
pub use plan::Plan;
pub use scenario::Scenario;

use std::fmt;

/// Any error of the library, by module. Each variant's message says what to fix.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// Reading a CSV file.
    Csv(csv::CsvError),
    /// Reading demonstrations.
    Demo(learn::demo::DemoError),
    /// Learning.
    Learn(learn::LearnError),
    /// Library files.
    Library(model::library::LibraryError),
    /// A regeneration request.
    Regen(model::regen::RegenError),
    /// A scenario file.
    Scenario(scenario::ScenarioError),
    /// Planning.
    Plan(plan::PlanError),
    /// Importing recorded traffic.
    #[cfg(feature = "import")]
    Import(import::ImportError),
    /// A plan that cannot be written as a CommonRoad solution.
    Solution(output::commonroad::SolutionError),
    /// Writing an output file.
    Write {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Csv(e) => e.fmt(f),
            Error::Demo(e) => e.fmt(f),
            Error::Learn(e) => e.fmt(f),
            Error::Library(e) => e.fmt(f),
            Error::Regen(e) => write!(f, "regeneration request: {e}"),
            Error::Scenario(e) => e.fmt(f),
            Error::Plan(e) => e.fmt(f),
            #[cfg(feature = "import")]
            Error::Import(e) => e.fmt(f),
            Error::Solution(e) => e.fmt(f),
            Error::Write { path, source } => write!(f, "{path}: cannot write: {source}"),
        }
    }
}

impl std::error::Error for Error {
    /// The wrapped module error (for `Write`, the I/O error).
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(match self {
            Error::Csv(e) => e,
            Error::Demo(e) => e,
            Error::Learn(e) => e,
            Error::Library(e) => e,
            Error::Regen(e) => e,
            Error::Scenario(e) => e,
            Error::Plan(e) => e,
            #[cfg(feature = "import")]
            Error::Import(e) => e,
            Error::Solution(e) => e,
            Error::Write { source, .. } => source,
        })
    }
}

/// What kind of failure an error is: the command line's error kinds (docs/errors.md, the JSON
/// error's `kind`), each with its one exit status. The binary and the Python bindings
/// (`python/`: one exception class per kind) both classify errors here. (The contract's other
/// kinds are not errors of the library: `missed` is a returned plan's verdict,
/// [`plan::Plan::problems`]; `usage` is the binary's argument parser's.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The input is wrong: a malformed or missing file, a bad value, an unknown type (exit 2).
    Input,
    /// An output could not be written (exit 4).
    Output,
    /// No plan keeps the limits, proven; the message names the smallest feasible limit (exit 3).
    Infeasible,
    /// An obstacle blocks every plan the optimiser finds: "cannot avoid" (exit 3).
    Blocked,
    /// The optimiser's work budget or the caller's time limit ran out (exit 3).
    Budget,
    /// An iteration did not settle (exit 3).
    NoConvergence,
    /// The convex solver stopped (exit 3).
    Solver,
    /// `sequence = "auto"`: no candidate was planned at all (exit 3).
    NoCandidate,
}

impl ErrorKind {
    /// Every kind, in the order of docs/errors.md's table.
    pub const ALL: [ErrorKind; 8] = [
        ErrorKind::Input,
        ErrorKind::Infeasible,
        ErrorKind::Blocked,
        ErrorKind::Budget,
        ErrorKind::NoConvergence,
        ErrorKind::Solver,
        ErrorKind::NoCandidate,
        ErrorKind::Output,
    ];

    /// The JSON error's `kind`: `input`, `output`, `infeasible`, `blocked`, `budget`,
    /// `no_convergence`, `solver`, `no_candidate`.
    pub fn name(self) -> &'static str {
        match self {
            ErrorKind::Input => "input",
            ErrorKind::Output => "output",
            ErrorKind::Infeasible => "infeasible",
            ErrorKind::Blocked => "blocked",
            ErrorKind::Budget => "budget",
            ErrorKind::NoConvergence => "no_convergence",
            ErrorKind::Solver => "solver",
            ErrorKind::NoCandidate => "no_candidate",
        }
    }

    /// The command line's exit status: 2 wrong input, 3 no plan, 4 an output not written.
    pub fn status(self) -> i32 {
        match self {
            ErrorKind::Input => 2,
            ErrorKind::Output => 4,
            _ => 3,
        }
    }
}

impl Error {
    /// The kind of failure: wrong input, an output not written, or why no plan was found.
    pub fn kind(&self) -> ErrorKind {
        use plan::join::JoinError;
        use plan::optimise::OptimiseError as O;
        match self {
            Error::Write { .. }
            | Error::Library(model::library::LibraryError::Io {
                action: "write", ..
            }) => ErrorKind::Output,
            Error::Plan(plan::PlanError::Join(JoinError::NoConvergence { .. })) => {
                ErrorKind::NoConvergence
            }
            Error::Plan(plan::PlanError::Optimise(o)) => match o {
                O::Infeasible { .. } => ErrorKind::Infeasible,
                O::Collision { .. } => ErrorKind::Blocked,
                O::TimeLimit { .. } | O::Budget { .. } => ErrorKind::Budget,
                O::Join(JoinError::NoConvergence { .. }) => ErrorKind::NoConvergence,
                O::Solver { .. } => ErrorKind::Solver,
                // A request the optimiser cannot join at all is wrong input.
                O::Join(_) => ErrorKind::Input,
            },
            Error::Csv(_)
            | Error::Demo(_)
            | Error::Learn(_)
            | Error::Library(_)
            | Error::Regen(_)
            | Error::Scenario(_)
            | Error::Plan(_)
            | Error::Solution(_) => ErrorKind::Input,
            #[cfg(feature = "import")]
            Error::Import(_) => ErrorKind::Input,
        }
    }

    /// What the error document says beside its kind and message (docs/errors.md): `path` of
    /// an output; `limit`, `bound`, `smallest_feasible`, `binding_t`, `likely_causes` of an
    /// infeasible limit; `obstacle` and `t` of a blocking obstacle; `iterations` of an
    /// iteration that did not settle; `solver_status` of a stopped solver. Empty otherwise.
    pub fn details(&self) -> serde_json::Map<String, serde_json::Value> {
        use plan::join::JoinError;
        use plan::optimise::OptimiseError as O;
        use serde_json::json;
        let mut d = serde_json::Map::new();
        let mut put = |k: &str, v: serde_json::Value| {
            d.insert(k.to_string(), v);
        };
        match self {
            Error::Write { path, .. }
            | Error::Library(model::library::LibraryError::Io {
                path,
                action: "write",
                ..
            }) => put("path", json!(path)),
            Error::Plan(plan::PlanError::Join(JoinError::NoConvergence { iterations, .. }))
            | Error::Plan(plan::PlanError::Optimise(O::Join(JoinError::NoConvergence {
                iterations,
                ..
            }))) => put("iterations", json!(iterations)),
            Error::Plan(plan::PlanError::Optimise(o)) => match o {
                O::Infeasible {
                    limit,
                    bound,
                    smallest,
                    at,
                    likely_causes,
                } => {
                    put("limit", json!(limit));
                    put("bound", json!(bound));
                    put("smallest_feasible", json!(smallest));
                    put("binding_t", json!(at));
                    put(
                        "likely_causes",
                        json!(likely_causes
                            .iter()
                            .map(|w| w.to_string())
                            .collect::<Vec<_>>()),
                    );
                }
                O::Collision { obstacle, t, .. } => {
                    put("obstacle", json!(obstacle));
                    put("t", json!(t));
                }
                O::Solver { status } => put("solver_status", json!(status)),
                O::TimeLimit { .. } | O::Budget { .. } | O::Join(_) => {}
            },
            Error::Csv(_)
            | Error::Demo(_)
            | Error::Learn(_)
            | Error::Library(_)
            | Error::Regen(_)
            | Error::Scenario(_)
            | Error::Plan(_)
            | Error::Solution(_) => {}
            #[cfg(feature = "import")]
            Error::Import(_) => {}
        }
        d
    }
}

macro_rules! from_error {
    ($($t:ty => $v:ident),*) => {$(
        impl From<$t> for Error {
            fn from(e: $t) -> Self { Error::$v(e) }
        }
    )*};
}
from_error!(csv::CsvError => Csv, learn::demo::DemoError => Demo, learn::LearnError => Learn,
    model::library::LibraryError => Library, model::regen::RegenError => Regen,
    scenario::ScenarioError => Scenario, plan::PlanError => Plan,
    output::commonroad::SolutionError => Solution);
#[cfg(feature = "import")]
from_error!(import::ImportError => Import);
