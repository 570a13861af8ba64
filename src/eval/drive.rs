//! A closed-loop drive of a scenario (`primo drive`): a [`Drive`] stepped at a fixed rate
//! against the scenario's moving obstacles until the goal is reached or the scenario's time
//! runs out, the executed trajectory judged at the end.
//!
//! Each cycle the planner sees every obstacle as it is at that time and predicts it at constant
//! velocity ([`Prediction::ConstantVelocity`]: its pose and velocity then, from its recorded
//! trajectory, a moving one for [`Settings::prediction_horizon`] ahead, one slower than
//! [`PREDICTED_STANDING`] for [`PREDICTION_SPAN`]; an obstacle not there yet is not seen unless
//! it is held at its first pose), or, as a documented comparison only, its recorded future
//! ([`Prediction::Recorded`]). The executed state follows the step's plan
//! perfectly, or with a seeded tracking disturbance ([`Noise`]); it never comes from the
//! recorded ego, and nothing of `[source]` is read until the judgement. The executed trajectory
//! is judged by the independent checks: the collision check against the obstacles as recorded,
//! the checker's limits from the start state and its positions alone, the goal.

use crate::model::rng::Rng;
use crate::plan::check;
use crate::plan::collision::{pose_at, World};
use crate::plan::drive::{Drive, DriveSettings, State, Stepped};
use crate::plan::join::STANDING;
use crate::plan::planner::Planner;
use crate::plan::{JoinMode, Plan, PlanError, Sample};
use crate::scenario::{Invalid, Key, Limits, Obstacle, Scenario};
use serde::Serialize;

/// How the planner predicts the obstacles each cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Prediction {
    /// From the pose and velocity at the cycle's time, straight on at that velocity.
    ConstantVelocity,
    /// The recorded future (a comparison: no planner has it).
    Recorded,
}

/// A seeded tracking disturbance: at every cycle the executed state is the plan's moved by
/// normal noise (the position per axis, the speed along the velocity).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Noise {
    /// The generator's seed.
    pub seed: u64,
    /// Standard deviation of the position per axis, m.
    pub position: f64,
    /// Standard deviation of the speed, m/s.
    pub speed: f64,
}

/// Settings of a closed-loop drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Planning cycles per second (a whole number of output intervals per cycle).
    pub hz: f64,
    /// The drive's settings (horizon, when to optimise again).
    pub drive: DriveSettings,
    /// How obstacles are predicted.
    pub prediction: Prediction,
    /// How far ahead a moving obstacle's constant-velocity prediction reaches, s (beyond it the
    /// planner does not see that obstacle; each cycle predicts it again from where it is then).
    /// Default [`PREDICTION_HORIZON`].
    pub prediction_horizon: f64,
    /// The tracking disturbance, if any.
    pub noise: Option<Noise>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            hz: 10.0,
            drive: DriveSettings::default(),
            prediction: Prediction::ConstantVelocity,
            prediction_horizon: PREDICTION_HORIZON,
            noise: None,
        }
    }
}

/// Percentiles of the cycles' planning times, ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Timing {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// One cycle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cycle {
    /// Its time, s.
    pub t: f64,
    /// `planned`, `kept` or `braking` ([`Stepped`]).
    pub how: &'static str,
    /// Why it did not plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// Whether the optimiser ran (else the running plan was continued as it was).
    pub optimised: bool,
    /// Its planning time, ms (wall clock: not serialised with the cycle, `primo drive --json`
    /// gives the times under `timing`).
    #[serde(skip)]
    pub ms: f64,
}

/// The executed trajectory's deviation from the human's recorded one at the same times (a
/// replay's `[source]` reference), m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Deviation {
    /// Mean distance.
    pub mean: f64,
    /// Largest distance.
    pub max: f64,
}

