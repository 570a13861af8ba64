//! Demonstrations (SPEC.md §2 steps 1-3): reading demonstration files, integrating raw speed and
//! course to positions, re-framing, resampling to the primitive's sample grid, smoothing and
//! finite differences, and rejecting what cannot be learned from, with a stated reason.
//!
//! A demonstration file is a CSV with a header and one row per sample: columns `segment_id, t`
//! and either `x, y` (positions, m) or `speed, course` (m/s, rad; integrated by the trapezoidal
//! rule). Other columns are ignored; when both position and raw columns exist, positions win.

use crate::csv::{self, CsvError, Table};
use std::fmt;
use std::path::Path;

/// One demonstration as recorded: positions in any fixed frame, times strictly increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Demonstration {
    /// The segment id of the row it came from.
    pub id: String,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Positions, m.
    pub x: Vec<f64>,
    /// Positions, m.
    pub y: Vec<f64>,
}

/// An error reading a demonstration file.
#[derive(Debug)]
#[non_exhaustive]
pub enum DemoError {
    /// The file could not be read or parsed as CSV.
    Csv(CsvError),
    /// The header lacks the columns a demonstration needs.
    MissingColumns {
        /// The file.
        file: String,
        /// What is missing.
        missing: String,
    },
    /// A segment's times do not increase strictly.
    TimeOrder {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// The segment.
        segment: String,
    },
    /// The file holds no samples.
    Empty {
        /// The file.
        file: String,
    },
}

impl fmt::Display for DemoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DemoError::Csv(e) => write!(f, "{e}"),
            DemoError::MissingColumns { file, missing } => write!(
                f,
                "{file}: a demonstration file needs the columns segment_id, t and either x, y or speed, course; missing: {missing}"
            ),
            DemoError::TimeOrder { file, line, segment } => write!(
                f,
                "{file}:{line}: time of segment {segment:?} does not increase (each segment's samples must be in time order)"
            ),
            DemoError::Empty { file } => {
                write!(f, "{file}: the file holds no demonstration samples")
            }
        }
    }
}

impl std::error::Error for DemoError {
    /// The CSV error of `Csv`.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            DemoError::Csv(e) => Some(e),
            _ => None,
        }
    }
}

impl From<CsvError> for DemoError {
    fn from(e: CsvError) -> Self {
        DemoError::Csv(e)
    }
}

/// Reads every demonstration of a file, in the order of their first row.
pub fn read_file(path: &Path) -> Result<Vec<Demonstration>, DemoError> {
    let table = csv::read(path)?;
    from_table(&table)
}

/// Builds demonstrations from a parsed table (see the module docs for the columns).
pub fn from_table(table: &Table) -> Result<Vec<Demonstration>, DemoError> {
    let file = table.file.clone();
    let col = |name: &str| table.column(name);
    let (Some(seg), Some(tc)) = (col("segment_id"), col("t")) else {
        let mut missing = vec![];
        for n in ["segment_id", "t"] {
            if col(n).is_none() {
                missing.push(n);
            }
        }
        return Err(DemoError::MissingColumns {
            file,
            missing: missing.join(", "),
        });
    };
    let positions = match (col("x"), col("y")) {
        (Some(x), Some(y)) => Some((x, y)),
        _ => None,
    };
    let raw = match (col("speed"), col("course")) {
        (Some(s), Some(c)) => Some((s, c)),
        _ => None,
    };
    if positions.is_none() && raw.is_none() {
        return Err(DemoError::MissingColumns {
            file,
            missing: "x, y (or speed, course)".into(),
        });
    }
    if table.rows.is_empty() {
        return Err(DemoError::Empty { file });
    }
    struct Acc {
        id: String,
        t: Vec<f64>,
        a: Vec<f64>,
        b: Vec<f64>,
    }
    let mut order: Vec<Acc> = vec![];
    let mut index = std::collections::HashMap::new();
    for (r, row) in table.rows.iter().enumerate() {
        let line = table.lines[r];
        let id = row[seg].clone();
        let t = table.number(r, tc)?;
        let (a, b) = match positions {
            Some((x, y)) => (table.number(r, x)?, table.number(r, y)?),
            None => {
                let (s, c) = raw.expect("checked above");
                (table.number(r, s)?, table.number(r, c)?)
            }
        };
        let k = *index.entry(id.clone()).or_insert_with(|| {
            order.push(Acc {
                id: id.clone(),
                t: vec![],
                a: vec![],
                b: vec![],
            });
            order.len() - 1
        });
        let acc = &mut order[k];
        if let Some(&last) = acc.t.last() {
            if t <= last {
                return Err(DemoError::TimeOrder {
                    file,
                    line,
                    segment: id,
                });
            }
        }
        acc.t.push(t);
        acc.a.push(a);
        acc.b.push(b);
    }
    Ok(order
        .into_iter()
        .map(|acc| {
            if positions.is_some() {
                Demonstration {
                    id: acc.id,
                    t: acc.t,
                    x: acc.a,
                    y: acc.b,
                }
            } else {
                let (x, y) = integrate_speed_course(&acc.t, &acc.a, &acc.b);
                Demonstration {
                    id: acc.id,
                    t: acc.t,
                    x,
                    y,
                }
            }
        })
        .collect())
}

