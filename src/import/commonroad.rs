//! CommonRoad XML (formats 2018b and 2020a): import of a scenario and its planning problem,
//! and export of a plan as a CommonRoad solution.
//!
//! Import: lanelets become road boundaries ([`super::road`]: same-direction neighbours from
//! `adjacentLeft` / `adjacentRight` with `drivingDir="same"`), static obstacles fixed shapes,
//! dynamic obstacles moving shapes with their state lists (2018b `<obstacle>` with `<role>`,
//! 2020a `<staticObstacle>` / `<dynamicObstacle>`; rectangles, circles, polygons, a
//! non-convex polygon as the convex pieces that cover exactly it, a shape group as its every
//! member; a set-based prediction's `<occupancySet>` as one obstacle per occupancy over its
//! time interval), the
//! planning problem's initial state the start, every goal state an alternative of the
//! scenario's `[[goal]]` (lanelet goals as the lanelets' outlines; times as s after the initial
//! time step) and the first goal's region the final target. Road boundaries are the edges of
//! the road ahead ([`road::road_ahead`]). Every
//! element the import does not interpret is listed by path and count in
//! [`Source::unsupported`] (and printed by `primo import`), never dropped silently.
//!
//! Times: CommonRoad counts time steps of `timeStepSize`; the plan's `t = 0` is the planning
//! problem's initial time step, and the scenario's `dt` is the file's step size, so that plan
//! sample `k` is time step `initial + k` of the solution.
//!
//! The sequence: the user's (`type:duration,...`), or the import's proposals, written as the
//! candidates of a `sequence = "auto"` selection (one proposal: a plain `[[sequence]]`):
//! - along the route ([`road::route`]: successors and same-direction neighbours from the start
//!   lanelet to a goal lanelet) with targets on its reference line (the centre lines), split
//!   into pieces of at most [`PIECE_DURATION`] and as one piece per lane change
//!   (`proposal_on_route`);
//! - seen from the start: the final target the goal region's centre for a shape; for a goal
//!   given as lanelets, the point of their centre lines nearest to where the start speed along
//!   the start heading would carry the vehicle by the middle of the goal's time interval; a
//!   turn where the goal lanelet's direction differs from the start heading by 45 degrees or
//!   more, a lane change where the goal lies [`LANE_CHANGE_OFFSET`] or more to a side, lane
//!   keeping otherwise (the library's speed class by the start speed).
//!
//! Where the goal has no position and its speed interval (if any) starts at
//! [`STOP_GOAL_SPEED`] or below, stops (lane keeping to a point of the lane ahead, standing
//! there till the goal time) follow as a second stage, planned only when no proposal is
//! accepted (`stop_on_route`: [`STOP_DECELERATIONS`]); the import writes [`Limits::forward`].
//!
//! With [`Search::Wide`] ([`import_with`]) the second stage has more candidates, planned only
//! when no proposal is accepted: more durations and end speeds along the route and lane changes
//! to either side, pruned by reachability, at most [`MAX_IMPORT_CANDIDATES`] in all.
//!
//! Intermediate targets of a user sequence follow the chain of the types' mean goals
//! (along-track part scaled to the duration and start speed), shifted linearly in time so
//! that the chain ends at the final target.

use super::road::{self, Lanelet};
use super::{read_text, ImportError};
use crate::model::library::Library;
use crate::scenario::{
    Candidate, GoalState, Limits, Obstacle, Region, Scenario, Select, SequenceEntry, Source,
    SourceKind, StartState, Vehicle,
};
use roxmltree::Node;
use std::collections::BTreeMap;
use std::path::Path;

/// Lateral offset of the goal from the start's line of travel that makes a proposed sequence a
/// lane change, m (half a 3.5 m lane).
pub const LANE_CHANGE_OFFSET: f64 = 1.75;

/// The ego vehicle's footprint: CommonRoad's vehicle type 2 (BMW 320i), length and width, m.
pub const EGO_SIZE: [f64; 2] = [4.508, 1.610];

/// CommonRoad's `a_max` of its vehicle parameters (all three vehicle types), m/s^2: the hard
/// limit its point-mass model checks a solution against.
pub const EGO_ACCEL: f64 = 11.5;

/// The acceleration limit an imported scenario's plans keep, m/s^2: about half the vehicle's
/// [`EGO_ACCEL`], a level passengers accept. CommonRoad's point-mass check reconstructs one
/// constant input per time step and needs it to reproduce the next state within 0.02 m and
/// 0.02 m/s; before the limit held between the samples a plan peaking at 11.27 m/s^2 of 11.5
/// on its samples failed it (the acceleration peaked above 11.5 between them), while now
/// DEU_A99-1's plan, kept within 11.5 there, passes. Lower, comfort-level values (3-5 m/s^2,
/// ISO 15622's range) leave plans that start beside a road boundary unable to clear it: the
/// shipped USA_Peach-4_8 turn from standstill needs 6. `primo import commonroad --accel`
/// overrides it.
pub const IMPORT_ACCEL: f64 = 6.0;

/// The vehicle's own acceleration limit an imported scenario writes (`[vehicle] max_accel`),
/// m/s^2: a request no plan keeps [`IMPORT_ACCEL`] for is planned within this one instead (the
/// plan says so). [`EGO_ACCEL`] itself: the limit holds between the samples too
/// ([`crate::scenario::Limits::between_samples`]), so the constant input CommonRoad's
/// point-mass check reconstructs per time step (a weighted mean of the acceleration over the
/// step) keeps it as well.
pub const IMPORT_MAX_ACCEL: f64 = EGO_ACCEL;

/// Parses `type:duration,...` (durations in seconds).
pub fn parse_sequence(s: &str) -> Result<Vec<(String, f64)>, String> {
    s.split(',')
        .map(|item| {
            let (ty, d) = item.split_once(':').ok_or_else(|| {
                format!("--sequence: {item:?}: expected type:duration, e.g. lane_keep:4")
            })?;
            let d: f64 = d
                .trim()
                .parse()
                .map_err(|_| format!("--sequence: {item:?}: {d:?} is not a duration in seconds"))?;
            if !(d.is_finite() && d > 0.0) {
                return Err(format!(
                    "--sequence: {item:?}: expected a positive duration"
                ));
            }
            Ok((ty.trim().to_string(), d))
        })
        .collect()
}

/// The file being read, for error messages and the list of what was not imported.
struct Reader {
    file: String,
    unsupported: BTreeMap<String, usize>,
}

fn children<'a, 'i>(n: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children().filter(|c| c.is_element())
}

fn child<'a, 'i>(n: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    children(n).find(|c| c.tag_name().name() == name)
}

impl Reader {
    fn error(&self, at: &str, problem: impl Into<String>) -> ImportError {
        ImportError::Format {
            file: self.file.clone(),
            at: Some(at.into()),
            problem: problem.into(),
        }
    }

    /// Notes the children of `n` (at `path`) whose names are not in `known`.
    fn note_unknown(&mut self, n: Node, path: &str, known: &[&str]) {
        self.note_unknown_why(n, path, known, "");
    }

    /// The same, with a remark after each path.
    fn note_unknown_why(&mut self, n: Node, path: &str, known: &[&str], why: &str) {
        for c in children(n) {
            let name = c.tag_name().name();
            if !known.contains(&name) {
                *self
                    .unsupported
                    .entry(format!("{path}/{name}{why}"))
                    .or_default() += 1;
            }
        }
    }

    fn note(&mut self, what: String) {
        *self.unsupported.entry(what).or_default() += 1;
    }