/// The executed trajectory between its samples and at its re-planning instants: the
/// positions of each cycle's plan re-sampled every `interval` over the cycle (the plans' own
/// fine re-sampling, [`crate::plan::BetweenSamples`]), joined, and the jerk from them alone
/// (the change of consecutive second differences over `interval`, as the checker computes it):
/// at a cycle's start the second difference takes one position of the last cycle's plan and
/// one of the new plan's, so an acceleration step there shows as a jerk of the step over the
/// interval.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Seams {
    /// The re-sampling interval, s.
    pub interval: f64,
    /// How many re-planning instants (cycle starts after the first, but where the vehicle
    /// comes to its stop: the acceleration step there is the stop's) were judged.
    pub instants: usize,
    /// The largest jerk at a re-planning instant (the two jerk values whose second difference
    /// spans it), m/s^3.
    pub jerk: f64,
    /// Its time, s.
    pub at: f64,
    /// The largest acceleration step at a re-planning instant: the new plan's second
    /// differences extrapolated back to the instant (`2 a_{k+1} - a_{k+2}`, positions of the new
    /// plan alone) against the last plan's extrapolated forward (`2 a_{k-1} - a_{k-2}`), m/s^2
    /// (a smooth trajectory's is of the order of its snap times the interval squared).
    pub step: f64,
    /// Its time, s.
    pub step_at: f64,
    /// The largest jerk anywhere on the re-sampled executed trajectory, m/s^3.
    pub peak_jerk: f64,
    /// The largest acceleration, m/s^2.
    pub peak_accel: f64,
    /// The re-sampled positions, from the start every `interval`.
    #[serde(skip)]
    pub points: Vec<[f64; 2]>,
}

/// A closed-loop drive's result.
#[derive(Clone, Debug)]
pub struct Run {
    /// The executed trajectory as a plan ([`JoinMode::Driven`]), judged: the checker's limits
    /// and metrics, the collision check against the recorded obstacles, the goal.
    pub executed: Plan,
    /// Every cycle.
    pub cycles: Vec<Cycle>,
    /// The cycles' planning times.
    pub timing: Timing,
    /// Why the drive ended: `goal` (reached) or `time` (the scenario's time ran out).
    pub ended: &'static str,
    /// The deviation from the human (replays).
    pub deviation: Option<Deviation>,
    /// The executed trajectory re-sampled between its samples and judged at its re-planning
    /// instants; None where some cycle's plan has no fine re-sampling (no limits, or an output
    /// interval already as fine as [`check::FINE_DT`]).
    pub seams: Option<Seams>,
    /// The request driven (for `sequence = "auto"`, the selected sequence's).
    pub request: Scenario,
}

fn invalid(field: &'static str, problem: String) -> PlanError {
    PlanError::Scenario(Invalid::new(vec![Key::Name(field)], problem))
}

/// The scenario's time: the latest end of a goal's time interval, else the sequence's total
/// duration, s.
pub fn scenario_time(sc: &Scenario) -> f64 {
    let goal = sc
        .goal
        .iter()
        .filter_map(|g| g.time.map(|t| t[1]))
        .fold(f64::NEG_INFINITY, f64::max);
    if goal.is_finite() {
        goal
    } else {
        sc.sequence.iter().map(|e| e.duration).sum()
    }
}

/// How far ahead the constant-velocity prediction of an obstacle slower than
/// [`PREDICTED_STANDING`] reaches, s (at its velocity, as every prediction reached before
/// [`Settings::prediction_horizon`]).
pub const PREDICTION_SPAN: f64 = 60.0;

/// How far ahead a moving obstacle's constant-velocity prediction reaches by default, s: a
/// vehicle keeps its velocity for a second or two, but within three seconds one at an
/// intersection has turned or stopped where its straight-line prediction crosses every lane
/// beside it. Measured on the closed loops (README, "Figures"): with predictions reaching
/// 60 s, 6 of the 15 NGSIM replays are driven within 1 m of the human and the CommonRoad
/// benchmark's problems meet their goal in 48 of 61; with 3 s, 9 and 52.
pub const PREDICTION_HORIZON: f64 = 3.0;

/// The shortest prediction horizon, s: a prediction's two poses then lie apart in time at any
/// time of a drive (at most [`MAX_DRIVE`], where a shorter horizon nears the round-off of `t`).
pub const MIN_PREDICTION_HORIZON: f64 = 0.01;

/// The longest prediction horizon, s: as far as a slow obstacle's prediction reaches
/// ([`PREDICTION_SPAN`]).
pub const MAX_PREDICTION_HORIZON: f64 = PREDICTION_SPAN;

/// A prediction horizon outside [`MIN_PREDICTION_HORIZON`]..=[`MAX_PREDICTION_HORIZON`]: why.
pub fn check_prediction_horizon(horizon: f64) -> Result<(), String> {
    if (MIN_PREDICTION_HORIZON..=MAX_PREDICTION_HORIZON).contains(&horizon) {
        Ok(())
    } else {
        Err(format!(
            "the prediction horizon must be at least {MIN_PREDICTION_HORIZON} s and at most {MAX_PREDICTION_HORIZON} s, not {horizon}"
        ))
    }
}