/// Positions from speed and course angle by the trapezoidal rule, starting at the origin.
pub fn integrate_speed_course(t: &[f64], speed: &[f64], course: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(t.len());
    let mut y = Vec::with_capacity(t.len());
    let (mut px, mut py) = (0.0, 0.0);
    for k in 0..t.len() {
        if k > 0 {
            let h = t[k] - t[k - 1];
            px += 0.5 * h * (speed[k - 1] * course[k - 1].cos() + speed[k] * course[k].cos());
            py += 0.5 * h * (speed[k - 1] * course[k - 1].sin() + speed[k] * course[k].sin());
        }
        x.push(px);
        y.push(py);
    }
    (x, y)
}

pub use crate::model::library::{Preparation, Smoothing};

/// Why a demonstration cannot be learned from.
#[derive(Clone, Debug, PartialEq)]
pub enum Rejection {
    /// Fewer samples or less duration than a primitive needs.
    TooShort {
        /// Samples in the record.
        samples: usize,
    },
    /// It does not travel 1 m within 2 s, so it has no initial course.
    NoInitialCourse {
        /// Distance travelled within 2 s, m.
        travelled: f64,
    },
    /// A value is not finite.
    NotFinite,
    /// Its acceleration exceeds the stated bound (a tracking artefact).
    Spike {
        /// Peak acceleration, m/s^2.
        accel: f64,
        /// Time of the peak from the start, s.
        at: f64,
        /// The bound, m/s^2.
        bound: f64,
    },
    /// The smoother had too few samples in its window.
    SmoothingWindow {
        /// Grid time where it failed, s.
        at: f64,
    },
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::TooShort { samples } => {
                write!(f, "too short: {samples} samples (at least 2 over a positive duration)")
            }
            Rejection::NoInitialCourse { travelled } => write!(
                f,
                "no initial course: travels {travelled:.3} m within 2 s (needs 1 m)"
            ),
            Rejection::NotFinite => write!(f, "a time or position is not finite"),
            Rejection::Spike { accel, at, bound } => write!(
                f,
                "acceleration spike: {accel:.2} m/s^2 at t = {at:.2} s exceeds the bound {bound} m/s^2 (tracking artefact)"
            ),
            Rejection::SmoothingWindow { at } => write!(
                f,
                "too few samples in the smoothing window at t = {at:.3} s"
            ),
        }
    }
}

/// A demonstration re-framed, resampled to the `C`-sample open grid, and differenced.
#[derive(Clone, Debug, PartialEq)]
pub struct Prepared {
    /// Segment id.
    pub id: String,
    /// Initial course in the recording frame, rad.
    pub course: f64,
    /// Index of the sample the course was measured to.
    pub course_index: usize,
    /// Duration `T_q`, s.
    pub duration: f64,
    /// Goal `g`: the last recorded position in the local frame, m.
    pub goal: [f64; 2],
    /// Grid times `t_c = c T_q / C`, s.
    pub t: Vec<f64>,
    /// Resampled recorded positions (unsmoothed), local frame.
    pub p: [Vec<f64>; 2],
    /// Finite-difference velocities of `p`.
    pub v: [Vec<f64>; 2],
    /// Positions the forcing is learned from (`p`, or its smoothed version).
    pub ps: [Vec<f64>; 2],
    /// Finite-difference velocities of `ps`.
    pub vs: [Vec<f64>; 2],
    /// Finite-difference accelerations of `ps`.
    pub a: [Vec<f64>; 2],
}

