//! The `primo` command line: parses arguments (clap), calls the library, prints. It holds no
//! method. Results go to stdout (as one JSON document with `--json`), progress, warnings and
//! timings to stderr; a failure is a message on stderr (with `--json` also an error document on
//! stdout) and the exit status of the command-line contract (docs/errors.md): 0 success, 1 a
//! plan that misses a limit or a target or collides, 2 wrong input, 3 no plan found, 4 an output
//! that could not be written.

use clap::{Args, Parser, Subcommand};
use primo::eval::joining;
use primo::eval::representation as eval;
use primo::learn::demo::{self, Preparation, Smoothing};
use primo::learn::ngsim;
use primo::learn::{self, JChoice, LearnSettings};
use primo::model::dynamics::Integrator;
use primo::model::library::{Library, PrimitiveType};
use primo::model::primitive::Model;
use primo::model::regen::{self, Request};
use primo::output::samples;
use primo::plan::join::KernelWidth;
use primo::plan::{self, JoinMode, Plan, PlanError};
use primo::scenario::Scenario;
use primo::Error;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// The exit statuses of the command-line contract (docs/errors.md, "Command-line contract").
pub mod status {
    /// Success.
    pub const SUCCESS: i32 = 0;
    /// A plan was returned (and its outputs written) but it misses a limit or a target, or
    /// collides; for `primo check`: the plan is not compliant.
    pub const MISSED: i32 = 1;
    /// The input is wrong: a malformed or missing file, a bad value, an unknown type, bad flags.
    pub const INPUT: i32 = 2;
    /// No plan was found (the JSON error's `kind` says why: `infeasible`, `blocked`, `budget`,
    /// ...).
    pub const NO_PLAN: i32 = 3;
    /// An output could not be written.
    pub const OUTPUT: i32 = 4;
}

/// Set once stdout is closed (a reader such as `head` went away) or failed: nothing more is
/// printed there.
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
/// A failure of stdout other than a closed pipe (a full disk behind a redirection).
static STDOUT_ERROR: Mutex<Option<String>> = Mutex::new(None);

/// Prints one line on stdout. A closed pipe (`BrokenPipe`) means "stop printing": this line
/// and every later one are dropped quietly and the command ends with the status it would have
/// had. Any other failure is remembered, and a command that otherwise succeeded exits 4.
pub fn stdout_line(args: std::fmt::Arguments) {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    let r = out
        .write_fmt(args)
        .and_then(|_| out.write_all(b"\n"))
        .and_then(|_| out.flush());
    if let Err(e) = r {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            if let Ok(mut slot) = STDOUT_ERROR.lock() {
                slot.get_or_insert_with(|| format!("stdout: cannot write: {e}"));
            }
        }
    }
}

/// Prints one line on stderr; a failure to do so is ignored (there is nowhere left to say it).
pub fn stderr_line(args: std::fmt::Arguments) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args).and_then(|_| err.write_all(b"\n"));
}

// Every `println!` / `eprintln!` of this module goes through `stdout_line` / `stderr_line`, so
// that no print can panic on a closed pipe (these shadow the std macros in this file).
macro_rules! println {
    () => {
        $crate::cli::stdout_line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::cli::stdout_line(format_args!($($arg)*))
    };
}

macro_rules! eprintln {
    ($($arg:tt)*) => {
        $crate::cli::stderr_line(format_args!($($arg)*))
    };
}

/// primo: motion primitives learned from human driving.
#[derive(Parser, Debug)]
#[command(name = "primo", version, about)]
pub struct Cli {
    /// Print results as JSON on stdout.
    #[arg(long, global = true)]
    pub json: bool,
    /// The primitive library directory (default `library`). Given, it beats a scenario's own
    /// `library` key.
    #[arg(long, global = true)]
    pub library: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Make demonstration files from a data source.
    #[command(subcommand)]
    Demos(DemosCmd),
    /// Learn a primitive type from a demonstration file and write its library file.
    Learn(LearnArgs),
    /// Regenerate one primitive and write its trajectory as CSV (local frame).
    Regen(RegenArgs),
    /// Show a learned type: its figures and, with --svg, a picture of its demonstrations, its
    /// mean regeneration with a band of sampled ones, its basis shapes and singular values.
    /// Without a type: the library's types with their figures.
    Show(ShowArgs),
    /// Plan a scenario file: join its primitives and write the trajectory, a summary and, on
    /// request, a picture.
    Plan(PlanArgs),
    /// Drive a scenario file in a closed loop: re-plan at a fixed rate from the executed state
    /// against the moving obstacles (predicted at constant velocity) until the goal is reached
    /// or the scenario's time runs out; write the executed trajectory and judge it.
    Drive(DriveArgs),
    /// Check a plan's samples against limits, from its positions and start state alone (the
    /// independent checker). Exit 0 when compliant, 1 when not, 2 when the input is unusable.
    Check(CheckArgs),
    /// Write scenario files.
    #[command(subcommand)]
    Scenario(ScenarioCmd),
    /// Evaluate the library.
    #[command(subcommand)]
    Eval(EvalCmd),
    /// Import a scenario from recorded traffic (NGSIM replays, CommonRoad files).
    #[command(subcommand)]
    Import(ImportCmd),
}

