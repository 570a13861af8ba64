//! Scenario files (TOML): start state, the sequence of primitives with durations and targets,
//! vehicle, limits, planner settings and obstacles. Every struct rejects unknown keys; a wrong
//! type, an unknown key or a bad value is an error naming the key, its line and what is
//! expected. The same types are built in code by library users; [`Scenario::validate`] checks
//! them either way. `docs/scenario.md` is the annotated reference.

pub mod goal;
pub mod settings;

pub use goal::{GoalState, Region};
use serde::{Deserialize, Serialize};
pub use settings::{KernelWidth, OptimiseSettings, Solver, TimeLimit};
use std::fmt;
use std::path::{Path, PathBuf};

/// The longest primitive duration a scenario accepts, s.
pub const MAX_DURATION: f64 = 120.0;

/// The largest coordinate a scenario accepts, m (1000 km from the origin: beyond it a
/// position is a unit or frame mistake, and squares of distances lose all precision).
pub const MAX_COORDINATE: f64 = 1e6;

/// The largest vehicle length, width or margin a scenario accepts, m.
pub const MAX_VEHICLE: f64 = 50.0;

/// The largest fine-tuning parameter a scenario accepts (the shipped demonstrations' lie
/// within ±1).
pub const MAX_S: f64 = 1e3;

/// The highest start speed a scenario accepts, m/s (360 km/h).
pub const MAX_SPEED: f64 = 100.0;

/// The shortest output interval a scenario accepts, s (with [`MAX_DURATION`] it bounds a
/// plan's samples).
pub const MIN_DT: f64 = 0.001;

/// A duration rounded to the output interval: `h floor(T / h + 1/2)` (SPEC.md §3).
pub fn round_duration(t: f64, h: f64) -> f64 {
    h * (t / h + 0.5).floor()
}

fn default_dt() -> f64 {
    0.1
}

fn is_default_optimiser(o: &OptimiseSettings) -> bool {
    *o == OptimiseSettings::default()
}

/// A planning scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Scenario {
    /// The primitive library directory, relative to the scenario file (default: the
    /// `--library` of the command, `library/`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub library: Option<String>,
    /// Output interval, s (default 0.1).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// How the targets were made; `table2` marks a scenario of the paper's Table 2 protocol.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<Protocol>,
    /// The vehicle's start state.
    pub start: StartState,
    /// The primitives, in order; in the file `sequence = "auto"` (here: empty) leaves the
    /// choice to the planner among the candidates of [`Scenario::select`].
    #[serde(
        deserialize_with = "sequence_or_auto::deserialize",
        serialize_with = "sequence_or_auto::serialize"
    )]
    pub sequence: Vec<SequenceEntry>,
    /// The vehicle.
    #[serde(default)]
    pub vehicle: Vehicle,
    /// Limits the plan must keep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<Limits>,
    /// Planner settings.
    #[serde(default)]
    pub planner: PlannerSettings,
    /// Weights and settings of the optimiser.
    #[serde(default, skip_serializing_if = "is_default_optimiser")]
    pub optimiser: OptimiseSettings,
    /// Obstacles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<Obstacle>,
    /// Where an imported scenario came from (NGSIM replay, CommonRoad file) and the recorded
    /// trajectory to compare a plan with; planning ignores it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
    /// The goal and candidate sequences of `sequence = "auto"` (SPEC: selection;
    /// [`crate::plan::planner::Planner::select`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub select: Option<Select>,
    /// The goal region (`[[goal]]`, alternatives of which a plan must meet one; [`goal`]):
    /// when given, the plan's verdict is the goal's and the targets are intermediate guidance.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub goal: Vec<GoalState>,
}

/// The data source of an imported scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum SourceKind {
    /// An NGSIM replay: the ego vehicle is a recorded human driver.
    Ngsim,
    /// A CommonRoad scenario file and its planning problem.
    Commonroad,
}

/// Where an imported scenario came from (`[source]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Source {
    /// The data source.
    pub kind: SourceKind,
    /// The scenario (CommonRoad benchmark id).
    pub name: String,
    /// NGSIM: the replayed segment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment: Option<String>,
    /// NGSIM: the ego vehicle's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ego: Option<u64>,
    /// NGSIM: the recorded time of the plan's `t = 0`, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_start: Option<f64>,
    /// CommonRoad: the planning problem's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning_problem: Option<u64>,
    /// CommonRoad: the file's time step size, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<f64>,
    /// CommonRoad: the planning problem's initial time step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_time_step: Option<i64>,
    /// CommonRoad: the file's format version (`2018b`, `2020a`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// NGSIM: the segment's peak longitudinal and lateral accelerations as the data's index
    /// gives them (1 s moving averages), m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub human_peak_lon_lat: Option<[f64; 2]>,
    /// Elements of the source that the import did not carry over, by name and count.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unsupported: Vec<String>,
    /// The recorded trajectory `[t, x, y, heading]` (NGSIM: the human's), scenario frame, `t`
    /// from the plan's start.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reference: Vec<[f64; 4]>,
}

/// The most candidate sequences one selection plans (the product of the duration choices over
/// all `[[select.candidates]]`).
pub const MAX_CANDIDATES: usize = 10_000;

/// What `sequence = "auto"` chooses among: a goal (a lateral offset reached at a distance) and
/// candidate sequences, each with a set of durations per entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Select {
    /// Lateral offset to reach, left of the start heading positive, m.
    pub offset: f64,
    /// Distance along the start heading of the last target, m (default: the start speed times
    /// the candidate's total duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// The candidate sequences.
    pub candidates: Vec<Candidate>,
}

impl Select {
    /// A goal `offset` m to the left of the start heading (right: negative) and the candidates;
    /// the distance at its default (the start speed times each candidate's total duration).
    pub fn new(offset: f64, candidates: Vec<Candidate>) -> Self {
        Select {
            offset,
            distance: None,
            candidates,
        }
    }

    /// With the distance along the start heading of the last target, m.
    pub fn with_distance(mut self, distance: f64) -> Self {
        self.distance = Some(distance);
        self
    }
}

/// One candidate sequence: primitive types and, per entry, the durations to try (every
/// combination is one candidate), and optionally the entries' own targets (else they come from
/// the selection's goal: [`Select::offset`] at [`Select::distance`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Candidate {
    /// Primitive type ids, in order.
    pub primitives: Vec<String>,
    /// Durations to try for each entry, s.
    pub durations: Vec<Vec<f64>>,
    /// Each entry's target, scenario frame, m (the same for every combination of durations);
    /// given, the selection's offset and distance do not apply to this candidate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets: Option<Vec<[f64; 2]>>,
    /// The stage of the search it belongs to (default 0): the candidates of a stage are planned
    /// only when no candidate of an earlier stage is accepted.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stage: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

