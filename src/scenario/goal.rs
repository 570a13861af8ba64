//! Goal regions (`[[goal]]`): where, when, how fast and in which direction a plan must arrive.
//!
//! A scenario's goal is a list of alternatives (CommonRoad's goal states are an OR); each
//! alternative is met by a plan when one of its samples lies in every part the alternative
//! gives: its position in one of the regions (a union; the boundary counts as inside), its
//! time, speed and direction of travel within the intervals (both ends included). A part that
//! is not given holds everywhere. The exact judgement of a plan is `crate::plan::goal`'s; this
//! module holds the request's types, their validation and the geometry of a region.

use super::{coordinate, finite, positive, validate_points, Invalid, Key, MAX_SPEED};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// One alternative of a scenario's goal (`[[goal]]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct GoalState {
    /// Regions of which the position must lie in one (a union; empty: anywhere).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub position: Vec<Region>,
    /// Time interval `[from, to]`, s of plan time (`t = 0` is the start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<[f64; 2]>,
    /// Speed interval `[from, to]`, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 2]>,
    /// Interval `[from, to]` of the direction of travel (the velocity vector's angle,
    /// counter-clockwise from +x), rad; read modulo 2 pi, so `[3.0, 3.5]` includes -3.0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<[f64; 2]>,
    /// Where the position regions came from, for messages (CommonRoad lanelet ids of an
    /// import); planning does not read it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lanelets: Vec<i64>,
}

impl GoalState {
    /// A goal alternative with no parts (met anywhere, at any time): add parts with the
    /// `with_` methods.
    pub fn new() -> Self {
        GoalState::default()
    }

    /// With a position region (added to the union).
    pub fn with_region(mut self, r: Region) -> Self {
        self.position.push(r);
        self
    }

    /// With a time interval, s.
    pub fn with_time(mut self, from: f64, to: f64) -> Self {
        self.time = Some([from, to]);
        self
    }

    /// With a speed interval, m/s.
    pub fn with_velocity(mut self, from: f64, to: f64) -> Self {
        self.velocity = Some([from, to]);
        self
    }

    /// With an interval of the direction of travel, rad.
    pub fn with_orientation(mut self, from: f64, to: f64) -> Self {
        self.orientation = Some([from, to]);
        self
    }

    /// Whether `p` lies in the position part (true when it is not given).
    pub fn contains_position(&self, p: [f64; 2]) -> bool {
        self.position.is_empty() || self.position.iter().any(|r| r.contains(p))
    }

    /// Distance from `p` to the position part, m (0 inside or when not given).
    pub fn position_distance(&self, p: [f64; 2]) -> f64 {
        self.position.iter().map(|r| r.distance(p)).fold(
            if self.position.is_empty() {
                0.0
            } else {
                f64::INFINITY
            },
            f64::min,
        )
    }

    /// A point of the position part to aim at: the centre of its first region.
    pub fn centre(&self) -> Option<[f64; 2]> {
        self.position.first().map(Region::centre)
    }

