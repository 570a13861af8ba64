//! Nothing lost: `primo plan` writing a 10 MB CSV, `primo import ngsim` a 250 kB scenario and
//! `primo learn` a library file over an existing file are killed (SIGKILL) at many points from
//! start-up to the end of their write; after every kill the file holds either its old content,
//! byte for byte, or the complete new output, never a part.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

const SCENARIO: &str = r#"dt = 0.002

[start]
x = 0.0
y = 0.0
heading = 0.0
speed = 12.0

[[sequence]]
primitive = "lane_keep_high"
duration = 40.0
target = [480.0, 0.0]

[[sequence]]
primitive = "lane_keep_high"
duration = 40.0
target = [960.0, 0.0]
"#;

/// Rows of the complete output (header and 40001 samples).
const LINES: usize = 40002;

fn is_complete(bytes: &[u8]) -> bool {
    bytes.ends_with(b"\n") && bytes.iter().filter(|&&b| b == b'\n').count() == LINES
}

/// Runs `args` (in `dir`, writing `out`) once to learn its duration and complete output, then
/// kills it at `steps` points spread over its run; after every kill `out` must hold the old
/// bytes or the complete output, and a run left alone must write the complete output.
fn kill_loop(dir: &Path, args: &[String], out: &str, steps: usize) {
    let out = dir.join(out);
    let run = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_primo"));
        c.args(args)
            .current_dir(dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        c
    };
    // How long a whole run takes here, and what it writes.
    let t = Instant::now();
    assert!(run().status().unwrap().success(), "{args:?}");
    let full = t.elapsed();
    let complete = std::fs::read(&out).unwrap();
    let old = b"the old file, which must survive any kill\n".to_vec();
    let (mut killed, mut old_kept) = (0, 0);
    for k in 0..steps {
        std::fs::write(&out, &old).unwrap();
        let mut child = run().spawn().unwrap();
        // Kill points spread over the whole run, and a little beyond it.
        std::thread::sleep(full.mul_f64(1.2 * k as f64 / steps as f64));
        let finished = child.try_wait().unwrap().is_some();
        let _ = child.kill();
        let status = child.wait().unwrap();
        if !finished && !status.success() {
            killed += 1;
        }
        let now = std::fs::read(&out).unwrap();
        if now == old {
            old_kept += 1;
        } else {
            assert!(
                now == complete,
                "{args:?}: kill {k} after {:?}: {} has {} bytes, neither the old file nor the whole new one ({} bytes)",
                full.mul_f64(1.2 * k as f64 / steps as f64),
                out.display(),
                now.len(),
                complete.len()
            );
        }
    }
    // The kills really interrupted runs (how many kills came after the rename depends on
    // the machine's load).
    assert!(
        killed >= steps / 4,
        "{args:?}: only {killed} runs were interrupted"
    );
    assert!(old_kept > 0, "{args:?}: the old file never survived a kill");
    // And a run left alone replaces the old file with the whole new one.
    std::fs::write(&out, &old).unwrap();
    assert!(run().status().unwrap().success());
    assert_eq!(std::fs::read(&out).unwrap(), complete);
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("primo-interrupt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_killed_plan_leaves_the_old_file_or_the_whole_new_one() {
    let dir = tmp("plan");
    std::fs::write(dir.join("big.toml"), SCENARIO).unwrap();
    let library = root().join("library").display().to_string();
    let args: Vec<String> = ["--library", &library, "plan", "big.toml", "--no-optimise"]
        .into_iter()
        .chain(["--out", "plan.csv"])
        .map(String::from)
        .collect();
    kill_loop(&dir, &args, "plan.csv", 40);
    assert!(is_complete(&std::fs::read(dir.join("plan.csv")).unwrap()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_import_leaves_the_old_file_or_the_whole_new_one() {
    let dir = tmp("import");
    let data = root().join("data/ngsim").display().to_string();
    let args: Vec<String> = [
        "import",
        "ngsim",
        "--data",
        &data,
        "--scenario",
        "USA_Lanker-2_13_T-1",
        "--ego",
        "lane_change_029",
        "--out",
        "replay.toml",
    ]
    .map(String::from)
    .to_vec();
    kill_loop(&dir, &args, "replay.toml", 20);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_learn_leaves_the_old_file_or_the_whole_new_one() {
    let dir = tmp("learn");
    let demos = root()
        .join("library/demos/lane_keep.csv")
        .display()
        .to_string();
    let args: Vec<String> = [
        "learn",
        "--demos",
        &demos,
        "--type",
        "lane_keep",
        "--out",
        "lane_keep.toml",
        "--force",
    ]
    .map(String::from)
    .to_vec();
    kill_loop(&dir, &args, "lane_keep.toml", 20);
    let _ = std::fs::remove_dir_all(&dir);
}
