//! Issue 3's properties of joined plans, on the shipped library and scenarios: a one-primitive
//! sequence is the standalone regeneration, velocity is continuous at the joins, the angles are
//! the courses at the joins; Table 2 scenarios are what the protocol makes; scenario errors.

use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::model::regen::{self, Request};
use primo::plan::join::{self, Entry, JoinSettings, KernelWidth, Start};
use primo::plan::{self, JoinMode};
use primo::scenario::{Scenario, ScenarioError};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn shipped() -> Library {
    Library::load(&root().join("library")).unwrap()
}

fn scenarios() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 4);
    v
}

#[test]
fn one_primitive_sequence_is_the_standalone_regeneration() {
    let lib = shipped();
    let integ = Integrator::default();
    for id in ["lane_change_left", "turn_right", "lane_keep_low"] {
        let ty = lib.get(id).unwrap();
        let dur = join::round_duration(ty.nominal.duration, 0.1);
        for (pos, heading) in [([0.0, 0.0], 0.0), ([10.0, -5.0], 0.7)] {
            let (c, s) = (f64::cos(heading), f64::sin(heading));
            let local_goal = ty.nominal.goal;
            let goal = [
                pos[0] + c * local_goal[0] - s * local_goal[1],
                pos[1] + s * local_goal[0] + c * local_goal[1],
            ];
            let v0 = ty.nominal.v0;
            let start = Start {
                pos,
                vel: [c * v0[0] - s * v0[1], s * v0[0] + c * v0[1]],
                heading,
            };
            let entry = Entry {
                ty,
                duration: dur,
                goal,
                s_x: ty.shape.s_mean_x.clone(),
                s_y: ty.shape.s_mean_y.clone(),
            };
            let req = Request {
                duration: dur,
                start: [0.0, 0.0],
                goal: local_goal,
                v0,
                ..Request::nominal(ty)
            };
            let times = join::output_times(dur, 0.1);
            let alone = regen::regenerate(ty, &req, &times, &integ).unwrap();
            for width in [KernelWidth::Squared, KernelWidth::Paper] {
                let settings = JoinSettings {
                    width,
                    ..Default::default()
                };
                let joined = join::join(
                    &start,
                    std::slice::from_ref(&entry),
                    &[heading],
                    0.1,
                    &settings,
                    &integ,
                )
                .unwrap();
                assert_eq!(joined.iterations, 1);
                for i in 0..times.len() {
                    let (lx, ly) = (alone.p[0][i], alone.p[1][i]);
                    let want = [pos[0] + c * lx - s * ly, pos[1] + s * lx + c * ly];
                    for (axis, w) in want.iter().enumerate() {
                        let d = (joined.p[axis][i] - w).abs();
                        assert!(
                            d < 1e-9,
                            "{id} {width:?} heading {heading}: {d:e} m at sample {i}"
                        );
                    }
                }
            }
        }
    }
}

/// Largest change of the finite-difference velocity between neighbouring samples within 1 s of
/// the join at `tj`.
fn velocity_jump(p: &[[f64; 2]], h: f64, tj: f64) -> f64 {
    let v: Vec<[f64; 2]> = p
        .windows(2)
        .map(|w| [(w[1][0] - w[0][0]) / h, (w[1][1] - w[0][1]) / h])
        .collect();
    let mut worst: f64 = 0.0;
    for c in 1..v.len() {
        let t = c as f64 * h;
        if (t - tj).abs() <= 1.0 + 1e-9 {
            worst = worst.max((v[c][0] - v[c - 1][0]).hypot(v[c][1] - v[c - 1][1]));
        }
    }
    worst
}

