//! Replay evaluation (`primo eval replay`): a replay scenario (see [`crate::import::ngsim`]) is
//! planned with the optimiser at the human's own acceleration limit and judged against the
//! human's recorded trajectory: whether the plan is collision-free and compliant, its position
//! error against the human at the same times, and its peak accelerations next to the human's.
//! The human's trajectory goes through the same collision checker, so that a replay whose
//! recording already touches an obstacle (tracking noise, footprints drawn too large) is told
//! apart from a planner failure.

use crate::eval::drive;
use crate::model::library::Library;
use crate::plan;
use crate::plan::check;
use crate::plan::collision::{Hit, World};
use crate::plan::planner::Planner;
use crate::scenario::Scenario;
use serde::Serialize;

/// Peak accelerations of a sampled trajectory, m/s^2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Peaks {
    /// Largest second-difference acceleration norm (the checker's `a_max`).
    pub accel: f64,
    /// Largest |longitudinal| acceleration after a centred 1 s moving average.
    pub lon_1s: f64,
    /// Largest |lateral| acceleration after a centred 1 s moving average.
    pub lat_1s: f64,
}

/// Peak accelerations of positions `p` sampled every `h` from `t = 0` with start velocity
/// `v0`: the checker's accelerations, and their longitudinal and lateral parts averaged over the
/// samples within 0.5 s either side (the window the NGSIM index uses for its peaks).
pub fn peaks(p: &[[f64; 2]], h: f64, v0: [f64; 2]) -> Peaks {
    let a = check::accelerations(p, h, v0);
    let half = (0.5 / h).round() as usize;
    let avg_peak = |x: &[f64]| -> f64 {
        let n = x.len();
        (0..n)
            .map(|i| {
                let (lo, hi) = (i.saturating_sub(half), (i + half).min(n - 1));
                (x[lo..=hi].iter().sum::<f64>() / (hi - lo + 1) as f64).abs()
            })
            .fold(0.0, f64::max)
    };
    Peaks {
        accel: a
            .a
            .iter()
            .map(|v| check::norm(v[0], v[1]))
            .fold(0.0, f64::max),
        lon_1s: avg_peak(&a.lon),
        lat_1s: avg_peak(&a.lat),
    }
}

/// The figures of a plan of a replay.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Planned {
    /// The first contact of the plan's footprint with an obstacle (checked anew).
    pub collision: Option<Hit>,
    /// Whether the checker finds every limit kept.
    pub compliant: bool,
    /// Mean distance between the plan and the human at the same times, m.
    pub mean_deviation: f64,
    /// Largest such distance, m.
    pub max_deviation: f64,
    /// The plan's peaks.
    pub peaks: Peaks,
    /// The plan's peak jerk re-sampled between its samples ([`drive::seams`] of its fine
    /// positions), m/s^3.
    pub peak_jerk: Option<f64>,
    /// Planning time, s.
    pub run_time: f64,
}

/// The evaluation of one replay.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Replay {
    /// The replayed segment (or the scenario's name).
    pub segment: String,
    /// The primitive type planned.
    pub primitive: String,
    /// The acceleration limit, m/s^2.
    pub limit: f64,
    /// The first contact of the human's own trajectory with the same obstacles.
    pub human_collision: Option<Hit>,
    /// The human's peaks, computed as the plan's.
    pub human_peaks: Peaks,
    /// The human's peak longitudinal and lateral accelerations as the data's index gives them.
    pub index_peaks: Option<[f64; 2]>,
    /// The plan's figures, or why planning failed.
    pub plan: Result<Planned, String>,
}

/// Linear interpolation of the reference `[t, x, y, heading]` at `t` (clamped to its span).
pub(crate) fn reference_at(r: &[[f64; 4]], t: f64) -> [f64; 2] {
    let k = r.partition_point(|p| p[0] <= t).clamp(1, r.len() - 1);
    let (a, b) = (r[k - 1], r[k]);
    let w = ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
    [a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])]
}

/// A replay's `[source]`, with a reference trajectory of at least two poses.
fn replay_source(sc: &Scenario) -> Result<&crate::scenario::Source, String> {
    sc.source
        .as_ref()
        .filter(|s| s.reference.len() >= 2)
        .ok_or_else(|| {
            "the scenario has no [source] reference trajectory; is it a replay (`primo import ngsim`)?"
                .to_string()
        })
}

