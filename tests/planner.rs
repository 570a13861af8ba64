//! The embedded planner (issue 7): the basis decomposition against direct integration,
//! re-plans that the independent checks pass and that repeat bit for bit, selection, typed
//! errors for bad requests, and `sequence = "auto"` in scenario files.

use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::plan::collision::World;
use primo::plan::join::{self, Basis, Entry, JoinSettings, Start};
use primo::plan::planner::{self, Planner, Settings};
use primo::plan::{self, Plan, PlanError};
use primo::scenario::{Candidate, Limits, Obstacle, Scenario, Select, SequenceEntry, StartState};
use std::path::Path;

fn lib() -> Library {
    Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap()
}

fn start(x: f64, speed: f64) -> StartState {
    StartState::new([x, 0.0], 0.0, speed)
}

fn limits(accel: f64) -> Option<Limits> {
    Some(Limits::accel(accel).with_lat(2.5))
}

/// A lane change among a truck ahead in the ego lane and cars in the lanes beside.
fn request() -> Scenario {
    let mut sc = Scenario::new(
        start(0.0, 14.0),
        vec![
            SequenceEntry::new("lane_change_left", 4.5, [63.0, 3.5]),
            SequenceEntry::new("lane_keep_high", 3.0, [105.0, 3.5]),
        ],
    );
    sc.limits = limits(2.5);
    sc.obstacles.push(
        Obstacle::oriented_box("truck", [0.0, 0.0], [12.0, 2.5], 0.0)
            .with_trajectory(vec![[0.0, 30.0, 0.0, 0.0], [10.0, 110.0, 0.0, 0.0]])
            .with_hold(true),
    );
    for k in 0..6 {
        let x0 = -40.0 + 20.0 * k as f64;
        sc.obstacles.push(
            Obstacle::oriented_box(format!("car{k}"), [0.0, 0.0], [4.5, 1.8], 0.0)
                .with_trajectory(vec![[0.0, x0, 7.0, 0.0], [10.0, x0 + 130.0, 7.0, 0.0]])
                .with_hold(true),
        );
    }
    sc
}

/// The independent checks of a plan: limit compliance from its positions and start velocity
/// alone, and the collision check of its poses against the request's world.
fn independent(sc: &Scenario, p: &Plan) -> (bool, bool) {
    let pts: Vec<[f64; 2]> = p.samples.iter().map(|s| [s.x, s.y]).collect();
    let v0 = [
        sc.start.speed * sc.start.heading.cos(),
        sc.start.speed * sc.start.heading.sin(),
    ];
    let c = plan::compliance(
        &pts,
        sc.dt,
        v0,
        sc.start.heading,
        sc.limits.as_ref().unwrap(),
    );
    let poses: Vec<[f64; 4]> = p
        .samples
        .iter()
        .map(|s| [s.t, s.x, s.y, s.heading])
        .collect();
    let world = World::new(sc).unwrap();
    (c.compliant, world.contacts(&poses).is_empty())
}

fn bits(p: &Plan) -> Vec<u64> {
    p.samples
        .iter()
        .flat_map(|s| s.values())
        .map(f64::to_bits)
        .collect()
}

#[test]
fn basis_combinations_equal_direct_integration() {
    let lib = lib();
    let integ = Integrator::default();
    let js = JoinSettings::default();
    let entries: Vec<Entry> = [
        ("lane_change_left", 4.0, [58.0, 3.4], 0.3),
        ("lane_keep_high", 5.0, [130.0, 3.6], -0.2),
    ]
    .iter()
    .map(|&(id, d, g, ds)| {
        let ty = lib.get(id).unwrap();
        Entry {
            ty,
            duration: d,
            goal: g,
            s_x: ty.shape.s_mean_x.iter().map(|v| v + ds).collect(),
            s_y: ty.shape.s_mean_y.iter().map(|v| v - ds).collect(),
        }
    })
    .collect();
    let basis = Basis::new(&entries, 0.1, &js, &integ).unwrap();
    for st in [
        Start {
            pos: [0.0, 0.0],
            vel: [14.0, 0.0],
            heading: 0.0,
        },
        Start {
            pos: [3.0, -1.0],
            vel: [12.5, 0.8],
            heading: 0.8f64.atan2(12.5),
        },
    ] {
        let init = [st.heading, st.heading + 0.01];
        let direct = join::join(&st, &entries, &init, 0.1, &js, &integ).unwrap();
        let combined = basis.join(&st, &entries, &init, &js).unwrap();
        assert_eq!(direct.deltas.len(), combined.deltas.len());
        for (a, b) in direct.deltas.iter().zip(&combined.deltas) {
            assert!((a - b).abs() < 1e-9, "angle {a} vs {b}");
        }
        for axis in 0..2 {
            for i in 0..direct.t.len() {
                assert!((direct.p[axis][i] - combined.p[axis][i]).abs() < 1e-9);
                assert!((direct.v[axis][i] - combined.v[axis][i]).abs() < 1e-9);
                assert!((direct.a[axis][i] - combined.a[axis][i]).abs() < 1e-8);
            }
        }
    }
}

