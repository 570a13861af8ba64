//! Collision-free plans on the shipped obstacle scenarios, confirmed by a dense check written
//! here independently of parry2d: the footprint every 10 ms (poses interpolated linearly between
//! the output samples) against every obstacle by separating axes.

use primo::model::library::Library;
use primo::plan::{self, JoinMode, PlanError};
use primo::scenario::{Obstacle, Scenario, Side};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

type P = [f64; 2];

fn rect(c: P, heading: f64, hl: f64, hw: f64) -> Vec<P> {
    let (co, si) = (heading.cos(), heading.sin());
    [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .iter()
        .map(|(x, y)| [c[0] + co * x - si * y, c[1] + si * x + co * y])
        .collect()
}

/// Separating axes of two convex polygons (a segment is a polygon of two points).
fn overlap(a: &[P], b: &[P]) -> bool {
    for poly in [a, b] {
        let n = poly.len();
        for i in 0..n {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let axis = [-(q[1] - p[1]), q[0] - p[0]];
            if axis == [0.0, 0.0] {
                continue;
            }
            let proj = |s: &[P]| {
                s.iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        let d = v[0] * axis[0] + v[1] * axis[1];
                        (lo.min(d), hi.max(d))
                    })
            };
            let ((a0, a1), (b0, b1)) = (proj(a), proj(b));
            if a1 < b0 || b1 < a0 {
                return false;
            }
        }
    }
    true
}

fn posed(pts: &[P], pose: [f64; 3]) -> Vec<P> {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    pts.iter()
        .map(|p| [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]])
        .collect()
}

fn pose_at(traj: &[[f64; 4]], hold: bool, t: f64) -> Option<[f64; 3]> {
    if traj.is_empty() {
        return Some([0.0, 0.0, 0.0]);
    }
    let (first, last) = (traj[0], traj[traj.len() - 1]);
    if t < first[0] || t > last[0] {
        if !hold {
            return None;
        }
        let e = if t < first[0] { first } else { last };
        return Some([e[1], e[2], e[3]]);
    }
    for w in traj.windows(2) {
        if t >= w[0][0] && t <= w[1][0] {
            let u = (t - w[0][0]) / (w[1][0] - w[0][0]);
            return Some([0, 1, 2].map(|k| w[0][k + 1] + u * (w[1][k + 1] - w[0][k + 1])));
        }
    }
    Some([last[1], last[2], last[3]])
}

/// Whether the footprint `car` (centre `c`) collides with obstacle `o` at time `t`.
fn collides(o: &Obstacle, t: f64, car: &[P], c: P) -> bool {
    let Some(pose) = pose_at(
        o.trajectory(),
        matches!(
            o,
            Obstacle::Box { hold: true, .. }
                | Obstacle::Polygon { hold: true, .. }
                | Obstacle::Circle { hold: true, .. }
                | Obstacle::Polyline { hold: true, .. }
        ),
        t,
    ) else {
        return false;
    };
    match o {
        Obstacle::Box {
            center,
            size,
            heading,
            ..
        } => overlap(
            car,
            &posed(&rect(*center, *heading, size[0] / 2.0, size[1] / 2.0), pose),
        ),
        Obstacle::Polygon { points, .. } => overlap(car, &posed(points, pose)),
        Obstacle::Circle { center, radius, .. } => {
            // A circle as a 64-gon circumscribing it (conservative).
            let r = radius / (std::f64::consts::PI / 64.0).cos();
            let pts: Vec<P> = (0..64)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 64.0;
                    [center[0] + r * a.cos(), center[1] + r * a.sin()]
                })
                .collect();
            overlap(car, &posed(&pts, pose))
        }
        Obstacle::Polyline {
            points,
            free_side,
            depth,
            ..
        } => {
            let pts = posed(points, pose);
            let touches = pts.windows(2).any(|w| overlap(car, w));
            // The centre on the non-free side of the nearest segment, within the depth, and
            // not beyond the line's ends.
            let mut best = (f64::INFINITY, 0.0, false);
            let last = pts.len() - 2;
            for (k, w) in pts.windows(2).enumerate() {
                let d = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
                let l2 = d[0] * d[0] + d[1] * d[1];
                let raw = ((c[0] - w[0][0]) * d[0] + (c[1] - w[0][1]) * d[1]) / l2;
                let s = raw.clamp(0.0, 1.0);
                let q = [w[0][0] + s * d[0], w[0][1] + s * d[1]];
                let dist = (c[0] - q[0]).hypot(c[1] - q[1]);
                if dist < best.0 {
                    let outside = (k == 0 && raw < 0.0) || (k == last && raw > 1.0);
                    best = (
                        dist,
                        d[0] * (c[1] - w[0][1]) - d[1] * (c[0] - w[0][0]),
                        outside,
                    );
                }
            }
            let wrong = !best.2
                && best.0 <= depth.unwrap_or(f64::INFINITY)
                && match free_side {
                    Side::Left => best.1 < 0.0,
                    Side::Right => best.1 > 0.0,
                };
            touches || wrong
        }
        other => panic!("the reference check has no rule for the shape of {other:?}"),
    }
}

