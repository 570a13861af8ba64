//! Pictures of a plan as SVG: the path with its targets and obstacles, and speed and
//! acceleration over time with the limits drawn. Plain SVG text, no dependencies.

use crate::plan::Plan;
use crate::scenario::{Obstacle, Scenario};
use std::fmt::Write;

const W: f64 = 900.0;
const PATH_H: f64 = 420.0;
const PLOT_H: f64 = 200.0;
const PAD: f64 = 50.0;

struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xmin: f64,
    xmax: f64,
    ymin: f64,
    ymax: f64,
}

impl Frame {
    fn x(&self, v: f64) -> f64 {
        self.x0 + (v - self.xmin) / (self.xmax - self.xmin) * self.w
    }
    fn y(&self, v: f64) -> f64 {
        self.y0 + self.h - (v - self.ymin) / (self.ymax - self.ymin) * self.h
    }
}

fn polyline(out: &mut String, f: &Frame, pts: impl Iterator<Item = (f64, f64)>, style: &str) {
    let d: Vec<String> = pts
        .map(|(x, y)| format!("{:.2},{:.2}", f.x(x), f.y(y)))
        .collect();
    let fill = if style.contains("fill=") {
        ""
    } else {
        r#"fill="none" "#
    };
    let _ = writeln!(out, r#"<polyline {fill}{style} points="{}"/>"#, d.join(" "));
}

fn axes(out: &mut String, f: &Frame, xlabel: &str, ylabel: &str) {
    let _ = writeln!(
        out,
        r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#888"/>"##,
        f.x0, f.y0, f.w, f.h
    );
    for k in 0..=4 {
        let fx = f.xmin + (f.xmax - f.xmin) * k as f64 / 4.0;
        let fy = f.ymin + (f.ymax - f.ymin) * k as f64 / 4.0;
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{fx:.1}</text>"#,
            f.x(fx),
            f.y0 + f.h + 14.0
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{fy:.1}</text>"#,
            f.x0 - 4.0,
            f.y(fy) + 4.0
        );
    }
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{xlabel}</text>"#,
        f.x0 + f.w / 2.0,
        f.y0 + f.h + 30.0
    );
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" font-size="12">{ylabel}</text>"#,
        f.x0,
        f.y0 - 6.0
    );
}

/// An obstacle's outline in the scenario frame, as given (a moving obstacle in its own frame).
fn outline(o: &Obstacle) -> Vec<(f64, f64)> {
    match o {
        Obstacle::Box { .. } => {
            let c = o.box_corners().expect("a box has corners");
            c.iter().chain(&c[..1]).map(|p| (p[0], p[1])).collect()
        }
        Obstacle::Polygon { points, .. } => {
            let mut v: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[1])).collect();
            v.push(v[0]);
            v
        }
        Obstacle::Circle { center, radius, .. } => (0..=24)
            .map(|k| {
                let a = k as f64 / 24.0 * std::f64::consts::TAU;
                (center[0] + radius * a.cos(), center[1] + radius * a.sin())
            })
            .collect(),
        Obstacle::Polyline { points, .. } => points.iter().map(|p| (p[0], p[1])).collect(),
    }
}

/// An obstacle's outlines in the scenario frame: once for a static one, at up to 8 poses of
/// its trajectory (first and last included) for a moving one.
fn placed(o: &Obstacle) -> Vec<Vec<(f64, f64)>> {
    let shape = outline(o);
    let traj = o.trajectory();
    if traj.is_empty() {
        return vec![shape];
    }
    let n = traj.len();
    let picks: Vec<usize> = if n <= 8 {
        (0..n).collect()
    } else {
        (0..8).map(|k| k * (n - 1) / 7).collect()
    };
    picks
        .into_iter()
        .map(|i| {
            let [_, px, py, ph] = traj[i];
            let (c, s) = (ph.cos(), ph.sin());
            shape
                .iter()
                .map(|(x, y)| (px + c * x - s * y, py + s * x + c * y))
                .collect()
        })
        .collect()
}