/// An obstacle slower than this at the cycle's time is predicted for [`PREDICTION_SPAN`], m/s.
pub const PREDICTED_STANDING: f64 = 0.1;

/// The obstacles as the planner sees them at `t`: as recorded, or at constant velocity from
/// their pose and velocity at `t`, a moving one (at least [`PREDICTED_STANDING`]) for
/// `horizon` s, after which it is not seen, a slower one for [`PREDICTION_SPAN`]. Errors for a
/// horizon that [`check_prediction_horizon`] refuses (naming `prediction_horizon`).
pub fn predicted(
    obstacles: &[Obstacle],
    t: f64,
    how: Prediction,
    horizon: f64,
) -> Result<Vec<Obstacle>, PlanError> {
    check_prediction_horizon(horizon).map_err(|why| invalid("prediction_horizon", why))?;
    if how == Prediction::Recorded {
        return Ok(obstacles.to_vec());
    }
    Ok(obstacles
        .iter()
        .filter_map(|o| {
            let traj = o.trajectory();
            if traj.is_empty() {
                return Some(o.clone());
            }
            let now = pose_at(traj, o.hold(), t)?;
            // The velocity over the recorded step that holds t (standing before the first pose
            // and after the last, where a held obstacle stands).
            let k = traj
                .partition_point(|p| p[0] <= t)
                .clamp(1, traj.len().max(2) - 1);
            let (vx, vy) = match (traj.get(k - 1), traj.get(k)) {
                (Some(a), Some(b)) if b[0] > a[0] && t >= a[0] && t <= b[0] => {
                    ((b[1] - a[1]) / (b[0] - a[0]), (b[2] - a[2]) / (b[0] - a[0]))
                }
                _ => (0.0, 0.0),
            };
            let moving = vx.hypot(vy) >= PREDICTED_STANDING;
            let span = if moving { horizon } else { PREDICTION_SPAN };
            // A moving obstacle is gone after its prediction's end (not held there).
            let mut p = if moving {
                o.clone().with_hold(false)
            } else {
                o.clone()
            };
            *p.trajectory_mut() = vec![
                [t, now[0], now[1], now[2]],
                [t + span, now[0] + vx * span, now[1] + vy * span, now[2]],
            ];
            Some(p)
        })
        .collect())
}

/// The output intervals `dt` in one cycle at `hz` cycles per second: a whole number of them, at
/// least one, the cycle no longer than the `horizon` (s) every cycle plans (else why not).
pub fn cycle_samples(hz: f64, dt: f64, horizon: f64) -> Result<usize, String> {
    if !(hz.is_finite() && hz > 0.0) || 1.0 / hz > horizon {
        return Err(format!(
            "a cycle of 1/{hz} s is longer than the horizon of {horizon} s that every cycle plans"
        ));
    }
    let per = (1.0 / (hz * dt)).round();
    if per < 1.0 || (per * dt * hz - 1.0).abs() > 1e-9 {
        return Err(format!(
            "a cycle of 1/{hz} s is not a whole number of the scenario's output intervals dt = {dt} s (try {})",
            1.0 / dt
        ));
    }
    Ok(per as usize)
}

/// The longest drive, s: a scenario's time beyond it is an error.
pub const MAX_DRIVE: f64 = 3600.0;

/// The percentiles of `ms`.
fn timing(ms: &[f64]) -> Timing {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if v.is_empty() {
            return 0.0;
        }
        v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)]
    };
    Timing {
        p50: at(0.5),
        p99: at(0.99),
        max: v.last().copied().unwrap_or(0.0),
    }
}