/// The dense check: the first time (every 10 ms) the footprint touches an obstacle.
fn dense(sc: &Scenario, p: &plan::Plan) -> Option<(f64, String)> {
    let (hl, hw) = (
        sc.vehicle.length / 2.0 + sc.vehicle.margin,
        sc.vehicle.width / 2.0 + sc.vehicle.margin,
    );
    for w in p.samples.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let steps = ((b.t - a.t) / 0.01).round() as usize;
        let mut dh = b.heading - a.heading;
        dh -= std::f64::consts::TAU * (dh / std::f64::consts::TAU).round();
        for k in 0..=steps {
            let u = k as f64 / steps as f64;
            let t = a.t + u * (b.t - a.t);
            let c = [a.x + u * (b.x - a.x), a.y + u * (b.y - a.y)];
            let car = rect(c, a.heading + u * dh, hl, hw);
            for o in &sc.obstacles {
                if collides(o, t, &car, c) {
                    return Some((t, o.id().to_string()));
                }
            }
        }
    }
    None
}

#[test]
fn shipped_obstacle_scenarios_plan_collision_free() {
    let lib = Library::load(&root().join("library")).unwrap();
    let mut avoided = 0;
    for file in ["parked_car.toml", "overtaking.toml", "turn_with_kerb.toml"] {
        let sc = Scenario::load(&root().join("scenarios").join(file)).unwrap();
        let (p, before) = plan::plan_optimised(&sc, &lib).unwrap();
        assert!(p.collision.is_none(), "{file}: {:?}", p.collision);
        assert_eq!(
            dense(&sc, &p),
            None,
            "{file}: the dense check finds a contact"
        );
        assert!(p.compliance.as_ref().unwrap().compliant, "{file}");
        // The library's checker and the dense one agree on the unoptimised plan too.
        assert_eq!(
            before.collision.is_some(),
            dense(&sc, &before).is_some(),
            "{file}"
        );
        if before.collision.is_some() {
            avoided += 1;
        }
    }
    assert!(
        avoided >= 2,
        "scenarios that need the optimiser to avoid an obstacle: {avoided}"
    );
}

#[test]
fn an_unavoidable_obstacle_names_itself() {
    let lib = Library::load(&root().join("library")).unwrap();
    let sc = Scenario::load(&root().join("scenarios/blocked_lane.toml")).unwrap();
    let e = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap_err();
    let PlanError::Optimise(primo::plan::optimise::OptimiseError::Collision {
        obstacle, t, ..
    }) = &e
    else {
        panic!("expected the collision error, got {e}");
    };
    assert_eq!(obstacle, "stopped_car");
    assert!(*t > 0.0 && *t < 3.0, "{e}");
    // With a limit that allows the swerve, the same request plans collision-free.
    let mut easier = sc.clone();
    easier.limits.as_mut().unwrap().accel = 6.0;
    let (p, _) = plan::plan_optimised(&easier, &lib).unwrap();
    assert!(p.collision.is_none());
    assert_eq!(dense(&easier, &p), None);
}

