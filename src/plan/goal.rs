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
use crate::scenario::{GoalState, Region};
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

/// The largest part of a region's size kept as a margin inside it when it is constrained, m
/// (or m/s, rad): the exact output's end state differs from the linearisation's by
/// millimetres, so a small margin makes the constraints' solution meet the goal exactly.
const MARGIN_POSITION: f64 = 0.1;
/// The speed margin, m/s.
const MARGIN_SPEED: f64 = 0.1;
/// The direction margin, rad.
const MARGIN_DIRECTION: f64 = 0.02;
/// Sides of the regular polygon inscribed in a circle that stands for it in the constraints.
const CIRCLE_SIDES: usize = 16;

/// The optimiser's constraints ([`crate::plan::optimise::EndGoal`]) for the goal `goal` of a
/// plan of `samples` samples at interval `dt` whose targets are `targets` (each with the time
/// its primitive ends, s): the alternative and target nearest each other among the
/// alternatives whose time interval the plan reaches (on a tie, the target whose time is
/// nearest the interval, then the later), at the sample of the target's time moved into the
/// alternative's interval. A plan whose sequence
/// ends in the goal region holds there when its end time is in the interval, not at the
/// interval's end: a closed loop whose horizon runs past the goal does not slow down to be in
/// the region at the latest time. Convex sufficient conditions: the region's piece nearest
/// the target (a box's or convex polygon's sides, a circle's inscribed polygon, a rectangle
/// inside a non-convex polygon), the velocity in the wedge of the direction interval (when
/// narrower than a half turn) with its component along the interval's middle within the speed
/// interval, else within the speed interval's inscribed polygon. None: no alternative's time
/// interval meets the plan's.
pub fn end_goal(
    goal: &[GoalState],
    targets: &[([f64; 2], f64)],
    samples: usize,
    dt: f64,
) -> Option<crate::plan::optimise::EndGoal> {
    let last = samples.checked_sub(1)?;
    type Key = (f64, usize, std::cmp::Reverse<usize>);
    let mut best: Option<(Key, usize, &GoalState, [f64; 2])> = None;
    for g in goal {
        // The samples within the alternative's time interval.
        let (first, end) = match g.time {
            None => (0, last),
            Some([lo, hi]) => {
                let end = (((hi + TIME_TOLERANCE) / dt).floor().max(0.0) as usize).min(last);
                let first = ((lo - TIME_TOLERANCE) / dt).ceil().max(0.0) as usize;
                if (end as f64) * dt < lo - TIME_TOLERANCE || first > end {
                    continue;
                }
                (first, end)
            }
        };
        for &(target, at) in targets {
            let i = (at / dt).round().max(0.0) as usize;
            // Nearest the region first (to 1 mm), then the target whose time is nearest the
            // interval, then the later one.
            let key = (
                (g.position_distance(target) * 1e3).round(),
                i.saturating_sub(end) + first.saturating_sub(i),
                std::cmp::Reverse(i),
            );
            if best.as_ref().is_none_or(|b| key < b.0) {
                best = Some((key, i.clamp(first, end), g, target));
            }
        }
    }
    let (_, sample, g, target) = best?;
    let mut out = crate::plan::optimise::EndGoal {
        sample,
        ..Default::default()
    };
    if let Some(r) = g
        .position
        .iter()
        .min_by(|a, b| a.distance(target).total_cmp(&b.distance(target)))
    {
        out.position = region_rows(r, target);
    }
    let wedge = g.orientation.and_then(|[lo, hi]| {
        let half = (hi - lo) / 2.0;
        let m = MARGIN_DIRECTION.min(half / 2.0);
        (half - m < std::f64::consts::FRAC_PI_2 - 1e-3).then(|| {
            let mid = (lo + hi) / 2.0;
            ([mid.cos(), mid.sin()], (half - m).tan(), (half - m).cos())
        })
    });
    let speed = g.velocity.map(|[lo, hi]| {
        let m = MARGIN_SPEED.min((hi - lo) / 4.0);
        (lo + m, hi - m)
    });
    match wedge {
        Some((u, tan, cos)) => {
            out.directed = true;
            let n = [-u[1], u[0]];
            // |n . v| <= tan(w) (u . v): the direction within w of the middle.
            out.velocity
                .push(([n[0] - tan * u[0], n[1] - tan * u[1]], 0.0));
            out.velocity
                .push(([-n[0] - tan * u[0], -n[1] - tan * u[1]], 0.0));
            if let Some((lo, hi)) = speed {
                // |v| >= u . v >= lo; |v| <= (u . v) / cos(w) <= hi.
                if lo > 0.0 {
                    out.velocity.push(([-u[0], -u[1]], -lo));
                }
                out.velocity.push((u, hi * cos));
            }
        }
        None => {
            if let Some((lo, hi)) = speed {
                out.velocity.extend(inscribed([0.0, 0.0], hi));
                if lo > 0.0 {
                    out.along_min = Some(lo);
                }
            }
        }
    }
    Some(out)
}

