//! Goal regions (issue 15, part 1): the `[[goal]]` table read, validated and written back; a
//! plan judged against goal alternatives, each part's expectation computed by hand from the
//! plan's samples (time, position, speed `|v|`, direction `atan2(vy, vx)`); with a goal the
//! verdict is the goal's and the targets are guidance (exit 0 with a target missed, exit 1
//! with the goal missed). CommonRoad's own `goal.is_reached` judges the same plans in
//! scripts/commonroad/validate.py, which `.ci/run` runs.

use primo::model::library::Library;
use primo::plan::{self, JoinMode, Plan};
use primo::scenario::{GoalState, Region, Scenario};
use std::f64::consts::{PI, TAU};
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn lib() -> Library {
    Library::load(&root().join("library")).unwrap()
}

fn double_lane_change() -> Scenario {
    Scenario::load(&root().join("scenarios/double_lane_change.toml")).unwrap()
}

fn planned(sc: &Scenario) -> Plan {
    plan::plan(sc, &lib(), JoinMode::Proposed).unwrap()
}

const GOAL_TOML: &str = r#"
[[goal]]
time = [4.0, 5.0]
velocity = [0.0, 8.6]
orientation = [-0.81, -0.64]

[[goal.position]]
shape = "rectangle"
center = [10.0, 2.0]
size = [4.0, 2.0]
heading = 0.5

[[goal.position]]
shape = "circle"
center = [30.0, 0.0]
radius = 1.5

[[goal]]
time = [6.0, 7.0]