#[test]
fn velocity_is_continuous_at_every_join_and_angles_are_the_courses() {
    let lib = shipped();
    // The joining scenarios of issue 3. (The criterion compares with the simple joining's jump;
    // where that jump is only about twice ordinary driving's velocity change over 0.1 s, as in
    // turn_with_kerb, whose types' speeds nearly fit, the ratio says little about continuity.)
    let joining = [
        "table2_low_speed.toml",
        "table2_high_speed.toml",
        "double_lane_change.toml",
        "turn_then_lane_change.toml",
    ];
    for path in scenarios() {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let sc = Scenario::load(&path).unwrap();
        if sc.select.is_some() {
            // A selection scenario (sequence = "auto"): tests/planner.rs.
            continue;
        }
        let proposed = plan::plan(&sc, &lib, JoinMode::Proposed).unwrap();
        let simple = plan::plan(&sc, &lib, JoinMode::Simple).unwrap();
        for &tj in proposed.t0[1..]
            .iter()
            .filter(|_| joining.contains(&name.as_str()))
        {
            let jp = velocity_jump(&proposed.points(), sc.dt, tj);
            let js = velocity_jump(&simple.points(), sc.dt, tj);
            assert!(
                jp <= js / 3.0,
                "{}: join at {tj} s: {jp} vs simple {js}",
                path.display()
            );
        }
        // The angle of each primitive is the course of the integrator velocity at its start.
        for (k, &tj) in proposed.t0.iter().enumerate().skip(1) {
            let i = (tj / sc.dt).round() as usize;
            let s = &proposed.samples[i];
            let course = s.vy.atan2(s.vx);
            let d = proposed.deltas[k] - course;
            let d = d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
            assert!(
                d.abs() < 1e-6,
                "{}: join {k}: delta - course = {d:e}",
                path.display()
            );
        }
    }
}

#[test]
fn table2_scenarios_are_what_the_protocol_makes() {
    let lib = shipped();
    for (file, types) in [
        ("table2_low_speed.toml", ["turn_left", "lane_keep_low"]),
        (
            "table2_high_speed.toml",
            ["lane_change_left", "lane_keep_high"],
        ),
    ] {
        let shipped_sc = Scenario::load(&root().join("scenarios").join(file)).unwrap();
        let mut made = primo::eval::joining::table2_scenario(&lib, &types, 0.1).unwrap();
        made.library = shipped_sc.library.clone();
        assert_eq!(made.sequence.len(), shipped_sc.sequence.len());
        for (a, b) in made.sequence.iter().zip(&shipped_sc.sequence) {
            assert_eq!(a.primitive, b.primitive);
            assert!((a.duration - b.duration).abs() < 1e-12);
            for axis in 0..2 {
                assert!(
                    (a.target[axis] - b.target[axis]).abs() < 1e-9,
                    "{file}: stale targets; rewrite with `primo scenario table2`"
                );
            }
        }
        // The simple joining meets the protocol's targets exactly.
        let simple = plan::plan(&made, &lib, JoinMode::Simple).unwrap();
        for d in &simple.metrics.delta_d {
            assert!(*d < 1e-9, "{file}: {d}");
        }
        // The proposed joining softens the transition (paper: 5.9 % and 4.5 %).
        let proposed = plan::plan(&made, &lib, JoinMode::Proposed).unwrap();
        assert!(
            proposed.metrics.a_max_join < 0.35 * simple.metrics.a_max_join,
            "{file}"
        );
    }
}

/// Well-formed enough for a viewer: no element of the SVG repeats an attribute.
fn assert_no_repeated_attributes(svg: &str) {
    for element in svg.split('<').skip(1) {
        let head = element.split('>').next().unwrap();
        let mut names: Vec<&str> = head
            .split_whitespace()
            .skip(1)
            .filter_map(|a| a.split_once('=').map(|(n, _)| n))
            .collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "repeated attribute in <{head}>");
    }
}

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml("s.toml", text)
}