    fn number(&self, n: Node, at: &str) -> Result<f64, ImportError> {
        let text = n.text().unwrap_or("").trim();
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(at, format!("{text:?} is not a finite number"))),
        }
    }

    fn field(&self, n: Node, name: &str, at: &str) -> Result<f64, ImportError> {
        let c = child(n, name).ok_or_else(|| self.error(at, format!("no <{name}>")))?;
        self.number(c, &format!("{at}/{name}"))
    }

    /// An `<exact>` value, or the middle of `<intervalStart>` / `<intervalEnd>`.
    fn value(&self, n: Node, at: &str) -> Result<f64, ImportError> {
        if let Some(e) = child(n, "exact") {
            return self.number(e, &format!("{at}/exact"));
        }
        let a = self.field(n, "intervalStart", at)?;
        let b = self.field(n, "intervalEnd", at)?;
        Ok((a + b) / 2.0)
    }

    fn point(&self, n: Node, at: &str) -> Result<[f64; 2], ImportError> {
        Ok([self.field(n, "x", at)?, self.field(n, "y", at)?])
    }

    /// The centre of a `<position>`: a point, or the centre of its first shape.
    fn position(&mut self, n: Node, at: &str) -> Result<[f64; 2], ImportError> {
        if let Some(p) = child(n, "point") {
            return self.point(p, &format!("{at}/point"));
        }
        for name in ["rectangle", "circle"] {
            if let Some(s) = child(n, name) {
                return match child(s, "center") {
                    Some(c) => self.point(c, &format!("{at}/{name}/center")),
                    None => Ok([0.0, 0.0]),
                };
            }
        }
        if let Some(s) = child(n, "polygon") {
            let pts = self.points(s, &format!("{at}/polygon"))?;
            let k = pts.len().max(1) as f64;
            return Ok([
                pts.iter().map(|p| p[0]).sum::<f64>() / k,
                pts.iter().map(|p| p[1]).sum::<f64>() / k,
            ]);
        }
        Err(self.error(at, "expected a <point>, <rectangle>, <circle> or <polygon>"))
    }

    fn points(&self, n: Node, at: &str) -> Result<Vec<[f64; 2]>, ImportError> {
        children(n)
            .filter(|c| c.tag_name().name() == "point")
            .map(|c| self.point(c, &format!("{at}/point")))
            .collect()
    }

    /// An `<exact>` value as `[v, v]`, or `[<intervalStart>, <intervalEnd>]`.
    fn interval(&self, n: Node, at: &str) -> Result<[f64; 2], ImportError> {
        if let Some(e) = child(n, "exact") {
            let v = self.number(e, &format!("{at}/exact"))?;
            return Ok([v, v]);
        }
        Ok([
            self.field(n, "intervalStart", at)?,
            self.field(n, "intervalEnd", at)?,
        ])
    }

    /// Goal state `k` of the planning problem: every part, times as s after the initial time
    /// step `t0` (steps of `dt`), lanelets as their outlines.
    fn goal_state(
        &mut self,
        g: Node,
        k: usize,
        t0: f64,
        dt: f64,
        lanelets: &[Lanelet],
    ) -> Result<GoalState, ImportError> {
        let at = format!("planningProblem/goalState[{k}]");
        let mut out = GoalState::new();
        if let Some(n) = child(g, "time") {
            let steps = self.interval(n, &format!("{at}/time"))?;
            let s = |step: f64| ((step - t0) * dt * 1e9).round() / 1e9;
            out.time = Some([s(steps[0]), s(steps[1])]);
        }
        if let Some(n) = child(g, "velocity") {
            out.velocity = Some(self.interval(n, &format!("{at}/velocity"))?);
        }
        if let Some(n) = child(g, "orientation") {
            out.orientation = Some(self.interval(n, &format!("{at}/orientation"))?);
        }
        if let Some(pos) = child(g, "position") {
            let pat = format!("{at}/position");
            for c in children(pos) {
                let sat = format!("{pat}/{}", c.tag_name().name());
                let centre = |r: &Self| -> Result<[f64; 2], ImportError> {
                    match child(c, "center") {
                        Some(p) => r.point(p, &format!("{sat}/center")),
                        None => Ok([0.0, 0.0]),
                    }
                };
                match c.tag_name().name() {
                    "rectangle" => out.position.push(Region::Box {
                        center: centre(self)?,
                        size: [
                            self.field(c, "length", &sat)?,
                            self.field(c, "width", &sat)?,
                        ],
                        heading: match child(c, "orientation") {
                            Some(o) => self.number(o, &format!("{sat}/orientation"))?,
                            None => 0.0,
                        },
                    }),
                    "circle" => out.position.push(Region::Circle {
                        center: centre(self)?,
                        radius: self.field(c, "radius", &sat)?,
                    }),
                    "polygon" => out.position.push(Region::Polygon {
                        points: self.points(c, &sat)?,
                    }),
                    "lanelet" => {
                        let id: i64 = c
                            .attribute("ref")
                            .and_then(|v| v.parse().ok())
                            .ok_or_else(|| self.error(&sat, "no integer ref"))?;
                        let l = lanelets.iter().find(|l| l.id == id).ok_or_else(|| {
                            self.error(&sat, format!("goal lanelet {id} is not in the file"))
                        })?;
                        let mut points = l.left.clone();
                        points.extend(l.right.iter().rev());
                        out.position.push(Region::Polygon { points });
                        out.lanelets.push(id);
                    }
                    "point" => {
                        // A point has no area: a plan meets it only by chance, and CommonRoad's
                        // `Position` of a point is not a goal shape it checks.
                        return Err(self.error(
                            &sat,
                            "a goal position given as a bare point (no area); expected a rectangle, circle, polygon or lanelet",
                        ));
                    }
                    other => {
                        return Err(self.error(
                            &pat,
                            format!("<{other}>: expected a rectangle, circle, polygon or lanelet"),
                        ))
                    }
                }
            }
        }
        Ok(out)
    }

    /// A state: position, orientation, time step.
    fn state(&mut self, n: Node, at: &str) -> Result<([f64; 2], f64, f64), ImportError> {
        let pos = child(n, "position").ok_or_else(|| self.error(at, "no <position>"))?;
        let p = self.position(pos, &format!("{at}/position"))?;
        let o = child(n, "orientation").ok_or_else(|| self.error(at, "no <orientation>"))?;
        let o = self.value(o, &format!("{at}/orientation"))?;
        let t = child(n, "time").ok_or_else(|| self.error(at, "no <time>"))?;
        let t = self.value(t, &format!("{at}/time"))?;
        Ok((p, o, t))
    }

    fn lanelet(&mut self, n: Node) -> Result<Lanelet, ImportError> {
        let id: i64 = n
            .attribute("id")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| self.error("lanelet", "no integer id"))?;
        let at = format!("lanelet {id}");
        self.note_unknown(
            n,
            "lanelet",
            &[
                "leftBound",
                "rightBound",
                "adjacentLeft",
                "adjacentRight",
                "successor",
                "predecessor",
            ],
        );
        let mut bound = |name: &str| -> Result<Vec<[f64; 2]>, ImportError> {
            let b = child(n, name).ok_or_else(|| self.error(&at, format!("no <{name}>")))?;
            self.note_unknown(b, &format!("lanelet/{name}"), &["point"]);
            self.points(b, &format!("{at}/{name}"))
        };
        let left = bound("leftBound")?;
        let right = bound("rightBound")?;
        let same = |name: &str| {
            child(n, name)
                .filter(|a| a.attribute("drivingDir") == Some("same"))
                .and_then(|a| a.attribute("ref"))
                .and_then(|r| r.parse().ok())
        };
        let refs = |name: &str| -> Vec<i64> {
            children(n)
                .filter(|c| c.tag_name().name() == name)
                .filter_map(|c| c.attribute("ref").and_then(|r| r.parse().ok()))
                .collect()
        };
        Ok(Lanelet {
            id,
            left,
            right,
            left_same: same("adjacentLeft"),
            right_same: same("adjacentRight"),
            oncoming: ["adjacentLeft", "adjacentRight"]
                .into_iter()
                .filter_map(|name| {
                    child(n, name)
                        .filter(|a| a.attribute("drivingDir") == Some("opposite"))
                        .and_then(|a| a.attribute("ref"))
                        .and_then(|r| r.parse().ok())
                })
                .collect(),
            successors: refs("successor"),
            predecessors: refs("predecessor"),
        })
    }

    /// An obstacle's shapes in its own frame (a shape group's every member, the second and
    /// later named `"{id} part {k}"`; a non-convex polygon as convex pieces, the second and
    /// later named `"... piece {k}"`); empty (noted) where none can be imported.
    fn shapes(&mut self, n: Node, id: &str, at: &str) -> Result<Vec<Obstacle>, ImportError> {
        let Some(shape) = child(n, "shape") else {
            return Err(self.error(at, "no <shape>"));
        };
        let members: Vec<Node> = children(shape).collect();
        if members.is_empty() {
            return Err(self.error(at, "an empty <shape>"));
        }
        let mut out = vec![];
        for (k, s) in members.into_iter().enumerate() {
            let id = if k == 0 {
                id.to_string()
            } else {
                format!("{id} part {}", k + 1)
            };
            let sat = format!("{at}/shape/{}", s.tag_name().name());
            out.extend(self.one_shape(s, &id, &sat)?);
        }
        Ok(out)
    }

    /// One member of a `<shape>`: a rectangle, circle or polygon, a non-convex polygon as the
    /// convex pieces that cover exactly it ([`road::convex_pieces`]; one that is not simple,
    /// or whose pieces are not, by its convex hull, which holds it, noted); empty (noted)
    /// where it cannot be imported (a polygon without area, another shape).
    fn one_shape(&mut self, s: Node, id: &str, sat: &str) -> Result<Vec<Obstacle>, ImportError> {
        let centre = |r: &Self| -> Result<[f64; 2], ImportError> {
            match child(s, "center") {
                Some(c) => r.point(c, &format!("{sat}/center")),
                None => Ok([0.0, 0.0]),
            }
        };
        Ok(match s.tag_name().name() {
            "rectangle" => vec![Obstacle::oriented_box(
                id,
                centre(self)?,
                [self.field(s, "length", sat)?, self.field(s, "width", sat)?],
                match child(s, "orientation") {
                    Some(o) => self.number(o, &format!("{sat}/orientation"))?,
                    None => 0.0,
                },
            )],
            "circle" => vec![Obstacle::circle(
                id,
                centre(self)?,
                self.field(s, "radius", sat)?,
            )],
            "polygon" => {
                let points = self.points(s, sat)?;
                if crate::scenario::is_convex(&points) {
                    return Ok(vec![Obstacle::polygon(id, points)]);
                }
                let pieces = match road::convex_pieces(&points) {
                    Some(p) => p,
                    None => {
                        let hull = road::convex_hull(&points);
                        if hull.len() < 3 {
                            self.note("obstacle/shape/polygon (without area)".into());
                            return Ok(vec![]);
                        }
                        self.note(
                            "obstacle/shape/polygon (not simple: its convex hull is used)".into(),
                        );
                        vec![hull]
                    }
                };
                pieces
                    .into_iter()
                    .enumerate()
                    .map(|(k, q)| {
                        let id = if k == 0 {
                            id.to_string()
                        } else {
                            format!("{id} piece {}", k + 1)
                        };
                        Obstacle::polygon(id, q)
                    })
                    .collect()
            }
            other => {
                self.note(format!("obstacle/shape/{other}"));
                vec![]
            }
        })
    }
}