impl Candidate {
    /// A candidate: primitive type ids and, per entry, the durations to try, s.
    pub fn new(primitives: Vec<String>, durations: Vec<Vec<f64>>) -> Self {
        Candidate {
            primitives,
            durations,
            targets: None,
            stage: 0,
        }
    }

    /// In stage `stage` of the search (planned only when no earlier stage has an accepted
    /// candidate).
    pub fn in_stage(mut self, stage: u32) -> Self {
        self.stage = stage;
        self
    }

    /// With each entry's own target, scenario frame, m.
    pub fn with_targets(mut self, targets: Vec<[f64; 2]>) -> Self {
        self.targets = Some(targets);
        self
    }

    /// The number of duration combinations.
    pub fn count(&self) -> usize {
        self.durations
            .iter()
            .fold(1usize, |n, d| n.saturating_mul(d.len()))
    }
}

/// `sequence` as an array of tables or the string `"auto"` (an empty list in code).
mod sequence_or_auto {
    use super::SequenceEntry;
    use serde::de::{self, SeqAccess, Visitor};
    use serde::{Deserializer, Serializer};
    use std::fmt;

    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = Vec<SequenceEntry>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "[[sequence]] entries or \"auto\"")
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
            if v == "auto" {
                Ok(vec![])
            } else {
                Err(E::custom(format!(
                    "sequence = {v:?}: expected [[sequence]] entries or \"auto\""
                )))
            }
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
            let mut out = vec![];
            while let Some(e) = a.next_element::<SequenceEntry>()? {
                out.push(e);
            }
            Ok(out)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<SequenceEntry>, D::Error> {
        d.deserialize_any(V)
    }

    pub fn serialize<S: Serializer>(v: &[SequenceEntry], s: S) -> Result<S::Ok, S::Error> {
        if v.is_empty() {
            s.serialize_str("auto")
        } else {
            s.collect_seq(v)
        }
    }
}

/// How a scenario's targets were made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Protocol {
    /// The paper's Table 2 protocol (SPEC.md §3): mean durations, the first type's mean
    /// speed, targets at the ends of the simple chain of mean goals and mean `s`.
    Table2,
}

/// The start state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct StartState {
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from +x (the direction of travel).
    pub heading: f64,
    /// Speed along the heading, m/s.
    pub speed: f64,
}

impl StartState {
    /// A start at `position` `[x, y]` (m) with `heading` (rad, counter-clockwise from +x) and
    /// `speed` (m/s) along it.
    pub fn new(position: [f64; 2], heading: f64, speed: f64) -> Self {
        StartState {
            x: position[0],
            y: position[1],
            heading,
            speed,
        }
    }

    /// The position `[x, y]`, m.
    pub fn position(&self) -> [f64; 2] {
        [self.x, self.y]
    }

    /// The start velocity, `speed (cos, sin)(heading)`, m/s: what planning, the checker and
    /// the pictures start from.
    pub fn velocity(&self) -> [f64; 2] {
        [
            self.speed * self.heading.cos(),
            self.speed * self.heading.sin(),
        ]
    }
}

/// Fine-tuning parameters of one primitive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeParams {
    /// x axis (J values).
    pub x: Vec<f64>,
    /// y axis (J values).
    pub y: Vec<f64>,
}

/// One primitive of the sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct SequenceEntry {
    /// Primitive type id.
    pub primitive: String,
    /// Duration, s (rounded to the output interval).
    pub duration: f64,
    /// Target point (its goal), scenario frame, m.
    pub target: [f64; 2],
    /// Fine-tuning parameters (default: the type's mean).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s: Option<ShapeParams>,
}

impl ShapeParams {
    /// The parameters of the x and y axes (J values each).
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Self {
        ShapeParams { x, y }
    }
}

impl SequenceEntry {
    /// An entry: the primitive type `primitive` for `duration` s (rounded to the output
    /// interval) to `target` (scenario frame, m), with the type's mean fine-tuning parameters.
    pub fn new(primitive: impl Into<String>, duration: f64, target: [f64; 2]) -> Self {
        SequenceEntry {
            primitive: primitive.into(),
            duration,
            target,
            s: None,
        }
    }

    /// With these fine-tuning parameters instead of the type's mean.
    pub fn with_s(mut self, s: ShapeParams) -> Self {
        self.s = Some(s);
        self
    }
}

/// The vehicle's footprint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Vehicle {
    /// Length, m.
    pub length: f64,
    /// Width, m.
    pub width: f64,
    /// Safety margin around the footprint, m.
    #[serde(default)]
    pub margin: f64,
    /// The vehicle's own acceleration limit (|a|), m/s^2: `[limits] accel` is the comfort limit
    /// a plan aims at; when no plan keeps it (infeasible, or an obstacle that only a harder
    /// manoeuvre avoids), the request is planned within this one instead and the plan says so
    /// ([`crate::plan::Plan::beyond_comfort`]). None: `[limits]` is all there is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_accel: Option<f64>,
}

impl Default for Vehicle {
    /// A mid-size car: 4.5 m x 1.8 m, no margin.
    fn default() -> Self {
        Vehicle {
            length: 4.5,
            width: 1.8,
            margin: 0.0,
            max_accel: None,
        }
    }
}

impl Vehicle {
    /// A footprint of `length` x `width`, m, without a safety margin.
    pub fn new(length: f64, width: f64) -> Self {
        Vehicle {
            length,
            width,
            margin: 0.0,
            max_accel: None,
        }
    }

    /// With a safety margin around the footprint, m.
    pub fn with_margin(mut self, margin: f64) -> Self {
        self.margin = margin;
        self
    }

    /// With the vehicle's own acceleration limit, m/s^2 ([`Vehicle::max_accel`]).
    pub fn with_max_accel(mut self, max_accel: f64) -> Self {
        self.max_accel = Some(max_accel);
        self
    }
}

/// Limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct Limits {
    /// Euclidean acceleration limit, m/s^2.
    pub accel: f64,
    /// Longitudinal acceleration limit, m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon: Option<f64>,
    /// Lateral acceleration limit, m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat: Option<f64>,
    /// Jerk limit, m/s^3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jerk: Option<f64>,
    /// Whether the Euclidean acceleration limit `accel` holds between the output samples too:
    /// judged on the trajectory re-sampled every [`crate::plan::check::FINE_DT`] as well as at
    /// the output interval, and kept by the optimiser there (default true; false judges the
    /// output samples only, as the paper's Table 2 does). `lon`, `lat` and `jerk` are judged
    /// on the output samples.
    #[serde(default = "yes", skip_serializing_if = "is_yes")]
    pub between_samples: bool,
    /// Whether the plan must keep moving forwards (default false): the checker judges every
    /// output step's displacement against the direction of travel (the start velocity's, or
    /// the start heading's below [`crate::plan::check::MOVING`], then the last step's at
    /// `MOVING` or more that turns less than a right angle from it), a step backwards faster than
    /// [`crate::plan::check::BACKWARDS_TOL`] a violation; the optimiser keeps the velocity of
    /// every slow sample within a wedge about that direction, so that a plan brought to a stop
    /// stands instead of backing up or turning on the spot.
    #[serde(default, skip_serializing_if = "is_no")]
    pub forward: bool,
}

fn is_no(v: &bool) -> bool {
    !*v
}

fn yes() -> bool {
    true
}

fn is_yes(v: &bool) -> bool {
    *v
}

impl Limits {
    /// A Euclidean acceleration limit, m/s^2, and no other limit; judged between the samples
    /// too.
    pub fn accel(accel: f64) -> Self {
        Limits {
            accel,
            lon: None,
            lat: None,
            jerk: None,
            between_samples: true,
            forward: false,
        }
    }

    /// The plan must keep moving forwards ([`Limits::forward`]).
    pub fn forwards_only(mut self) -> Self {
        self.forward = true;
        self
    }

    /// Judged at the output samples only ([`Limits::between_samples`] false).
    pub fn at_samples_only(mut self) -> Self {
        self.between_samples = false;
        self
    }

    /// With a longitudinal acceleration limit, m/s^2.
    pub fn with_lon(mut self, lon: f64) -> Self {
        self.lon = Some(lon);
        self
    }

    /// With a lateral acceleration limit, m/s^2.
    pub fn with_lat(mut self, lat: f64) -> Self {
        self.lat = Some(lat);
        self
    }

    /// With a jerk limit, m/s^3.
    pub fn with_jerk(mut self, jerk: f64) -> Self {
        self.jerk = Some(jerk);
        self
    }
}

/// The default of [`PlannerSettings::target_tolerance`], m.
pub const DEFAULT_TARGET_TOLERANCE: f64 = 1.0;

fn default_target_tolerance() -> f64 {
    DEFAULT_TARGET_TOLERANCE
}

fn is_default_target_tolerance(v: &f64) -> bool {
    *v == DEFAULT_TARGET_TOLERANCE
}

/// Planner settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct PlannerSettings {
    /// Kernel-width variant of the joined sequence: `squared` (SPEC) or `paper` (eq. 15).
    #[serde(default)]
    pub kernel_width: KernelWidth,
    /// Gate delay of the joined gate, samples (default: the last primitive's `m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate_delay: Option<f64>,
    /// How far the plan's end point may be from the final target, m (default 1): a plan that
    /// misses it by more is not a success ([`crate::plan::Plan::missed_targets`]).
    #[serde(
        default = "default_target_tolerance",
        skip_serializing_if = "is_default_target_tolerance"
    )]
    pub target_tolerance: f64,
}

impl Default for PlannerSettings {
    /// The squared kernel width, the last primitive's gate delay, a 1 m target tolerance.
    fn default() -> Self {
        PlannerSettings {
            kernel_width: KernelWidth::default(),
            gate_delay: None,
            target_tolerance: DEFAULT_TARGET_TOLERANCE,
        }
    }
}

/// Which side of a road boundary is free, seen along the polyline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The left.
    Left,
    /// The right.
    Right,
}

/// An obstacle: a shape, static or moving along a pose trajectory `[t, x, y, heading]` (then
/// the shape is given in its own frame). A moving obstacle exists only between its first and
/// last pose unless `hold` keeps it at its end poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum Obstacle {
    /// An oriented box.
    Box {
        /// Name.
        id: String,
        /// Centre, m.
        center: [f64; 2],
        /// `[length, width]`, m.
        size: [f64; 2],
        /// Heading, rad.
        #[serde(default)]
        heading: f64,
        /// Pose trajectory.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        trajectory: Vec<[f64; 4]>,
        /// Keep at the end poses before and after the trajectory.
        #[serde(default)]
        hold: bool,
    },
    /// A convex polygon (counter-clockwise or clockwise).
    Polygon {
        /// Name.
        id: String,
        /// Vertices, m.
        points: Vec<[f64; 2]>,
        /// Pose trajectory.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        trajectory: Vec<[f64; 4]>,
        /// Keep at the end poses.
        #[serde(default)]
        hold: bool,
    },
    /// A circle.
    Circle {
        /// Name.
        id: String,
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Pose trajectory.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        trajectory: Vec<[f64; 4]>,
        /// Keep at the end poses.
        #[serde(default)]
        hold: bool,
    },
    /// A road boundary.
    Polyline {
        /// Name.
        id: String,
        /// Points, m.
        points: Vec<[f64; 2]>,
        /// The free side.
        free_side: Side,
        /// How far the non-free side reaches from the line, m (default: without bound): a
        /// footprint whose centre is on that side within this distance collides.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        depth: Option<f64>,
        /// A boundary from map data (`primo import ngsim` writes it on the road's boundaries;
        /// CommonRoad imports do not, their checker judges the road boundary strictly): a
        /// footprint may graze it by at most
        /// [`crate::plan::collision::MAP_GRAZE`] (a start pose that already overlaps it may
        /// leave it but not enter deeper), where a vehicle or another obstacle may not be
        /// touched at all; the strict judgement is reported beside.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        map: bool,
        /// Pose trajectory.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        trajectory: Vec<[f64; 4]>,
        /// Keep at the end poses.
        #[serde(default)]
        hold: bool,
    },
}

impl Obstacle {
    /// A static oriented box: `center` (m), `size` `[length, width]` (m), `heading` (rad).
    pub fn oriented_box(
        id: impl Into<String>,
        center: [f64; 2],
        size: [f64; 2],
        heading: f64,
    ) -> Self {
        Obstacle::Box {
            id: id.into(),
            center,
            size,
            heading,
            trajectory: vec![],
            hold: false,
        }
    }

