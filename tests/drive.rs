//! The closed loop ([`primo::plan::drive::Drive`]): a step continues the running plan from the
//! executed state with position, velocity and acceleration continuous, reproduces it under
//! perfect tracking in an unchanged world, and a drive to the end is judged by the
//! independent checker and collision check on the executed trajectory alone.

use primo::model::library::Library;
use primo::plan::check;
use primo::plan::collision::World;
use primo::plan::drive::{Drive, DriveSettings, Replan, State, Stepped};
use primo::plan::planner::Planner;
use primo::plan::Plan;
use primo::scenario::{Limits, Scenario};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn planner() -> Planner {
    Planner::new(Library::load(&root().join("library")).unwrap())
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&root().join("scenarios").join(name)).unwrap()
}

/// The plan's sample at time `t`.
fn at(p: &Plan, t: f64) -> &primo::plan::Sample {
    p.samples
        .iter()
        .find(|s| (s.t - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no sample at {t} s"))
}

/// The start state of a request (at rest acceleration: the first step does not read it).
fn start_state(sc: &Scenario) -> State {
    State {
        pos: sc.start.position(),
        vel: sc.start.velocity(),
        acc: [0.0; 2],
    }
}

/// With the state the running plan has at each step and the same world, every step returns
/// that plan from there on, until the sequence no longer covers the horizon (lane keeping is
/// then appended and the plan changes beyond it).
#[test]
fn a_step_with_perfect_tracking_reproduces_the_running_plan() {
    let planner = planner();
    for name in ["double_lane_change.toml", "overtaking.toml"] {
        let sc = scenario(name);
        let mut drive = Drive::new(sc.clone()).unwrap();
        let total: f64 = sc.sequence.iter().map(|e| e.duration).sum();
        let first = drive
            .step(&planner, &start_state(&sc), 0.0, &sc.obstacles)
            .unwrap();
        assert_eq!(first.how, Stepped::Planned);
        let mut running = first.plan;
        let mut steps = 0;
        for c in 1.. {
            let t = c as f64 * sc.dt;
            if t + 5.0 > total - 1e-9 {
                break;
            }
            let state = State::of(at(&running, t));
            let step = drive.step(&planner, &state, t, &sc.obstacles).unwrap();
            assert_eq!(step.how, Stepped::Planned, "{name} at {t} s");
            let mut worst = 0.0f64;
            for s in &step.plan.samples {
                let r = at(&running, s.t);
                worst = worst.max((s.x - r.x).hypot(s.y - r.y));
            }
            assert!(
                worst < 1e-8,
                "{name} at {t} s: {worst:e} m from the running plan"
            );
            assert!((step.plan.samples[0].t - t).abs() < 1e-12);
            running = step.plan;
            steps += 1;
        }
        assert!(steps >= 10, "{name}: {steps} steps");
    }
}

/// From a disturbed state (position, velocity and acceleration moved), the step's plan starts
/// at that state: position, velocity and acceleration are continuous at the step.
#[test]
fn a_step_from_a_disturbed_state_starts_at_it() {
    let planner = planner();
    let sc = scenario("double_lane_change.toml");
    let mut drive = Drive::new(sc.clone()).unwrap();
    let mut plan = drive
        .step(&planner, &start_state(&sc), 0.0, &sc.obstacles)
        .unwrap()
        .plan;
    for (c, push) in [
        (5, 0.05),
        (12, -0.08),
        (20, 0.1),
        (33, -0.04),
        (47, 0.06),
        (70, 0.03),
    ] {
        let t = c as f64 * sc.dt;
        let mut state = State::of(at(&plan, t));
        state.pos[1] += push;
        state.vel[0] -= 4.0 * push;
        state.vel[1] += 2.0 * push;
        state.acc[0] += 5.0 * push;
        state.acc[1] -= 3.0 * push;
        let step = drive.step(&planner, &state, t, &sc.obstacles).unwrap();
        assert_eq!(step.how, Stepped::Planned, "at {t} s");
        let s = step.plan.samples[0];
        for (got, want) in [
            ([s.x, s.y], state.pos),
            ([s.vx, s.vy], state.vel),
            ([s.ax, s.ay], state.acc),
        ] {
            for axis in 0..2 {
                assert!(
                    (got[axis] - want[axis]).abs() < 1e-6,
                    "at {t} s: {got:?} vs {want:?}"
                );
            }
        }
        let c = step.plan.compliance.as_ref().unwrap();
        assert!(c.compliant, "at {t} s: {c:?}");
        plan = step.plan;
    }
}

/// A drive at 10 Hz to the end of the sequence and 3 s beyond: the executed trajectory (the
/// plans' samples at the steps) keeps the limit by the checker from the start state alone and
/// touches no obstacle; it passes the request's targets.
#[test]
fn a_drive_to_the_end_keeps_the_limits_on_the_executed_trajectory() {
    let planner = planner();
    for name in [
        "double_lane_change.toml",
        "parked_car.toml",
        "overtaking.toml",
    ] {
        let sc = scenario(name);
        let mut drive = Drive::new(sc.clone()).unwrap();
        let total: f64 = sc.sequence.iter().map(|e| e.duration).sum();
        let mut state = start_state(&sc);
        let mut executed = vec![];
        let cycles = ((total + 3.0) / sc.dt).round() as usize;
        for c in 0..=cycles {
            let t = c as f64 * sc.dt;
            let step = drive.step(&planner, &state, t, &sc.obstacles).unwrap();
            assert_eq!(step.how, Stepped::Planned, "{name} at {t} s");
            let s = step.plan.samples[0];
            executed.push([s.t, s.x, s.y, s.heading]);
            state = State::of(at(&step.plan, t + sc.dt));
        }
        let pts: Vec<[f64; 2]> = executed.iter().map(|p| [p[1], p[2]]).collect();
        let limits = sc.limits.unwrap();
        let c = check::compliance(&pts, sc.dt, sc.start.velocity(), sc.start.heading, &limits);
        assert!(c.compliant, "{name}: {:?}", c.violations);
        let world = World::new(&sc).unwrap();
        assert_eq!(world.first_contact(&executed), None, "{name}");
        for e in &sc.sequence {
            let d = check::distance_to_polyline(e.target, &pts);
            assert!(d < 1.0, "{name}: target {:?} missed by {d:.2} m", e.target);
        }
    }
}

/// A step that cannot plan says so: from an executed acceleration no plan within the limit can
/// start with, the last plan (still collision-free and compliant) goes on; when an obstacle
/// closes the road ahead, the step brakes to a stop before it within the vehicle's limit.
#[test]
fn a_step_that_cannot_plan_keeps_the_last_plan_or_brakes() {
    let planner = planner();
    let sc = scenario("double_lane_change.toml");
    let mut drive = Drive::new(sc.clone()).unwrap();
    let plan = drive
        .step(&planner, &start_state(&sc), 0.0, &sc.obstacles)
        .unwrap()
        .plan;
    // An acceleration of 30 m/s^2 at the step: nothing within 4 m/s^2 starts from it.
    let mut state = State::of(at(&plan, 1.0));
    state.acc = [0.0, 30.0];
    let step = drive.step(&planner, &state, 1.0, &sc.obstacles).unwrap();
    match &step.how {
        Stepped::Kept { why } => assert!(!why.is_empty()),
        other => panic!("kept expected, got {other:?}"),
    }
    let s = step.plan.samples[0];
    assert!((s.t - 1.0).abs() < 1e-9);
    let r = at(&plan, 1.0);
    assert!((s.x - r.x).abs() < 1e-12 && (s.y - r.y).abs() < 1e-12);
    assert!(step.plan.compliance.as_ref().unwrap().compliant);

    // A wall across both lanes 60 m ahead of the vehicle at 2 s.
    let ahead = State::of(at(&plan, 2.0));
    let mut world = sc.obstacles.clone();
    let wall_x = ahead.pos[0] + 60.0;
    world.push(primo::scenario::Obstacle::oriented_box(
        "wall",
        [wall_x, 1.75],
        [1.0, 12.0],
        0.0,
    ));
    let step = drive.step(&planner, &ahead, 2.0, &world).unwrap();
    match &step.how {
        Stepped::Braking { why } => assert!(why.contains("wall"), "{why}"),
        other => panic!("braking expected, got {other:?}"),
    }
    let p = &step.plan;
    let end = p.samples.last().unwrap();
    assert!(end.speed < 0.5, "ends at {} m/s", end.speed);
    assert!(
        end.x < wall_x - 0.5 - sc.vehicle.length / 2.0,
        "stops at x = {}",
        end.x
    );
    let mut judged = sc.clone();
    judged.obstacles = world;
    let poses = p.poses();
    assert_eq!(World::new(&judged).unwrap().first_contact(&poses), None);
    let pts = p.points();
    let s0 = p.samples[0];
    let hard = Limits::accel(sc.limits.unwrap().accel);
    let c = check::compliance(&pts, sc.dt, [s0.vx, s0.vy], s0.heading, &hard);
    assert!(c.compliant, "{:?}", c.violations);
}

/// A braking plan that starts at its deceleration stops where constant deceleration stops,
/// `v^2 / (2 a)` along the heading, after `v / a`, and stands there.
#[test]
fn a_braking_plan_stops_where_constant_deceleration_does() {
    let mut sc = scenario("double_lane_change.toml");
    sc.start = primo::scenario::StartState::new([3.0, -1.0], 0.4, 15.0);
    let a = primo::plan::drive::BRAKING_SHARE * sc.limits.unwrap().accel;
    let dir = [0.4f64.cos(), 0.4f64.sin()];
    let p = primo::plan::drive::braking(&sc, [-a * dir[0], -a * dir[1]]).unwrap();
    assert_eq!(p.join, primo::plan::JoinMode::Braking);
    let stop = 15.0 * 15.0 / (2.0 * a);
    let end = p.samples.last().unwrap();
    assert!((end.x - (3.0 + stop * dir[0])).abs() < 1e-9, "{}", end.x);
    assert!((end.y - (-1.0 + stop * dir[1])).abs() < 1e-9, "{}", end.y);
    assert_eq!(end.speed, 0.0);
    let stands = p.samples.iter().find(|s| s.speed == 0.0).unwrap().t;
    let t_stop = 15.0 / a;
    assert!(stands >= t_stop - 1e-9 && stands < t_stop + sc.dt + 1e-9);
    assert!((end.t - stands - primo::plan::drive::BRAKING_STAND).abs() < 1e-9);
    assert!(p.compliance.as_ref().unwrap().compliant);
    assert!(p.metrics.a_max <= a * (1.0 + 1e-9), "{}", p.metrics.a_max);
}

/// Optimising at every step ([`Replan::Always`]) moves the plan a little at each step even with
/// perfect tracking in an unchanged world (the running primitive's parameters shaped the past
/// too, and constraints before the step drop out): within the figures its documentation gives.
#[test]
fn optimising_at_every_step_moves_the_plan_by_millimetres_to_centimetres() {
    let planner = planner();
    for (name, bound) in [("double_lane_change.toml", 6e-3), ("overtaking.toml", 0.07)] {
        let sc = scenario(name);
        let settings = DriveSettings {
            replan: Replan::Always,
            ..DriveSettings::default()
        };
        let mut drive = Drive::with_settings(sc.clone(), settings).unwrap();
        let total: f64 = sc.sequence.iter().map(|e| e.duration).sum();
        let mut running = drive
            .step(&planner, &start_state(&sc), 0.0, &sc.obstacles)
            .unwrap()
            .plan;
        let mut worst = 0.0f64;
        for c in 1.. {
            let t = c as f64 * sc.dt;
            if t + 5.0 > total - 1e-9 {
                break;
            }
            let step = drive
                .step(&planner, &State::of(at(&running, t)), t, &sc.obstacles)
                .unwrap();
            assert!(
                step.plan.optimiser.is_some(),
                "{name} at {t} s: not optimised"
            );
            for s in &step.plan.samples {
                let r = at(&running, s.t);
                worst = worst.max((s.x - r.x).hypot(s.y - r.y));
            }
            running = step.plan;
        }
        assert!(worst < bound, "{name}: {worst} m");
        eprintln!("{name}: at most {worst:.2e} m per step");
    }
}

/// `primo eval replay --drive`'s figures of a replay driven in a closed loop agree with the
/// executed trajectory judged here: its deviation from the human recomputed from the samples
/// and the reference (interpolated here), the checker's limits and the collision check against
/// the recorded vehicles; a lane change stays within 1 m of the human on average.
#[test]
fn a_replay_driven_in_a_closed_loop_is_judged_against_the_human() {
    let planner = planner();
    let sc = scenario("ngsim/lane_change_008.toml");
    let settings = primo::eval::drive::Settings::default();
    let d = primo::eval::replay::driven(&sc, &planner, &settings).unwrap();
    let run = primo::eval::drive::drive(&planner, &sc, &settings).unwrap();
    let e = &run.executed;
    assert_eq!(e.samples.len(), d.cycles);
    let reference = &sc.source.as_ref().unwrap().reference;
    let mut sum = 0.0;
    for s in &e.samples {
        let k = reference.iter().position(|r| r[0] >= s.t - 1e-9).unwrap();
        let r = reference[k];
        assert!(
            (r[0] - s.t).abs() < 1e-6,
            "the reference has a sample at {}",
            s.t
        );
        sum += (s.x - r[1]).hypot(s.y - r[2]);
    }
    let mean = sum / e.samples.len() as f64;
    assert!(
        (mean - d.mean_deviation).abs() < 1e-9,
        "{mean} vs {}",
        d.mean_deviation
    );
    assert!(d.mean_deviation < 1.0, "{}", d.mean_deviation);
    let pts = e.points();
    let c = check::compliance(
        &pts,
        sc.dt,
        sc.start.velocity(),
        sc.start.heading,
        &sc.limits.unwrap(),
    );
    assert!(c.compliant && d.compliant);
    assert_eq!(World::new(&sc).unwrap().first_contact(&e.poses()), None);
    assert_eq!(d.collision, None);
    // The import's goal: within 2 m of the human's end point, within 1 s of the human's end
    // time, judged here from the reference.
    let end = reference[reference.len() - 1];
    let reached = e
        .samples
        .iter()
        .find(|s| (s.x - end[1]).hypot(s.y - end[2]) <= 2.0 && (s.t - end[0]).abs() <= 1.0)
        .map(|s| s.t);
    assert_eq!(reached, d.reached_at);
    assert!(reached.is_some());
    assert_eq!(run.ended, "goal");
}

/// A replay's goal region (the human's end point, 2 m, +- 1 s) lets a closed loop whose
/// horizon runs past it keep the sequence's timing: the loop reaches the goal no later than
/// the sequence's end time, when the human reaches the end point (when the goal's rows held at
/// the latest time of the goal's interval, the loop slowed to be there then: lane_change_037
/// reached it 0.8 s late, 4 m behind the human on average).
#[test]
fn a_drive_keeps_the_sequences_timing_towards_a_goal_its_horizon_runs_past() {
    let planner = planner();
    for name in ["ngsim/lane_change_037.toml", "ngsim/lane_change_008.toml"] {
        let sc = scenario(name);
        assert!(!sc.goal.is_empty(), "{name}: the import writes a goal");
        let duration: f64 = sc.sequence.iter().map(|e| e.duration).sum();
        assert!(duration < primo::plan::drive::DriveSettings::default().horizon);
        let run =
            primo::eval::drive::drive(&planner, &sc, &primo::eval::drive::Settings::default())
                .unwrap();
        assert_eq!(run.ended, "goal", "{name}");
        let end = run.executed.samples.last().unwrap().t;
        assert!(
            end <= duration + 1e-9,
            "{name}: the goal at {end} s, the sequence ends at {duration} s"
        );
    }
}

/// Past the request's sequence the horizon is lane keeping straight on, a guess that knows no
/// road: where that guess cannot be planned (here a wall across the road 20 m past the goal,
/// closer than the vehicle stops from 15 m/s within 4 m/s^2: (15^2 / 8) = 28 m), a step plans
/// the request's sequence alone, as the first step does, instead of keeping its last plan or
/// braking: every cycle plans, only the first optimises, and the drive meets the goal.
#[test]
fn a_step_whose_filled_horizon_fails_plans_the_sequence_alone() {
    let planner = planner();
    let sc = Scenario::from_toml(
        "wall.toml",
        r#"
dt = 0.1
[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 15.0
[[sequence]]
primitive = "lane_keep_high"
duration = 2.0
target = [30.0, 0.0]
[vehicle]
length = 4.5
width = 1.8
[limits]
accel = 4.0
[[goal]]
time = [1.8, 2.2]
[[goal.position]]
shape = "circle"
center = [30.0, 0.0]
radius = 2.0
[[obstacles]]
shape = "box"
id = "wall"
center = [50.0, 0.0]
size = [4.0, 100.0]
"#,
    )
    .unwrap();
    // The wall is in the filled horizon's way: no plan of the sequence and one lane keeping
    // clears it.
    let mut filled = sc.clone();
    filled.goal.clear();
    filled.sequence.push(primo::scenario::SequenceEntry::new(
        "lane_keep_high",
        3.0,
        [75.0, 0.0],
    ));
    assert!(planner.plan(&filled).is_err());
    let run =
        primo::eval::drive::drive(&planner, &sc, &primo::eval::drive::Settings::default()).unwrap();
    assert!(run.cycles.len() > 10);
    for c in &run.cycles {
        assert_eq!(c.how, "planned", "at {} s", c.t);
    }
    // After the first, the steps continue the sequence's plan as it is (the filling failed
    // once: they try the sequence alone first, and with perfect tracking it holds).
    assert!(run.cycles[0].optimised);
    assert!(run.cycles[1..].iter().all(|c| !c.optimised));
    assert_eq!(run.ended, "goal");
    assert!(run.succeeded());
}

/// A drive whose plans need the vehicle's own limit (blocked_lane: a stopped car no plan
/// within 1.5 m/s^2 clears, the vehicle's own limit 6 m/s^2) is judged within that limit and
/// says so, as `primo plan` judges such a plan: the executed trajectory's accelerations,
/// checked here, exceed the comfort limit and keep the vehicle's.
#[test]
fn a_drive_beyond_the_comfort_limit_is_judged_within_the_vehicles_own() {
    let planner = planner();
    let mut sc = scenario("blocked_lane.toml");
    sc.vehicle.max_accel = Some(6.0);
    let run =
        primo::eval::drive::drive(&planner, &sc, &primo::eval::drive::Settings::default()).unwrap();
    let e = &run.executed;
    assert_eq!(e.beyond_comfort, Some(1.5));
    assert_eq!(e.accel_kept, Some(6.0));
    let pts = e.points();
    let judge = |accel: f64| {
        check::compliance(
            &pts,
            sc.dt,
            sc.start.velocity(),
            sc.start.heading,
            &primo::scenario::Limits::accel(accel),
        )
        .compliant
    };
    assert!(!judge(1.5) && judge(6.0));
    assert!(run.succeeded());
    assert_eq!(World::new(&sc).unwrap().first_contact(&e.poses()), None);
}

/// Every step plans at least its horizon, and no more beyond it than one lane keeping of the
/// library's longest mean duration (or as long as the request's own sequence): a step whose
/// sequence first stops covering the horizon fills it (when a step inferred a failed filling
/// from a horizon the sequence no longer covered, this one never filled it). Checked on every
/// step of a 30 s drive along double_lane_change (its sequence 10 s) from the plans' own ends.
#[test]
fn a_step_plans_its_horizon_and_little_beyond() {
    let planner = planner();
    let sc = scenario("double_lane_change.toml");
    let horizon = DriveSettings::default().horizon;
    let seq_end: f64 = sc.sequence.iter().map(|e| e.duration).sum();
    let fill = planner
        .library()
        .types
        .values()
        .filter(|ty| ty.id.starts_with("lane_keep"))
        .map(|ty| ty.nominal.duration)
        .fold(0.0, f64::max);
    assert!(fill > 0.0);
    let mut drive = Drive::new(sc.clone()).unwrap();
    let mut state = start_state(&sc);
    for k in 0..300 {
        let t = k as f64 * sc.dt;
        let step = drive.step(&planner, &state, t, &sc.obstacles).unwrap();
        assert_eq!(step.how, Stepped::Planned, "at {t} s");
        let end = step.plan.samples.last().unwrap().t;
        assert!(
            end >= t + horizon - 1e-6,
            "at {t} s the plan ends at {end} s"
        );
        assert!(
            end <= seq_end.max(t + horizon + fill) + 0.1 + 1e-6,
            "at {t} s the plan ends at {end} s"
        );
        state = State::of(at(&step.plan, t + sc.dt));
    }
}

/// A goal alternative whose time passes during the drive is no longer planned for, and the
/// drive goes on to the other alternative: every cycle plans (none keeps or brakes), and the
/// executed trajectory meets the later alternative at the sequence's end point.
#[test]
fn a_goal_alternative_whose_time_has_passed_does_not_stop_the_drive() {
    use primo::scenario::goal::{GoalState, Region};
    let planner = planner();
    let mut sc = scenario("double_lane_change.toml");
    let end = sc.sequence[2].target;
    sc.goal = vec![
        // Unreachable in time: 200 m ahead within the first 3 s.
        GoalState::new()
            .with_region(Region::Circle {
                center: [200.0, 0.0],
                radius: 2.0,
            })
            .with_time(0.0, 3.0),
        GoalState::new()
            .with_region(Region::Circle {
                center: end,
                radius: 2.0,
            })
            .with_time(9.5, 10.5),
    ];
    let run =
        primo::eval::drive::drive(&planner, &sc, &primo::eval::drive::Settings::default()).unwrap();
    assert!(
        run.cycles.iter().all(|c| c.how == "planned"),
        "{:?}",
        run.cycles.iter().find(|c| c.how != "planned")
    );
    let g = run.executed.goal.as_ref().unwrap();
    assert!(g.met, "{g:?}");
    assert_eq!(run.ended, "goal");
    let last = run.executed.samples.last().unwrap();
    assert!(last.t >= 9.5 - 1e-9 && last.t <= 10.5 + 1e-9, "{}", last.t);
}

/// A long drive: past the request's sequence the horizon is filled with lane keeping, and the
/// entries that ended drop out of the running sequence, so that it stays short (and a cycle's
/// work with it) however long the drive; the executed trajectory keeps the limit throughout.
#[test]
fn a_long_drive_keeps_its_running_sequence_short() {
    let planner = planner();
    let sc = scenario("double_lane_change.toml");
    let mut drive = Drive::new(sc.clone()).unwrap();
    let mut state = start_state(&sc);
    let mut points = vec![];
    let mut longest = 0;
    for c in 0..=600 {
        let t = c as f64 * sc.dt;
        let step = drive.step(&planner, &state, t, &sc.obstacles).unwrap();
        assert_eq!(step.how, Stepped::Planned, "at {t} s");
        let s = step.plan.samples[0];
        points.push([s.x, s.y]);
        let (seq, origin) = drive.sequence();
        longest = longest.max(seq.len());
        assert!(origin <= t + 1e-9);
        state = State::of(at(&step.plan, t + sc.dt));
    }
    assert!(
        longest <= 5,
        "the running sequence grew to {longest} entries"
    );
    let (seq, origin) = drive.sequence();
    assert!(origin > 40.0, "the sequence still starts at {origin} s");
    assert!(seq.iter().all(|e| e.primitive.starts_with("lane_keep")));
    let c = check::compliance(
        &points,
        sc.dt,
        sc.start.velocity(),
        sc.start.heading,
        &sc.limits.unwrap(),
    );
    assert!(c.compliant, "{:?}", c.violations);
}

/// A drive whose first step has no plan (lane_keep_007 with predictions reaching 60 s: the
/// first step brakes; with the default 3 s it plans) continues the
/// request's sequence from the executed state at the later steps, so the executed trajectory,
/// re-sampled every 0.01 s, has no acceleration step at any re-planning instant: its second
/// differences either side of an instant, each from one plan's positions alone and
/// extrapolated to the instant, agree within 0.1 m/s^2 (the same extrapolation of a smooth
/// trajectory's is off by its snap times 0.01 s squared). A fresh plan at a later step started
/// with its primitives' own acceleration: 3.9 m/s^2 off here.
#[test]
fn a_drive_whose_first_step_brakes_has_no_acceleration_step_where_it_plans_again() {
    let planner = planner();
    let sc = scenario("ngsim/lane_keep_007.toml");
    let settings = primo::eval::drive::Settings {
        prediction_horizon: primo::eval::drive::PREDICTION_SPAN,
        ..Default::default()
    };
    let run = primo::eval::drive::drive(&planner, &sc, &settings).unwrap();
    assert_eq!(run.cycles[0].how, "braking");
    assert!(run.cycles.iter().skip(1).any(|c| c.optimised));
    let seams = run
        .seams
        .as_ref()
        .expect("every cycle's plan is re-sampled");
    let (h, m) = (seams.interval, (sc.dt / seams.interval).round() as usize);
    assert_eq!(m, 10);
    // The re-sampled trajectory is the executed one at the output times.
    let e = &run.executed.samples;
    assert_eq!(seams.points.len(), (e.len() - 1) * m + 1);
    for (i, s) in e.iter().enumerate() {
        let q = seams.points[i * m];
        assert!((q[0] - s.x).hypot(q[1] - s.y) < 1e-9, "at {} s", s.t);
    }
    // Second differences, computed here.
    let p = &seams.points;
    let acc = |c: usize| [0, 1].map(|k| (p[c + 1][k] - 2.0 * p[c][k] + p[c - 1][k]) / (h * h));
    let mut worst: f64 = 0.0;
    let mut judged = 0;
    for c in run.cycles.iter().skip(1) {
        let k = (c.t / h).round() as usize;
        if k + 3 >= p.len() {
            continue;
        }
        let standing = at(&run.executed, c.t).speed <= 1e-3;
        if standing {
            continue;
        }
        let (l2, l1, r1, r2) = (acc(k - 2), acc(k - 1), acc(k + 1), acc(k + 2));
        let step = [0, 1].map(|j| (2.0 * r1[j] - r2[j]) - (2.0 * l1[j] - l2[j]));
        worst = worst.max(step[0].hypot(step[1]));
        judged += 1;
    }
    assert!(judged >= run.cycles.len() / 2, "{judged} instants judged");
    assert!(worst < 0.1, "an acceleration step of {worst} m/s^2");
    assert!(
        seams.step <= worst + 1e-9 && seams.step < 0.1,
        "{}",
        seams.step
    );
}

/// A braking plan that no longer holds goes on as it was when the next step cannot plan
/// either: the same stop, not a new braking plan from its own trajectory (that one would start
/// its ramp to the deceleration again and brake less hard, re-headed along the velocity of the
/// moment: near a standstill a stale lateral acceleration turned a CommonRoad drive round, a
/// step 1.07 m backwards). A wall 20 m ahead at 15 m/s cannot be stopped for within 4 m/s^2.
#[test]
fn a_braking_plan_that_no_longer_holds_goes_on_braking() {
    let planner = planner();
    let sc = scenario("double_lane_change.toml");
    let mut drive = Drive::new(sc.clone()).unwrap();
    let plan = drive
        .step(&planner, &start_state(&sc), 0.0, &sc.obstacles)
        .unwrap()
        .plan;
    let ahead = State::of(at(&plan, 1.0));
    let mut world = sc.obstacles.clone();
    world.push(primo::scenario::Obstacle::oriented_box(
        "wall",
        [ahead.pos[0] + 20.0, 1.75],
        [1.0, 12.0],
        0.0,
    ));
    let first = drive.step(&planner, &ahead, 1.0, &world).unwrap();
    assert!(
        matches!(first.how, Stepped::Braking { .. }),
        "{:?}",
        first.how
    );
    assert!(
        first.plan.collision.is_some(),
        "the stop cannot clear the wall"
    );
    let next = State::of(at(&first.plan, 1.1));
    let second = drive.step(&planner, &next, 1.1, &world).unwrap();
    assert!(
        matches!(second.how, Stepped::Braking { .. }),
        "{:?}",
        second.how
    );
    // The first braking plan from 1.1 s on, sample for sample.
    let rest: Vec<_> = first
        .plan
        .samples
        .iter()
        .filter(|s| s.t >= 1.1 - 1e-9)
        .collect();
    assert_eq!(second.plan.samples.len(), rest.len());
    for (a, b) in second.plan.samples.iter().zip(rest) {
        assert!((a.t - b.t).abs() < 1e-9);
        assert!(
            (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12 && (a.ax - b.ax).abs() < 1e-12
        );
    }
    // A new braking plan from the same state decelerates less at first (its ramp anew).
    let fresh = primo::plan::drive::braking(
        &{
            let mut s = sc.clone();
            s.start = primo::scenario::StartState::new(
                next.pos,
                at(&first.plan, 1.1).heading,
                at(&first.plan, 1.1).speed,
            );
            s
        },
        next.acc,
    )
    .unwrap();
    let decel = |p: &Plan, k: usize| p.samples[k].speed - p.samples[k + 1].speed;
    assert!(decel(&second.plan, 1) > decel(&fresh, 1) + 1e-6);
}

/// A constant-velocity prediction from the pose and velocity at the cycle's time (closed form
/// here: the recorded step's velocity): a moving obstacle reaches `horizon` s ahead and is gone
/// after it, even one held at its last recorded pose; one slower than 0.1 m/s at that time
/// goes on at its velocity for [`primo::eval::drive::PREDICTION_SPAN`], held where it was held;
/// one not there yet is not seen, unless held at its first pose; the recorded future is the
/// obstacle as given; a horizon out of range is refused by name.
#[test]
fn a_moving_obstacles_prediction_reaches_its_horizon_and_a_slow_one_the_span() {
    use primo::eval::drive::{predicted, Prediction, PREDICTION_SPAN};
    use primo::plan::collision::pose_at;
    use primo::scenario::Obstacle;
    let circle =
        |id: &str, traj: Vec<[f64; 4]>| Obstacle::circle(id, [0.0, 0.0], 1.0).with_trajectory(traj);
    let moving = circle(
        "moving",
        vec![
            [0.0, 0.0, 0.0, 0.0],
            [1.0, 10.0, 0.0, 0.0],
            [2.0, 20.0, 5.0, 0.0],
        ],
    )
    .with_hold(true);
    // 0.05 m/s along y, held.
    let slow = circle("slow", vec![[0.0, 3.0, 4.0, 0.0], [5.0, 3.0, 4.25, 0.0]]).with_hold(true);
    let later = circle("later", vec![[2.0, 0.0, 0.0, 0.0], [3.0, 1.0, 0.0, 0.0]]);
    let later_held = later.clone().with_hold(true);
    let (t, horizon) = (0.5, 3.0);
    let all = [moving.clone(), slow, later, later_held];
    let seen = predicted(&all, t, Prediction::ConstantVelocity, horizon).unwrap();
    let at = |o: &Obstacle, t: f64| pose_at(o.trajectory(), o.hold(), t);
    // At 0.5 s the moving one is at (5, 0), moving at (10, 0) m/s.
    for dt in [0.0, 1.0, 2.5, horizon] {
        let p = at(&seen[0], t + dt).unwrap();
        assert!(
            (p[0] - (5.0 + 10.0 * dt)).abs() < 1e-9 && p[1].abs() < 1e-9,
            "{dt}: {p:?}"
        );
    }
    assert_eq!(at(&seen[0], t + horizon + 0.01), None);
    // The slow one: at (3, 4.025) at 0.5 s, 0.05 m/s on, and held after its span.
    for dt in [0.0, horizon + 1.0, PREDICTION_SPAN - 1.0] {
        let p = at(&seen[1], t + dt).unwrap();
        let y = 4.025 + 0.05 * dt;
        assert!(
            (p[0] - 3.0).abs() < 1e-12 && (p[1] - y).abs() < 1e-9,
            "{dt}: {p:?}"
        );
    }
    assert!(seen[1].hold());
    assert!(at(&seen[1], t + PREDICTION_SPAN + 5.0).is_some());
    // Not there yet: unseen; held at its first pose: standing there.
    assert_eq!(seen.len(), 3, "{seen:?}");
    let p = at(&seen[2], t + 1.0).unwrap();
    assert!(p[0].abs() < 1e-12 && p[1].abs() < 1e-12, "{p:?}");
    let longer = predicted(
        std::slice::from_ref(&moving),
        t,
        Prediction::ConstantVelocity,
        10.0,
    )
    .unwrap();
    let p = at(&longer[0], t + 8.0).unwrap();
    assert!((p[0] - 85.0).abs() < 1e-9, "{p:?}");
    let recorded = predicted(
        std::slice::from_ref(&moving),
        t,
        Prediction::Recorded,
        horizon,
    );
    assert_eq!(recorded.unwrap()[0], moving);
    for bad in [0.0, 1e-17, -1.0, f64::NAN, 61.0] {
        let e = predicted(&all, t, Prediction::ConstantVelocity, bad).unwrap_err();
        assert!(e.to_string().contains("prediction_horizon"), "{bad}: {e}");
    }
}

/// A drive refuses a prediction horizon below 0.01 s or above 60 s, naming it.
#[test]
fn a_drive_refuses_a_prediction_horizon_out_of_range() {
    let planner = planner();
    let sc = scenario("ngsim/lane_change_008.toml");
    for bad in [0.0, 0.001, -1.0, f64::NAN, f64::INFINITY, 61.0] {
        let settings = primo::eval::drive::Settings {
            prediction_horizon: bad,
            ..Default::default()
        };
        let e = primo::eval::drive::drive(&planner, &sc, &settings).unwrap_err();
        assert!(e.to_string().contains("prediction_horizon"), "{bad}: {e}");
    }
}