/// Moves a shape given in its own frame to the pose `(p, heading)` (static obstacles).
fn placed(o: Obstacle, p: [f64; 2], h: f64) -> Obstacle {
    let (c, s) = (h.cos(), h.sin());
    let tf = |q: [f64; 2]| [p[0] + c * q[0] - s * q[1], p[1] + s * q[0] + c * q[1]];
    match o {
        Obstacle::Box {
            id,
            center,
            size,
            heading,
            ..
        } => Obstacle::oriented_box(id, tf(center), size, heading + h),
        Obstacle::Circle {
            id, center, radius, ..
        } => Obstacle::circle(id, tf(center), radius),
        Obstacle::Polygon { id, points, .. } => {
            Obstacle::polygon(id, points.into_iter().map(tf).collect())
        }
        other => other,
    }
}

/// The nearest point to `q` on the polyline `p`.
fn nearest_on(p: &[[f64; 2]], q: [f64; 2]) -> [f64; 2] {
    let mut best = (f64::INFINITY, p[0]);
    for w in p.windows(2) {
        let d = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        let s = if l2 > 0.0 {
            (((q[0] - w[0][0]) * d[0] + (q[1] - w[0][1]) * d[1]) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let c = [w[0][0] + s * d[0], w[0][1] + s * d[1]];
        let dist = (c[0] - q[0]).hypot(c[1] - q[1]);
        if dist < best.0 {
            best = (dist, c);
        }
    }
    best.1
}

/// The goal region of a planning problem.
struct Goal {
    /// Time step interval.
    steps: [f64; 2],
    /// A shape's centre, or none for a lanelet goal.
    centre: Option<[f64; 2]>,
    /// Goal lanelets.
    lanelets: Vec<i64>,
}

/// The error of a file that is not XML.
fn not_xml(file: &str, e: roxmltree::Error) -> ImportError {
    ImportError::Format {
        file: file.to_string(),
        at: None,
        problem: format!("not XML: {e}"),
    }
}

/// The ids of the planning problems in the CommonRoad file `file`, in the file's order.
pub fn problem_ids(file: &Path) -> Result<Vec<u64>, ImportError> {
    let name = file.display().to_string();
    let text = read_text(file)?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| not_xml(&name, e))?;
    children(doc.root_element())
        .filter(|c| c.tag_name().name() == "planningProblem")
        .map(|p| {
            p.attribute("id")
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| ImportError::Format {
                    file: name.clone(),
                    at: Some("planningProblem".into()),
                    problem: "no integer id".into(),
                })
        })
        .collect()
}

/// Imports the CommonRoad file `file` (XML, gzipped when its name ends in `.gz`) with its
/// planning problem `problem` (default: the first), the sequence `sequence` (`(type,
/// duration)`; default: proposed), checking the types against `lib`.
pub fn import(
    file: &Path,
    sequence: Option<&[(String, f64)]>,
    problem: Option<u64>,
    lib: &Library,
) -> Result<Scenario, ImportError> {
    import_with(file, sequence, problem, Search::Proposals, lib)
}

/// How widely an import searches for the sequence (without a user sequence).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum Search {
    /// The proposals along the route and the one seen from the start, then (a second stage,
    /// where the goal has no position) the stops: what the 10 Hz budget affords (the
    /// benchmark's slowest problem 109-141 ms).
    #[default]
    Proposals,
    /// The proposals, then, when none of them is accepted, a second stage (the stops, the
    /// route proposals at more durations and end speeds, lane changes to either side), pruned
    /// by reachability (the targets within reach of [`IMPORT_MAX_ACCEL`]), at
    /// most [`MAX_IMPORT_CANDIDATES`] in all. A problem that no proposal solves then plans
    /// every candidate of the second stage (on the benchmark up to 424 ms, DEU_Ffb-2_2_S-1).
    Wide,
}

/// [`import`] with the search `search`.
pub fn import_with(
    file: &Path,
    sequence: Option<&[(String, f64)]>,
    problem: Option<u64>,
    search: Search,
    lib: &Library,
) -> Result<Scenario, ImportError> {
    let text = read_text(file)?;
    import_text(
        &file.display().to_string(),
        &text,
        sequence,
        problem,
        search,
        lib,
    )
}

