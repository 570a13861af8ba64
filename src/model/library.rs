//! The primitive library: learned [`PrimitiveType`] values and their TOML files, one file per
//! type (`<id>.toml`) in a library directory, with a `format` version.
//!
//! A file of another format version, a malformed one, or one whose numbers do not fit together
//! (weights of the wrong shape, a non-finite value) is an error naming the file and the field.
//! Writing goes through a temporary file and a rename, so a reader never sees half a file.

use crate::model::primitive::Model;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// The library file format this build reads and writes.
pub const FORMAT: u32 = 1;

/// A demonstration that learning set aside, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RejectedDemo {
    /// Segment id.
    pub segment: String,
    /// The reason, in words.
    pub reason: String,
}

/// How a type was learned, so that it can be relearned (with another J, say).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Learning {
    /// The demonstration file, relative to the type file's directory unless absolute.
    pub demos: String,
    /// Number of fine-tuning parameters per axis `J`.
    pub j: usize,
    /// Ridge term of the weight regression.
    pub ridge: f64,
    /// Smoothing and rejection settings.
    pub preparation: Preparation,
    /// Segment ids learned from, in the order of `s_x` / `s_y`.
    pub segments: Vec<String>,
    /// Segments set aside, with reasons.
    pub rejected: Vec<RejectedDemo>,
}

/// The learned shape: basis weights, every demonstration's `s`, and their statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shape {
    /// Singular values of the demonstrated forcing, x axis (the spectrum J is chosen from).
    pub singular_values_x: Vec<f64>,
    /// Singular values, y axis.
    pub singular_values_y: Vec<f64>,
    /// Weights `w_ji`, x axis: J rows of N.
    pub w_x: Vec<Vec<f64>>,
    /// Weights, y axis.
    pub w_y: Vec<Vec<f64>>,
    /// Every demonstration's `s`, x axis: Q rows of J.
    pub s_x: Vec<Vec<f64>>,
    /// Every demonstration's `s`, y axis.
    pub s_y: Vec<Vec<f64>>,
    /// Mean `s`, x axis (J).
    pub s_mean_x: Vec<f64>,
    /// Mean `s`, y axis.
    pub s_mean_y: Vec<f64>,
    /// Covariance of `s` (divisor Q - 1), x axis: J x J.
    pub s_cov_x: Vec<Vec<f64>>,
    /// Covariance of `s`, y axis.
    pub s_cov_y: Vec<Vec<f64>>,
}

/// A closed interval `[min, max]`.
pub type Range = [f64; 2];

/// The demonstrations' nominal values (means) and ranges, in the primitive's local frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Nominal {
    /// Mean duration, s.
    pub duration: f64,
    /// Range of durations, s.
    pub duration_range: Range,
    /// Mean initial velocity (local frame), m/s.
    pub v0: [f64; 2],
    /// Range of the initial longitudinal velocity, m/s.
    pub v0_x_range: Range,
    /// Range of the initial lateral velocity, m/s.
    pub v0_y_range: Range,
    /// Range of the initial speed, m/s.
    pub speed0_range: Range,
    /// Mean goal (end point, local frame), m.
    pub goal: [f64; 2],
    /// Range of the goal's x, m.
    pub goal_x_range: Range,
    /// Range of the goal's y, m.
    pub goal_y_range: Range,
}

/// One learned primitive type (SPEC.md §2 step 6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveType {
    /// File format version, [`FORMAT`].
    pub format: u32,
    /// Type id, e.g. `lane_change_left`; the file is `<id>.toml`.
    pub id: String,
    /// The equations' constants.
    pub model: Model,
    /// How it was learned.
    pub learning: Learning,
    /// The learned shape.
    pub shape: Shape,
    /// Nominal values and ranges.
    pub nominal: Nominal,
}

