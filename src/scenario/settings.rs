//! Settings a request carries for the planner's stages: the optimiser's weights, budgets and
//! solver (`[optimiser]`), and the joining's kernel-width variant (`[join] width`). They live
//! here, with the request, so that a scenario depends on nothing else of the crate; the stages
//! that read them re-export them ([`crate::plan::optimise`], [`crate::plan::join`]).

use serde::{Deserialize, Serialize};
use std::fmt;

/// Kernel widths of the joined sequence (SPEC.md §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KernelWidth {
    /// `pbar = p (T'/T_k)^2`: every primitive's kernels keep their width in seconds (SPEC).
    #[default]
    Squared,
    /// `pbar = p T'/T_k`, the paper's eq. 15 as printed.
    Paper,
}

/// Weights and settings of the program; the defaults and where they come from are in
/// `docs/scenario.md` (`[optimiser]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct OptimiseSettings {
    /// Weight of the squared target deviations, 1/m^2.
    pub target: f64,
    /// Weight of the Mahalanobis prior on `s` (distance from the demonstrations' mean).
    pub prior: f64,
    /// Weight of the squared distance of each goal point from its target, 1/m^2.
    pub goal: f64,
    /// Weight of the mean squared acceleration (comfort), s^4/m^2; 0 switches it off.
    pub comfort: f64,
    /// Regularisation of the demonstrations' covariance, `Cov + eps I`.
    pub cov_eps: f64,
    /// The planner aims at this fraction of every limit, so that re-linearisation and
    /// round-off stay inside it.
    pub margin: f64,
    /// `s` stays within the demonstrations' range widened by this fraction of it on each side.
    pub trust: f64,
    /// Most outer iterations (re-linearisations) of one optimisation: a work budget; when it
    /// runs out before a plan passes the checker the optimiser stops with
    /// [`crate::plan::optimise::OptimiseError::Budget`].
    pub max_outer: usize,
    /// Most convex solves (direct or clarabel) of one optimisation, over all its outer
    /// iterations: a work budget; when it runs out the optimiser stops with
    /// [`crate::plan::optimise::OptimiseError::Budget`].
    pub max_solves: usize,
    /// The outer loop stops when no angle moves by more than this, rad.
    pub angle_tol: f64,
    /// A wall-clock deadline for one optimisation, for real-time callers; off by default.
    /// When it is on, whether a request plans depends on the machine's speed and load (the
    /// work budgets `max_outer` and `max_solves` do not); when it is hit the optimiser stops
    /// with [`crate::plan::optimise::OptimiseError::TimeLimit`].
    pub time_limit: TimeLimit,
    /// How each program is solved: `auto` (an exact minimiser certified by the KKT conditions
    /// where one is found, clarabel otherwise) or `clarabel` (every program by clarabel, as
    /// SPEC.md §4 states it). Both solve the same program.
    pub solver: Solver,
}

/// A wall-clock deadline (`[optimiser] time_limit`): `"off"` (the default) or a time in
/// seconds. TOML: `time_limit = "off"` or `time_limit = 0.5`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum TimeLimit {
    /// No deadline: a plan is a function of its request alone.
    #[default]
    Off,
    /// The optimisation's wall-clock time, s, checked before every solve (and clarabel is
    /// given the time left).
    Seconds(f64),
}

impl TimeLimit {
    /// The deadline in seconds, infinite when off.
    pub fn seconds(self) -> f64 {
        match self {
            TimeLimit::Off => f64::INFINITY,
            TimeLimit::Seconds(s) => s,
        }
    }
}

impl fmt::Display for TimeLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TimeLimit::Off => f.write_str("\"off\""),
            TimeLimit::Seconds(s) => write!(f, "{s}"),
        }
    }
}

impl Serialize for TimeLimit {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            TimeLimit::Off => s.serialize_str("off"),
            TimeLimit::Seconds(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for TimeLimit {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = TimeLimit;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("\"off\" or a time in seconds (a number)")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<TimeLimit, E> {
                if v == "off" {
                    Ok(TimeLimit::Off)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<TimeLimit, E> {
                Ok(TimeLimit::Seconds(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<TimeLimit, E> {
                Ok(TimeLimit::Seconds(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<TimeLimit, E> {
                Ok(TimeLimit::Seconds(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// How the optimiser solves each convex program (`[optimiser] solver`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Solver {
    /// The objective's unconstrained minimiser, then an active-set solve, each accepted only
    /// when the KKT conditions hold; clarabel for the rest and for every infeasibility verdict.
    #[default]
    Auto,
    /// clarabel for every program.
    Clarabel,
}

impl Default for OptimiseSettings {
    fn default() -> Self {
        OptimiseSettings {
            target: 1.0,
            prior: 0.01,
            goal: 0.01,
            comfort: 0.0,
            cov_eps: 1e-4,
            margin: 0.98,
            trust: 0.5,
            max_outer: 20,
            max_solves: 400,
            angle_tol: 1e-6,
            time_limit: TimeLimit::Off,
            solver: Solver::Auto,
        }
    }
}

impl OptimiseSettings {
    /// Checks every setting; `Err` is the key (`target`, `prior`, ...) and what is expected.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        for (key, v, ok, want) in [
            ("target", self.target, pos(self.target), "a positive weight"),
            ("prior", self.prior, nonneg(self.prior), "a weight >= 0"),
            ("goal", self.goal, nonneg(self.goal), "a weight >= 0"),
            (
                "comfort",
                self.comfort,
                nonneg(self.comfort),
                "a weight >= 0",
            ),
            (
                "cov_eps",
                self.cov_eps,
                pos(self.cov_eps),
                "a positive regularisation",
            ),
            (
                "margin",
                self.margin,
                self.margin > 0.0 && self.margin <= 1.0,
                "a fraction in (0, 1]",
            ),
            ("trust", self.trust, nonneg(self.trust), "a fraction >= 0"),
            (
                "angle_tol",
                self.angle_tol,
                pos(self.angle_tol),
                "a positive angle in rad",
            ),
        ] {
            if !ok {
                return Err((key, format!("{v}: expected {want}")));
            }
        }
        if let TimeLimit::Seconds(v) = self.time_limit {
            if !(pos(v) && v <= 3600.0) {
                return Err((
                    "time_limit",
                    format!("{v}: expected \"off\" or a time in (0, 3600] s"),
                ));
            }
        }
        if !(1..=1000).contains(&self.max_outer) {
            return Err((
                "max_outer",
                format!("{}: expected 1 to 1000 outer iterations", self.max_outer),
            ));
        }
        if !(1..=100_000).contains(&self.max_solves) {
            return Err((
                "max_solves",
                format!("{}: expected 1 to 100000 solves", self.max_solves),
            ));
        }
        Ok(())
    }
}
