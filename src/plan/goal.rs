//! The exact judgement of a plan against the request's goal region (`[[goal]]`,
//! [`crate::scenario::goal`]), on what a solution file carries: each sample's time, position
//! and velocity vector (speed `|v|`, direction of travel `atan2(vy, vx)`).
//!
//! An alternative is met when one sample meets every part it gives (CommonRoad's
//! `goal_reached`: some state of the trajectory in the goal region); the goal is met when one
//! alternative is. Each alternative's parts are reported at one sample: the first that meets
//! them all, else the last sample within its time interval that meets the most parts (else the
//! plan's last sample), so that a miss says how far off each part is there.

use crate::plan::Sample;
use crate::scenario::goal::{angle_distance, angle_within, value_within};
use crate::scenario::GoalState;
use serde::Serialize;
use std::fmt;

/// Tolerance of the time part, s (sample times are multiples of the output interval; this
/// absorbs their round-off, far below the shortest interval a scenario accepts).
pub const TIME_TOLERANCE: f64 = 1e-9;

/// The judgement of a plan against its goal.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GoalReport {
    /// Whether some alternative is met.
    pub met: bool,
    /// Each alternative, in the request's order.
    pub alternatives: Vec<AlternativeReport>,
}

/// One goal alternative's judgement.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AlternativeReport {
    /// Its index in `goal` (0-based).
    pub index: usize,
    /// The time of the first sample that meets every part, s (None: no sample does).
    pub reached_at: Option<f64>,
    /// The time of the sample its parts are reported at, s.
    pub judged_at: f64,
    /// Its parts at that sample (only those the alternative gives).
    pub parts: Vec<PartReport>,
}

/// A goal part at one sample.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PartReport {
    /// `position`, `time`, `velocity` or `orientation`.
    pub part: &'static str,
    /// Whether it holds.
    pub met: bool,
    /// The sample's value: distance to the region (m), time (s), speed (m/s), direction of
    /// travel (rad).
    pub value: f64,
    /// How far it is from holding (m, s, m/s or rad; 0 when it holds).
    pub off_by: f64,
}

/// A part's value and its distance from holding at one sample.
fn parts(g: &GoalState, s: &Sample) -> Vec<PartReport> {
    let mut out = vec![];
    if !g.position.is_empty() {
        let d = g.position_distance([s.x, s.y]);
        out.push(PartReport {
            part: "position",
            met: g.contains_position([s.x, s.y]),
            value: d,
            off_by: d,
        });
    }
    if let Some(iv) = g.time {
        let met = s.t >= iv[0] - TIME_TOLERANCE && s.t <= iv[1] + TIME_TOLERANCE;
        out.push(PartReport {
            part: "time",
            met,
            value: s.t,
            off_by: if met {
                0.0
            } else {
                (iv[0] - s.t).max(s.t - iv[1])
            },
        });
    }
    if let Some(iv) = g.velocity {
        let v = s.vx.hypot(s.vy);
        out.push(PartReport {
            part: "velocity",
            met: value_within(v, iv),
            value: v,
            off_by: (iv[0] - v).max(v - iv[1]).max(0.0),
        });
    }
    if let Some(iv) = g.orientation {
        let a = s.vy.atan2(s.vx);
        out.push(PartReport {
            part: "orientation",
            met: angle_within(a, iv),
            value: a,
            off_by: angle_distance(a, iv),
        });
    }
    out
}

/// Judges `samples` against the alternatives `goal` (None when there is no goal).
pub fn judge(goal: &[GoalState], samples: &[Sample]) -> Option<GoalReport> {
    if goal.is_empty() {
        return None;
    }
    let alternatives: Vec<AlternativeReport> = goal
        .iter()
        .enumerate()
        .map(|(index, g)| judge_one(index, g, samples))
        .collect();
    Some(GoalReport {
        met: alternatives.iter().any(|a| a.reached_at.is_some()),
        alternatives,
    })
}

fn judge_one(index: usize, g: &GoalState, samples: &[Sample]) -> AlternativeReport {
    let Some(last) = samples.last() else {
        return AlternativeReport {
            index,
            reached_at: None,
            judged_at: f64::NAN,
            parts: vec![],
        };
    };
    let mut best: Option<(usize, &Sample, Vec<PartReport>)> = None;
    for s in samples {
        let p = parts(g, s);
        let met = p.iter().filter(|q| q.met).count();
        if met == p.len() {
            return AlternativeReport {
                index,
                reached_at: Some(s.t),
                judged_at: s.t,
                parts: p,
            };
        }
        let in_time = p.iter().all(|q| q.part != "time" || q.met);
        if in_time && best.as_ref().is_none_or(|b| met >= b.0) {
            best = Some((met, s, p));
        }
    }
    let (s, p) = match best {
        Some((_, s, p)) => (s, p),
        None => (last, parts(g, last)),
    };
    AlternativeReport {
        index,
        reached_at: None,
        judged_at: s.t,
        parts: p,
    }
}

impl fmt::Display for GoalReport {
    /// `meets goal[0] at t = 4.3 s`, or each alternative's unmet parts.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(a) = self.alternatives.iter().find(|a| a.reached_at.is_some()) {
            return write!(
                f,
                "meets goal[{}] at t = {:.2} s",
                a.index,
                a.reached_at.unwrap_or(f64::NAN)
            );
        }
        let each: Vec<String> = self
            .alternatives
            .iter()
            .map(|a| {
                let missed: Vec<String> = a
                    .parts
                    .iter()
                    .filter(|p| !p.met)
                    .map(|p| match p.part {
                        "position" => format!("position off by {:.3} m", p.off_by),
                        "time" => format!("time off by {:.2} s", p.off_by),
                        "velocity" => {
                            format!("speed {:.3} m/s off by {:.3} m/s", p.value, p.off_by)
                        }
                        _ => format!("direction {:.4} rad off by {:.4} rad", p.value, p.off_by),
                    })
                    .collect();
                format!(
                    "goal[{}] at t = {:.2} s: {}",
                    a.index,
                    a.judged_at,
                    missed.join(", ")
                )
            })
            .collect();
        write!(f, "misses its goal ({})", each.join("; "))
    }
}