    pub(super) fn validate(&self, i: usize) -> Result<(), Invalid> {
        use Key::{Index as I, Name as N};
        for (j, r) in self.position.iter().enumerate() {
            let path = |k: &'static str| vec![N("goal"), I(i), N("position"), I(j), N(k)];
            match r {
                Region::Box {
                    center,
                    size,
                    heading,
                } => {
                    coordinate(path("center"), center[0])?;
                    coordinate(path("center"), center[1])?;
                    positive(path("size"), size[0], "a length in metres")?;
                    positive(path("size"), size[1], "a width in metres")?;
                    finite(path("heading"), *heading, "radians")?;
                }
                Region::Circle { center, radius } => {
                    coordinate(path("center"), center[0])?;
                    coordinate(path("center"), center[1])?;
                    positive(path("radius"), *radius, "a radius in metres")?;
                }
                Region::Polygon { points } => {
                    validate_points(&path, points, 3)?;
                    if polygon_area(points).abs() <= 1e-12 {
                        return Err(Invalid::new(
                            path("points"),
                            "the polygon has no area: expected at least 3 points not on one line",
                        ));
                    }
                }
            }
        }
        let interval = |k: &'static str, v: &[f64; 2], what: &str| -> Result<(), Invalid> {
            let path = vec![N("goal"), I(i), N(k)];
            finite(path.clone(), v[0], what)?;
            finite(path.clone(), v[1], what)?;
            if v[0] > v[1] {
                return Err(Invalid::new(
                    path,
                    format!("[{}, {}]: expected [from, to] with from <= to", v[0], v[1]),
                ));
            }
            Ok(())
        };
        if let Some(t) = &self.time {
            interval("time", t, "seconds")?;
            if t[1] <= 0.0 {
                return Err(Invalid::new(
                    vec![N("goal"), I(i), N("time")],
                    format!(
                        "[{}, {}] s: the interval ends before the start (t = 0); times are s after the start",
                        t[0], t[1]
                    ),
                ));
            }
        }
        if let Some(v) = &self.velocity {
            interval("velocity", v, "m/s")?;
            if v[1] < 0.0 || v[0] > MAX_SPEED {
                return Err(Invalid::new(
                    vec![N("goal"), I(i), N("velocity")],
                    format!(
                        "[{}, {}] m/s: no speed in [0, {MAX_SPEED}] m/s lies in it",
                        v[0], v[1]
                    ),
                ));
            }
        }
        if let Some(o) = &self.orientation {
            interval("orientation", o, "radians")?;
        }
        Ok(())
    }
}

/// Whether the angle `a` lies in `[from, to]` read modulo 2 pi (both ends included, with a
/// tolerance of 1e-12 rad for round-off).
pub fn angle_within(a: f64, interval: [f64; 2]) -> bool {
    let [from, to] = interval;
    if !(a.is_finite() && from.is_finite() && to.is_finite()) {
        return false;
    }
    if to - from >= TAU {
        return true;
    }
    let d = (a - from).rem_euclid(TAU);
    d <= to - from + 1e-12 || d >= TAU - 1e-12
}

/// The distance of `a` from the interval `[from, to]` modulo 2 pi, rad (0 inside).
pub fn angle_distance(a: f64, interval: [f64; 2]) -> f64 {
    if angle_within(a, interval) {
        return 0.0;
    }
    let [from, to] = interval;
    let d = (a - from).rem_euclid(TAU);
    // Past `to` by d - (to - from), or before `from` by TAU - d.
    (d - (to - from)).min(TAU - d)
}

/// Whether `v` lies in `[from, to]` (both ends included).
pub fn value_within(v: f64, interval: [f64; 2]) -> bool {
    v >= interval[0] && v <= interval[1]
}

/// A goal position region.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum Region {
    /// An oriented rectangle (`shape = "box"`, or `"rectangle"` as CommonRoad names it).
    #[serde(alias = "rectangle")]
    Box {
        /// Centre, m.
        center: [f64; 2],
        /// `[length, width]`, m.
        size: [f64; 2],
        /// Heading of the length, rad.
        #[serde(default)]
        heading: f64,
    },
    /// A circle.
    Circle {
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
    /// A simple polygon, convex or not (a lanelet's outline), either orientation.
    Polygon {
        /// Vertices, m.
        points: Vec<[f64; 2]>,
    },
}

impl Region {
    /// Whether `p` lies in the region (the boundary counts as inside, with 1e-9 m for
    /// round-off).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        self.distance(p) <= 1e-9
    }

    /// The distance from `p` to the region, m (0 inside).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match self {
            Region::Box {
                center,
                size,
                heading,
            } => {
                let (c, s) = (heading.cos(), heading.sin());
                let d = [p[0] - center[0], p[1] - center[1]];
                let local = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
                let out = [
                    (local[0].abs() - size[0] / 2.0).max(0.0),
                    (local[1].abs() - size[1] / 2.0).max(0.0),
                ];
                out[0].hypot(out[1])
            }
            Region::Circle { center, radius } => {
                ((p[0] - center[0]).hypot(p[1] - center[1]) - radius).max(0.0)
            }
            Region::Polygon { points } => {
                if inside_polygon(points, p) {
                    0.0
                } else {
                    let n = points.len();
                    (0..n)
                        .map(|i| segment_distance(points[i], points[(i + 1) % n], p))
                        .fold(f64::INFINITY, f64::min)
                }
            }
        }
    }

    /// The region's centre (a polygon's: the centroid of its area).
    pub fn centre(&self) -> [f64; 2] {
        match self {
            Region::Box { center, .. } | Region::Circle { center, .. } => *center,
            Region::Polygon { points } => polygon_centroid(points),
        }
    }
}