#[derive(Subcommand, Debug)]
enum ImportCmd {
    /// A replay of an NGSIM segment: the ego starts as the human did and has the human's
    /// duration and end point as its target and a goal within 2 m of that point, within 1 s of
    /// the human's end time; every other recorded vehicle is a moving obstacle.
    Ngsim {
        /// The recording (the index's `scenario` column).
        #[arg(long)]
        scenario: String,
        /// The segment the ego vehicle drives (the index's `segment_id`).
        #[arg(long)]
        ego: String,
        /// The NGSIM data directory (segments_index.csv, scenarios_traffic.csv.gz,
        /// scenarios_lanelets.csv).
        #[arg(long, default_value = "data/ngsim")]
        data: PathBuf,
        /// Output scenario file (TOML).
        #[arg(long)]
        out: PathBuf,
    },
    /// A CommonRoad scenario file (XML, 2018b or 2020a, optionally gzipped).
    Commonroad {
        /// The CommonRoad file.
        file: PathBuf,
        /// Output scenario file (TOML).
        #[arg(long)]
        out: PathBuf,
        /// The primitives to reach the goal, `type:duration,...` (default: proposed from the
        /// goal's position and the planning problem's time).
        #[arg(long)]
        sequence: Option<String>,
        /// The planning problem (default: the file's first).
        #[arg(long)]
        planning_problem: Option<u64>,
        /// The acceleration limit the plans keep, m/s^2 (default 6.0, about half CommonRoad's
        /// vehicle limit 11.5, which is the most it takes).
        #[arg(long)]
        accel: Option<f64>,
        /// How widely to search for the sequence (without --sequence).
        #[arg(long, value_enum, default_value = "proposals")]
        search: SearchArg,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum SearchArg {
    /// The proposals along the route and the one seen from the start; then, when no proposal
    /// is accepted and the goal has no position, stops.
    Proposals,
    /// Then, when no proposal is accepted, a second stage: the stops, durations across the
    /// goal's time interval, end speeds, lane changes to either side (at most 200 candidates in
    /// all).
    Wide,
}

impl From<SearchArg> for primo::import::commonroad::Search {
    fn from(s: SearchArg) -> Self {
        match s {
            SearchArg::Proposals => primo::import::commonroad::Search::Proposals,
            SearchArg::Wide => primo::import::commonroad::Search::Wide,
        }
    }
}

#[derive(Args, Debug)]
struct PlanArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Write the samples here: CSV or JSON by the extension (.csv, .json).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write an SVG picture here: a title with the verdict and limits, the path view (the
    /// footprint every second, obstacles at the same times, the closest approaches, the whole
    /// scene as an inset), the lateral offset, speed, accelerations and jerk.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Write the plan as one self-contained HTML page here: the vehicle and every obstacle
    /// animated over time, a time slider, play/pause, speed and acceleration plots.
    #[arg(long)]
    html: Option<PathBuf>,
    /// The picture's layers to draw (default all): boundaries, obstacles, human, unoptimised,
    /// path, footprints, closest, targets, start, inset; a layer left out of the list is not
    /// drawn.
    #[arg(long, value_delimiter = ',')]
    svg_layers: Option<Vec<String>>,
    /// How to join the primitives.
    #[arg(long, value_enum, default_value = "proposed")]
    join: JoinArg,
    /// The paper's joining as it is: no optimiser, even when the scenario has limits.
    #[arg(long)]
    no_optimise: bool,
    /// Write the plan as a CommonRoad solution here (point-mass states; the scenario must come
    /// from `primo import commonroad`).
    #[arg(long)]
    commonroad_solution: Option<PathBuf>,
    /// Write the optimised trajectory re-sampled between its samples here (CSV t, x, y: the
    /// output interval divided into the fewest equal steps of at most 0.01 s), for
    /// `primo check --between`.
    #[arg(long)]
    between_out: Option<PathBuf>,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct DriveArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Planning cycles per second (a whole number of the scenario's output intervals per
    /// cycle).
    #[arg(long, default_value_t = 10.0)]
    hz: f64,
    /// How far ahead every cycle plans at least, s.
    #[arg(long, default_value_t = 5.0)]
    horizon: f64,
    /// How the planner predicts the moving obstacles: from their pose and velocity at each
    /// cycle, or (a comparison only) their recorded future.
    #[arg(long, value_enum, default_value = "constant-velocity")]
    prediction: PredictionArg,
    /// How far ahead a moving obstacle's constant-velocity prediction reaches, s, 0.01-60
    /// (beyond it the planner does not see it; one slower than 0.1 m/s is predicted 60 s).
    #[arg(long, default_value_t = primo::eval::drive::PREDICTION_HORIZON)]
    prediction_horizon: f64,
    /// When a cycle optimises again: when-needed (the executed state left the running plan,
    /// the horizon needs another primitive, or the running plan no longer holds) or always.
    #[arg(long, value_enum, default_value = "when-needed")]
    replan: ReplanArg,
    /// A tracking disturbance: the standard deviation of the executed position per axis, m.
    #[arg(long, default_value_t = 0.0)]
    noise_position: f64,
    /// A tracking disturbance: the standard deviation of the executed speed, m/s.
    #[arg(long, default_value_t = 0.0)]
    noise_speed: f64,
    /// The disturbance's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the executed trajectory here: CSV or JSON by the extension (.csv, .json).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write an SVG picture of the executed trajectory here (as `primo plan --svg` draws a
    /// plan).
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Write the drive as one self-contained HTML page here: the vehicle and every obstacle
    /// animated over time, a time slider, play/pause, speed and acceleration plots.
    #[arg(long)]
    html: Option<PathBuf>,
    /// Write the executed trajectory as a CommonRoad solution here (the scenario must come
    /// from `primo import commonroad`).
    #[arg(long)]
    commonroad_solution: Option<PathBuf>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum PredictionArg {
    /// Straight on at the velocity of each cycle's time.
    ConstantVelocity,
    /// The recorded future.
    Recorded,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum ReplanArg {
    /// Optimise again only when the running plan no longer does.
    WhenNeeded,
    /// Optimise at every cycle.
    Always,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct CheckArgs {
    /// The plan's samples (CSV with t, x, y; as `primo plan --out` writes).
    plan: PathBuf,
    /// Euclidean acceleration limit, m/s^2 (default: the scenario's).
    #[arg(long)]
    accel: Option<f64>,
    /// Longitudinal acceleration limit, m/s^2.
    #[arg(long)]
    lon: Option<f64>,
    /// Lateral acceleration limit, m/s^2.
    #[arg(long)]
    lat: Option<f64>,
    /// Jerk limit, m/s^3.
    #[arg(long)]
    jerk: Option<f64>,
    /// The scenario the plan was made for (start velocity and, unless given, limits).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The start velocity VX,VY, m/s (instead of --scenario).
    #[arg(long, value_parser = pair)]
    v0: Option<[f64; 2]>,
    /// The file is a plan re-sampled between its samples (`primo plan --between-out`): only the
    /// Euclidean limit is judged (lon, lat and jerk are judged on the output samples).
    #[arg(long)]
    between: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum JoinArg {
    /// The paper's method: one system, velocity continuous at the joins.
    Proposed,
    /// The paper's baseline: primitives chained one after the other.
    Simple,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum WidthArg {
    /// pbar = p (T'/T_k)^2 (SPEC).
    Squared,
    /// pbar = p T'/T_k (the paper's eq. 15).
    Paper,
}

#[derive(Subcommand, Debug)]
enum ScenarioCmd {
    /// A scenario of the paper's Table 2 protocol for two (or more) types of the library.
    Table2 {
        /// The types, in order, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        types: Vec<String>,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
        /// Output interval, s.
        #[arg(long, default_value_t = 0.1)]
        dt: f64,
        /// Write `[limits] accel` with this acceleration limit, m/s^2 (the protocol has none).
        #[arg(long)]
        accel: Option<f64>,
    },
}

#[derive(Subcommand, Debug)]
enum DemosCmd {
    /// One demonstration file per type from the NGSIM segments, split by kind and direction.
    Ngsim {
        /// segments.csv (samples of every segment).
        #[arg(long)]
        segments: PathBuf,
        /// segments_index.csv (kind and direction of every segment).
        #[arg(long)]
        index: PathBuf,
        /// Output directory (files <type>.csv).
        #[arg(long)]
        out: PathBuf,
        /// Also split lane keeping by start speed into lane_keep_low / lane_keep_high at this
        /// speed, m/s (`none`: no split).
        #[arg(long, default_value = "10")]
        lane_keep_split: String,
    },
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct LearnArgs {
    /// Demonstration CSV file.
    #[arg(long)]
    demos: PathBuf,
    /// Type id (the library file is <id>.toml).
    #[arg(long = "type")]
    type_id: String,
    /// Output library file.
    #[arg(long)]
    out: PathBuf,
    /// Fine-tuning parameters per axis: a number, or `auto` (99 % of the spectrum's energy).
    #[arg(long, default_value = "5")]
    j: String,
    /// Gate delay m, in samples (0 is the paper's gate).
    #[arg(long, default_value_t = 2.0)]
    gate_delay: f64,
    /// Smoothing before differencing: a local-quadratic sigma in seconds, or `none`.
    #[arg(long, default_value = DEFAULT_SMOOTHING)]
    smoothing: String,
    /// Reject demonstrations whose smoothed acceleration exceeds this, m/s^2 (`inf`: none).
    #[arg(long, default_value = DEFAULT_MAX_ACCEL)]
    max_accel: f64,
    /// Ridge term of the weight regression.
    #[arg(long, default_value_t = 1e-6)]
    ridge: f64,
    /// Overwrite `--out` even when the type already there represents these demonstrations
    /// better (without it, learning refuses and says by how much).
    #[arg(long)]
    force: bool,
}

/// Default smoothing of `primo learn` (the shipped library's).
const DEFAULT_SMOOTHING: &str = "0.3";
/// Default spike bound of `primo learn` (the shipped library's), m/s^2.
const DEFAULT_MAX_ACCEL: &str = "8";

#[derive(Args, Debug)]
struct ShowArgs {
    /// Type id (none: list the library's types).
    type_id: Option<String>,
    /// Write the type's picture (SVG) here.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// The demonstrations to draw (default: the file the type records, its learned segments).
    #[arg(long)]
    demos: Option<PathBuf>,
    /// Seed of the sampled fine-tuning parameters of the band.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
struct RegenArgs {
    /// Type id.
    #[arg(long = "type")]
    type_id: String,
    /// Duration T, s (default: the type's mean).
    #[arg(long)]
    duration: Option<f64>,
    /// Goal X,Y in the local frame, m (default: the type's mean goal).
    #[arg(long, value_parser = pair)]
    goal: Option<[f64; 2]>,
    /// Start X,Y, m.
    #[arg(long, value_parser = pair, default_value = "0,0")]
    start: [f64; 2],
    /// Initial velocity VX,VY, m/s (default: the type's mean).
    #[arg(long, value_parser = pair)]
    v0: Option<[f64; 2]>,
    /// Fine-tuning parameters, x axis (J comma-separated values; default: their mean).
    #[arg(long)]
    s_x: Option<String>,
    /// Fine-tuning parameters, y axis.
    #[arg(long)]
    s_y: Option<String>,
    /// Output interval, s.
    #[arg(long, default_value_t = 0.1)]
    dt: f64,
    /// Output CSV file (t, x, y, vx, vy, ax, ay).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Subcommand, Debug)]
enum EvalCmd {
    /// The paper's Table 1 protocol for every type of the library.
    Representation {
        /// Demonstration files a type was not learned from (each file's stem names the type).
        #[arg(long, num_args = 1..)]
        demos: Vec<PathBuf>,
        /// Also a K-fold hold-out test: each K-th of every type's usable demonstrations is held
        /// out in turn, the type relearned on the rest, and the held-out ones represented with
        /// fitted s (K = 4 holds out a quarter).
        #[arg(long)]
        holdout: Option<usize>,
        /// The J values to report.
        #[arg(long, value_delimiter = ',', default_value = "1,3,5")]
        j: Vec<usize>,
    },
    /// The paper's Table 2 for scenarios: simple vs proposed joining.
    Joining {
        /// Scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Relearn the scenarios' types with the paper's gate (m = 0) from their
        /// demonstrations first, as the paper's figures were made.
        #[arg(long)]
        paper_gate: bool,
        /// Override the scenarios' kernel-width variant.
        #[arg(long, value_enum)]
        kernel_width: Option<WidthArg>,
        /// The acceleration limit of the optimised entry, m/s^2 (default: the scenario's).
        #[arg(long)]
        accel: Option<f64>,
    },
    /// Replays (`primo import ngsim`): plan each at the human's limit and compare with the
    /// human's trajectory.
    Replay {
        /// Replay scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Drive each in a closed loop too (`primo drive`'s defaults: 10 Hz, a 5 s horizon,
        /// constant-velocity predictions reaching 3 s) and judge the executed trajectory against
        /// the human.
        #[arg(long)]
        drive: bool,
    },
    /// CommonRoad files: every planning problem imported and planned at the import's limit,
    /// judged by primo's checker (plan or why not, goal parts, peaks, planning time) with the
    /// success rate. CommonRoad's own verdict: scripts/commonroad/check.sh.
    Commonroad {
        /// CommonRoad files, or folders of them (*.xml, *.xml.gz).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// How widely the import searches for each problem's sequence.
        #[arg(long, value_enum, default_value = "proposals")]
        search: SearchArg,
    },
}

fn list(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("{v:?} is not a number"))
                .and_then(|x| {
                    if x.is_finite() {
                        Ok(x)
                    } else {
                        Err(format!("{v:?} is not finite"))
                    }
                })
        })
        .collect()
}

fn pair(s: &str) -> Result<[f64; 2], String> {
    let v = list(s)?;
    if v.len() != 2 {
        return Err(format!("expected two numbers X,Y, got {s:?}"));
    }
    Ok([v[0], v[1]])
}

/// The library directory when neither `--library` nor a scenario names one.
pub const DEFAULT_LIBRARY: &str = "library";

impl Cli {
    /// The library directory of commands without a scenario: `--library`, else the default.
    fn library_dir(&self) -> PathBuf {
        self.library
            .clone()
            .unwrap_or_else(|| PathBuf::from(DEFAULT_LIBRARY))
    }
}

/// A failure of a command: its message, exit status and the kind its JSON error document
/// names.
#[derive(Debug)]
pub struct Failure {
    /// What went wrong and what to do.
    pub message: String,
    /// Exit status (see [`status`]).
    pub code: i32,
    /// The JSON error's `kind`: `input`, `usage`, `infeasible`, `blocked`, `budget`,
    /// `no_convergence`, `solver`, `no_candidate`, `output`, `missed`, `not_compliant`.
    pub kind: &'static str,
    /// Further keys of the JSON error (the limit, the obstacle, the path, ...).
    pub details: serde_json::Map<String, serde_json::Value>,
    /// The command already printed its result document (a plan that misses, a check that
    /// fails): with `--json` no error document follows it.
    pub reported: bool,
}

impl Failure {
    /// A failure of `kind` with exit status `code`.
    pub fn new(code: i32, kind: &'static str, message: impl Into<String>) -> Failure {
        Failure {
            message: message.into(),
            code,
            kind,
            details: serde_json::Map::new(),
            reported: false,
        }
    }

    /// The JSON error document: `{"error": {"kind": ..., "message": ..., ...}}`.
    pub fn json(&self) -> serde_json::Value {
        let mut e = self.details.clone();
        e.insert("kind".into(), json!(self.kind));
        e.insert("message".into(), json!(self.message));
        e.insert("status".into(), json!(self.code));
        json!({ "error": e })
    }

    fn with(mut self, key: &str, value: serde_json::Value) -> Failure {
        self.details.insert(key.into(), value);
        self
    }
}

impl<E: Into<Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        let e = e.into();
        // The kind, its exit status and the document's further keys are the library's
        // (`primo::ErrorKind`, `Error::details`).
        let kind = e.kind();
        let mut f = Failure::new(kind.status(), kind.name(), e.to_string());
        f.details = e.details();
        f
    }
}

fn fail(message: impl Into<String>) -> Failure {
    Failure::new(status::INPUT, "input", message)
}

/// An output path that cannot be written (exit 4).
fn unwritable(path: &Path, why: impl std::fmt::Display) -> Failure {
    Failure::new(
        status::OUTPUT,
        "output",
        format!("{}: cannot write: {why}", path.display()),
    )
    .with("path", json!(path.display().to_string()))
}

/// The whole `primo` program: parses the command line, runs it, prints a failure (on stderr
/// and, with `--json`, as the error document on stdout) and returns the exit status.
pub fn main() -> i32 {
    let json_flag = std::env::args_os().skip(1).any(|a| a == "--json");
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            if !e.use_stderr() {
                // --help, --version: their text is the result.
                let text = e.render().to_string();
                stdout_line(format_args!("{}", text.trim_end()));
                return status::SUCCESS;
            }
            if json_flag {
                let text = e.render().to_string();
                let first = text
                    .lines()
                    .next()
                    .unwrap_or("")
                    .trim_start_matches("error: ");
                let f = Failure::new(status::INPUT, "usage", first);
                stdout_line(format_args!("{}", f.json()));
            }
            let _ = e.print();
            return status::INPUT;
        }
    };
    let json = cli.json;
    let code = match run(cli) {
        Ok(()) => status::SUCCESS,
        Err(f) => {
            stderr_line(format_args!("primo: {}", f.message));
            if json && !f.reported {
                stdout_line(format_args!("{}", f.json()));
            }
            f.code
        }
    };
    match STDOUT_ERROR.lock().ok().and_then(|s| s.clone()) {
        Some(e) if code == status::SUCCESS => {
            stderr_line(format_args!("primo: {e}"));
            status::OUTPUT
        }
        _ => code,
    }
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), Failure> {
    match &cli.command {
        Command::Demos(DemosCmd::Ngsim {
            segments,
            index,
            out,
            lane_keep_split,
        }) => {
            let split = match lane_keep_split.as_str() {
                "none" => None,
                v => match v.parse::<f64>() {
                    Ok(x) if x.is_finite() && x > 0.0 => Some(x),
                    _ => {
                        return Err(fail(format!(
                            "--lane-keep-split: {v:?} is neither `none` nor a positive speed"
                        )))
                    }
                },
            };
            demos_ngsim(&cli, segments, index, out, split)
        }
        Command::Learn(a) => learn_cmd(&cli, a),
        Command::Regen(a) => regen_cmd(&cli, a),
        Command::Show(a) => show_cmd(&cli, a),
        Command::Eval(EvalCmd::Representation { demos, holdout, j }) => {
            eval_representation(&cli, demos, *holdout, j)
        }
        Command::Plan(a) => plan_cmd(&cli, a),
        Command::Drive(a) => drive_cmd(&cli, a),
        Command::Check(a) => check_cmd(&cli, a),
        Command::Scenario(ScenarioCmd::Table2 {
            types,
            out,
            dt,
            accel,
        }) => scenario_table2(&cli, types, out, *dt, *accel),
        Command::Eval(EvalCmd::Joining {
            scenarios,
            paper_gate,
            kernel_width,
            accel,
        }) => eval_joining(&cli, scenarios, *paper_gate, *kernel_width, *accel),
        Command::Eval(EvalCmd::Replay { scenarios, drive }) => eval_replay(&cli, scenarios, *drive),
        Command::Eval(EvalCmd::Commonroad { paths, search }) => {
            eval_commonroad(&cli, paths, (*search).into())
        }
        Command::Import(ImportCmd::Ngsim {
            scenario,
            ego,
            data,
            out,
        }) => {
            check_output(out)?;
            let started = std::time::Instant::now();
            let d = primo::import::ngsim::Data::load_scenario(data, scenario)?;
            let sc = d.replay(scenario, ego)?;
            write_imported(&cli, &sc, out, started)
        }
        Command::Import(ImportCmd::Commonroad {
            file,
            out,
            sequence,
            planning_problem,
            accel,
            search,
        }) => {
            check_output(out)?;
            if let Some(a) = accel {
                let hard = primo::import::commonroad::EGO_ACCEL;
                if !(a.is_finite() && *a > 0.0 && *a <= hard) {
                    return Err(fail(format!(
                        "--accel {a}: expected an acceleration limit in (0, {hard}] m/s^2 (CommonRoad's vehicle limit is {hard})"
                    )));
                }
            }
            let started = std::time::Instant::now();
            let seq = sequence
                .as_deref()
                .map(primo::import::commonroad::parse_sequence)
                .transpose()
                .map_err(fail)?;
            let lib = Library::load(&cli.library_dir())?;
            let mut sc = primo::import::commonroad::import_with(
                file,
                seq.as_deref(),
                *planning_problem,
                (*search).into(),
                &lib,
            )?;
            if let (Some(a), Some(l)) = (accel, sc.limits.as_mut()) {
                l.accel = *a;
                // The vehicle's own limit stays at least the comfort limit given.
                sc.vehicle.max_accel = sc.vehicle.max_accel.map(|m| m.max(*a));
            }
            write_imported(&cli, &sc, out, started)
        }
    }
}

/// Writes an imported scenario and prints what it holds.
fn write_imported(
    cli: &Cli,
    sc: &Scenario,
    out: &Path,
    started: std::time::Instant,
) -> Result<(), Failure> {
    write_file(out, &sc.to_toml())?;
    let moving = sc
        .obstacles
        .iter()
        .filter(|o| !o.trajectory().is_empty())
        .count();
    let boundaries = sc
        .obstacles
        .iter()
        .filter(|o| matches!(o, primo::scenario::Obstacle::Polyline { .. }))
        .count();
    let statics = sc.obstacles.len() - moving - boundaries;
    let unsupported = sc
        .source
        .as_ref()
        .map(|s| s.unsupported.clone())
        .unwrap_or_default();
    // The sequence, or each candidate's when the import proposes several (`sequence = "auto"`).
    let sequences: Vec<String> = match &sc.select {
        None => vec![sc
            .sequence
            .iter()
            .map(|e| format!("{}:{}", e.primitive, e.duration))
            .collect::<Vec<_>>()
            .join(",")],
        Some(sel) => sel
            .candidates
            .iter()
            .map(|c| {
                c.primitives
                    .iter()
                    .zip(&c.durations)
                    .map(|(t, d)| {
                        let ds: Vec<String> = d.iter().map(|d| d.to_string()).collect();
                        format!("{t}:{}", ds.join("|"))
                    })
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect(),
    };
    let run_time = started.elapsed().as_secs_f64();
    if cli.json {
        println!(
            "{}",
            json!({
                "out": out.display().to_string(),
                "sequence": if sc.select.is_none() {
                    json!(sc
                        .sequence
                        .iter()
                        .map(|e| format!("{}:{}", e.primitive, e.duration))
                        .collect::<Vec<_>>())
                } else {
                    json!(null)
                },
                "candidates": sequences,
                "moving_obstacles": moving,
                "static_obstacles": statics,
                "road_boundaries": boundaries,
                "limit_accel": sc.limits.map(|l| l.accel),
                "unsupported": unsupported,
                "timing": {"run_time_s": run_time},
            })
        );
    } else {
        println!(
            "{}: {} {}, {moving} moving obstacles, {statics} static, {boundaries} road boundaries{}",
            out.display(),
            if sc.select.is_none() {
                "sequence"
            } else {
                "candidate sequences"
            },
            sequences.join("; "),
            sc.limits
                .map(|l| format!(", acceleration limit {:.3} m/s^2", l.accel))
                .unwrap_or_default()
        );
        for u in &unsupported {
            eprintln!("not imported: {u}");
        }
        eprintln!("imported in {:.2} ms", run_time * 1e3);
    }
    Ok(())
}

fn eval_commonroad(
    cli: &Cli,
    paths: &[PathBuf],
    search: primo::import::commonroad::Search,
) -> Result<(), Failure> {
    use primo::eval::commonroad::{self, Outcome};
    let files = commonroad::files_of(paths).map_err(fail)?;
    let lib = Library::load(&cli.library_dir())?;
    let mut rows = vec![];
    for f in &files {
        eprintln!("planning {}", f.display());
        rows.extend(commonroad::evaluate_file_with(f, &lib, search));
    }
    let sum = commonroad::summary(&rows);
    if cli.json {
        let timing: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                let t = match &r.outcome {
                    Outcome::Planned(p) => Some(p.plan_time_s),
                    Outcome::NoPlan { plan_time_s, .. } => Some(*plan_time_s),
                    Outcome::NotImported { .. } => None,
                };
                json!({"file": r.file, "problem": r.problem, "plan_time_s": t})
            })
            .collect();
        // Timings apart, so that the rest is the same on every run.
        let mut problems = serde_json::to_value(&rows).unwrap_or_default();
        if let Some(list) = problems.as_array_mut() {
            for v in list {
                if let Some(o) = v.get_mut("outcome").and_then(|o| o.as_object_mut()) {
                    o.remove("plan_time_s");
                }
                if let Some(o) = v.as_object_mut() {
                    o.remove("plan_time_s");
                }
            }
        }
        let mut summary = serde_json::to_value(&sum).unwrap_or_default();
        let mut times = json!({"problems": timing});
        if let Some(o) = summary.as_object_mut() {
            for k in ["plan_time_median_s", "plan_time_max_s"] {
                if let Some(v) = o.remove(k) {
                    times[k] = v;
                }
            }
        }
        println!(
            "{}",
            json!({"problems": problems, "summary": summary, "timing": times})
        );
        return Ok(());
    }
    println!(
        "{:<32} {:>7} {:<9} {:>5} {:>6} {:>6} {:>6} {:>8}  goal or why",
        "file", "problem", "outcome", "limit", "a_max", "lon", "lat", "plan ms"
    );
    for r in &rows {
        match &r.outcome {
            Outcome::NotImported { error } => println!(
                "{:<32} {:>7} {:<9} {:>5} {:>6} {:>6} {:>6} {:>8}  {error}",
                r.file, r.problem, "no import", "", "", "", "", ""
            ),
            Outcome::NoPlan {
                error, plan_time_s, ..
            } => println!(
                "{:<32} {:>7} {:<9} {:>5} {:>6} {:>6} {:>6} {:>8.1}  {error}",
                r.file,
                r.problem,
                "no plan",
                "",
                "",
                "",
                "",
                plan_time_s * 1e3
            ),
            Outcome::Planned(p) => {
                let mut why = match &p.goal {
                    Some(g) => g.to_string(),
                    None => "no goal".into(),
                };
                if !p.compliant {
                    why.push_str("; breaks the limit");
                }
                if !p.collision_free {
                    why.push_str("; touches an obstacle");
                }
                println!(
                    "{:<32} {:>7} {:<9} {:>5.1} {:>6.2} {:>6.2} {:>6.2} {:>8.1}  {why}",
                    r.file,
                    r.problem,
                    if p.success { "success" } else { "missed" },
                    p.limit,
                    p.a_max,
                    p.a_lon_max,
                    p.a_lat_max,
                    p.plan_time_s * 1e3
                )
            }
        }
    }
    println!(
        "{} planning problems in {} files: {} imported, {} planned, {} meet their goal, {} successes ({:.1} %); planning time median {:.1} ms, max {:.1} ms; {} plans over a limit between their samples (every 0.01 s)",
        sum.problems,
        files.len(),
        sum.imported,
        sum.planned,
        sum.goal_met,
        sum.success,
        100.0 * sum.rate,
        sum.plan_time_median_s * 1e3,
        sum.plan_time_max_s * 1e3,
        sum.over_between_samples
    );
    Ok(())
}

fn eval_replay(cli: &Cli, scenarios: &[PathBuf], drive: bool) -> Result<(), Failure> {
    use primo::eval::replay::Driven;
    let mut rows = vec![];
    let mut driven: Vec<Option<Result<Driven, String>>> = vec![];
    for path in scenarios {
        let (sc, lib) = load_scenario(cli, path)?;
        eprintln!("replaying {}", path.display());
        let r = primo::eval::replay::evaluate(&sc, &lib)
            .map_err(|m| fail(format!("{}: {m}", path.display())))?;
        driven.push(drive.then(|| {
            let planner = primo::plan::planner::Planner::new(lib);
            primo::eval::replay::driven(&sc, &planner, &Default::default())
        }));
        rows.push((path.display().to_string(), r));
    }
    if cli.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(path, r)| {
                let mut v = json!({
                    "scenario": path,
                    "segment": r.segment,
                    "primitive": r.primitive,
                    "limit_accel": r.limit,
                    "human_collision_free": r.human_collision.is_none(),
                    "human_collision": r.human_collision,
                    "human_peak_accel": r.human_peaks.accel,
                    "human_peak_lon_1s": r.human_peaks.lon_1s,
                    "human_peak_lat_1s": r.human_peaks.lat_1s,
                    "index_peak_lon": r.index_peaks.map(|p| p[0]),
                    "index_peak_lat": r.index_peaks.map(|p| p[1]),
                    "planned": r.plan.is_ok(),
                });
                match &r.plan {
                    Ok(p) => {
                        v["collision_free"] = json!(p.collision.is_none());
                        v["collision"] = json!(p.collision);
                        v["compliant"] = json!(p.compliant);
                        v["mean_deviation_m"] = json!(p.mean_deviation);
                        v["max_deviation_m"] = json!(p.max_deviation);
                        v["plan_peak_accel"] = json!(p.peaks.accel);
                        v["plan_peak_lon_1s"] = json!(p.peaks.lon_1s);
                        v["plan_peak_lat_1s"] = json!(p.peaks.lat_1s);
                        v["plan_peak_jerk"] = json!(p.peak_jerk);
                    }
                    Err(e) => v["error"] = json!(e),
                }
                v
            })
            .zip(&driven)
            .map(|(mut v, d)| {
                match d {
                    Some(Ok(d)) => {
                        let mut j = json!(d);
                        j.as_object_mut().map(|o| o.remove("cycle_ms"));
                        v["drive"] = j;
                    }
                    Some(Err(e)) => v["drive"] = json!({ "error": e }),
                    None => {}
                }
                v
            })
            .collect();
        let timing: Vec<serde_json::Value> = rows
            .iter()
            .zip(&driven)
            .map(|((path, r), d)| {
                let mut t = json!({"scenario": path, "run_time_s": r.plan.as_ref().ok().map(|p| p.run_time)});
                if let Some(Ok(d)) = d {
                    t["drive_cycle_ms"] = json!(d.cycle_ms);
                }
                t
            })
            .collect();
        println!("{}", json!({ "replays": v, "timing": {"replays": timing} }));
        return Ok(());
    }
    println!(
        "{:<16} {:<18} {:>6} {:>6} | {:>5} {:>5} {:>6} {:>6} | {:>6} {:>11} {:>11}",
        "segment",
        "primitive",
        "limit",
        "human",
        "free",
        "comp",
        "mean_d",
        "max_d",
        "a_max",
        "lon_1s p/h",
        "lat_1s p/h"
    );
    for (_, r) in &rows {
        let human = if r.human_collision.is_some() {
            "hits"
        } else {
            "free"
        };
        match &r.plan {
            Ok(p) => println!(
                "{:<16} {:<18} {:>6.2} {:>6} | {:>5} {:>5} {:>6.2} {:>6.2} | {:>6.2} {:>5.2}/{:<5.2} {:>5.2}/{:<5.2}",
                r.segment,
                r.primitive,
                r.limit,
                human,
                if p.collision.is_none() { "yes" } else { "no" },
                if p.compliant { "yes" } else { "no" },
                p.mean_deviation,
                p.max_deviation,
                p.peaks.accel,
                p.peaks.lon_1s,
                r.human_peaks.lon_1s,
                p.peaks.lat_1s,
                r.human_peaks.lat_1s
            ),
            Err(e) => println!(
                "{:<16} {:<18} {:>6.2} {:>6} | no plan: {e}",
                r.segment, r.primitive, r.limit, human
            ),
        }
    }
    for (_, r) in &rows {
        if let Some(h) = &r.human_collision {
            println!(
                "note: {}: the human's own trajectory touches {} at t = {:.1} s (depth {:.2} m)",
                r.segment, h.obstacle, h.t, h.depth
            );
        }
    }
    if drive {
        println!(
            "closed loop (10 Hz, 5 s horizon, constant-velocity predictions reaching {} s):\n{:<16} {:>5} {:>5} {:>6} {:>6} | {:>11} {:>11} | {:>7} {:>6} {:>5} {:>5}",
            primo::eval::drive::PREDICTION_HORIZON,
            "segment",
            "free",
            "comp",
            "mean_d",
            "max_d",
            "lon_1s e/h",
            "lat_1s e/h",
            "reached",
            "cycles",
            "kept",
            "brake"
        );
        for ((_, r), d) in rows.iter().zip(&driven) {
            match d {
                Some(Ok(d)) => println!(
                    "{:<16} {:>5} {:>5} {:>6.2} {:>6.2} | {:>5.2}/{:<5.2} {:>5.2}/{:<5.2} | {:>7} {:>6} {:>5} {:>5}",
                    r.segment,
                    if d.collision.is_none() { "yes" } else { "no" },
                    if d.compliant { "yes" } else { "no" },
                    d.mean_deviation,
                    d.max_deviation,
                    d.peaks.lon_1s,
                    r.human_peaks.lon_1s,
                    d.peaks.lat_1s,
                    r.human_peaks.lat_1s,
                    d.reached_at.map_or("no".to_string(), |t| format!("{t:.1} s")),
                    d.cycles,
                    d.kept,
                    d.braking,
                ),
                Some(Err(e)) => println!("{:<16} no drive: {e}", r.segment),
                None => {}
            }
        }
        for ((_, r), d) in rows.iter().zip(&driven) {
            if let Some(Ok(d)) = d {
                eprintln!(
                    "{}: cycle time p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                    r.segment, d.cycle_ms.p50, d.cycle_ms.p99, d.cycle_ms.max
                );
            }
        }
    }
    Ok(())
}

fn write_file(path: &Path, text: &str) -> Result<(), Failure> {
    write_outputs(vec![(path.to_path_buf(), text.as_bytes().to_vec())])
}

/// The directory `path` is written into.
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks, before any work, that `path` can be written: it is not a directory, its directory
/// exists and a file can be created there (a probe file, removed at once). Exit 4 when not.
fn check_output(path: &Path) -> Result<(), Failure> {
    if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
        return Err(unwritable(path, "it is a directory; give a file name"));
    }
    let dir = parent_dir(path);
    match std::fs::metadata(&dir) {
        Err(e) => return Err(unwritable(path, e)),
        Ok(m) if !m.is_dir() => {
            return Err(unwritable(
                path,
                format!("{} is not a directory", dir.display()),
            ))
        }
        Ok(_) => {}
    }
    let probe = dir.join(format!(".primo-probe.{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(unwritable(path, e)),
    }
}

/// Checks every given output path (see [`check_output`]).
fn check_outputs<'a>(paths: impl IntoIterator<Item = &'a Option<PathBuf>>) -> Result<(), Failure> {
    let mut seen: Vec<&PathBuf> = vec![];
    for p in paths.into_iter().flatten() {
        check_output(p)?;
        // Two outputs to one file: one would replace the other (and their temporary files
        // would be the same).
        if seen.contains(&p) {
            return Err(fail(format!(
                "{}: given for two outputs; give each its own file",
                p.display()
            )));
        }
        seen.push(p);
    }
    Ok(())
}

/// Writes every output, all or none: each goes to a temporary file beside its path (written
/// and synced), and only when all of them are there are they renamed over their paths. A
/// failure removes the temporaries and leaves every path as it was (exit 4).
fn write_outputs(files: Vec<(PathBuf, Vec<u8>)>) -> Result<(), Failure> {
    let mut staged: Vec<(PathBuf, PathBuf)> = vec![];
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = std::fs::remove_file(tmp);
        }
    };
    for (path, bytes) in &files {
        let name = match path.file_name() {
            Some(n) => n.to_string_lossy().to_string(),
            None => {
                cleanup(&staged);
                return Err(unwritable(path, "no file name"));
            }
        };
        let tmp = parent_dir(path).join(format!(".{name}.{}.tmp", std::process::id()));
        let r = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        })();
        staged.push((tmp, path.clone()));
        if let Err(e) = r {
            cleanup(&staged);
            return Err(unwritable(path, e));
        }
    }
    for (k, (tmp, path)) in staged.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            cleanup(&staged[k..]);
            return Err(unwritable(path, e));
        }
        if let Ok(d) = std::fs::File::open(parent_dir(path)) {
            let _ = d.sync_all();
        }
    }
    for (path, _) in &files {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

fn demos_ngsim(
    cli: &Cli,
    segments: &Path,
    index: &Path,
    out: &Path,
    split: Option<f64>,
) -> Result<(), Failure> {
    if out.exists() && !out.is_dir() {
        return Err(unwritable(out, "it is not a directory"));
    }
    if !out.exists() {
        check_output(out)?;
    }
    let files = ngsim::demo_files(segments, index, split)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Write {
        path: out.display().to_string(),
        source,
    })?;
    let mut report = vec![];
    let mut outputs = vec![];
    for (ty, (n, text)) in &files {
        let path = out.join(format!("{ty}.csv"));
        outputs.push((path.clone(), text.as_bytes().to_vec()));
        report.push(json!({"type": ty, "file": path.display().to_string(), "segments": n}));
    }
    write_outputs(outputs)?;
    if cli.json {
        println!("{}", json!({ "files": report }));
    } else {
        for r in &report {
            println!(
                "{:<20} {:>4} segments  {}",
                r["type"].as_str().unwrap_or(""),
                r["segments"],
                r["file"].as_str().unwrap_or("")
            );
        }
    }
    Ok(())
}