    /// A static convex polygon with these vertices (m, either orientation).
    pub fn polygon(id: impl Into<String>, points: Vec<[f64; 2]>) -> Self {
        Obstacle::Polygon {
            id: id.into(),
            points,
            trajectory: vec![],
            hold: false,
        }
    }

    /// A static circle: `center` and `radius`, m.
    pub fn circle(id: impl Into<String>, center: [f64; 2], radius: f64) -> Self {
        Obstacle::Circle {
            id: id.into(),
            center,
            radius,
            trajectory: vec![],
            hold: false,
        }
    }

    /// A road boundary through `points` (m), free on `free_side`; its other side reaches
    /// `depth` m from the line (`None`: without bound).
    pub fn polyline(
        id: impl Into<String>,
        points: Vec<[f64; 2]>,
        free_side: Side,
        depth: Option<f64>,
    ) -> Self {
        Obstacle::Polyline {
            id: id.into(),
            points,
            free_side,
            depth,
            map: false,
            trajectory: vec![],
            hold: false,
        }
    }

    /// A road boundary from map data ([`Obstacle::Polyline`]'s `map`; other obstacles as they
    /// are).
    pub fn from_map(mut self) -> Self {
        if let Obstacle::Polyline { map, .. } = &mut self {
            *map = true;
        }
        self
    }

    /// Moving along the pose trajectory `[t, x, y, heading]` (the shape then in its own frame).
    pub fn with_trajectory(mut self, trajectory: Vec<[f64; 4]>) -> Self {
        *self.trajectory_mut() = trajectory;
        self
    }

    /// Kept (or not) at its end poses before and after its trajectory.
    pub fn with_hold(mut self, hold: bool) -> Self {
        match &mut self {
            Obstacle::Box { hold: h, .. }
            | Obstacle::Polygon { hold: h, .. }
            | Obstacle::Circle { hold: h, .. }
            | Obstacle::Polyline { hold: h, .. } => *h = hold,
        }
        self
    }

    /// The obstacle's name.
    pub fn id(&self) -> &str {
        match self {
            Obstacle::Box { id, .. }
            | Obstacle::Polygon { id, .. }
            | Obstacle::Circle { id, .. }
            | Obstacle::Polyline { id, .. } => id,
        }
    }

    /// Whether it is kept at its end poses before and after its trajectory.
    pub fn hold(&self) -> bool {
        match self {
            Obstacle::Box { hold, .. }
            | Obstacle::Polygon { hold, .. }
            | Obstacle::Circle { hold, .. }
            | Obstacle::Polyline { hold, .. } => *hold,
        }
    }

    /// The corners of a box (counter-clockwise, in the frame its `center` is given in); `None`
    /// for the other shapes.
    pub fn box_corners(&self) -> Option<[[f64; 2]; 4]> {
        let Obstacle::Box {
            center,
            size,
            heading,
            ..
        } = self
        else {
            return None;
        };
        let (c, s) = (heading.cos(), heading.sin());
        let (hl, hw) = (size[0] / 2.0, size[1] / 2.0);
        Some(
            [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
                .map(|(x, y)| [center[0] + c * x - s * y, center[1] + s * x + c * y]),
        )
    }

    /// Its pose trajectory (empty when static).
    pub fn trajectory(&self) -> &[[f64; 4]] {
        match self {
            Obstacle::Box { trajectory, .. }
            | Obstacle::Polygon { trajectory, .. }
            | Obstacle::Circle { trajectory, .. }
            | Obstacle::Polyline { trajectory, .. } => trajectory,
        }
    }

    /// Its pose trajectory, to set or change.
    pub fn trajectory_mut(&mut self) -> &mut Vec<[f64; 4]> {
        match self {
            Obstacle::Box { trajectory, .. }
            | Obstacle::Polygon { trajectory, .. }
            | Obstacle::Circle { trajectory, .. }
            | Obstacle::Polyline { trajectory, .. } => trajectory,
        }
    }
}

/// One step of a key path: a table key or an array index.
#[derive(Clone, Debug, PartialEq)]
pub enum Key {
    /// A table key.
    Name(&'static str),
    /// An array index (0-based).
    Index(usize),
}

/// A key path such as `sequence[1].duration`.
pub fn key_path(path: &[Key]) -> String {
    let mut s = String::new();
    for k in path {
        match k {
            Key::Name(n) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(n);
            }
            Key::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// A bad value: its key path and what is expected.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Invalid {
    /// Where.
    pub path: Vec<Key>,
    /// What is wrong and what is expected.
    pub problem: String,
}

impl fmt::Display for Invalid {
    /// `key.path: problem`, e.g. `sequence[1].duration: 0 s: ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", key_path(&self.path), self.problem)
    }
}

impl std::error::Error for Invalid {}

impl Invalid {
    /// A bad value at `path` and what is wrong with it.
    pub fn new(path: Vec<Key>, problem: impl Into<String>) -> Self {
        Invalid {
            path,
            problem: problem.into(),
        }
    }
}

/// An error reading a scenario.
#[derive(Debug)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file cannot be read.
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Malformed TOML, an unknown key or a wrong type.
    Parse {
        /// The file.
        file: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A value is unusable.
    Invalid {
        /// The file (or `<scenario>` for one built in code).
        file: String,
        /// 1-based line, when known.
        line: Option<usize>,
        /// The key path.
        key: String,
        /// What is wrong and what is expected.
        problem: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = |file: &str, line: &Option<usize>| match line {
            Some(l) => format!("{file}:{l}"),
            None => file.to_string(),
        };
        match self {
            ScenarioError::Io { file, source } => write!(f, "{file}: cannot read: {source}"),
            ScenarioError::Parse {
                file,
                line,
                message,
            } => write!(f, "{}: {message}", at(file, line)),
            ScenarioError::Invalid {
                file,
                line,
                key,
                problem,
            } => write!(f, "{}: {key}: {problem}", at(file, line)),
        }
    }
}

impl std::error::Error for ScenarioError {
    /// The I/O error of `Io`; the others wrap none.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenarioError::Io { source, .. } => Some(source),
            ScenarioError::Parse { .. } | ScenarioError::Invalid { .. } => None,
        }
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of a key path in TOML text, when the path exists there.
fn line_of_path(text: &str, path: &[Key]) -> Option<usize> {
    let root = toml::de::DeTable::parse(text).ok()?;
    let Some(Key::Name(first)) = path.first() else {
        return None;
    };
    let mut cur = root.get_ref().get(*first)?;
    for k in &path[1..] {
        cur = match k {
            Key::Name(n) => cur.get_ref().get(*n)?,
            Key::Index(i) => cur.get_ref().get(*i)?,
        };
    }
    Some(line_of(text, cur.span().start))
}

fn finite(path: Vec<Key>, v: f64, what: &str) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Invalid {
            path,
            problem: format!("{v} is not a finite number; expected {what}"),
        })
    }
}

