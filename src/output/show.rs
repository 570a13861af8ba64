//! A learned primitive type as figures and a picture (`primo show TYPE`): the demonstrations
//! it was learned from (re-framed as learning re-frames them), its mean regeneration and a band
//! of regenerations with `s` sampled from the learned distribution (seeded: mean +- 1 sigma of
//! the sampled positions at each time), its J basis shapes, and the singular-value spectrum
//! with the chosen J marked; [`figures`] are the type's numbers (Q, J, durations, speeds,
//! goals, `s` statistics) that `primo show` lists.
//! Q is the number of demonstrations learned from (SPEC.md), not of kernels.

use super::svg::{axes, esc, polygon, polyline, Frame};
use crate::learn::demo::{self, Demonstration, Prepared};
use crate::model::dynamics::Integrator;
use crate::model::library::PrimitiveType;
use crate::model::primitive;
use crate::model::regen::{self, Request};
use crate::model::rng::Rng;
use serde::Serialize;
use serde_json::json;
use std::fmt::Write;

/// How many regenerations the band samples.
pub const BAND_SAMPLES: usize = 200;

/// Points of the basis shapes over the phase `t / T`.
const BASIS_POINTS: usize = 201;

/// A type's figures: what `primo show` prints and lists.
pub fn figures(ty: &PrimitiveType) -> serde_json::Value {
    let n = &ty.nominal;
    let sd = |cov: &[Vec<f64>]| -> Vec<f64> {
        (0..cov.len())
            .map(|i| cov[i].get(i).copied().unwrap_or(f64::NAN).max(0.0).sqrt())
            .collect()
    };
    json!({
        "id": ty.id,
        "q": ty.q(),
        "j": ty.j(),
        "kernels": ty.model.kernels(),
        "rejected": ty.learning.rejected.len(),
        "demos": ty.learning.demos,
        "duration": n.duration,
        "duration_range": n.duration_range,
        "speed_range": n.speed0_range,
        "v0": n.v0,
        "goal": n.goal,
        "goal_x_range": n.goal_x_range,
        "goal_y_range": n.goal_y_range,
        "s_mean": [ty.shape.s_mean_x, ty.shape.s_mean_y],
        "s_sd": [sd(&ty.shape.s_cov_x), sd(&ty.shape.s_cov_y)],
        "singular_values": [ty.shape.singular_values_x, ty.shape.singular_values_y],
    })
}

/// The demonstrations drawn with a type: the file and what became of it.
#[derive(Clone, Debug, Serialize)]
pub struct Demos {
    /// The file read.
    pub path: String,
    /// Why it could not be read (the rest is drawn without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<String>,
    /// The demonstrations drawn, prepared with the type's settings.
    #[serde(skip)]
    pub prepared: Vec<Prepared>,
    /// How many are drawn.
    pub drawn: usize,
    /// Those that could not be prepared, `segment: reason`.
    pub rejected: Vec<String>,
}

impl Demos {
    /// The demonstrations of `path` (read already: `read`) prepared with `ty`'s settings; with
    /// `only_learned`, only the segments the type was learned from.
    pub fn of(
        ty: &PrimitiveType,
        path: &std::path::Path,
        read: Result<Vec<Demonstration>, String>,
        only_learned: bool,
    ) -> Demos {
        let mut out = Demos {
            path: path.display().to_string(),
            missing: None,
            prepared: vec![],
            drawn: 0,
            rejected: vec![],
        };
        match read {
            Err(why) => out.missing = Some(why),
            Ok(demos) => {
                for d in demos
                    .iter()
                    .filter(|d| !only_learned || ty.learning.segments.contains(&d.id))
                {
                    match demo::prepare(d, ty.model.samples, &ty.learning.preparation) {
                        Ok(p) => out.prepared.push(p),
                        Err(r) => out.rejected.push(format!("{}: {r}", d.id)),
                    }
                }
            }
        }
        out.drawn = out.prepared.len();
        out
    }
}