const GOOD: &str = r#"
dt = 0.1
[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 15.0

[[sequence]]
primitive = "lane_change_left"
duration = 4.0
target = [60.0, 3.5]

[[sequence]]
primitive = "lane_keep_high"
duration = 6.0
target = [140.0, 3.5]
"#;

#[test]
fn scenario_errors_name_the_key_and_line() {
    parse(GOOD).unwrap();
    let cases: Vec<(String, &str)> = vec![
        (GOOD.replace("speed = 15.0", "speed = 15.0\nsped = 3"), "s.toml:8: `sped = 3`: unknown field `sped`"),
        (GOOD.replace("duration = 4.0", "duration = \"four\""), "s.toml:11"),
        (GOOD.replace("duration = 6.0", "duration = -6.0"), "s.toml:16: sequence[1].duration"),
        (GOOD.replace("duration = 6.0", "duration = nan"), "sequence[1].duration"),
        (GOOD.replace("duration = 6.0", "duration = 0.01"), "rounds to 0"),
        (GOOD.replace("duration = 6.0", "duration = 1e9"), "at most"),
        (GOOD.replace("target = [140.0, 3.5]", "target = [60.0, 3.5]"), "zero-length segment"),
        (GOOD.replace("speed = 15.0", "speed = -1.0"), "s.toml:7: start.speed"),
        (GOOD.replace("dt = 0.1", "dt = 0"), "s.toml:2: dt"),
        (GOOD.replace("dt = 0.1", "dt = 1e-9"), "between 0.001 s and 1 s"),
        (format!("{GOOD}\n[limits]\naccel = -2.0\n"), "limits.accel"),
        (format!("{GOOD}\n[limits]\nlon = 2.0\n"), "missing field `accel`"),
        (format!("{GOOD}\n[planner]\nkernel_width = \"cubic\"\n"), "kernel_width"),
        (format!("{GOOD}\n[vehicle]\nlength = 0.0\nwidth = 1.8\n"), "vehicle.length"),
        (format!("{GOOD}\n[[obstacles]]\nid = \"a\"\nshape = \"polygon\"\npoints = [[0.0, 0.0], [1.0, 0.0]]\n"), "at least 3"),
        (format!("{GOOD}\n[[obstacles]]\nid = \"a\"\nshape = \"polygon\"\npoints = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [1.0, 2.0]]\n"), "not convex"),
        (format!("{GOOD}\n[[obstacles]]\nid = \"car\"\nshape = \"box\"\ncenter = [0.0, 0.0]\nsize = [4.0, 0.0]\n"), "obstacle \"car\""),
        (format!("{GOOD}\n[[obstacles]]\nid = \"c\"\nshape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 1.0\ntrajectory = [[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]\n"), "times must increase"),
        (format!("{GOOD}\n[[obstacles]]\nid = \"c\"\nshape = \"hexagon\"\n"), "hexagon"),
        ("[start\nx = 1".to_string(), "s.toml:1"),
    ];
    for (text, want) in cases {
        let e = parse(&text).unwrap_err().to_string();
        assert!(e.contains(want), "{want:?} not in {e:?}");
    }
    // Planning errors: an unknown primitive and a library whose types differ in alpha.
    let lib = shipped();
    let sc = parse(&GOOD.replace("lane_keep_high", "lane_keep_medium")).unwrap();
    let e = plan::plan(&sc, &lib, JoinMode::Proposed)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("lane_keep_medium") && e.contains("lane_keep_high"),
        "{e}"
    );
    let mut odd = lib.clone();
    odd.types.get_mut("lane_keep_high").unwrap().model.alpha = 8.0;
    odd.types.get_mut("lane_keep_high").unwrap().model.beta = 2.0;
    let sc = parse(GOOD).unwrap();
    let e = plan::plan(&sc, &odd, JoinMode::Proposed)
        .unwrap_err()
        .to_string();
    assert!(e.contains("alpha"), "{e}");
}