/// Drives `request` in a closed loop ([`Settings`]). A `sequence = "auto"` request drives the
/// sequence its selection chooses (the best candidate, else the closest to the goal). Errors for
/// bad input, or when a cycle has no plan at all (not even a braking one).
pub fn drive(planner: &Planner, request: &Scenario, settings: &Settings) -> Result<Run, PlanError> {
    request.validate().map_err(PlanError::Scenario)?;
    let dt = request.dt;
    let per =
        cycle_samples(settings.hz, dt, settings.drive.horizon).map_err(|why| invalid("hz", why))?;
    check_prediction_horizon(settings.prediction_horizon)
        .map_err(|why| invalid("prediction_horizon", why))?;
    let request = if request.sequence.is_empty() {
        let sel = planner.select(request)?;
        let pick = sel.best.or(sel.closest).ok_or_else(|| {
            invalid(
                "select",
                "no candidate of the selection has a plan to drive".into(),
            )
        })?;
        sel.ranking[pick].request(request)
    } else {
        request.clone()
    };
    let mut drive = Drive::with_settings(request.clone(), settings.drive)?;
    let t_end = scenario_time(&request);
    if t_end.is_nan() || t_end > MAX_DRIVE {
        return Err(invalid(
            "goal",
            format!(
                "the scenario's time, {t_end} s (its goals' latest time, else its sequence's duration), is beyond the longest drive, {MAX_DRIVE} s"
            ),
        ));
    }
    let mut state = State {
        pos: request.start.position(),
        vel: request.start.velocity(),
        acc: [0.0; 2],
    };
    let mut rng = settings.noise.map(|n| (Rng::seeded(n.seed), n));
    let mut executed: Vec<Sample> = vec![];
    // The executed trajectory re-sampled (None once a cycle's plan has no fine re-sampling).
    let interval = check::fine_interval(dt);
    let m = (dt / interval).round() as usize;
    let mut fine: Option<Vec<[f64; 2]>> = (interval < dt).then(Vec::new);
    let mut instants = vec![];
    // Whether the vehicle stood at the last cycle's start.
    let mut stood = false;
    let mut cycles = vec![];
    let mut ended = "time";
    // The largest limit a cycle's plan kept beyond the comfort limit (the vehicle's own).
    let mut kept_beyond: Option<f64> = None;
    for c in 0.. {
        let t = (c * per) as f64 * dt;
        let world = predicted(
            &request.obstacles,
            t,
            settings.prediction,
            settings.prediction_horizon,
        )?;
        let started = std::time::Instant::now();
        let step = drive.step(planner, &state, t, &world)?;
        if step.plan.samples.is_empty() {
            return Err(invalid(
                "sequence",
                format!("the plan at {t} s has no samples"),
            ));
        }
        let ms = started.elapsed().as_secs_f64() * 1e3;
        let (how, why) = match &step.how {
            Stepped::Planned => ("planned", None),
            Stepped::Kept { why } => ("kept", Some(why.clone())),
            Stepped::Braking { why } => ("braking", Some(why.clone())),
        };
        if step.plan.beyond_comfort.is_some() {
            if let Some(k) = step.plan.accel_kept {
                kept_beyond = Some(kept_beyond.map_or(k, |m| m.max(k)));
            }
        }
        cycles.push(Cycle {
            t,
            how,
            why,
            optimised: step.plan.optimiser.is_some(),
            ms,
        });
        // The plan's samples over this cycle (holding its last one should it end sooner).
        let from = step
            .plan
            .samples
            .iter()
            .position(|s| s.t >= t - 1e-9 * dt)
            .unwrap_or(step.plan.samples.len().saturating_sub(1));
        let sample = |i: usize| -> Sample {
            let mut s = step.plan.samples[(from + i).min(step.plan.samples.len() - 1)];
            s.t = t + i as f64 * dt;
            if from + i >= step.plan.samples.len() {
                (s.vx, s.vy, s.ax, s.ay, s.speed) = (0.0, 0.0, 0.0, 0.0, 0.0);
            }
            s
        };
        // This cycle's fine positions (the plan's last one held should it end sooner): the
        // last cycle's end replaced by this one's start.
        let points = step
            .plan
            .between_samples
            .as_ref()
            .filter(|b| !b.points.is_empty() && (b.interval - interval).abs() < 1e-12)
            .map(|b| &b.points);
        let point = |i: usize| points.map(|p| p[(from * m + i).min(p.len() - 1)]);
        match (fine.as_mut(), point(0)) {
            (Some(f), Some(p0)) => {
                // A re-planning instant, unless the vehicle comes to its stop there (the
                // acceleration step is the stop's).
                let standing = check::norm(state.vel[0], state.vel[1]) <= STANDING;
                let replanned = f.pop().is_some();
                if replanned && (stood || !standing) {
                    instants.push(f.len());
                }
                stood = standing;
                f.push(p0);
            }
            _ => fine = None,
        }
        let mut first = sample(0);
        // The executed state is the cycle's first sample (the plan starts there unless it was
        // kept from an earlier step).
        (first.x, first.y, first.vx, first.vy) =
            (state.pos[0], state.pos[1], state.vel[0], state.vel[1]);
        executed.push(first);
        if t >= t_end - 1e-9 * dt {
            break;
        }
        if let Some(g) = crate::plan::goal::judge(&request.goal, &executed) {
            if g.met {
                ended = "goal";
                break;
            }
        }
        // The scenario's time ends the last cycle.
        let rest = ((t_end - t) / dt + 1e-9).floor() as usize;
        executed.extend((1..per.min(rest + 1)).map(sample));
        if let Some(f) = fine.as_mut() {
            f.extend((1..=per.min(rest) * m).filter_map(point));
        }
        if rest < per {
            break;
        }
        let next = sample(per);
        state = State::of(&next);
        if let Some((r, n)) = rng.as_mut() {
            state.pos[0] += n.position * r.normal();
            state.pos[1] += n.position * r.normal();
            let speed = check::norm(state.vel[0], state.vel[1]);
            if speed > 0.0 {
                let moved = (speed + n.speed * r.normal()).max(0.0) / speed;
                state.vel = [state.vel[0] * moved, state.vel[1] * moved];
            }
        }
    }
    let executed = judged(&request, executed, kept_beyond)?;
    let deviation = request
        .source
        .as_ref()
        .filter(|s| s.reference.len() >= 2)
        .map(|src| deviation(&executed, &src.reference));
    let seams = fine.map(|f| seams(f, interval, request.start.velocity(), &instants));
    let ms: Vec<f64> = cycles.iter().map(|c| c.ms).collect();
    Ok(Run {
        seams,
        executed,
        timing: timing(&ms),
        cycles,
        ended,
        deviation,
        request,
    })
}