/// What the picture of a type shows, computed.
#[derive(Clone, Debug, Serialize)]
pub struct Shown {
    /// The type's figures ([`figures`]).
    pub figures: serde_json::Value,
    /// Its demonstrations.
    pub demos: Demos,
    /// The seed of the sampled `s`.
    pub seed: u64,
    /// How many regenerations were sampled.
    pub samples: usize,
    /// The nominal regeneration (mean duration, goal, `s` and start velocity) at `t`.
    #[serde(serialize_with = "mean_json")]
    pub mean: regen::Trajectory,
    /// The sampled regenerations' positions at the same times, per axis (x, y): their mean and
    /// standard deviation.
    #[serde(serialize_with = "band_json")]
    pub band: [[Vec<f64>; 2]; 2],
    /// A few of the sampled regenerations' paths, drawn faintly.
    #[serde(skip)]
    pub drawn_samples: Vec<[Vec<f64>; 2]>,
    /// The basis shapes `phi_j` over the phase `u = t / T` (x axis: J curves, y axis: J
    /// curves; as learned, not normalised).
    #[serde(skip)]
    pub basis: [Vec<Vec<f64>>; 2],
}

fn mean_json<S: serde::Serializer>(m: &regen::Trajectory, s: S) -> Result<S::Ok, S::Error> {
    json!({"t": m.t, "x": m.p[0], "y": m.p[1]}).serialize(s)
}

fn band_json<S: serde::Serializer>(b: &[[Vec<f64>; 2]; 2], s: S) -> Result<S::Ok, S::Error> {
    json!({
        "x": {"mean": b[0][0], "sd": b[0][1]},
        "y": {"mean": b[1][0], "sd": b[1][1]},
    })
    .serialize(s)
}

/// Samples of `s` from `N(mean, cov)`: `mean + V sqrt(L) z` by the symmetric eigen
/// decomposition `cov = V L V'` (negative round-off eigenvalues as 0), so that a singular
/// covariance (as few demonstrations as basis shapes) keeps its correlations. The factor
/// `V sqrt(L)` is computed once for every sample.
struct Normal {
    mean: Vec<f64>,
    factor: nalgebra::DMatrix<f64>,
}

impl Normal {
    fn new(mean: &[f64], cov: &[Vec<f64>]) -> Normal {
        let j = mean.len();
        let at = |r: usize, c: usize| cov.get(r).and_then(|row| row.get(c)).copied();
        let m = nalgebra::DMatrix::from_fn(j, j, |r, c| {
            (at(r, c).unwrap_or(0.0) + at(c, r).unwrap_or(0.0)) / 2.0
        });
        let eig = m.symmetric_eigen();
        let factor = nalgebra::DMatrix::from_fn(j, j, |r, k| {
            eig.eigenvectors[(r, k)] * eig.eigenvalues[k].max(0.0).sqrt()
        });
        Normal {
            mean: mean.to_vec(),
            factor,
        }
    }

    /// One sample (`mean.len()` standard normals drawn from `rng`).
    fn draw(&self, rng: &mut Rng) -> Vec<f64> {
        let j = self.mean.len();
        let z: Vec<f64> = (0..j).map(|_| rng.normal()).collect();
        (0..j)
            .map(|r| self.mean[r] + (0..j).map(|k| self.factor[(r, k)] * z[k]).sum::<f64>())
            .collect()
    }
}

/// The nominal regeneration, the band of `samples` regenerations with sampled `s` (seed
/// `seed`) and the basis shapes of `ty`, with its `demos`.
pub fn shown(
    ty: &PrimitiveType,
    demos: Demos,
    seed: u64,
    samples: usize,
) -> Result<Shown, regen::RegenError> {
    let integrator = Integrator::default();
    let nominal = Request::nominal(ty);
    let t = regen::sample_times(nominal.duration, nominal.duration / 100.0);
    let mean = regen::regenerate(ty, &nominal, &t, &integrator)?;
    let mut rng = Rng::seeded(seed);
    let mut sum = [vec![0.0; t.len()], vec![0.0; t.len()]];
    let mut sq = sum.clone();
    let mut drawn_samples = vec![];
    let (sx, sy) = (
        Normal::new(&ty.shape.s_mean_x, &ty.shape.s_cov_x),
        Normal::new(&ty.shape.s_mean_y, &ty.shape.s_cov_y),
    );
    for k in 0..samples {
        let req = Request {
            s_x: sx.draw(&mut rng),
            s_y: sy.draw(&mut rng),
            ..nominal.clone()
        };
        let r = regen::regenerate(ty, &req, &t, &integrator)?;
        for a in 0..2 {
            for (i, v) in r.p[a].iter().enumerate() {
                sum[a][i] += v;
                sq[a][i] += v * v;
            }
        }
        if k < 20 {
            drawn_samples.push(r.p);
        }
    }
    let n = samples.max(1) as f64;
    let band = [0, 1].map(|a| {
        let m: Vec<f64> = sum[a].iter().map(|s| s / n).collect();
        let sd = sq[a]
            .iter()
            .zip(&m)
            .map(|(q, m)| (q / n - m * m).max(0.0).sqrt())
            .collect();
        [m, sd]
    });
    let mut k = vec![0.0; ty.model.kernels()];
    let mut phi = vec![0.0; ty.j()];
    let mut basis = [vec![vec![]; ty.j()], vec![vec![]; ty.j()]];
    for i in 0..BASIS_POINTS {
        let u = i as f64 / (BASIS_POINTS - 1) as f64;
        ty.model.kernels_at(u, 1.0, &mut k);
        for (a, w) in [&ty.shape.w_x, &ty.shape.w_y].into_iter().enumerate() {
            primitive::basis(&k, w, &mut phi);
            for (j, v) in phi.iter().enumerate() {
                basis[a][j].push(*v);
            }
        }
    }
    Ok(Shown {
        figures: figures(ty),
        demos,
        seed,
        samples,
        mean,
        band,
        drawn_samples,
        basis,
    })
}