/// [`import_with`] of a CommonRoad document held in memory (as commonroad-io's writer makes
/// it: the Python bindings' `primo.commonroad`); `name` names it in errors.
pub fn import_text(
    name: &str,
    text: &str,
    sequence: Option<&[(String, f64)]>,
    problem: Option<u64>,
    search: Search,
    lib: &Library,
) -> Result<Scenario, ImportError> {
    let name = name.to_string();
    let doc = roxmltree::Document::parse(text).map_err(|e| not_xml(&name, e))?;
    let root = doc.root_element();
    let mut r = Reader {
        file: name.clone(),
        unsupported: BTreeMap::new(),
    };
    if root.tag_name().name() != "commonRoad" {
        return Err(r.error(
            root.tag_name().name(),
            "expected a <commonRoad> root element",
        ));
    }
    let version = root
        .attribute("commonRoadVersion")
        .unwrap_or("")
        .to_string();
    if !["2018b", "2020a"].contains(&version.as_str()) {
        return Err(r.error(
            "commonRoad",
            format!("commonRoadVersion {version:?}: expected 2018b or 2020a"),
        ));
    }
    let benchmark = root
        .attribute("benchmarkID")
        .ok_or_else(|| r.error("commonRoad", "no benchmarkID"))?
        .to_string();
    let dt: f64 = root
        .attribute("timeStepSize")
        .and_then(|v| v.parse().ok())
        .filter(|v: &f64| v.is_finite() && *v > 0.0)
        .ok_or_else(|| r.error("commonRoad", "no positive timeStepSize"))?;

    // The planning problem.
    let problems: Vec<Node> = children(root)
        .filter(|c| c.tag_name().name() == "planningProblem")
        .collect();
    let ids: Vec<String> = problems
        .iter()
        .map(|p| p.attribute("id").unwrap_or("?").to_string())
        .collect();
    let pp = match problem {
        Some(id) => problems
            .iter()
            .find(|p| p.attribute("id").and_then(|v| v.parse::<u64>().ok()) == Some(id))
            .copied(),
        None => problems.first().copied(),
    }
    .ok_or_else(|| ImportError::NotFound {
        what: format!(
            "planning problem {}",
            problem.map_or("(any)".into(), |p| p.to_string())
        ),
        known: format!("{name} has {}", ids.join(", ")),
    })?;
    let pp_id: u64 = pp
        .attribute("id")
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| r.error("planningProblem", "no integer id"))?;
    if problems.len() > 1 {
        r.note(format!(
            "planningProblem (more than one: {pp_id} is imported)"
        ));
    }
    let init =
        child(pp, "initialState").ok_or_else(|| r.error("planningProblem", "no <initialState>"))?;
    r.note_unknown(
        init,
        "planningProblem/initialState",
        &[
            "position",
            "orientation",
            "time",
            "velocity",
            "yawRate",
            "slipAngle",
            "acceleration",
        ],
    );
    let (p0, heading, t0) = r.state(init, "planningProblem/initialState")?;
    let speed = match child(init, "velocity") {
        Some(v) => r.value(v, "planningProblem/initialState/velocity")?,
        None => return Err(r.error("planningProblem/initialState", "no <velocity>")),
    };
    let goals: Vec<Node> = children(pp)
        .filter(|c| c.tag_name().name() == "goalState")
        .collect();
    let g = *goals
        .first()
        .ok_or_else(|| r.error("planningProblem", "no <goalState>"))?;
    for g in &goals {
        r.note_unknown(
            *g,
            "planningProblem/goalState",
            &["position", "time", "velocity", "orientation"],
        );
    }
    let gt = child(g, "time").ok_or_else(|| r.error("planningProblem/goalState", "no <time>"))?;
    let steps = [
        r.field(gt, "intervalStart", "planningProblem/goalState/time")?,
        r.field(gt, "intervalEnd", "planningProblem/goalState/time")?,
    ];
    let goal = match child(g, "position") {
        None => Goal {
            steps,
            centre: None,
            lanelets: vec![],
        },
        Some(pos) => {
            let lanelets: Vec<i64> = children(pos)
                .filter(|c| c.tag_name().name() == "lanelet")
                .filter_map(|c| c.attribute("ref").and_then(|v| v.parse().ok()))
                .collect();
            let centre = if lanelets.is_empty() {
                Some(r.position(pos, "planningProblem/goalState/position")?)
            } else {
                None
            };
            Goal {
                steps,
                centre,
                lanelets,
            }
        }
    };

    // Lanelets and obstacles.
    let mut lanelets = vec![];
    let mut obstacles = vec![];
    for n in children(root) {
        match n.tag_name().name() {
            "lanelet" => lanelets.push(r.lanelet(n)?),
            "planningProblem" => {}
            tag @ ("obstacle" | "staticObstacle" | "dynamicObstacle") => {
                let oid = n.attribute("id").unwrap_or("?").to_string();
                let at = format!("{tag} {oid}");
                let dynamic = match tag {
                    "obstacle" => {
                        r.note_unknown(
                            n,
                            "obstacle",
                            &[
                                "role",
                                "type",
                                "shape",
                                "initialState",
                                "trajectory",
                                "occupancySet",
                            ],
                        );
                        child(n, "role").and_then(|c| c.text()).map(str::trim) == Some("dynamic")
                    }
                    "dynamicObstacle" => {
                        r.note_unknown(
                            n,
                            tag,
                            &[
                                "type",
                                "shape",
                                "initialState",
                                "trajectory",
                                "occupancySet",
                            ],
                        );
                        true
                    }
                    _ => {
                        r.note_unknown(n, tag, &["type", "shape", "initialState"]);
                        false
                    }
                };
                let kind = child(n, "type")
                    .and_then(|c| c.text())
                    .unwrap_or("obstacle")
                    .trim()
                    .to_string();
                let id = format!("{kind} {oid}");
                let shapes = r.shapes(n, &id, &at)?;
                if shapes.is_empty() {
                    continue;
                }
                let init =
                    child(n, "initialState").ok_or_else(|| r.error(&at, "no <initialState>"))?;
                r.note_unknown_why(
                    init,
                    &format!("{tag}/initialState"),
                    &["position", "orientation", "time"],
                    " (implied by the poses)",
                );
                let (p, h, t) = r.state(init, &format!("{at}/initialState"))?;
                if !dynamic {
                    obstacles.extend(shapes.into_iter().map(|o| placed(o, p, h)));
                    continue;
                }
                let mut traj = vec![[(t - t0) * dt, p[0], p[1], h]];
                if let Some(tr) = child(n, "trajectory") {
                    for (k, s) in children(tr).enumerate() {
                        r.note_unknown_why(
                            s,
                            &format!("{tag}/trajectory/state"),
                            &["position", "orientation", "time"],
                            " (implied by the poses)",
                        );
                        let (p, h, t) = r.state(s, &format!("{at}/trajectory/state[{k}]"))?;
                        traj.push([(t - t0) * dt, p[0], p[1], h]);
                    }
                } else if let Some(set) = child(n, "occupancySet") {
                    // A set-based prediction: each occupancy is an obstacle of its own, in the
                    // scenario frame, that exists over its time interval (an exact step: the
                    // half step either side), as exactly as the obstacles' own shapes.
                    for (k, o) in children(set)
                        .filter(|c| c.tag_name().name() == "occupancy")
                        .enumerate()
                    {
                        let oat = format!("{at}/occupancySet/occupancy[{k}]");
                        let parts = r.shapes(o, &format!("{id} occupancy {k}"), &oat)?;
                        let time = child(o, "time").ok_or_else(|| r.error(&oat, "no <time>"))?;
                        let [a, b] = r.interval(time, &format!("{oat}/time"))?;
                        let (a, b) = if a == b { (a - 0.5, b + 0.5) } else { (a, b) };
                        if b < a {
                            return Err(r.error(
                                &format!("{oat}/time"),
                                format!("intervalStart {a} is after intervalEnd {b}"),
                            ));
                        }
                        let s = |step: f64| (((step - t0) * dt).max(0.0) * 1e9).round() / 1e9;
                        // Wholly before the planning problem's initial time: never met.
                        if s(b) <= s(a) {
                            continue;
                        }
                        for mut part in parts {
                            *part.trajectory_mut() =
                                vec![[s(a), 0.0, 0.0, 0.0], [s(b), 0.0, 0.0, 0.0]];
                            obstacles.push(part);
                        }
                    }
                }
                traj.sort_by(|a, b| a[0].total_cmp(&b[0]));
                traj.dedup_by(|a, b| a[0] == b[0]);
                // Round times to the step grid (no round-off tails in the file).
                for q in &mut traj {
                    q[0] = (q[0] * 1e9).round() / 1e9;
                }
                for mut part in shapes {
                    *part.trajectory_mut() = traj.clone();
                    obstacles.push(part);
                }
            }
            other => r.note(other.to_string()),
        }
    }

    let goal_states = goals
        .iter()
        .enumerate()
        .map(|(k, g)| r.goal_state(*g, k, t0, dt, &lanelets))
        .collect::<Result<Vec<_>, _>>()?;

    // The final target and the sequence.
    let dir = [heading.cos(), heading.sin()];
    let t_goal = (((goal.steps[0] + goal.steps[1]) / 2.0 - t0) * dt * 1e9).round() / 1e9;
    let total: f64 = match sequence {
        Some(s) => s.iter().map(|e| e.1).sum(),
        None => t_goal,
    };
    if !(total.is_finite() && total > 0.0) {
        return Err(ImportError::Unusable(format!(
            "{name}: the goal's time interval (steps {}-{}) is not after the initial time step {t0}; give --sequence",
            goal.steps[0], goal.steps[1]
        )));
    }
    // Without a user sequence, the proposals along the route (pieces of at most
    // PIECE_DURATION, and one piece per lane change) are candidates beside the proposal seen
    // from the start.
    // A goal time interval of LATE_END or more is also tried ending at LATE_FRACTION of it.
    let t_late =
        ((goal.steps[0] + LATE_FRACTION * (goal.steps[1] - goal.steps[0]) - t0).round() * dt * 1e9)
            .round()
            / 1e9;
    let mut ends = vec![t_goal];
    if (goal.steps[1] - goal.steps[0]) * dt >= LATE_END && t_late > t_goal + dt {
        ends.push(t_late);
    }
    let routed: Vec<Vec<SequenceEntry>> = match sequence {
        Some(_) => vec![],
        None => ends
            .iter()
            .flat_map(|&t_end| {
                [
                    (t_end, PIECE_DURATION, false),
                    (t_end, f64::INFINITY, false),
                    (t_end, PIECE_DURATION, true),
                ]
            })
            .filter_map(|(t_end, piece, split_turns)| {
                proposal_on_route(
                    &lanelets,
                    &goal,
                    goal_states.first(),
                    [p0[0], p0[1], heading],
                    speed,
                    t_end,
                    dt,
                    piece,
                    split_turns,
                    None,
                    lib,
                )
            })
            .collect(),
    };
    let entries = {
        let ahead = [
            p0[0] + speed * total * dir[0],
            p0[1] + speed * total * dir[1],
        ];
        let goal_lanelets: Vec<&Lanelet> = lanelets
            .iter()
            .filter(|l| goal.lanelets.contains(&l.id))
            .collect();
        if goal_lanelets.len() < goal.lanelets.len() {
            return Err(r.error(
                "planningProblem/goalState/position",
                format!("a goal lanelet of {:?} is not in the file", goal.lanelets),
            ));
        }
        let (target, goal_dir) = match goal.centre {
            Some(c) => (c, None),
            None if goal_lanelets.is_empty() => (ahead, None),
            None => {
                let mut best = (f64::INFINITY, ahead, 0.0);
                for l in &goal_lanelets {
                    let q = nearest_on(&l.centre(), ahead);
                    let d = (q[0] - ahead[0]).hypot(q[1] - ahead[1]);
                    if d < best.0 {
                        best = (d, q, l.direction_at(q));
                    }
                }
                (best.1, Some(best.2))
            }
        };
        let rel = [target[0] - p0[0], target[1] - p0[1]];
        let local = [
            rel[0] * dir[0] + rel[1] * dir[1],
            -rel[0] * dir[1] + rel[1] * dir[0],
        ];
        let plan_seq: Vec<(String, f64)> = match sequence {
            Some(s) => s.to_vec(),
            None => {
                let turn = goal_dir.map(|d| {
                    let x = d - heading;
                    x.sin().atan2(x.cos())
                });
                let ty = match turn {
                    Some(a) if a >= std::f64::consts::FRAC_PI_4 => "turn_left".to_string(),
                    Some(a) if a <= -std::f64::consts::FRAC_PI_4 => "turn_right".to_string(),
                    _ if local[1] >= LANE_CHANGE_OFFSET => "lane_change_left".into(),
                    _ if local[1] <= -LANE_CHANGE_OFFSET => "lane_change_right".into(),
                    // A library without lane keeping: `lane_keep`, which the library then
                    // names as missing.
                    _ => lib.lane_keeping(speed).unwrap_or("lane_keep").into(),
                };
                vec![(ty, t_goal)]
            }
        };
        let mut entries = vec![];
        // The chain of mean goals, then shifted so that it ends at the target.
        let mut pos = p0;
        let mut h = heading;
        let mut chain = vec![];
        for (ty_id, d) in &plan_seq {
            let ty = lib
                .get(ty_id)
                .map_err(|e| ImportError::Unusable(format!("--sequence: {e}")))?;
            let nominal_speed = ty.nominal.v0[0].hypot(ty.nominal.v0[1]).max(0.1);
            let along =
                ty.nominal.goal[0] * d / ty.nominal.duration * (speed.max(0.1) / nominal_speed);
            let across = ty.nominal.goal[1];
            let (c, s) = (h.cos(), h.sin());
            pos = [
                pos[0] + c * along - s * across,
                pos[1] + s * along + c * across,
            ];
            h += end_course_change(ty);
            chain.push(pos);
        }
        let miss = [target[0] - pos[0], target[1] - pos[1]];
        let mut elapsed = 0.0;
        for ((ty_id, d), q) in plan_seq.iter().zip(&chain) {
            elapsed += d;
            let w = elapsed / total;
            entries.push(SequenceEntry::new(
                ty_id.clone(),
                *d,
                [q[0] + w * miss[0], q[1] + w * miss[1]],
            ));
        }
        if let Some(last) = entries.last_mut() {
            last.target = target;
        }
        entries
    };

    let start_poses = [[p0[0], p0[1], heading]];
    let roads = road::road_ahead(&lanelets, &start_poses, &goal.lanelets);
    let mut edges = road::boundaries(&lanelets, &roads, road::Oncoming::Declared);
    edges.extend(road::gaps(&lanelets, &roads));
    let (edges, crossed) = road::clear_of_start(edges, [p0[0], p0[1], heading], EGO_SIZE);
    for id in crossed {
        r.note(format!(
            "road boundary {id:?} (the start footprint already crosses it: left out)"
        ));
    }
    obstacles.extend(edges);

    // The candidates: the routed proposals, then the one seen from the start, each once
    // (stage 0); then the stops and the wider search (stage 1, planned only when no stage-0
    // candidate is accepted), without the ones stage 0 has, the wider search pruned by
    // reachability and capped.
    let mut proposals: Vec<Vec<SequenceEntry>> = vec![];
    for p in routed.into_iter().chain(std::iter::once(entries)) {
        if !proposals.contains(&p) {
            proposals.push(p);
        }
    }
    let first_stage = proposals.len();
    // Stops (stage 1): where the goal has no position and admits standing.
    let standing_ok = goal.centre.is_none()
        && goal.lanelets.is_empty()
        && goal_states
            .first()
            .and_then(|g| g.velocity)
            .is_none_or(|v| v[0] <= STOP_GOAL_SPEED);
    if sequence.is_none() && standing_ok {
        for decel in STOP_DECELERATIONS {
            let stop = stop_on_route(
                &lanelets,
                [p0[0], p0[1], heading],
                speed,
                t_goal,
                dt,
                decel,
                lib,
            );
            if let Some(p) = stop.filter(|p| !proposals.contains(p)) {
                proposals.push(p);
            }
        }
    }
    if sequence.is_none() && search == Search::Wide {
        let wider = wider_search(
            &lanelets,
            &goal,
            goal_states.first(),
            [p0[0], p0[1], heading],
            speed,
            t0,
            dt,
            lib,
        );
        let (mut pruned, mut capped) = (0usize, 0usize);
        for (p, v_end) in wider {
            if proposals.contains(&p) {
                continue;
            }
            if !reachable(&p, [p0[0], p0[1]], speed, v_end) {
                pruned += 1;
                continue;
            }
            if proposals.len() >= MAX_IMPORT_CANDIDATES {
                capped += 1;
                continue;
            }
            proposals.push(p);
        }
        if pruned > 0 {
            r.note(format!(
                "search: {pruned} candidates beyond reach within {IMPORT_MAX_ACCEL} m/s^2 (left out)"
            ));
        }
        if capped > 0 {
            r.note(format!(
                "search: {capped} candidates beyond the first {MAX_IMPORT_CANDIDATES} (left out)"
            ));
        }
    }
    let start = StartState::new([p0[0], p0[1]], heading, speed);
    let mut sc = if proposals.len() == 1 {
        Scenario::new(start, proposals.remove(0))
    } else {
        let (c, s) = (heading.cos(), heading.sin());
        let end = proposals[0].last().map_or(p0, |e| e.target);
        let offset = -(end[0] - p0[0]) * s + (end[1] - p0[1]) * c;
        let candidates = proposals
            .iter()
            .enumerate()
            .map(|(k, p)| {
                Candidate::new(
                    p.iter().map(|e| e.primitive.clone()).collect(),
                    p.iter().map(|e| vec![e.duration]).collect(),
                )
                .with_targets(p.iter().map(|e| e.target).collect())
                .in_stage(u32::from(k >= first_stage))
            })
            .collect();
        let mut sc = Scenario::new(start, vec![]);
        sc.select = Some(Select::new(offset, candidates));
        sc
    };
    sc.dt = dt;
    sc.vehicle = Vehicle::new(EGO_SIZE[0], EGO_SIZE[1]).with_max_accel(IMPORT_MAX_ACCEL);
    sc.limits = Some(Limits::accel(IMPORT_ACCEL).forwards_only());
    sc.obstacles = obstacles;
    sc.goal = goal_states;
    sc.source = Some(Source {
        kind: SourceKind::Commonroad,
        name: benchmark,
        segment: None,
        ego: None,
        t_start: None,
        planning_problem: Some(pp_id),
        time_step: Some(dt),
        initial_time_step: Some(t0.round() as i64),
        version: Some(version),
        human_peak_lon_lat: None,
        unsupported: r
            .unsupported
            .iter()
            .map(|(k, n)| format!("{k} x{n}"))
            .collect(),
        reference: vec![],
    });
    sc.validate().map_err(|inv| {
        ImportError::Unusable(format!("{name}: the imported scenario is not valid: {inv}"))
    })?;
    Ok(sc)
}