impl Prepared {
    /// Initial velocity for a regeneration of this demonstration: the finite-difference velocity
    /// of the recorded positions at the first sample.
    pub fn v0(&self) -> [f64; 2] {
        [self.v[0][0], self.v[1][0]]
    }
    /// The initial velocity of the (smoothed) positions learned from.
    pub fn v0_learned(&self) -> [f64; 2] {
        [self.vs[0][0], self.vs[1][0]]
    }
}

/// Re-framing (SPEC.md §2 step 1): the course to the first sample at least 0.5 s and 1 m from
/// the start (both inclusive to 1e-9), or a rejection when there is none within 2 s. Returns the
/// course angle and that sample's index.
pub fn initial_course(t: &[f64], x: &[f64], y: &[f64]) -> Result<(f64, usize), Rejection> {
    const EPS: f64 = 1e-9;
    let mut travelled: f64 = 0.0;
    for k in 1..t.len() {
        let dt = t[k] - t[0];
        if dt > 2.0 + EPS {
            break;
        }
        let (dx, dy) = (x[k] - x[0], y[k] - y[0]);
        let d = dx.hypot(dy);
        travelled = travelled.max(d);
        if dt >= 0.5 - EPS && d >= 1.0 - EPS {
            return Ok((dy.atan2(dx), k));
        }
    }
    Err(Rejection::NoInitialCourse { travelled })
}

