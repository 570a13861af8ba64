//! Verdicts on targets (issue 12, part 2): each target's end distance measured from the output
//! samples alone, the final target's tolerance, the request warnings and the smallest feasible
//! value of every limit kind named by the infeasibility error.

use primo::model::library::Library;
use primo::plan::optimise::OptimiseError;
use primo::plan::{self, JoinMode, Plan, PlanError};
use primo::scenario::{Limits, Scenario, SequenceEntry, StartState, Warning};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shipped() -> Library {
    Library::load(&root().join("library")).unwrap()
}

fn load(file: &str) -> Scenario {
    Scenario::load(&root().join("scenarios").join(file)).unwrap()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// End distances from the samples and the scenario's durations, counted in whole samples
/// (durations rounded half up to the interval), without the checker.
fn end_distances_by_hand(sc: &Scenario, p: &Plan) -> Vec<f64> {
    let pts = p.points();
    let mut i = 0usize;
    sc.sequence
        .iter()
        .enumerate()
        .map(|(k, e)| {
            i += (e.duration / sc.dt + 0.5).floor() as usize;
            let at = if k + 1 == sc.sequence.len() {
                *pts.last().unwrap()
            } else {
                pts[i]
            };
            dist(e.target, at)
        })
        .collect()
}

#[test]
fn end_distances_are_measured_from_the_samples_at_the_ends_of_the_primitives() {
    let lib = shipped();
    for (file, mode) in [
        ("double_lane_change.toml", JoinMode::Simple),
        ("double_lane_change.toml", JoinMode::Proposed),
        ("turn_then_lane_change.toml", JoinMode::Proposed),
        ("table2_high_speed.toml", JoinMode::Optimised),
    ] {
        let sc = load(file);
        let p = plan::plan(&sc, &lib, mode).unwrap();
        let want = end_distances_by_hand(&sc, &p);
        assert_eq!(p.metrics.end_distance.len(), sc.sequence.len());
        for (k, (got, want)) in p.metrics.end_distance.iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() <= 1e-12,
                "{file} {mode:?} target {k}: {got} vs {want}"
            );
            // A point of the path is at least as far as the path.
            assert!(
                p.metrics.delta_d[k] <= got + 1e-12,
                "{file} {mode:?} target {k}"
            );
        }
        // The last sample is at the plan's duration, the sum of the durations as used.
        let total: f64 = sc
            .sequence
            .iter()
            .map(|e| sc.dt * (e.duration / sc.dt + 0.5).floor())
            .sum();
        assert!((p.samples.last().unwrap().t - total).abs() < 1e-9, "{file}");
    }
}

#[test]
fn a_final_target_on_the_path_but_short_of_its_end_is_missed() {
    // The Table 2 protocol's simple joining is each type's mean goal, whatever the targets: so
    // the final target can be moved onto the path, before its end, without changing the path.
    let lib = shipped();
    let mut sc = load("table2_high_speed.toml");
    let before = plan::plan(&sc, &lib, JoinMode::Simple).unwrap();
    let n = before.samples.len();
    let on_path = before.points()[n - 6];
    let end = *before.points().last().unwrap();
    sc.sequence.last_mut().unwrap().target = on_path;
    let p = plan::plan(&sc, &lib, JoinMode::Simple).unwrap();
    assert_eq!(
        p.points(),
        before.points(),
        "the path depends on the targets"
    );
    let k = sc.sequence.len() - 1;
    // Δd to the path is 0 (the target is a sample), the end distance is the last 5 samples'
    // chord.
    assert!(p.metrics.delta_d[k] < 1e-9, "{}", p.metrics.delta_d[k]);
    let want = dist(on_path, end);
    assert!(want > 2.0, "{want}");
    assert!((p.metrics.end_distance[k] - want).abs() < 1e-12);
    let misses = p.missed_targets();
    assert_eq!(misses.len(), 1);
    assert_eq!(misses[0].index, k);
    assert_eq!(misses[0].tolerance, 1.0);
    assert!((misses[0].distance - want).abs() < 1e-12);
    let text = misses[0].to_string();
    assert!(text.contains(&format!("sequence[{k}].target")), "{text}");
    assert!(text.contains("planner.target_tolerance = 1 m"), "{text}");
    // Just above the distance it is met; just below it is missed.
    sc.planner.target_tolerance = want * (1.0 + 1e-9);
    assert!(plan::plan(&sc, &lib, JoinMode::Simple)
        .unwrap()
        .missed_targets()
        .is_empty());
    sc.planner.target_tolerance = want * (1.0 - 1e-9);
    assert_eq!(
        plan::plan(&sc, &lib, JoinMode::Simple)
            .unwrap()
            .missed_targets()
            .len(),
        1
    );
}

