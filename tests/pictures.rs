//! `plan --svg`'s picture read back as XML: the title names the scenario and the verdict, the
//! layers are groups with their ids, the footprint is drawn once a second (counted from the
//! plan's duration, not from the picture code), tick labels are round numbers, `--svg-layers`
//! leaves layers out, and a run without a plan (exit 3) writes the picture alone, with the
//! blocking obstacle.

use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primo-pictures-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn primo(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    (out.status.code(), err)
}

/// The ids of the groups, the title's texts, and the number of polygons whose tooltip starts
/// with `tip`.
fn read(svg: &str, tip: &str) -> (Vec<String>, Vec<String>, usize) {
    let doc = roxmltree::Document::parse(svg).expect("the picture is XML");
    let ids = doc
        .descendants()
        .filter(|n| n.has_tag_name("g"))
        .filter_map(|n| n.attribute("id").map(String::from))
        .collect();
    let title = doc
        .descendants()
        .find(|n| n.attribute("id") == Some("title"))
        .map(|g| {
            g.children()
                .filter(|t| t.has_tag_name("text"))
                .filter_map(|t| t.text().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let count = doc
        .descendants()
        .filter(|n| n.has_tag_name("polygon"))
        .filter(|n| {
            n.children()
                .any(|t| t.has_tag_name("title") && t.text().is_some_and(|s| s.starts_with(tip)))
        })
        .count();
    (ids, title, count)
}

#[test]
fn the_plan_figure_explains_itself() {
    let d = tmp("figure");
    let scenario = format!("{ROOT}/scenarios/parked_car.toml");
    let (code, err) = primo(
        &d,
        &[
            "plan",
            &scenario,
            "--svg",
            "p.svg",
            "--out",
            "p.csv",
            "--library",
            &format!("{ROOT}/library"),
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    let svg = std::fs::read_to_string(d.join("p.svg")).unwrap();
    let (ids, title, footprints) = read(&svg, "ego at t = ");
    assert_eq!(title[0], "parked_car.toml");
    assert!(title[1].starts_with("complies"), "{title:?}");
    assert!(
        title.iter().any(|t| t.contains("accel 3 m/s^2")),
        "{title:?}"
    );
    for layer in [
        "boundaries",
        "obstacles",
        "unoptimised",
        "path",
        "footprints",
        "targets",
        "start",
        "legend",
    ] {
        assert!(ids.iter().any(|i| i == layer), "{layer}: {ids:?}");
    }
    // One footprint a second from 0 to the end, counted from the plan's samples.
    let csv = std::fs::read_to_string(d.join("p.csv")).unwrap();
    let t_end: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let expected = t_end.floor() as usize + 1 + usize::from(t_end - t_end.floor() > 0.25);
    assert_eq!(footprints, expected, "t_end {t_end}");
    // Every tick label is a round number: a multiple of 1, 2 or 5 times a power of ten.
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let labels: Vec<f64> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text") && n.attribute("font-size") == Some("11"))
        .filter_map(|n| n.text()?.parse().ok())
        .collect();
    assert!(labels.len() > 20, "{labels:?}");
    for v in labels {
        let round = [1.0, 2.0, 5.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01]
            .iter()
            .any(|m: &f64| ((v / m).round() * m - v).abs() < 1e-9 && (v / m).round().abs() < 1e4);
        assert!(round, "tick {v}");
    }

    // --svg-layers: only the path and the start.
    let (code, err) = primo(
        &d,
        &[
            "plan",
            &scenario,
            "--svg",
            "q.svg",
            "--svg-layers",
            "path,start",
            "--library",
            &format!("{ROOT}/library"),
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    let (ids, _, footprints) = read(
        &std::fs::read_to_string(d.join("q.svg")).unwrap(),
        "ego at t = ",
    );
    assert!(ids.iter().any(|i| i == "path") && ids.iter().any(|i| i == "start"));
    for gone in [
        "footprints",
        "obstacles",
        "boundaries",
        "targets",
        "unoptimised",
    ] {
        assert!(!ids.iter().any(|i| i == gone), "{gone}: {ids:?}");
    }
    assert_eq!(footprints, 0);
    // An unknown layer: an input error before planning, nothing written.
    let (code, err) = primo(
        &d,
        &[
            "plan",
            &scenario,
            "--svg",
            "r.svg",
            "--svg-layers",
            "path,cars",
            "--library",
            &format!("{ROOT}/library"),
        ],
    );
    assert_eq!(code, Some(2));
    assert!(
        err.contains("no layer \"cars\"") && err.contains("footprints"),
        "{err}"
    );
    assert!(!d.join("r.svg").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_run_without_a_plan_still_draws_the_picture() {
    let d = tmp("blocked");
    let scenario = format!("{ROOT}/scenarios/blocked_lane.toml");
    let (code, err) = primo(
        &d,
        &[
            "plan",
            &scenario,
            "--svg",
            "b.svg",
            "--out",
            "b.csv",
            "--library",
            &format!("{ROOT}/library"),
        ],
    );
    assert_eq!(code, Some(3), "{err}");
    assert!(!d.join("b.csv").exists(), "the samples are not written");
    let svg = std::fs::read_to_string(d.join("b.svg")).unwrap();
    let (ids, title, _) = read(&svg, "");
    assert!(
        title[1].starts_with("no plan: ") && title.join(" ").contains("stopped_car"),
        "{title:?}"
    );
    assert!(ids.iter().any(|i| i == "blocking"), "{ids:?}");
    let (_, _, blocking) = read(&svg, "stopped_car blocks at t = ");
    assert_eq!(blocking, 1);
    let _ = std::fs::remove_dir_all(&d);
}

/// Ids that XML must escape or cannot hold (quotes, `&`, `<`, a control character) still give
/// a well-formed picture, and a plan that ends between whole seconds (2.7 s) labels its last
/// obstacle pose 2.7, not 3.
#[test]
fn odd_ids_and_a_fractional_end_make_a_well_formed_picture() {
    let d = tmp("odd");
    let toml = format!(
        r#"library = "{ROOT}/library"
dt = 0.1

[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 10.0

[[sequence]]
primitive = "lane_keep_high"
duration = 2.7
target = [27.0, 0.0]

[[obstacles]]
shape = "box"
id = "a\"&<b\u0001"
center = [0.0, 0.0]
size = [4.0, 1.8]
trajectory = [[0.0, 10.0, 6.0, 0.0], [2.7, 37.0, 6.0, 0.0]]
"#
    );
    std::fs::write(d.join("odd.toml"), toml).unwrap();
    // Exit 0 or 1 (the target may be missed): the picture is written either way.
    let (code, err) = primo(&d, &["plan", "odd.toml", "--svg", "o.svg"]);
    assert!(matches!(code, Some(0 | 1)), "{err}");
    let svg = std::fs::read_to_string(d.join("o.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed");
    let tips: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("title"))
        .filter_map(|n| n.text())
        .collect();
    assert!(
        tips.iter().any(|t| t.starts_with("a\"&<b at t = 2.7 s")),
        "{tips:?}"
    );
    let labels: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text") && n.attribute("font-size") == Some("9"))
        .filter_map(|n| n.text())
        .collect();
    assert!(
        labels.contains(&"2.7") && labels.contains(&"2"),
        "{labels:?}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The pictures README.md shows are what `scripts/pictures.sh` writes today: regenerating them
/// leaves `git status` clean (the plans and their pictures are functions of their requests).
#[test]
fn the_committed_pictures_are_what_the_script_draws() {
    let d = tmp("committed");
    let out = Command::new("bash")
        .arg(format!("{ROOT}/scripts/pictures.sh"))
        .arg(&d)
        .env("PRIMO", env!("CARGO_BIN_EXE_primo"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let committed = Path::new(ROOT).join("docs/pictures");
    let mut names: Vec<String> = std::fs::read_dir(&committed)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut drawn: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    drawn.sort();
    assert_eq!(names, drawn);
    for n in &names {
        let a = std::fs::read(committed.join(n)).unwrap();
        let b = std::fs::read(d.join(n)).unwrap();
        assert!(
            a == b,
            "docs/pictures/{n} is not what scripts/pictures.sh draws: run it"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `--html` embeds the plan's own samples (the `--out` file of the same run, to the page's
/// millimetre) and every obstacle, and an obstacle id that would end the page's script
/// (`</script>`) stays inside its JSON string. The page in a browser: scripts/html/check.sh.
#[test]
fn the_html_page_holds_the_plans_samples_and_cannot_be_broken_by_an_id() {
    let d = tmp("html");
    let text = std::fs::read_to_string(format!("{ROOT}/scenarios/parked_car.toml"))
        .unwrap()
        .replace("id = \"parked_car\"", "id = \"car</script><b>x\"")
        .replace(
            "library = \"../library\"",
            &format!("library = \"{ROOT}/library\""),
        );
    assert!(text.contains("car</script>"));
    std::fs::write(d.join("s.toml"), text).unwrap();
    let (code, err) = primo(
        &d,
        &["plan", "s.toml", "--html", "p.html", "--out", "p.csv"],
    );
    assert_eq!(code, Some(0), "{err}");
    let page = std::fs::read_to_string(d.join("p.html")).unwrap();
    // Two scripts, two ends: the id did not end one.
    assert_eq!(page.matches("</script>").count(), 2);
    let data = page
        .split(r#"<script id="data" type="application/json">"#)
        .nth(1)
        .unwrap()
        .split("</script>")
        .next()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(data).unwrap();
    assert_eq!(v["obstacles"][0]["id"], "car</script><b>x");
    let csv = std::fs::read_to_string(d.join("p.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let xs = v["x"].as_array().unwrap();
    assert_eq!(xs.len(), rows.len());
    for (r, x) in rows.iter().zip(xs) {
        assert!(
            (r[1] - x.as_f64().unwrap()).abs() <= 5e-4,
            "{} vs {x}",
            r[1]
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}
