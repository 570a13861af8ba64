//! The optimiser on the shipped scenarios: Table 2 with the optimiser, the infeasible error and
//! its smallest feasible limit, and `primo check`'s exit statuses.

use primo::model::library::Library;
use primo::plan::optimise::OptimiseError;
use primo::plan::{self, JoinMode, PlanError};
use primo::scenario::Scenario;
use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shipped() -> Library {
    Library::load(&root().join("library")).unwrap()
}

#[test]
fn table2_with_the_optimiser() {
    let lib = shipped();
    for (file, target_ratio) in [
        ("table2_high_speed.toml", Some(0.10)),
        ("table2_low_speed.toml", None),
    ] {
        let sc = Scenario::load(&root().join("scenarios").join(file)).unwrap();
        let simple = plan::plan(&sc, &lib, JoinMode::Simple).unwrap();
        let (opt, proposed) = plan::plan_optimised(&sc, &lib).unwrap();
        assert!(opt.compliance.as_ref().unwrap().compliant, "{file}");
        for d in &opt.metrics.delta_d {
            assert!(*d <= 0.35, "{file}: target deviation {d} m");
        }
        let ratio = opt.metrics.a_max_join / simple.metrics.a_max_join;
        assert!(
            opt.metrics.a_max_join < proposed.metrics.a_max_join,
            "{file}: no better than the paper's joining"
        );
        if let Some(r) = target_ratio {
            assert!(
                ratio <= r,
                "{file}: optimised / simple a_max near the join {ratio}"
            );
        }
        eprintln!(
            "{file}: optimised/simple {ratio:.3}, proposed/simple {:.3}",
            proposed.metrics.a_max_join / simple.metrics.a_max_join
        );
    }
}

#[test]
fn infeasible_limits_name_the_smallest_feasible_one() {
    let lib = shipped();
    let mut sc = Scenario::load(&root().join("scenarios/table2_low_speed.toml")).unwrap();
    sc.limits.as_mut().unwrap().accel = 0.6;
    let e = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap_err();
    let PlanError::Optimise(OptimiseError::Infeasible {
        limit,
        smallest: Some(s),
        at: Some(t),
        ..
    }) = &e
    else {
        panic!("expected the infeasible error, got {e}");
    };
    assert_eq!(*limit, "accel");
    assert!(*s > 0.6 && t.is_finite(), "{e}");
    assert!(
        e.to_string()
            .contains("smallest feasible acceleration limit"),
        "{e}"
    );
    // Just above the reported limit a plan exists and complies.
    sc.limits.as_mut().unwrap().accel = s * 1.05;
    let p = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    assert!(p.compliance.unwrap().compliant);
    // Other limits are named when they are the cause.
    let mut sc = Scenario::load(&root().join("scenarios/double_lane_change.toml")).unwrap();
    sc.limits.as_mut().unwrap().jerk = Some(0.5);
    let e = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap_err();
    assert!(e.to_string().contains("jerk limit 0.5"), "{e}");
    // Without limits there is nothing to optimise.
    sc.limits = None;
    let e = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap_err();
    assert!(e.to_string().contains("[limits]"), "{e}");
}

#[test]
fn longitudinal_and_lateral_limits_are_kept() {
    let lib = shipped();
    let mut sc = Scenario::load(&root().join("scenarios/double_lane_change.toml")).unwrap();
    sc.limits.as_mut().unwrap().lon = Some(0.8);
    let p = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    assert!(p.compliance.as_ref().unwrap().compliant);
    assert!(
        p.metrics.a_lon_max <= 0.8 * (1.0 + 1e-6),
        "{}",
        p.metrics.a_lon_max
    );
}

/// Runs the binary from the repository root.
fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap()
}