/// The mean decelerations of an import's stops (`stop_on_route`), m/s^2: 80 % of the comfort
/// limit [`IMPORT_ACCEL`] and of the vehicle's [`IMPORT_MAX_ACCEL`] (a primitive's deceleration
/// is not constant: its peak lies above the mean).
pub const STOP_DECELERATIONS: [f64; 2] = [0.8 * IMPORT_ACCEL, 0.8 * IMPORT_MAX_ACCEL];

/// The shortest stop an import proposes (`stop_on_route`), m.
pub const MIN_STOP: f64 = 0.5;

/// A goal without a position whose speed interval starts at or below this (m/s), or that has
/// none, is proposed stops too.
pub const STOP_GOAL_SPEED: f64 = 0.5;

/// A stop along the road ahead (stage 1 of an import's selection, after the proposals): lane
/// keeping (the slow class) to the point of the lane ahead ([`road::route`] without a goal,
/// straight on beyond its end; along the start heading without one) at the distance a constant deceleration
/// `decel` stops the start speed in, `speed^2 / (2 decel)` (none shorter than [`MIN_STOP`]:
/// a primitive needs a segment of some length, and a vehicle that stands already has no stop
/// to make), in pieces of at most [`PIECE_DURATION`] that end at the goal time `t_goal`, the
/// first reaching the point and the others standing there. The import writes
/// [`Limits::forward`], so that the plan stands instead of backing up round its end.
#[allow(clippy::too_many_arguments)]
fn stop_on_route(
    lanelets: &[Lanelet],
    start: [f64; 3],
    speed: f64,
    t_goal: f64,
    dt: f64,
    decel: f64,
    lib: &Library,
) -> Option<Vec<SequenceEntry>> {
    let ty = lib.lane_keeping(0.0)?;
    let d = speed * speed / (2.0 * decel);
    if d < MIN_STOP {
        return None;
    }
    let ahead = [start[0] + d * start[2].cos(), start[1] + d * start[2].sin()];
    // On the lane ahead, straight on beyond its end (as the route proposals' targets).
    let target = match road::route(lanelets, start, &[], d + 10.0) {
        Some(r) if r.length() >= d => r.point_at(d),
        Some(r) => {
            let (e, h) = (r.point_at(r.length()), r.heading_at(r.length()));
            let beyond = d - r.length();
            [e[0] + beyond * h.cos(), e[1] + beyond * h.sin()]
        }
        None => ahead,
    };
    let count = ((t_goal / PIECE_DURATION).ceil() as usize).clamp(1, MAX_PIECES);
    let durations = piece_durations(t_goal, count, dt)?;
    Some(
        durations
            .into_iter()
            .map(|d| SequenceEntry::new(ty.to_string(), d, target))
            .collect(),
    )
}