#[test]
fn replans_pass_the_independent_checks_and_repeat_bit_for_bit() {
    let planner = Planner::new(lib());
    let sc = request();
    let mut p = planner.plan(&sc).unwrap();
    let (ok, free) = independent(&sc, &p);
    assert!(ok && free);
    // Ten cycles at 10 Hz, each from the previous plan's next sample.
    for cycle in 0..10 {
        let s = p.samples[1];
        let moved = StartState::new([s.x, s.y], s.heading, s.speed);
        let q = planner.replan(&p, moved).unwrap();
        let again = planner.replan(&p, moved).unwrap();
        assert_eq!(
            bits(&q),
            bits(&again),
            "cycle {cycle}: the same replan differs"
        );
        let mut moved_sc = sc.clone();
        moved_sc.start = moved;
        let (ok, free) = independent(&moved_sc, &q);
        assert!(ok, "cycle {cycle}: the re-plan breaks a limit");
        assert!(free, "cycle {cycle}: the re-plan touches an obstacle");
        assert_eq!(q.samples[0].x, moved.x);
        // A cold plan of the same request keeps the limits too and reaches the targets about
        // as well (the re-plan is one linearisation from the previous plan).
        let cold = planner.plan(&moved_sc).unwrap();
        for (a, b) in q.metrics.delta_d.iter().zip(&cold.metrics.delta_d) {
            assert!(
                (a - b).abs() < 0.5,
                "cycle {cycle}: target distance {a} vs cold {b}"
            );
        }
        p = q;
    }
}

#[test]
fn bad_requests_are_typed_errors() {
    let planner = Planner::new(lib());
    let mut sc = request();
    sc.start.x = f64::NAN;
    match planner.plan(&sc) {
        Err(PlanError::Scenario(inv)) => {
            assert!(primo::scenario::key_path(&inv.path).contains("start.x"))
        }
        other => panic!("expected a scenario error, got {other:?}"),
    }
    let p = planner.plan(&request()).unwrap();
    for bad in [
        StartState::new([0.0, 0.0], 0.0, f64::INFINITY),
        StartState::new([0.0, 0.0], 0.0, -1.0),
        StartState::new([0.0, 0.0], f64::NAN, 14.0),
    ] {
        let e = planner.replan(&p, bad).unwrap_err();
        assert!(e.to_string().contains("start."), "{e}");
    }
    // A plan of the plain functions has no memory: a typed error, not a panic.
    let (cold, _) = plan::plan_optimised(&request(), planner.library()).unwrap();
    let e = planner.replan(&cold, start(1.0, 14.0)).unwrap_err();
    assert!(e.to_string().contains("Planner::plan"), "{e}");
    // An unknown type.
    let mut sc = request();
    sc.sequence[0].primitive = "warp".into();
    assert!(matches!(planner.plan(&sc), Err(PlanError::Library(_))));
}

fn selection() -> Scenario {
    let mut sc = request();
    sc.sequence.clear();
    sc.select = Some(
        Select::new(
            3.5,
            vec![
                Candidate::new(
                    vec!["lane_change_left".into(), "lane_keep_high".into()],
                    vec![vec![3.0, 4.5, 6.0], vec![3.0, 4.0]],
                ),
                Candidate::new(
                    vec!["lane_change_right".into(), "lane_keep_high".into()],
                    vec![vec![4.0], vec![3.0]],
                ),
                Candidate::new(
                    vec!["lane_keep_high".into(), "lane_keep_high".into()],
                    vec![vec![4.0], vec![3.0]],
                ),
            ],
        )
        .with_distance(105.0),
    );
    sc
}