/// Evaluates a replay scenario: it must have a `[source]` with a reference trajectory of at
/// least two poses, and `[limits]`.
pub fn evaluate(sc: &Scenario, lib: &Library) -> Result<Replay, String> {
    let src = replay_source(sc)?;
    let limits = sc
        .limits
        .as_ref()
        .ok_or("the scenario has no [limits]; a replay plans at the human's limit")?;
    let world = World::new(sc).map_err(|inv| inv.to_string())?;
    let v0 = sc.start.velocity();
    let human: Vec<[f64; 2]> = src.reference.iter().map(|r| [r[1], r[2]]).collect();
    let h = src.reference[1][0] - src.reference[0][0];
    let human_peaks = peaks(&human, h, v0);
    let human_collision = world.first_contact(&src.reference);
    let started = std::time::Instant::now();
    let planned = plan::plan_optimised(sc, lib).map(|(p, _)| p);
    let run_time = started.elapsed().as_secs_f64();
    let plan = planned.map_err(|e| e.to_string()).map(|p| {
        let dev = drive::deviation(&p, &src.reference);
        Planned {
            collision: world.first_contact(&p.poses()),
            compliant: p.compliance.as_ref().is_some_and(|c| c.compliant),
            mean_deviation: dev.mean,
            max_deviation: dev.max,
            peaks: peaks(&p.points(), p.dt, v0),
            peak_jerk: p
                .between_samples
                .as_ref()
                .map(|b| drive::seams(b.points.clone(), b.interval, v0, &[]).peak_jerk),
            run_time,
        }
    });
    Ok(Replay {
        segment: src.segment.clone().unwrap_or_else(|| src.name.clone()),
        primitive: sc
            .sequence
            .iter()
            .map(|e| e.primitive.as_str())
            .collect::<Vec<_>>()
            .join(","),
        limit: limits.accel,
        human_collision,
        human_peaks,
        index_peaks: src.human_peak_lon_lat,
        plan,
    })
}

/// A replay driven in a closed loop (`primo eval replay --drive`, [`drive::drive`]) and judged
/// against the human: the executed trajectory's figures as [`Planned`]'s are the one-shot
/// plan's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Driven {
    /// The executed trajectory's first contact with the recorded obstacles.
    pub collision: Option<Hit>,
    /// Whether the checker finds every limit kept on the executed trajectory.
    pub compliant: bool,
    /// Mean distance between the executed trajectory and the human at the same times, m.
    pub mean_deviation: f64,
    /// Largest such distance, m.
    pub max_deviation: f64,
    /// The executed trajectory's peaks.
    pub peaks: Peaks,
    /// The executed trajectory re-sampled between its samples: the largest jerk at a
    /// re-planning instant and anywhere ([`drive::Seams`]), m/s^3.
    pub seam_jerk: Option<f64>,
    /// The largest acceleration step at a re-planning instant ([`drive::Seams::step`]), m/s^2.
    pub seam_step: Option<f64>,
    /// The largest jerk anywhere on it, m/s^3.
    pub peak_jerk: Option<f64>,
    /// When the executed trajectory first meets the goal (an import's: within 2 m of the human's
    /// end point, within 1 s of the human's end time), s; without a goal, when it first comes
    /// within the request's target tolerance of the final target.
    pub reached_at: Option<f64>,
    /// Cycles, and how many optimised, kept the last plan, braked.
    pub cycles: usize,
    /// Cycles that optimised.
    pub optimised: usize,
    /// Cycles that kept the last plan.
    pub kept: usize,
    /// Cycles that braked.
    pub braking: usize,
    /// The cycles' planning times, ms.
    pub cycle_ms: drive::Timing,
}

/// Drives a replay scenario in a closed loop at `settings` ([`drive::drive`]) and judges the
/// executed trajectory against the human's (its `[source]` reference).
pub fn driven(
    sc: &Scenario,
    planner: &Planner,
    settings: &drive::Settings,
) -> Result<Driven, String> {
    let src = replay_source(sc)?;
    let run = drive::drive(planner, sc, settings).map_err(|e| e.to_string())?;
    let e = &run.executed;
    let dev = drive::deviation(e, &src.reference);
    let reached_at = match &e.goal {
        // The goal (an import writes one about the human's end): when it is first met.
        Some(g) => g
            .alternatives
            .iter()
            .filter_map(|a| a.reached_at)
            .min_by(f64::total_cmp),
        None => sc.sequence.last().and_then(|x| {
            e.samples
                .iter()
                .find(|s| {
                    (s.x - x.target[0]).hypot(s.y - x.target[1]) <= sc.planner.target_tolerance
                })
                .map(|s| s.t)
        }),
    };
    let count = |how: &str| run.cycles.iter().filter(|c| c.how == how).count();
    Ok(Driven {
        collision: e.collision.clone(),
        compliant: e.compliance.as_ref().is_some_and(|c| c.compliant),
        mean_deviation: dev.mean,
        max_deviation: dev.max,
        peaks: peaks(&e.points(), e.dt, sc.start.velocity()),
        seam_jerk: run.seams.as_ref().map(|s| s.jerk),
        seam_step: run.seams.as_ref().map(|s| s.step),
        peak_jerk: run.seams.as_ref().map(|s| s.peak_jerk),
        reached_at,
        cycles: run.cycles.len(),
        optimised: run.cycles.iter().filter(|c| c.optimised).count(),
        kept: count("kept"),
        braking: count("braking"),
        cycle_ms: run.timing,
    })
}