/// Second-order finite differences on a uniform grid (SPEC.md §2 step 3): central inside,
/// three-point one-sided ends for the first derivative, four-point ends for the second.
/// Needs at least 4 samples.
pub fn differences(x: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    assert!(n >= 4, "finite differences need at least 4 samples");
    let mut d1 = vec![0.0; n];
    let mut d2 = vec![0.0; n];
    for c in 1..n - 1 {
        d1[c] = (x[c + 1] - x[c - 1]) / (2.0 * h);
        d2[c] = (x[c + 1] - 2.0 * x[c] + x[c - 1]) / (h * h);
    }
    d1[0] = (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * h);
    d1[n - 1] = (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / (2.0 * h);
    d2[0] = (2.0 * x[0] - 5.0 * x[1] + 4.0 * x[2] - x[3]) / (h * h);
    d2[n - 1] = (2.0 * x[n - 1] - 5.0 * x[n - 2] + 4.0 * x[n - 3] - x[n - 4]) / (h * h);
    (d1, d2)
}

/// Linear interpolation of `(tau, x)` at `t` (clamped to the ends).
fn interp(tau: &[f64], x: &[f64], t: f64) -> f64 {
    let n = tau.len();
    if t <= tau[0] {
        return x[0];
    }
    if t >= tau[n - 1] {
        return x[n - 1];
    }
    let k = tau.partition_point(|&v| v <= t).clamp(1, n - 1);
    let (t0, t1) = (tau[k - 1], tau[k]);
    let w = (t - t0) / (t1 - t0);
    x[k - 1] + w * (x[k] - x[k - 1])
}

/// Local quadratic regression of `(tau, x)` and `(tau, y)` at `t` with Gaussian weights (one
/// weight set for both axes); `None` when the window holds too few samples.
fn local_quadratic(tau: &[f64], x: &[f64], y: &[f64], t: f64, sigma: f64) -> Option<[f64; 2]> {
    let lo = tau.partition_point(|&v| v < t - 6.0 * sigma);
    let hi = tau.partition_point(|&v| v <= t + 6.0 * sigma);
    if hi - lo < 3 {
        return None;
    }
    // Weighted least squares for a + b d + c d^2 in scaled d = (tau - t) / sigma.
    let mut m = [[0.0; 3]; 3];
    let mut r = [[0.0; 3]; 2];
    for k in lo..hi {
        let d = (tau[k] - t) / sigma;
        let w = (-0.5 * d * d).exp();
        let basis = [w, w * d, w * d * d];
        for i in 0..3 {
            r[0][i] += basis[i] * x[k];
            r[1][i] += basis[i] * y[k];
        }
        m[0][0] += basis[0];
        m[0][1] += basis[1];
        m[0][2] += basis[2];
        m[1][2] += basis[2] * d;
        m[2][2] += basis[2] * d * d;
    }
    m[1][0] = m[0][1];
    m[1][1] = m[0][2];
    m[2][0] = m[0][2];
    m[2][1] = m[1][2];
    let mat = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let det = mat.determinant();
    if det.is_nan() || det <= 1e-12 {
        return None;
    }
    let chol = mat.cholesky()?;
    let sx = chol.solve(&nalgebra::Vector3::from_row_slice(&r[0]));
    let sy = chol.solve(&nalgebra::Vector3::from_row_slice(&r[1]));
    (sx[0].is_finite() && sy[0].is_finite()).then_some([sx[0], sy[0]])
}

/// Prepares one demonstration (SPEC.md §2 steps 1-3) on a `samples`-sample grid.
pub fn prepare(
    demo: &Demonstration,
    samples: usize,
    prep: &Preparation,
) -> Result<Prepared, Rejection> {
    let n = demo.t.len();
    if samples < 4 || n < 2 || demo.x.len() != n || demo.y.len() != n {
        return Err(Rejection::TooShort { samples: n });
    }
    if demo
        .t
        .iter()
        .chain(&demo.x)
        .chain(&demo.y)
        .any(|v| !v.is_finite())
    {
        return Err(Rejection::NotFinite);
    }
    let duration = demo.t[n - 1] - demo.t[0];
    if duration <= 0.0 {
        return Err(Rejection::TooShort { samples: n });
    }
    let (course, course_index) = initial_course(&demo.t, &demo.x, &demo.y)?;
    let (cs, sn) = (course.cos(), course.sin());
    let tau: Vec<f64> = demo.t.iter().map(|t| t - demo.t[0]).collect();
    let mut lx = Vec::with_capacity(n);
    let mut ly = Vec::with_capacity(n);
    for k in 0..n {
        let (dx, dy) = (demo.x[k] - demo.x[0], demo.y[k] - demo.y[0]);
        lx.push(cs * dx + sn * dy);
        ly.push(-sn * dx + cs * dy);
    }
    let c = samples;
    let h = duration / c as f64;
    let t: Vec<f64> = (0..c).map(|i| i as f64 * duration / c as f64).collect();
    let p = [
        t.iter()
            .map(|&tc| interp(&tau, &lx, tc))
            .collect::<Vec<_>>(),
        t.iter()
            .map(|&tc| interp(&tau, &ly, tc))
            .collect::<Vec<_>>(),
    ];
    let v = [differences(&p[0], h).0, differences(&p[1], h).0];
    let ps = match prep.smoothing {
        Smoothing::None => p.clone(),
        Smoothing::LocalQuadratic { sigma } => {
            let mut out = [Vec::with_capacity(c), Vec::with_capacity(c)];
            for &tc in &t {
                let [vx, vy] = local_quadratic(&tau, &lx, &ly, tc, sigma)
                    .ok_or(Rejection::SmoothingWindow { at: tc })?;
                out[0].push(vx);
                out[1].push(vy);
            }
            out
        }
    };
    let (vsx, ax) = differences(&ps[0], h);
    let (vsy, ay) = differences(&ps[1], h);
    let mut peak = (0.0_f64, 0.0);
    for i in 0..c {
        let a = ax[i].hypot(ay[i]);
        if a > peak.0 || a.is_nan() {
            peak = (a, t[i]);
        }
    }
    if peak.0.is_nan() || peak.0 > prep.max_accel {
        return Err(Rejection::Spike {
            accel: peak.0,
            at: peak.1,
            bound: prep.max_accel,
        });
    }
    Ok(Prepared {
        id: demo.id.clone(),
        course,
        course_index,
        duration,
        goal: [lx[n - 1], ly[n - 1]],
        t,
        p,
        v,
        ps,
        vs: [vsx, vsy],
        a: [ax, ay],
    })
}