fn coordinate(path: Vec<Key>, v: f64) -> Result<(), Invalid> {
    finite(path.clone(), v, "metres")?;
    if v.abs() > MAX_COORDINATE {
        return Err(Invalid {
            path,
            problem: format!("{v} m: expected a coordinate within ±{MAX_COORDINATE} m"),
        });
    }
    Ok(())
}

fn positive(path: Vec<Key>, v: f64, what: &str) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Invalid {
            path,
            problem: format!("{v}: expected {what} (a positive number)"),
        })
    }
}

use Key::{Index as I, Name as N};

impl Scenario {
    /// A scenario built in code: `start` and `sequence`, everything else at its documented
    /// default (the command's library, `dt` 0.1 s, the default vehicle, no limits, the squared
    /// kernel width, the optimiser's defaults, no obstacles). Check it with
    /// [`Scenario::validate`] (planning does).
    pub fn new(start: StartState, sequence: Vec<SequenceEntry>) -> Self {
        Scenario {
            library: None,
            dt: default_dt(),
            protocol: None,
            start,
            sequence,
            vehicle: Vehicle::default(),
            limits: None,
            planner: PlannerSettings::default(),
            optimiser: Default::default(),
            obstacles: vec![],
            source: None,
            select: None,
            goal: vec![],
        }
    }

    /// Checks every value; the error names the key path and what is expected.
    pub fn validate(&self) -> Result<(), Invalid> {
        positive(vec![N("dt")], self.dt, "the output interval in seconds")?;
        if !(MIN_DT..=1.0).contains(&self.dt) {
            return Err(Invalid {
                path: vec![N("dt")],
                problem: format!(
                    "{} s: expected an output interval between {MIN_DT} s and 1 s",
                    self.dt
                ),
            });
        }
        let s = &self.start;
        coordinate(vec![N("start"), N("x")], s.x)?;
        coordinate(vec![N("start"), N("y")], s.y)?;
        finite(vec![N("start"), N("heading")], s.heading, "radians")?;
        finite(vec![N("start"), N("speed")], s.speed, "m/s")?;
        if !(0.0..=MAX_SPEED).contains(&s.speed) {
            return Err(Invalid {
                path: vec![N("start"), N("speed")],
                problem: format!("{}: expected a speed in [0, {MAX_SPEED}] m/s", s.speed),
            });
        }
        match (&self.select, self.sequence.is_empty()) {
            (None, true) => {
                return Err(Invalid {
                    path: vec![N("sequence")],
                    problem: "expected at least one [[sequence]] entry (or sequence = \"auto\" with a [select] table)".into(),
                })
            }
            (Some(_), false) => {
                return Err(Invalid {
                    path: vec![N("select")],
                    problem: "a [select] table needs sequence = \"auto\" (the planner chooses the sequence)".into(),
                })
            }
            (Some(sel), true) => self.validate_select(sel)?,
            (None, false) => {}
        }
        for (i, e) in self.sequence.iter().enumerate() {
            let p = |k| vec![N("sequence"), I(i), N(k)];
            if e.primitive.is_empty() {
                return Err(Invalid {
                    path: p("primitive"),
                    problem: "expected a primitive type id".into(),
                });
            }
            positive(p("duration"), e.duration, "a duration in seconds")?;
            if e.duration > MAX_DURATION {
                return Err(Invalid {
                    path: p("duration"),
                    problem: format!("{} s: expected at most {MAX_DURATION} s", e.duration),
                });
            }
            if (e.duration / self.dt + 0.5).floor() < 1.0 {
                return Err(Invalid {
                    path: p("duration"),
                    problem: format!(
                        "{} s rounds to 0 at the output interval {} s; expected at least one interval",
                        e.duration, self.dt
                    ),
                });
            }
            for (axis, v) in e.target.iter().enumerate() {
                coordinate(vec![N("sequence"), I(i), N("target"), I(axis)], *v)?;
            }
            let prev = if i == 0 {
                [s.x, s.y]
            } else {
                self.sequence[i - 1].target
            };
            if (e.target[0] - prev[0]).hypot(e.target[1] - prev[1]) < 1e-6 {
                return Err(Invalid {
                    path: p("target"),
                    problem: "the target coincides with where the primitive starts (a zero-length segment)".into(),
                });
            }
            if let Some(sp) = &e.s {
                for (k, vals) in [("x", &sp.x), ("y", &sp.y)] {
                    for (j, v) in vals.iter().enumerate() {
                        let path = vec![N("sequence"), I(i), N("s"), N(k), I(j)];
                        finite(path.clone(), *v, "a fine-tuning parameter")?;
                        if v.abs() > MAX_S {
                            return Err(Invalid {
                                path,
                                problem: format!(
                                    "{v}: expected a fine-tuning parameter within ±{MAX_S} (the demonstrations' lie within ±1)"
                                ),
                            });
                        }
                    }
                }
            }
        }
        let v = &self.vehicle;
        for (k, x, lo) in [
            ("length", v.length, false),
            ("width", v.width, false),
            ("margin", v.margin, true),
        ] {
            let ok = x.is_finite() && x <= MAX_VEHICLE && (x > 0.0 || (lo && x == 0.0));
            if !ok {
                return Err(Invalid {
                    path: vec![N("vehicle"), N(k)],
                    problem: format!(
                        "{x}: expected {} m and at most {MAX_VEHICLE} m",
                        if lo { ">= 0" } else { "> 0" }
                    ),
                });
            }
        }
        if let Some(m) = v.max_accel {
            positive(vec![N("vehicle"), N("max_accel")], m, "m/s^2")?;
            if let Some(l) = self.limits.as_ref().filter(|l| m < l.accel) {
                return Err(Invalid {
                    path: vec![N("vehicle"), N("max_accel")],
                    problem: format!(
                        "{m} m/s^2 is below [limits] accel = {}: the vehicle's own limit cannot be lower than the comfort limit a plan aims at",
                        l.accel
                    ),
                });
            }
        }
        if let Some(l) = &self.limits {
            positive(vec![N("limits"), N("accel")], l.accel, "m/s^2")?;
            for (k, v) in [("lon", l.lon), ("lat", l.lat), ("jerk", l.jerk)] {
                if let Some(v) = v {
                    positive(vec![N("limits"), N(k)], v, "a limit")?;
                }
            }
        }
        if let Some(m) = self.planner.gate_delay {
            if !(m.is_finite() && (0.0..=50.0).contains(&m)) {
                return Err(Invalid {
                    path: vec![N("planner"), N("gate_delay")],
                    problem: format!("{m}: expected a gate delay in [0, 50] samples"),
                });
            }
        }
        positive(
            vec![N("planner"), N("target_tolerance")],
            self.planner.target_tolerance,
            "a distance in metres",
        )?;
        self.optimiser
            .validate()
            .map_err(|(key, problem)| Invalid {
                path: vec![N("optimiser"), N(key)],
                problem,
            })?;
        for (i, o) in self.obstacles.iter().enumerate() {
            validate_obstacle(i, o)?;
        }
        for (i, g) in self.goal.iter().enumerate() {
            g.validate(i)?;
        }
        if let Some(src) = &self.source {
            validate_trajectory(
                &|| vec![N("source"), N("reference")],
                &src.reference,
                "the recorded trajectory",
            )?;
        }
        Ok(())
    }

