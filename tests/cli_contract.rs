//! The command-line contract of docs/errors.md, run on the binary: the exit status of each
//! outcome (0, 1, 2, 3, 4), a closed pipe, the JSON documents, flag-over-file precedence for
//! `--library`, which outputs are written for which status, and `primo check` on JSON plans and
//! on a plan of another scenario.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A scenario on the shipped library (absolute path), start at (`x`, 0), accel limit `accel`.
fn scenario(x: f64, accel: f64) -> String {
    format!(
        r#"library = "{ROOT}/library"
dt = 0.1

[start]
x = {x:?}
y = 0.0
heading = 0.0
speed = 12.0

[[sequence]]
primitive = "lane_change_left"
duration = 4.0
target = [{t1:?}, 3.5]

[[sequence]]
primitive = "lane_keep_high"
duration = 2.0
target = [{t2:?}, 3.5]

[limits]
accel = {accel:?}
"#,
        t1 = x + 48.0,
        t2 = x + 72.0
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primo-contract-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn primo(dir: &Path, args: &[&str]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let r = Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into(),
        stderr: String::from_utf8_lossy(&out.stderr).into(),
    };
    assert!(!r.stderr.contains("panicked"), "{args:?}: {}", r.stderr);
    r
}

/// Exactly one JSON document on stdout.
fn doc(r: &Run) -> serde_json::Value {
    serde_json::from_str(r.stdout.trim())
        .unwrap_or_else(|e| panic!("stdout is not one JSON document ({e}): {}", r.stdout))
}

/// The files of `dir`, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

/// Positions of a plan CSV (columns t, x, y first).
fn positions(csv: &Path) -> Vec<[f64; 2]> {
    let t = primo::csv::read(csv).unwrap();
    let (x, y) = (t.column("x").unwrap(), t.column("y").unwrap());
    (0..t.rows.len())
        .map(|r| [t.number(r, x).unwrap(), t.number(r, y).unwrap()])
        .collect()
}

/// The peak second-difference |a| and its sample index (SPEC §3: the first sample from the
/// start velocity `v0`), computed here from the positions alone.
fn peak_accel(p: &[[f64; 2]], h: f64, v0: [f64; 2]) -> (f64, usize) {
    let mut best = (0.0, 0);
    for c in 0..p.len() - 1 {
        let a: Vec<f64> = (0..2)
            .map(|k| {
                if c == 0 {
                    2.0 * (p[1][k] - p[0][k] - v0[k] * h) / (h * h)
                } else {
                    (p[c + 1][k] - 2.0 * p[c][k] + p[c - 1][k]) / (h * h)
                }
            })
            .collect();
        let m = a[0].hypot(a[1]);
        if m > best.0 {
            best = (m, c);
        }
    }
    best
}

#[test]
fn each_outcome_has_its_status_and_json_document() {
    let d = tmp("status");
    std::fs::write(d.join("ok.toml"), scenario(0.0, 3.0)).unwrap();
    std::fs::write(d.join("tight.toml"), scenario(0.0, 0.1)).unwrap();

    // 0: a compliant plan; its outputs written; outcome status 0.
    let r = primo(&d, &["plan", "ok.toml", "--out", "p.csv", "--json"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let v = doc(&r);
    assert_eq!(v["outcome"]["status"], 0);
    assert_eq!(v["compliant"], true);
    assert!(d.join("p.csv").exists());

    // 1: the paper's joining without the optimiser breaks the limit: exit 1, outputs written,
    // the JSON document is the plan with its problems, and the independent reading of the
    // written samples agrees that the limit is broken.
    let r = primo(
        &d,
        &[
            "plan", "ok.toml", "--join", "simple", "--out", "s.csv", "--svg", "s.svg", "--json",
        ],
    );
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    let v = doc(&r);
    assert_eq!(v["outcome"]["status"], 1);
    assert!(v.get("error").is_none(), "{v}");
    let problems = v["outcome"]["problems"].as_array().unwrap();
    assert!(
        problems[0].as_str().unwrap().contains("accel limit 3"),
        "{v}"
    );
    assert!(
        r.stderr.contains("breaks the accel limit 3"),
        "{}",
        r.stderr
    );
    assert!(d.join("s.svg").exists());
    let (peak, _) = peak_accel(&positions(&d.join("s.csv")), 0.1, [12.0, 0.0]);
    assert!(peak > 3.0, "the written plan keeps the limit ({peak})");
    // ... and check, reading it, says the same (exit 1).
    let r = primo(&d, &["check", "s.csv", "--scenario", "ok.toml"]);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    // Without --json an exit-1 plan prints its summary and says why on stderr.
    let r = primo(&d, &["plan", "ok.toml", "--join", "simple"]);
    assert_eq!(r.code, Some(1));
    assert!(r.stdout.contains("exceeded"), "{}", r.stdout);

    // 2: a missing file, a bad value, bad flags: one JSON error document, nothing written.
    for (args, kind) in [
        (
            vec!["plan", "nothere.toml", "--out", "n.csv", "--json"],
            "input",
        ),
        (vec!["plan", "ok.toml", "--out", "n.txt", "--json"], "input"),
        (vec!["plan", "ok.toml", "--bogus", "--json"], "usage"),
        (vec!["--json", "plan"], "usage"),
    ] {
        let r = primo(&d, &args);
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        let v = doc(&r);
        assert_eq!(v["error"]["kind"], kind, "{args:?}: {v}");
        assert_eq!(v["error"]["status"], 2);
        assert!(!v["error"]["message"].as_str().unwrap().is_empty());
    }
    assert!(!d.join("n.csv").exists() && !d.join("n.txt").exists());

    // 3: no plan keeps 0.1 m/s^2 (proven): kind infeasible with the limit; only the picture
    // written.
    let before = files(&d);
    let r = primo(
        &d,
        &[
            "plan",
            "tight.toml",
            "--out",
            "i.csv",
            "--svg",
            "i.svg",
            "--json",
        ],
    );
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    let v = doc(&r);
    assert_eq!(v["error"]["kind"], "infeasible", "{v}");
    assert_eq!(v["error"]["limit"], "accel");
    assert_eq!(v["error"]["bound"], 0.1);
    let mut with_picture = before.clone();
    with_picture.push("i.svg".into());
    with_picture.sort();
    assert_eq!(
        files(&d),
        with_picture,
        "exit 3 wrote an output beside the picture"
    );
    std::fs::remove_file(d.join("i.svg")).unwrap();
    // Blocked by an obstacle: kind blocked, naming it.
    let blocked = std::fs::read_to_string(Path::new(ROOT).join("scenarios/blocked_lane.toml"))
        .unwrap()
        .replace("\"../library\"", &format!("\"{ROOT}/library\""));
    std::fs::write(d.join("blocked.toml"), blocked).unwrap();
    let before = files(&d);
    let r = primo(&d, &["plan", "blocked.toml", "--out", "b.csv", "--json"]);
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    let v = doc(&r);
    assert_eq!(v["error"]["kind"], "blocked", "{v}");
    assert_eq!(v["error"]["obstacle"], "stopped_car");
    assert_eq!(files(&d), before);

    // 4: an output that cannot be written, found before planning: the other outputs are not
    // written either.
    for bad in [
        vec!["--svg", "nodir/x.svg"],
        vec!["--commonroad-solution", "nodir/s.xml"],
        vec!["--svg", "."],
    ] {
        let mut args = vec!["plan", "ok.toml", "--out", "w.csv", "--json"];
        args.extend(&bad);
        let r = primo(&d, &args);
        assert_eq!(r.code, Some(4), "{args:?}: {}", r.stderr);
        let v = doc(&r);
        assert_eq!(v["error"]["kind"], "output", "{v}");
        assert!(!d.join("w.csv").exists(), "{args:?} wrote w.csv");
    }
    // An input error found after planning (a solution for a scenario not from CommonRoad)
    // writes nothing either.
    let r = primo(
        &d,
        &[
            "plan",
            "ok.toml",
            "--out",
            "w.csv",
            "--commonroad-solution",
            "s.xml",
        ],
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(!d.join("w.csv").exists() && !d.join("s.xml").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn batch_commands_exit_0_whatever_their_items_outcomes() {
    let d = tmp("batch");
    std::fs::write(d.join("tight.toml"), scenario(0.0, 0.1)).unwrap();
    let r = primo(&d, &["eval", "joining", "tight.toml", "--json"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let v = doc(&r);
    let e = &v["scenarios"][0];
    assert_eq!(e["optimised_error"]["kind"], "infeasible", "{v}");
    assert!(e["simple"]["a_max"].as_f64().unwrap() > 0.1);
    let r = primo(&d, &["eval", "joining", "tight.toml"]);
    assert_eq!(r.code, Some(0));
    assert!(r.stdout.contains("no plan (infeasible)"), "{}", r.stdout);
    // Bad input: 2.
    let r = primo(&d, &["eval", "joining", "nothere.toml", "--json"]);
    assert_eq!(r.code, Some(2));
    assert_eq!(doc(&r)["error"]["kind"], "input");
    let _ = std::fs::remove_dir_all(&d);
}

/// Spawns primo with stdout piped, reads `lines` lines (0: closes the pipe at once), then
/// waits for it: the status and stderr.
fn with_closed_pipe(args: &[&str], lines: usize) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    if lines > 0 {
        let mut r = BufReader::new(stdout);
        for _ in 0..lines {
            let mut l = String::new();
            r.read_line(&mut l).unwrap();
        }
        drop(r);
    } else {
        drop(stdout);
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn a_closed_pipe_ends_quietly_with_the_commands_status() {
    // The evaluation computes for a while before it prints: its first line meets a closed
    // pipe.
    for (args, lines, status) in [
        (vec!["eval", "representation"], 0, 0),
        (vec!["eval", "representation"], 1, 0),
        (vec!["plan", "scenarios/double_lane_change.toml"], 0, 0),
        (vec!["plan", "scenarios/double_lane_change.toml"], 1, 0),
        (
            vec!["plan", "scenarios/double_lane_change.toml", "--json"],
            0,
            0,
        ),
        (
            vec!["eval", "replay", "scenarios/ngsim/lane_keep_004.toml"],
            0,
            0,
        ),
        (
            vec!["eval", "replay", "scenarios/ngsim/lane_keep_004.toml"],
            1,
            0,
        ),
        (
            vec![
                "plan",
                "scenarios/double_lane_change.toml",
                "--join",
                "simple",
            ],
            0,
            1,
        ),
        (vec!["plan", "scenarios/blocked_lane.toml", "--json"], 0, 3),
    ] {
        let (code, stderr) = with_closed_pipe(&args, lines);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(code, Some(status), "{args:?}: {stderr}");
    }
}

#[test]
fn two_runs_print_the_same_stdout_apart_from_timing() {
    let d = tmp("same");
    std::fs::write(d.join("ok.toml"), scenario(0.0, 3.0)).unwrap();
    let strip = |r: &Run| {
        let mut v = doc(r);
        let t = v.as_object_mut().unwrap().remove("timing");
        assert!(t.is_some_and(|t| t["run_time_s"].is_number()), "{v}");
        v
    };
    let a = primo(&d, &["plan", "ok.toml", "--json"]);
    let b = primo(&d, &["plan", "ok.toml", "--json"]);
    assert_eq!(a.code, Some(0), "{}", a.stderr);
    let (va, vb) = (strip(&a), strip(&b));
    assert!(va["optimiser"].get("solve_time").is_none(), "{va}");
    assert_eq!(va, vb);
    // As text the timings are on stderr: stdout is the same byte for byte.
    let a = primo(&d, &["plan", "ok.toml"]);
    let b = primo(&d, &["plan", "ok.toml"]);
    assert_eq!(a.stdout, b.stdout);
    assert!(!a.stdout.contains(" ms"), "{}", a.stdout);
    assert!(a.stderr.contains("planned in"), "{}", a.stderr);
    // A closed-loop drive and its replay evaluation: their cycle times are under `timing` only
    // (on stderr as text).
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let replay = root.join("scenarios/ngsim/lane_change_008.toml");
    let library = root.join("library");
    let (replay, library) = (replay.to_str().unwrap(), library.to_str().unwrap());
    for args in [
        vec!["drive", "ok.toml"],
        vec!["eval", "replay", replay, "--drive", "--library", library],
    ] {
        let json: Vec<&str> = args.iter().copied().chain(["--json"]).collect();
        let (a, b) = (primo(&d, &json), primo(&d, &json));
        assert_eq!(a.code, Some(0), "{args:?}: {}", a.stderr);
        let untimed = |r: &Run| {
            let mut v = doc(r);
            assert!(v.as_object_mut().unwrap().remove("timing").is_some(), "{v}");
            v
        };
        assert_eq!(untimed(&a), untimed(&b), "{args:?}");
        let (a, b) = (primo(&d, &args), primo(&d, &args));
        assert_eq!(a.stdout, b.stdout, "{args:?}");
        assert!(!a.stdout.contains(" ms"), "{args:?}: {}", a.stdout);
        assert!(a.stderr.contains("ms"), "{args:?}: {}", a.stderr);
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn library_flag_beats_the_scenario_key() {
    let d = tmp("library");
    // The scenario names the shipped library; `changed/` is a copy with one type's dynamics
    // changed (alpha_z 3 -> 6), `same/` an unchanged copy. (A limit no unoptimised plan here
    // reaches, so that every plan exits 0.)
    // An unoptimised plan ends about 1.2 m from this final target: the tolerance is widened so
    // that the target verdict does not decide the status either.
    let sc = format!(
        "{}\n[planner]\ntarget_tolerance = 5.0\n",
        scenario(0.0, 50.0)
    );
    std::fs::write(d.join("sc.toml"), sc).unwrap();
    for name in ["changed", "same"] {
        std::fs::create_dir_all(d.join(name)).unwrap();
        for e in std::fs::read_dir(Path::new(ROOT).join("library")).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let mut t = std::fs::read_to_string(&p).unwrap();
                if name == "changed" && p.ends_with("lane_keep_high.toml") {
                    assert!(t.contains("alpha_z = 3.0"));
                    t = t.replacen("alpha_z = 3.0", "alpha_z = 6.0", 1);
                }
                std::fs::write(d.join(name).join(p.file_name().unwrap()), t).unwrap();
            }
        }
        // The demonstrations' paths are relative to the type files.
        std::os::unix::fs::symlink(
            Path::new(ROOT).join("library/demos"),
            d.join(name).join("demos"),
        )
        .unwrap();
    }
    let run = |lib: Option<&str>| {
        let mut args = vec![];
        if let Some(l) = lib {
            args.extend(["--library", l]);
        }
        args.extend(["plan", "sc.toml", "--no-optimise", "--json"]);
        let r = primo(&d, &args);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        doc(&r)
    };
    let file = run(None);
    let same = run(Some("same"));
    let changed = run(Some("changed"));
    assert_eq!(file["library"], format!("{ROOT}/library"));
    assert_eq!(changed["library"], "changed");
    // The unchanged copy plans the same; the changed one differently, and exactly as the
    // library computes with that directory.
    let figures = |v: &serde_json::Value| {
        let mut v = v.clone();
        let m = v.as_object_mut().unwrap();
        m.remove("library");
        m.remove("timing");
        v
    };
    assert_eq!(figures(&file), figures(&same));
    assert_ne!(figures(&file), figures(&changed));
    assert_ne!(file["dd"], changed["dd"]);
    let sc = primo::scenario::Scenario::load(&d.join("sc.toml")).unwrap();
    let lib = primo::model::library::Library::load(&d.join("changed")).unwrap();
    let p = primo::plan::plan(&sc, &lib, primo::plan::JoinMode::Proposed).unwrap();
    assert_eq!(changed["dd"], serde_json::json!(p.metrics.delta_d));
    assert_eq!(changed["a_max"].as_f64().unwrap(), p.metrics.a_max);
    // The text summary names the library it used.
    let r = primo(
        &d,
        &["--library", "changed", "plan", "sc.toml", "--no-optimise"],
    );
    assert!(r.stdout.contains("library changed"), "{}", r.stdout);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn check_reads_json_plans_reports_peaks_and_refuses_another_scenarios_plan() {
    let d = tmp("check");
    std::fs::write(d.join("sc.toml"), scenario(0.0, 3.0)).unwrap();
    std::fs::write(d.join("elsewhere.toml"), scenario(10.0, 3.0)).unwrap();
    for out in ["p.csv", "p.json"] {
        let r = primo(&d, &["plan", "sc.toml", "--out", out]);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
    }
    // The peak, from the written positions, computed here.
    let (peak, c) = peak_accel(&positions(&d.join("p.csv")), 0.1, [12.0, 0.0]);
    let mut reports = vec![];
    for plan in ["p.csv", "p.json"] {
        let r = primo(&d, &["check", plan, "--scenario", "sc.toml", "--json"]);
        assert_eq!(r.code, Some(0), "{plan}: {}", r.stderr);
        let mut v = doc(&r);
        assert_eq!(v["compliant"], true);
        let k = &v["peaks"][0];
        assert_eq!(k["limit"], "accel");
        let got = k["peak"].as_f64().unwrap();
        assert!((got - peak).abs() <= 1e-9 * peak, "{got} vs {peak}");
        assert!((k["t"].as_f64().unwrap() - c as f64 * 0.1).abs() < 1e-9);
        assert!((k["margin"].as_f64().unwrap() - (3.0 - peak)).abs() <= 1e-9);
        v.as_object_mut().unwrap().remove("plan");
        reports.push(v);
        let r = primo(&d, &["check", plan, "--scenario", "sc.toml"]);
        assert!(
            r.stdout.contains("accel: peak") && r.stdout.contains("margin"),
            "{}",
            r.stdout
        );
    }
    assert_eq!(
        reports[0], reports[1],
        "the CSV and the JSON read differently"
    );
    // A plan of another scenario: refused, naming both starts.
    let r = primo(
        &d,
        &["check", "p.json", "--scenario", "elsewhere.toml", "--json"],
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("this plan starts at (0, 0), the scenario at (10, 0)"),
        "{}",
        r.stderr
    );
    let v = doc(&r);
    assert_eq!(v["error"]["kind"], "input");
    assert_eq!(v["error"]["scenario_start"], serde_json::json!([10.0, 0.0]));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_stdout_that_fails_otherwise_than_by_a_closed_pipe_exits_4() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(["plan", "scenarios/double_lane_change.toml"])
        .current_dir(ROOT)
        .stdout(std::fs::OpenOptions::new().write(true).open(full).unwrap())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("stdout: cannot write"), "{stderr}");
}
