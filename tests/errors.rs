//! Every error path of issue 2 gives a typed error that names the file, line, field or limit,
//! never a panic: demonstration files, learning settings, library files, regeneration requests,
//! and the command line's exit status and message.

use primo::learn::demo::{self, DemoError};
use primo::learn::{self, JChoice, LearnError, LearnSettings};
use primo::model::dynamics::Integrator;
use primo::model::library::{Library, LibraryError, PrimitiveType};
use primo::model::regen::{self, Request};
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("primo-errors-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn demos_from(text: &str) -> Result<Vec<demo::Demonstration>, DemoError> {
    demo::from_table(&primo::csv::parse("d.csv", text).map_err(DemoError::Csv)?)
}

fn shipped() -> Library {
    Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap()
}

#[test]
fn demonstration_files() {
    let e = demos_from("segment_id,t,speed\na,0,1\n").unwrap_err();
    assert!(
        matches!(e, DemoError::MissingColumns { .. }) && e.to_string().contains("x, y"),
        "{e}"
    );
    let e = demos_from("id,t,x,y\na,0,1,2\n").unwrap_err();
    assert!(e.to_string().contains("segment_id"), "{e}");
    // A truncated last row.
    let e = demos_from("segment_id,t,x,y\na,0,0,0\na,0.1,1\n").unwrap_err();
    assert!(
        e.to_string().contains("d.csv:3") && e.to_string().contains("truncated"),
        "{e}"
    );
    // Not a number, NaN, infinity.
    for bad in ["abc", "NaN", "inf"] {
        let e = demos_from(&format!("segment_id,t,x,y\na,0,0,0\na,0.1,{bad},0\n")).unwrap_err();
        assert!(e.to_string().contains("d.csv:3: column x"), "{e}");
    }
    let e = demos_from("segment_id,t,x,y\na,0,0,0\na,0,1,0\n").unwrap_err();
    assert!(matches!(e, DemoError::TimeOrder { line: 3, .. }), "{e}");
    assert!(matches!(
        demos_from("segment_id,t,x,y\n").unwrap_err(),
        DemoError::Empty { .. }
    ));
    let e = primo::csv::parse("d.csv", "").unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let e = demo::read_file(Path::new("/nonexistent/demos.csv")).unwrap_err();
    assert!(
        e.to_string()
            .contains("/nonexistent/demos.csv: cannot read"),
        "{e}"
    );
}

#[test]
fn learning_errors() {
    let s = LearnSettings::default();
    // An empty demonstration set.
    let e = learn::learn("x", &[], "-", &s).unwrap_err();
    assert!(matches!(e, LearnError::TooFew { usable: 0, .. }), "{e}");
    // Every demonstration rejected: the reasons are in the error.
    let still = demo::Demonstration {
        id: "parked".into(),
        t: vec![0.0, 1.0, 2.0, 3.0],
        x: vec![0.0; 4],
        y: vec![0.0; 4],
    };
    let e = learn::learn("x", &[still.clone(), still], "-", &s).unwrap_err();
    assert!(e.to_string().contains("parked: no initial course"), "{e}");
    // J larger than the demonstrations allow.
    let ty = shipped().get("lane_change_right").unwrap().clone();
    let lib = shipped();
    let demos = demo::read_file(&ty.demos_path(&lib.dir)).unwrap();
    let e = learn::learn(
        "x",
        &demos,
        "-",
        &LearnSettings {
            j: JChoice::Given(40),
            ..s.clone()
        },
    )
    .unwrap_err();
    assert!(matches!(e, LearnError::TooFew { needed: 40, .. }), "{e}");
    // Unusable settings name the setting.
    for (settings, word) in [
        (
            LearnSettings {
                ridge: -1.0,
                ..s.clone()
            },
            "ridge",
        ),
        (
            LearnSettings {
                ridge: f64::NAN,
                ..s.clone()
            },
            "ridge",
        ),
        (
            LearnSettings {
                model: primo::model::primitive::Model {
                    gate_delay: f64::NAN,
                    ..Default::default()
                },
                ..s.clone()
            },
            "gate_delay",
        ),
        (
            LearnSettings {
                model: primo::model::primitive::Model {
                    alpha: -6.0,
                    ..Default::default()
                },
                ..s.clone()
            },
            "alpha",
        ),
        (
            LearnSettings {
                j: JChoice::Energy(1.5),
                ..s.clone()
            },
            "energy",
        ),
    ] {
        let e = learn::learn("x", &demos, "-", &settings).unwrap_err();
        assert!(e.to_string().contains(word), "{word}: {e}");
    }
}