    fn validate_select(&self, sel: &Select) -> Result<(), Invalid> {
        finite(vec![N("select"), N("offset")], sel.offset, "metres")?;
        if let Some(d) = sel.distance {
            positive(vec![N("select"), N("distance")], d, "metres")?;
        } else if self.start.speed <= 0.0 && sel.candidates.iter().any(|c| c.targets.is_none()) {
            return Err(Invalid {
                path: vec![N("select"), N("distance")],
                problem: "the start speed is 0: give the distance of the last target".into(),
            });
        }
        if self.limits.is_none() {
            return Err(Invalid {
                path: vec![N("limits")],
                problem: "selection keeps only compliant plans: add a [limits] table".into(),
            });
        }
        if sel.candidates.is_empty() {
            return Err(Invalid {
                path: vec![N("select"), N("candidates")],
                problem: "expected at least one [[select.candidates]] entry".into(),
            });
        }
        let mut total = 0usize;
        for (i, c) in sel.candidates.iter().enumerate() {
            let p = |k| vec![N("select"), N("candidates"), I(i), N(k)];
            if c.primitives.is_empty() || c.primitives.iter().any(|t| t.is_empty()) {
                return Err(Invalid {
                    path: p("primitives"),
                    problem: "expected a list of primitive type ids".into(),
                });
            }
            if c.durations.len() != c.primitives.len() {
                return Err(Invalid {
                    path: p("durations"),
                    problem: format!(
                        "{} lists for {} primitives: expected one list of durations per primitive",
                        c.durations.len(),
                        c.primitives.len()
                    ),
                });
            }
            if let Some(ts) = &c.targets {
                if ts.len() != c.primitives.len() {
                    return Err(Invalid {
                        path: p("targets"),
                        problem: format!(
                            "{} targets for {} primitives: expected one target per primitive",
                            ts.len(),
                            c.primitives.len()
                        ),
                    });
                }
                for (k, t) in ts.iter().enumerate() {
                    for (m, v) in t.iter().enumerate() {
                        let path =
                            vec![N("select"), N("candidates"), I(i), N("targets"), I(k), I(m)];
                        finite(path, *v, "metres")?;
                    }
                }
            }
            for (k, ds) in c.durations.iter().enumerate() {
                if ds.is_empty() {
                    return Err(Invalid {
                        path: vec![N("select"), N("candidates"), I(i), N("durations"), I(k)],
                        problem: "expected at least one duration".into(),
                    });
                }
                for (m, &d) in ds.iter().enumerate() {
                    let path = vec![
                        N("select"),
                        N("candidates"),
                        I(i),
                        N("durations"),
                        I(k),
                        I(m),
                    ];
                    positive(path.clone(), d, "a duration in seconds")?;
                    if d > MAX_DURATION || (d / self.dt + 0.5).floor() < 1.0 {
                        return Err(Invalid {
                            path,
                            problem: format!(
                                "{d} s: expected a duration of at least one output interval ({} s) and at most {MAX_DURATION} s",
                                self.dt
                            ),
                        });
                    }
                }
            }
            total = total.saturating_add(c.count());
        }
        if total > MAX_CANDIDATES {
            return Err(Invalid {
                path: vec![N("select"), N("candidates")],
                problem: format!(
                    "{total} candidate sequences: expected at most {MAX_CANDIDATES} (fewer durations per entry)"
                ),
            });
        }
        Ok(())
    }

    /// Parses and validates scenario TOML; `file` names it in errors.
    pub fn from_toml(file: &str, text: &str) -> Result<Self, ScenarioError> {
        let sc: Scenario = toml::from_str(text).map_err(|e| {
            let missing = e.message().starts_with("missing field");
            // A missing key has no line of its own (the parser points at its table).
            let line = e
                .span()
                .filter(|_| !missing)
                .map(|s| line_of(text, s.start));
            // Quote the offending line: it names the key even where the parser's message
            // does not (an unknown variant, a wrong type).
            let quoted = line
                .and_then(|l| text.lines().nth(l - 1))
                .map(|l| format!("`{}`: ", l.trim()))
                .unwrap_or_default();
            ScenarioError::Parse {
                file: file.into(),
                line,
                message: format!("{quoted}{}", e.message().trim_end()),
            }
        })?;
        sc.validate().map_err(|inv| ScenarioError::Invalid {
            file: file.into(),
            line: line_of_path(text, &inv.path),
            key: key_path(&inv.path),
            problem: inv.problem,
        })?;
        Ok(sc)
    }

    /// Loads a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml(&file, &text)
    }

    /// The scenario as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises to TOML")
    }

    /// The library directory: the scenario's own `library` (relative to the scenario file's
    /// directory), else `fallback`.
    pub fn library_dir(&self, scenario_file: Option<&Path>, fallback: &Path) -> PathBuf {
        match (&self.library, scenario_file) {
            (Some(l), Some(f)) => {
                let l = Path::new(l);
                if l.is_absolute() {
                    l.to_path_buf()
                } else {
                    f.parent().unwrap_or(Path::new(".")).join(l)
                }
            }
            (Some(l), None) => PathBuf::from(l),
            (None, _) => fallback.to_path_buf(),
        }
    }
}

/// Finite and within [`MAX_COORDINATE`] of zero.
fn within(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_COORDINATE
}