/// Rows `n . p <= d` of the regular polygon inscribed in the circle (`centre`, `radius`).
fn inscribed(centre: [f64; 2], radius: f64) -> Vec<([f64; 2], f64)> {
    let apothem = radius.max(0.0) * (std::f64::consts::PI / CIRCLE_SIDES as f64).cos();
    (0..CIRCLE_SIDES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / CIRCLE_SIDES as f64;
            let n = [a.cos(), a.sin()];
            (n, n[0] * centre[0] + n[1] * centre[1] + apothem)
        })
        .collect()
}

/// Rows `n . p <= d` of a convex piece of the region `r` near `target`, each side moved in by
/// the margin.
fn region_rows(r: &Region, target: [f64; 2]) -> Vec<([f64; 2], f64)> {
    match r {
        Region::Box {
            center,
            size,
            heading,
        } => box_rows(*center, *size, *heading, MARGIN_POSITION),
        Region::Circle { center, radius } => {
            inscribed(*center, radius - MARGIN_POSITION.min(radius / 4.0))
        }
        Region::Polygon { points } => {
            if crate::scenario::is_convex(points) {
                convex_rows(points)
            } else {
                let (c, size, heading) = rectangle_inside(points, target);
                box_rows(c, size, heading, MARGIN_POSITION)
            }
        }
    }
}

fn box_rows(center: [f64; 2], size: [f64; 2], heading: f64, margin: f64) -> Vec<([f64; 2], f64)> {
    let (c, s) = (heading.cos(), heading.sin());
    let mut out = vec![];
    for (axis, half) in [([c, s], size[0] / 2.0), ([-s, c], size[1] / 2.0)] {
        let h = half - margin.min(half / 4.0);
        let mid = axis[0] * center[0] + axis[1] * center[1];
        out.push((axis, mid + h));
        out.push(([-axis[0], -axis[1]], -(mid - h)));
    }
    out
}