fn parse_smoothing(s: &str) -> Result<Smoothing, Failure> {
    if s == "none" {
        return Ok(Smoothing::None);
    }
    match s.parse::<f64>() {
        Ok(sigma) if sigma.is_finite() && sigma > 0.0 => Ok(Smoothing::LocalQuadratic { sigma }),
        _ => Err(fail(format!(
            "--smoothing: {s:?} is neither `none` nor a positive sigma in seconds"
        ))),
    }
}

/// The demonstrations' path as stored in a type file: relative to the type file's directory
/// when it lies below it, absolute otherwise.
fn provenance(demos: &Path, out: &Path) -> String {
    let abs = std::fs::canonicalize(demos).unwrap_or_else(|_| demos.to_path_buf());
    let dir = out
        .parent()
        .map(|d| {
            if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            }
        })
        .and_then(|d| std::fs::canonicalize(d).ok());
    match dir.and_then(|d| abs.strip_prefix(&d).ok().map(|p| p.to_path_buf())) {
        Some(rel) => rel.display().to_string(),
        None => abs.display().to_string(),
    }
}

fn learn_cmd(cli: &Cli, a: &LearnArgs) -> Result<(), Failure> {
    let j = if a.j == "auto" {
        JChoice::Energy(0.99)
    } else {
        match a.j.parse::<usize>() {
            Ok(j) if j > 0 => JChoice::Given(j),
            _ => {
                return Err(fail(format!(
                    "--j: {:?} is neither a positive number nor `auto`",
                    a.j
                )))
            }
        }
    };
    let settings = LearnSettings {
        model: Model {
            gate_delay: a.gate_delay,
            ..Model::default()
        },
        j,
        ridge: a.ridge,
        preparation: Preparation {
            smoothing: parse_smoothing(&a.smoothing)?,
            max_accel: a.max_accel,
        },
    };
    check_output(&a.out)?;
    let demos = demo::read_file(&a.demos)?;
    let learned = learn::learn(&a.type_id, &demos, &provenance(&a.demos, &a.out), &settings)?;
    let ty = &learned.ty;
    for r in &ty.learning.rejected {
        eprintln!("rejected {}: {}", r.segment, r.reason);
    }
    let acc = eval::accuracy(
        ty,
        &learned.prepared,
        &eval::learned_s(ty),
        &Integrator::default(),
    )?;
    if a.out.exists() {
        match eval::existing_accuracy(&a.out, &demos) {
            Err(why) => eprintln!("replacing {}: {why}", a.out.display()),
            Ok(old) if eval::represents_worse(acc.mean_d, old) => {
                let what = format!(
                    "{}: the type there represents these demonstrations better (mean_d {old:.4} m) than the new one ({:.4} m)",
                    a.out.display(),
                    acc.mean_d
                );
                if !a.force {
                    return Err(fail(format!(
                        "{what}; not overwritten (pass --force to overwrite)"
                    )));
                }
                eprintln!("{what}; overwriting it (--force)");
            }
            Ok(_) => {}
        }
    }
    ty.save(&a.out)?;
    eprintln!("wrote {}", a.out.display());
    if cli.json {
        println!(
            "{}",
            json!({
                "type": ty.id, "q": ty.q(), "j": ty.j(), "rejected": ty.learning.rejected.len(),
                "mean_d": acc.mean_d, "mean_v": acc.mean_v,
                "spectrum": {"x": ty.shape.singular_values_x, "y": ty.shape.singular_values_y},
                "out": a.out.display().to_string(),
            })
        );
    } else {
        println!(
            "{}: learned from {} demonstrations ({} rejected), J = {}, mean_d = {:.4} m, mean_v = {:.4} m/s",
            ty.id,
            ty.q(),
            ty.learning.rejected.len(),
            ty.j(),
            acc.mean_d,
            acc.mean_v
        );
    }
    Ok(())
}