#[test]
fn selection_ranks_compliant_candidates_and_says_why_others_fail() {
    let sc = selection();
    let planner = Planner::new(lib());
    let sel = planner.select(&sc).unwrap();
    assert_eq!(sel.ranking.len(), 8);
    assert_eq!(sel.best, Some(0));
    let costs: Vec<f64> = sel.ranking.iter().filter_map(|r| r.cost()).collect();
    assert!(costs.len() >= 2, "{:?}", sel.ranking);
    // The ranked ones (after the refined winner) in order of cost; each one's cost is the
    // documented function of its plan's checker figures, and each passes the checks.
    assert!(costs[1..].windows(2).all(|w| w[0] <= w[1]));
    for r in sel.ranking.iter().filter(|r| r.cost().is_some()) {
        let p = r.plan().unwrap();
        let d: f64 = p.metrics.delta_d.iter().map(|d| d * d).sum();
        let expect = d + (p.metrics.a_max / 2.5).powi(2);
        assert!((r.cost().unwrap() - expect).abs() < 1e-12);
        assert_eq!(planner::cost(p, 2.5), r.cost().unwrap());
        let one = r.request(&sc);
        assert!(one.select.is_none());
        assert_eq!(one.sequence.len(), r.sequence.len());
        let (ok, free) = independent(&one, p);
        assert!(ok && free, "candidate {}", r.index);
    }
    // The right lane change and the plain lane keeping cannot reach a left offset: rejected
    // before planning, with the reason.
    let right = sel.ranking.iter().find(|r| r.index == 6).unwrap();
    assert!(right.rejected().unwrap().contains("moves to the right"));
    assert!(right.plan().is_none());
    let keep = sel.ranking.iter().find(|r| r.index == 7).unwrap();
    assert!(keep
        .rejected()
        .unwrap()
        .contains("no primitive moves sideways"));
    // The targets follow the documented rule: the last at the distance along the heading,
    // the lateral offset on the sideways entry.
    let first = sel.ranking.iter().find(|r| r.index == 0).unwrap();
    assert_eq!(first.sequence[1].target, [105.0, 3.5]);
    assert_eq!(first.sequence[0].target, [105.0 * 3.0 / 6.0, 3.5]);
    // Parallel and sequential selection give the same bits.
    let seq = Planner::with_settings(
        lib(),
        Settings {
            parallel: false,
            ..Settings::default()
        },
    )
    .select(&sc)
    .unwrap();
    assert_eq!(seq.ranking.len(), sel.ranking.len());
    for (a, b) in sel.ranking.iter().zip(&seq.ranking) {
        assert_eq!(a.index, b.index);
        assert_eq!(a.cost().map(f64::to_bits), b.cost().map(f64::to_bits));
        assert_eq!(a.rejected(), b.rejected());
    }
}