/// Twice the signed area of a polygon (counter-clockwise positive).
pub(crate) fn polygon_area(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

fn polygon_centroid(pts: &[[f64; 2]]) -> [f64; 2] {
    let n = pts.len();
    let a2 = polygon_area(pts);
    if a2.abs() <= 1e-12 {
        let k = n.max(1) as f64;
        return [
            pts.iter().map(|p| p[0]).sum::<f64>() / k,
            pts.iter().map(|p| p[1]).sum::<f64>() / k,
        ];
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        let cross = a[0] * b[1] - b[0] * a[1];
        cx += (a[0] + b[0]) * cross;
        cy += (a[1] + b[1]) * cross;
    }
    [cx / (3.0 * a2), cy / (3.0 * a2)]
}

/// The even-odd rule: whether `p` is inside the polygon (points on an edge may go either way;
/// [`Region::distance`] counts them in by the edge distance); nothing is inside no points.
/// The one point-in-polygon test (the plan figure's clearances use it too).
pub(crate) fn inside_polygon(pts: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = pts.len();
    if n == 0 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (pts[i], pts[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// The distance from `p` to the segment `a`-`b` (a point when they coincide): the one such
/// formula (the plan figure's clearances use it too).
pub(crate) fn segment_distance(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let s = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a[0] + s * d[0] - p[0]).hypot(a[1] + s * d[1] - p[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_read_modulo_a_full_turn() {
        assert!(angle_within(-3.0, [3.0, 3.5]));
        assert!(angle_within(3.2, [3.0, 3.5]));
        assert!(!angle_within(2.9, [3.0, 3.5]));
        assert!(angle_within(-0.7, [-0.81, -0.64]));
        assert!(!angle_within(-0.32, [-0.81, -0.64]));
        assert!((angle_distance(-0.32, [-0.81, -0.64]) - 0.32).abs() < 1e-12);
        assert!((angle_distance(-1.0, [-0.81, -0.64]) - 0.19).abs() < 1e-12);
        assert!(angle_within(1.0, [0.0, 7.0]));
    }

    #[test]
    fn regions_against_hand_geometry() {
        let b = Region::Box {
            center: [10.0, 0.0],
            size: [4.0, 2.0],
            heading: std::f64::consts::FRAC_PI_2,
        };
        // Rotated a quarter turn: 2 m across x, 4 m along y.
        assert!(b.contains([10.9, 1.9]));
        assert!(!b.contains([11.5, 0.0]));
        assert!((b.distance([11.5, 0.0]) - 0.5).abs() < 1e-12);
        assert!((b.distance([12.0, 3.0]) - 2f64.sqrt()).abs() < 1e-12);
        // An L-shaped (non-convex) polygon: the notch is outside.
        let l = Region::Polygon {
            points: vec![
                [0.0, 0.0],
                [4.0, 0.0],
                [4.0, 1.0],
                [1.0, 1.0],
                [1.0, 4.0],
                [0.0, 4.0],
            ],
        };
        assert!(l.contains([0.5, 3.0]));
        assert!(l.contains([3.0, 0.5]));
        assert!(!l.contains([3.0, 3.0]));
        assert!((l.distance([3.0, 3.0]) - 2.0).abs() < 1e-12);
        assert!(l.contains([4.0, 0.5]), "an edge point is inside");
        let c = Region::Circle {
            center: [0.0, 0.0],
            radius: 2.0,
        };
        assert!(c.contains([2.0, 0.0]));
        assert!((c.distance([3.0, 4.0]) - 3.0).abs() < 1e-12);
        // The centroid of the L: area 7, by its two rectangles.
        let cen = l.centre();
        let expect = [(4.0 * 2.0 + 3.0 * 0.5) / 7.0, (4.0 * 0.5 + 3.0 * 2.5) / 7.0];
        assert!((cen[0] - expect[0]).abs() < 1e-12 && (cen[1] - expect[1]).abs() < 1e-12);
    }
}