/// An error loading or saving library files.
#[derive(Debug)]
#[non_exhaustive]
pub enum LibraryError {
    /// A file or directory could not be read or written.
    Io {
        /// The path.
        path: String,
        /// What was being done.
        action: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML is malformed, or a field is missing or of the wrong type.
    Parse {
        /// The file.
        file: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// The file is of another format version.
    Format {
        /// The file.
        file: String,
        /// The version found.
        found: i64,
    },
    /// A field's value is unusable.
    Invalid {
        /// The file (or type id).
        file: String,
        /// The field.
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// A directory holds no type files.
    Empty {
        /// The directory.
        dir: String,
    },
    /// A type id asked for is not in the library.
    UnknownType {
        /// The id asked for.
        id: String,
        /// The ids there are.
        known: Vec<String>,
    },
}

impl fmt::Display for LibraryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LibraryError::Io {
                path,
                action,
                source,
            } => write!(f, "{path}: cannot {action}: {source}"),
            LibraryError::Parse { file, message } => {
                write!(f, "{file}: not a valid primitive type file: {message}")
            }
            LibraryError::Format { file, found } => write!(
                f,
                "{file}: field format: library format {found}, this build reads format {FORMAT} (relearn the type with `primo learn`)"
            ),
            LibraryError::Invalid {
                file,
                field,
                problem,
            } => write!(f, "{file}: field {field}: {problem}"),
            LibraryError::Empty { dir } => write!(
                f,
                "{dir}: no primitive type files (*.toml) in this directory"
            ),
            LibraryError::UnknownType { id, known } => write!(
                f,
                "unknown primitive type {id:?}; the library has: {}",
                known.join(", ")
            ),
        }
    }
}

impl std::error::Error for LibraryError {
    /// The I/O error of `Io`.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LibraryError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn invalid(file: &str, field: impl Into<String>, problem: impl Into<String>) -> LibraryError {
    LibraryError::Invalid {
        file: file.into(),
        field: field.into(),
        problem: problem.into(),
    }
}

fn check_finite(file: &str, field: &str, v: &[f64]) -> Result<(), LibraryError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(
            file,
            format!("{field}[{i}]"),
            "not a finite number",
        )),
        None => Ok(()),
    }
}

fn check_matrix(
    file: &str,
    field: &str,
    m: &[Vec<f64>],
    rows: usize,
    cols: usize,
) -> Result<(), LibraryError> {
    if m.len() != rows {
        return Err(invalid(
            file,
            field,
            format!("{} rows, expected {rows}", m.len()),
        ));
    }
    for (r, row) in m.iter().enumerate() {
        if row.len() != cols {
            return Err(invalid(
                file,
                format!("{field}[{r}]"),
                format!("{} values, expected {cols}", row.len()),
            ));
        }
        check_finite(file, &format!("{field}[{r}]"), row)?;
    }
    Ok(())
}

impl PrimitiveType {
    /// Number of fine-tuning parameters per axis `J`.
    pub fn j(&self) -> usize {
        self.shape.w_x.len()
    }

    /// Number of demonstrations learned from `Q`.
    pub fn q(&self) -> usize {
        self.shape.s_x.len()
    }