/// The jerk of positions `points` (every `interval`, start velocity `v0`) at the samples
/// `instants` and everywhere ([`Seams`]).
pub fn seams(points: Vec<[f64; 2]>, interval: f64, v0: [f64; 2], instants: &[usize]) -> Seams {
    let a = check::accelerations(&points, interval, v0).a;
    // The jerk from second difference c to c + 1.
    let jerk = |c: usize| match (a.get(c), a.get(c + 1)) {
        (Some(x), Some(y)) => check::norm(y[0] - x[0], y[1] - x[1]) / interval,
        _ => 0.0,
    };
    let (mut worst, mut at) = (0.0, 0.0);
    let (mut step, mut step_at) = (0.0, 0.0);
    for &k in instants {
        if let (Some(l2), Some(l1), Some(r1), Some(r2)) = (
            k.checked_sub(2).and_then(|c| a.get(c)),
            k.checked_sub(1).and_then(|c| a.get(c)),
            a.get(k + 1),
            a.get(k + 2),
        ) {
            let d = check::norm(
                (2.0 * r1[0] - r2[0]) - (2.0 * l1[0] - l2[0]),
                (2.0 * r1[1] - r2[1]) - (2.0 * l1[1] - l2[1]),
            );
            if d > step || d.is_nan() {
                (step, step_at) = (d, k as f64 * interval);
            }
        }
        for c in [k.saturating_sub(1), k] {
            let j = jerk(c);
            if j > worst || j.is_nan() {
                (worst, at) = (j, k as f64 * interval);
            }
        }
    }
    Seams {
        interval,
        instants: instants.len(),
        jerk: worst,
        at,
        step,
        step_at,
        peak_jerk: (0..a.len()).map(jerk).fold(0.0, f64::max),
        peak_accel: a
            .iter()
            .map(|v| check::norm(v[0], v[1]))
            .fold(0.0, f64::max),
        points,
    }
}

/// The deviation of a plan's samples from a recorded trajectory `[t, x, y, heading]` at the
/// same times (interpolated linearly, clamped to its span).
pub fn deviation(p: &Plan, reference: &[[f64; 4]]) -> Deviation {
    let d: Vec<f64> = p
        .samples
        .iter()
        .map(|s| {
            let q = crate::eval::replay::reference_at(reference, s.t);
            (s.x - q[0]).hypot(s.y - q[1])
        })
        .collect();
    Deviation {
        mean: d.iter().sum::<f64>() / d.len().max(1) as f64,
        max: d.iter().copied().fold(0.0, f64::max),
    }
}