fn show_cmd(cli: &Cli, a: &ShowArgs) -> Result<(), Failure> {
    use primo::output::show;
    if a.type_id.is_none() && (a.svg.is_some() || a.demos.is_some()) {
        return Err(fail(
            "--svg and --demos need a type: primo show TYPE --svg FILE",
        ));
    }
    let lib = Library::load(&cli.library_dir())?;
    let Some(id) = &a.type_id else {
        let all: Vec<serde_json::Value> = lib.types.values().map(show::figures).collect();
        if cli.json {
            println!(
                "{}",
                json!({"library": lib.dir.display().to_string(), "types": all})
            );
            return Ok(());
        }
        println!("library {}: {} types", lib.dir.display(), all.len());
        println!(
            "{:<18} {:>2} {:>3} {:>7}  {:<18} {:<12} {:<18}",
            "type", "J", "Q", "kernels", "duration s", "speed m/s", "mean goal m"
        );
        for f in &all {
            let r = |k: &str| {
                format!(
                    "{:.1}-{:.1}",
                    f[k][0].as_f64().unwrap_or(f64::NAN),
                    f[k][1].as_f64().unwrap_or(f64::NAN)
                )
            };
            println!(
                "{:<18} {:>2} {:>3} {:>7}  {:<18} {:<12} ({:.1}, {:.1})",
                f["id"].as_str().unwrap_or("?"),
                f["j"].as_u64().unwrap_or(0),
                f["q"].as_u64().unwrap_or(0),
                f["kernels"].as_u64().unwrap_or(0),
                format!(
                    "{:.2} ({})",
                    f["duration"].as_f64().unwrap_or(f64::NAN),
                    r("duration_range")
                ),
                r("speed_range"),
                f["goal"][0].as_f64().unwrap_or(f64::NAN),
                f["goal"][1].as_f64().unwrap_or(f64::NAN)
            );
        }
        return Ok(());
    };
    let ty = lib.get(id)?;
    check_outputs([&a.svg])?;
    let shown = if a.svg.is_some() || cli.json {
        let (path, only_learned) = match &a.demos {
            Some(p) => (p.clone(), false),
            None => (ty.demos_path(&lib.dir), true),
        };
        let read = primo::learn::demo::read_file(&path).map_err(|e| e.to_string());
        let demos = show::Demos::of(ty, &path, read, only_learned);
        if let Some(why) = &demos.missing {
            eprintln!("note: demonstrations not drawn: {why}");
        }
        Some(show::shown(ty, demos, a.seed, show::BAND_SAMPLES)?)
    } else {
        None
    };
    if let (Some(svg), Some(s)) = (&a.svg, &shown) {
        write_outputs(vec![(svg.clone(), show::picture(s).into_bytes())])?;
    }
    if cli.json {
        let mut v = json!(shown);
        v["library"] = json!(lib.dir.display().to_string());
        println!("{v}");
        return Ok(());
    }
    let f = show::figures(ty);
    println!("{} (library {})", ty.id, lib.dir.display());
    println!(
        "  J = {} basis shapes of {} kernels, learned from Q = {} demonstrations ({} rejected) of {}",
        f["j"], f["kernels"], f["q"], f["rejected"], ty.learning.demos
    );
    let pair = |r: [f64; 2]| format!("{:.2}-{:.2}", r[0], r[1]);
    let n = &ty.nominal;
    println!(
        "  duration mean {:.2} s, range {} s; start speed {} m/s",
        n.duration,
        pair(n.duration_range),
        pair(n.speed0_range)
    );
    println!(
        "  mean goal ({:.2}, {:.2}) m, x {} m, y {} m (the start's frame)",
        n.goal[0],
        n.goal[1],
        pair(n.goal_x_range),
        pair(n.goal_y_range)
    );
    let sv = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.3e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("  singular values x: {}", sv(&ty.shape.singular_values_x));
    println!("  singular values y: {}", sv(&ty.shape.singular_values_y));
    Ok(())
}

