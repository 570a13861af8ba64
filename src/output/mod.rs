//! Formats out: a plan's samples as CSV or JSON and their reader ([`samples`]), the plan's SVG
//! picture ([`svg`]), a learned type's figures and picture ([`show`]), a CommonRoad solution
//! ([`commonroad`]), a plan or drive animated in one HTML page ([`html`]).

pub mod commonroad;
pub mod html;
pub mod samples;
pub mod show;
pub mod svg;
