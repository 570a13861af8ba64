//! A small reader and writer for the numeric CSV files primo reads and writes (demonstrations,
//! trajectories): a header row, comma-separated fields, no quoting. Errors name the file, the
//! line and the column. Numbers are written in shortest round-trip form.

use std::fmt;
use std::path::Path;

/// A parsed CSV file: header names and rows of raw fields.
#[derive(Clone, Debug)]
pub struct Table {
    /// The file it came from (for error messages).
    pub file: String,
    /// Column names, trimmed.
    pub header: Vec<String>,
    /// Rows of fields, each as long as the header.
    pub rows: Vec<Vec<String>>,
    /// The 1-based line number of each row.
    pub lines: Vec<usize>,
}

/// An error reading a CSV file.
#[derive(Debug)]
#[non_exhaustive]
pub enum CsvError {
    /// The file could not be read.
    Io {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is empty (no header).
    NoHeader {
        /// The file.
        file: String,
    },
    /// A row has another number of fields than the header (a truncated file, for example).
    FieldCount {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields in the header.
        expected: usize,
    },
    /// A field that must be a finite number is not.
    Number {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// The column name.
        column: String,
        /// The field's text.
        text: String,
    },
    /// Quoted fields are not supported.
    Quote {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
    },
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CsvError::Io { file, source } => write!(f, "{file}: cannot read: {source}"),
            CsvError::NoHeader { file } => write!(f, "{file}: empty file, expected a header row"),
            CsvError::FieldCount {
                file,
                line,
                found,
                expected,
            } => write!(
                f,
                "{file}:{line}: {found} fields, the header has {expected} (truncated or malformed row)"
            ),
            CsvError::Number {
                file,
                line,
                column,
                text,
            } => write!(
                f,
                "{file}:{line}: column {column}: {text:?} is not a finite number"
            ),
            CsvError::Quote { file, line } => {
                write!(f, "{file}:{line}: quoted fields are not supported")
            }
        }
    }
}

impl std::error::Error for CsvError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            CsvError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads and parses a CSV file.
pub fn read(path: &Path) -> Result<Table, CsvError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| CsvError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&file, &text)
}

/// Parses CSV text; `file` names it in errors.
pub fn parse(file: &str, text: &str) -> Result<Table, CsvError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, head)) = lines.next() else {
        return Err(CsvError::NoHeader { file: file.into() });
    };
    let header: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
    let mut rows = vec![];
    let mut nums = vec![];
    for (i, l) in lines {
        if l.contains('"') {
            return Err(CsvError::Quote {
                file: file.into(),
                line: i + 1,
            });
        }
        let fields: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
        if fields.len() != header.len() {
            return Err(CsvError::FieldCount {
                file: file.into(),
                line: i + 1,
                found: fields.len(),
                expected: header.len(),
            });
        }
        rows.push(fields);
        nums.push(i + 1);
    }
    Ok(Table {
        file: file.into(),
        header,
        rows,
        lines: nums,
    })
}

impl Table {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The field at row `r`, column `c` as a finite number.
    pub fn number(&self, r: usize, c: usize) -> Result<f64, CsvError> {
        let text = &self.rows[r][c];
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(CsvError::Number {
                file: self.file.clone(),
                line: self.lines[r],
                column: self.header[c].clone(),
                text: text.clone(),
            }),
        }
    }
}

/// Formats a number in shortest round-trip form (plain for ordinary magnitudes, exponent form
/// for very small or very large ones); parsing the text gives back the same `f64`.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Writes a header and rows of numbers as CSV text.
pub fn to_string(header: &[&str], rows: impl Iterator<Item = Vec<f64>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for row in rows {
        let fields: Vec<String> = row.into_iter().map(num).collect();
        s.push_str(&fields.join(","));
        s.push('\n');
    }
    s
}