#[test]
fn intermediate_targets_do_not_count_toward_the_verdict() {
    let lib = shipped();
    let mut sc = load("double_lane_change.toml");
    sc.planner.target_tolerance = 1e-6;
    let p = plan::plan(&sc, &lib, JoinMode::Proposed).unwrap();
    let misses = p.missed_targets();
    // Only the final target is judged, however far the intermediate ones are.
    assert!(misses.iter().all(|m| m.index == sc.sequence.len() - 1));
    assert!(p.metrics.end_distance[0] > 1e-6);
}

#[test]
fn target_tolerance_is_read_validated_and_written() {
    let base = std::fs::read_to_string(root().join("scenarios/double_lane_change.toml")).unwrap();
    let base = base.replace("library = \"../library\"", "");
    let sc = Scenario::from_toml("x.toml", &base).unwrap();
    assert_eq!(sc.planner.target_tolerance, 1.0);
    assert!(!sc.to_toml().contains("target_tolerance"));
    let with = format!("{base}\n[planner]\ntarget_tolerance = 2.5\n");
    let sc = Scenario::from_toml("x.toml", &with).unwrap();
    assert_eq!(sc.planner.target_tolerance, 2.5);
    let again = Scenario::from_toml("y.toml", &sc.to_toml()).unwrap();
    assert_eq!(again.planner.target_tolerance, 2.5);
    for bad in ["0.0", "-1.0", "nan", "inf"] {
        let text = format!("{base}\n[planner]\ntarget_tolerance = {bad}\n");
        let e = Scenario::from_toml("x.toml", &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("planner.target_tolerance"), "{bad}: {e}");
        assert!(e.contains("positive"), "{bad}: {e}");
    }
}

fn request(speed: f64, heading: f64, seq: &[(&str, f64, [f64; 2])]) -> Scenario {
    let mut sc = Scenario::new(
        StartState::new([0.0, 0.0], heading, speed),
        seq.iter()
            .map(|&(p, d, t)| SequenceEntry::new(p, d, t))
            .collect(),
    );
    sc.limits = Some(Limits::accel(3.0));
    sc
}

