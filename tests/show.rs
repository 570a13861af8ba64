//! `primo show` (issue 17): a type's figures are its library file's (read here with the TOML
//! parser alone), the band of sampled regenerations has the spread the learned distribution of
//! `s` gives in closed form (a primitive is affine in `s`), the picture draws every
//! demonstration the type was learned from (counted from the demonstration file) and marks the
//! chosen J between the J-th and the next singular value, and a missing demonstration file is
//! said while the rest is drawn.

use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::model::regen::{self, Request};
use primo::output::show;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primo-show-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `primo ARGS` in the repository: exit status, stdout, stderr.
fn primo(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        err,
    )
}

fn file(id: &str) -> toml::Value {
    let text = std::fs::read_to_string(Path::new(ROOT).join("library").join(format!("{id}.toml")))
        .unwrap();
    toml::from_str(&text).unwrap()
}

fn floats(v: &toml::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_float().unwrap())
        .collect()
}

#[test]
fn show_lists_every_type_with_its_files_figures() {
    let (status, out, _) = primo(&["show", "--json"]);
    assert_eq!(status, Some(0));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let types = v["types"].as_array().unwrap();
    let mut files: Vec<String> = std::fs::read_dir(Path::new(ROOT).join("library"))
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    files.sort();
    let ids: Vec<&str> = types.iter().map(|t| t["id"].as_str().unwrap()).collect();
    assert_eq!(ids, files);
    for t in types {
        let f = file(t["id"].as_str().unwrap());
        assert_eq!(t["j"], f["learning"]["j"].as_integer().unwrap());
        let q = f["shape"]["s_x"].as_array().unwrap().len();
        assert_eq!(t["q"], q);
        assert_eq!(q, f["learning"]["segments"].as_array().unwrap().len());
        assert_eq!(
            t["kernels"],
            f["model"]["centres"].as_array().unwrap().len()
        );
        assert_eq!(
            t["duration"].as_f64().unwrap(),
            f["nominal"]["duration"].as_float().unwrap()
        );
        for key in [
            "duration_range",
            "speed0_range",
            "goal",
            "goal_x_range",
            "goal_y_range",
            "v0",
        ] {
            let ours = if key == "speed0_range" {
                &t["speed_range"]
            } else {
                &t[key]
            };
            let mine: Vec<f64> = ours
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert_eq!(mine, floats(&f["nominal"][key]), "{key}");
        }
        assert_eq!(
            t["singular_values"][0]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect::<Vec<_>>(),
            floats(&f["shape"]["singular_values_x"])
        );
    }
    // The text form names every type too.
    let (status, text, _) = primo(&["show"]);
    assert_eq!(status, Some(0));
    for id in &files {
        assert!(text.contains(id.as_str()), "{id} missing:\n{text}");
    }
}

/// A primitive's positions are affine in `s` (the forcing is linear in it, the integrator
/// linear), so with `s ~ N(m, C)` the position at a time has the standard deviation
/// `sqrt(g' C g)`, `g_j` the change of that position when `s_j` grows by 1. The band's
/// sampled spread and mean must agree with that to sampling accuracy.
#[test]
fn the_band_has_the_spread_of_the_learned_distribution() {
    let lib = Library::load(&Path::new(ROOT).join("library")).unwrap();
    let integrator = Integrator::default();
    for id in ["lane_change_left", "turn_left"] {
        let ty = lib.get(id).unwrap();
        let n = 2000;
        let demos = show::Demos::of(ty, Path::new("none"), Err("not read".into()), true);
        let s = show::shown(ty, demos, 5, n).unwrap();
        let nominal = Request::nominal(ty);
        let t = s.mean.t.clone();
        let base = regen::regenerate(ty, &nominal, &t, &integrator).unwrap();
        let j = ty.j();
        let mut worst: f64 = 0.0;
        for (a, cov) in [&ty.shape.s_cov_x, &ty.shape.s_cov_y]
            .into_iter()
            .enumerate()
        {
            let g: Vec<Vec<f64>> = (0..j)
                .map(|k| {
                    let mut r = nominal.clone();
                    let sv = if a == 0 { &mut r.s_x } else { &mut r.s_y };
                    sv[k] += 1.0;
                    let moved = regen::regenerate(ty, &r, &t, &integrator).unwrap();
                    moved.p[a]
                        .iter()
                        .zip(&base.p[a])
                        .map(|(m, b)| m - b)
                        .collect()
                })
                .collect();
            for i in 0..t.len() {
                let var: f64 = (0..j)
                    .flat_map(|r| (0..j).map(move |c| (r, c)))
                    .map(|(r, c)| g[r][i] * cov[r][c] * g[c][i])
                    .sum();
                let sd = var.max(0.0).sqrt();
                let [mean, sampled] = &s.band[a];
                // The sample mean is within 5 standard errors of the nominal regeneration.
                assert!(
                    (mean[i] - base.p[a][i]).abs() <= 5.0 * sd / (n as f64).sqrt() + 1e-9,
                    "{id} axis {a} t = {}: mean {} vs {}",
                    t[i],
                    mean[i],
                    base.p[a][i]
                );
                if sd > 1e-3 {
                    let rel = (sampled[i] - sd).abs() / sd;
                    worst = worst.max(rel);
                    // The standard error of a standard deviation from 2,000 samples is 1.6 %.
                    assert!(
                        rel < 0.1,
                        "{id} axis {a} t = {}: sampled sd {} vs {sd}",
                        t[i],
                        sampled[i]
                    );
                }
            }
        }
        assert!(worst > 0.0, "{id}: no spread to compare");
    }
}