#[test]
fn check_command_exit_statuses() {
    let dir = std::env::temp_dir().join(format!("primo-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (good, bad) = (dir.join("good.csv"), dir.join("bad.csv"));
    let sc = "scenarios/turn_then_lane_change.toml";
    assert!(run(&["plan", sc, "--out", good.to_str().unwrap()])
        .status
        .success());
    // The paper's joining breaks the limit: exit 1, and the plan is written as the evidence.
    assert_eq!(
        run(&["plan", sc, "--no-optimise", "--out", bad.to_str().unwrap()])
            .status
            .code(),
        Some(1)
    );
    let out = run(&["check", good.to_str().unwrap(), "--scenario", sc]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let out = run(&["--json", "check", bad.to_str().unwrap(), "--scenario", sc]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["compliant"], false);
    assert_eq!(v["violations"][0]["limit"], "accel");
    // The start velocity from --v0 gives the same verdict.
    let out = run(&[
        "check",
        bad.to_str().unwrap(),
        "--accel",
        "4",
        "--v0",
        "6.6,0",
    ]);
    assert_eq!(out.status.code(), Some(1));
    for args in [
        vec!["check", bad.to_str().unwrap(), "--accel", "4"],
        vec!["check", "/nonexistent.csv", "--accel", "4", "--v0", "1,0"],
        vec!["check", "Cargo.toml", "--accel", "4", "--v0", "1,0"],
        vec![
            "check",
            good.to_str().unwrap(),
            "--accel",
            "-1",
            "--v0",
            "1,0",
        ],
    ] {
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// `[optimiser] solver = "clarabel"` (every program by clarabel, as SPEC.md §4 states it) and
/// the default `auto` (exact minimisers certified by their KKT conditions first) solve the same
/// programs: both plans pass the independent checks and their targets agree to millimetres
/// (within 1 cm).
#[test]
fn both_solvers_solve_the_same_programs() {
    use primo::plan::collision::World;
    use primo::plan::optimise::Solver;
    let lib = shipped();
    for file in [
        "table2_high_speed.toml",
        "table2_low_speed.toml",
        "parked_car.toml",
        "turn_with_kerb.toml",
    ] {
        let mut sc = Scenario::load(&root().join("scenarios").join(file)).unwrap();
        let mut plans = vec![];
        for solver in [Solver::Auto, Solver::Clarabel] {
            sc.optimiser.solver = solver;
            let (p, _) = plan::plan_optimised(&sc, &lib).unwrap();
            assert!(
                p.compliance.as_ref().unwrap().compliant,
                "{file} {solver:?}"
            );
            let world = World::new(&sc).unwrap();
            assert!(world.first_contact(&p.poses()).is_none(), "{file}");
            let report = p.optimiser.as_ref().unwrap();
            if solver == Solver::Clarabel {
                assert_eq!(report.direct_solves, 0, "{file}: clarabel only");
            }
            plans.push(p);
        }
        for (a, b) in plans[0]
            .metrics
            .delta_d
            .iter()
            .zip(&plans[1].metrics.delta_d)
        {
            // The two runs meet different contacts on the way (clarabel's interior points lie
            // a little inside the cones that bind), so their collision half-planes and final
            // programs differ: measured 3.6 mm on parked_car.toml with the cones at the output
            // samples, 5.5 mm with those between them.
            assert!(
                (a - b).abs() < 1e-2,
                "{file}: target deviations {a} vs {b} m"
            );
        }
    }
    // The setting reads from the scenario file.
    let text = std::fs::read_to_string(root().join("scenarios/parked_car.toml")).unwrap();
    assert!(!text.contains("[optimiser]"));
    let sc = Scenario::from_toml(
        "x.toml",
        &format!("{text}\n[optimiser]\nsolver = \"clarabel\"\n"),
    )
    .unwrap();
    assert_eq!(sc.optimiser.solver, Solver::Clarabel);
}

/// The acceleration limit holds between the output samples (`[limits] between_samples`, the
/// default): on table2_low_speed.toml, whose optimised plan peaks above its 2 m/s^2 between
/// the samples when only the output samples are judged (2.37 m/s^2 at 4.46 s, measured), the
/// trajectory re-integrated every 0.01 s by the joining itself (not the optimiser's basis)
/// keeps the limit; judged at the output samples only, it does not, and the plan still
/// passes there.
#[test]
fn the_limit_holds_between_the_samples() {
    use primo::plan::planner::Planner;
    let planner = Planner::new(shipped());
    let mut sc = Scenario::load(&root().join("scenarios/table2_low_speed.toml")).unwrap();
    let limit = sc.limits.unwrap().accel;
    assert!(sc.limits.unwrap().between_samples, "the default");
    let p = planner.plan(&sc).unwrap();
    let c = p.compliance.as_ref().unwrap();
    assert!(c.compliant, "{c:?}");
    let by_optimiser = p.between_samples.as_ref().unwrap();
    let again = plan::between_samples_of(&p, planner.library()).unwrap();
    assert_eq!(again.interval, 0.01);
    let peak = again.peaks.iter().find(|k| k.limit == "accel").unwrap();
    // The cones keep it there and bind: the peak is the optimiser's aim, margin x limit.
    let aim = sc.optimiser.margin * limit;
    assert!(
        peak.peak <= aim * (1.0 + 1e-6) && peak.peak >= aim * (1.0 - 1e-3),
        "{peak:?} vs {aim}"
    );
    assert!(
        (peak.peak - by_optimiser.peaks[0].peak).abs() < 1e-6,
        "{peak:?} vs {by_optimiser:?}"
    );
    // Judged at the output samples only: compliant there, over the limit between them.
    sc.limits = Some(sc.limits.unwrap().at_samples_only());
    let q = planner.plan(&sc).unwrap();
    assert!(q.compliance.as_ref().unwrap().compliant);
    let over = plan::between_samples_of(&q, planner.library()).unwrap();
    let peak = over.peaks.iter().find(|k| k.limit == "accel").unwrap();
    assert!(peak.peak > limit * 1.02, "{peak:?}");
}

/// `primo plan --between-out` writes the optimised trajectory re-sampled every 0.01 s, and the
/// independent checker (`primo check`, positions and start state only) judges it: within the
/// limit by default, over it when the scenario judges the output samples only
/// (`between_samples = false`); and its output samples are the plan's own. Without limits
/// there is nothing to re-sample: exit 2 and nothing written.
#[test]
fn the_checker_judges_the_trajectory_between_the_samples() {
    let dir = std::env::temp_dir().join(format!("primo-between-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/parked_car.toml")).unwrap();
    let at_samples = dir.join("at_samples.toml");
    std::fs::write(
        &at_samples,
        text.replace("library = \"../library\"", "")
            .replace("[limits]", "[limits]\nbetween_samples = false"),
    )
    .unwrap();
    let sc = "scenarios/parked_car.toml";
    let (fine, out) = (dir.join("fine.csv"), dir.join("plan.csv"));
    let (fine_s, out_s) = (fine.to_str().unwrap(), out.to_str().unwrap());
    let r = run(&["plan", sc, "--between-out", fine_s, "--out", out_s]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = run(&["--json", "check", fine_s, "--scenario", sc, "--between"]);
    assert_eq!(r.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["compliant"], true);
    // Every tenth re-sampled position is the plan's sample.
    let read = |p: &std::path::Path| primo::output::samples::read_positions(p).unwrap();
    let ((pf, hf), (ps, hs)) = (read(&fine), read(&out));
    assert!((hf - 0.01).abs() < 1e-12 && (hs - 0.1).abs() < 1e-12);
    assert_eq!(pf.len(), (ps.len() - 1) * 10 + 1);
    for (i, q) in ps.iter().enumerate() {
        let f = pf[10 * i];
        assert!((f[0] - q[0]).hypot(f[1] - q[1]) < 1e-8, "sample {i}");
    }
    // Judged at the output samples only, the plan passes there and not between them.
    let lib = ["--library", "library"];
    let a = at_samples.to_str().unwrap();
    let r = run(&[&["plan", a, "--between-out", fine_s][..], &lib[..]].concat());
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = run(&["--json", "check", fine_s, "--scenario", a, "--between"]);
    assert_eq!(r.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["violations"][0]["limit"], "accel");
    // A re-sampled file is judged against the Euclidean limit alone.
    let r = run(&[
        "check",
        fine_s,
        "--accel",
        "3",
        "--v0",
        "12,0",
        "--between",
        "--lat",
        "1",
    ]);
    assert_eq!(r.status.code(), Some(2));
    // Without limits, unoptimised, or to a path that is not .csv: an input error naming
    // --between-out, nothing written.
    let unlimited = dir.join("unlimited.toml");
    std::fs::write(
        &unlimited,
        text.replace("library = \"../library\"", "")
            .replace("[limits]\naccel = 3.0", ""),
    )
    .unwrap();
    let none = dir.join("none.csv");
    let none_s = none.to_str().unwrap();
    let json = dir.join("none.json");
    for args in [
        vec!["plan", unlimited.to_str().unwrap(), "--between-out", none_s],
        vec!["plan", sc, "--no-optimise", "--between-out", none_s],
        vec!["plan", sc, "--between-out", json.to_str().unwrap()],
    ] {
        let r = run(&[&args[..], &lib[..]].concat());
        assert_eq!(r.status.code(), Some(2), "{args:?}");
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(e.contains("--between-out"), "{args:?}: {e}");
    }
    assert!(!none.exists() && !json.exists());
}

/// `[limits] forward`: a lane-keeping primitive brought to a stop (14 m/s, 12 m ahead in 3 s,
/// within 11.5 m/s^2)
/// backs up round its end without it (the checker's `backwards`, from positions alone, finds
/// a step backwards faster than 0.3 m/s); with it the plan stands: no step backwards beyond
/// the tolerance, the checker passes it, and every slow sample's velocity points within the
/// optimiser's standing wedge (0.3 rad) of the last direction moved at 0.5 m/s or more,
/// computed here from the samples' velocities (what a point-mass reader such as CommonRoad
/// takes the orientation from).
#[test]
fn a_plan_kept_forwards_stands_instead_of_backing_up() {
    use primo::plan::check::{backwards, BACKWARDS_TOL, MOVING};
    use primo::plan::join::STANDING;
    use primo::scenario::{Limits, SequenceEntry, StartState, Vehicle};
    let lib = shipped();
    let mut sc = Scenario::new(
        StartState::new([0.0, 0.0], 0.3, 14.0),
        vec![SequenceEntry::new(
            "lane_keep_low",
            3.0,
            [12.0 * 0.3f64.cos(), 12.0 * 0.3f64.sin()],
        )],
    );
    sc.dt = 0.1;
    sc.vehicle = Vehicle::new(4.5, 1.8);
    sc.limits = Some(Limits::accel(11.5));
    let loose = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    let pts = |p: &plan::Plan| -> Vec<[f64; 2]> { p.samples.iter().map(|s| [s.x, s.y]).collect() };
    let v0 = [14.0 * 0.3f64.cos(), 14.0 * 0.3f64.sin()];
    let (back, _) = backwards(&pts(&loose), 0.1, v0, 0.3);
    assert!(back > 0.3, "without forward it backs up: {back} m/s");

    sc.limits = Some(Limits::accel(11.5).forwards_only());
    let p = plan::plan(&sc, &lib, JoinMode::Optimised).unwrap();
    let c = p.compliance.as_ref().unwrap();
    assert!(c.compliant, "{c:?}");
    let (back, _) = backwards(&pts(&p), 0.1, v0, 0.3);
    assert!(back <= BACKWARDS_TOL, "{back} m/s backwards");
    let mut dir = 0.3f64;
    let mut slow = 0;
    for s in &p.samples[1..] {
        let v = s.vx.hypot(s.vy);
        if v >= MOVING {
            dir = s.vy.atan2(s.vx);
        } else if v > STANDING {
            slow += 1;
            let off = (s.vy.atan2(s.vx) - dir)
                .sin()
                .atan2((s.vy.atan2(s.vx) - dir).cos());
            // The optimiser's acceptance: within the wedge up to 1 % of the speed.
            assert!(off.abs() <= 0.3 + 0.011, "t = {}: {off} rad off", s.t);
        }
    }
    assert!(slow > 0, "the plan comes to a stop");
    // Judged by the checker as a limit: the loose plan breaks it.
    let judged = primo::plan::check::compliance(
        &pts(&loose),
        0.1,
        v0,
        0.3,
        &Limits::accel(11.5).forwards_only(),
    );
    assert!(
        judged.violations.iter().any(|v| v.limit == "forward"),
        "{judged:?}"
    );
}
