//! CommonRoad XML (formats 2018b and 2020a): import of scenarios and export of solutions.

use super::ImportError;
use crate::scenario::Scenario;
use std::path::Path;

/// Parses `type:duration,...`.
pub fn parse_sequence(s: &str) -> Result<Vec<(String, f64)>, String> {
    Err(format!("{s}: not yet"))
}

/// Imports a CommonRoad file.
pub fn import(
    _file: &Path,
    _sequence: Option<&[(String, f64)]>,
    _problem: Option<u64>,
) -> Result<Scenario, ImportError> {
    Err(ImportError::Unusable("not yet".into()))
}