/// The executed trajectory as a judged plan: the checker's metrics and limits from the start
/// state and the positions, the collision check against the recorded obstacles, the goal.
fn judged(
    request: &Scenario,
    samples: Vec<Sample>,
    kept_beyond: Option<f64>,
) -> Result<Plan, PlanError> {
    // Where a cycle's plan kept the vehicle's own limit beyond the comfort limit (an
    // optimised plan that needed it, a braking plan), the executed trajectory is judged within
    // it and says so, as `primo plan` judges such a plan.
    let limits = request.limits.map(|l| Limits {
        accel: kept_beyond.map_or(l.accel, |k| k.max(l.accel)),
        ..l
    });
    let beyond_comfort = request
        .limits
        .map(|l| l.accel)
        .filter(|c| kept_beyond.is_some_and(|k| k > *c));
    let pts: Vec<[f64; 2]> = samples.iter().map(|s| [s.x, s.y]).collect();
    let v0 = request.start.velocity();
    let targets: Vec<[f64; 2]> = request.sequence.iter().map(|e| e.target).collect();
    let joins: Vec<f64> = request
        .sequence
        .iter()
        .scan(0.0, |t, e| {
            *t += e.duration;
            Some(*t)
        })
        .take(request.sequence.len().saturating_sub(1))
        .collect();
    let world = World::new(request).map_err(PlanError::Scenario)?;
    let poses: Vec<[f64; 4]> = samples.iter().map(|s| [s.t, s.x, s.y, s.heading]).collect();
    let (collision, graze) = world.verdict(&poses);
    Ok(Plan {
        join: JoinMode::Driven,
        dt: request.dt,
        t0: vec![0.0],
        deltas: vec![],
        iterations: 0,
        metrics: check::metrics(&pts, request.dt, v0, &joins, &targets),
        compliance: limits
            .as_ref()
            .map(|l| check::compliance(&pts, request.dt, v0, request.start.heading, l)),
        rounded: vec![],
        optimiser: None,
        collision,
        graze,
        target_tolerance: request.planner.target_tolerance,
        goal: crate::plan::goal::judge(&request.goal, &samples),
        beyond_comfort,
        accel_kept: beyond_comfort.and(limits.map(|l| l.accel)),
        between_samples: None,
        memory: None,
        targets,
        samples,
    })
}

impl Run {
    /// Whether the executed trajectory touches no obstacle, keeps every limit and meets the
    /// goal (a request without one: ends within the tolerance of its final target).
    pub fn succeeded(&self) -> bool {
        let e = &self.executed;
        e.collision.is_none()
            && e.compliance.as_ref().is_none_or(|c| c.compliant)
            && e.goal.as_ref().is_none_or(|g| g.met)
            && e.missed_targets().is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positions of a path whose acceleration is `a1` before `tk` and `a2` after (position and
    /// velocity continuous), every `h`: the step at the instant is `|a2 - a1|` exactly (second
    /// differences of a quadratic are exact), and a cubic's (acceleration linear) is 0.
    #[test]
    fn an_acceleration_step_at_an_instant_is_measured_as_it_is() {
        let (h, tk, v0) = (0.01, 1.0, [10.0, 0.0]);
        let (a1, a2) = ([0.5, -0.2], [-1.5, 0.8]);
        let p = |t: f64| {
            let d = |a: [f64; 2], s: f64, p0: [f64; 2], v: [f64; 2]| {
                [0, 1].map(|k| p0[k] + v[k] * s + 0.5 * a[k] * s * s)
            };
            if t <= tk {
                d(a1, t, [0.0; 2], v0)
            } else {
                let pk = d(a1, tk, [0.0; 2], v0);
                let vk = [0, 1].map(|k| v0[k] + a1[k] * tk);
                d(a2, t - tk, pk, vk)
            }
        };
        let points: Vec<[f64; 2]> = (0..=200).map(|i| p(i as f64 * h)).collect();
        let s = seams(points, h, v0, &[100]);
        let want = (a2[0] - a1[0]).hypot(a2[1] - a1[1]);
        assert!((s.step - want).abs() < 1e-6, "{} vs {want}", s.step);
        assert!((s.step_at - tk).abs() < 1e-12);
        // The jerk at the instant: half the step over the interval on either side.
        assert!((s.jerk - 0.5 * want / h).abs() < 1e-3, "{}", s.jerk);
        let cubic: Vec<[f64; 2]> = (0..=200)
            .map(|i| {
                let t = i as f64 * h;
                [10.0 * t + 0.3 * t * t + 0.7 * t * t * t, -0.4 * t * t * t]
            })
            .collect();
        let s = seams(cubic, h, [10.0, 0.0], &[50, 100, 150]);
        assert!(s.step < 1e-6, "{}", s.step);
        // Its jerk is 6 (0.7, -0.4) everywhere but the first difference (from v0 alone).
        let j = 6.0 * 0.7f64.hypot(0.4);
        assert!((s.jerk - j).abs() < 1e-4, "{} vs {j}", s.jerk);
        assert_eq!(s.instants, 3);
    }
}