/// `t_goal` in `count` pieces on the step grid `dt`, equal but for the last, which takes what is
/// left; None where a piece would be shorter than half a step or longer than
/// [`crate::scenario::MAX_DURATION`].
fn piece_durations(t_goal: f64, count: usize, dt: f64) -> Option<Vec<f64>> {
    let step = |t: f64| ((t / dt).round() * dt * 1e9).round() / 1e9;
    let mut durations = vec![step(t_goal / count as f64); count];
    let rest = t_goal - durations[..count - 1].iter().sum::<f64>();
    durations[count - 1] = step(rest).max(dt);
    (!durations
        .iter()
        .any(|d| *d < dt / 2.0 || *d > crate::scenario::MAX_DURATION))
    .then_some(durations)
}

/// The most candidates an import writes (both stages of the search).
pub const MAX_IMPORT_CANDIDATES: usize = 200;

/// The wider search's end speeds without a goal speed interval: the start speed this fraction
/// slower and faster.
pub const SPEED_CHANGE: f64 = 0.3;

/// The wider search's shortest plan, s.
pub const MIN_SEARCH_DURATION: f64 = 1.0;

/// The wider search (stage 1 of an import's selection), each with the end speed its targets
/// assume (None: the start speed within the goal's speed interval): the route proposals
/// ending at the start (plus a tenth), the middle and [`LATE_FRACTION`] of the goal's time
/// interval (at least [`MIN_SEARCH_DURATION`]), as pieces of at most [`PIECE_DURATION`], one
/// piece, and turns split after a straight stretch; their end speeds a tenth inside the
/// bounds and at the middle of the goal's speed interval, or without one [`SPEED_CHANGE`]
/// slower and faster than the start; and, where the goal has no position, lane changes to
/// each same-direction neighbour of the start lanelet (a route to it). Stage 0's proposals
/// and duplicates are left out by the caller, which also prunes ([`reachable`]).
#[allow(clippy::too_many_arguments)]
fn wider_search(
    lanelets: &[Lanelet],
    goal: &Goal,
    first: Option<&GoalState>,
    start: [f64; 3],
    speed: f64,
    t0: f64,
    dt: f64,
    lib: &Library,
) -> Vec<(Vec<SequenceEntry>, Option<f64>)> {
    let round = |t: f64| ((t / dt).round() * dt * 1e9).round() / 1e9;
    let [lo, hi] = goal.steps;
    let width = hi - lo;
    let mut ends: Vec<f64> = [0.1, 0.5, LATE_FRACTION]
        .iter()
        .map(|f| round(((lo + f * width - t0) * dt).max(MIN_SEARCH_DURATION)))
        .filter(|t| t.is_finite() && *t <= crate::scenario::MAX_DURATION)
        .collect();
    ends.dedup();
    let speeds: Vec<Option<f64>> = match first.and_then(|g| g.velocity) {
        Some([a, b]) if a <= b => {
            let w = b - a;
            vec![
                None,
                Some((a + 0.1 * w).max(0.0)),
                Some(((a + b) / 2.0).max(0.0)),
                Some((b - 0.1 * w).max(0.0)),
            ]
        }
        _ => vec![
            None,
            Some(speed * (1.0 - SPEED_CHANGE)),
            Some(speed * (1.0 + SPEED_CHANGE)),
        ],
    };
    let mut out = vec![];
    for &t_end in &ends {
        for &v in &speeds {
            for (piece, split) in [
                (PIECE_DURATION, false),
                (f64::INFINITY, false),
                (PIECE_DURATION, true),
            ] {
                if let Some(p) = proposal_on_route(
                    lanelets, goal, first, start, speed, t_end, dt, piece, split, v, lib,
                ) {
                    out.push((p, v));
                }
            }
        }
    }
    // Lane changes to either side, where the goal does not say where to be.
    if goal.centre.is_none() && goal.lanelets.is_empty() {
        let here: Vec<&Lanelet> = lanelets
            .iter()
            .filter(|l| l.contains([start[0], start[1]]))
            .filter(|l| {
                let d = l.direction_at([start[0], start[1]]) - start[2];
                d.sin().atan2(d.cos()).abs() < road::ON_LANELET
            })
            .collect();
        let sides: Vec<i64> = here
            .iter()
            .flat_map(|l| [l.left_same, l.right_same])
            .flatten()
            .collect();
        for id in sides {
            let side = Goal {
                steps: goal.steps,
                centre: None,
                lanelets: vec![id],
            };
            for &t_end in &ends {
                if let Some(p) = proposal_on_route(
                    lanelets,
                    &side,
                    first,
                    start,
                    speed,
                    t_end,
                    dt,
                    PIECE_DURATION,
                    false,
                    None,
                    lib,
                ) {
                    out.push((p, None));
                }
            }
        }
    }
    out
}

/// Whether a candidate's targets are within reach: the path through them from `start` no
/// longer than the start speed and [`IMPORT_MAX_ACCEL`] cover in its duration, and its end
/// speed `v_end` (when it assumes one) within that limit's change of the start speed.
fn reachable(p: &[SequenceEntry], start: [f64; 2], speed: f64, v_end: Option<f64>) -> bool {
    let total: f64 = p.iter().map(|e| e.duration).sum();
    let mut at = start;
    let mut length = 0.0;
    for e in p {
        length += (e.target[0] - at[0]).hypot(e.target[1] - at[1]);
        at = e.target;
    }
    let a = IMPORT_MAX_ACCEL;
    length <= speed * total + 0.5 * a * total * total
        && v_end.is_none_or(|v| (v - speed).abs() <= a * total)
}

/// The course change of a type's nominal primitive (its mean goal, `s` and start velocity), rad.
fn end_course_change(ty: &crate::model::library::PrimitiveType) -> f64 {
    let req = crate::model::regen::Request::nominal(ty);
    let times = crate::model::regen::sample_times(req.duration, 0.1);
    match crate::model::regen::regenerate(
        ty,
        &req,
        &times,
        &crate::model::dynamics::Integrator::default(),
    ) {
        Ok(tr) => {
            let n = tr.t.len() - 1;
            let end = tr.v[1][n].atan2(tr.v[0][n]);
            let start = req.v0[1].atan2(req.v0[0]);
            let d = end - start;
            d.sin().atan2(d.cos())
        }
        Err(_) => 0.0,
    }
}

/// The longest primitive of a proposal on a route, s: a longer time to the goal is split into
/// up to [`MAX_PIECES`] primitives, each with its target on the route's reference line, so that
/// the plan follows a curving lane instead of a chord.
pub const PIECE_DURATION: f64 = 4.0;

/// A goal time interval at least this long, s, is also tried with proposals along the route
/// that end at [`LATE_FRACTION`] of it (beside its middle): a turn or a far goal may need the
/// time.
pub const LATE_END: f64 = 1.0;

/// Where in a long goal time interval the later proposals end (0 its start, 1 its end).
pub const LATE_FRACTION: f64 = 0.8;