#[test]
fn library_files() {
    let lib = shipped();
    let good = lib.get("lane_keep").unwrap().to_toml();
    let e = PrimitiveType::from_toml("f.toml", "format = 1\nid = \"x\"\n[model\n").unwrap_err();
    assert!(
        matches!(e, LibraryError::Parse { .. }) && e.to_string().starts_with("f.toml:"),
        "{e}"
    );
    let e = PrimitiveType::from_toml("f.toml", &good.replacen("format = 1", "format = 2", 1))
        .unwrap_err();
    assert!(
        matches!(e, LibraryError::Format { found: 2, .. })
            && e.to_string().contains("field format"),
        "{e}"
    );
    let e = PrimitiveType::from_toml("f.toml", &good.replacen("format = 1\n", "", 1)).unwrap_err();
    assert!(e.to_string().contains("format"), "{e}");
    let e = PrimitiveType::from_toml(
        "f.toml",
        &good.replacen("alpha = 6.0", "alpha = 6.0\nbogus = 1", 1),
    )
    .unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
    let e = PrimitiveType::from_toml(
        "f.toml",
        &good.replacen("alpha = 6.0", "alpha = \"six\"", 1),
    )
    .unwrap_err();
    assert!(e.to_string().contains("alpha"), "{e}");
    let e = PrimitiveType::from_toml(
        "f.toml",
        &good.replacen("alpha_z = 3.0", "alpha_z = nan", 1),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("field model") && e.to_string().contains("alpha_z"),
        "{e}"
    );
    let mut ty = lib.get("lane_keep").unwrap().clone();
    ty.shape.w_x[1].pop();
    let e = PrimitiveType::from_toml("f.toml", &ty.to_toml()).unwrap_err();
    assert!(e.to_string().contains("shape.w_x[1]"), "{e}");
    let mut ty = lib.get("lane_keep").unwrap().clone();
    ty.shape.s_y[3][0] = f64::INFINITY;
    let e = PrimitiveType::from_toml("f.toml", &ty.to_toml()).unwrap_err();
    assert!(e.to_string().contains("shape.s_y[3]"), "{e}");
    // Directories: empty, missing, an id that is not its file name; unknown ids.
    let d = tmp("lib");
    assert!(matches!(
        Library::load(&d).unwrap_err(),
        LibraryError::Empty { .. }
    ));
    assert!(matches!(
        Library::load(&d.join("missing")).unwrap_err(),
        LibraryError::Io { .. }
    ));
    std::fs::write(d.join("other.toml"), &good).unwrap();
    let e = Library::load(&d).unwrap_err();
    assert!(e.to_string().contains("other.toml: field id"), "{e}");
    let e = lib.get("lane_change_up").unwrap_err();
    assert!(
        e.to_string().contains("lane_change_up") && e.to_string().contains("lane_keep"),
        "{e}"
    );
}

#[test]
fn regeneration_requests() {
    let lib = shipped();
    let ty = lib.get("lane_change_left").unwrap();
    let nominal = Request::nominal(ty);
    let times = [0.0, 0.1];
    let integ = Integrator::default();
    for (req, field) in [
        (
            Request {
                duration: f64::NAN,
                ..nominal.clone()
            },
            "duration",
        ),
        (
            Request {
                duration: 0.0,
                ..nominal.clone()
            },
            "duration",
        ),
        (
            Request {
                duration: -3.0,
                ..nominal.clone()
            },
            "duration",
        ),
        (
            Request {
                duration: 1e9,
                ..nominal.clone()
            },
            "duration",
        ),
        (
            Request {
                goal: [f64::INFINITY, 0.0],
                ..nominal.clone()
            },
            "goal",
        ),
        (
            Request {
                v0: [0.0, f64::NAN],
                ..nominal.clone()
            },
            "v0",
        ),
        (
            Request {
                s_x: vec![0.1; 3],
                ..nominal.clone()
            },
            "s_x",
        ),
        (
            Request {
                s_y: vec![f64::NAN; 5],
                ..nominal.clone()
            },
            "s_y",
        ),
    ] {
        let e = regen::regenerate(ty, &req, &times, &integ).unwrap_err();
        assert_eq!(e.field, field, "{e}");
    }
    let e = regen::regenerate(ty, &nominal, &[0.0, -1.0], &integ).unwrap_err();
    assert_eq!(e.field, "times");
}

