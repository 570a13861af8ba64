//! Nothing lost: `primo plan` writing a 10 MB CSV, `primo import ngsim` a 250 kB scenario and
//! `primo learn` a library file over an existing file are killed (SIGKILL) at many points from
//! start-up to the end of their write; after every kill the file holds either its old content,
//! byte for byte, or the complete new output, never a part.
//!
//! The kill points are chosen by what the program has done, not by a clock, so that the
//! outcome does not depend on the machine's load: the program starts stopped, its temporary
//! file (`.NAME.PID.tmp`, see `primo::model::library::write_atomic`) is made a FIFO before it runs, and
//! the test reads a chosen number of bytes of the output from that FIFO before the kill: the
//! program is then in the middle of its write, for certain. Further kills come as soon as an
//! ordinary temporary file appears (somewhere between the write and the rename).

#![cfg(target_os = "linux")]

use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::process::{Child, Command};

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

/// `O_NONBLOCK` (Linux): opening the FIFO for reading does not wait for the writer.
const O_NONBLOCK: i32 = 0o4000;

/// Starts `primo args` in `dir` stopped (a shell stops itself, then becomes primo with the same
/// process id), so that the test can prepare its temporary file before it runs.
fn spawn_stopped(dir: &Path, args: &[String]) -> Child {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("kill -STOP $$; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_primo"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let stat = format!("/proc/{}/stat", child.id());
    loop {
        let s = std::fs::read_to_string(&stat).unwrap_or_default();
        // Field 3, after the parenthesised command name, is the state; T: stopped.
        if s.rsplit(") ").next().is_some_and(|r| r.starts_with('T')) {
            return child;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the shell exited early"
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

/// The file after a kill: the old bytes or the complete output (it must be a regular file).
fn assert_old_or_complete(out: &Path, old: &[u8], complete: &[u8], what: &str) -> bool {
    let meta = std::fs::symlink_metadata(out).unwrap();
    assert!(
        meta.file_type().is_file(),
        "{what}: {} is not a file",
        out.display()
    );
    let now = std::fs::read(out).unwrap();
    assert!(
        now == old || now == complete,
        "{what}: {} has {} bytes, neither the old file nor the whole new one ({} bytes)",
        out.display(),
        now.len(),
        complete.len()
    );
    now == old
}

/// Runs `args` (in `dir`, writing `out`) once to learn its complete output, then kills it:
/// `steps` times at a chosen point of its write (the first at start-up, the others after
/// `k / steps` of the output has been written), then `steps / 2` times as soon as its
/// temporary file appears. After every kill `out` must hold the old bytes or the complete
/// output (after the kills in the write, the old bytes); a run left alone must write the
/// complete output.
fn kill_loop(dir: &Path, args: &[String], out_name: &str, steps: usize) {
    let out = dir.join(out_name);
    let run = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_primo"));
        c.args(args)
            .current_dir(dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        c
    };
    // Exit 0, or 1 for a plan that misses a limit or its target: both write their outputs.
    let code = run().status().unwrap().code();
    assert!(matches!(code, Some(0 | 1)), "{args:?}: exit {code:?}");
    let complete = std::fs::read(&out).unwrap();
    let old = b"the old file, which must survive any kill\n".to_vec();
    for k in 0..steps {
        std::fs::write(&out, &old).unwrap();
        let mut child = spawn_stopped(dir, args);
        let tmp = dir.join(format!(".{out_name}.{}.tmp", child.id()));
        let made = Command::new("mkfifo").arg(&tmp).status().unwrap().success();
        assert!(made, "mkfifo {}", tmp.display());
        signal(&child, "-CONT");
        // Bytes of the output to read before the kill (none: a kill at start-up).
        let want = k * complete.len() / steps;
        if want > 0 {
            let mut fifo = std::fs::OpenOptions::new()
                .read(true)
                .custom_flags(O_NONBLOCK)
                .open(&tmp)
                .unwrap();
            let mut got = 0;
            let mut buf = vec![0u8; 1 << 16];
            while got < want {
                match fifo.read(&mut buf[..(want - got).min(1 << 16)]) {
                    Ok(n) if n > 0 => {
                        assert_eq!(buf[..n], complete[got..got + n], "{args:?}: the output");
                        got += n;
                    }
                    // No writer yet (0) or nothing written yet (would block).
                    _ => {
                        assert!(
                            child.try_wait().unwrap().is_none(),
                            "{args:?}: exited before writing {want} bytes"
                        );
                        std::thread::sleep(std::time::Duration::from_millis(1));
                    }
                }
            }
        }
        // The program cannot have finished: its write goes to the FIFO, which nobody reads
        // to the end (and a FIFO cannot be synced).
        let _ = child.kill();
        let status = child.wait().unwrap();
        assert!(!status.success(), "{args:?}: kill {k} did not interrupt");
        let kept = assert_old_or_complete(&out, &old, &complete, &format!("{args:?}: kill {k}"));
        assert!(
            kept,
            "{args:?}: kill {k} (after {want} bytes) replaced the old file"
        );
        let _ = std::fs::remove_file(&tmp);
    }
    // Kills as soon as the ordinary temporary file appears: the write, the sync or the rename
    // is under way (or over); the file is the old one or the whole new one.
    for k in 0..steps / 2 {
        std::fs::write(&out, &old).unwrap();
        let mut child = run().spawn().unwrap();
        let tmp = dir.join(format!(".{out_name}.{}.tmp", child.id()));
        while !tmp.exists() && child.try_wait().unwrap().is_none() {
            std::thread::yield_now();
        }
        let _ = child.kill();
        child.wait().unwrap();
        assert_old_or_complete(&out, &old, &complete, &format!("{args:?}: late kill {k}"));
        let _ = std::fs::remove_file(&tmp);
    }
    // And a run left alone replaces the old file with the whole new one.
    std::fs::write(&out, &old).unwrap();
    assert_eq!(run().status().unwrap().code(), code, "{args:?}");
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