const W: f64 = 960.0;
const PAD: f64 = 64.0;
const PANEL_H: f64 = 210.0;
const GAP: f64 = 70.0;
const TITLE_H: f64 = 96.0;
/// The colours of the basis shapes, in order.
const COLOURS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

fn num(v: f64) -> String {
    format!("{:.3}", v)
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

/// The picture of a type (SVG): title with its figures, the path of the demonstrations with
/// the mean regeneration and sampled ones, the lateral and longitudinal positions against the
/// phase with the +-1 sigma band, the basis shapes, and the singular-value spectrum.
pub fn picture(s: &Shown) -> String {
    let f = &s.figures;
    let id = f["id"].as_str().unwrap_or("?");
    let j = f["j"].as_u64().unwrap_or(0) as usize;
    let panels = 5.0;
    let height = TITLE_H + panels * (PANEL_H + GAP) + 20.0;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{height:.0}" viewBox="0 0 {W} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let pair = |k: &str| {
        let v = &f[k];
        format!(
            "{}-{}",
            num(v[0].as_f64().unwrap_or(f64::NAN)),
            num(v[1].as_f64().unwrap_or(f64::NAN))
        )
    };
    let _ = writeln!(
        out,
        r#"<text x="{PAD}" y="28" font-size="18" font-weight="bold">primitive type {}</text>"#,
        esc(id)
    );
    let _ = writeln!(
        out,
        r#"<text x="{PAD}" y="50" font-size="13">{} kernels, J = {} basis shapes; learned from Q = {} demonstrations ({} rejected); duration mean {} s (range {} s)</text>"#,
        f["kernels"],
        j,
        f["q"],
        f["rejected"],
        num(f["duration"].as_f64().unwrap_or(f64::NAN)),
        pair("duration_range")
    );
    let _ = writeln!(
        out,
        r#"<text x="{PAD}" y="70" font-size="13">start speed {} m/s; mean goal ({}, {}) m, goal x {} m, y {} m (the start's frame)</text>"#,
        pair("speed_range"),
        num(f["goal"][0].as_f64().unwrap_or(f64::NAN)),
        num(f["goal"][1].as_f64().unwrap_or(f64::NAN)),
        pair("goal_x_range"),
        pair("goal_y_range")
    );
    let demos_line = match &s.demos.missing {
        Some(why) => format!("demonstrations: {} (not drawn)", why),
        None => format!(
            "demonstrations: {} of {} drawn{}",
            s.demos.drawn,
            s.demos.path,
            if s.demos.rejected.is_empty() {
                String::new()
            } else {
                format!(", {} not preparable", s.demos.rejected.len())
            }
        ),
    };
    let _ = writeln!(
        out,
        r##"<text x="{PAD}" y="88" font-size="12" fill="#555">{}; band: {} regenerations with s sampled from the learned N(mean, cov), seed {}</text>"##,
        esc(&demos_line),
        s.samples,
        s.seed
    );
    let pw = W - 2.0 * PAD;
    let panel = |k: usize| TITLE_H + 24.0 + k as f64 * (PANEL_H + GAP);
    let demos = &s.demos.prepared;
    let tn = s.mean.t.last().copied().unwrap_or(1.0).max(1e-9);
    let phase_mean: Vec<f64> = s.mean.t.iter().map(|t| t / tn).collect();

    // 1. The path in the start's frame.
    let (x0, x1) = range(
        demos
            .iter()
            .flat_map(|d| d.p[0].iter().copied())
            .chain(s.mean.p[0].iter().copied())
            .chain(s.drawn_samples.iter().flat_map(|p| p[0].iter().copied())),
    );
    let (y0, y1) = range(
        demos
            .iter()
            .flat_map(|d| d.p[1].iter().copied())
            .chain(s.mean.p[1].iter().copied())
            .chain(s.drawn_samples.iter().flat_map(|p| p[1].iter().copied())),
    );
    let fr = Frame {
        x0: PAD,
        y0: panel(0),
        w: pw,
        h: PANEL_H,
        xmin: x0,
        xmax: x1,
        ymin: y0,
        ymax: y1,
    };
    // How much taller a metre of y is drawn than a metre of x.
    let stretch = (fr.h / (fr.ymax - fr.ymin)) / (fr.w / (fr.xmax - fr.xmin));
    let scale = if (stretch - 1.0).abs() < 0.1 {
        String::new()
    } else {
        format!(" (y drawn {stretch:.1} times the x scale)")
    };
    axes(
        &mut out,
        &fr,
        "x along the start heading, m",
        &format!("path in the start's frame{scale}: demonstrations grey, mean regeneration black, sampled regenerations blue"),
    );
    let _ = writeln!(out, r#"<g id="demonstrations">"#);
    for d in demos {
        let _ = writeln!(out, "<g><title>{}</title>", esc(&d.id));
        polyline(
            &mut out,
            &fr,
            d.p[0].iter().copied().zip(d.p[1].iter().copied()),
            r##"stroke="#aaa" stroke-width="1""##,
        );
        let _ = writeln!(out, "</g>");
    }
    let _ = writeln!(out, "</g>");
    let _ = writeln!(out, r#"<g id="sampled">"#);
    for p in &s.drawn_samples {
        polyline(
            &mut out,
            &fr,
            p[0].iter().copied().zip(p[1].iter().copied()),
            r##"stroke="#1f77b4" stroke-opacity="0.35" stroke-width="1""##,
        );
    }
    let _ = writeln!(out, "</g>");
    let _ = writeln!(out, r#"<g id="mean">"#);
    polyline(
        &mut out,
        &fr,
        s.mean.p[0].iter().copied().zip(s.mean.p[1].iter().copied()),
        r##"stroke="black" stroke-width="2.2""##,
    );
    let _ = writeln!(out, "</g>");

    // 2. and 3. Lateral and longitudinal position against the phase, with the band.
    for (k, (a, name)) in [(1usize, "y (lateral), m"), (0usize, "x (along), m")]
        .into_iter()
        .enumerate()
    {
        let [m, sd] = &s.band[a];
        let (lo, hi) = range(
            demos
                .iter()
                .flat_map(|d| d.p[a].iter().copied())
                .chain(m.iter().zip(sd).flat_map(|(m, s)| [m - s, m + s])),
        );
        let fr = Frame {
            x0: PAD,
            y0: panel(1 + k),
            w: pw,
            h: PANEL_H,
            xmin: 0.0,
            xmax: 1.0,
            ymin: lo,
            ymax: hi,
        };
        axes(
            &mut out,
            &fr,
            "phase t / T",
            &format!("{name} against the phase: demonstrations grey, mean regeneration black, band mean +- 1 sigma of the sampled regenerations"),
        );
        let _ = writeln!(out, r#"<g id="band-{}">"#, ["x", "y"][a]);
        let mut pts: Vec<(f64, f64)> = phase_mean
            .iter()
            .zip(m.iter().zip(sd))
            .map(|(u, (m, s))| (*u, m + s))
            .collect();
        pts.extend(
            phase_mean
                .iter()
                .zip(m.iter().zip(sd))
                .rev()
                .map(|(u, (m, s))| (*u, m - s)),
        );
        polygon(
            &mut out,
            &fr,
            &pts,
            r##"fill="#1f77b4" fill-opacity="0.25" stroke="none""##,
            "mean +- 1 sigma of the sampled regenerations",
        );
        let _ = writeln!(out, "</g>");
        for d in demos {
            let td = d.duration.max(1e-9);
            polyline(
                &mut out,
                &fr,
                d.t.iter().map(|t| t / td).zip(d.p[a].iter().copied()),
                r##"stroke="#aaa" stroke-width="1""##,
            );
        }
        polyline(
            &mut out,
            &fr,
            phase_mean.iter().copied().zip(s.mean.p[a].iter().copied()),
            r##"stroke="black" stroke-width="2.2""##,
        );
    }

    // 4. The basis shapes, each scaled to a peak of 1 (their sizes are the weights'; the
    // singular values below rank them).
    let unit: Vec<Vec<Vec<f64>>> = s
        .basis
        .iter()
        .map(|axis| {
            axis.iter()
                .map(|c| {
                    let peak = c.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
                    c.iter().map(|v| v / peak).collect()
                })
                .collect()
        })
        .collect();
    let (lo, hi) = (-1.05, 1.05);
    let fr = Frame {
        x0: PAD,
        y0: panel(3),
        w: pw,
        h: PANEL_H,
        xmin: 0.0,
        xmax: 1.0,
        ymin: lo,
        ymax: hi,
    };
    axes(
        &mut out,
        &fr,
        "phase t / T",
        "basis shapes phi_j, each scaled to a peak of 1 (x solid, y dashed), one colour per j",
    );
    let _ = writeln!(out, r#"<g id="basis">"#);
    let u: Vec<f64> = (0..BASIS_POINTS)
        .map(|i| i as f64 / (BASIS_POINTS - 1) as f64)
        .collect();
    for (a, dash) in [(0, ""), (1, r#" stroke-dasharray="6 3""#)] {
        for (jj, curve) in unit[a].iter().enumerate() {
            let c = COLOURS[jj % COLOURS.len()];
            let _ = writeln!(out, "<g><title>phi_{} {}</title>", jj + 1, ["x", "y"][a]);
            polyline(
                &mut out,
                &fr,
                u.iter().copied().zip(curve.iter().copied()),
                &format!(r#"stroke="{c}" stroke-width="1.6"{dash}"#),
            );
            let _ = writeln!(out, "</g>");
        }
    }
    for jj in 0..j {
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" fill="{}">j = {}</text>"#,
            PAD + pw - 60.0,
            panel(3) + 16.0 + 14.0 * jj as f64,
            COLOURS[jj % COLOURS.len()],
            jj + 1
        );
    }
    let _ = writeln!(out, "</g>");

    // 5. The singular values, log10, with J marked.
    let sv: Vec<Vec<f64>> = (0..2)
        .map(|a| {
            f["singular_values"][a]
                .as_array()
                .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default()
        })
        .collect();
    let n = sv.iter().map(|v| v.len()).max().unwrap_or(1).max(1);
    let logs = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x.max(1e-300).log10()).collect() };
    let (lo, hi) = range(sv.iter().flat_map(|v| logs(v)));
    let fr = Frame {
        x0: PAD,
        y0: panel(4),
        w: pw,
        h: PANEL_H,
        xmin: 0.5,
        xmax: n as f64 + 0.5,
        ymin: lo,
        ymax: hi,
    };
    axes(
        &mut out,
        &fr,
        "index",
        "singular values of the demonstrated forcing, log10 (x blue, y red); the chosen J marked",
    );
    let _ = writeln!(out, r#"<g id="spectrum">"#);
    for (a, c) in [(0, "#1f77b4"), (1, "#d62728")] {
        let l = logs(&sv[a]);
        polyline(
            &mut out,
            &fr,
            l.iter().enumerate().map(|(i, v)| ((i + 1) as f64, *v)),
            &format!(r#"stroke="{c}" stroke-width="1.5""#),
        );
        for (i, v) in l.iter().enumerate() {
            let _ = writeln!(
                out,
                r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{c}"><title>sigma_{} {} = {}</title></circle>"#,
                fr.x((i + 1) as f64),
                fr.y(*v),
                i + 1,
                ["x", "y"][a],
                sv[a][i]
            );
        }
    }
    let xj = fr.x(j as f64 + 0.5);
    let _ = writeln!(
        out,
        r##"<line id="chosen-j" x1="{xj:.1}" y1="{:.1}" x2="{xj:.1}" y2="{:.1}" stroke="#333" stroke-dasharray="4 3"/><text x="{:.1}" y="{:.1}" font-size="12">J = {j}</text>"##,
        fr.y0,
        fr.y0 + fr.h,
        xj + 4.0,
        fr.y0 + 14.0
    );
    let _ = writeln!(out, "</g>");
    out.push_str("</svg>\n");
    out
}