#[test]
fn each_warning_is_given_for_the_request_built_for_it() {
    // A plausible request: no warning.
    let fine = request(
        15.0,
        0.0,
        &[
            ("lane_change_left", 4.0, [60.0, 3.5]),
            ("lane_keep_high", 2.0, [90.0, 3.5]),
        ],
    );
    assert_eq!(fine.warnings(), vec![]);

    // A heading of 90 meant as degrees.
    let sc = request(15.0, 90.0, &[("lane_keep_high", 4.0, [0.0, 60.0])]);
    let w = sc.warnings();
    assert!(
        matches!(w[..], [Warning::Heading { heading }] if heading == 90.0),
        "{w:?}"
    );
    assert!(w[0].to_string().contains("1.5708 rad"), "{}", w[0]);
    // 2π itself is a heading.
    let sc = request(
        15.0,
        -2.0 * std::f64::consts::PI,
        &[("lane_keep_high", 4.0, [60.0, 0.0])],
    );
    assert_eq!(sc.warnings(), vec![]);

    // speed = 90 meant as km/h for 100 m in 5 s (mean 20 m/s, 90 km/h = 25 m/s).
    let sc = request(90.0, 0.0, &[("lane_keep_high", 5.0, [100.0, 0.0])]);
    let w = sc.warnings();
    assert!(
        matches!(w[..], [Warning::Speed { speed, .. }] if speed == 90.0),
        "{w:?}"
    );
    let text = w[0].to_string();
    assert!(
        text.contains("start.speed = 90") && text.contains("25.00 m/s"),
        "{text}"
    );
    // 25 m/s for the same primitive (1.25 times its mean speed) is plausible.
    assert_eq!(
        request(25.0, 0.0, &[("lane_keep_high", 5.0, [100.0, 0.0])]).warnings(),
        vec![]
    );

    // The first target behind the start, and a later one doubling back.
    let sc = request(15.0, 0.0, &[("lane_keep_high", 4.0, [-20.0, 0.0])]);
    assert!(
        matches!(sc.warnings()[..], [Warning::Behind { entry: 0, angle_deg, .. }] if (angle_deg - 180.0).abs() < 1e-9),
        "{:?}",
        sc.warnings()
    );
    let sc = request(
        15.0,
        0.0,
        &[
            ("lane_keep_high", 4.0, [60.0, 0.0]),
            ("lane_keep_high", 4.0, [10.0, 1.0]),
        ],
    );
    assert!(
        matches!(sc.warnings()[..], [Warning::Behind { entry: 1, .. }]),
        "{:?}",
        sc.warnings()
    );

    // Out of reach: at 15 m/s for 4 s with |a| <= 3 m/s^2 the vehicle is within
    // 3 * 4^2 / 2 = 24 m of (60, 0); a target at (100, 0) is 40 m from there.
    let sc = request(15.0, 0.0, &[("lane_keep_high", 4.0, [100.0, 0.0])]);
    let w = sc.warnings();
    let [Warning::OutOfReach {
        entry: 0,
        coast,
        distance,
        reach,
        limited: true,
        ..
    }] = w[..]
    else {
        panic!("{w:?}");
    };
    assert!((coast[0] - 60.0).abs() < 1e-9 && coast[1].abs() < 1e-9);
    assert!((distance - 40.0).abs() < 1e-9 && (reach - 24.0).abs() < 1e-9);
    // 84.9 m is within reach plus the 1 m tolerance.
    assert_eq!(
        request(15.0, 0.0, &[("lane_keep_high", 4.0, [84.9, 0.0])]).warnings(),
        vec![]
    );

    // A duration shorter than the output interval (rounded up to it).
    let sc = request(
        15.0,
        0.0,
        &[
            ("lane_change_left", 4.0, [60.0, 3.5]),
            ("lane_keep_high", 0.05, [61.0, 3.5]),
        ],
    );
    let w = sc.warnings();
    assert!(
        matches!(w[..], [Warning::ShortDuration { entry: 1, given, used, .. }] if given == 0.05 && (used - 0.1).abs() < 1e-12),
        "{w:?}"
    );
    assert!(
        w[0].to_string().contains("sequence[1].duration = 0.05 s"),
        "{}",
        w[0]
    );
}

#[test]
fn an_out_of_reach_target_is_really_missed() {
    // The warning's bound holds for every trajectory: the unoptimised plan of the request
    // either breaks the limit or misses the target.
    let lib = shipped();
    let sc = request(15.0, 0.0, &[("lane_keep_high", 4.0, [100.0, 0.0])]);
    assert_eq!(sc.warnings().len(), 1);
    let p = plan::plan(&sc, &lib, JoinMode::Proposed).unwrap();
    let broken = !p.compliance.as_ref().unwrap().compliant;
    assert!(broken || !p.missed_targets().is_empty());
    assert!(plan::plan(&sc, &lib, JoinMode::Optimised).is_err() || !p.missed_targets().is_empty());
}

#[test]
fn no_shipped_scenario_warns() {
    let mut files = vec![];
    for dir in ["scenarios", "scenarios/ngsim"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_some_and(|x| x == "toml") {
                files.push(path);
            }
        }
    }
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    for f in files {
        let sc = Scenario::load(&f).unwrap();
        assert_eq!(sc.warnings(), vec![], "{}", f.display());
    }
}