/// The SVG picture of a plan of `scenario`.
pub fn picture(scenario: &Scenario, plan: &Plan) -> String {
    let mut out = String::new();
    let total_h = PATH_H + 2.0 * (PLOT_H + PAD) + 2.0 * PAD;
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{total_h}" font-family="sans-serif">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // Path panel with equal scales.
    let mut xs: Vec<f64> = plan.samples.iter().map(|s| s.x).collect();
    let mut ys: Vec<f64> = plan.samples.iter().map(|s| s.y).collect();
    xs.extend(plan.targets.iter().map(|t| t[0]));
    ys.extend(plan.targets.iter().map(|t| t[1]));
    for o in &scenario.obstacles {
        for (x, y) in placed(o).into_iter().flatten() {
            xs.push(x);
            ys.push(y);
        }
    }
    let (mut xmin, mut xmax) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (mut ymin, mut ymax) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (pw, ph) = (W - 2.0 * PAD, PATH_H - PAD);
    let span = ((xmax - xmin) / pw).max((ymax - ymin) / ph).max(1e-3) * 1.05;
    let (cx, cy) = ((xmin + xmax) / 2.0, (ymin + ymax) / 2.0);
    xmin = cx - span * pw / 2.0;
    xmax = cx + span * pw / 2.0;
    ymin = cy - span * ph / 2.0;
    ymax = cy + span * ph / 2.0;
    let f = Frame {
        x0: PAD,
        y0: PAD,
        w: pw,
        h: ph,
        xmin,
        xmax,
        ymin,
        ymax,
    };
    axes(
        &mut out,
        &f,
        "x (m)",
        &format!("y (m): path ({:?} joining), targets", plan.join),
    );
    for o in &scenario.obstacles {
        let moving = !o.trajectory().is_empty();
        let style = match (o, moving) {
            (Obstacle::Polyline { .. }, _) => r##"stroke="#555" stroke-width="2""##,
            (_, false) => r##"stroke="#a33" fill="#f3d0d0""##,
            // A moving obstacle: ghosted at its poses.
            (_, true) => {
                r##"stroke="#a33" stroke-opacity="0.5" fill="#f3d0d0" fill-opacity="0.25""##
            }
        };
        for shape in placed(o) {
            polyline(&mut out, &f, shape.into_iter(), style);
        }
    }
    polyline(
        &mut out,
        &f,
        plan.samples.iter().map(|s| (s.x, s.y)),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    for t in &plan.targets {
        let _ = writeln!(
            out,
            r##"<circle cx="{:.2}" cy="{:.2}" r="5" fill="none" stroke="#d60" stroke-width="2"/>"##,
            f.x(t[0]),
            f.y(t[1])
        );
    }
    // Speed and acceleration over time.
    let tmax = plan.samples.last().map(|s| s.t).unwrap_or(1.0).max(1e-3);
    let vmax = plan
        .samples
        .iter()
        .map(|s| s.speed)
        .fold(0.0, f64::max)
        .max(1.0)
        * 1.1;
    let f2 = Frame {
        x0: PAD,
        y0: PATH_H + PAD,
        w: pw,
        h: PLOT_H,
        xmin: 0.0,
        xmax: tmax,
        ymin: 0.0,
        ymax: vmax,
    };
    axes(&mut out, &f2, "t (s)", "speed (m/s)");
    polyline(
        &mut out,
        &f2,
        plan.samples.iter().map(|s| (s.t, s.speed)),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    // The accelerations the limits apply to: the checker's second differences of the output
    // positions (the first sample with the start velocity), not the model's own.
    let v0 = scenario.start.velocity();
    let judged = crate::plan::check::accelerations(&plan.points(), plan.dt, v0);
    let acc: Vec<(f64, f64)> = judged
        .t
        .iter()
        .zip(&judged.a)
        .map(|(&t, a)| (t, a[0].hypot(a[1])))
        .collect();
    let limit = scenario.limits.map(|l| l.accel);
    let amax = acc
        .iter()
        .map(|a| a.1)
        .fold(limit.unwrap_or(0.0), f64::max)
        .max(0.5)
        * 1.1;
    let f3 = Frame {
        x0: PAD,
        y0: PATH_H + PLOT_H + 2.0 * PAD,
        w: pw,
        h: PLOT_H,
        xmin: 0.0,
        xmax: tmax,
        ymin: 0.0,
        ymax: amax,
    };
    axes(
        &mut out,
        &f3,
        "t (s)",
        "|a| from second differences (m/s^2), lon and lat dashed; limit in red",
    );
    polyline(
        &mut out,
        &f3,
        acc.into_iter(),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    polyline(
        &mut out,
        &f3,
        judged.t.iter().zip(&judged.lon).map(|(&t, v)| (t, v.abs())),
        r##"stroke="#3a3" stroke-dasharray="4 3""##,
    );
    polyline(
        &mut out,
        &f3,
        judged.t.iter().zip(&judged.lat).map(|(&t, v)| (t, v.abs())),
        r##"stroke="#a3a" stroke-dasharray="4 3""##,
    );
    if let Some(l) = limit {
        polyline(
            &mut out,
            &f3,
            [(0.0, l), (tmax, l)].into_iter(),
            r##"stroke="#d00" stroke-width="1.5""##,
        );
    }
    for &t in &plan.t0[1..] {
        for fr in [&f2, &f3] {
            polyline(
                &mut out,
                fr,
                [(t, fr.ymin), (t, fr.ymax)].into_iter(),
                r##"stroke="#999" stroke-dasharray="2 4""##,
            );
        }
    }
    out.push_str("</svg>\n");
    out
}