/// The demonstrations are drawn in the frame the type was learned in: each starts at the
/// origin and ends within the goal ranges its library file records (learned from the same
/// demonstrations in that frame).
#[test]
fn the_demonstrations_are_drawn_in_the_learned_frame() {
    let lib = Library::load(&Path::new(ROOT).join("library")).unwrap();
    for id in ["lane_change_left", "turn_left", "lane_keep"] {
        let ty = lib.get(id).unwrap();
        let f = file(id);
        let path = ty.demos_path(&lib.dir);
        let read = primo::learn::demo::read_file(&path).map_err(|e| e.to_string());
        let demos = show::Demos::of(ty, &path, read, true);
        assert_eq!(demos.drawn, ty.q(), "{id}");
        let gx = floats(&f["nominal"]["goal_x_range"]);
        let gy = floats(&f["nominal"]["goal_y_range"]);
        for d in &demos.prepared {
            assert!(
                d.p[0][0].abs() < 1e-9 && d.p[1][0].abs() < 1e-9,
                "{id} {}",
                d.id
            );
            let (x, y) = (d.goal[0], d.goal[1]);
            assert!(
                x >= gx[0] - 1e-9 && x <= gx[1] + 1e-9 && y >= gy[0] - 1e-9 && y <= gy[1] + 1e-9,
                "{id} {}: ends at ({x}, {y}), the goal ranges are {gx:?} {gy:?}",
                d.id
            );
        }
    }
}

fn count(hay: &str, needle: &str) -> usize {
    hay.matches(needle).count()
}

#[test]
fn the_picture_draws_every_learned_demonstration_and_marks_the_chosen_j() {
    let dir = tmp("picture");
    let svg = dir.join("lc.svg");
    let (status, out, _) = primo(&[
        "show",
        "lane_change_left",
        "--svg",
        svg.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(status, Some(0));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let f = file("lane_change_left");
    let learned: Vec<&str> = f["learning"]["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    // The demonstration file's segments (its first column), those the type was learned from.
    let csv = std::fs::read_to_string(Path::new(ROOT).join("library/demos/lane_change_left.csv"))
        .unwrap();
    let mut segments: Vec<&str> = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .filter(|s| learned.contains(s))
        .collect();
    segments.dedup();
    assert_eq!(segments.len(), learned.len());
    assert_eq!(v["demos"]["drawn"], learned.len());
    let text = std::fs::read_to_string(&svg).unwrap();
    let demos = text
        .split(r#"<g id="demonstrations">"#)
        .nth(1)
        .unwrap()
        .split(r#"<g id="sampled">"#)
        .next()
        .unwrap();
    assert_eq!(count(demos, "<polyline"), learned.len());
    for s in &learned {
        assert!(demos.contains(&format!("<title>{s}</title>")), "{s}");
    }
    let j = f["learning"]["j"].as_integer().unwrap() as usize;
    for a in ["x", "y"] {
        assert!(text.contains(&format!("<title>phi_{j} {a}</title>")));
        assert!(!text.contains(&format!("<title>phi_{} {a}</title>", j + 1)));
    }
    // The J marker lies between the J-th and the (J+1)-th singular value's point.
    let cx = |k: usize| -> f64 {
        let tip = format!("<title>sigma_{k} x = ");
        let at = text.find(&tip).unwrap();
        let head = &text[..at];
        let c = head.rfind("cx=\"").unwrap() + 4;
        head[c..c + head[c..].find('"').unwrap()].parse().unwrap()
    };
    let line = text.split(r#"<line id="chosen-j" x1=""#).nth(1).unwrap();
    let x: f64 = line[..line.find('"').unwrap()].parse().unwrap();
    assert!(
        cx(j) < x && x < cx(j + 1),
        "{} < {x} < {}",
        cx(j),
        cx(j + 1)
    );
    // The figures' line names Q and J.
    assert!(text.contains(&format!(
        "J = {j} basis shapes; learned from Q = {} demonstrations",
        learned.len()
    )));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_demonstration_file_is_said_and_the_rest_is_drawn() {
    let dir = tmp("missing");
    let svg = dir.join("t.svg");
    let (status, out, err) = primo(&[
        "show",
        "turn_left",
        "--demos",
        "nothere.csv",
        "--svg",
        svg.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(status, Some(0), "{err}");
    assert!(
        err.contains("demonstrations not drawn: nothere.csv"),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["demos"]["missing"]
        .as_str()
        .unwrap()
        .contains("nothere.csv"));
    assert_eq!(v["demos"]["drawn"], 0);
    let text = std::fs::read_to_string(&svg).unwrap();
    for id in ["mean", "sampled", "band-x", "band-y", "basis", "spectrum"] {
        assert!(text.contains(&format!(r#"<g id="{id}">"#)), "{id}");
    }
    assert!(text.contains("nothere.csv"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn show_refuses_what_it_cannot_show() {
    let (status, out, _) = primo(&["show", "lane_change_up", "--json"]);
    assert_eq!(status, Some(2));
    assert!(out.contains("\"kind\":\"input\""), "{out}");
    assert!(
        out.contains("lane_change_left"),
        "the known types are named: {out}"
    );
    let (status, _, err) = primo(&["show", "--svg", "x.svg"]);
    assert_eq!(status, Some(2));
    assert!(err.contains("need a type"), "{err}");
    assert!(!Path::new(ROOT).join("x.svg").exists());
    let (status, _, _) = primo(&["show", "lane_keep", "--svg", "/nonexistent/dir/x.svg"]);
    assert_eq!(status, Some(4));
}
