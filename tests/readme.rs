//! README as a test: every command of README.md's "Use" section runs, in order, from a copy of
//! the repository's tracked files, with the exit status README states for it, and writes only
//! new files that `.gitignore` ignores.
//!
//! The commands are read from README.md itself: the `sh` blocks of the "Use" section, one
//! command per line (a trailing `\` continues it), `#` lines are comments. A command's expected
//! exit status is its trailing comment's `-> exit N` (none: 0). The block's first line,
//! `P="cargo run --release --"`, is replaced by the binary this test was built with, so every
//! `$P ...` runs the same program without a second build. Each command runs through `sh -c` in
//! the copy (globs such as `scenarios/ngsim/*.toml` expand as in a user's shell). The copy is a
//! git repository of the tracked files; after the last command `git status` must be clean:
//! no tracked file changed, no new file that `.gitignore` does not ignore.

use std::path::{Path, PathBuf};
use std::process::Command;

const PREFIX: &str = r#"P="cargo run --release --""#;

/// One command of the Use section.
#[derive(Debug)]
struct Step {
    /// README line number (1-based) of its first line.
    line: usize,
    /// The shell command, comments stripped, continuations joined.
    command: String,
    /// The exit status README states for it.
    status: i32,
}

/// The commands of the README's "Use" section, in order.
fn use_commands(readme: &str) -> Vec<Step> {
    let mut in_use = false;
    let mut in_block = false;
    let mut saw_prefix = false;
    let mut steps = vec![];
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in readme.lines().enumerate() {
        let n = i + 1;
        if raw.starts_with("## ") {
            in_use = raw.trim() == "## Use";
            continue;
        }
        if !in_use {
            continue;
        }
        if raw.starts_with("```") {
            in_block = raw.trim() == "```sh" && !in_block;
            continue;
        }
        if !in_block {
            continue;
        }
        let line = raw.trim();
        if pending.is_none() && (line.is_empty() || line.starts_with('#')) {
            continue;
        }
        if line == PREFIX {
            saw_prefix = true;
            continue;
        }
        // The trailing comment (a `#` after a blank) carries the expected status.
        let (code, comment) = match line.find(" #") {
            Some(k) => (line[..k].trim_end(), &line[k + 2..]),
            None => (line, ""),
        };
        let (first, mut text) = pending.take().unwrap_or((n, String::new()));
        if let Some(body) = code.strip_suffix('\\') {
            text.push_str(body.trim());
            text.push(' ');
            pending = Some((first, text));
            continue;
        }
        text.push_str(code);
        let status = match comment.find("-> exit ") {
            Some(k) => comment[k + 8..]
                .split(|c: char| !c.is_ascii_digit())
                .next()
                .and_then(|d| d.parse().ok())
                .unwrap_or_else(|| panic!("README.md:{first}: unreadable `-> exit N` in {line:?}")),
            None => 0,
        };
        steps.push(Step {
            line: first,
            command: text,
            status,
        });
    }
    assert!(pending.is_none(), "README.md: the Use block ends in a `\\`");
    assert!(
        saw_prefix,
        "README.md's Use block no longer starts with {PREFIX}: this test substitutes that line"
    );
    steps
}

