//! Formats out: a plan's samples as CSV or JSON and their reader ([`samples`]), the SVG
//! picture ([`svg`]), a
//! CommonRoad solution ([`commonroad`]).

pub mod commonroad;
pub mod samples;
pub mod svg;