    /// Checks that every part fits together; `file` names the source in the error.
    pub fn validate(&self, file: &str) -> Result<(), LibraryError> {
        if self.format != FORMAT {
            return Err(LibraryError::Format {
                file: file.into(),
                found: self.format as i64,
            });
        }
        if self.id.is_empty()
            || !self
                .id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(invalid(
                file,
                "id",
                format!("{:?}: use letters, digits, '_' and '-'", self.id),
            ));
        }
        self.model
            .validate()
            .map_err(|p| invalid(file, "model", p))?;
        self.learning
            .preparation
            .validate()
            .map_err(|p| invalid(file, "learning.preparation", p))?;
        let (j, n, q) = (self.j(), self.model.kernels(), self.q());
        if j == 0 {
            return Err(invalid(file, "shape.w_x", "no basis shapes (J = 0)"));
        }
        if self.learning.j != j {
            return Err(invalid(
                file,
                "learning.j",
                format!("{} but shape.w_x has {j} rows", self.learning.j),
            ));
        }
        if !(self.learning.ridge.is_finite() && self.learning.ridge >= 0.0) {
            return Err(invalid(file, "learning.ridge", "must be >= 0 and finite"));
        }
        let s = &self.shape;
        check_finite(file, "shape.singular_values_x", &s.singular_values_x)?;
        check_finite(file, "shape.singular_values_y", &s.singular_values_y)?;
        check_matrix(file, "shape.w_x", &s.w_x, j, n)?;
        check_matrix(file, "shape.w_y", &s.w_y, j, n)?;
        check_matrix(file, "shape.s_x", &s.s_x, q, j)?;
        check_matrix(file, "shape.s_y", &s.s_y, q, j)?;
        check_matrix(file, "shape.s_cov_x", &s.s_cov_x, j, j)?;
        check_matrix(file, "shape.s_cov_y", &s.s_cov_y, j, j)?;
        check_matrix(
            file,
            "shape.s_mean_x",
            std::slice::from_ref(&s.s_mean_x),
            1,
            j,
        )?;
        check_matrix(
            file,
            "shape.s_mean_y",
            std::slice::from_ref(&s.s_mean_y),
            1,
            j,
        )?;
        if self.learning.segments.len() != q {
            return Err(invalid(
                file,
                "learning.segments",
                format!(
                    "{} ids for {q} rows of shape.s_x",
                    self.learning.segments.len()
                ),
            ));
        }
        let nm = &self.nominal;
        if !(nm.duration.is_finite() && nm.duration > 0.0) {
            return Err(invalid(
                file,
                "nominal.duration",
                "must be positive and finite",
            ));
        }
        for (field, v) in [
            ("nominal.duration_range", &nm.duration_range[..]),
            ("nominal.v0", &nm.v0[..]),
            ("nominal.v0_x_range", &nm.v0_x_range[..]),
            ("nominal.v0_y_range", &nm.v0_y_range[..]),
            ("nominal.speed0_range", &nm.speed0_range[..]),
            ("nominal.goal", &nm.goal[..]),
            ("nominal.goal_x_range", &nm.goal_x_range[..]),
            ("nominal.goal_y_range", &nm.goal_y_range[..]),
        ] {
            check_finite(file, field, v)?;
        }
        Ok(())
    }

    /// Parses and validates a type from TOML text; `file` names it in errors.
    pub fn from_toml(file: &str, text: &str) -> Result<Self, LibraryError> {
        // Read the format first so that a file of another version says so, not "unknown field".
        if let Ok(v) = text.parse::<toml::Table>() {
            match v.get("format") {
                Some(toml::Value::Integer(f)) if *f != FORMAT as i64 => {
                    return Err(LibraryError::Format {
                        file: file.into(),
                        found: *f,
                    })
                }
                Some(toml::Value::Integer(_)) => {}
                Some(_) => return Err(invalid(file, "format", "must be an integer")),
                None => {
                    return Err(invalid(
                        file,
                        "format",
                        "missing (a library file starts with `format = 1`)",
                    ))
                }
            }
        }
        let ty: PrimitiveType = toml::from_str(text).map_err(|e| LibraryError::Parse {
            file: file.into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        ty.validate(file)?;
        Ok(ty)
    }

    /// The type as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a primitive type always serialises to TOML")
    }

    /// Loads a type file.
    pub fn load(path: &Path) -> Result<Self, LibraryError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| LibraryError::Io {
            path: file.clone(),
            action: "read",
            source,
        })?;
        Self::from_toml(&file, &text)
    }

    /// Saves the type to `path` atomically (temporary file, fsync, rename).
    pub fn save(&self, path: &Path) -> Result<(), LibraryError> {
        self.validate(&path.display().to_string())?;
        write_atomic(path, self.to_toml().as_bytes()).map_err(|source| LibraryError::Io {
            path: path.display().to_string(),
            action: "write",
            source,
        })
    }

    /// The demonstration file this type was learned from, resolved against the directory of the
    /// type file.
    pub fn demos_path(&self, type_dir: &Path) -> PathBuf {
        let p = Path::new(&self.learning.demos);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            type_dir.join(p)
        }
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory, fsync and rename, so
/// that `path` holds either its old or its new content, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The start speed that splits lane keeping into the library's two speed classes, m/s (the
/// default of `primo demos ngsim --lane-keep-split`; [`Library::lane_keeping`]).
pub const LANE_KEEP_SPLIT: f64 = 10.0;

