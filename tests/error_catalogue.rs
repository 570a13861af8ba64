//! docs/errors.md is the catalogue of every error a user can get: this test makes the input
//! each entry describes, runs the command, and requires every line of the entry's message block
//! on stderr, the entry's exit status, no file written and, with `--json`, one JSON error
//! document of the entry's kind on stdout, so the page and the code cannot drift apart. Every
//! entry must have a trigger here and every trigger an entry.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The scenario docs/errors.md shows, line for line.
const BASE: &str = r#"library = "lib"
dt = 0.1

[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 12.0

[[sequence]]
primitive = "lane_change_left"
duration = 4.0
target = [48.0, 3.5]

[[sequence]]
primitive = "lane_keep_high"
duration = 2.0
target = [72.0, 3.5]

[limits]
accel = 3.0

[[obstacles]]
id = "parked_car"
shape = "box"
center = [90.0, 3.5]
size = [4.6, 1.9]
"#;

/// One catalogue entry: its message block, exit status and JSON error kind.
struct Entry {
    block: Vec<String>,
    status: i32,
    kind: String,
}

/// The catalogue: entry id -> its message block, and the status and kind its line
/// "Exit status N, kind `K`." states (without one: 2, `input`, as the page's introduction says).
fn catalogue() -> BTreeMap<String, Entry> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("docs/errors.md")).unwrap();
    let mut out = BTreeMap::new();
    for part in text.split("\n### `").skip(1) {
        let (id, rest) = part.split_once("`\n").expect("an entry heading ### `id`");
        let body = rest.split("\n## ").next().unwrap();
        let block: Vec<String> = body
            .lines()
            .skip_while(|l| *l != "```text")
            .skip(1)
            .take_while(|l| *l != "```")
            .map(String::from)
            .collect();
        assert!(!block.is_empty(), "entry {id} has no message block");
        let (status, kind) = match body.lines().find_map(|l| l.strip_prefix("Exit status ")) {
            None => (2, "input".to_string()),
            Some(r) => {
                let (n, k) = r
                    .split_once(", kind `")
                    .unwrap_or_else(|| panic!("{id}: `Exit status N, kind `K`.`, got {r:?}"));
                (n.parse().unwrap(), k.split('`').next().unwrap().to_string())
            }
        };
        let e = Entry {
            block,
            status,
            kind,
        };
        assert!(out.insert(id.to_string(), e).is_none(), "entry {id} twice");
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

/// A fresh directory with the shipped library as `lib/`.
fn workdir(id: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primo-catalogue-{}-{id}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    copy_dir(&Path::new(ROOT).join("library"), &d.join("lib"));
    d
}

fn edited(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from:?} is not in the base scenario");
    BASE.replacen(from, to, 1)
}

fn lib_edit(dir: &Path, file: &str, from: &str, to: &str) {
    let p = dir.join("lib").join(file);
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains(from));
    std::fs::write(&p, t.replacen(from, to, 1)).unwrap();
}

/// The shipped lane_change_right demonstrations and one segment with a tracking jump.
fn spiking_demos() -> String {
    let mut t =
        std::fs::read_to_string(Path::new(ROOT).join("library/demos/lane_change_right.csv"))
            .unwrap();
    let first = t.lines().next().unwrap().to_string();
    let header: Vec<&str> = first.split(',').collect();
    assert!(t.ends_with('\n'));
    for k in 0..=50 {
        let tt = k as f64 * 0.1;
        let y = if (20..22).contains(&k) { 3.0 } else { 0.0 };
        let row: Vec<String> = header
            .iter()
            .map(|c| match *c {
                "segment_id" => "spike".to_string(),
                "t" => format!("{tt}"),
                "x" => format!("{}", 10.0 * tt),
                "y" => format!("{y}"),
                _ => "0".to_string(),
            })
            .collect();
        t.push_str(&row.join(","));
        t.push('\n');
    }
    t
}