[[goal.position]]
shape = "polygon"
points = [[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [1.0, 1.0], [1.0, 4.0], [0.0, 4.0]]
"#;

fn with_goal_text(goal: &str) -> String {
    let base = std::fs::read_to_string(root().join("scenarios/double_lane_change.toml")).unwrap();
    format!("{base}\n{goal}")
}

#[test]
fn the_goal_table_is_read_validated_and_written_back() {
    let sc = Scenario::from_toml("<test>", &with_goal_text(GOAL_TOML)).unwrap();
    assert_eq!(sc.goal.len(), 2);
    let g = &sc.goal[0];
    assert_eq!(g.time, Some([4.0, 5.0]));
    assert_eq!(g.velocity, Some([0.0, 8.6]));
    assert_eq!(g.orientation, Some([-0.81, -0.64]));
    assert_eq!(g.position.len(), 2);
    assert!(matches!(g.position[0], Region::Box { heading, .. } if heading == 0.5));
    assert!(matches!(g.position[1], Region::Circle { radius, .. } if radius == 1.5));
    assert!(matches!(&sc.goal[1].position[0], Region::Polygon { points } if points.len() == 6));
    // Written and read again: the same request.
    let text = toml::to_string(&sc).unwrap();
    assert_eq!(Scenario::from_toml("<test>", &text).unwrap(), sc);

    for (bad, key, says) in [
        ("[[goal]]\ntime = [5.0, 4.0]\n", "goal[0].time", "from <= to"),
        ("[[goal]]\ntime = [-3.0, -1.0]\n", "goal[0].time", "before the start"),
        ("[[goal]]\nvelocity = [-3.0, -1.0]\n", "goal[0].velocity", "no speed"),
        (
            "[[goal]]\n[[goal.position]]\nshape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.0\n",
            "goal[0].position[0].radius",
            "positive",
        ),
        (
            "[[goal]]\n[[goal.position]]\nshape = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]\n",
            "goal[0].position[0].points",
            "no area",
        ),
    ] {
        let err = Scenario::from_toml("<test>", &with_goal_text(bad)).unwrap_err().to_string();
        assert!(err.contains(key) && err.contains(says), "{bad:?}: {err}");
    }
    let err = Scenario::from_toml("<test>", &with_goal_text("[[goal]]\nspeed = [1.0, 2.0]\n"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("speed"), "an unknown key is named: {err}");
}

/// The direction of travel at a sample, by hand.
fn direction(p: &Plan, k: usize) -> f64 {
    p.samples[k].vy.atan2(p.samples[k].vx)
}

#[test]
fn a_plan_is_judged_part_by_part_at_its_samples() {
    let mut sc = double_lane_change();
    let p0 = planned(&sc);
    let k = p0.samples.len() / 2;
    let s = p0.samples[k];
    let (t, pos) = (s.t, [s.x, s.y]);
    let speed = s.vx.hypot(s.vy);
    let dir = direction(&p0, k);
    let dt = sc.dt;

    // Every part around sample k (the direction interval given a full turn away: read modulo
    // 2 pi): met there and nowhere earlier, since the time part admits sample k only.
    let at_k = GoalState::new()
        .with_region(Region::Circle {
            center: pos,
            radius: 0.01,
        })
        .with_time(t - dt / 2.0, t + dt / 2.0)
        .with_velocity(speed - 0.01, speed + 0.01)
        .with_orientation(dir - 0.001 + TAU, dir + 0.001 + TAU);
    // The same place and speed one second later: no sample is there then.
    let later = at_k.clone().with_time(t + 1.0, t + 1.0 + dt / 2.0);
    sc.goal = vec![later.clone()];
    let miss = planned(&sc).goal.unwrap();
    assert!(!miss.met);
    let a = &miss.alternatives[0];
    assert_eq!(a.reached_at, None);
    // Reported at a sample in its time interval: the one at t + 1 s.
    let j = k + (1.0 / dt).round() as usize;
    assert!((a.judged_at - p0.samples[j].t).abs() < 1e-9);
    let part = |name: &str| a.parts.iter().find(|q| q.part == name).unwrap().clone();
    assert!(part("time").met);
    let sj = p0.samples[j];
    let off = ((sj.x - pos[0]).hypot(sj.y - pos[1]) - 0.01).max(0.0);
    assert!((part("position").off_by - off).abs() < 1e-9);
    assert!(!part("position").met);
    let vj = sj.vx.hypot(sj.vy);
    assert!((part("velocity").value - vj).abs() < 1e-12);
    let want_vel = ((speed - 0.01) - vj).max(vj - (speed + 0.01)).max(0.0);
    assert!((part("velocity").off_by - want_vel).abs() < 1e-12);
    assert_eq!(part("velocity").met, want_vel == 0.0);

    // Alternatives are an OR: with `at_k` second, the goal is met at sample k.
    sc.goal = vec![later, at_k.clone()];
    let hit = planned(&sc).goal.unwrap();
    assert!(hit.met);
    assert_eq!(hit.alternatives[1].reached_at, Some(t));
    assert!(hit.alternatives[1]
        .parts
        .iter()
        .all(|q| q.met && q.off_by == 0.0));
    assert!(hit.to_string().contains("goal[1]"), "{hit}");

    // The direction part alone, just past its interval by 0.01 rad (either side, and across
    // the +-pi seam for a direction near pi).
    for (iv, off) in [
        ([dir + 0.01, dir + 0.2], 0.01),
        ([dir - 0.3, dir - 0.01], 0.01),
    ] {
        sc.goal = vec![GoalState::new()
            .with_time(t - dt / 2.0, t + dt / 2.0)
            .with_orientation(iv[0], iv[1])];
        let r = planned(&sc).goal.unwrap();
        let q = &r.alternatives[0].parts[1];
        assert_eq!(q.part, "orientation");
        assert!(!q.met && (q.off_by - off).abs() < 1e-9, "{iv:?}: {q:?}");
    }
    assert!(primo::scenario::goal::angle_within(
        -PI + 0.01,
        [PI - 0.1, PI + 0.1]
    ));
}

#[test]
fn with_a_goal_the_verdict_is_the_goals_and_the_targets_are_guidance() {
    let dir = std::env::temp_dir().join(format!("primo-goal-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut sc = double_lane_change();
    sc.library = Some(root().join("library").display().to_string());
    // The final target 6 m off where the plan ends: a miss by target, not by goal.
    let p0 = planned(&sc);
    let end = *p0.samples.last().unwrap();
    let last = sc.sequence.len() - 1;
    sc.sequence[last].target[1] += 6.0;
    let p = planned(&sc);
    let end2 = *p.samples.last().unwrap();
    assert!(
        !p.missed_targets().is_empty(),
        "without a goal the target is judged"
    );
    sc.goal = vec![GoalState::new()
        .with_region(Region::Circle {
            center: [end2.x, end2.y],
            radius: 0.5,
        })
        .with_time(end.t - 0.05, end.t + 0.05)];
    let p = planned(&sc);
    assert!(p.goal.as_ref().unwrap().met);
    assert!(
        p.missed_targets().is_empty(),
        "with a goal the targets are guidance"
    );

    let run = |sc: &Scenario, name: &str| {
        let f = dir.join(name);
        std::fs::write(&f, toml::to_string(sc).unwrap()).unwrap();
        Command::new(env!("CARGO_BIN_EXE_primo"))
            .args(["plan", f.to_str().unwrap(), "--no-optimise", "--json"])
            .output()
            .unwrap()
    };
    let out = run(&sc, "met.toml");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["goal"]["met"], true);
    // The goal 10 m away: exit 1, the goal named.
    sc.goal[0].position = vec![Region::Circle {
        center: [end2.x, end2.y + 10.0],
        radius: 0.5,
    }];
    let out = run(&sc, "missed.toml");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("misses its goal") && err.contains("position off by 9.5"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A sample meets every part of `g` (computed here from the sample alone).
fn meets_by_hand(g: &GoalState, s: &primo::plan::Sample) -> bool {
    let in_time = g
        .time
        .is_none_or(|[a, b]| s.t >= a - 1e-9 && s.t <= b + 1e-9);
    let speed = s.vx.hypot(s.vy);
    let in_speed = g.velocity.is_none_or(|[a, b]| speed >= a && speed <= b);
    let dir = s.vy.atan2(s.vx);
    let in_dir = g.orientation.is_none_or(|[a, b]| {
        (-1..=1).any(|k| {
            let d = dir + TAU * k as f64;
            d >= a && d <= b
        })
    });
    let in_region = g.position.iter().all(|r| match r {
        Region::Circle { center, radius } => (s.x - center[0]).hypot(s.y - center[1]) <= *radius,
        _ => unreachable!("circles only here"),
    });
    in_time && in_speed && in_dir && in_region
}

#[test]
fn the_optimiser_steers_the_end_state_into_the_goal() {
    use primo::scenario::{Limits, SequenceEntry, StartState};
    let lib = lib();
    // Lane keeping at 15 m/s for 4 s towards a target 60 m ahead: the plan keeps its speed.
    let mut sc = Scenario::new(
        StartState::new([0.0, 0.0], 0.0, 15.0),
        vec![SequenceEntry::new("lane_keep_high", 4.0, [60.0, 0.0])],
    );
    sc.limits = Some(Limits::accel(4.0));
    let free = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    let end = *free.samples.last().unwrap();
    let end_speed = end.vx.hypot(end.vy);
    assert!(end_speed > 13.0, "{end_speed}");
    // Goals the free plan misses, each met once the optimiser is given it: a slower end
    // (braking within the limit), a direction turned 0.05-0.15 rad left, an end in a circle
    // 1 m to the left of the free plan's end.
    let at_end = |g: GoalState| g.with_time(3.95, 4.05);
    for goal in [
        at_end(GoalState::new().with_velocity(10.0, 11.0)),
        at_end(GoalState::new().with_orientation(0.05, 0.15)),
        at_end(GoalState::new().with_region(Region::Circle {
            center: [end.x, end.y + 1.0],
            radius: 0.3,
        })),
    ] {
        assert!(
            !free.samples.iter().any(|s| meets_by_hand(&goal, s)),
            "the free plan must miss {goal:?}"
        );
        sc.goal = vec![goal.clone()];
        let p = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
        let by_hand = p.samples.iter().any(|s| meets_by_hand(&goal, s));
        assert!(by_hand, "{goal:?}: {}", p.goal.as_ref().unwrap());
        assert!(p.goal.as_ref().unwrap().met);
        assert!(p.compliance.as_ref().unwrap().compliant, "{goal:?}");
    }
    // A goal no plan within the limit meets (5 m/s at 4 s from 15 m/s needs 2.5 m/s^2 on
    // average and more at the ends, here with a 1 m/s^2 limit): the plan without it, judged.
    sc.limits = Some(Limits::accel(1.0));
    sc.goal = vec![at_end(GoalState::new().with_velocity(4.0, 5.0))];
    let p = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    assert!(!p.goal.as_ref().unwrap().met);
    assert!(p.compliance.as_ref().unwrap().compliant);
}