/// Runs `git` in `dir`, panicking with its stderr when it fails.
fn git(dir: &Path, args: &[&str]) -> String {
    let out = Command::new("git")
        .current_dir(dir)
        .args([
            "-c",
            "user.name=readme test",
            "-c",
            "user.email=readme@test",
            "-c",
            "commit.gpgsign=false",
        ])
        .args(args)
        .output()
        .expect("git runs");
    assert!(
        out.status.success(),
        "git {args:?} in {}: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A copy of the repository's tracked files (as they are in the work tree) in a fresh
/// directory, committed as a git repository of its own.
fn copy_of_repository() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("primo-readme-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let files = git(root, &["ls-files", "-z"]);
    let mut n = 0;
    for f in files.split('\0').filter(|f| !f.is_empty()) {
        let (from, to) = (root.join(f), dir.join(f));
        if !from.is_file() {
            continue; // deleted in the work tree, not yet committed
        }
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(&from, &to).unwrap_or_else(|e| panic!("copying {f}: {e}"));
        n += 1;
    }
    assert!(n > 50, "only {n} tracked files found");
    git(&dir, &["init", "-q"]);
    git(&dir, &["add", "-A"]);
    git(&dir, &["commit", "-q", "-m", "copy"]);
    let status = git(&dir, &["status", "--porcelain", "--untracked-files=all"]);
    assert!(status.is_empty(), "the fresh copy is not clean:\n{status}");
    dir
}

/// The paths a command names as outputs (`--out`, `--svg`, `--commonroad-solution`).
fn outputs(command: &str) -> Vec<String> {
    let words: Vec<&str> = command.split_whitespace().collect();
    words
        .windows(2)
        .filter(|w| matches!(w[0], "--out" | "--svg" | "--commonroad-solution"))
        .map(|w| w[1].to_string())
        .collect()
}

fn tail(text: &[u8], lines: usize) -> String {
    let s = String::from_utf8_lossy(text);
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

#[test]
fn every_use_command_runs_with_its_stated_status_and_writes_only_ignored_new_files() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md");
    let steps = use_commands(&readme);
    assert!(steps.len() >= 10, "only {} commands found", steps.len());
    for s in &steps {
        assert!(
            !s.command.contains("cargo "),
            "README.md:{}: {:?} runs cargo; the Use block runs `$P ...` only (examples are \
             given in the prose)",
            s.line,
            s.command
        );
    }
    let dir = copy_of_repository();
    let bin = env!("CARGO_BIN_EXE_primo");
    // `$P` is expanded unquoted, as README writes it, so the path must be one word.
    assert!(
        !bin.contains(char::is_whitespace),
        "the binary's path {bin:?} has a blank: `$P ...` cannot run it"
    );
    let mut failures = vec![];
    for s in &steps {
        let out = Command::new("sh")
            .current_dir(&dir)
            .env("P", bin)
            .args(["-c", &s.command])
            .output()
            .expect("sh runs");
        let code = out.status.code();
        eprintln!("README.md:{}: {} -> exit {:?}", s.line, s.command, code);
        if code != Some(s.status) {
            failures.push(format!(
                "README.md:{}: `{}`\n  expected exit {}, got {:?}\n  stdout (end):\n{}\n  stderr (end):\n{}",
                s.line,
                s.command,
                s.status,
                code,
                tail(&out.stdout, 8),
                tail(&out.stderr, 12)
            ));
            continue;
        }
        // A command that returns a plan (0 or 1) writes the outputs it names.
        if s.status <= 1 {
            for o in outputs(&s.command) {
                if !dir.join(&o).exists() {
                    failures.push(format!(
                        "README.md:{}: `{}` exited {} but did not write {o}",
                        s.line, s.command, s.status
                    ));
                }
            }
        }
    }
    // Every file written is new and ignored; no tracked file changed.
    let status = git(&dir, &["status", "--porcelain", "--untracked-files=all"]);
    if !status.is_empty() {
        failures.push(format!(
            "after the Use commands, `git status` in the copy is not clean (tracked files \
             changed, or new files .gitignore does not ignore):\n{status}"
        ));
    }
    let ignored = git(
        &dir,
        &[
            "status",
            "--porcelain",
            "--ignored",
            "--untracked-files=all",
        ],
    );
    eprintln!("files the commands wrote (ignored):\n{ignored}");
    assert!(
        failures.is_empty(),
        "{} of {} README Use commands failed (copy kept at {}):\n\n{}",
        failures.len(),
        steps.len(),
        dir.display(),
        failures.join("\n\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_parser_reads_statuses_continuations_and_comments() {
    let text = "## Use\n\n```sh\nP=\"cargo run --release --\"\n# a comment\n$P plan a.toml --out x.csv   # the baseline\n$P check x.csv \\\n   --scenario a.toml  # not compliant -> exit 1\n```\n\n## Next\n\n```sh\n$P never\n```\n";
    let s = use_commands(text);
    assert_eq!(s.len(), 2, "{s:?}");
    assert_eq!(
        (s[0].line, s[0].command.as_str(), s[0].status),
        (6, "$P plan a.toml --out x.csv", 0)
    );
    assert_eq!(
        (s[1].line, s[1].command.as_str(), s[1].status),
        (7, "$P check x.csv --scenario a.toml", 1)
    );
    assert_eq!(outputs(&s[0].command), vec!["x.csv".to_string()]);
}