/// Makes the input of entry `id` in `dir` and returns the arguments of the command.
fn setup(id: &str, dir: &Path) -> Vec<String> {
    let w = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    let plan = || vec!["plan".to_string(), "scenario.toml".to_string()];
    let learn = |demos: &str| {
        ["learn", "--demos", demos, "--type", "x", "--out", "x.toml"]
            .map(String::from)
            .to_vec()
    };
    w("scenario.toml", BASE);
    let args: Vec<&str> = match id {
        "malformed-toml" => return edit_plan(dir, "[start]", "[start"),
        "wrong-type" => return edit_plan(dir, "speed = 12.0", "speed = \"fast\""),
        "unknown-key" => return edit_plan(dir, "speed = 12.0", "speed = 12.0\nsped = 3"),
        "missing-key" => return edit_plan(dir, "speed = 12.0\n", ""),
        "unknown-primitive" => return edit_plan(dir, "\"lane_keep_high\"", "\"lane_keep_fast\""),
        "not-finite" => return edit_plan(dir, "speed = 12.0", "speed = nan"),
        "infinite-target" => return edit_plan(dir, "[48.0, 3.5]", "[inf, 3.5]"),
        "coordinate-out-of-range" => return edit_plan(dir, "x = 0.0", "x = 1e12"),
        "duration-zero" => return edit_plan(dir, "duration = 4.0", "duration = 0.0"),
        "duration-negative" => return edit_plan(dir, "duration = 4.0", "duration = -2.0"),
        "duration-absurd" => return edit_plan(dir, "duration = 4.0", "duration = 1e6"),
        "duration-rounds-to-zero" => return edit_plan(dir, "duration = 4.0", "duration = 0.04"),
        "zero-length-segment" => return edit_plan(dir, "[48.0, 3.5]", "[0.0, 0.0]"),
        "limit-not-positive" => return edit_plan(dir, "accel = 3.0", "accel = 0.0"),
        "vehicle-out-of-range" => {
            w(
                "scenario.toml",
                &format!("{BASE}\n[vehicle]\nlength = 4.5\nwidth = 1e9\n"),
            );
            return plan();
        }
        "optimiser-setting" => {
            w(
                "scenario.toml",
                &format!("{BASE}\n[optimiser]\nmargin = 2\n"),
            );
            return plan();
        }
        "work-budget" => {
            w(
                "scenario.toml",
                &format!("{BASE}\n[optimiser]\nmax_solves = 1\n"),
            );
            return plan();
        }
        "time-limit" => {
            w(
                "scenario.toml",
                &format!("{BASE}\n[optimiser]\ntime_limit = 1e-9\n"),
            );
            return plan();
        }
        "obstacle-at-start" => return edit_plan(dir, "[90.0, 3.5]", "[1.0, 0.0]"),
        "infeasible-limit" => return edit_plan(dir, "accel = 3.0", "accel = 0.1"),
        "blocked" => {
            let shipped =
                std::fs::read_to_string(Path::new(ROOT).join("scenarios/blocked_lane.toml"))
                    .unwrap();
            assert!(shipped.contains("library = \"../library\""));
            w(
                "blocked.toml",
                &shipped.replacen("library = \"../library\"", "library = \"lib\"", 1),
            );
            vec!["plan", "blocked.toml"]
        }
        "output-is-directory" => vec!["plan", "scenario.toml", "--svg", "lib"],
        "check-wrong-start" => {
            w("plan.csv", "t,x,y\n0,10,2\n0.1,11.2,2\n0.2,12.4,2\n");
            vec!["check", "plan.csv", "--scenario", "scenario.toml"]
        }
        "check-between-parts" => {
            w("fine.csv", "t,x,y\n0,0,0\n0.01,0.12,0\n0.02,0.24,0\n");
            vec![
                "check",
                "fine.csv",
                "--accel",
                "3",
                "--v0",
                "12,0",
                "--between",
                "--lat",
                "1",
            ]
        }
        "bad-flag" => vec!["plan", "scenario.toml", "--bogus"],
        "drive-rate" => vec!["drive", "scenario.toml", "--hz", "3"],
        "drive-horizon" => vec!["drive", "scenario.toml", "--horizon", "0"],
        "drive-noise" => vec!["drive", "scenario.toml", "--noise-position", "-1"],
        "drive-prediction-horizon" => {
            vec!["drive", "scenario.toml", "--prediction-horizon", "0"]
        }
        "show-without-type" => vec!["show", "--svg", "type.svg"],
        "output-twice" => vec![
            "plan",
            "scenario.toml",
            "--svg",
            "out.svg",
            "--html",
            "out.svg",
        ],
        "unreadable-file" => vec!["plan", "nothere.toml"],
        "library-format" => {
            lib_edit(dir, "lane_keep.toml", "format = 1", "format = 2");
            return plan();
        }
        "library-value" => {
            lib_edit(dir, "lane_keep.toml", "alpha_z = 3.0", "alpha_z = nan");
            return plan();
        }
        "library-empty" => {
            std::fs::create_dir_all(dir.join("empty")).unwrap();
            vec![
                "--library",
                "empty",
                "regen",
                "--type",
                "lane_keep",
                "--out",
                "x.csv",
            ]
        }
        "library-missing" => {
            vec![
                "--library",
                "missing",
                "regen",
                "--type",
                "lane_keep",
                "--out",
                "x.csv",
            ]
        }
        "output-unwritable" => vec!["plan", "scenario.toml", "--out", "nodir/plan.csv"],
        "output-extension" => vec!["plan", "scenario.toml", "--out", "plan.txt"],
        "demo-truncated" => {
            w("demos.csv", "segment_id,t,x,y\na,0,0,0\na,0.1,1\n");
            return learn("demos.csv");
        }
        "demo-missing-columns" => {
            w("demos.csv", "segment_id,t,speed\na,0,1\n");
            return learn("demos.csv");
        }
        "demo-empty" => {
            w("demos.csv", "");
            return learn("demos.csv");
        }
        "demo-not-finite" => {
            w("demos.csv", "segment_id,t,x,y\na,0,0,0\na,0.1,nan,0\n");
            return learn("demos.csv");
        }
        "demo-unreadable" => return learn("nothere.csv"),
        "demo-spike" => {
            w("demos.csv", &spiking_demos());
            return learn("demos.csv");
        }
        "learn-worse" => {
            let demos = format!("{ROOT}/library/demos/lane_change_right.csv");
            return [
                "learn",
                "--demos",
                &demos,
                "--type",
                "lane_change_right",
                "--j",
                "1",
            ]
            .into_iter()
            .chain(["--out", "lib/lane_change_right.toml"])
            .map(String::from)
            .collect();
        }
        "import-segment-unknown" => return ngsim("USA_US101-13_1_T-1", "lane_change_999", None),
        "import-segment-elsewhere" => return ngsim("USA_Lanker-2_13_T-1", "lane_change_008", None),
        "import-data-missing" => {
            return ngsim("USA_US101-13_1_T-1", "lane_change_008", Some("nodata"))
        }
        "commonroad-not-xml" => {
            w("bad.xml", "<commonRoad");
            vec![
                "--library",
                "lib",
                "import",
                "commonroad",
                "bad.xml",
                "--out",
                "s.toml",
            ]
        }
        "commonroad-version" => {
            w(
                "old.xml",
                r#"<commonRoad commonRoadVersion="2017a" benchmarkID="X" timeStepSize="0.1"/>"#,
            );
            vec![
                "--library",
                "lib",
                "import",
                "commonroad",
                "old.xml",
                "--out",
                "s.toml",
            ]
        }
        "commonroad-planning-problem" => {
            us101(dir);
            vec![
                "--library",
                "lib",
                "import",
                "commonroad",
                "us101.xml.gz",
                "--planning-problem",
                "7",
                "--out",
                "s.toml",
            ]
        }
        "commonroad-sequence" => {
            us101(dir);
            vec![
                "--library",
                "lib",
                "import",
                "commonroad",
                "us101.xml.gz",
                "--sequence",
                "lane_keep",
                "--out",
                "s.toml",
            ]
        }
        "between-out-unoptimised" => {
            vec![
                "plan",
                "scenario.toml",
                "--no-optimise",
                "--between-out",
                "fine.csv",
            ]
        }
        "commonroad-solution-source" => {
            vec!["plan", "scenario.toml", "--commonroad-solution", "s.xml"]
        }
        "replay-no-reference" => vec!["eval", "replay", "scenario.toml"],
        other => panic!("docs/errors.md entry {other} has no trigger in this test"),
    };
    args.into_iter().map(String::from).collect()
}