/// A convex polygon's sides as rows, moved in by the margin (either orientation).
fn convex_rows(points: &[[f64; 2]]) -> Vec<([f64; 2], f64)> {
    let n = points.len();
    let ccw = {
        let a2: f64 = (0..n)
            .map(|i| {
                let (a, b) = (points[i], points[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        a2 > 0.0
    };
    let mut out = vec![];
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        let e = [b[0] - a[0], b[1] - a[1]];
        let l = e[0].hypot(e[1]);
        if l <= 1e-12 {
            continue;
        }
        // The outward normal: right of the edge for a counter-clockwise polygon.
        let nrm = if ccw {
            [e[1] / l, -e[0] / l]
        } else {
            [-e[1] / l, e[0] / l]
        };
        out.push((nrm, nrm[0] * a[0] + nrm[1] * a[1] - MARGIN_POSITION));
    }
    out
}

/// A rectangle inside the simple polygon `points` centred at `target` (when the target is
/// outside: at the polygon's boundary point nearest it, moved 0.3 m towards the centroid): the
/// largest of 12 orientations and 24 sizes whose corners are inside and whose sides no edge
/// crosses. Returns centre, size and heading; a 2 cm square at the centre when none fits.
fn rectangle_inside(points: &[[f64; 2]], target: [f64; 2]) -> ([f64; 2], [f64; 2], f64) {
    let region = Region::Polygon {
        points: points.to_vec(),
    };
    let anchor = if region.contains(target) {
        target
    } else {
        // The nearest point of the polygon's boundary, nudged towards its centroid.
        let n = points.len();
        let mut q = points[0];
        let mut dq = f64::INFINITY;
        for i in 0..n {
            let p = nearest_on_segment(points[i], points[(i + 1) % n], target);
            let d = (p[0] - target[0]).hypot(p[1] - target[1]);
            if d < dq {
                dq = d;
                q = p;
            }
        }
        let c = region.centre();
        let towards = [c[0] - q[0], c[1] - q[1]];
        let l = towards[0].hypot(towards[1]).max(1e-9);
        [q[0] + 0.3 * towards[0] / l, q[1] + 0.3 * towards[1] / l]
    };
    let mut best = (0.0, [0.02, 0.02], 0.0);
    for k in 0..12 {
        let heading = std::f64::consts::PI * k as f64 / 12.0;
        for length in [40.0, 20.0, 10.0, 5.0, 2.5, 1.2] {
            for width in [2.0, 1.0, 0.5, 0.25] {
                let area = length * width;
                if area <= best.0 {
                    continue;
                }
                if rectangle_fits(points, &region, anchor, [length, width], heading) {
                    best = (area, [length, width], heading);
                }
            }
        }
    }
    (anchor, best.1, best.2)
}

fn nearest_on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let s = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + s * d[0], a[1] + s * d[1]]
}

/// Whether the rectangle lies inside the simple polygon: its corners inside and no polygon
/// edge crossing one of its sides.
fn rectangle_fits(
    points: &[[f64; 2]],
    region: &Region,
    c: [f64; 2],
    size: [f64; 2],
    heading: f64,
) -> bool {
    let (co, si) = (heading.cos(), heading.sin());
    let (hl, hw) = (size[0] / 2.0, size[1] / 2.0);
    let corners: Vec<[f64; 2]> = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .iter()
        .map(|&(a, b)| [c[0] + co * a - si * b, c[1] + si * a + co * b])
        .collect();
    if !corners.iter().all(|&q| region.contains(q)) {
        return false;
    }
    let n = points.len();
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        for j in 0..n {
            if segments_cross(a, b, points[j], points[(j + 1) % n]) {
                return false;
            }
        }
    }
    true
}

/// Whether two segments cross at a point inside both (touching ends do not count).
fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let cross = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
        (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    };
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Region;

    fn circle(c: [f64; 2], time: [f64; 2]) -> GoalState {
        GoalState::new()
            .with_region(Region::Circle {
                center: c,
                radius: 2.0,
            })
            .with_time(time[0], time[1])
    }

    /// The goal's rows hold at the time of the target nearest the region, moved into the
    /// goal's interval: a plan whose horizon runs past the goal (a closed loop's lane keeping
    /// after the request's last target) holds them when its sequence ends there, not at the
    /// interval's end.
    #[test]
    fn the_goal_holds_at_its_targets_time_within_the_interval() {
        let g = [circle([60.0, 0.0], [2.6, 4.6])];
        let dt = 0.1;
        // The request's last target at 3.6 s in the region, lane keeping on to 8.6 s.
        let targets = [([60.0, 0.0], 3.6), ([130.0, 0.0], 8.6)];
        assert_eq!(end_goal(&g, &targets, 87, dt).unwrap().sample, 36);
        // Ending before the interval: its first sample; after it: its last.
        assert_eq!(
            end_goal(&g, &[([60.0, 0.0], 1.0)], 87, dt).unwrap().sample,
            26
        );
        assert_eq!(
            end_goal(&g, &[([60.0, 0.0], 7.0)], 87, dt).unwrap().sample,
            46
        );
        // Two targets in the region: the one whose time is in the interval, then the later.
        let both = [([59.0, 0.0], 1.0), ([61.0, 0.0], 3.0), ([60.5, 0.0], 8.0)];
        assert_eq!(end_goal(&g, &both, 87, dt).unwrap().sample, 30);
        let inside = [([59.0, 0.0], 3.0), ([61.0, 0.0], 4.0)];
        assert_eq!(end_goal(&g, &inside, 87, dt).unwrap().sample, 40);
        // A plan that ends before the interval starts has no rows.
        assert!(end_goal(&g, &targets, 20, dt).is_none());
    }
}