#[test]
fn auto_sequences_in_scenario_files() {
    let text = r#"
sequence = "auto"
[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 14.0
[limits]
accel = 2.5
[select]
offset = 3.5
[[select.candidates]]
primitives = ["lane_change_left", "lane_keep_high"]
durations = [[4.0, 5.0], [3.0]]
"#;
    let sc = Scenario::from_toml("auto.toml", text).unwrap();
    assert!(sc.sequence.is_empty());
    assert_eq!(sc.select.as_ref().unwrap().candidates[0].count(), 2);
    // It writes back as it reads.
    let back = Scenario::from_toml("back.toml", &sc.to_toml()).unwrap();
    assert_eq!(back, sc);
    // Planning it without selection is an error naming the table, not a panic.
    let e = plan::plan(&sc, &lib(), plan::JoinMode::Proposed).unwrap_err();
    assert!(e.to_string().contains("sequence"), "{e}");
    for (bad, what) in [
        (
            text.replace("\"auto\"", "\"best\""),
            "expected [[sequence]] entries or \"auto\"",
        ),
        (
            text.replace(
                "durations = [[4.0, 5.0], [3.0]]",
                "durations = [[4.0, 5.0]]",
            ),
            "one list of durations per primitive",
        ),
        (
            text.replace("[limits]\naccel = 2.5\n", ""),
            "add a [limits] table",
        ),
        (
            text.replace("offset = 3.5", "offset = nan"),
            "select.offset",
        ),
        (
            text.replace("[4.0, 5.0]", "[4.0, -5.0]"),
            "select.candidates[0].durations[0][1]",
        ),
    ] {
        let e = Scenario::from_toml("bad.toml", &bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn the_shipped_selection_scenario() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sc = Scenario::load(&root.join("scenarios/select_lane_change.toml")).unwrap();
    let sel = Planner::new(lib()).select(&sc).unwrap();
    assert_eq!(sel.ranking.len(), 17);
    let best = &sel.ranking[sel.best.unwrap()];
    let one = best.request(&sc);
    let (ok, free) = independent(&one, best.plan().unwrap());
    assert!(ok && free);
    assert!(best
        .sequence
        .iter()
        .any(|c| c.primitive == "lane_change_left"));
    let rejected: Vec<&str> = sel.ranking.iter().filter_map(|r| r.rejected()).collect();
    assert!(rejected
        .iter()
        .any(|w| w.contains("lane_change_right moves to the right")));
}

#[test]
fn primo_plan_prints_the_ranking_of_an_auto_scenario() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_primo"))
            .current_dir(root)
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(&["--json", "plan", "scenarios/select_lane_change.toml"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ranking = v["ranking"].as_array().unwrap();
    assert_eq!(ranking.len(), 17);
    assert!(ranking[0]["cost"].as_f64().is_some());
    assert!(v["best"]["samples"].is_array() || v["best"].is_object());
    let text = run(&["plan", "scenarios/select_lane_change.toml"]);
    let s = String::from_utf8(text.stdout).unwrap();
    assert!(s.contains("17 candidates") && s.contains("rejected"), "{s}");
    // A selection with every candidate rejected exits non-zero and says why.
    let dir = std::env::temp_dir().join(format!("primo_select_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = std::fs::read_to_string(root.join("scenarios/select_lane_change.toml"))
        .unwrap()
        .replace("offset = 3.5", "offset = 0.0")
        .replace(
            "library = \"../library\"",
            &format!("library = {:?}", root.join("library")),
        );
    let f = dir.join("none.toml");
    std::fs::write(&f, bad).unwrap();
    let out = run(&["plan", f.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("no candidate is compliant"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A candidate with its own targets keeps them (the selection's offset rule does not apply to
/// it); with a goal region the best plan meets it, and when none does, the closest one (least
/// miss, computed here from the plans' own samples) is the plan to return.
#[test]
fn candidates_with_their_own_targets_and_the_closest_plan() {
    use primo::scenario::{GoalState, Region};
    let mut sc = Scenario::new(start(0.0, 14.0), vec![]);
    sc.limits = limits(3.0);
    let keep = Candidate::new(vec!["lane_keep_high".into()], vec![vec![4.0]])
        .with_targets(vec![[56.0, 0.0]]);
    let change = Candidate::new(vec!["lane_change_left".into()], vec![vec![4.0]])
        .with_targets(vec![[56.0, 3.5]]);
    // Offset 0 would reject a lane change without its own targets ("moves sideways").
    sc.select = Some(Select::new(0.0, vec![keep, change]));
    // The goal: the left lane's end, within 1 m.
    sc.goal = vec![GoalState::new().with_region(Region::Circle {
        center: [56.0, 3.5],
        radius: 1.0,
    })];
    let planner = Planner::new(lib());
    let sel = planner.select(&sc).unwrap();
    for r in &sel.ranking {
        let given = if r.index == 0 {
            [56.0, 0.0]
        } else {
            [56.0, 3.5]
        };
        assert_eq!(r.sequence[0].target, given, "candidate {}", r.index);
        assert!(r.plan().is_some(), "{:?}", r.rejected());
    }
    assert_eq!(sel.best, Some(0));
    assert_eq!(sel.closest, None);
    // Every accepted plan ends in the circle (the optimiser steers its end state there), by
    // its own samples.
    for r in sel.ranking.iter().filter(|r| r.cost().is_some()) {
        let p = r.plan().unwrap();
        let (ok, free) = independent(&r.request(&sc), p);
        assert!(ok && free);
        let end = p.samples.last().unwrap();
        assert!((end.x - 56.0).hypot(end.y - 3.5) <= 1.0 + 1e-9);
    }

    // A goal no candidate reaches: no best; the closest is the one whose end is nearest.
    sc.goal = vec![GoalState::new().with_region(Region::Circle {
        center: [150.0, 30.0],
        radius: 1.0,
    })];
    let sel = planner.select(&sc).unwrap();
    assert_eq!(sel.best, None);
    assert_eq!(sel.closest, Some(0));
    let misses: Vec<f64> = sel
        .ranking
        .iter()
        .map(|r| {
            let e = r.plan().unwrap().samples.last().unwrap();
            (e.x - 150.0).hypot(e.y - 30.0) - 1.0
        })
        .collect();
    assert!(misses[0] <= misses[1], "{misses:?}");
    assert!((sel.ranking[0].goal_miss().unwrap() - misses[0]).abs() < 1e-9);
    // Bad targets are typed errors naming the field.
    let mut bad = sc.clone();
    bad.select.as_mut().unwrap().candidates[0].targets = Some(vec![]);
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("select.candidates[0].targets"), "{e}");
    bad.select.as_mut().unwrap().candidates[0].targets = Some(vec![[f64::NAN, 0.0]]);
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("select.candidates[0].targets[0][0]"), "{e}");
}

/// `[limits] accel` is the comfort limit a plan aims at; a request no plan keeps it for is
/// planned within the vehicle's own limit (`[vehicle] max_accel`) and says so. Judged by the
/// independent checker against that limit, and by the second differences of the positions
/// (the peak is above the comfort limit, as it must be).
#[test]
fn a_plan_beyond_the_comfort_limit_keeps_the_vehicles_own() {
    let mut sc = Scenario::new(
        start(0.0, 14.0),
        vec![SequenceEntry::new("lane_change_left", 3.0, [42.0, 3.5])],
    );
    // A parked car across the lane 30 m ahead: passing it within 0.8 m/s^2 is not possible
    // (the plan must be 2.5 m to the side 2 s on: at least 2 x 2.5 / 2^2 = 1.25 m/s^2).
    sc.obstacles.push(Obstacle::oriented_box(
        "parked",
        [32.0, 0.0],
        [4.5, 2.0],
        0.0,
    ));
    sc.limits = Some(Limits::accel(0.8));
    let e = plan::plan_optimised(&sc, &lib()).unwrap_err();
    assert!(e.to_string().contains("cannot avoid"), "{e}");
    sc.vehicle = sc.vehicle.with_max_accel(6.0);
    let (p, _) = plan::plan_optimised(&sc, &lib()).unwrap();
    assert_eq!(p.beyond_comfort, Some(0.8));
    let kept = 6.0;
    assert_eq!(p.accel_kept, Some(kept));
    assert!(p.compliance.as_ref().unwrap().compliant);
    let mut within = sc.clone();
    within.limits = Some(Limits::accel(kept));
    let (ok, free) = independent(&within, &p);
    assert!(ok && free);
    let pts: Vec<[f64; 2]> = p.samples.iter().map(|s| [s.x, s.y]).collect();
    let peak = pts
        .windows(3)
        .map(|w| {
            let a = [
                w[2][0] - 2.0 * w[1][0] + w[0][0],
                w[2][1] - 2.0 * w[1][1] + w[0][1],
            ];
            a[0].hypot(a[1]) / (sc.dt * sc.dt)
        })
        .fold(0.0, f64::max);
    assert!(peak > 0.8 && peak <= kept + 1e-6, "{peak}");
    // Between the samples too, against the limit it keeps.
    let b = p.between_samples.as_ref().unwrap();
    assert_eq!(b.peaks[0].bound, kept);
    assert!(b.within() && b.peaks[0].peak > 0.8, "{b:?}");
    // A plan that keeps the comfort limit does not say so.
    let mut easy = sc.clone();
    easy.limits = Some(Limits::accel(4.0));
    let (q, _) = plan::plan_optimised(&easy, &lib()).unwrap();
    assert_eq!(q.beyond_comfort, None);
    assert_eq!(q.accel_kept, None);
    // The vehicle's own limit below the comfort limit is a typed error naming it.
    sc.vehicle.max_accel = Some(0.5);
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("vehicle.max_accel"), "{e}");
}

/// A selection in stages: a later stage is planned only when no candidate of an earlier one is
/// accepted; its candidates are then listed as not planned, after every planned one. Which
/// stage-0 candidate meets the goal is judged here from the plan's own end sample.
#[test]
fn a_later_stage_is_planned_only_without_an_accepted_candidate() {
    use primo::plan::planner::Outcome;
    use primo::scenario::{GoalState, Region};
    let mut sc = Scenario::new(start(0.0, 14.0), vec![]);
    sc.limits = limits(3.0);
    let keep = Candidate::new(vec!["lane_keep_high".into()], vec![vec![4.0]])
        .with_targets(vec![[56.0, 0.0]]);
    let change = Candidate::new(vec!["lane_change_left".into()], vec![vec![4.0]])
        .with_targets(vec![[56.0, 3.5]])
        .in_stage(1);
    sc.select = Some(Select::new(0.0, vec![keep, change]));
    // Stage 0 meets a goal in the ego lane: the lane change is not planned.
    sc.goal = vec![GoalState::new().with_region(Region::Circle {
        center: [56.0, 0.0],
        radius: 1.0,
    })];
    let planner = Planner::new(lib());
    let sel = planner.select(&sc).unwrap();
    assert_eq!(sel.best, Some(0));
    let end = sel.best_plan().unwrap().samples.last().unwrap();
    assert!(end.x.hypot(end.y) > 0.0 && (end.x - 56.0).hypot(end.y) <= 1.0 + 1e-9);
    let skipped = sel.ranking.iter().find(|r| r.index == 1).unwrap();
    assert!(
        matches!(&skipped.outcome, Outcome::NotPlanned { why } if why.contains("candidate 0")),
        "{:?}",
        skipped.rejected()
    );
    assert!(skipped.plan().is_none() && skipped.cost().is_none());
    assert_eq!(sel.ranking.last().unwrap().index, 1);
    // A goal 56 m ahead in the left lane and a stage-0 candidate of 1 s, which cannot reach
    // it: stage 1 is planned and wins.
    sc.goal = vec![GoalState::new().with_region(Region::Circle {
        center: [56.0, 3.5],
        radius: 1.0,
    })];
    let sel_of = sc.select.as_mut().unwrap();
    sel_of.candidates[0] = Candidate::new(vec!["lane_keep_high".into()], vec![vec![1.0]])
        .with_targets(vec![[14.0, 0.0]]);
    let sel = planner.select(&sc).unwrap();
    let short = sel.ranking.iter().find(|r| r.index == 0).unwrap();
    assert!(
        short.plan().is_some() && short.cost().is_none(),
        "{:?}",
        short.rejected()
    );
    let best = &sel.ranking[sel.best.expect("the lane change meets the goal")];
    assert_eq!(best.index, 1);
    let end = best.plan().unwrap().samples.last().unwrap();
    assert!((end.x - 56.0).hypot(end.y - 3.5) <= 1.0 + 1e-9);
    assert!(sel
        .ranking
        .iter()
        .all(|r| !matches!(r.outcome, Outcome::NotPlanned { .. })));
    // The stage reads back from a scenario file.
    let text = sc.to_toml();
    assert!(text.contains("stage = 1"), "{text}");
    let again = Scenario::from_toml("staged.toml", &text).unwrap();
    assert_eq!(again.select.unwrap().candidates[1].stage, 1);
}

/// `Planner::plan_verified` reports the smallest feasible limit `primo plan` reports: the
/// value with which the request plans, found by planning (the unverified estimate of
/// `Planner::plan` may be lower), and the request does plan with it.
#[test]
fn a_verified_infeasible_limit_is_the_command_lines_and_plans() {
    let planner = Planner::new(lib());
    let mut sc = request();
    sc.obstacles.clear();
    sc.limits = Some(Limits::accel(0.1));
    let smallest = |e: PlanError| match e {
        PlanError::Optimise(primo::plan::optimise::OptimiseError::Infeasible {
            smallest: Some(s),
            ..
        }) => s,
        other => panic!("not an infeasible limit: {other}"),
    };
    let verified = smallest(planner.plan_verified(&sc).unwrap_err());
    let cli = smallest(plan::plan_optimised(&sc, &lib()).unwrap_err());
    assert_eq!(verified.to_bits(), cli.to_bits());
    let estimate = smallest(planner.plan(&sc).unwrap_err());
    assert!(
        estimate <= verified * (1.0 + 1e-12),
        "{estimate} > {verified}"
    );
    sc.limits = Some(Limits::accel(verified));
    let p = planner.plan(&sc).expect("the verified limit plans");
    assert!(p.compliance.as_ref().unwrap().compliant);
}