/// A proposal's piece whose line turns by 45 degrees or more is a turn when it lasts at most
/// this many times the turn type's longest demonstration, else lane keeping.
pub const TURN_STRETCH: f64 = 1.5;

/// The most primitives a proposal on a route has.
pub const MAX_PIECES: usize = 3;

/// The farthest a piece's stretch of the route may stray from the piece's chord (the line
/// from its start to its target), m: more is a path no primitive follows (measured on the
/// benchmark: at most 6.3 m for lane keeping and lane changes, 14.3 m for turns; the routes
/// round the network of DEU_Hhr-1_1, whose goal lies behind its start, 259-1443 m).
pub const ROUTE_STRAY: f64 = 25.0;

/// Below this start speed, m/s, a proposal's first lane-keeping piece heads straight along the
/// start heading.
pub const STANDSTILL: f64 = 1.0;

/// How far the route's heading turns, rad, where a turn split off straight driving begins.
pub const TURN_ONSET: f64 = 0.1;

/// The shortest straight piece split off a turn, and the shortest turn left after it, s.
pub const MIN_SPLIT: f64 = 0.5;

/// The sequence proposed along the route ([`road::route`]) from the start to the first goal
/// state's lanelets (a goal shape: the lanelets holding its centre; no position: the start
/// lane ahead), or None where no route is found or a piece's stretch of it strays more than
/// [`ROUTE_STRAY`] from the piece's chord. The time to the goal `t_goal` is split into
/// pieces of at most `max_piece` (at most [`MAX_PIECES`], at least one per lane change); the travel follows a constant acceleration from the start speed to the goal's
/// speed (the start speed clamped into its velocity interval); each piece ends on the route's
/// line at the arc length travelled by then, scaled so that the last ends at the goal (a goal
/// lanelet: where the travel ends, kept 2 m inside its stretch of the line; a shape: its
/// centre). A piece holding a lane change is a lane change to that side, one whose line turns
/// by 45 degrees or more a turn (within [`TURN_STRETCH`] of the type's durations), lane keeping
/// otherwise (the speed class by its start speed). With `split_turns`, a turn piece whose line
/// runs straight for at least [`MIN_SPLIT`] first is lane keeping up to where it turns by
/// [`TURN_ONSET`], then the turn (where a piece is to spare). From a standstill (below
/// [`STANDSTILL`]) a first lane-keeping piece heads along the start heading.
#[allow(clippy::too_many_arguments)]
fn proposal_on_route(
    lanelets: &[Lanelet],
    goal: &Goal,
    first: Option<&GoalState>,
    start: [f64; 3],
    speed: f64,
    t_goal: f64,
    dt: f64,
    max_piece: f64,
    split_turns: bool,
    v_end: Option<f64>,
    lib: &Library,
) -> Option<Vec<SequenceEntry>> {
    let v_end = match (v_end, first.and_then(|g| g.velocity)) {
        (Some(v), _) => v,
        (None, Some([lo, hi])) if lo <= hi => speed.clamp(lo, hi),
        _ => speed,
    };
    let natural = (speed + v_end) / 2.0 * t_goal;
    // Without a position, a goal orientation picks the lanelets that end facing within it
    // (other than those the start is on): the route turns where the goal does.
    let facing = match (
        goal.centre,
        goal.lanelets.is_empty(),
        first.and_then(|g| g.orientation),
    ) {
        (None, true, Some(o)) => lanelets
            .iter()
            .filter(|l| l.left.len() >= 2 && l.right.len() >= 2)
            .filter(|l| !l.contains([start[0], start[1]]))
            .filter(|l| {
                let c = l.centre();
                let n = c.len();
                let h = (c[n - 1][1] - c[n - 2][1]).atan2(c[n - 1][0] - c[n - 2][0]);
                crate::scenario::goal::angle_within(h, o)
            })
            .map(|l| l.id)
            .collect(),
        _ => vec![],
    };
    let ids: Vec<i64> = match goal.centre {
        Some(c) => lanelets
            .iter()
            .filter(|l| l.contains(c))
            .map(|l| l.id)
            .collect(),
        None if !facing.is_empty() => facing.clone(),
        None => goal.lanelets.clone(),
    };
    if goal.centre.is_some() && ids.is_empty() {
        return None;
    }
    let route = match road::route(lanelets, start, &ids, natural + 10.0) {
        Some(r) => r,
        // No lanelet facing the goal's way is reachable: the lane ahead.
        None if !facing.is_empty() => road::route(lanelets, start, &[], natural + 10.0)?,
        None => return None,
    };
    let facing = !facing.is_empty()
        && route
            .lanelets()
            .last()
            .is_some_and(|id| facing.contains(id));
    let length = route.length();
    let s_end = match goal.centre {
        Some(c) => route.arc_of(c),
        // Facing the goal's way: at least halfway into the lanelet that does.
        None if facing => natural.max((route.last()[0] + route.last()[1]) / 2.0),
        None if goal.lanelets.is_empty() => natural,
        None => {
            let [a, b] = route.last();
            let m = ((b - a) / 4.0).min(2.0);
            // Not `clamp`: it panics on a NaN bound, and this must not.
            natural.min(b - m).max(a + m)
        }
    };
    if !(s_end.is_finite() && s_end > 0.0) {
        return None;
    }
    // A point at arc length s: on the line, or straight on beyond its end.
    let along = |s: f64| -> [f64; 2] {
        if s <= length {
            return route.point_at(s);
        }
        let (e, h) = (route.point_at(length), route.heading_at(length));
        [e[0] + (s - length) * h.cos(), e[1] + (s - length) * h.sin()]
    };
    let heading_at = |s: f64| route.heading_at(s.min(length));
    let count = ((t_goal / max_piece).ceil() as usize)
        .max(route.changes().len())
        .clamp(1, MAX_PIECES);
    if route.changes().len() > MAX_PIECES {
        return None;
    }
    let step = |t: f64| ((t / dt).round() * dt * 1e9).round() / 1e9;
    let durations = piece_durations(t_goal, count, dt)?;
    let total: f64 = durations.iter().sum();
    let travel = |t: f64| speed * t + (v_end - speed) * t * t / (2.0 * total);
    let scale = if travel(total) > 1e-9 {
        s_end / travel(total)
    } else {
        0.0
    };
    let arc_at = |t: f64| {
        if scale > 0.0 {
            travel(t) * scale
        } else {
            s_end * t / total
        }
    };
    let mut changes = route.changes().to_vec();
    let mut entries = vec![];
    let mut t = 0.0;
    for (k, d) in durations.iter().enumerate() {
        let (sa, sb) = (arc_at(t), arc_at(t + d));
        let v = speed + (v_end - speed) * t / total;
        t += d;
        let last = k + 1 == count;
        // The first change left, in this piece when it lies within it, the last piece taking
        // one left over. The type is the shape's hint; the targets on the route line carry
        // the plan across every lane the route changes, also where two changes share a piece
        // (measured on the benchmark: giving each change a piece of its own instead lost a
        // problem, USA_Lanker-2_5, whose curve the first piece then no longer turned).
        let change = match changes.first() {
            Some(&(c, side)) if c <= sb || last => {
                changes.remove(0);
                Some(side)
            }
            _ => None,
        };
        let turn = {
            let x = heading_at(sb) - heading_at(sa);
            x.sin().atan2(x.cos())
        };
        let ty = match change {
            Some(side) if side > 0 => "lane_change_left",
            Some(_) => "lane_change_right",
            None if turn >= std::f64::consts::FRAC_PI_4 => "turn_left",
            None if turn <= -std::f64::consts::FRAC_PI_4 => "turn_right",
            None => lib.lane_keeping(v)?,
        };
        // A library without the type proposes lane keeping there (a lane change it must
        // make: no proposal), and so does a turn that takes longer than TURN_STRETCH times
        // the type's longest demonstration (a long curve, not a turn).
        let ty = match lib.get(ty) {
            Ok(_) if !ty.starts_with("turn") => ty,
            Ok(t) if *d <= TURN_STRETCH * t.nominal.duration_range[1] => ty,
            _ if change.is_some() => return None,
            _ => lib.lane_keeping(v)?,
        };
        let target = match (last, goal.centre) {
            (true, Some(c)) => c,
            // From a standstill, a first lane-keeping piece moves along the start heading (at
            // the distance the route would take it): a car does not start sideways, and a
            // sideways start turns the footprint, whose direction is that of travel.
            _ if k == 0 && speed < STANDSTILL && ty.starts_with("lane_keep") => {
                let q = along(sb);
                let d = (q[0] - start[0]).hypot(q[1] - start[1]);
                [start[0] + d * start[2].cos(), start[1] + d * start[2].sin()]
            }
            _ => along(sb),
        };
        // A piece whose stretch of the route strays from its chord by more than ROUTE_STRAY
        // is more than a primitive follows (a loop round the network): no proposal.
        let from_point = if k == 0 {
            [start[0], start[1]]
        } else {
            along(sa)
        };
        let chord = [target[0] - from_point[0], target[1] - from_point[1]];
        let c2 = chord[0] * chord[0] + chord[1] * chord[1];
        let off_chord = |q: [f64; 2]| {
            let d = [q[0] - from_point[0], q[1] - from_point[1]];
            let f = if c2 > 0.0 {
                ((d[0] * chord[0] + d[1] * chord[1]) / c2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (d[0] - f * chord[0]).hypot(d[1] - f * chord[1])
        };
        let probes = ((sb - sa).ceil() as usize).clamp(1, 2000);
        if (0..=probes)
            .any(|j| off_chord(along(sa + (sb - sa) * j as f64 / probes as f64)) > ROUTE_STRAY)
        {
            return None;
        }
        // With `split_turns` and a piece to spare, a turn whose line runs straight for a while
        // first is lane keeping up to where the line starts turning, then the turn: a turn
        // primitive turns from its start, and cuts the corner of a lane that turns later.
        let from = t - d;
        let onset =
            (split_turns && ty.starts_with("turn") && entries.len() + (count - k) < MAX_PIECES)
                .then(|| {
                    (1..)
                        .map(|j| step(j as f64 * dt))
                        .take_while(|u| *u <= d - MIN_SPLIT)
                        .find(|u| {
                            let x = heading_at(arc_at(from + u)) - heading_at(sa);
                            x.sin().atan2(x.cos()).abs() > TURN_ONSET
                        })
                })
                .flatten()
                .filter(|u| *u >= MIN_SPLIT);
        if let Some(u) = onset {
            let keep = lib.lane_keeping(v)?;
            entries.push(SequenceEntry::new(
                keep.to_string(),
                u,
                along(arc_at(from + u)),
            ));
            entries.push(SequenceEntry::new(ty.to_string(), step(d - u), target));
            continue;
        }
        entries.push(SequenceEntry::new(ty.to_string(), *d, target));
    }
    Some(entries)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::road::tests::straight;

    /// From a standstill the first lane-keeping piece heads along the start heading, off the
    /// centre line the start is beside; moving, it aims at the centre line.
    #[test]
    fn from_a_standstill_the_first_piece_heads_straight_on() {
        let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
        let lane = straight(1, 0.0, 300.0, -1.75, 1.75);
        let goal = Goal {
            steps: [70.0, 90.0],
            centre: None,
            lanelets: vec![1],
        };
        let start = [5.0, 0.8, 0.05];
        let propose = |speed| {
            proposal_on_route(
                std::slice::from_ref(&lane),
                &goal,
                None,
                start,
                speed,
                8.0,
                0.1,
                PIECE_DURATION,
                false,
                None,
                &lib,
            )
            .unwrap()
        };
        for (speed, straight_on) in [(0.5, true), (5.0, false)] {
            let p = propose(speed);
            assert_eq!(p.len(), 2, "{p:?}");
            assert!(
                p.iter().all(|e| e.primitive.starts_with("lane_keep")),
                "{p:?}"
            );
            let d = [p[0].target[0] - start[0], p[0].target[1] - start[1]];
            let (c, s) = (start[2].cos(), start[2].sin());
            let (ahead, left) = (d[0] * c + d[1] * s, -d[0] * s + d[1] * c);
            assert!(ahead > 0.0, "{p:?}");
            if straight_on {
                assert!(left.abs() < 1e-9, "speed {speed}: {p:?}");
            } else {
                assert!(p[0].target[1].abs() < 1e-9, "speed {speed}: {p:?}");
            }
            // The last target is on the centre line either way.
            assert!(p[1].target[1].abs() < 1e-9, "{p:?}");
        }
    }

    /// A lane straight for 20 m, then a quarter circle to the left (centre line radius 20 m):
    /// at 10 m/s for 4 s, one turn proposed as one piece; with `split_turns`, lane keeping
    /// until the line has turned by TURN_ONSET (arc 20 + 0.1 * 20 = 22 m, so 2.2 s, up to the
    /// centre line's 21-point resolution of 4.5 degrees), then the turn for the rest, ending
    /// at the same target.
    #[test]
    fn a_turn_after_a_straight_is_split_where_the_line_turns() {
        let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
        let mut a = straight(1, 0.0, 20.0, -1.75, 1.75);
        a.successors = vec![2];
        let arc = |r: f64| -> Vec<[f64; 2]> {
            (0..=30)
                .map(|k| {
                    let f = k as f64 / 30.0 * std::f64::consts::FRAC_PI_2;
                    [20.0 + r * f.sin(), 20.0 - r * f.cos()]
                })
                .collect()
        };
        let mut b = straight(2, 0.0, 1.0, 0.0, 1.0);
        (b.left, b.right, b.predecessors) = (arc(18.25), arc(21.75), vec![1]);
        let goal = Goal {
            steps: [30.0, 50.0],
            centre: None,
            lanelets: vec![2],
        };
        let propose = |split| {
            proposal_on_route(
                &[a.clone(), b.clone()],
                &goal,
                None,
                [0.0, 0.0, 0.0],
                10.0,
                4.0,
                0.1,
                PIECE_DURATION,
                split,
                None,
                &lib,
            )
            .unwrap()
        };
        let (one, two) = (propose(false), propose(true));
        assert_eq!(one.len(), 1, "{one:?}");
        assert_eq!(one[0].primitive, "turn_left");
        assert_eq!(two.len(), 2, "{two:?}");
        assert!(two[0].primitive.starts_with("lane_keep"), "{two:?}");
        assert_eq!(two[1].primitive, "turn_left");
        assert!((2.0..=2.5).contains(&two[0].duration), "{two:?}");
        assert!((two[0].duration + two[1].duration - 4.0).abs() < 1e-9);
        assert!((two[0].target[0] - 20.0).abs() < 3.0 && two[0].target[1].abs() < 0.5);
        assert_eq!(two[1].target, one[0].target);
    }

    /// Two pieces of 3 s along a route that changes to the left lane at x = 55 and goes on to
    /// its successor, worked out by hand: constant speed 10 m/s, so 60 m of travel, kept 2 m
    /// inside the goal lanelet's stretch of the line (arc 90-190): the end at arc 92, the
    /// first piece at arc 46, just past the change.
    #[test]
    fn a_proposal_along_a_route_by_hand() {
        let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let mut b = straight(2, 0.0, 100.0, 1.75, 5.25);
        let c = straight(3, 100.0, 200.0, 1.75, 5.25);
        a.left_same = Some(2);
        b.right_same = Some(1);
        b.successors = vec![3];
        let goal = Goal {
            steps: [50.0, 70.0],
            centre: None,
            lanelets: vec![3],
        };
        let p = proposal_on_route(
            &[a, b, c],
            &goal,
            None,
            [10.0, 0.0, 0.0],
            10.0,
            6.0,
            0.1,
            PIECE_DURATION,
            false,
            None,
            &lib,
        )
        .unwrap();
        let close = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9;
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].primitive, "lane_change_left");
        assert_eq!(p[1].primitive, "lane_keep_high");
        assert!((p[0].duration - 3.0).abs() < 1e-12 && (p[1].duration - 3.0).abs() < 1e-12);
        assert!(close(p[0].target, [56.0, 3.5]), "{:?}", p[0].target);
        assert!(close(p[1].target, [102.0, 3.5]), "{:?}", p[1].target);
        // As one piece: the lane change is the whole of it.
        let one = proposal_on_route(
            &[
                {
                    let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
                    a.left_same = Some(2);
                    a
                },
                {
                    let mut b = straight(2, 0.0, 100.0, 1.75, 5.25);
                    b.right_same = Some(1);
                    b.successors = vec![3];
                    b
                },
                straight(3, 100.0, 200.0, 1.75, 5.25),
            ],
            &goal,
            None,
            [10.0, 0.0, 0.0],
            10.0,
            6.0,
            0.1,
            f64::INFINITY,
            false,
            None,
            &lib,
        )
        .unwrap();
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].primitive, "lane_change_left");
        assert!(close(one[0].target, [102.0, 3.5]));
    }

    #[test]
    fn the_convex_hull_by_hand() {
        let h = road::convex_hull(&[
            [0.0, 0.0],
            [2.0, 0.0],
            [1.0, 0.0],
            [2.0, 2.0],
            [1.0, 1.0],
            [0.0, 2.0],
            [2.0, 2.0],
        ]);
        assert_eq!(h, vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        assert_eq!(road::convex_hull(&[[1.0, 1.0]]), vec![[1.0, 1.0]]);
    }
}
