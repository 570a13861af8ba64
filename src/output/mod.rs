//! Formats out: a plan's samples as CSV or JSON and their reader ([`samples`]), the SVG
//! picture ([`svg`]).

pub mod samples;
pub mod svg;
