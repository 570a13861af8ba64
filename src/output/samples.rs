//! A plan's samples as files: the CSV and JSON `primo plan --out` writes, and the reader that
//! `primo check` and replays use for either (one reader for both formats).

use crate::csv;
use crate::plan::{self, Plan};
use serde_json::json;

/// A samples file's format, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.csv`: a header of [`plan::COLUMNS`], a row a sample.
    Csv,
    /// `.json`: `{"dt", "join", "t0", "targets", "samples": {column: [values]}}`.
    Json,
}

impl Format {
    /// The format of a path by its extension (`.csv`, `.json`); `None` for any other.
    pub fn of_path(path: &std::path::Path) -> Option<Format> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Some(Format::Csv),
            Some("json") => Some(Format::Json),
            _ => None,
        }
    }
}

/// A plan's samples in `format` (what `primo plan --out` writes; [`read_table`] reads either).
pub fn to_string(p: &Plan, format: Format) -> String {
    match format {
        Format::Csv => csv::to_string(
            &plan::COLUMNS,
            p.samples.iter().map(|s| s.values().to_vec()),
        ),
        Format::Json => {
            let mut cols = serde_json::Map::new();
            for (k, name) in plan::COLUMNS.iter().enumerate() {
                let v: Vec<f64> = p.samples.iter().map(|s| s.values()[k]).collect();
                cols.insert(name.to_string(), json!(v));
            }
            json!({"dt": p.dt, "join": p.join, "t0": p.t0, "targets": p.targets, "samples": cols})
                .to_string()
        }
    }
}

/// The plan's figures as JSON: the keys `primo plan --json` promises (docs/errors.md).
pub fn figures_json(p: &Plan) -> serde_json::Value {
    json!({
        "join": p.join,
        "a_max": p.metrics.a_max,
        "a_max_t": p.metrics.a_max_t,
        "a_max_join": p.metrics.a_max_join,
        "a_max_per_join": p.metrics.a_max_per_join,
        "a_lon_max": p.metrics.a_lon_max,
        "a_lat_max": p.metrics.a_lat_max,
        "dd": p.metrics.delta_d,
        "end_distance": p.metrics.end_distance,
        "target_tolerance": p.target_tolerance,
        "missed_targets": p.missed_targets(),
        "compliant": p.compliance.as_ref().map(|c| c.compliant),
        "violations": p.compliance.as_ref().map(|c| c.violations.clone()).unwrap_or_default(),
        "iterations": p.iterations,
        "deltas": p.deltas,
        "samples": p.samples.len(),
        "duration": p.samples.last().map(|s| s.t).unwrap_or(0.0),
        "rounded": p.rounded,
        "collision": p.collision,
        "goal": p.goal,
        "beyond_comfort": p.beyond_comfort,
        "accel_kept": p.accel_kept,
        "between_samples": p.between_samples,
    })
}

/// Poses `(t, x, y, heading)` of a plan file (CSV or JSON, see [`read_table`]): the `heading` column where there is one, else the
/// direction of the central-difference velocity (one-sided at the ends).
pub fn read_poses(path: &std::path::Path) -> Result<Vec<[f64; 4]>, String> {
    let table = read_table(path)?;
    let (p, h) = positions_of(&table)?;
    let hc = table.column("heading");
    let t0 = table
        .number(0, table.column("t").expect("checked"))
        .map_err(|e| e.to_string())?;
    let n = p.len();
    (0..n)
        .map(|i| {
            let heading = match hc {
                Some(c) => table.number(i, c).map_err(|e| e.to_string())?,
                None => {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                    (p[b][1] - p[a][1]).atan2(p[b][0] - p[a][0])
                }
            };
            Ok([t0 + i as f64 * h, p[i][0], p[i][1], heading])
        })
        .collect()
}

/// Positions of a plan read from a file with columns `t, x, y` (others ignored; CSV or JSON,
/// see [`read_table`]), and its sample interval. The samples must be evenly spaced in time (to 1e-9 relative).
pub fn read_positions(path: &std::path::Path) -> Result<(Vec<[f64; 2]>, f64), String> {
    let table = read_table(path)?;
    positions_of(&table)
}

fn positions_of(table: &csv::Table) -> Result<(Vec<[f64; 2]>, f64), String> {
    let col = |n: &str| {
        table
            .column(n)
            .ok_or_else(|| format!("{}: no column {n} (a plan CSV has t, x, y)", table.file))
    };
    let (tc, xc, yc) = (col("t")?, col("x")?, col("y")?);
    if table.rows.len() < 3 {
        return Err(format!(
            "{}: {} samples; the checker needs at least 3",
            table.file,
            table.rows.len()
        ));
    }
    let mut t = vec![];
    let mut p = vec![];
    for r in 0..table.rows.len() {
        t.push(table.number(r, tc).map_err(|e| e.to_string())?);
        p.push([
            table.number(r, xc).map_err(|e| e.to_string())?,
            table.number(r, yc).map_err(|e| e.to_string())?,
        ]);
    }
    let h = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if h.is_nan() || h <= 0.0 {
        return Err(format!("{}: times do not increase", table.file));
    }
    for (i, w) in t.windows(2).enumerate() {
        if ((w[1] - w[0]) - h).abs() > 1e-9 * h.max(1.0) {
            return Err(format!(
                "{}:{}: samples are not evenly spaced (interval {} s, expected {h} s)",
                table.file,
                table.lines[i + 1],
                w[1] - w[0]
            ));
        }
    }
    Ok((p, h))
}

/// A plan file as a table: CSV, or the JSON `primo plan --out x.json` writes (`{"samples":
/// {"t": [...], "x": [...], ...}}`, one array per column), by the extension `.json`. A JSON
/// table's "lines" are its sample numbers (1-based).
pub fn read_table(path: &std::path::Path) -> Result<csv::Table, String> {
    if path.extension().and_then(|e| e.to_str()) != Some("json") {
        return csv::read(path).map_err(|e| e.to_string());
    }
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: cannot read: {e}"))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{file}: not JSON: {e}"))?;
    let cols = v
        .get("samples")
        .and_then(|s| s.as_object())
        .ok_or_else(|| {
            format!(
                "{file}: no \"samples\" object of columns (as `primo plan --out x.json` writes)"
            )
        })?;
    let mut header = vec![];
    let mut columns: Vec<Vec<String>> = vec![];
    for (name, values) in cols {
        let values = values
            .as_array()
            .ok_or_else(|| format!("{file}: samples.{name}: expected an array of numbers"))?;
        let mut col = vec![];
        for (i, x) in values.iter().enumerate() {
            match x.as_f64() {
                Some(x) => col.push(x.to_string()),
                None => return Err(format!("{file}: samples.{name}[{i}]: {x} is not a number")),
            }
        }
        header.push(name.clone());
        columns.push(col);
    }
    let n = columns.first().map(|c| c.len()).unwrap_or(0);
    if let Some((k, c)) = columns.iter().enumerate().find(|(_, c)| c.len() != n) {
        return Err(format!(
            "{file}: samples.{} has {} values, samples.{} {n}",
            header[k],
            c.len(),
            header[0]
        ));
    }
    Ok(csv::Table {
        file,
        header,
        rows: (0..n)
            .map(|i| columns.iter().map(|c| c[i].clone()).collect())
            .collect(),
        lines: (1..=n).collect(),
    })
}
