//! Real traffic in: scenarios imported from recorded data. [`ngsim`] makes replays of the NGSIM
//! recordings (the ego vehicle is a recorded human driver, every other vehicle a moving
//! obstacle); [`commonroad`] reads CommonRoad XML (2018b, 2020a) and writes CommonRoad
//! solutions; [`road`] turns lanelets into road boundaries for both. What an import cannot carry
//! over is named in [`crate::scenario::Source::unsupported`], never dropped silently.

pub mod commonroad;
pub mod ngsim;
pub mod road;

use std::fmt;
use std::io::Read;
use std::path::Path;

/// Why an import failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImportError {
    /// A file cannot be read.
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is malformed.
    Format {
        /// The file.
        file: String,
        /// 1-based line (CSV) or the element path (XML), when known.
        at: Option<String>,
        /// What is wrong and what is expected.
        problem: String,
    },
    /// The requested scenario, segment, vehicle or planning problem is not in the data.
    NotFound {
        /// What was asked for.
        what: String,
        /// What there is instead.
        known: String,
    },
    /// The import cannot make a plannable scenario; says why.
    Unusable(String),
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImportError::Io { file, source } => write!(f, "{file}: cannot read: {source}"),
            ImportError::Format { file, at, problem } => match at {
                Some(a) => write!(f, "{file}: {a}: {problem}"),
                None => write!(f, "{file}: {problem}"),
            },
            ImportError::NotFound { what, known } => write!(f, "{what} not found; {known}"),
            ImportError::Unusable(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for ImportError {
    /// The I/O error of `Io`.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ImportError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads a file as text, un-gzipping it when its name ends in `.gz`.
pub fn read_text(path: &Path) -> Result<String, ImportError> {
    let file = path.display().to_string();
    let io = |source| ImportError::Io {
        file: file.clone(),
        source,
    };
    let bytes = std::fs::read(path).map_err(io)?;
    let mut text = String::new();
    if path.extension().is_some_and(|e| e == "gz") {
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut text)
            .map_err(io)?;
    } else {
        text = String::from_utf8(bytes).map_err(|_| ImportError::Format {
            file: file.clone(),
            at: None,
            problem: "not UTF-8 text".into(),
        })?;
    }
    Ok(text)
}

/// A CSV table of text cells with a header row (the data files have no quoted cells). Cells
/// are spans of the text, so that a large file costs no allocation per cell.
pub(crate) struct Table<'a> {
    pub(crate) file: String,
    header: Vec<&'a str>,
    /// Every row's cells, `header.len()` per row.
    cells: Vec<&'a str>,
    /// Every row's 1-based line.
    lines: Vec<usize>,
}

impl<'a> Table<'a> {
    pub(crate) fn parse(file: &str, text: &'a str) -> Result<Table<'a>, ImportError> {
        Self::parse_where(file, text, None)
    }

    /// Like [`Table::parse`], keeping only the rows whose first cell is `first` (when given).
    pub(crate) fn parse_where(
        file: &str,
        text: &'a str,
        first: Option<&str>,
    ) -> Result<Table<'a>, ImportError> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, head)) = lines.next() else {
            return Err(ImportError::Format {
                file: file.into(),
                at: None,
                problem: "empty file; expected a header row".into(),
            });
        };
        let header: Vec<&str> = head.split(',').map(str::trim).collect();
        let mut cells = Vec::with_capacity(text.len() / 8);
        let mut rows = vec![];
        for (i, l) in lines {
            if let Some(f) = first {
                if !(l.starts_with(f) && l[f.len()..].starts_with(',')) {
                    continue;
                }
            }
            let before = cells.len();
            cells.extend(l.split(',').map(str::trim));
            if cells.len() - before != header.len() {
                return Err(ImportError::Format {
                    file: file.into(),
                    at: Some(format!("line {}", i + 1)),
                    problem: format!(
                        "{} cells; expected {} ({})",
                        cells.len() - before,
                        header.len(),
                        header.join(",")
                    ),
                });
            }
            rows.push(i + 1);
        }
        Ok(Table {
            file: file.into(),
            header,
            cells,
            lines: rows,
        })
    }

    pub(crate) fn column(&self, name: &str) -> Result<usize, ImportError> {
        self.header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| ImportError::Format {
                file: self.file.clone(),
                at: Some("line 1".into()),
                problem: format!("no column {name:?}"),
            })
    }

    /// `(line, cells)` of every row.
    pub(crate) fn rows(&self) -> impl Iterator<Item = (usize, &[&'a str])> {
        self.lines
            .iter()
            .copied()
            .zip(self.cells.chunks_exact(self.header.len().max(1)))
    }

    pub(crate) fn number(&self, line: usize, row: &[&str], col: usize) -> Result<f64, ImportError> {
        match row[col].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(ImportError::Format {
                file: self.file.clone(),
                at: Some(format!("line {line}")),
                problem: format!(
                    "column {:?}: {:?} is not a finite number",
                    self.header[col], row[col]
                ),
            }),
        }
    }
}