#[test]
fn an_obstacle_on_the_start_pose_is_an_error() {
    let lib = Library::load(&root().join("library")).unwrap();
    let mut sc = Scenario::load(&root().join("scenarios/parked_car.toml")).unwrap();
    if let Obstacle::Box { center, .. } = &mut sc.obstacles[0] {
        *center = [1.0, 0.5];
    }
    let e = plan::plan(&sc, &lib, JoinMode::Proposed).unwrap_err();
    assert!(matches!(e, PlanError::Scenario(_)), "{e}");
    assert!(
        e.to_string().contains("parked_car") && e.to_string().contains("start pose"),
        "{e}"
    );
}

/// A road boundary from map data (`map = true`) may be grazed: a footprint over the line by at
/// most `MAP_GRAZE` is no contact by the verdict's judgement and one by the strict judgement;
/// deeper is a contact by both, and a boundary without `map` counts every graze. A start pose
/// that already overlaps a map boundary may keep that depth but not go deeper.
#[test]
fn a_map_boundary_may_be_grazed_by_at_most_map_graze() {
    use primo::plan::collision::{World, MAP_GRAZE};
    use primo::scenario::{SequenceEntry, StartState};
    // The line y = 1.9, free below; the footprint (margin 0) 1.8 m wide, heading 0: its top at
    // y + 0.9, so at y it is over the line by y + 0.9 - 1.9.
    let line = |map: bool| {
        let o = Obstacle::polyline("kerb", vec![[-100.0, 1.9], [100.0, 1.9]], Side::Right, None);
        if map {
            o.from_map()
        } else {
            o
        }
    };
    let scenario = |y0: f64, map: bool| {
        let mut sc = Scenario::new(
            StartState::new([0.0, y0], 0.0, 10.0),
            vec![SequenceEntry::new("lane_keep_high", 3.0, [30.0, y0])],
        );
        sc.vehicle = primo::scenario::Vehicle::new(4.5, 1.8);
        sc.obstacles = vec![line(map)];
        sc
    };
    let at = |y: f64| vec![[0.0, 0.0, y, 0.0], [0.1, 1.0, y, 0.0]];
    let over = |d: f64| 1.9 - 0.9 + d;
    let free = World::new(&scenario(0.0, true)).unwrap();
    let strict = World::new(&scenario(0.0, false)).unwrap();
    for d in [0.01, 0.03, 0.049] {
        assert_eq!(free.first_contact(&at(over(d))), None, "{d}");
        let h = free.first_contact_strict(&at(over(d))).unwrap();
        assert!((h.depth - d).abs() < 1e-6, "{d}: {}", h.depth);
        let h = strict.first_contact(&at(over(d))).unwrap();
        assert!((h.depth - d).abs() < 1e-6);
    }
    for d in [0.051, 0.2] {
        let h = free.first_contact(&at(over(d))).unwrap();
        assert!((h.depth - d).abs() < 1e-6 && h.depth > MAP_GRAZE);
    }
    // Starting 0.3 m over it: that depth may be kept, a deeper one may not.
    let start = World::new(&scenario(over(0.3), true)).unwrap();
    let from = |y: f64| vec![[0.0, 0.0, y, 0.0], [0.1, 1.0, y, 0.0]];
    assert_eq!(start.first_contact(&from(over(0.3))), None);
    assert_eq!(start.first_contact(&from(over(0.1))), None);
    assert!(start.first_contact(&from(over(0.35))).is_some());
    // ... and a plan from there is not refused for its start pose.
    let lib = Library::load(&root().join("library")).unwrap();
    let p = plan::plan(&scenario(over(0.3), true), &lib, JoinMode::Proposed).unwrap();
    assert_eq!(p.samples[0].y, over(0.3));
    assert!(matches!(
        plan::plan(&scenario(over(0.3), false), &lib, JoinMode::Proposed),
        Err(PlanError::Scenario(_))
    ));
}