fn validate_points(
    path: &dyn Fn(&'static str) -> Vec<Key>,
    pts: &[[f64; 2]],
    min: usize,
) -> Result<(), Invalid> {
    if pts.len() < min {
        return Err(Invalid {
            path: path("points"),
            problem: format!("{} points: expected at least {min}", pts.len()),
        });
    }
    for (j, p) in pts.iter().enumerate() {
        if !p.iter().all(|v| within(*v)) {
            let mut k = path("points");
            k.push(I(j));
            return Err(Invalid {
                path: k,
                problem: format!("{p:?}: expected a finite point within ±{MAX_COORDINATE} m"),
            });
        }
    }
    Ok(())
}

/// Whether a polygon is convex with non-zero area (either orientation).
pub fn is_convex(pts: &[[f64; 2]]) -> bool {
    let n = pts.len();
    if n < 3 {
        return false;
    }
    let mut sign = 0.0;
    let mut area = 0.0;
    for i in 0..n {
        let (a, b, c) = (pts[i], pts[(i + 1) % n], pts[(i + 2) % n]);
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        area += a[0] * b[1] - b[0] * a[1];
        if cross.abs() < 1e-12 {
            continue;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    sign != 0.0 && area.abs() > 1e-12
}

/// Poses `[t, x, y, heading]`: finite, times increasing.
fn validate_trajectory(
    path: &dyn Fn() -> Vec<Key>,
    traj: &[[f64; 4]],
    what: &str,
) -> Result<(), Invalid> {
    for (j, pose) in traj.iter().enumerate() {
        let problem = if !pose.iter().all(|v| within(*v)) {
            format!("a pose [t, x, y, heading] is not finite (or beyond ±{MAX_COORDINATE})")
        } else if j > 0 && pose[0] <= traj[j - 1][0] {
            "times must increase".to_string()
        } else {
            continue;
        };
        let mut k = path();
        k.push(I(j));
        return Err(Invalid {
            path: k,
            problem: format!("{what}: {problem}"),
        });
    }
    Ok(())
}

fn validate_obstacle(i: usize, o: &Obstacle) -> Result<(), Invalid> {
    let path = |k: &'static str| vec![N("obstacles"), I(i), N(k)];
    let id = o.id();
    if id.is_empty() {
        return Err(Invalid {
            path: path("id"),
            problem: "expected a name".into(),
        });
    }
    let named = |problem: String| format!("obstacle {id:?}: {problem}");
    match o {
        Obstacle::Box {
            center,
            size,
            heading,
            ..
        } => {
            if !(center.iter().all(|v| within(*v)) && heading.is_finite()) {
                return Err(Invalid {
                    path: path("center"),
                    problem: named(format!(
                        "center and heading must be finite, the center within ±{MAX_COORDINATE} m"
                    )),
                });
            }
            if !size.iter().all(|v| within(*v) && *v > 0.0) {
                return Err(Invalid {
                    path: path("size"),
                    problem: named(format!("size {size:?}: expected [length, width] > 0")),
                });
            }
        }
        Obstacle::Polygon { points, .. } => {
            validate_points(&path, points, 3).map_err(|mut e| {
                e.problem = named(e.problem);
                e
            })?;
            if !is_convex(points) {
                return Err(Invalid {
                    path: path("points"),
                    problem: named("the polygon is not convex (or has no area)".into()),
                });
            }
        }
        Obstacle::Circle { center, radius, .. } => {
            if !center.iter().all(|v| within(*v)) {
                return Err(Invalid {
                    path: path("center"),
                    problem: named(format!("center must be finite, within ±{MAX_COORDINATE} m")),
                });
            }
            if !(within(*radius) && *radius > 0.0) {
                return Err(Invalid {
                    path: path("radius"),
                    problem: named(format!("radius {radius}: expected > 0")),
                });
            }
        }
        Obstacle::Polyline { points, depth, .. } => {
            validate_points(&path, points, 2).map_err(|mut e| {
                e.problem = named(e.problem);
                e
            })?;
            if let Some(d) = depth {
                positive(path("depth"), *d, "a depth in metres").map_err(|mut e| {
                    e.problem = named(e.problem);
                    e
                })?;
            }
        }
    }
    validate_trajectory(
        &|| path("trajectory"),
        o.trajectory(),
        &format!("obstacle {id:?}"),
    )?;
    Ok(())
}

/// The acceleration a request without `[limits]` is judged with by [`Scenario::warnings`]
/// (1 g, m/s^2: about what tyres on a dry road give; no road vehicle's plan exceeds it).
pub const REACH_ACCEL: f64 = 9.81;

/// How much faster than the first primitive's mean speed (chord over duration) the start speed
/// may be before [`Scenario::warnings`] calls it implausible: a factor ...
pub const SPEED_FACTOR: f64 = 2.0;

/// ... plus this margin, m/s (so that slow manoeuvres with short first segments do not warn).
pub const SPEED_SLACK: f64 = 5.0;

/// The largest turn between consecutive target segments, degrees, before
/// [`Scenario::warnings`] calls a later target behind where its primitive starts (two
/// consecutive 90 degree turns turn their chords by 90 degrees).
pub const BEHIND_TURN_DEG: f64 = 135.0;

/// A request a person most likely got wrong ([`Scenario::warnings`]): planning goes on, but
/// the plan is unlikely to be what was meant.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Warning {
    /// The start heading is outside [-2π, 2π] rad: likely degrees.
    Heading {
        /// The heading as given.
        heading: f64,
    },
    /// The start speed is implausible for the first primitive's distance and duration: more
    /// than [`SPEED_FACTOR`] times its mean speed plus [`SPEED_SLACK`] (likely km/h).
    Speed {
        /// The start speed, m/s.
        speed: f64,
        /// The first target's distance from the start, m.
        distance: f64,
        /// The first primitive's duration (as used), s.
        duration: f64,
    },
    /// A target is behind where its primitive starts: the first target behind the start
    /// (negative along the start heading), a later one turned more than [`BEHIND_TURN_DEG`]
    /// from the previous target segment.
    Behind {
        /// The sequence entry (0-based).
        entry: usize,
        /// The target, m.
        target: [f64; 2],
        /// The angle between the direction of travel there and the segment to the target,
        /// degrees.
        angle_deg: f64,
    },
    /// A target is beyond what the start speed and the acceleration limit can reach by the
    /// end of its primitive: every trajectory with `|a| <= accel` is at time `t` within
    /// `accel t^2 / 2` of where coasting takes it, `start + speed t (cos, sin)(heading)`.
    OutOfReach {
        /// The sequence entry (0-based).
        entry: usize,
        /// The target, m.
        target: [f64; 2],
        /// The end time of its primitive (durations as used), s.
        t: f64,
        /// The acceleration judged with, m/s^2 (`[limits] accel`, else [`REACH_ACCEL`]).
        accel: f64,
        /// Whether `accel` is the scenario's limit (else 1 g).
        limited: bool,
        /// Where coasting takes the vehicle by `t`, m.
        coast: [f64; 2],
        /// The target's distance from there, m.
        distance: f64,
        /// The most the acceleration can move the vehicle from there by `t`, m.
        reach: f64,
    },
    /// A duration shorter than the output interval: it is planned as one interval.
    ShortDuration {
        /// The sequence entry (0-based).
        entry: usize,
        /// As given, s.
        given: f64,
        /// As used, s.
        used: f64,
        /// The output interval, s.
        dt: f64,
    },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::Heading { heading } => write!(
                f,
                "start.heading = {heading} is outside [-2π, 2π] rad: if it is in degrees, {heading}° is {:.4} rad",
                heading.to_radians()
            ),
            Warning::Speed {
                speed,
                distance,
                duration,
            } => write!(
                f,
                "start.speed = {speed} m/s is implausible for the first primitive ({distance:.1} m in {duration} s, a mean {:.2} m/s): if it is in km/h, it is {:.2} m/s",
                distance / duration,
                speed / 3.6
            ),
            Warning::Behind {
                entry,
                target,
                angle_deg,
            } => write!(
                f,
                "sequence[{entry}].target = [{}, {}] is behind where its primitive starts ({angle_deg:.0}° from {}): check its coordinates and the start heading",
                target[0],
                target[1],
                if *entry == 0 {
                    "the start heading"
                } else {
                    "the previous target segment"
                }
            ),
            Warning::OutOfReach {
                entry,
                target,
                t,
                accel,
                limited,
                coast,
                distance,
                reach,
            } => write!(
                f,
                "sequence[{entry}].target = [{}, {}] is out of reach by t = {} s: from the start speed, with |a| <= {accel} m/s^2 ({}), the vehicle is then within {reach:.1} m of ({:.1}, {:.1}), the target {distance:.1} m from there: lengthen the durations or move the target",
                target[0],
                target[1],
                tidy(*t),
                if *limited { "the limit" } else { "1 g; no [limits]" },
                coast[0],
                coast[1]
            ),
            Warning::ShortDuration {
                entry,
                given,
                used,
                dt,
            } => write!(
                f,
                "sequence[{entry}].duration = {given} s is shorter than the output interval dt = {dt} s: it is planned as {} s",
                tidy(*used)
            ),
        }
    }
}