/// `primo import ngsim` of the shipped data (or `data`), writing nothing that matters.
fn ngsim(scenario: &str, ego: &str, data: Option<&str>) -> Vec<String> {
    let shipped = format!("{ROOT}/data/ngsim");
    let data = data.map(String::from).unwrap_or(shipped);
    [
        "import",
        "ngsim",
        "--data",
        &data,
        "--scenario",
        scenario,
        "--ego",
        ego,
        "--out",
        "r.toml",
    ]
    .map(String::from)
    .to_vec()
}

/// The shipped CommonRoad file as `us101.xml.gz`.
fn us101(dir: &Path) {
    std::fs::copy(
        Path::new(ROOT).join("data/commonroad/USA_US101-3_3_T-1.xml.gz"),
        dir.join("us101.xml.gz"),
    )
    .unwrap();
}

fn edit_plan(dir: &Path, from: &str, to: &str) -> Vec<String> {
    std::fs::write(dir.join("scenario.toml"), edited(from, to)).unwrap();
    vec!["plan".into(), "scenario.toml".into()]
}

/// Entries whose command succeeds (the message is a note on stderr).
const NOT_FAILURES: [&str; 1] = ["demo-spike"];

#[test]
fn every_documented_error_is_triggered_with_the_documented_message() {
    let cat = catalogue();
    assert!(cat.len() >= 30, "{} entries", cat.len());
    for (id, entry) in &cat {
        let dir = workdir(id);
        let args = setup(id, &dir);
        let before = std::fs::read(dir.join("lib/lane_change_right.toml")).unwrap();
        let files_before = listing(&dir);
        // As text, then with --json: the same status and message, and one JSON error document
        // on stdout naming the documented kind.
        for json in [false, true] {
            if json && NOT_FAILURES.contains(&id.as_str()) {
                continue;
            }
            let out = Command::new(env!("CARGO_BIN_EXE_primo"))
                .args(&args)
                .args(json.then_some("--json"))
                .current_dir(&dir)
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(!stderr.contains("panicked"), "{id}: {stderr}");
            if NOT_FAILURES.contains(&id.as_str()) {
                assert!(out.status.success(), "{id}: {stderr}");
            } else {
                assert_eq!(
                    out.status.code(),
                    Some(entry.status),
                    "{id}: {args:?} (json {json}): {stderr}"
                );
                // A failed command writes none of its outputs.
                assert_eq!(listing(&dir), files_before, "{id}: files were written");
            }
            for line in &entry.block {
                assert!(
                    stderr.contains(line.as_str()),
                    "{id}: docs/errors.md says\n  {line}\nbut `primo {}` printed\n  {stderr}",
                    args.join(" ")
                );
            }
            if json {
                let doc: serde_json::Value =
                    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
                        panic!("{id}: stdout is not one JSON document ({e}): {stdout}")
                    });
                assert_eq!(doc["error"]["kind"], entry.kind.as_str(), "{id}: {doc}");
                assert_eq!(doc["error"]["status"], entry.status, "{id}: {doc}");
                let message = doc["error"]["message"].as_str().unwrap_or("");
                assert!(
                    !message.is_empty() && stderr.contains(message),
                    "{id}: the JSON message {message:?} is not the one on stderr: {stderr}"
                );
            } else if !NOT_FAILURES.contains(&id.as_str()) {
                assert!(
                    stdout.is_empty(),
                    "{id}: a failure printed a result: {stdout}"
                );
            }
        }
        // A failed command leaves the library as it was.
        let after = std::fs::read(dir.join("lib/lane_change_right.toml")).unwrap();
        assert_eq!(before, after, "{id}: a library file changed");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Every file below `dir` with its size (what a failed command must not change).