/// A primitive library: the types of one directory, by id.
#[derive(Clone, Debug)]
pub struct Library {
    /// The directory it was loaded from.
    pub dir: PathBuf,
    /// Types by id.
    pub types: BTreeMap<String, PrimitiveType>,
}

impl Library {
    /// Loads every `*.toml` file of `dir`; the id in each file must match its file name.
    pub fn load(dir: &Path) -> Result<Self, LibraryError> {
        let shown = dir.display().to_string();
        let entries = std::fs::read_dir(dir).map_err(|source| LibraryError::Io {
            path: shown.clone(),
            action: "read the library directory",
            source,
        })?;
        let mut paths = vec![];
        for e in entries {
            let e = e.map_err(|source| LibraryError::Io {
                path: shown.clone(),
                action: "list",
                source,
            })?;
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml") && p.is_file() {
                paths.push(p);
            }
        }
        paths.sort();
        if paths.is_empty() {
            return Err(LibraryError::Empty { dir: shown });
        }
        let mut types = BTreeMap::new();
        for p in paths {
            let ty = PrimitiveType::load(&p)?;
            let stem = p.file_stem().map(|s| s.to_string_lossy().to_string());
            if stem.as_deref() != Some(ty.id.as_str()) {
                return Err(invalid(
                    &p.display().to_string(),
                    "id",
                    format!(
                        "{:?} differs from the file name (a type's file is <id>.toml)",
                        ty.id
                    ),
                ));
            }
            types.insert(ty.id.clone(), ty);
        }
        Ok(Library {
            dir: dir.to_path_buf(),
            types,
        })
    }

    /// The lane-keeping type for a start speed `v`, m/s: the speed class of the shipped
    /// library (`lane_keep_low` below [`LANE_KEEP_SPLIT`], `lane_keep_high` from it), else
    /// `lane_keep`; None when the library has none of them.
    pub fn lane_keeping(&self, v: f64) -> Option<&'static str> {
        let class = if v < LANE_KEEP_SPLIT {
            "lane_keep_low"
        } else {
            "lane_keep_high"
        };
        [class, "lane_keep"]
            .into_iter()
            .find(|t| self.types.contains_key(*t))
    }

    /// The type with this id.
    pub fn get(&self, id: &str) -> Result<&PrimitiveType, LibraryError> {
        self.types.get(id).ok_or_else(|| LibraryError::UnknownType {
            id: id.into(),
            known: self.types.keys().cloned().collect(),
        })
    }
}

/// Smoothing of tracking noise before differencing (SPEC.md §2 step 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Smoothing {
    /// No smoothing: differences of the linearly resampled positions.
    None,
    /// Local quadratic regression of the re-framed recorded positions with Gaussian weights of
    /// standard deviation `sigma` seconds (cut at `±6 sigma`, where the weight is 1.5e-8, so
    /// that no sample enters the window with a jump), evaluated at the grid times.
    /// Unbiased for quadratic motion, also at the ends of the record.
    LocalQuadratic {
        /// Standard deviation of the Gaussian weights, s.
        sigma: f64,
    },
}

/// How demonstrations are prepared for learning.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preparation {
    /// Smoothing before differencing.
    pub smoothing: Smoothing,
    /// Demonstrations whose (smoothed) acceleration exceeds this anywhere are rejected as
    /// tracking artefacts, m/s^2.
    pub max_accel: f64,
}

impl Default for Preparation {
    fn default() -> Self {
        Preparation {
            smoothing: Smoothing::None,
            max_accel: f64::INFINITY,
        }
    }
}

impl Preparation {
    /// Checks the settings; `Err` names the field.
    pub fn validate(&self) -> Result<(), String> {
        if let Smoothing::LocalQuadratic { sigma } = self.smoothing {
            if !(sigma.is_finite() && sigma > 0.0) {
                return Err(format!(
                    "smoothing.sigma must be positive and finite, got {sigma}"
                ));
            }
        }
        if self.max_accel.is_nan() || self.max_accel <= 0.0 {
            return Err(format!(
                "max_accel must be positive, got {}",
                self.max_accel
            ));
        }
        Ok(())
    }
}
