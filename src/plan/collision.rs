//! Collision checks (SPEC.md §5, parry2d): the vehicle's footprint, an oriented rectangle
//! grown by the safety margin, against the scenario's static and moving obstacles at the right
//! time, at every output sample and between samples.
//!
//! Between two samples the pose is interpolated linearly and checked at sub-samples no more
//! than [`SUBSAMPLE`] apart (in position, and in the footprint corners' motion for turning), so a
//! contact is missed only where an obstacle's part inside the grown footprint is thinner than
//! half that spacing. A moving obstacle exists between its first and last pose (linear
//! interpolation of `[t, x, y, heading]`), or always with `hold`. A road boundary (polyline)
//! collides where the footprint touches it or where the footprint's centre lies on its
//! non-free side (within the boundary's extent: beyond its ends it has no sides). A per-obstacle bounding-box test at each time is the broad phase.

use crate::scenario::{Invalid, Key, Obstacle, Scenario, Side, Vehicle};
use parry2d_f64::math::{Pose2, Vec2};
use parry2d_f64::query;
use parry2d_f64::shape::{Ball, ConvexPolygon, Cuboid, Polyline, Shape};

use serde::Serialize;

/// Largest spacing of the sub-samples between two output samples, m.
pub const SUBSAMPLE: f64 = 0.1;

/// How deep a footprint may graze a road boundary from map data (`map = true`) before the
/// contact counts, m: the recorded human trajectories of the shipped NGSIM replays that touch
/// the boundaries derived from the lanelets first touch them 0.00-0.01 m deep and reach 0.05 to
/// 0.06 m at their deepest (and one starts 1.01 m across one).
pub const MAP_GRAZE: f64 = 0.05;

enum Geometry {
    Ball(Ball),
    Polygon(ConvexPolygon),
    Polyline(Polyline, Side, f64),
}

impl Geometry {
    fn shape(&self) -> &dyn Shape {
        match self {
            Geometry::Ball(s) => s,
            Geometry::Polygon(s) => s,
            Geometry::Polyline(s, _, _) => s,
        }
    }
}

struct Body {
    id: String,
    geometry: Geometry,
    /// Pose trajectory (empty: static at the identity pose, the shape given in the scenario
    /// frame).
    trajectory: Vec<[f64; 4]>,
    hold: bool,
    /// Radius of a disc around the pose's origin that holds the shape (broad phase).
    reach: f64,
    /// Centre of that disc in the shape's frame.
    centre: [f64; 2],
    /// How deep a contact may be before it counts ([`World::first_contact`]; the strict
    /// judgement counts every one): 0, or for a road boundary from map data [`MAP_GRAZE`], or
    /// more where the start pose already overlaps it that deep.
    allow: f64,
}

/// A contact of the footprint with an obstacle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hit {
    /// Time, s.
    pub t: f64,
    /// The obstacle.
    pub obstacle: String,
    /// Penetration depth, m (0 for a footprint whose centre crossed a road boundary but that
    /// does not overlap its line).
    pub depth: f64,
    /// Direction (unit, scenario frame) that moves the footprint out of the obstacle.
    pub away: [f64; 2],
    /// The footprint's centre at the contact.
    pub at: [f64; 2],
}

/// The obstacles of a scenario, ready for checks.
pub struct World {
    bodies: Vec<Body>,
    footprint: Cuboid,
    half_diagonal: f64,
    half_width: f64,
}

fn v(p: [f64; 2]) -> Vec2 {
    Vec2::new(p[0], p[1])
}

/// The pose `[x, y, heading]` of a trajectory `[t, x, y, heading]` at `t`, linear between its
/// poses (None where the obstacle does not exist: before its first pose or after its last
/// unless `hold`, or its trajectory is empty).
pub fn pose_at(traj: &[[f64; 4]], hold: bool, t: f64) -> Option<[f64; 3]> {
    let n = traj.len();
    if n == 0 {
        return None;
    }
    let first = traj[0];
    let last = traj[n - 1];
    if t < first[0] - 1e-9 {
        return hold.then_some([first[1], first[2], first[3]]);
    }
    if t > last[0] + 1e-9 {
        return hold.then_some([last[1], last[2], last[3]]);
    }
    let k = traj.partition_point(|p| p[0] <= t).clamp(1, n.max(2) - 1);
    if n == 1 {
        return Some([first[1], first[2], first[3]]);
    }
    let (a, b) = (traj[k - 1], traj[k]);
    let w = ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
    Some([
        a[1] + w * (b[1] - a[1]),
        a[2] + w * (b[2] - a[2]),
        a[3] + w * (b[3] - a[3]),
    ])
}

