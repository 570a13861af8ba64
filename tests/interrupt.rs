//! Nothing lost: `primo plan` writing a 10 MB CSV over an existing file is killed (SIGKILL)
//! at many points from start-up to the end of its write; after every kill the file holds
//! either its old content, byte for byte, or the complete new output, never a part.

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

#[test]
fn a_killed_plan_leaves_the_old_file_or_the_whole_new_one() {
    let dir = std::env::temp_dir().join(format!("primo-interrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("big.toml"), SCENARIO).unwrap();
    let out = dir.join("plan.csv");
    let library = Path::new(env!("CARGO_MANIFEST_DIR")).join("library");
    let run = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_primo"));
        c.arg("--library")
            .arg(&library)
            .args(["plan", "big.toml", "--no-optimise", "--out", "plan.csv"])
            .current_dir(&dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        c
    };
    // How long a whole run takes here.
    let t = Instant::now();
    assert!(run().status().unwrap().success());
    let full = t.elapsed();
    assert!(is_complete(&std::fs::read(&out).unwrap()));
    let old = b"t,x,y\nthe old file, which must survive any kill\n".to_vec();
    let (mut killed, mut old_kept, mut new_whole) = (0, 0, 0);
    let steps = 40;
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
                is_complete(&now),
                "kill {k} after {:?}: plan.csv has {} bytes, neither the old file nor the whole new one",
                full.mul_f64(1.2 * k as f64 / steps as f64),
                now.len()
            );
            new_whole += 1;
        }
    }
    // The kills really interrupted runs (how many kills came after the rename depends on
    // the machine's load).
    assert!(killed >= steps / 4, "only {killed} runs were interrupted");
    assert!(old_kept > 0, "old {old_kept}, new {new_whole}");
    // And a run left alone replaces the old file with the whole new one.
    std::fs::write(&out, &old).unwrap();
    assert!(run().status().unwrap().success());
    assert!(is_complete(&std::fs::read(&out).unwrap()));
    let _ = std::fs::remove_dir_all(&dir);
}
