//! The NGSIM data source: turns the segments of `segments.csv` (with their index) into one
//! demonstration file per primitive type, split by the index's `kind` and `direction`.

use crate::csv::{self, CsvError};
use std::collections::BTreeMap;
use std::path::Path;

/// The primitive type id of a segment kind and direction: `lane_change_left`,
/// `lane_change_right`, `turn_left`, `turn_right`, `lane_keep` (straight needs no suffix).
pub fn type_id(kind: &str, direction: &str) -> String {
    if direction == "straight" || direction.is_empty() {
        kind.to_string()
    } else {
        format!("{kind}_{direction}")
    }
}

/// Demonstration files by type id, as CSV text (`segment_id,t,x,y,speed,course`), with the
/// number of segments in each. With `lane_keep_split`, lane keeping is also split by start
/// speed into `lane_keep_low` (below it, m/s) and `lane_keep_high`, the speed classes that let
/// a turn or a lane change be followed by lane keeping at a fitting speed.
pub fn demo_files(
    segments: &Path,
    index: &Path,
    lane_keep_split: Option<f64>,
) -> Result<BTreeMap<String, (usize, String)>, CsvError> {
    let idx = csv::read(index)?;
    let col = |t: &csv::Table, name: &str| {
        t.column(name).ok_or_else(|| CsvError::FieldCount {
            file: format!("{} (column {name} missing)", t.file),
            line: 1,
            found: t.header.len(),
            expected: t.header.len() + 1,
        })
    };
    let (ic, kc, dc) = (
        col(&idx, "segment_id")?,
        col(&idx, "kind")?,
        col(&idx, "direction")?,
    );
    let vc0 = col(&idx, "v_start")?;
    let mut kind_of: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for (r, row) in idx.rows.iter().enumerate() {
        let ty = type_id(&row[kc], &row[dc]);
        let mut types = vec![ty.clone()];
        if let (Some(split), "lane_keep") = (lane_keep_split, ty.as_str()) {
            let v = idx.number(r, vc0)?;
            types.push(
                if v < split {
                    "lane_keep_low"
                } else {
                    "lane_keep_high"
                }
                .to_string(),
            );
        }
        kind_of.insert(row[ic].clone(), types);
    }
    let seg = csv::read(segments)?;
    let (sc, tc, xc, yc, vc, hc) = (
        col(&seg, "segment_id")?,
        col(&seg, "t")?,
        col(&seg, "x")?,
        col(&seg, "y")?,
        col(&seg, "speed")?,
        col(&seg, "heading")?,
    );
    let mut out: BTreeMap<String, (usize, String)> = BTreeMap::new();
    let mut last_seg: BTreeMap<String, String> = BTreeMap::new();
    for r in 0..seg.rows.len() {
        let id = &seg.rows[r][sc];
        let Some(types) = kind_of.get(id) else {
            continue;
        };
        let vals = [
            seg.number(r, tc)?,
            seg.number(r, xc)?,
            seg.number(r, yc)?,
            seg.number(r, vc)?,
            seg.number(r, hc)?,
        ];
        let fields: Vec<String> = vals.iter().map(|&v| csv::num(v)).collect();
        for ty in types {
            let entry = out
                .entry(ty.clone())
                .or_insert_with(|| (0, "segment_id,t,x,y,speed,course\n".to_string()));
            if last_seg.get(ty) != Some(id) {
                entry.0 += 1;
                last_seg.insert(ty.clone(), id.clone());
            }
            entry.1.push_str(id);
            entry.1.push(',');
            entry.1.push_str(&fields.join(","));
            entry.1.push('\n');
        }
    }
    Ok(out)
}
