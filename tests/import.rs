//! Issue 6: real traffic in. NGSIM replays against the recording read independently here,
//! road boundaries that bound the road, the replay evaluation's targets on the shipped replays,
//! CommonRoad import against the XML's own counts and values, the solution export checked by
//! the point-mass model's rules, and every error path of the imports.

use primo::import::commonroad;
use primo::import::ngsim::{Data, LIMIT_FACTOR};
use primo::import::ImportError;
use primo::model::library::Library;
use primo::plan;
use primo::plan::collision::World;
use primo::scenario::{Obstacle, Scenario, SourceKind};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn ngsim_dir() -> PathBuf {
    root().join("data/ngsim")
}

fn lib() -> Library {
    Library::load(&root().join("library")).unwrap()
}

/// An imported CommonRoad request planned as `primo plan` plans it: one proposal optimised,
/// several selected among (the best plan, or the closest to the goal), with the candidate's
/// request (its sequence).
fn plan_import(sc: &Scenario, lib: &Library) -> (primo::plan::Plan, Scenario) {
    match &sc.select {
        None => (plan::plan_optimised(sc, lib).unwrap().0, sc.clone()),
        Some(_) => {
            let sel = primo::plan::planner::Planner::new(lib.clone())
                .select(sc)
                .unwrap();
            let i = sel.best.or(sel.closest).expect("a plan comes back");
            let r = &sel.ranking[i];
            (r.plan().unwrap().clone(), r.request(sc))
        }
    }
}

/// The `pmState`s of a CommonRoad solution: x, y, xVelocity, yVelocity, time.
fn pm_states(xml: &str) -> Vec<[f64; 5]> {
    let doc = roxmltree::Document::parse(xml).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("pmState"))
        .map(|s| {
            let f = |tag: &str| -> f64 {
                s.children()
                    .find(|n| n.has_tag_name(tag))
                    .unwrap()
                    .text()
                    .unwrap()
                    .parse()
                    .unwrap()
            };
            [f("x"), f("y"), f("xVelocity"), f("yVelocity"), f("time")]
        })
        .collect()
}