/// A sum of rounded durations without its last-digit noise (11.399999999999999 as 11.4).
fn tidy(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

impl Warning {
    /// Whether it is a mistake in the request rather than a consequence of its limits (an
    /// unreachable target is what a low limit means too): the likely causes an infeasibility
    /// error names.
    pub fn is_mistake(&self) -> bool {
        !matches!(self, Warning::OutOfReach { .. })
    }
}

impl Scenario {
    /// Requests a person most likely got wrong, in order: a start heading outside [-2π, 2π]
    /// (degrees), a start speed implausible for the first primitive (km/h), a target behind
    /// where its primitive starts, a target out of reach by the end of its primitive, a
    /// duration shorter than the output interval. A warning that follows from an earlier one
    /// is left out: with a wrong heading no target is judged by direction; with an
    /// implausible speed none by reach; a target behind is not also out of reach.
    /// Thresholds and why: docs/scenario.md, "Warnings". Judges a valid scenario (planning
    /// validates first).
    pub fn warnings(&self) -> Vec<Warning> {
        let mut out = vec![];
        let s = &self.start;
        let heading_ok = s.heading.abs() <= 2.0 * std::f64::consts::PI;
        if !heading_ok {
            out.push(Warning::Heading { heading: s.heading });
        }
        let used: Vec<f64> = self
            .sequence
            .iter()
            .map(|e| round_duration(e.duration, self.dt))
            .collect();
        let mut speed_ok = true;
        if let (Some(e), Some(&d0)) = (self.sequence.first(), used.first()) {
            let distance = (e.target[0] - s.x).hypot(e.target[1] - s.y);
            if d0 > 0.0 && s.speed > SPEED_FACTOR * distance / d0 + SPEED_SLACK {
                speed_ok = false;
                out.push(Warning::Speed {
                    speed: s.speed,
                    distance,
                    duration: d0,
                });
            }
        }
        if heading_ok {
            let u = [s.heading.cos(), s.heading.sin()];
            let (accel, limited) = match &self.limits {
                Some(l) => (l.accel, true),
                None => (REACH_ACCEL, false),
            };
            let mut t = 0.0;
            let mut from = [s.x, s.y];
            let mut dir = u;
            for (k, e) in self.sequence.iter().enumerate() {
                t += used[k];
                let seg = [e.target[0] - from[0], e.target[1] - from[1]];
                let len = seg[0].hypot(seg[1]);
                let cos = if len > 0.0 {
                    ((seg[0] * dir[0] + seg[1] * dir[1]) / len).clamp(-1.0, 1.0)
                } else {
                    1.0
                };
                let angle_deg = cos.acos().to_degrees();
                let behind = if k == 0 {
                    cos < 0.0
                } else {
                    angle_deg > BEHIND_TURN_DEG
                };
                if behind {
                    out.push(Warning::Behind {
                        entry: k,
                        target: e.target,
                        angle_deg,
                    });
                } else if speed_ok {
                    let coast = [s.x + s.speed * t * u[0], s.y + s.speed * t * u[1]];
                    let distance = (e.target[0] - coast[0]).hypot(e.target[1] - coast[1]);
                    let reach = accel * t * t / 2.0;
                    if distance > reach + self.planner.target_tolerance {
                        out.push(Warning::OutOfReach {
                            entry: k,
                            target: e.target,
                            t,
                            accel,
                            limited,
                            coast,
                            distance,
                            reach,
                        });
                    }
                }
                if len > 0.0 {
                    dir = [seg[0] / len, seg[1] / len];
                }
                from = e.target;
            }
        }
        for (k, e) in self.sequence.iter().enumerate() {
            if e.duration < self.dt {
                out.push(Warning::ShortDuration {
                    entry: k,
                    given: e.duration,
                    used: used[k],
                    dt: self.dt,
                });
            }
        }
        out
    }
}