fn regen_cmd(cli: &Cli, a: &RegenArgs) -> Result<(), Failure> {
    let lib = Library::load(&cli.library_dir())?;
    let ty = lib.get(&a.type_id)?;
    let nominal = Request::nominal(ty);
    let parse_s = |flag: &str, v: &Option<String>, default: Vec<f64>| match v {
        Some(text) => list(text).map_err(|e| fail(format!("{flag}: {e}"))),
        None => Ok(default),
    };
    let s_x = parse_s("--s-x", &a.s_x, nominal.s_x.clone())?;
    let s_y = parse_s("--s-y", &a.s_y, nominal.s_y.clone())?;
    let req = Request {
        duration: a.duration.unwrap_or(nominal.duration),
        start: a.start,
        goal: a.goal.unwrap_or(nominal.goal),
        v0: a.v0.unwrap_or(nominal.v0),
        s_x,
        s_y,
    };
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(fail(format!(
            "--dt must be a positive number of seconds, got {}",
            a.dt
        )));
    }
    regen::validate(ty, &req)?;
    check_output(&a.out)?;
    if req.duration / a.dt > 1e6 {
        return Err(fail(
            "--dt: more than a million samples; use a larger interval",
        ));
    }
    let times = regen::sample_times(req.duration, a.dt);
    let tr = regen::regenerate(ty, &req, &times, &Integrator::default())?;
    let rows = (0..tr.t.len()).map(|i| {
        vec![
            tr.t[i], tr.p[0][i], tr.p[1][i], tr.v[0][i], tr.v[1][i], tr.a[0][i], tr.a[1][i],
        ]
    });
    write_file(
        &a.out,
        &primo::csv::to_string(&["t", "x", "y", "vx", "vy", "ax", "ay"], rows),
    )?;
    let n = tr.t.len() - 1;
    let a_max = (0..tr.t.len())
        .map(|i| tr.a[0][i].hypot(tr.a[1][i]))
        .fold(0.0, f64::max);
    let end = [tr.p[0][n], tr.p[1][n]];
    if cli.json {
        println!(
            "{}",
            json!({"type": ty.id, "samples": tr.t.len(), "duration": req.duration, "end": end,
                   "goal": req.goal, "a_max": a_max, "out": a.out.display().to_string()})
        );
    } else {
        println!(
            "{}: {} samples over {} s, end ({:.3}, {:.3}) m for goal ({:.3}, {:.3}) m, peak |a| {:.3} m/s^2 -> {}",
            ty.id,
            tr.t.len(),
            req.duration,
            end[0],
            end[1],
            req.goal[0],
            req.goal[1],
            a_max,
            a.out.display()
        );
    }
    Ok(())
}

fn type_demos(lib: &Library, ty: &PrimitiveType) -> Result<Vec<demo::Demonstration>, Failure> {
    Ok(demo::read_file(&ty.demos_path(&lib.dir))?)
}