fn listing(dir: &Path) -> BTreeMap<PathBuf, u64> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let len = std::fs::metadata(&p).unwrap().len();
                out.insert(p, len);
            }
        }
    }
    out
}

#[test]
fn learning_over_a_better_file_needs_force_and_a_broken_file_is_replaced_with_a_note() {
    let dir = workdir("force");
    let demos = format!("{ROOT}/library/demos/lane_change_right.csv");
    let file = dir.join("lib/lane_change_right.toml");
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_primo"))
            .args(["learn", "--demos", &demos, "--type", "lane_change_right"])
            .args(["--out", file.to_str().unwrap()])
            .args(extra)
            .current_dir(&dir)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    // The same settings as the shipped file: not worse, overwritten without a word.
    let (code, err) = run(&[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("better"), "{err}");
    // J = 1 is worse: refused, then forced.
    let before = std::fs::read(&file).unwrap();
    let (code, err) = run(&["--j", "1"]);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(std::fs::read(&file).unwrap(), before);
    let (code, err) = run(&["--j", "1", "--force"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("overwriting it (--force)"), "{err}");
    assert_eq!(
        primo::model::library::PrimitiveType::load(&file)
            .unwrap()
            .j(),
        1
    );
    // A broken file is replaced, and the note says what was wrong with it.
    std::fs::write(&file, "format = 1\nid = \"lane_change_right\"\n[model\n").unwrap();
    let (code, err) = run(&[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("replacing") && err.contains("does not load"),
        "{err}"
    );
    assert_eq!(
        primo::model::library::PrimitiveType::load(&file)
            .unwrap()
            .j(),
        5
    );
    let _ = std::fs::remove_dir_all(&dir);
}