fn primo(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn command_line_errors_exit_with_the_contract_status_and_a_message() {
    let d = tmp("cli");
    let out = d.join("x.csv").display().to_string();
    // (arguments, what stderr names, the exit status: 2 wrong input, 4 an unwritable output)
    let cases: Vec<(Vec<&str>, &str, i32)> = vec![
        (
            vec!["regen", "--type", "nope", "--out", &out],
            "unknown primitive type \"nope\"",
            2,
        ),
        (
            vec![
                "regen",
                "--type",
                "lane_keep",
                "--duration",
                "-1",
                "--out",
                &out,
            ],
            "duration",
            2,
        ),
        (
            vec!["regen", "--type", "lane_keep", "--goal", "1", "--out", &out],
            "X,Y",
            2,
        ),
        (
            vec![
                "regen",
                "--type",
                "lane_keep",
                "--s-x",
                "1,2",
                "--out",
                &out,
            ],
            "s_x",
            2,
        ),
        (
            vec![
                "regen",
                "--type",
                "lane_keep",
                "--out",
                "/nonexistent/dir/x.csv",
            ],
            "cannot write",
            4,
        ),
        (
            vec![
                "regen",
                "--library",
                "/nonexistent",
                "--type",
                "lane_keep",
                "--out",
                &out,
            ],
            "/nonexistent",
            2,
        ),
        (
            vec![
                "learn",
                "--demos",
                "/nonexistent.csv",
                "--type",
                "a",
                "--out",
                &out,
            ],
            "/nonexistent.csv",
            2,
        ),
        (
            vec![
                "learn",
                "--demos",
                "library/demos/lane_keep.csv",
                "--type",
                "a",
                "--out",
                &out,
                "--j",
                "zero",
            ],
            "--j",
            2,
        ),
        (
            vec![
                "learn",
                "--demos",
                "library/demos/lane_keep.csv",
                "--type",
                "a",
                "--out",
                &out,
                "--smoothing",
                "-2",
            ],
            "--smoothing",
            2,
        ),
        (
            vec![
                "eval",
                "representation",
                "--demos",
                "library/demos/missing_type.csv",
            ],
            "unknown primitive type",
            2,
        ),
    ];
    for (args, want, status) in cases {
        let (code, _, err) = primo(&args);
        assert_eq!(code, status, "{args:?}: {err}");
        assert!(
            err.contains(want),
            "{args:?}: stderr {err:?} lacks {want:?}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
    assert!(
        !Path::new(&out).exists(),
        "no output file is left by a failed command"
    );
}

#[test]
fn command_line_happy_paths_write_what_they_say() {
    let d = tmp("cli-ok");
    let out = d.join("lc.csv");
    let (code, stdout, _) = primo(&[
        "--json",
        "regen",
        "--type",
        "lane_change_left",
        "--duration",
        "5",
        "--goal",
        "80,3.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["samples"], 51);
    let table = primo::csv::read(&out).unwrap();
    assert_eq!(table.header, ["t", "x", "y", "vx", "vy", "ax", "ay"]);
    assert_eq!(table.rows.len(), 51);
    // The written numbers are the library's, in round-trip form.
    let ty = shipped().get("lane_change_left").unwrap().clone();
    let req = Request {
        duration: 5.0,
        goal: [80.0, 3.5],
        ..Request::nominal(&ty)
    };
    let tr = regen::regenerate(
        &ty,
        &req,
        &regen::sample_times(5.0, 0.1),
        &Integrator::default(),
    )
    .unwrap();
    for r in 0..51 {
        assert_eq!(table.number(r, 1).unwrap(), tr.p[0][r]);
        assert_eq!(table.number(r, 2).unwrap(), tr.p[1][r]);
    }
    // Learning writes a file the library reads.
    let lib = d.join("lib");
    std::fs::create_dir_all(&lib).unwrap();
    let file = lib.join("lane_change_right.toml");
    let (code, stdout, _) = primo(&[
        "--json",
        "learn",
        "--demos",
        "library/demos/lane_change_right.csv",
        "--type",
        "lane_change_right",
        "--out",
        file.to_str().unwrap(),
        "--j",
        "3",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["j"], 3);
    let loaded = Library::load(&lib).unwrap();
    assert_eq!(loaded.get("lane_change_right").unwrap().j(), 3);
}