fn eval_representation(
    cli: &Cli,
    demos: &[PathBuf],
    holdout: Option<usize>,
    js: &[usize],
) -> Result<(), Failure> {
    let lib = Library::load(&cli.library_dir())?;
    let integ = Integrator::default();
    let mut out = vec![];
    if let Some(k) = holdout {
        if k < 2 {
            return Err(fail(
                "--holdout K needs K >= 2 (every K-th demonstration is held out)",
            ));
        }
    }
    let entries: Vec<(String, Option<PathBuf>)> = if demos.is_empty() {
        lib.types.keys().map(|k| (k.clone(), None)).collect()
    } else {
        demos
            .iter()
            .map(|p| {
                let stem = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_string())
                    .unwrap_or_default();
                (stem, Some(p.clone()))
            })
            .collect()
    };
    for (id, file) in entries {
        let ty = lib.get(&id)?;
        eprintln!("evaluating {id}");
        let own = type_demos(&lib, ty)?;
        let mut entry = json!({
            "type": id,
            "spectrum": {"x": ty.shape.singular_values_x, "y": ty.shape.singular_values_y},
            "rejected": ty.learning.rejected.len(),
        });
        match &file {
            None => {
                let rows = eval::table1(ty, &own, js, &integ)?;
                entry["q"] = json!(ty.q());
                entry["rows"] = json!(rows);
            }
            Some(f) => {
                let unseen = demo::read_file(f)?;
                let (rows, used) = eval::table1_unseen(ty, &own, &unseen, js, &integ)?;
                entry["demos"] = json!(f.display().to_string());
                entry["q"] = json!(used);
                entry["rows"] = json!(rows);
            }
        }
        if let Some(k) = holdout {
            let h = eval::holdout(ty, &own, k, js, &integ)?;
            entry["holdout"] = json!(h);
        }
        out.push(entry);
    }
    if cli.json {
        println!("{}", json!({ "types": out }));
        return Ok(());
    }
    println!(
        "{:<20} {:>4} {:>3} {:>11} {:>13}",
        "type", "Q", "J", "mean_d (m)", "mean_v (m/s)"
    );
    for e in &out {
        let name = e["type"].as_str().unwrap_or("");
        for r in e["rows"].as_array().into_iter().flatten() {
            println!(
                "{:<20} {:>4} {:>3} {:>11.4} {:>13.4}",
                name,
                e["q"],
                r["j"],
                r["mean_d"].as_f64().unwrap_or(f64::NAN),
                r["mean_v"].as_f64().unwrap_or(f64::NAN)
            );
        }
        if let Some(h) = e.get("holdout") {
            for (label, key) in [("train", "train"), ("held out", "test")] {
                for r in h[key].as_array().into_iter().flatten() {
                    println!(
                        "{:<20} {:>4} {:>3} {:>11.4} {:>13.4}   ({label}, {}-fold hold-out)",
                        name,
                        h["q"],
                        r["j"],
                        r["mean_d"].as_f64().unwrap_or(f64::NAN),
                        r["mean_v"].as_f64().unwrap_or(f64::NAN),
                        h["folds"]
                    );
                }
            }
        }
        let fmt = |v: &serde_json::Value| {
            v.as_array()
                .into_iter()
                .flatten()
                .take(8)
                .map(|x| format!("{:.2}", x.as_f64().unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!("{:<20} spectrum x: {}", "", fmt(&e["spectrum"]["x"]));
        println!("{:<20} spectrum y: {}", "", fmt(&e["spectrum"]["y"]));
    }
    Ok(())
}

/// A scenario and its library: `--library` when given (an explicit flag beats the file's key),
/// else the scenario's `library` (relative to its file), else the default `library`.
fn load_scenario(cli: &Cli, path: &Path) -> Result<(Scenario, Library), Failure> {
    let sc = Scenario::load(path)?;
    let dir = match &cli.library {
        Some(flag) => flag.clone(),
        None => sc.library_dir(Some(path), Path::new(DEFAULT_LIBRARY)),
    };
    let lib = Library::load(&dir)?;
    Ok((sc, lib))
}

/// `--between-out` needs an optimised plan with samples further apart than the finer interval.
fn check_between_out(sc: &Scenario, a: &PlanArgs) -> Result<(), Failure> {
    let Some(path) = &a.between_out else {
        return Ok(());
    };
    let why = if sc.limits.is_none() {
        Some("the scenario has no [limits] (only optimised plans are re-sampled)")
    } else if a.no_optimise || matches!(a.join, JoinArg::Simple) {
        Some("only optimised plans are re-sampled (drop --no-optimise and --join simple)")
    } else if primo::plan::check::fine_interval(sc.dt) >= sc.dt {
        Some("the output interval is already that fine: nothing lies between its samples")
    } else if path.extension().and_then(|e| e.to_str()) != Some("csv") {
        Some("the extension must be .csv")
    } else {
        None
    };
    match why {
        Some(w) => Err(fail(format!("--between-out {}: {w}", path.display()))),
        None => Ok(()),
    }
}

/// The plan's trajectory between its samples as CSV `t, x, y`.
fn between_text(p: &Plan) -> Result<String, Failure> {
    let b = p.between_samples.as_ref().ok_or_else(|| {
        fail("--between-out: the plan was not re-sampled between its samples (its re-joining failed)")
    })?;
    let t0 = p.samples.first().map_or(0.0, |s| s.t);
    Ok(primo::csv::to_string(
        &["t", "x", "y"],
        b.points
            .iter()
            .enumerate()
            .map(|(i, q)| vec![t0 + i as f64 * b.interval, q[0], q[1]]),
    ))
}

fn samples_text(p: &Plan, path: &Path) -> Result<String, Failure> {
    match samples::Format::of_path(path) {
        Some(format) => Ok(samples::to_string(p, format)),
        None => Err(fail(format!(
            "--out {}: the extension must be .csv or .json",
            path.display()
        ))),
    }
}

fn print_plan_summary(p: &Plan, sc: &Scenario, label: &str) {
    let how = match p.join {
        JoinMode::Driven => "the closed loop's steps".to_string(),
        JoinMode::Braking => "braking to a stop".to_string(),
        mode => format!("{mode:?} joining, {} angle iterations", p.iterations),
    };
    println!(
        "{label}: {} samples over {} s, {how}",
        p.samples.len(),
        p.samples.last().map(|s| s.t).unwrap_or(0.0),
    );
    println!(
        "  {:>6} {:<20} {:>14} {:>17}",
        "target", "primitive", "deviation (m)", "end distance (m)"
    );
    for (k, e) in sc.sequence.iter().enumerate() {
        println!(
            "  {:>6} {:<20} {:>14.4} {:>17.4}",
            k + 1,
            e.primitive,
            p.metrics.delta_d[k],
            p.metrics.end_distance[k]
        );
    }
    for m in p.missed_targets() {
        println!("  target: {m}");
    }
    if let Some(g) = &p.goal {
        println!("  goal: {g}");
    }
    println!(
        "  a_max {:.3} m/s^2 at {:.1} s; within 1 s of the joins {:.3} m/s^2 (per join: {})",
        p.metrics.a_max,
        p.metrics.a_max_t,
        p.metrics.a_max_join,
        p.metrics
            .a_max_per_join
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(b) = &p.between_samples {
        let judged = sc.limits.is_some_and(|l| l.between_samples);
        for k in &b.peaks {
            println!(
                "  between samples (every {} s, {}): {} peak {:.3} {} at {:.2} s, limit {}{}",
                b.interval,
                if judged {
                    "judged"
                } else {
                    "measured, not judged: limits.between_samples = false"
                },
                k.limit,
                k.peak,
                k.unit,
                k.t,
                k.bound,
                if k.margin < -1e-6 * k.bound {
                    " exceeded"
                } else {
                    ""
                }
            );
        }
    }
    match (&sc.limits, &p.compliance) {
        (Some(l), Some(c)) => {
            if let (true, Some(comfort)) = (c.compliant, p.beyond_comfort) {
                println!(
                    "  limits: no plan keeps the comfort limit accel {comfort} m/s^2: accel {} m/s^2 kept, within the vehicle's own {} m/s^2 (checked on the output)",
                    p.accel_kept.unwrap_or(l.accel),
                    sc.vehicle.max_accel.unwrap_or(l.accel)
                );
            } else if c.compliant {
                println!(
                    "  limits: accel {} m/s^2 kept (checked on the output)",
                    l.accel
                );
            } else {
                for v in &c.violations {
                    println!("  limits: {v}");
                }
            }
        }
        _ => println!("  limits: none given"),
    }
    if !sc.obstacles.is_empty() {
        match &p.collision {
            None => match &p.graze {
                None => println!("  obstacles: {} checked, no contact", sc.obstacles.len()),
                Some(g) => println!(
                    "  obstacles: {} checked, no contact (strictly: grazes map boundary {:?} at t = {:.2} s by {:.3} m, within {} m)",
                    sc.obstacles.len(),
                    g.obstacle,
                    g.t,
                    g.depth,
                    primo::plan::collision::MAP_GRAZE
                ),
            },
            Some(h) => println!(
                "  obstacles: touches {:?} at t = {:.2} s by {:.3} m",
                h.obstacle, h.t, h.depth
            ),
        }
    }
    if let Some(r) = &p.optimiser {
        println!(
            "  optimiser: {} outer iterations, {} solves ({} certified without clarabel), {} acceleration cones",
            r.outer_iterations,
            r.solves,
            r.direct_solves,
            r.cones
        );
    }
}

/// What a returned plan means for the exit status: the problems that make it miss (none:
/// success, exit 0; any: exit 1, its outputs written as the evidence).
#[derive(Debug, Default)]
struct Outcome {
    problems: Vec<String>,
}

impl Outcome {
    fn status(&self) -> i32 {
        if self.problems.is_empty() {
            status::SUCCESS
        } else {
            status::MISSED
        }
    }

    fn json(&self) -> serde_json::Value {
        json!({"status": self.status(), "problems": self.problems})
    }

    /// Ok for a plan without problems, else the exit-1 failure (the result is already printed).
    fn result(self) -> Result<(), Failure> {
        if self.problems.is_empty() {
            return Ok(());
        }
        let mut f = Failure::new(
            status::MISSED,
            "missed",
            format!("the plan {}", self.problems.join("; ")),
        );
        f.details.insert("problems".into(), json!(self.problems));
        f.reported = true;
        Err(f)
    }
}

/// The HTML page of a plan, its verdict under the title.
fn html_page(sc: &Scenario, p: &Plan, title: &str) -> String {
    let problems = p.problems();
    let verdict = if problems.is_empty() {
        "success: keeps every limit, touches no obstacle and meets its goal".to_string()
    } else {
        format!("not a success: {}", problems.join("; "))
    };
    primo::output::html::page(sc, p, title, &verdict)
}

/// The verdict on a returned plan, in one place: every limit it breaks (the checker's
/// violations), the obstacle it touches, and the final target it misses
/// (`Plan::missed_targets()`) or, for a request with a `[[goal]]`, the goal it misses.
fn plan_status(p: &Plan) -> Outcome {
    Outcome {
        problems: p.problems(),
    }
}

/// `--out`'s format must be known before planning (wrong input, exit 2).
fn check_samples_path(path: &Option<PathBuf>) -> Result<(), Failure> {
    match path {
        Some(p) if !matches!(p.extension().and_then(|e| e.to_str()), Some("csv" | "json")) => {
            Err(fail(format!(
                "--out {}: the extension must be .csv or .json",
                p.display()
            )))
        }
        _ => Ok(()),
    }
}

/// The plan's timings: the only part of `primo plan --json` that varies between runs.
fn plan_timing(run_time: f64, p: &Plan) -> serde_json::Value {
    let mut t = json!({ "run_time_s": run_time });
    if let Some(r) = &p.optimiser {
        t["optimiser_setup_s"] = json!(r.setup_time);
        t["optimiser_solve_s"] = json!(r.solve_time);
    }
    t
}

/// The optimiser's report without its timings (those go under `timing`).
fn optimiser_json(r: &primo::plan::optimise::Report) -> serde_json::Value {
    let mut v = json!(r);
    if let Some(m) = v.as_object_mut() {
        m.remove("setup_time");
        m.remove("solve_time");
    }
    v
}

/// Prints a plan's timings on stderr (text mode).
fn print_timing(run_time: f64, p: &Plan) {
    eprintln!("planned in {:.2} ms", run_time * 1e3);
    if let Some(r) = &p.optimiser {
        eprintln!(
            "optimiser: setup {:.2} ms, solve {:.2} ms",
            r.setup_time * 1e3,
            r.solve_time * 1e3
        );
    }
}

/// With `--svg`, the picture of a run that found no plan within the limits (exit 3): the plan
/// before optimising, the error in the title, the obstacle that blocks it at the time it
/// blocks (where the error names one). Written alone: the run's other outputs are not.
fn failed_picture(
    a: &PlanArgs,
    sc: &Scenario,
    lib: &Library,
    e: &PlanError,
) -> Result<(), Failure> {
    use primo::plan::optimise::OptimiseError;
    let (Some(svg), PlanError::Optimise(o)) = (&a.svg, e) else {
        return Ok(());
    };
    // Only where the run ends with no plan (exit 3): a request it cannot join is wrong input.
    if matches!(o, OptimiseError::Join(j) if !matches!(j, primo::plan::join::JoinError::NoConvergence { .. }))
    {
        return Ok(());
    }
    let Ok(u) = plan::plan(sc, lib, JoinMode::Proposed) else {
        return Ok(());
    };
    let blocking = match o {
        OptimiseError::Collision { obstacle, t, .. } => Some((obstacle.clone(), *t)),
        _ => None,
    };
    let fig = figure(a)?.failed(o.to_string(), blocking);
    write_outputs(vec![(
        svg.clone(),
        primo::output::svg::picture_with(sc, &u, &fig).into_bytes(),
    )])
}

/// The picture `plan --svg` draws: titled by the scenario's file name, without the layers
/// `--svg-layers` leaves out.
fn figure(a: &PlanArgs) -> Result<primo::output::svg::Figure<'static>, Failure> {
    use primo::output::svg::{Figure, LAYERS};
    let title = a.scenario.file_name().map_or_else(
        || a.scenario.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    if a.svg_layers.is_some() && a.svg.is_none() {
        return Err(fail(
            "--svg-layers chooses the layers of --svg: give --svg FILE too",
        ));
    }
    let hide = match &a.svg_layers {
        None => vec![],
        Some(keep) => {
            if let Some(bad) = keep.iter().find(|k| !LAYERS.contains(&k.as_str())) {
                return Err(fail(format!(
                    "--svg-layers: no layer {bad:?}; the layers are {}",
                    LAYERS.join(", ")
                )));
            }
            LAYERS
                .iter()
                .filter(|l| !keep.iter().any(|k| k == *l))
                .map(|l| l.to_string())
                .collect()
        }
    };
    Ok(Figure::titled(title).without(hide))
}

fn plan_cmd(cli: &Cli, a: &PlanArgs) -> Result<(), Failure> {
    let (sc, lib) = load_scenario(cli, &a.scenario)?;
    // Every output is checked before planning.
    check_samples_path(&a.out)?;
    check_outputs([
        &a.out,
        &a.svg,
        &a.commonroad_solution,
        &a.between_out,
        &a.html,
    ])?;
    check_between_out(&sc, a)?;
    figure(a)?;
    sc.warnings().iter().for_each(|w| eprintln!("warning: {w}"));
    if sc.select.is_some() {
        return select_cmd(cli, a, sc, lib);
    }
    let started = std::time::Instant::now();
    let (p, unoptimised) = match a.join {
        JoinArg::Simple => (plan::plan(&sc, &lib, JoinMode::Simple)?, None),
        JoinArg::Proposed if a.no_optimise || sc.limits.is_none() => {
            (plan::plan(&sc, &lib, JoinMode::Proposed)?, None)
        }
        JoinArg::Proposed => match plan::plan_optimised(&sc, &lib) {
            Ok((p, u)) => (p, Some(u)),
            Err(e) => {
                failed_picture(a, &sc, &lib, &e)?;
                return Err(e.into());
            }
        },
    };
    let run_time = started.elapsed().as_secs_f64();
    let outcome = plan_status(&p);
    // Every output is made first, then all are written or none.
    let mut outputs = vec![];
    if let Some(o) = &a.out {
        outputs.push((o.clone(), samples_text(&p, o)?.into_bytes()));
    }
    if let Some(o) = &a.between_out {
        outputs.push((o.clone(), between_text(&p)?.into_bytes()));
    }
    if let Some(svg) = &a.svg {
        let mut fig = figure(a)?;
        if let Some(u) = &unoptimised {
            fig = fig.with_unoptimised(u);
        }
        outputs.push((
            svg.clone(),
            primo::output::svg::picture_with(&sc, &p, &fig).into_bytes(),
        ));
    }
    if let Some(path) = &a.commonroad_solution {
        let xml = primo::output::commonroad::solution(&sc, &p, run_time)?;
        outputs.push((path.clone(), xml.into_bytes()));
    }
    if let Some(path) = &a.html {
        let title = a.scenario.display().to_string();
        outputs.push((path.clone(), html_page(&sc, &p, &title).into_bytes()));
    }
    write_outputs(outputs)?;
    if cli.json {
        let mut v = samples::figures_json(&p);
        v["scenario"] = json!(a.scenario.display().to_string());
        v["library"] = json!(lib.dir.display().to_string());
        v["outcome"] = outcome.json();
        if let Some(u) = &unoptimised {
            v["unoptimised"] = samples::figures_json(u);
        }
        if let Some(r) = &p.optimiser {
            v["optimiser"] = optimiser_json(r);
        }
        v["timing"] = plan_timing(run_time, &p);
        println!("{v}");
        return outcome.result();
    }
    println!(
        "{}: {} primitives, library {}",
        a.scenario.display(),
        sc.sequence.len(),
        lib.dir.display()
    );
    if let Some(u) = &unoptimised {
        print_plan_summary(u, &sc, "unoptimised");
    }
    print_plan_summary(
        &p,
        &sc,
        if unoptimised.is_some() {
            "optimised"
        } else {
            "plan"
        },
    );
    for r in &p.rounded {
        eprintln!(
            "note: sequence entry {} duration {} s rounded to {} s (output interval {} s)",
            r.entry + 1,
            r.given,
            r.used,
            p.dt
        );
    }
    print_timing(run_time, &p);
    outcome.result()
}

fn drive_cmd(cli: &Cli, a: &DriveArgs) -> Result<(), Failure> {
    use primo::eval::drive::{self, Noise, Prediction, Settings};
    use primo::plan::drive::{DriveSettings, Replan};
    let (sc, lib) = load_scenario(cli, &a.scenario)?;
    check_samples_path(&a.out)?;
    check_outputs([&a.out, &a.svg, &a.commonroad_solution, &a.html])?;
    for (flag, v) in [
        ("--noise-position", a.noise_position),
        ("--noise-speed", a.noise_speed),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(fail(format!(
                "{flag}: {v} is not a standard deviation (>= 0)"
            )));
        }
    }
    sc.warnings().iter().for_each(|w| eprintln!("warning: {w}"));
    let settings = Settings {
        hz: a.hz,
        drive: DriveSettings {
            horizon: a.horizon,
            replan: match a.replan {
                ReplanArg::WhenNeeded => Replan::WhenNeeded,
                ReplanArg::Always => Replan::Always,
            },
        },
        prediction: match a.prediction {
            PredictionArg::ConstantVelocity => Prediction::ConstantVelocity,
            PredictionArg::Recorded => Prediction::Recorded,
        },
        prediction_horizon: a.prediction_horizon,
        noise: (a.noise_position > 0.0 || a.noise_speed > 0.0).then_some(Noise {
            seed: a.seed,
            position: a.noise_position,
            speed: a.noise_speed,
        }),
    };
    settings
        .drive
        .check()
        .map_err(|why| fail(format!("--horizon {}: {why}", a.horizon)))?;
    drive::cycle_samples(a.hz, sc.dt, a.horizon)
        .map_err(|why| fail(format!("--hz {}: {why}", a.hz)))?;
    drive::check_prediction_horizon(a.prediction_horizon).map_err(|why| {
        fail(format!(
            "--prediction-horizon {}: {why}",
            a.prediction_horizon
        ))
    })?;
    let library = lib.dir.display().to_string();
    let planner = primo::plan::planner::Planner::new(lib);
    let started = std::time::Instant::now();
    let run = drive::drive(&planner, &sc, &settings)?;
    let run_time = started.elapsed().as_secs_f64();
    let p = &run.executed;
    let outcome = plan_status(p);
    let mut outputs = vec![];
    if let Some(o) = &a.out {
        outputs.push((o.clone(), samples_text(p, o)?.into_bytes()));
    }
    if let Some(svg) = &a.svg {
        let title = format!("{} (driven)", a.scenario.display());
        let fig = primo::output::svg::Figure::titled(title);
        outputs.push((
            svg.clone(),
            primo::output::svg::picture_with(&run.request, p, &fig).into_bytes(),
        ));
    }
    if let Some(path) = &a.commonroad_solution {
        let xml = primo::output::commonroad::solution(&run.request, p, run_time)?;
        outputs.push((path.clone(), xml.into_bytes()));
    }
    if let Some(path) = &a.html {
        let title = format!("{} (driven)", a.scenario.display());
        outputs.push((
            path.clone(),
            html_page(&run.request, p, &title).into_bytes(),
        ));
    }
    write_outputs(outputs)?;
    let count = |how: &str| run.cycles.iter().filter(|c| c.how == how).count();
    let optimised = run.cycles.iter().filter(|c| c.optimised).count();
    if cli.json {
        let mut v = samples::figures_json(p);
        v["scenario"] = json!(a.scenario.display().to_string());
        v["library"] = json!(library);
        v["outcome"] = outcome.json();
        v["drive"] = json!({
            "hz": a.hz,
            "horizon": a.horizon,
            "prediction": settings.prediction,
            "prediction_horizon": (settings.prediction == Prediction::ConstantVelocity)
                .then_some(settings.prediction_horizon),
            "noise": settings.noise,
            "ended": run.ended,
            "cycles": run.cycles.len(),
            "planned": count("planned"),
            "kept": count("kept"),
            "braking": count("braking"),
            "optimised": optimised,
            "deviation": run.deviation,
            "seams": run.seams,
            "steps": run.cycles,
        });
        let each: Vec<f64> = run.cycles.iter().map(|c| c.ms).collect();
        v["timing"] = json!({ "run_time_s": run_time, "cycle_ms": run.timing, "cycles_ms": each });
        println!("{v}");
        return outcome.result();
    }
    println!(
        "{}: driven at {} Hz to t = {:.1} s ({}), library {}",
        a.scenario.display(),
        a.hz,
        p.samples.last().map_or(0.0, |s| s.t),
        if run.ended == "goal" {
            "goal reached"
        } else {
            "the scenario's time ran out"
        },
        library
    );
    println!(
        "  cycles {}: {} planned ({} optimised), {} kept, {} braking",
        run.cycles.len(),
        count("planned"),
        optimised,
        count("kept"),
        count("braking")
    );
    for c in run.cycles.iter().filter(|c| c.why.is_some()) {
        println!(
            "  t = {:.1} s {}: {}",
            c.t,
            c.how,
            c.why.as_deref().unwrap_or("")
        );
    }
    if let Some(d) = &run.deviation {
        println!(
            "  deviation from the human: mean {:.3} m, max {:.3} m",
            d.mean, d.max
        );
    }
    if let Some(s) = &run.seams {
        println!(
            "  re-sampled every {} s: jerk at the {} re-planning instants at most {:.2} m/s^3 (t = {:.1} s), anywhere {:.2} m/s^3",
            s.interval, s.instants, s.jerk, s.at, s.peak_jerk
        );
    }
    print_plan_summary(p, &run.request, "executed");
    eprintln!(
        "cycle time: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; run {:.1} ms",
        run.timing.p50,
        run.timing.p99,
        run.timing.max,
        run_time * 1e3
    );
    outcome.result()
}

/// `primo plan` of a `sequence = "auto"` scenario: every candidate planned, the ranking
/// printed, the best plan (without one, the closest to the goal: exit 1) written like any plan
/// (its output paths already checked).
fn select_cmd(cli: &Cli, a: &PlanArgs, sc: Scenario, lib: Library) -> Result<(), Failure> {
    if matches!(a.join, JoinArg::Simple) || a.no_optimise {
        return Err(fail(
            "sequence = \"auto\" selects among optimised plans: drop --join simple / --no-optimise"
                .to_string(),
        ));
    }
    let library = lib.dir.display().to_string();
    let planner = primo::plan::planner::Planner::new(lib);
    let started = std::time::Instant::now();
    let sel = planner.select(&sc)?;
    let run_time = started.elapsed().as_secs_f64();
    let best = sel.best.map(|i| &sel.ranking[i]);
    // The plan returned: the best, or without one the closest to the goal (exit 1).
    let chosen = sel.best.or(sel.closest).map(|i| &sel.ranking[i]);
    let outcome = chosen.map(|w| plan_status(w.plan().expect("a ranked candidate has its plan")));
    if let Some(w) = chosen {
        let p = w.plan().expect("a ranked candidate has its plan");
        let mut outputs = vec![];
        if let Some(o) = &a.out {
            outputs.push((o.clone(), samples_text(p, o)?.into_bytes()));
        }
        if let Some(o) = &a.between_out {
            outputs.push((o.clone(), between_text(p)?.into_bytes()));
        }
        if let Some(svg) = &a.svg {
            outputs.push((
                svg.clone(),
                primo::output::svg::picture_with(&w.request(&sc), p, &figure(a)?).into_bytes(),
            ));
        }
        if let Some(path) = &a.commonroad_solution {
            let xml = primo::output::commonroad::solution(&w.request(&sc), p, run_time)?;
            outputs.push((path.clone(), xml.into_bytes()));
        }
        if let Some(path) = &a.html {
            let title = a.scenario.display().to_string();
            outputs.push((
                path.clone(),
                html_page(&w.request(&sc), p, &title).into_bytes(),
            ));
        }
        write_outputs(outputs)?;
    }
    // The candidates planned (not those a later stage of the search left unplanned).
    let planned = sel
        .ranking
        .iter()
        .filter(|r| !matches!(r.outcome, primo::plan::planner::Outcome::NotPlanned { .. }))
        .count();
    let no_candidate = || {
        Failure::new(
            status::NO_PLAN,
            primo::ErrorKind::NoCandidate.name(),
            "no candidate is compliant and collision-free (see the reasons above): raise the limits, add longer durations or other sequences",
        )
        .with("candidates", json!(sel.ranking.len()))
    };
    if cli.json {
        let mut v = json!({
            "scenario": a.scenario.display().to_string(),
            "library": library,
            "candidates": sel.ranking.len(),
            "planned": planned,
            "ranking": sel.ranking,
        });
        if let Some(w) = best {
            v["best"] = samples::figures_json(w.plan().expect("ranked"));
        }
        if let Some(w) = chosen {
            v["plan"] = samples::figures_json(w.plan().expect("ranked"));
        }
        match &outcome {
            Some(o) => v["outcome"] = o.json(),
            None => {
                // No plan: the document is the error, with the ranking that explains it.
                let f = no_candidate();
                let mut doc = f.json();
                doc["ranking"] = v["ranking"].take();
                doc["timing"] = json!({ "run_time_s": run_time });
                println!("{doc}");
                return Err(Failure {
                    reported: true,
                    ..f
                });
            }
        }
        v["timing"] = json!({ "run_time_s": run_time });
        println!("{v}");
    } else {
        println!(
            "{}: {} candidates, library {} (goal: offset {} m)",
            a.scenario.display(),
            sel.ranking.len(),
            library,
            sel.offset
        );
        println!("rank  cost        sequence");
        for (i, r) in sel.ranking.iter().enumerate() {
            let seq: Vec<String> = r
                .sequence
                .iter()
                .map(|c| format!("{} {} s", c.primitive, c.duration))
                .collect();
            match (r.cost(), &r.outcome) {
                (Some(c), _) => println!("{:>4}  {:<10.4}  {}", i + 1, c, seq.join(", ")),
                (None, primo::plan::planner::Outcome::NotPlanned { why }) => {
                    println!("   -  skipped     {}: {why}", seq.join(", "))
                }
                (None, _) => println!(
                    "   -  rejected    {}: {}",
                    seq.join(", "),
                    r.rejected().unwrap_or("")
                ),
            }
        }
        if let Some(w) = chosen {
            let p = w.plan().expect("ranked");
            let what = if best.is_some() { "best" } else { "closest" };
            print_plan_summary(p, &w.request(&sc), what);
        }
        eprintln!(
            "planned {planned} of {} candidates in {:.2} ms",
            sel.ranking.len(),
            run_time * 1e3
        );
    }
    match outcome {
        Some(o) => o.result(),
        None => Err(no_candidate()),
    }
}

/// `to` relative to the directory `from`, when both exist.
fn relative(to: &Path, from: &Path) -> Option<String> {
    let (to, from) = (
        std::fs::canonicalize(to).ok()?,
        std::fs::canonicalize(from).ok()?,
    );
    let (a, b): (Vec<_>, Vec<_>) = (to.components().collect(), from.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &a[common..] {
        out.push(c);
    }
    Some(out.display().to_string())
}

fn scenario_table2(
    cli: &Cli,
    types: &[String],
    out: &Path,
    dt: f64,
    accel: Option<f64>,
) -> Result<(), Failure> {
    if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
        return Err(fail(format!("--dt must be in (0, 1] s, got {dt}")));
    }
    let library = cli.library_dir();
    let lib = Library::load(&library)?;
    let ids: Vec<&str> = types.iter().map(|s| s.as_str()).collect();
    check_output(out)?;
    let mut sc = joining::table2_scenario(&lib, &ids, dt)?;
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    sc.library = relative(&library, &dir);
    sc.limits = accel.map(primo::scenario::Limits::accel);
    let text = format!(
        "# The paper's Table 2 protocol (SPEC.md §3) for {}, written by\n# `primo scenario table2 --types {} --out {}{}`: mean durations, the first\n# type's mean speed, targets at the ends of the simple chain of mean goals and mean s.\n{}",
        ids.join(" then "),
        ids.join(","),
        out.display(),
        accel.map(|a| format!(" --accel {a}")).unwrap_or_default(),
        sc.to_toml()
    );
    // The written file must read back as the same scenario.
    Scenario::from_toml(&out.display().to_string(), &text)?;
    write_file(out, &text)?;
    if cli.json {
        println!(
            "{}",
            json!({"out": out.display().to_string(), "scenario": sc})
        );
    } else {
        for (k, e) in sc.sequence.iter().enumerate() {
            println!(
                "{} {:<20} {:>5} s  target ({:.3}, {:.3})",
                k + 1,
                e.primitive,
                e.duration,
                e.target[0],
                e.target[1]
            );
        }
    }
    Ok(())
}

fn eval_joining(
    cli: &Cli,
    scenarios: &[PathBuf],
    paper_gate: bool,
    width: Option<WidthArg>,
    accel: Option<f64>,
) -> Result<(), Failure> {
    let options = joining::Options {
        paper_gate,
        width: width.map(|w| match w {
            WidthArg::Squared => KernelWidth::Squared,
            WidthArg::Paper => KernelWidth::Paper,
        }),
        accel,
    };
    let mut out = vec![];
    for path in scenarios {
        let (sc, lib) = load_scenario(cli, path)?;
        if paper_gate {
            eprintln!("relearning the types of {} with m = 0", path.display());
        }
        let r = joining::evaluate(&sc, &lib, &options)?;
        let mut entry = json!({
            "scenario": path.display().to_string(),
            "kernel_width": r.scenario.planner.kernel_width,
            "gate": if paper_gate { "paper (m = 0)" } else { "library" },
            "simple": r.simple,
            "proposed": r.proposed,
            "ratio_join": r.ratio_join,
        });
        if let Some(l) = &r.scenario.limits {
            entry["accel_limit"] = json!(l.accel);
        }
        match r.optimised {
            None => {}
            Some(Ok((figures, ratio))) => {
                entry["optimised"] = json!(figures);
                entry["ratio_join_optimised"] = json!(ratio);
            }
            Some(Err(e)) => {
                let f = Failure::from(e);
                if f.code == status::INPUT {
                    return Err(f);
                }
                entry["optimised_error"] = f.json()["error"].take();
            }
        }
        out.push(entry);
    }
    if cli.json {
        println!("{}", json!({ "scenarios": out }));
        return Ok(());
    }
    println!(
        "{:<40} {:<9} {:<24} {:>10} {:>12} {:>8}",
        "scenario", "joining", "dd (m)", "a_max", "a_max_join", "ratio"
    );
    for e in &out {
        for key in ["simple", "proposed", "optimised"] {
            if e.get(key).is_none() {
                continue;
            }
            let ratio_key = if key == "optimised" {
                "ratio_join_optimised"
            } else {
                "ratio_join"
            };
            let dd: Vec<String> = e[key]["dd"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|v| format!("{:.3}", v.as_f64().unwrap_or(f64::NAN)))
                .collect();
            println!(
                "{:<40} {:<9} {:<24} {:>10.3} {:>12.3} {:>8}",
                e["scenario"].as_str().unwrap_or(""),
                key,
                dd.join(" "),
                e[key]["a_max"].as_f64().unwrap_or(f64::NAN),
                e[key]["a_max_join"].as_f64().unwrap_or(f64::NAN),
                if key == "simple" {
                    String::new()
                } else {
                    format!("{:.3}", e[ratio_key].as_f64().unwrap_or(f64::NAN))
                }
            );
        }
        if let Some(err) = e.get("optimised_error") {
            println!(
                "{:<40} {:<9} no plan ({}): {}",
                e["scenario"].as_str().unwrap_or(""),
                "optimised",
                err["kind"].as_str().unwrap_or(""),
                err["message"].as_str().unwrap_or("")
            );
        }
    }
    Ok(())
}

fn check_cmd(cli: &Cli, a: &CheckArgs) -> Result<(), Failure> {
    let sc = a.scenario.as_ref().map(|p| Scenario::load(p)).transpose()?;
    let v0 = match (a.v0, &sc) {
        (Some(v), _) => v,
        (None, Some(s)) => s.start.velocity(),
        (None, None) => {
            return Err(fail(
                "the checker needs the start velocity: give --scenario FILE or --v0 VX,VY",
            ))
        }
    };
    let base = sc.as_ref().and_then(|s| s.limits);
    let accel = a.accel.or(base.map(|l| l.accel)).ok_or_else(|| {
        fail("no acceleration limit: give --accel A or a --scenario with [limits]")
    })?;
    let mut limits = primo::scenario::Limits::accel(accel);
    if a.between && (a.lon.is_some() || a.lat.is_some() || a.jerk.is_some()) {
        return Err(fail(
            "--between judges the Euclidean limit alone: drop --lon, --lat and --jerk",
        ));
    }
    if !a.between {
        limits.lon = a.lon.or(base.and_then(|l| l.lon));
        limits.lat = a.lat.or(base.and_then(|l| l.lat));
        limits.jerk = a.jerk.or(base.and_then(|l| l.jerk));
    }
    limits.forward = base.is_some_and(|l| l.forward);
    // The start heading (for `forward`): the scenario's, else the start velocity's direction.
    let heading = sc.as_ref().map_or(v0[1].atan2(v0[0]), |s| s.start.heading);
    for (name, v) in [
        ("--accel", Some(limits.accel)),
        ("--lon", limits.lon),
        ("--lat", limits.lat),
        ("--jerk", limits.jerk),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(fail(format!("{name} must be a positive limit, got {v}")));
            }
        }
    }
    let (p, h) = primo::output::samples::read_positions(&a.plan).map_err(fail)?;
    if let Some(s) = &sc {
        let (start, first) = ([s.start.x, s.start.y], p[0]);
        let off = primo::plan::check::norm(first[0] - start[0], first[1] - start[1]);
        if off > primo::plan::check::START_TOLERANCE {
            let mm = |v: f64| (v * 1e3).round() / 1e3 + 0.0;
            return Err(fail(format!(
                "{}: this plan starts at ({}, {}), the scenario at ({}, {}) ({off:.3} m apart): it is not a plan of this scenario",
                a.plan.display(),
                mm(first[0]),
                mm(first[1]),
                mm(start[0]),
                mm(start[1])
            ))
            .with("plan_start", json!(first))
            .with("scenario_start", json!(start)));
        }
    }
    let c = plan::compliance(&p, h, v0, heading, &limits);
    let peaks = primo::plan::check::limit_peaks(&p, h, v0, &limits);
    // With a scenario that has obstacles: the collision check of the plan's poses too.
    let mut contact = None;
    if let Some(s) = sc.as_ref().filter(|s| !s.obstacles.is_empty()) {
        let world = primo::plan::collision::World::new(s)
            .map_err(|inv| fail(format!("scenario: {inv}")))?;
        let poses = primo::output::samples::read_poses(&a.plan).map_err(fail)?;
        contact = world.first_contact(&poses);
    }
    if let (false, Some(hit)) = (cli.json, &contact) {
        println!(
            "{}: touches obstacle {:?} at t = {:.2} s (penetration {:.3} m)",
            a.plan.display(),
            hit.obstacle,
            hit.t,
            hit.depth
        );
    }
    let ok = c.compliant && contact.is_none();
    if cli.json {
        println!(
            "{}",
            json!({"plan": a.plan.display().to_string(), "compliant": c.compliant,
                   "violations": c.violations, "peaks": peaks, "collision": contact,
                   "collision_free": contact.is_none(), "samples": p.len(), "dt": h})
        );
    } else if c.compliant {
        let obstacles = sc.as_ref().map(|s| s.obstacles.len()).unwrap_or(0);
        println!(
            "{}: compliant ({} samples every {} s){}",
            a.plan.display(),
            p.len(),
            h,
            match (obstacles, &contact) {
                (0, _) => String::new(),
                (n, None) => format!(", collision-free against {n} obstacles"),
                (_, Some(_)) => String::new(),
            }
        );
        for k in &peaks {
            println!(
                "  {}: peak {:.4} {} at t = {:.2} s, limit {}, margin {:.4} {}",
                k.limit, k.peak, k.unit, k.t, k.bound, k.margin, k.unit
            );
        }
    } else {
        for v in &c.violations {
            println!(
                "{}: {} limit {} exceeded: {:.4} at t = {:.2} s (sample {})",
                a.plan.display(),
                v.limit,
                v.bound,
                v.worst,
                v.t,
                (v.t / h).round() as usize
            );
        }
    }
    if ok {
        Ok(())
    } else {
        let (kind, message) = if c.compliant {
            ("collision", "the plan touches an obstacle")
        } else {
            ("not_compliant", "the plan is not compliant")
        };
        Err(Failure {
            reported: true,
            ..Failure::new(status::MISSED, kind, message)
        })
    }
}