/// A polygon's vertices counter-clockwise (as parry's convex polygons take them) without
/// repeated consecutive vertices (a closing copy of the first, as CommonRoad files write
/// polygons, among them).
fn counter_clockwise(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = vec![];
    for p in points {
        if out.last() != Some(p) {
            out.push(*p);
        }
    }
    while out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    let n = out.len();
    let area2: f64 = (0..n)
        .map(|i| {
            let (a, b) = (out[i], out[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    if area2 < 0.0 {
        out.reverse();
    }
    out
}

impl World {
    /// Builds the obstacles of a scenario (validated: see [`Scenario::validate`]).
    pub fn new(sc: &Scenario) -> Result<World, Invalid> {
        sc.validate()?;
        let mut bodies = vec![];
        for (i, o) in sc.obstacles.iter().enumerate() {
            let path = |k: &'static str| vec![Key::Name("obstacles"), Key::Index(i), Key::Name(k)];
            let (geometry, reach, centre) = match o {
                Obstacle::Box { center, size, .. } => {
                    // A box is a polygon of its corners, so that centre and heading apply.
                    let corners = o.box_corners().expect("a box has corners");
                    let pts: Vec<Vec2> = corners.iter().map(|p| v(*p)).collect();
                    let poly = ConvexPolygon::from_convex_polyline(pts).ok_or(Invalid {
                        path: path("size"),
                        problem: format!("obstacle {:?}: degenerate box", o.id()),
                    })?;
                    (
                        Geometry::Polygon(poly),
                        (size[0] / 2.0).hypot(size[1] / 2.0),
                        *center,
                    )
                }
                Obstacle::Polygon { points, .. } => {
                    let poly = ConvexPolygon::from_convex_polyline(
                        counter_clockwise(points).iter().map(|p| v(*p)).collect(),
                    )
                    .ok_or(Invalid {
                        path: path("points"),
                        problem: format!("obstacle {:?}: degenerate polygon", o.id()),
                    })?;
                    let n = points.len() as f64;
                    let c = [
                        points.iter().map(|p| p[0]).sum::<f64>() / n,
                        points.iter().map(|p| p[1]).sum::<f64>() / n,
                    ];
                    let r = points
                        .iter()
                        .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
                        .fold(0.0, f64::max);
                    (Geometry::Polygon(poly), r, c)
                }
                Obstacle::Circle { center, radius, .. } => {
                    // A ball is centred at its own pose: the centre is applied at query time.
                    (Geometry::Ball(Ball::new(*radius)), *radius, *center)
                }
                Obstacle::Polyline {
                    points,
                    free_side,
                    depth,
                    ..
                } => {
                    let pl = Polyline::new(points.iter().map(|p| v(*p)).collect(), None);
                    let depth = depth.unwrap_or(f64::INFINITY);
                    // With a bounded depth the boundary's reach is a disc around its
                    // points' box; without, it claims the plane on its non-free side.
                    let (lo, hi) = points.iter().fold(
                        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
                        |(lo, hi), p| {
                            (
                                [lo[0].min(p[0]), lo[1].min(p[1])],
                                [hi[0].max(p[0]), hi[1].max(p[1])],
                            )
                        },
                    );
                    let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
                    let r = points
                        .iter()
                        .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
                        .fold(0.0, f64::max);
                    (Geometry::Polyline(pl, *free_side, depth), r + depth, c)
                }
            };
            bodies.push(Body {
                id: o.id().to_string(),
                geometry,
                trajectory: o.trajectory().to_vec(),
                hold: o.hold(),
                reach,
                centre,
                allow: 0.0,
            });
        }
        let mut world = World::with_bodies(bodies, &sc.vehicle);
        // A map boundary may be grazed; one the start pose already overlaps may be left but
        // not entered deeper.
        let start = [sc.start.x, sc.start.y, sc.start.heading];
        for (k, o) in sc.obstacles.iter().enumerate() {
            if matches!(o, Obstacle::Polyline { map: true, .. }) {
                let b = &world.bodies[k];
                let here = world
                    .at_among(0.0, start, &mut std::iter::once(b), true)
                    .map_or(0.0, |h| h.depth);
                world.bodies[k].allow = MAP_GRAZE.max(here * (1.0 + 1e-9) + 1e-9);
            }
        }
        Ok(world)
    }

    fn with_bodies(bodies: Vec<Body>, vehicle: &Vehicle) -> World {
        let (hl, hw) = (
            vehicle.length / 2.0 + vehicle.margin,
            vehicle.width / 2.0 + vehicle.margin,
        );
        World {
            bodies,
            footprint: Cuboid::new(Vec2::new(hl, hw)),
            half_diagonal: hl.hypot(hw),
            half_width: hw,
        }
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    /// Whether there are no obstacles.
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    /// The first contact of the footprint at pose `(x, y, heading)` and time `t`, if any (a
    /// map boundary's only when deeper than it may be grazed, [`MAP_GRAZE`]).
    pub fn at(&self, t: f64, pose: [f64; 3]) -> Option<Hit> {
        self.at_among(t, pose, &mut self.bodies.iter(), false)
    }

    /// Whether the footprint at `pose` and a ball or convex polygon placed at `shape` (both
    /// `[x, y, heading]`) are more than 1e-9 m apart along a separating axis (the footprint's
    /// axes, the polygon's edge normals; for a ball its distance to the footprint): then they
    /// do not touch, and parry's contact query (which decides every other case) is skipped.
    #[cfg(test)]
    fn apart(&self, pose: [f64; 3], geometry: &Geometry, shape: [f64; 3]) -> bool {
        self.apart_at(pose, pose[2].sin_cos(), geometry, shape)
    }

    /// `World::apart` with the footprint's heading given as its `(sin, cos)` (computed once
    /// per pose for every body).
    fn apart_at(
        &self,
        pose: [f64; 3],
        (s, c): (f64, f64),
        geometry: &Geometry,
        shape: [f64; 3],
    ) -> bool {
        const GAP: f64 = 1e-9;
        let (hl, hw) = (self.footprint.half_extents.x, self.footprint.half_extents.y);
        // A world point in the footprint's frame.
        let local = |x: f64, y: f64| {
            let (dx, dy) = (x - pose[0], y - pose[1]);
            [c * dx + s * dy, -s * dx + c * dy]
        };
        match geometry {
            Geometry::Ball(ball) => {
                let p = local(shape[0], shape[1]);
                let ex = (p[0].abs() - hl).max(0.0);
                let ey = (p[1].abs() - hw).max(0.0);
                let r = ball.radius + GAP;
                ex * ex + ey * ey > r * r
            }
            Geometry::Polygon(poly) => {
                let (oc, os) = (shape[2].cos(), shape[2].sin());
                let mut v = [[0.0; 2]; 16];
                let pts = poly.points();
                if pts.len() > v.len() {
                    return false;
                }
                for (k, q) in pts.iter().enumerate() {
                    v[k] = local(
                        shape[0] + oc * q.x - os * q.y,
                        shape[1] + os * q.x + oc * q.y,
                    );
                }
                let v = &v[..pts.len()];
                // The footprint's axes.
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for p in v {
                    lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                    hi = [hi[0].max(p[0]), hi[1].max(p[1])];
                }
                if lo[0] > hl + GAP || hi[0] < -hl - GAP || lo[1] > hw + GAP || hi[1] < -hw - GAP {
                    return true;
                }
                // The polygon's edge normals (either orientation: both sides are tested).
                let m = v.len();
                (0..m).any(|k| {
                    let (a, b) = (v[k], v[(k + 1) % m]);
                    let (nx, ny) = (b[1] - a[1], a[0] - b[0]);
                    let l = nx.hypot(ny);
                    if l == 0.0 {
                        return false;
                    }
                    let (nx, ny) = (nx / l, ny / l);
                    let (plo, phi) =
                        v.iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                                let d = nx * p[0] + ny * p[1];
                                (l.min(d), h.max(d))
                            });
                    let r = hl * nx.abs() + hw * ny.abs();
                    plo > r + GAP || phi < -r - GAP
                })
            }
            // Culled by its distance from the footprint's centre (`World::deepest`).
            Geometry::Polyline(..) => false,
        }
    }

    /// Body `b`'s pose at `t` (None when it is absent then).
    fn body_pose(b: &Body, t: f64) -> Option<[f64; 3]> {
        if b.trajectory.is_empty() {
            Some([0.0, 0.0, 0.0])
        } else {
            pose_at(&b.trajectory, b.hold, t)
        }
    }

    /// The coarse broad phase of a window of consecutive poses (`[t, x, y, heading]`): into
    /// `out`, the indices of the bodies that may touch the footprint at some time of it. The
    /// footprint's centre stays in the box of the window's positions (sub-samples interpolate
    /// between them); a body's position over the window's time range stays in the box of its
    /// positions at the window's ends and at its knots in between (its motion is linear
    /// between knots), and its disc's centre within `|centre|` of it. A body is skipped when
    /// the boxes are further apart than its reach plus the footprint's half diagonal plus
    /// `|centre|`: then [`World::at_among`]'s own distance test skips it at every time of the
    /// window, so skipping it changes no result.
    fn window_bodies(&self, window: &[[f64; 4]], out: &mut Vec<usize>) {
        out.clear();
        let (t0, t1) = window
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[0]), b.max(p[0]))
            });
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in window {
            lo = [lo[0].min(p[1]), lo[1].min(p[2])];
            hi = [hi[0].max(p[1]), hi[1].max(p[2])];
        }
        for (k, b) in self.bodies.iter().enumerate() {
            if !b.reach.is_finite() {
                out.push(k);
                continue;
            }
            let (mut blo, mut bhi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            let mut grow = |o: [f64; 3]| {
                blo = [blo[0].min(o[0]), blo[1].min(o[1])];
                bhi = [bhi[0].max(o[0]), bhi[1].max(o[1])];
            };
            for o in [World::body_pose(b, t0), World::body_pose(b, t1)]
                .into_iter()
                .flatten()
            {
                grow(o);
            }
            for kn in &b.trajectory {
                if kn[0] >= t0 - 1e-6 && kn[0] <= t1 + 1e-6 {
                    grow([kn[1], kn[2], kn[3]]);
                }
            }
            if blo[0] > bhi[0] {
                // Absent over the whole window.
                continue;
            }
            let gx = (blo[0] - hi[0]).max(lo[0] - bhi[0]).max(0.0);
            let gy = (blo[1] - hi[1]).max(lo[1] - bhi[1]).max(0.0);
            let r = b.reach + self.half_diagonal + b.centre[0].hypot(b.centre[1]) + 1e-9;
            if gx * gx + gy * gy <= r * r {
                out.push(k);
            }
        }
    }

    /// Broad phase over one interval between poses `q` and `p` (`[t, x, y, heading]`), with
    /// body `b`'s poses at both ends: whether it may touch the footprint at some time of it.
    /// It is skipped when the distance between the footprint's centre and its disc, both
    /// moving linearly over the interval, stays above the sum of the radii (with a slack for
    /// the disc centre's turn).
    fn near_interval(
        &self,
        b: &Body,
        q: [f64; 4],
        p: [f64; 4],
        at_q: Option<[f64; 3]>,
        at_p: Option<[f64; 3]>,
    ) -> bool {
        let disc = |b: &Body, o: [f64; 3]| -> [f64; 2] {
            if b.centre == [0.0, 0.0] {
                [o[0], o[1]]
            } else {
                let (c, s) = (o[2].cos(), o[2].sin());
                [
                    o[0] + c * b.centre[0] - s * b.centre[1],
                    o[1] + s * b.centre[0] + c * b.centre[1],
                ]
            }
        };
        if !b.reach.is_finite() {
            return true;
        }
        let knot_inside = b.trajectory.iter().any(|kn| kn[0] > q[0] && kn[0] < p[0]);
        let (Some(oq), Some(op)) = (at_q, at_p) else {
            // It appears or vanishes within the interval: check it.
            return knot_inside || at_q.is_some() || at_p.is_some();
        };
        if knot_inside {
            return true;
        }
        let (dq, dp) = (disc(b, oq), disc(b, op));
        let slack = b.centre[0].hypot(b.centre[1]) * (op[2] - oq[2]).abs() + 1e-9;
        let r0 = [q[1] - dq[0], q[2] - dq[1]];
        let r1 = [p[1] - dp[0], p[2] - dp[1]];
        let d = [r1[0] - r0[0], r1[1] - r0[1]];
        let dd = d[0] * d[0] + d[1] * d[1];
        let u = if dd > 0.0 {
            (-(r0[0] * d[0] + r0[1] * d[1]) / dd).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (mx, my) = (r0[0] + u * d[0], r0[1] + u * d[1]);
        let r = b.reach + self.half_diagonal + slack;
        mx * mx + my * my <= r * r
    }

    /// The deepest contact at `t` with one of `bodies`; with `strict` every contact counts, else
    /// only those deeper than their body's allowance.
    fn at_among(
        &self,
        t: f64,
        pose: [f64; 3],
        bodies: &mut dyn Iterator<Item = &Body>,
        strict: bool,
    ) -> Option<Hit> {
        let d = self.deepest(t, pose, bodies);
        if strict {
            d.strict
        } else {
            d.relaxed
        }
    }

    /// The deepest contacts at `t` with one of `bodies` by both judgements (one narrow phase).
    fn deepest(&self, t: f64, pose: [f64; 3], bodies: &mut dyn Iterator<Item = &Body>) -> Deepest {
        let car = Pose2::new(Vec2::new(pose[0], pose[1]), pose[2]);
        let heading = pose[2].sin_cos();
        let mut worst = Deepest::default();
        for b in bodies {
            // The obstacle's pose at t (identity for a static one).
            let obs = if b.trajectory.is_empty() {
                [0.0, 0.0, 0.0]
            } else {
                match pose_at(&b.trajectory, b.hold, t) {
                    Some(p) => p,
                    None => continue,
                }
            };
            // The disc centre in the scenario frame (no rotation for a centred shape).
            let dc = if b.centre == [0.0, 0.0] {
                [obs[0], obs[1]]
            } else {
                let (c, s) = (obs[2].cos(), obs[2].sin());
                [
                    obs[0] + c * b.centre[0] - s * b.centre[1],
                    obs[1] + s * b.centre[0] + c * b.centre[1],
                ]
            };
            if b.reach.is_finite() {
                let (dx, dy) = (dc[0] - pose[0], dc[1] - pose[1]);
                let r = b.reach + self.half_diagonal;
                if dx * dx + dy * dy > r * r {
                    continue;
                }
            }
            let op = Pose2::new(Vec2::new(obs[0], obs[1]), obs[2]);
            let shape_pose = match b.geometry {
                // A ball sits at its centre.
                Geometry::Ball(_) => Pose2::new(Vec2::new(dc[0], dc[1]), obs[2]),
                _ => op,
            };
            // A boundary whose non-free side holds the centre: back across it by the centre's
            // distance plus the footprint's half width.
            if let Geometry::Polyline(pl, side, depth) = &b.geometry {
                let (dist, crossed) = beyond(pl, *side, obs, pose);
                if let Some(away) = crossed.filter(|_| dist <= *depth) {
                    let h = Hit {
                        t,
                        obstacle: b.id.clone(),
                        depth: dist + self.half_width,
                        away,
                        at: [pose[0], pose[1]],
                    };
                    worst.add(h, b.allow);
                    continue;
                }
                // The footprint lies within its half diagonal of its centre.
                if dist > self.half_diagonal + 1e-9 {
                    continue;
                }
            }
            let at_shape = match b.geometry {
                Geometry::Ball(_) => [dc[0], dc[1], obs[2]],
                _ => obs,
            };
            if self.apart_at(pose, heading, &b.geometry, at_shape) {
                continue;
            }
            let hit =
                match query::contact(&car, &self.footprint, &shape_pose, b.geometry.shape(), 0.0) {
                    Ok(Some(ct)) if ct.dist <= 0.0 => Some(Hit {
                        t,
                        obstacle: b.id.clone(),
                        depth: -ct.dist,
                        away: [-ct.normal1.x, -ct.normal1.y],
                        at: [pose[0], pose[1]],
                    }),
                    _ => None,
                };
            if let Some(h) = hit {
                worst.add(h, b.allow);
            }
        }
        worst
    }

    /// Every contact along sampled poses `(t, x, y, heading)`, with the index of the output
    /// sample it belongs to (a contact between two samples is reported at the nearer one),
    /// checking between samples at sub-samples no more than [`SUBSAMPLE`] apart.
    pub fn contacts(&self, poses: &[[f64; 4]]) -> Vec<(usize, Hit)> {
        let mut out = vec![];
        self.scan(poses, &mut |i, d| {
            out.extend(d.relaxed.map(|h| (i, h)));
            false
        });
        out
    }

    /// The first contact along sampled poses `(t, x, y, heading)`, checking between samples at
    /// sub-samples no more than [`SUBSAMPLE`] apart; a road boundary from map data counts only
    /// deeper than [`MAP_GRAZE`] (or than the start pose already overlaps it): the relaxed
    /// judgement, the verdict's.
    pub fn first_contact(&self, poses: &[[f64; 4]]) -> Option<Hit> {
        self.first_contacts(poses).0
    }

    /// [`World::first_contact`] with every contact counted, map boundaries' grazes too: the
    /// strict judgement, reported beside the relaxed one.
    pub fn first_contact_strict(&self, poses: &[[f64; 4]]) -> Option<Hit> {
        let mut first = None;
        self.scan(poses, &mut |_, d| {
            first = d.strict;
            first.is_some()
        });
        first
    }

    /// The first contacts by the relaxed ([`World::first_contact`]) and the strict judgement
    /// ([`World::first_contact_strict`]) from one scan: the strict one comes no later.
    pub fn first_contacts(&self, poses: &[[f64; 4]]) -> (Option<Hit>, Option<Hit>) {
        let (mut relaxed, mut strict) = (None, None);
        self.scan(poses, &mut |_, d| {
            if strict.is_none() {
                strict = d.strict;
            }
            relaxed = d.relaxed;
            relaxed.is_some()
        });
        (relaxed, strict)
    }

    /// A trajectory's collision verdict from one scan: the first contact by the relaxed
    /// judgement ([`World::first_contact`]), and where there is none and the world has map
    /// boundaries, the first by the strict one (a graze, [`crate::plan::Plan::graze`]).
    pub fn verdict(&self, poses: &[[f64; 4]]) -> (Option<Hit>, Option<Hit>) {
        match self.first_contacts(poses) {
            (None, strict) if self.has_map_boundaries() => (None, strict),
            (relaxed, _) => (relaxed, None),
        }
    }

    /// Whether some obstacle is a road boundary from map data (a strict judgement can differ).
    pub fn has_map_boundaries(&self) -> bool {
        self.bodies.iter().any(|b| b.allow > 0.0)
    }

    /// The deepest contacts at each sample and sub-sample along `poses` where there is one,
    /// in time order, given to `judge` with the index of the output sample it belongs to (the
    /// nearer one), until `judge` says stop.
    fn scan(&self, poses: &[[f64; 4]], judge: &mut dyn FnMut(usize, Deepest) -> bool) {
        if self.bodies.is_empty() || poses.is_empty() {
            return;
        }
        let p0 = poses[0];
        let d = self.deepest(p0[0], [p0[1], p0[2], p0[3]], &mut self.bodies.iter());
        if d.strict.is_some() && judge(0, d) {
            return;
        }
        // Windows of WINDOW intervals share a coarse broad phase; within one, each interval
        // has its own over the window's bodies.
        const WINDOW: usize = 8;
        let mut window = vec![];
        let mut near: Vec<&Body> = vec![];
        let mut start = 1;
        while start < poses.len() {
            let end = (start + WINDOW - 1).min(poses.len() - 1);
            self.window_bodies(&poses[start - 1..=end], &mut window);
            if window.is_empty() {
                start = end + 1;
                continue;
            }
            for i in start..=end {
                let (q, p) = (poses[i - 1], poses[i]);
                near.clear();
                for &k in &window {
                    let b = &self.bodies[k];
                    let (oq, op) = (World::body_pose(b, q[0]), World::body_pose(b, p[0]));
                    if self.near_interval(b, q, p, oq, op) {
                        near.push(b);
                    }
                }
                if near.is_empty() {
                    continue;
                }
                let dh = angle_diff(p[3], q[3]);
                let travel = (p[1] - q[1]).hypot(p[2] - q[2]) + dh.abs() * self.half_diagonal;
                let k = (travel / SUBSAMPLE).ceil().max(1.0) as usize;
                // Sub-samples j = 1..k-1 between the samples, and j = k: the sample itself.
                for j in 1..=k {
                    let w = j as f64 / k as f64;
                    let pose = [
                        q[1] + w * (p[1] - q[1]),
                        q[2] + w * (p[2] - q[2]),
                        q[3] + w * dh,
                    ];
                    let t = if j == k {
                        p[0]
                    } else {
                        q[0] + w * (p[0] - q[0])
                    };
                    let d = self.deepest(t, pose, &mut near.iter().copied());
                    if d.strict.is_some() && judge(if w < 0.5 { i - 1 } else { i }, d) {
                        return;
                    }
                }
            }
            start = end + 1;
        }
    }
}

/// The deepest contacts at one pose: every contact counted (`strict`), and only those deeper
/// than their body's allowance (`relaxed`, the verdict's).
#[derive(Default)]
struct Deepest {
    relaxed: Option<Hit>,
    strict: Option<Hit>,
}

impl Deepest {
    /// Adds contact `h` with a body that may be grazed `allow` deep.
    fn add(&mut self, h: Hit, allow: f64) {
        if h.depth > allow && self.relaxed.as_ref().is_none_or(|w| h.depth > w.depth) {
            self.relaxed = Some(h.clone());
        }
        if self.strict.as_ref().is_none_or(|w| h.depth > w.depth) {
            self.strict = Some(h);
        }
    }
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = a - b;
    d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round()
}

/// The footprint's centre against a boundary at `line` (its pose, `[x, y, heading]`): its
/// distance from the line, and when it lies on the non-free side, the direction back to the
/// free side. Read in the line's own frame (the centre moved into it once), nearest segment by
/// squared distance.
fn beyond(pl: &Polyline, side: Side, line: [f64; 3], car: [f64; 3]) -> (f64, Option<[f64; 2]>) {
    let verts = pl.vertices();
    let (c, s) = (line[2].cos(), line[2].sin());
    let (dx, dy) = (car[0] - line[0], car[1] - line[1]);
    let q = [c * dx + s * dy, -s * dx + c * dy];
    let mut best = (f64::INFINITY, 0.0, [0.0, 0.0], false);
    let last = verts.len().saturating_sub(2);
    for k in 0..verts.len().saturating_sub(1) {
        let (a, b) = ([verts[k].x, verts[k].y], [verts[k + 1].x, verts[k + 1].y]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        if len2 == 0.0 {
            continue;
        }
        let raw = ((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / len2;
        let w = raw.clamp(0.0, 1.0);
        let (ex, ey) = (q[0] - (a[0] + w * d[0]), q[1] - (a[1] + w * d[1]));
        let dist2 = ex * ex + ey * ey;
        if dist2 < best.0 {
            // Left of the segment: positive cross product.
            let cross = d[0] * (q[1] - a[1]) - d[1] * (q[0] - a[0]);
            // Nearest to an end of the boundary from beyond it: no side there.
            let outside = (k == 0 && raw < 0.0) || (k == last && raw > 1.0);
            best = (dist2, cross, d, outside);
        }
    }
    let (dist2, cross, d, outside) = best;
    let dist = dist2.sqrt();
    if outside || !dist2.is_finite() {
        return (dist, None);
    }
    let l = d[0].hypot(d[1]);
    // The segment's left normal, in the scenario frame.
    let (nx, ny) = (-d[1] / l, d[0] / l);
    let left = [c * nx - s * ny, s * nx + c * ny];
    match side {
        Side::Left if cross < 0.0 => (dist, Some(left)),
        Side::Right if cross > 0.0 => (dist, Some([-left[0], -left[1]])),
        _ => (dist, None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// The scan without any broad phase: every body at every sub-sample.
    fn brute(w: &World, poses: &[[f64; 4]]) -> Vec<(usize, Hit)> {
        let mut out = vec![];
        let p0 = poses[0];
        if let Some(h) = w.at(p0[0], [p0[1], p0[2], p0[3]]) {
            out.push((0, h));
        }
        for i in 1..poses.len() {
            let (q, p) = (poses[i - 1], poses[i]);
            let dh = angle_diff(p[3], q[3]);
            let travel = (p[1] - q[1]).hypot(p[2] - q[2]) + dh.abs() * w.half_diagonal;
            let k = (travel / SUBSAMPLE).ceil().max(1.0) as usize;
            for j in 1..=k {
                let u = j as f64 / k as f64;
                let pose = [
                    q[1] + u * (p[1] - q[1]),
                    q[2] + u * (p[2] - q[2]),
                    q[3] + u * dh,
                ];
                let t = if j == k {
                    p[0]
                } else {
                    q[0] + u * (p[0] - q[0])
                };
                if let Some(h) = w.at_among(t, pose, &mut w.bodies.iter(), false) {
                    out.push((if u < 0.5 { i - 1 } else { i }, h));
                }
            }
        }
        out
    }

    #[test]
    fn broad_phases_change_no_contact() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut sc = Scenario::load(&root.join("scenarios/overtaking.toml")).unwrap();
        sc.obstacles.clear();
        // Boxes off their reference point, turning and moving, some appearing late or
        // vanishing (no hold); circles; a finite-depth kerb and a static polygon.
        for k in 0..24 {
            let f = k as f64;
            let lane = [-3.5, 0.0, 3.5, 7.0][k % 4];
            let traj = vec![
                [0.3 * f, -20.0 + 7.0 * f, lane, 0.1 * f],
                [
                    4.0 + 0.2 * f,
                    10.0 + 5.0 * f,
                    lane + 1.5 - 0.1 * f,
                    -0.4 + 0.05 * f,
                ],
                [9.0, 30.0 + 4.0 * f, lane, 2.0],
            ];
            sc.obstacles.push(match k % 3 {
                0 => Obstacle::oriented_box(
                    format!("box{k}"),
                    [0.5 * f - 3.0, 0.7],
                    [4.5, 1.8],
                    0.2 * f,
                )
                .with_trajectory(traj)
                .with_hold(k % 2 == 0),
                1 => Obstacle::circle(format!("ball{k}"), [1.5, -0.5], 0.4 + 0.05 * f)
                    .with_trajectory(traj)
                    .with_hold(k % 4 == 1),
                _ => Obstacle::oriented_box(
                    format!("still{k}"),
                    [8.0 * f, lane + 0.8],
                    [2.0, 1.0],
                    0.3,
                ),
            });
        }
        sc.obstacles.push(Obstacle::polyline(
            "kerb",
            vec![[-20.0, -4.0], [60.0, -3.0], [200.0, -5.0]],
            Side::Left,
            Some(2.0),
        ));
        let w = World::new(&sc).unwrap();
        // A weaving path with turns, 12 s at 0.1 s.
        let poses: Vec<[f64; 4]> = (0..121)
            .map(|i| {
                let t = i as f64 * 0.1;
                [t, 11.0 * t, 3.0 * (0.6 * t).sin(), 0.5 * (0.6 * t).cos()]
            })
            .collect();
        let fast = w.contacts(&poses);
        let slow = brute(&w, &poses);
        assert_eq!(fast, slow);
        // The comparison means something: contacts with several bodies, and many bodies
        // that never come near.
        let touched: std::collections::BTreeSet<&str> =
            fast.iter().map(|(_, h)| h.obstacle.as_str()).collect();
        assert!(touched.len() >= 5, "{touched:?}");
        assert!(fast.len() > 20, "{}", fast.len());
        assert_eq!(
            w.first_contact(&poses),
            slow.first().map(|(_, h)| h.clone())
        );
    }

    /// The separating-axis pre-test never skips a pair that parry finds touching, and skips
    /// most of the pairs that are apart.
    #[test]
    fn the_separating_axis_test_skips_only_pairs_apart() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut sc = Scenario::load(&root.join("scenarios/overtaking.toml")).unwrap();
        sc.obstacles.clear();
        for k in 0..6 {
            let f = k as f64;
            sc.obstacles.push(Obstacle::oriented_box(
                format!("box{k}"),
                [0.3 * f, -0.2 * f],
                [1.0 + f, 0.8 + 0.3 * f],
                0.4 * f,
            ));
            sc.obstacles.push(Obstacle::circle(
                format!("ball{k}"),
                [0.0, 0.0],
                0.3 + 0.4 * f,
            ));
        }
        sc.obstacles.push(Obstacle::polygon(
            "tri",
            vec![[0.0, 0.0], [3.0, 0.5], [1.0, 2.5]],
        ));
        sc.obstacles.push(Obstacle::polyline(
            "kerb",
            vec![[-6.0, 1.0], [-2.0, 1.5], [1.0, 3.0], [2.0, 6.0]],
            Side::Left,
            None,
        ));
        let w = World::new(&sc).unwrap();
        let (mut skipped, mut apart, mut touching) = (0, 0, 0);
        for i in 0..4000 {
            let f = i as f64;
            let pose = [8.0 * (0.37 * f).sin(), 6.0 * (0.23 * f).cos(), 0.71 * f];
            let car = Pose2::new(Vec2::new(pose[0], pose[1]), pose[2]);
            for b in &w.bodies {
                let shape = [1.0 - 0.001 * f, -0.5, 0.9 + 0.013 * f];
                let sp = Pose2::new(Vec2::new(shape[0], shape[1]), shape[2]);
                let ct = query::contact(&car, &w.footprint, &sp, b.geometry.shape(), 0.0).unwrap();
                let touches = matches!(ct, Some(c) if c.dist <= 0.0);
                let skip = w.apart(pose, &b.geometry, shape);
                assert!(!(skip && touches), "{} at {pose:?}", b.id);
                if touches {
                    touching += 1;
                } else {
                    apart += 1;
                    skipped += skip as usize;
                }
            }
        }
        assert!(touching > 1000 && apart > 1000, "{touching} {apart}");
        assert!(skipped as f64 > 0.9 * apart as f64, "{skipped} of {apart}");
    }
}
