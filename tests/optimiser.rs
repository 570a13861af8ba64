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

#[test]
fn check_command_exit_statuses() {
    let dir = std::env::temp_dir().join(format!("primo-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_primo"))
            .args(args)
            .current_dir(root())
            .output()
            .unwrap()
    };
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
/// programs: both plans pass the independent checks and their targets agree to millimetres.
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
            assert!(
                world.first_contact(&p.poses()).is_none(),
                "{file}"
            );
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
            assert!(
                (a - b).abs() < 5e-3,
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