/// The infeasible error's limit, smallest feasible value and message.
fn infeasible(sc: &Scenario, lib: &Library) -> (&'static str, f64, String) {
    match plan::plan(sc, lib, JoinMode::Optimised) {
        Err(e @ PlanError::Optimise(OptimiseError::Infeasible { .. })) => {
            let PlanError::Optimise(OptimiseError::Infeasible {
                limit,
                smallest: Some(s),
                ..
            }) = &e
            else {
                panic!("no smallest value: {e}");
            };
            (*limit, *s, e.to_string())
        }
        Err(e) => panic!("expected the infeasible error, got {e}"),
        Ok(p) => panic!(
            "expected infeasible, got a plan (compliant {:?})",
            p.compliance.map(|c| c.compliant)
        ),
    }
}

/// The value the message shows (rounded up to 3 decimals).
fn shown(s: f64) -> f64 {
    (s * 1e3).ceil() / 1e3
}

fn set(sc: &mut Scenario, kind: &str, v: f64) {
    let l = sc.limits.as_mut().unwrap();
    match kind {
        "accel" => l.accel = v,
        "lon" => l.lon = Some(v),
        "lat" => l.lat = Some(v),
        "jerk" => l.jerk = Some(v),
        _ => unreachable!(),
    }
}

#[test]
fn the_smallest_feasible_value_of_every_limit_kind_is_feasible_and_just_below_is_not() {
    let lib = shipped();
    for (file, kind, tight, unit) in [
        ("table2_low_speed.toml", "accel", 0.6, "acceleration limit"),
        (
            "double_lane_change.toml",
            "lon",
            0.05,
            "longitudinal acceleration limit",
        ),
        (
            "double_lane_change.toml",
            "lat",
            0.1,
            "lateral acceleration limit",
        ),
        ("double_lane_change.toml", "jerk", 0.3, "jerk limit"),
    ] {
        let mut sc = load(file);
        set(&mut sc, kind, tight);
        let (limit, s, text) = infeasible(&sc, &lib);
        assert_eq!(limit, kind, "{text}");
        assert!(s > tight, "{kind}: {s} <= {tight}");
        let named = format!("the smallest feasible {unit} is {:.3}", shown(s));
        assert!(text.contains(&named), "{kind}: {text}");
        // The value named is feasible: the planner returns a plan the checker passes ...
        set(&mut sc, kind, shown(s));
        let p = plan::plan(&sc, &lib, JoinMode::Optimised)
            .unwrap_or_else(|e| panic!("{kind} = {}: {e}", shown(s)));
        assert!(p.compliance.unwrap().compliant, "{kind}");
        // ... and 1 % less is not (infeasible, or the optimiser does not settle on a compliant
        // plan).
        set(&mut sc, kind, 0.99 * s);
        match plan::plan(&sc, &lib, JoinMode::Optimised) {
            Err(PlanError::Optimise(OptimiseError::Infeasible { limit, .. })) => {
                assert_eq!(limit, kind)
            }
            Err(PlanError::Optimise(OptimiseError::Budget {
                setting: "max_outer",
                ..
            })) => {}
            Err(e) => panic!("{kind}: {e}"),
            Ok(p) => assert!(!p.compliance.unwrap().compliant, "{kind} = {}", 0.99 * s),
        }
        eprintln!("{file} {kind}: smallest {s:.4}");
    }
}

#[test]
fn an_implausible_speed_is_named_as_the_likely_cause_of_infeasibility() {
    let lib = shipped();
    let mut sc = request(90.0, 0.0, &[("lane_keep_high", 5.0, [100.0, 0.0])]);
    sc.limits.as_mut().unwrap().accel = 3.0;
    let (_, _, text) = infeasible(&sc, &lib);
    assert!(
        text.contains("likely cause: start.speed = 90 m/s is implausible"),
        "{text}"
    );
    assert!(text.contains("fix the request first"), "{text}");
    // A plausible request's error names no cause.
    let mut sc = load("table2_low_speed.toml");
    sc.limits.as_mut().unwrap().accel = 0.6;
    let (_, _, text) = infeasible(&sc, &lib);
    assert!(!text.contains("likely cause"), "{text}");
}