fn shipped_replays() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("scenarios/ngsim"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn primo(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// The rows of the traffic file, read here with plain string splitting.
fn traffic_rows() -> Vec<Vec<String>> {
    let mut text = String::new();
    flate2::read::GzDecoder::new(
        std::fs::File::open(ngsim_dir().join("scenarios_traffic.csv.gz")).unwrap(),
    )
    .read_to_string(&mut text)
    .unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

fn index_row(segment: &str) -> Vec<String> {
    let text = std::fs::read_to_string(ngsim_dir().join("segments_index.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "segment_id");
    text.lines()
        .find(|l| l.starts_with(&format!("{segment},")))
        .unwrap()
        .split(',')
        .map(String::from)
        .collect()
}

#[test]
fn shipped_replays_are_what_the_import_makes() {
    let shipped = shipped_replays();
    assert!(shipped.len() >= 6, "at least six replays ship");
    let kinds: Vec<String> = shipped
        .iter()
        .map(|p| Scenario::load(p).unwrap().sequence[0].primitive.clone())
        .collect();
    assert!(kinds.iter().any(|k| k.starts_with("lane_change")));
    assert!(kinds.iter().any(|k| k.starts_with("turn")));
    for p in &shipped {
        let sc = Scenario::load(p).unwrap();
        let src = sc.source.as_ref().unwrap();
        assert_eq!(src.kind, SourceKind::Ngsim);
        let data = Data::load_scenario(&ngsim_dir(), &src.name).unwrap();
        let again = data
            .replay(&src.name, src.segment.as_deref().unwrap())
            .unwrap();
        assert_eq!(
            std::fs::read_to_string(p).unwrap(),
            again.to_toml(),
            "{} is not what `primo import ngsim` makes from data/ngsim",
            p.display()
        );
    }
}

#[test]
fn a_replay_follows_the_recording() {
    let segment = "lane_change_008";
    let idx = index_row(segment);
    // segment_id,kind,direction,scenario,version,source,vehicle_id,type,t_start,duration,...
    let (scenario, vehicle, t_start, duration) = (
        idx[3].clone(),
        idx[6].clone(),
        idx[8].parse::<f64>().unwrap(),
        idx[9].parse::<f64>().unwrap(),
    );
    let (lon, lat): (f64, f64) = (idx[18].parse().unwrap(), idx[19].parse().unwrap());
    let sc = Data::load(&ngsim_dir())
        .unwrap()
        .replay(&scenario, segment)
        .unwrap();
    let rows: Vec<Vec<String>> = traffic_rows()
        .into_iter()
        .filter(|r| r[0] == scenario)
        .collect();
    let num = |r: &Vec<String>, k: usize| r[k].parse::<f64>().unwrap();
    let ego: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| {
            r[1] == vehicle && num(r, 5) >= t_start - 1e-6 && num(r, 5) <= t_start + duration + 1e-6
        })
        .collect();
    let (first, last) = (ego[0], ego[ego.len() - 1]);
    assert_eq!(
        [sc.start.x, sc.start.y, sc.start.speed, sc.start.heading],
        [num(first, 6), num(first, 7), num(first, 8), num(first, 9)]
    );
    assert_eq!(sc.sequence.len(), 1);
    assert_eq!(sc.sequence[0].primitive, "lane_change_right");
    assert_eq!(sc.sequence[0].target, [num(last, 6), num(last, 7)]);
    assert!((sc.sequence[0].duration - (num(last, 5) - num(first, 5))).abs() < 1e-9);
    // The goal: within 2 m of the human's end point, within 1 s of the human's end time.
    assert_eq!(sc.goal.len(), 1);
    let end_t = num(last, 5) - num(first, 5);
    let g = &sc.goal[0];
    let [lo, hi] = g.time.unwrap();
    assert!((lo - (end_t - 1.0)).abs() < 1e-6 && (hi - (end_t + 1.0)).abs() < 1e-6);
    assert!(g.velocity.is_none() && g.orientation.is_none());
    let end = [num(last, 6), num(last, 7)];
    for (d, inside) in [(1.99, true), (2.01, false)] {
        for a in [0.0, 1.0, 2.5] {
            let p = [end[0] + d * f64::cos(a), end[1] + d * f64::sin(a)];
            assert_eq!(g.contains_position(p), inside, "{d} m from the end point");
        }
    }
    assert_eq!(
        [sc.vehicle.length, sc.vehicle.width],
        [num(first, 3), num(first, 4)]
    );
    assert_eq!(sc.limits.unwrap().accel, LIMIT_FACTOR * lon.hypot(lat));
    // Every other vehicle, with all of its records.
    let mut others: Vec<&str> = rows
        .iter()
        .filter(|r| r[1] != vehicle)
        .map(|r| r[1].as_str())
        .collect();
    others.sort();
    others.dedup();
    let moving: Vec<&Obstacle> = sc
        .obstacles
        .iter()
        .filter(|o| !o.trajectory().is_empty())
        .collect();
    assert_eq!(moving.len(), others.len());
    for o in &moving {
        let id = o.id().strip_prefix("vehicle ").unwrap();
        let n = rows.iter().filter(|r| r[1] == id).count();
        assert_eq!(o.trajectory().len(), n, "{}", o.id());
    }
    // The human's trajectory, times from the start.
    let src = sc.source.as_ref().unwrap();
    assert_eq!(src.reference.len(), ego.len());
    for (r, row) in src.reference.iter().zip(&ego) {
        assert!((r[0] - (num(row, 5) - num(first, 5))).abs() < 1e-6);
        assert_eq!([r[1], r[2], r[3]], [num(row, 6), num(row, 7), num(row, 9)]);
    }
}

/// A footprint moved sideways from the human's start, 0.1 m a step, meets a road boundary
/// within `reach` on both sides; the human's own path meets none.
#[test]
fn road_boundaries_bound_the_road() {
    for segment in ["lane_change_008", "lane_change_037"] {
        let path = root().join(format!("scenarios/ngsim/{segment}.toml"));
        let mut sc = Scenario::load(&path).unwrap();
        sc.obstacles
            .retain(|o| matches!(o, Obstacle::Polyline { .. }));
        assert!(!sc.obstacles.is_empty());
        let world = World::new(&sc).unwrap();
        let reference = sc.source.as_ref().unwrap().reference.clone();
        assert!(
            world.first_contact(&reference).is_none(),
            "{segment}: the human's path touches a boundary"
        );
        let h = sc.start.heading;
        let left = [-h.sin(), h.cos()];
        for side in [1.0, -1.0] {
            let sweep: Vec<[f64; 4]> = (0..300)
                .map(|k| {
                    let d = side * 0.1 * k as f64;
                    [
                        k as f64 * 0.01,
                        sc.start.x + d * left[0],
                        sc.start.y + d * left[1],
                        h,
                    ]
                })
                .collect();
            let hit = world.first_contact(&sweep);
            assert!(
                hit.is_some(),
                "{segment}: no road boundary within 30 m to the {}",
                if side > 0.0 { "left" } else { "right" }
            );
        }
    }
}

#[test]
fn replay_evaluation_on_the_shipped_replays() {
    let lib = lib();
    let mut lane_changes = 0;
    for p in shipped_replays() {
        let sc = Scenario::load(&p).unwrap();
        let r = primo::eval::replay::evaluate(&sc, &lib).unwrap();
        match &r.plan {
            Ok(planned) => {
                // The evaluation's own figures agree with the independent checks.
                let (optimised, _) = plan::plan_optimised(&sc, &lib).unwrap();
                let world = World::new(&sc).unwrap();
                assert!(world.first_contact(&optimised.poses()).is_none());
                assert_eq!(planned.collision, None, "{}", p.display());
                let limits = sc.limits.unwrap();
                let v0 = [
                    sc.start.speed * sc.start.heading.cos(),
                    sc.start.speed * sc.start.heading.sin(),
                ];
                let c = plan::compliance(
                    &optimised.points(),
                    optimised.dt,
                    v0,
                    sc.start.heading,
                    &limits,
                );
                assert!(c.compliant && planned.compliant, "{}", p.display());
                // Mean deviation recomputed from the samples and the reference.
                let reference = &sc.source.as_ref().unwrap().reference;
                let mean = optimised
                    .samples
                    .iter()
                    .zip(reference)
                    .map(|(s, q)| {
                        assert!((s.t - q[0]).abs() < 1e-9);
                        (s.x - q[1]).hypot(s.y - q[2])
                    })
                    .sum::<f64>()
                    / optimised.samples.len() as f64;
                assert!((mean - planned.mean_deviation).abs() < 1e-9);
                if r.primitive.starts_with("lane_change") {
                    lane_changes += 1;
                    assert!(
                        planned.mean_deviation < 1.0,
                        "{}: mean deviation {} m",
                        p.display(),
                        planned.mean_deviation
                    );
                }
                assert!(planned.peaks.accel <= limits.accel * (1.0 + 1e-6));
            }
            Err(e) => {
                // Where no plan comes back, it is a typed reason a user can act on: the start
                // overlaps a boundary (the recording's own start does too) or the optimiser
                // cannot clear an obstacle within the limit.
                assert!(
                    e.contains("overlaps the vehicle at its start pose")
                        || e.contains("cannot avoid obstacle"),
                    "{}: {e}",
                    p.display()
                );
                if e.contains("start pose") {
                    assert!(r.human_collision.is_some(), "{}", p.display());
                }
            }
        }
    }
    assert_eq!(lane_changes, 4, "all four lane-change replays plan");
}

#[test]
fn replay_cli_json_keys() {
    let (code, out, err) = primo(&[
        "eval",
        "replay",
        "scenarios/ngsim/lane_change_037.toml",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let r = &v["replays"][0];
    for k in [
        "segment",
        "primitive",
        "limit_accel",
        "human_collision_free",
        "planned",
        "collision_free",
        "compliant",
        "mean_deviation_m",
        "max_deviation_m",
        "plan_peak_accel",
        "plan_peak_lon_1s",
        "plan_peak_lat_1s",
        "human_peak_lon_1s",
        "human_peak_lat_1s",
        "index_peak_lon",
        "index_peak_lat",
    ] {
        assert!(!r[k].is_null(), "key {k} missing: {r}");
    }
    assert!(r["mean_deviation_m"].as_f64().unwrap() < 1.0);
}

fn xml_text(name: &str) -> String {
    let mut text = String::new();
    flate2::read::GzDecoder::new(
        std::fs::File::open(root().join("data/commonroad").join(name)).unwrap(),
    )
    .read_to_string(&mut text)
    .unwrap();
    text
}

#[test]
fn commonroad_import_matches_the_file() {
    let lib = lib();
    for (name, version, dynamic) in [
        ("USA_US101-3_3_T-1.xml.gz", "2018b", "<role>dynamic</role>"),
        ("USA_Peach-4_8_T-1.xml.gz", "2020a", "<dynamicObstacle "),
    ] {
        let text = xml_text(name);
        let sc = commonroad::import(&root().join("data/commonroad").join(name), None, None, &lib)
            .unwrap();
        let src = sc.source.as_ref().unwrap();
        assert_eq!(src.version.as_deref(), Some(version));
        assert_eq!(src.kind, SourceKind::Commonroad);
        let moving = sc
            .obstacles
            .iter()
            .filter(|o| !o.trajectory().is_empty())
            .count();
        assert_eq!(moving, text.matches(dynamic).count(), "{name}");
        // One pose per state: the initial state and every state of its trajectory.
        let states = text.matches("<state>").count();
        let initial = text.matches("<initialState>").count() - 1; // minus the planning problem's
        let poses: usize = sc.obstacles.iter().map(|o| o.trajectory().len()).sum();
        assert_eq!(poses, states + initial, "{name}");
        assert!(sc
            .obstacles
            .iter()
            .any(|o| matches!(o, Obstacle::Polyline { .. })));
        // The start is the planning problem's initial state.
        let pp = &text[text.find("<planningProblem").unwrap()..];
        let exact = |tag: &str| -> f64 {
            let s = &pp[pp.find(&format!("<{tag}>")).unwrap()..];
            let s = &s[s.find("<exact>").unwrap() + 7..];
            s[..s.find('<').unwrap()].trim().parse().unwrap()
        };
        assert_eq!(sc.start.heading, exact("orientation"));
        assert_eq!(sc.start.speed, exact("velocity"));
        assert_eq!(sc.dt, 0.1);
        // Elements it does not interpret are listed, not dropped.
        if version == "2020a" {
            assert!(src
                .unsupported
                .iter()
                .any(|u| u.starts_with("trafficSign x")));
            assert!(src
                .unsupported
                .iter()
                .any(|u| u.starts_with("intersection x")));
        }
        // The goal states, every part of them (read here from the text).
        assert!(
            !src.unsupported.iter().any(|u| u.contains("goalState")),
            "{name}: {:?}",
            src.unsupported
        );
        let goals: Vec<&str> = pp.split("<goalState>").skip(1).collect();
        assert_eq!(sc.goal.len(), goals.len(), "{name}");
        for (g, text) in sc.goal.iter().zip(&goals) {
            let text = &text[..text.find("</goalState>").unwrap()];
            let interval = |tag: &str| -> Option<[f64; 2]> {
                let s = &text[text.find(&format!("<{tag}>"))?..];
                let num = |t: &str| -> f64 {
                    let v = &s[s.find(&format!("<{t}>")).unwrap() + t.len() + 2..];
                    v[..v.find('<').unwrap()].trim().parse().unwrap()
                };
                Some([num("intervalStart"), num("intervalEnd")])
            };
            assert_eq!(g.velocity, interval("velocity"), "{name}");
            assert_eq!(g.orientation, interval("orientation"), "{name}");
            let steps = interval("time").unwrap();
            let t0 = src.initial_time_step.unwrap() as f64;
            let time = g.time.unwrap();
            for k in 0..2 {
                assert!((time[k] - (steps[k] - t0) * sc.dt).abs() < 1e-9, "{name}");
            }
            // A lanelet goal: the lanelet's outline, its left bound then its right bound
            // reversed.
            let refs = text.matches("<lanelet ref=").count();
            assert_eq!(g.lanelets.len(), refs, "{name}");
            assert_eq!(
                g.position.len(),
                refs.max(text.matches("<rectangle>").count())
            );
        }
        // It plans, collision-free.
        let (p, _) = plan_import(&sc, &lib);
        assert!(p.collision.is_none(), "{name}");
        assert!(p.compliance.unwrap().compliant);
    }
}

#[test]
fn commonroad_user_sequence_and_solution() {
    let lib = lib();
    let file = root().join("data/commonroad/USA_US101-3_3_T-1.xml.gz");
    let seq = commonroad::parse_sequence("lane_keep_high:1.5,lane_keep_high:1.55").unwrap();
    let sc = commonroad::import(&file, Some(&seq), None, &lib).unwrap();
    assert_eq!(sc.sequence.len(), 2);
    let imported = commonroad::import(&file, None, None, &lib).unwrap();
    // The proposals seen from the start and along the route: the one seen from the start is
    // the last candidate; its last target, like a user sequence's, is the goal's.
    let candidates = &imported.select.as_ref().expect("two proposals").candidates;
    let from_start = candidates.last().unwrap().targets.as_ref().unwrap();
    assert_eq!(
        sc.sequence[1].target,
        *from_start.last().unwrap(),
        "the last target is the goal's"
    );
    let (p, proposed) = plan_import(&imported, &lib);
    let xml = primo::output::commonroad::solution(&proposed, &p, 0.001).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let root_el = doc.root_element();
    assert_eq!(root_el.tag_name().name(), "CommonRoadSolution");
    assert_eq!(
        root_el.attribute("benchmark_id"),
        Some("PM2:JB1:USA_US101-3_3_T-1:2018b")
    );
    let traj = root_el
        .children()
        .find(|n| n.has_tag_name("pmTrajectory"))
        .unwrap();
    assert_eq!(traj.attribute("planningProblem"), Some("396"));
    let states = pm_states(&xml);
    assert_eq!(states.len(), p.samples.len());
    let h = 0.1;
    for (k, (st, s)) in states.iter().zip(&p.samples).enumerate() {
        assert!(
            s.speed > primo::plan::join::STANDING,
            "no standing sample here"
        );
        assert_eq!(
            st[..4],
            [s.x, s.y, s.vx, s.vy],
            "state {k} is the sample bit for bit"
        );
        assert_eq!(st[4], k as f64, "time steps from the initial one");
    }
    // The point-mass model's rules on the states alone: accelerations from the velocities
    // within a_max, and positions that the velocities carry (trapezoid rule, to the order of
    // a_max h^2).
    for w in states.windows(2) {
        let a = [(w[1][2] - w[0][2]) / h, (w[1][3] - w[0][3]) / h];
        assert!(a[0].hypot(a[1]) <= commonroad::EGO_ACCEL * (1.0 + 1e-9));
        for axis in 0..2 {
            let moved = w[1][axis] - w[0][axis];
            let carried = (w[0][2 + axis] + w[1][2 + axis]) / 2.0 * h;
            assert!(
                (moved - carried).abs() <= commonroad::EGO_ACCEL * h * h / 4.0,
                "{moved} vs {carried}"
            );
        }
    }
}

#[test]
fn import_errors_say_what_to_fix() {
    let data = Data::load(&ngsim_dir()).unwrap();
    let e = data
        .replay("USA_US101-13_1_T-1", "lane_change_999")
        .unwrap_err();
    assert!(matches!(e, ImportError::NotFound { .. }), "{e}");
    assert!(e.to_string().contains("lane_change_999"));
    let e = data
        .replay("USA_Peach-4_8_T-1", "lane_change_008")
        .unwrap_err();
    assert!(
        e.to_string().contains("recorded in \"USA_US101-13_1_T-1\""),
        "{e}"
    );
    let e = Data::load(Path::new("no/such/dir")).err().unwrap();
    assert!(matches!(e, ImportError::Io { .. }));
    assert!(e.to_string().contains("segments_index.csv"), "{e}");

    let dir = std::env::temp_dir().join(format!("primo-import-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lib = lib();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let e = commonroad::import(&write("a.xml", "<commonRoad"), None, None, &lib).unwrap_err();
    assert!(e.to_string().contains("not XML"), "{e}");
    let e = commonroad::import(
        &write(
            "b.xml",
            r#"<commonRoad commonRoadVersion="2017a" benchmarkID="X" timeStepSize="0.1"/>"#,
        ),
        None,
        None,
        &lib,
    )
    .unwrap_err();
    assert!(e.to_string().contains("expected 2018b or 2020a"), "{e}");
    let e = commonroad::import(
        &write(
            "c.xml",
            r#"<commonRoad commonRoadVersion="2020a" benchmarkID="X" timeStepSize="0.1"/>"#,
        ),
        None,
        None,
        &lib,
    )
    .unwrap_err();
    assert!(e.to_string().contains("planning problem"), "{e}");
    // A state without an orientation is an error, not a heading of 0.
    let e = commonroad::import(
        &write(
            "d.xml",
            r#"<commonRoad commonRoadVersion="2020a" benchmarkID="X" timeStepSize="0.1"><planningProblem id="1"><initialState><position><point><x>0</x><y>0</y></point></position><time><exact>0</exact></time><velocity><exact>5</exact></velocity></initialState></planningProblem></commonRoad>"#,
        ),
        None,
        None,
        &lib,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("planningProblem/initialState: no <orientation>"),
        "{e}"
    );
    let file = root().join("data/commonroad/USA_US101-3_3_T-1.xml.gz");
    let e = commonroad::import(&file, None, Some(7), &lib).unwrap_err();
    assert!(e.to_string().contains("has 396"), "{e}");
    let seq = commonroad::parse_sequence("warp_drive:3").unwrap();
    let e = commonroad::import(&file, Some(&seq), None, &lib).unwrap_err();
    assert!(e.to_string().contains("warp_drive"), "{e}");
    for bad in ["lane_keep", "lane_keep:x", "lane_keep:-1", "lane_keep:NaN"] {
        assert!(commonroad::parse_sequence(bad).is_err(), "{bad}");
    }
    // A solution needs a CommonRoad scenario and its time step.
    let sc = commonroad::import(&file, None, None, &lib).unwrap();
    let (p, sc) = plan_import(&sc, &lib);
    let mut other = sc.clone();
    other.source = None;
    assert!(primo::output::commonroad::solution(&other, &p, 0.0)
        .unwrap_err()
        .to_string()
        .contains("not imported from CommonRoad"));
    let mut coarse = p.clone();
    coarse.dt = 0.2;
    assert!(primo::output::commonroad::solution(&sc, &coarse, 0.0)
        .unwrap_err()
        .to_string()
        .contains("set dt = 0.1"));
    // The command line: exit 2, a message, nothing written.
    let out = dir.join("never.toml");
    let (code, _, err) = primo(&[
        "import",
        "ngsim",
        "--scenario",
        "USA_US101-13_1_T-1",
        "--ego",
        "nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("segment \"nope\" not found"), "{err}");
    assert!(!out.exists());
    let (code, _, err) = primo(&[
        "plan",
        "scenarios/double_lane_change.toml",
        "--commonroad-solution",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("not imported from CommonRoad"), "{err}");
    assert!(!out.exists());
}

#[test]
fn eval_commonroad_judges_every_planning_problem_as_plan_does() {
    let dir = std::env::temp_dir().join(format!("primo-eval-cr-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let data = root().join("data/commonroad");
    let lib_dir = root().join("library");
    let (code, out, err) = primo(&[
        "eval",
        "commonroad",
        data.to_str().unwrap(),
        "--library",
        lib_dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = doc["problems"].as_array().unwrap();
    // One row per planning problem of each shipped file.
    let files: Vec<PathBuf> = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let expected: usize = files
        .iter()
        .map(|f| commonroad::problem_ids(f).unwrap().len())
        .sum();
    assert_eq!(rows.len(), expected);
    assert_eq!(doc["summary"]["problems"], expected);
    let mut successes = 0;
    for r in rows {
        // The same problem through `primo import commonroad` and `primo plan`: exit 0 exactly
        // where the evaluation says success.
        let file = data.join(r["file"].as_str().unwrap());
        let toml = dir.join(format!("{}.toml", r["problem"]));
        let (c, _, e) = primo(&[
            "import",
            "commonroad",
            file.to_str().unwrap(),
            "--planning-problem",
            &r["problem"].to_string(),
            "--out",
            toml.to_str().unwrap(),
            "--library",
            lib_dir.to_str().unwrap(),
        ]);
        assert_eq!(c, 0, "{e}");
        let (c, _, _) = primo(&[
            "plan",
            toml.to_str().unwrap(),
            "--library",
            lib_dir.to_str().unwrap(),
        ]);
        let success = r["outcome"]["success"] == true;
        successes += usize::from(success);
        assert_eq!(c == 0, success, "{r}");
        if r["outcome"]["outcome"] == "planned" {
            assert!(r["outcome"]["goal"]["alternatives"].is_array(), "{r}");
        }
        assert!(
            r["outcome"].get("plan_time_s").is_none(),
            "timings apart: {r}"
        );
    }
    assert_eq!(doc["summary"]["success"], successes);
    assert_eq!(
        doc["timing"]["problems"].as_array().unwrap().len(),
        expected
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A set-based prediction (`occupancySet`): every occupancy is an obstacle of its own over
/// its time interval (an exact step: half a step either side), a non-convex polygon by its
/// convex hull (worked out by hand here), and the set is not listed as not imported.
#[test]
fn commonroad_occupancy_sets_are_obstacles_over_their_times() {
    let dir = std::env::temp_dir().join(format!("primo-occupancy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let point = |x: f64, y: f64| format!("<point><x>{x}</x><y>{y}</y></point>");
    let l_shape: String = [
        (40.0, -1.0),
        (45.0, -1.0),
        (45.0, 0.0),
        (41.0, 0.0),
        (41.0, 2.0),
        (40.0, 2.0),
    ]
    .iter()
    .map(|&(x, y)| point(x, y))
    .collect();
    let text = format!(
        r#"<commonRoad commonRoadVersion="2020a" benchmarkID="X" timeStepSize="0.1">
<dynamicObstacle id="7"><type>car</type>
<shape><rectangle><length>4</length><width>2</width></rectangle></shape>
<initialState><position>{p0}</position><orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>
<occupancySet>
<occupancy><shape><polygon>{l_shape}</polygon></shape><time><intervalStart>0</intervalStart><intervalEnd>10</intervalEnd></time></occupancy>
<occupancy><shape><rectangle><length>4</length><width>2</width><orientation>0</orientation><center>{c}</center></rectangle></shape><time><exact>15</exact></time></occupancy>
<occupancy><shape><rectangle><length>4</length><width>2</width><orientation>0</orientation><center>{c}</center></rectangle><rectangle><length>4</length><width>2</width><orientation>0</orientation><center><x>70</x><y>0</y></center></rectangle></shape><time><exact>20</exact></time></occupancy>
</occupancySet></dynamicObstacle>
<planningProblem id="1"><initialState><position>{p0}</position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>10</exact></velocity><yawRate><exact>0</exact></yawRate><slipAngle><exact>0</exact></slipAngle></initialState>
<goalState><time><intervalStart>20</intervalStart><intervalEnd>30</intervalEnd></time></goalState></planningProblem>
</commonRoad>"#,
        p0 = point(100.0, 50.0),
        c = "<x>60</x><y>0</y>",
    );
    let file = dir.join("occupancy.xml");
    std::fs::write(&file, text).unwrap();
    let sc = commonroad::import(&file, None, None, &lib()).unwrap();
    let find = |id: &str| {
        sc.obstacles
            .iter()
            .find(|o| o.id() == id)
            .unwrap_or_else(|| panic!("{id}"))
    };
    // The L (not convex) as convex pieces that cover exactly it: their areas sum to the L's
    // (7 m^2), their corners are the L's, each holds the same time interval.
    let area = |p: &[[f64; 2]]| {
        (0..p.len())
            .map(|i| {
                let (a, b) = (p[i], p[(i + 1) % p.len()]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    };
    let l_corners = [
        [40.0, -1.0],
        [45.0, -1.0],
        [45.0, 0.0],
        [41.0, 0.0],
        [41.0, 2.0],
        [40.0, 2.0],
    ];
    let pieces: Vec<&Obstacle> = sc
        .obstacles
        .iter()
        .filter(|o| o.id() == "car 7 occupancy 0" || o.id().starts_with("car 7 occupancy 0 piece "))
        .collect();
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    let mut total = 0.0;
    for o in pieces {
        match o {
            Obstacle::Polygon {
                points, trajectory, ..
            } => {
                assert!(primo::scenario::is_convex(points), "{points:?}");
                assert!(points.iter().all(|q| l_corners.contains(q)), "{points:?}");
                total += area(points);
                assert_eq!(trajectory.first().unwrap()[0], 0.0);
                assert!((trajectory.last().unwrap()[0] - 1.0).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }
    assert!((total - 7.0).abs() < 1e-9, "{total}");
    // A shape group: every member, over the same interval.
    for id in ["car 7 occupancy 2", "car 7 occupancy 2 part 2"] {
        match find(id) {
            Obstacle::Box { trajectory, .. } => {
                assert!((trajectory[0][0] - 1.95).abs() < 1e-9);
                assert!((trajectory[1][0] - 2.05).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }
    match find("car 7 occupancy 1") {
        Obstacle::Box {
            center, trajectory, ..
        } => {
            assert_eq!(*center, [60.0, 0.0]);
            assert!((trajectory[0][0] - 1.45).abs() < 1e-9);
            assert!((trajectory[1][0] - 1.55).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    let unsupported = &sc.source.as_ref().unwrap().unsupported;
    assert!(
        !unsupported.iter().any(|u| u.contains("occupancySet")),
        "{unsupported:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The wide search: its first stage is the default import's candidates, in order; its second
/// stage adds others only (none of the first), every one ending within the goal's time
/// interval (or at the search's shortest plan) and within reach: the path through its targets
/// no longer than the start speed and CommonRoad's vehicle limit cover in its duration
/// (computed here from the written candidates).
#[test]
fn the_wide_search_adds_a_second_stage_within_reach() {
    use primo::import::commonroad::{Search, EGO_ACCEL, MAX_IMPORT_CANDIDATES};
    let lib = lib();
    let file = root().join("data/commonroad/USA_US101-3_3_T-1.xml.gz");
    let narrow = commonroad::import(&file, None, None, &lib).unwrap();
    let wide = commonroad::import_with(&file, None, None, Search::Wide, &lib).unwrap();
    let (n, w) = (narrow.select.unwrap(), wide.select.clone().unwrap());
    let first: Vec<_> = w.candidates.iter().filter(|c| c.stage == 0).collect();
    assert_eq!(first.len(), n.candidates.len());
    for (a, b) in first.iter().zip(&n.candidates) {
        assert_eq!(*a, b);
    }
    let second: Vec<_> = w.candidates.iter().filter(|c| c.stage == 1).collect();
    assert!(!second.is_empty() && w.candidates.len() <= MAX_IMPORT_CANDIDATES);
    let time = wide.goal[0].time.unwrap();
    let (p0, v0) = ([wide.start.x, wide.start.y], wide.start.speed);
    for c in &second {
        assert!(!n.candidates.contains(c), "{c:?}");
        let total: f64 = c.durations.iter().map(|d| d[0]).sum();
        assert!(
            (total >= time[0] - 1e-9 && total <= time[1] + 1e-9) || (total - 1.0).abs() < 1e-9,
            "{total} s against {time:?}"
        );
        let targets = c.targets.as_ref().unwrap();
        let mut at = p0;
        let mut length = 0.0;
        for t in targets {
            length += (t[0] - at[0]).hypot(t[1] - at[1]);
            at = *t;
        }
        assert!(length <= v0 * total + 0.5 * EGO_ACCEL * total * total + 1e-9);
    }
    // And the selection plans them only when the first stage has no accepted candidate.
    let planner = primo::plan::planner::Planner::new(lib);
    let sel = planner.select(&wide).unwrap();
    let accepted_first = sel
        .ranking
        .iter()
        .any(|r| r.cost().is_some() && w.candidates[r.index].stage == 0);
    for r in &sel.ranking {
        let planned = !matches!(r.outcome, primo::plan::planner::Outcome::NotPlanned { .. });
        if w.candidates[r.index].stage == 1 {
            assert_eq!(planned, !accepted_first, "candidate {}", r.index);
        } else {
            assert!(planned);
        }
    }
}

/// A goal without a position is proposed stops (stage 1, planned only when no stage-0
/// candidate is accepted): lane keeping to the point straight on (no lanelets here) at the
/// distances `v^2 / (2 a)` for the import's two decelerations (4.8 and 9.2 m/s^2 at 10 m/s:
/// 10.42 m and 5.43 m), each standing there till the goal time. With a wall 15.5 m ahead the
/// proposal seen from the start (25 m in 2.5 s) hits it and the stop wins: a plan that never
/// steps backwards (the checker's `backwards`, positions alone) and ends before the wall. A
/// goal with a position gets no stop, nor does a standing start (a stop there has no length).
/// A standing sample is written to the CommonRoad solution
/// at 1e-9 m/s along its heading, every other state bit for bit.
#[test]
fn a_goal_without_a_position_is_proposed_stops() {
    let dir = std::env::temp_dir().join(format!("primo-stops-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let point = |x: f64, y: f64| format!("<point><x>{x}</x><y>{y}</y></point>");
    let h: f64 = 0.5;
    let (c, s) = (h.cos(), h.sin());
    let at = |d: f64| [100.0 + d * c, 50.0 + d * s];
    let file = |speed: f64, goal_position: Option<[f64; 2]>| {
        let wall = at(16.0);
        let text = format!(
            r#"<commonRoad commonRoadVersion="2020a" benchmarkID="X" timeStepSize="0.1">
<staticObstacle id="9"><type>parkedVehicle</type>
<shape><rectangle><length>1</length><width>8</width></rectangle></shape>
<initialState><position>{w}</position><orientation><exact>{h}</exact></orientation><time><exact>0</exact></time></initialState>
</staticObstacle>
<planningProblem id="1"><initialState><position>{p0}</position><orientation><exact>{h}</exact></orientation><time><exact>0</exact></time><velocity><exact>{speed}</exact></velocity><yawRate><exact>0</exact></yawRate><slipAngle><exact>0</exact></slipAngle></initialState>
<goalState><time><intervalStart>24</intervalStart><intervalEnd>26</intervalEnd></time>{g}</goalState></planningProblem>
</commonRoad>"#,
            w = point(wall[0], wall[1]),
            p0 = point(100.0, 50.0),
            g = match goal_position {
                Some(q) => format!(
                    "<position><circle><radius>2</radius><center><x>{}</x><y>{}</y></center></circle></position>",
                    q[0], q[1]
                ),
                None => String::new(),
            },
        );
        let f = dir.join(format!("stops_{speed}_{}.xml", goal_position.is_some()));
        std::fs::write(&f, text).unwrap();
        f
    };
    let lib = lib();
    let sc = commonroad::import(&file(10.0, None), None, None, &lib).unwrap();
    assert!(sc.limits.unwrap().forward, "an import keeps plans forwards");
    let cands = &sc.select.as_ref().expect("a selection").candidates;
    let stops: Vec<_> = cands.iter().filter(|k| k.stage == 1).collect();
    assert_eq!(stops.len(), 2, "{cands:?}");
    for (k, decel) in stops.iter().zip([4.8, 9.2]) {
        assert!(k.primitives.iter().all(|p| p == "lane_keep_low"), "{k:?}");
        let want = at(100.0 / (2.0 * decel));
        for t in k.targets.as_ref().unwrap() {
            assert!(
                (t[0] - want[0]).hypot(t[1] - want[1]) < 1e-9,
                "{t:?} vs {want:?}"
            );
        }
        let total: f64 = k.durations.iter().map(|d| d[0]).sum();
        assert!((total - 2.5).abs() < 1e-9, "{total}");
    }
    let sel = primo::plan::planner::Planner::new(lib.clone())
        .select(&sc)
        .unwrap();
    let best = &sel.ranking[sel.best.expect("a stop is accepted")];
    assert_eq!(cands[best.index].stage, 1, "{:?}", best.sequence);
    let p = best.plan().unwrap();
    let pts: Vec<[f64; 2]> = p.samples.iter().map(|q| [q.x, q.y]).collect();
    let (back, _) = primo::plan::check::backwards(&pts, 0.1, [10.0 * c, 10.0 * s], h);
    assert!(back <= primo::plan::check::BACKWARDS_TOL, "{back}");
    let end = pts.last().unwrap();
    let along = (end[0] - 100.0) * c + (end[1] - 50.0) * s;
    assert!(along + 2.254 < 15.5, "the front {} m ahead", along + 2.254);

    let with_goal = commonroad::import(&file(10.0, Some(at(-20.0))), None, None, &lib).unwrap();
    let none = with_goal
        .select
        .as_ref()
        .map_or(0, |k| k.candidates.iter().filter(|k| k.stage == 1).count());
    assert_eq!(none, 0);

    // A standing start (towards a goal 8 m ahead): the initial state is written along the
    // start heading.
    let standing = commonroad::import(&file(0.0, Some(at(8.0))), None, None, &lib).unwrap();
    let (p, proposed) = plan_import(&standing, &lib);
    let xml = primo::output::commonroad::solution(&proposed, &p, 0.001).unwrap();
    let states: Vec<[f64; 2]> = pm_states(&xml).iter().map(|q| [q[2], q[3]]).collect();
    assert_eq!(states.len(), p.samples.len());
    let mut standing_samples = 0;
    for (st, q) in states.iter().zip(&p.samples) {
        if q.vx.hypot(q.vy) <= primo::plan::join::STANDING {
            standing_samples += 1;
            let want = [1e-9 * q.heading.cos(), 1e-9 * q.heading.sin()];
            assert!(
                (st[0] - want[0]).abs() < 1e-24 && (st[1] - want[1]).abs() < 1e-24,
                "{st:?}"
            );
        } else {
            assert_eq!(*st, [q.vx, q.vy]);
        }
    }
    assert!(standing_samples > 0);
    assert!((p.samples[0].heading - h).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).ok();
}