#[test]
fn plan_command_writes_samples_summary_and_picture() {
    let dir = std::env::temp_dir().join(format!("primo-plan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, json_out, svg) = (dir.join("p.csv"), dir.join("p.json"), dir.join("p.svg"));
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_primo"))
            .args(args)
            .current_dir(root())
            .output()
            .unwrap()
    };
    let out = run(&[
        "--json",
        "plan",
        "scenarios/double_lane_change.toml",
        "--out",
        csv.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["a_max", "a_max_join", "dd", "compliant", "iterations"] {
        assert!(v.get(key).is_some(), "--json lacks {key}");
    }
    let table = primo::csv::read(&csv).unwrap();
    assert_eq!(table.header, plan::COLUMNS);
    assert_eq!(table.number(0, 0).unwrap(), 0.0);
    assert!(
        (table.number(table.rows.len() - 1, 0).unwrap() - 10.0).abs() < 1e-9,
        "both ends"
    );
    // The CSV holds the plan's numbers exactly (shortest round-trip form).
    let sc = Scenario::load(Path::new(&root().join("scenarios/double_lane_change.toml"))).unwrap();
    // The scenario has limits: `primo plan` optimises by default.
    let (p, _) = plan::plan_optimised(&sc, &shipped()).unwrap();
    for (r, s) in p.samples.iter().enumerate() {
        assert_eq!(table.number(r, 1).unwrap(), s.x);
        assert_eq!(table.number(r, 10).unwrap(), s.a_lat);
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    assert_no_repeated_attributes(&text);
    let out = run(&[
        "plan",
        "scenarios/double_lane_change.toml",
        "--out",
        json_out.to_str().unwrap(),
        "--join",
        "simple",
    ]);
    // The simple chain breaks the scenario's limit: exit 1, its samples written all the same.
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_out).unwrap()).unwrap();
    assert_eq!(v["samples"]["x"].as_array().unwrap().len(), p.samples.len());
    // A bad extension is refused before anything is written.
    let bad = dir.join("p.txt");
    let out = run(&[
        "plan",
        "scenarios/double_lane_change.toml",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains(".csv or .json"));
    assert!(!bad.exists());
}

#[test]
fn the_documented_example_is_a_valid_scenario() {
    let doc = std::fs::read_to_string(root().join("docs/scenario.md")).unwrap();
    let start = doc.find("```toml\n").unwrap() + 8;
    let end = start + doc[start..].find("```").unwrap();
    let sc = Scenario::from_toml("docs/scenario.md", &doc[start..end]).unwrap();
    assert_eq!(sc.sequence.len(), 2);
    assert_eq!(sc.obstacles.len(), 5);
    // It plans with the shipped library, and its picture draws the static obstacles once each
    // and a moving one at every whole second of the plan (and its end) that its trajectory
    // spans (or at all of them, held at its end poses), with no attribute repeated.
    let p = plan::plan(&sc, &shipped(), JoinMode::Proposed).unwrap();
    assert!(p.compliance.is_some());
    let svg = primo::output::svg::picture(&sc, &p);
    let t_end = p.samples.last().unwrap().t;
    let mut times: Vec<f64> = (0..=(t_end.floor() as usize)).map(|k| k as f64).collect();
    if t_end - t_end.floor() > 0.25 {
        times.push(t_end);
    }
    for o in &sc.obstacles {
        if matches!(o, primo::scenario::Obstacle::Polyline { .. }) {
            continue;
        }
        let traj = o.trajectory();
        let drawn = if traj.is_empty() {
            svg.matches(&format!("<title>{} (static)</title>", o.id()))
                .count()
        } else {
            svg.matches(&format!("<title>{} at t = ", o.id())).count()
        };
        let expected = if traj.is_empty() {
            1
        } else {
            let (a, b) = (traj[0][0], traj[traj.len() - 1][0]);
            times
                .iter()
                .filter(|t| o.hold() || (**t >= a - 1e-9 && **t <= b + 1e-9))
                .count()
        };
        assert_eq!(drawn, expected, "{}", o.id());
    }
    assert_no_repeated_attributes(&svg);
}
