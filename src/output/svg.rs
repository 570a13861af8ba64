//! Pictures of a plan as SVG that explain themselves: a title with the scenario, the verdict
//! and the limits; the path view at equal aspect fitted to the ego's path, with the whole scene
//! as an inset, the vehicle's footprint every second and at its closest approach to the
//! nearest obstacles, moving obstacles at the same times (shaded by time, labelled with it),
//! the start and its direction, the targets, the road boundaries with their free side, the
//! human's trajectory of a replay and the unoptimised plan; panels of the lateral offset from
//! the start course, the speed, the accelerations (|a|, along and across the velocity) and the
//! jerk against time, limits drawn only where set, joins marked. Every layer is an SVG group
//! with an id of [`LAYERS`], every obstacle a group with its id as a `<title>` tooltip. Plain
//! SVG text, no dependencies.

use crate::plan::{JoinMode, Plan};
use crate::scenario::{Obstacle, Scenario, Side};
use std::fmt::Write;

const W: f64 = 960.0;
const TITLE_H: f64 = 94.0;
const PATH_H: f64 = 430.0;
const MIN_PATH_H: f64 = 200.0;
const LEGEND_H: f64 = 48.0;
const PLOT_H: f64 = 150.0;
const PAD: f64 = 56.0;
const GAP: f64 = 58.0;

/// The ids of the picture's layers, each one SVG group (`<g id="...">`), in drawing order.
pub const LAYERS: [&str; 10] = [
    "boundaries",
    "obstacles",
    "human",
    "unoptimised",
    "path",
    "footprints",
    "closest",
    "targets",
    "start",
    "inset",
];

/// How many of the nearest obstacles get the footprint at their closest approach.
const CLOSEST: usize = 3;

/// Only obstacles that come closer than this (m) get it.
const CLOSEST_WITHIN: f64 = 10.0;

/// What a picture shows beyond the plan and its scenario.
#[derive(Clone, Debug, Default)]
#[non_exhaustive]
pub struct Figure<'a> {
    /// The title's first line (the scenario's name, such as its file name).
    pub title: String,
    /// The plan before optimising, drawn dashed.
    pub unoptimised: Option<&'a Plan>,
    /// Layers of [`LAYERS`] to leave out.
    pub hide: Vec<String>,
    /// A run that ended without a plan: why (the error), and the obstacle that blocks it with
    /// the time it blocks at, where known. The plan drawn is then the unoptimised one.
    pub failed: Option<(String, Option<(String, f64)>)>,
}

impl<'a> Figure<'a> {
    /// A figure titled `title`.
    pub fn titled(title: impl Into<String>) -> Self {
        Figure {
            title: title.into(),
            ..Figure::default()
        }
    }

    /// With the unoptimised plan drawn too.
    pub fn with_unoptimised(mut self, plan: &'a Plan) -> Self {
        self.unoptimised = Some(plan);
        self
    }

    /// Without the layers `hide` (ids of [`LAYERS`]).
    pub fn without(mut self, hide: Vec<String>) -> Self {
        self.hide = hide;
        self
    }

    /// The picture of a run that ended without a plan (`why`), the obstacle `blocking` and
    /// its time where known; the plan it draws is the unoptimised one.
    pub fn failed(mut self, why: impl Into<String>, blocking: Option<(String, f64)>) -> Self {
        self.failed = Some((why.into(), blocking));
        self
    }
}

/// A data-to-pixel frame: the panel's box in pixels and the data range it shows.
pub(crate) struct Frame {
    pub(crate) x0: f64,
    pub(crate) y0: f64,
    pub(crate) w: f64,
    pub(crate) h: f64,
    pub(crate) xmin: f64,
    pub(crate) xmax: f64,
    pub(crate) ymin: f64,
    pub(crate) ymax: f64,
}

impl Frame {
    pub(crate) fn x(&self, v: f64) -> f64 {
        self.x0 + (v - self.xmin) / (self.xmax - self.xmin) * self.w
    }
    pub(crate) fn y(&self, v: f64) -> f64 {
        self.y0 + self.h - (v - self.ymin) / (self.ymax - self.ymin) * self.h
    }
    /// Pixels per metre (x; equal-aspect frames have the same in y).
    fn scale(&self) -> f64 {
        self.w / (self.xmax - self.xmin)
    }
}

/// Round tick values covering `[lo, hi]`: steps of 1, 2 or 5 times a power of ten, about
/// `n` of them.
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    // The smallest round step of at least `raw`, or a smaller one where that leaves fewer than
    // three ticks.
    let steps: Vec<f64> = [0.5, 1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).collect();
    let count = |st: f64| ((hi / st + 1e-9).floor() - (lo / st - 1e-9).ceil()) as i64 + 1;
    let k = steps
        .iter()
        .position(|st| *st >= raw * (1.0 - 1e-9))
        .unwrap_or(steps.len() - 1);
    let step = if count(steps[k]) < 3 && k > 0 {
        steps[k - 1]
    } else {
        steps[k]
    };
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    let count = (last - first) as i64;
    (0..=count.max(-1))
        .map(|k| {
            let i = first + k as f64;
            // A fraction by division (3 / 10 is 0.3; 3 * 0.1 is 0.30000000000000004).
            if step < 1.0 {
                i / (1.0 / step).round()
            } else {
                i * step
            }
        })
        .filter(|v| *v >= lo - 1e-9 * step && *v <= hi + 1e-9 * step)
        .collect()
}

/// A tick label: as few decimals as the step needs.
pub(crate) fn label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// Text for XML: the five special characters escaped, the characters XML 1.0 forbids (control
/// characters but tab, newline and carriage return; U+FFFE, U+FFFF) dropped.
pub(crate) fn esc(s: &str) -> String {
    s.chars()
        .filter(|&c| {
            !((c < ' ' && !matches!(c, '\t' | '\n' | '\r')) || c == '\u{fffe}' || c == '\u{ffff}')
        })
        .collect::<String>()
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

pub(crate) fn path_d(f: &Frame, pts: impl Iterator<Item = (f64, f64)>) -> String {
    pts.map(|(x, y)| format!("{:.2},{:.2}", f.x(x), f.y(y)))
        .collect::<Vec<_>>()
        .join(" ")
}

pub(crate) fn polyline(
    out: &mut String,
    f: &Frame,
    pts: impl Iterator<Item = (f64, f64)>,
    style: &str,
) {
    let fill = if style.contains("fill=") {
        ""
    } else {
        r#"fill="none" "#
    };
    let _ = writeln!(
        out,
        r#"<polyline {fill}{style} points="{}"/>"#,
        path_d(f, pts)
    );
}

/// A closed outline as a polygon element, with a tooltip.
pub(crate) fn polygon(out: &mut String, f: &Frame, pts: &[(f64, f64)], style: &str, tip: &str) {
    let _ = writeln!(
        out,
        r#"<polygon {style} points="{}"><title>{}</title></polygon>"#,
        path_d(f, pts.iter().copied()),
        esc(tip)
    );
}

/// The frame's box, round ticks and labels.
pub(crate) fn axes(out: &mut String, f: &Frame, xlabel: &str, ylabel: &str) {
    let _ = writeln!(
        out,
        r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#888"/>"##,
        f.x0, f.y0, f.w, f.h
    );
    let xt = ticks(f.xmin, f.xmax, 8);
    let xs = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
    for v in &xt {
        let _ = writeln!(
            out,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/><text x="{x:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"##,
            f.y0,
            f.y0 + f.h,
            f.y0 + f.h + 14.0,
            label(*v, xs),
            x = f.x(*v),
        );
    }
    let yt = ticks(f.ymin, f.ymax, 4);
    let ys = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
    for v in &yt {
        let _ = writeln!(
            out,
            r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text>"##,
            f.x0,
            f.x0 + f.w,
            f.x0 - 4.0,
            f.y(*v) + 4.0,
            label(*v, ys),
            y = f.y(*v),
        );
    }
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"#,
        f.x0 + f.w / 2.0,
        f.y0 + f.h + 30.0,
        esc(xlabel)
    );
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
        f.x0,
        f.y0 - 7.0,
        esc(ylabel)
    );
}

/// An obstacle's outline in its own frame (a moving obstacle's) or the scenario's.
fn outline(o: &Obstacle) -> Vec<(f64, f64)> {
    match o {
        Obstacle::Box { .. } => o
            .box_corners()
            .map(|c| c.iter().map(|p| (p[0], p[1])).collect())
            .unwrap_or_default(),
        Obstacle::Polygon { points, .. } | Obstacle::Polyline { points, .. } => {
            points.iter().map(|p| (p[0], p[1])).collect()
        }
        Obstacle::Circle { center, radius, .. } => (0..24)
            .map(|k| {
                let a = k as f64 / 24.0 * std::f64::consts::TAU;
                (center[0] + radius * a.cos(), center[1] + radius * a.sin())
            })
            .collect(),
    }
}

/// The outline of `o` at time `t` (scenario frame), None where it does not exist then.
pub(crate) fn outline_at(o: &Obstacle, t: f64) -> Option<Vec<(f64, f64)>> {
    let shape = outline(o);
    let traj = o.trajectory();
    if traj.is_empty() {
        return Some(shape);
    }
    let [px, py, ph] = crate::plan::collision::pose_at(traj, o.hold(), t)?;
    let (c, s) = (ph.cos(), ph.sin());
    Some(
        shape
            .iter()
            .map(|(x, y)| (px + c * x - s * y, py + s * x + c * y))
            .collect(),
    )
}

/// The ego's footprint at `(x, y, heading)`.
fn footprint(sc: &Scenario, x: f64, y: f64, h: f64) -> Vec<(f64, f64)> {
    let (hl, hw) = (sc.vehicle.length / 2.0, sc.vehicle.width / 2.0);
    let (c, s) = (h.cos(), h.sin());
    [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .iter()
        .map(|(a, b)| (x + c * a - s * b, y + s * a + c * b))
        .collect()
}

/// The distance from `p` to the segment `a`-`b` ([`crate::scenario::goal::segment_distance`]).
fn seg_dist(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    crate::scenario::goal::segment_distance([a.0, a.1], [b.0, b.1], [p.0, p.1])
}

/// Whether `p` is inside `poly` ([`crate::scenario::goal::inside_polygon`]).
fn inside(p: (f64, f64), poly: &[(f64, f64)]) -> bool {
    let pts: Vec<[f64; 2]> = poly.iter().map(|q| [q.0, q.1]).collect();
    crate::scenario::goal::inside_polygon(&pts, [p.0, p.1])
}

/// The distance between two outlines (0 where one holds a vertex of the other or two edges
/// cross); `closed`: whether `b` is a closed polygon (a polyline is not).
fn outline_distance(a: &[(f64, f64)], b: &[(f64, f64)], closed: bool) -> f64 {
    if a.iter().any(|p| closed && inside(*p, b)) || b.iter().any(|p| inside(*p, a)) {
        return 0.0;
    }
    let edges = |p: &[(f64, f64)], closed: bool| -> Vec<((f64, f64), (f64, f64))> {
        let n = p.len();
        let m = if closed { n } else { n.saturating_sub(1) };
        (0..m).map(|i| (p[i], p[(i + 1) % n])).collect()
    };
    let (ea, eb) = (edges(a, true), edges(b, closed));
    let cross = |o: (f64, f64), p: (f64, f64), q: (f64, f64)| {
        (p.0 - o.0) * (q.1 - o.1) - (p.1 - o.1) * (q.0 - o.0)
    };
    let crossing = ea.iter().any(|(p, q)| {
        eb.iter().any(|(r, s)| {
            cross(*p, *q, *r) * cross(*p, *q, *s) < 0.0
                && cross(*r, *s, *p) * cross(*r, *s, *q) < 0.0
        })
    });
    if crossing {
        return 0.0;
    }
    let d1 = a
        .iter()
        .flat_map(|p| eb.iter().map(move |(u, v)| seg_dist(*p, *u, *v)))
        .fold(f64::INFINITY, f64::min);
    let d2 = b
        .iter()
        .flat_map(|p| ea.iter().map(move |(u, v)| seg_dist(*p, *u, *v)))
        .fold(f64::INFINITY, f64::min);
    d1.min(d2)
}

/// The plan's verdict in a few words.
fn verdict(sc: &Scenario, plan: &Plan) -> String {
    let mut problems = vec![];
    if let Some(c) = &plan.compliance {
        problems.extend(c.violations.iter().map(|v| v.to_string()));
    }
    if let Some(h) = &plan.collision {
        problems.push(format!(
            "touches {} at {:.1} s by {:.3} m",
            h.obstacle, h.t, h.depth
        ));
    }
    match &plan.goal {
        Some(g) if !g.met => problems.push(g.to_string()),
        Some(_) => {}
        None => problems.extend(plan.missed_targets().iter().map(|m| m.to_string())),
    }
    if problems.is_empty() {
        let goal = if sc.goal.is_empty() {
            "final target within tolerance"
        } else {
            "goal met"
        };
        let limits = if plan.compliance.is_some() {
            "limits kept, "
        } else {
            ""
        };
        format!("complies: {limits}no contact, {goal}")
    } else {
        format!("does not comply: {}", problems.join("; "))
    }
}

/// A limit's value: as written up to three decimals (2.4558762 as 2.456).
fn num(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn limits_line(sc: &Scenario, plan: &Plan) -> String {
    let mut parts = vec![];
    if let Some(l) = sc.limits {
        parts.push(format!("accel {} m/s^2", num(l.accel)));
        if let Some(v) = l.lon {
            parts.push(format!("lon {} m/s^2", num(v)));
        }
        if let Some(v) = l.lat {
            parts.push(format!("lat {} m/s^2", num(v)));
        }
        if let Some(v) = l.jerk {
            parts.push(format!("jerk {} m/s^3", num(v)));
        }
        if l.forward {
            parts.push("forwards only".into());
        }
    }
    if let Some(b) = plan.beyond_comfort {
        parts.push(format!("planned within the vehicle's {} m/s^2", num(b)));
    }
    let how = match plan.join {
        JoinMode::Driven => "executed in a closed loop".to_string(),
        JoinMode::Braking => "braking to a stop".to_string(),
        mode => format!("{mode:?} joining"),
    };
    if parts.is_empty() {
        format!(
            "no limits; peak |a| {:.2} m/s^2 ({how})",
            plan.metrics.a_max
        )
    } else {
        format!(
            "limits: {}; peak |a| {:.2} m/s^2 ({how})",
            parts.join(", "),
            plan.metrics.a_max,
        )
    }
}

/// The SVG picture of a plan of `scenario`, titled by the scenario's source name when it has
/// one ([`picture_with`] sets the title and more).
pub fn picture(scenario: &Scenario, plan: &Plan) -> String {
    let title = scenario
        .source
        .as_ref()
        .map(|s| s.name.clone())
        .unwrap_or_else(|| "plan".into());
    picture_with(scenario, plan, &Figure::titled(title))
}

/// The SVG picture of a plan of `scenario` as `fig` says.
pub fn picture_with(scenario: &Scenario, plan: &Plan, fig: &Figure) -> String {
    let shown = |layer: &str| !fig.hide.iter().any(|h| h == layer);
    let sc = scenario;
    let samples = &plan.samples;
    let tmax = samples.last().map(|s| s.t).unwrap_or(0.0).max(1e-3);
    // The path view: equal aspect, fitted to the ego's path and targets (a margin of one and a
    // half vehicle lengths), as tall as that needs within [MIN_PATH_H, PATH_H]; the rest of
    // the scene clipped (and shown in the inset).
    let mut xs: Vec<f64> = samples.iter().map(|s| s.x).collect();
    let mut ys: Vec<f64> = samples.iter().map(|s| s.y).collect();
    xs.extend(plan.targets.iter().map(|t| t[0]));
    ys.extend(plan.targets.iter().map(|t| t[1]));
    xs.push(sc.start.x);
    ys.push(sc.start.y);
    let bounds = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    };
    let ((x0, x1), (y0, y1)) = (bounds(&xs), bounds(&ys));
    let margin = sc.vehicle.length.max(sc.vehicle.width) * 1.5;
    let pw = W - 2.0 * PAD;
    let (wx, wy) = (x1 - x0 + 2.0 * margin, y1 - y0 + 2.0 * margin);
    let ph = (wy / wx * pw).clamp(MIN_PATH_H, PATH_H);
    let span = (wx / pw).max(wy / ph).max(1e-3);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let f = Frame {
        x0: PAD,
        y0: TITLE_H + 20.0,
        w: pw,
        h: ph,
        xmin: cx - span * pw / 2.0,
        xmax: cx + span * pw / 2.0,
        ymin: cy - span * ph / 2.0,
        ymax: cy + span * ph / 2.0,
    };
    let legend_y = f.y0 + ph + 44.0;
    let panels_y = legend_y + LEGEND_H + GAP;
    let total_h = panels_y + 4.0 * (PLOT_H + GAP);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{total_h:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // Title: the scenario, the verdict, the limits.
    let verdict = match &fig.failed {
        Some((why, _)) => format!("no plan: {why} (drawn: the plan before optimising)"),
        None => verdict(sc, plan),
    };
    let ok = fig.failed.is_none() && verdict.starts_with("complies");
    // The verdict on up to two lines of about 120 characters.
    let mut lines: Vec<String> = vec![String::new()];
    for word in verdict.split(' ') {
        let last = lines.len() - 1;
        if lines[last].len() + word.len() > 120 && !lines[last].is_empty() && lines.len() < 2 {
            lines.push(String::new());
        }
        let last = lines.len() - 1;
        if !lines[last].is_empty() {
            lines[last].push(' ');
        }
        lines[last].push_str(word);
    }
    // The second line cut short, the whole verdict as the title's tooltip.
    if let Some(l) = lines.get_mut(1) {
        if l.chars().count() > 125 {
            *l = l.chars().take(122).collect::<String>() + "...";
        }
    }
    let _ = write!(
        out,
        r#"<g id="title"><title>{}</title><text x="{PAD}" y="24" font-size="17" font-weight="bold">{}</text>"#,
        esc(&verdict),
        esc(&fig.title)
    );
    for (k, l) in lines.iter().enumerate() {
        let _ = write!(
            out,
            r#"<text x="{PAD}" y="{}" font-size="13" fill="{}">{}</text>"#,
            46 + 17 * k,
            if ok { "#186018" } else { "#b00000" },
            esc(l)
        );
    }
    let _ = writeln!(
        out,
        r##"<text x="{PAD}" y="{}" font-size="12" fill="#444">{}</text></g>"##,
        50 + 17 * lines.len(),
        esc(&limits_line(sc, plan))
    );
    let _ = writeln!(
        out,
        r#"<defs><clipPath id="path-view"><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}"/></clipPath></defs>"#,
        f.x0, f.y0, f.w, f.h
    );
    axes(
        &mut out,
        &f,
        "x (m)",
        "y (m), equal aspect; the ego's footprint every second",
    );
    let _ = writeln!(out, r#"<g clip-path="url(#path-view)">"#);
    // The times the footprints and moving obstacles are drawn at: every second, and the end.
    let mut times: Vec<f64> = (0..=(tmax.floor() as usize)).map(|k| k as f64).collect();
    if tmax - times.last().copied().unwrap_or(0.0) > 0.25 {
        times.push(tmax);
    }
    let shade = |t: f64| 0.15 + 0.6 * t / tmax;
    if shown("boundaries") {
        let _ = writeln!(out, r#"<g id="boundaries">"#);
        for o in sc.obstacles.iter() {
            if let Obstacle::Polyline {
                id,
                points,
                free_side,
                ..
            } = o
            {
                let _ = writeln!(out, "<g><title>{} (road boundary)</title>", esc(id));
                polyline(
                    &mut out,
                    &f,
                    points.iter().map(|p| (p[0], p[1])),
                    r##"stroke="#555" stroke-width="2""##,
                );
                // The free side: short ticks towards it at every vertex but the last.
                let sign = match free_side {
                    Side::Left => 1.0,
                    Side::Right => -1.0,
                };
                let tick = 6.0 / f.scale();
                for w in points.windows(2) {
                    let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
                    let l = dx.hypot(dy);
                    if l <= 0.0 {
                        continue;
                    }
                    let (mx, my) = ((w[0][0] + w[1][0]) / 2.0, (w[0][1] + w[1][1]) / 2.0);
                    let (nx, ny) = (-dy / l * sign, dx / l * sign);
                    polyline(
                        &mut out,
                        &f,
                        [(mx, my), (mx + nx * tick, my + ny * tick)].into_iter(),
                        r##"stroke="#555""##,
                    );
                }
                out.push_str("</g>\n");
            }
        }
        out.push_str("</g>\n");
    }
    if shown("obstacles") {
        let _ = writeln!(out, r#"<g id="obstacles">"#);
        for o in sc.obstacles.iter() {
            if matches!(o, Obstacle::Polyline { .. }) {
                continue;
            }
            let _ = writeln!(out, "<g>");
            if o.trajectory().is_empty() {
                if let Some(shape) = outline_at(o, 0.0) {
                    polygon(
                        &mut out,
                        &f,
                        &shape,
                        r##"stroke="#a33" fill="#f3d0d0""##,
                        &format!("{} (static)", o.id()),
                    );
                }
            } else {
                for &t in &times {
                    let Some(shape) = outline_at(o, t) else {
                        continue;
                    };
                    polygon(
                        &mut out,
                        &f,
                        &shape,
                        &format!(
                            r##"stroke="#a33" stroke-opacity="{:.2}" fill="#e07070" fill-opacity="{:.2}""##,
                            shade(t) + 0.2,
                            shade(t) * 0.5
                        ),
                        &format!("{} at t = {t:.1} s", o.id()),
                    );
                    let (lx, ly) =
                        shape.iter().fold(
                            (f64::NEG_INFINITY, 0.0),
                            |a, p| if p.0 > a.0 { *p } else { a },
                        );
                    let _ = writeln!(
                        out,
                        r##"<text x="{:.1}" y="{:.1}" font-size="9" fill="#a33">{}</text>"##,
                        f.x(lx) + 2.0,
                        f.y(ly),
                        if t.fract() == 0.0 {
                            format!("{t:.0}")
                        } else {
                            format!("{t:.1}")
                        }
                    );
                }
            }
            out.push_str("</g>\n");
        }
        out.push_str("</g>\n");
    }
    if shown("human") {
        if let Some(src) = sc.source.as_ref().filter(|s| !s.reference.is_empty()) {
            let _ = writeln!(
                out,
                r#"<g id="human"><title>the human's recorded trajectory</title>"#
            );
            polyline(
                &mut out,
                &f,
                src.reference.iter().map(|r| (r[1], r[2])),
                r##"stroke="#2a2" stroke-width="2" stroke-dasharray="6 3""##,
            );
            out.push_str("</g>\n");
        }
    }
    if let (true, Some(u)) = (shown("unoptimised"), fig.unoptimised) {
        let _ = writeln!(
            out,
            r#"<g id="unoptimised"><title>the plan before optimising</title>"#
        );
        polyline(
            &mut out,
            &f,
            u.samples.iter().map(|s| (s.x, s.y)),
            r##"stroke="#888" stroke-width="1.5" stroke-dasharray="3 3""##,
        );
        out.push_str("</g>\n");
    }
    if shown("path") {
        let _ = writeln!(out, r#"<g id="path"><title>the plan's path</title>"#);
        polyline(
            &mut out,
            &f,
            samples.iter().map(|s| (s.x, s.y)),
            r##"stroke="#1f5fbf" stroke-width="2""##,
        );
        out.push_str("</g>\n");
    }
    let at = |t: f64| {
        samples
            .iter()
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
    };
    if shown("footprints") {
        let _ = writeln!(out, r#"<g id="footprints">"#);
        for &t in &times {
            if let Some(s) = at(t) {
                polygon(
                    &mut out,
                    &f,
                    &footprint(sc, s.x, s.y, s.heading),
                    &format!(
                        r##"stroke="#1f5fbf" fill="#1f5fbf" fill-opacity="{:.2}""##,
                        shade(s.t) * 0.4
                    ),
                    &format!("ego at t = {:.1} s, {:.1} m/s", s.t, s.speed),
                );
            }
        }
        out.push_str("</g>\n");
    }
    let mut closest_drawn = false;
    if shown("closest") && !samples.is_empty() {
        // The nearest obstacles: the least distance between the ego's footprint and each
        // obstacle's outline over the samples.
        let mut near: Vec<(f64, usize, usize)> = sc
            .obstacles
            .iter()
            .enumerate()
            .filter_map(|(k, o)| {
                let closed = !matches!(o, Obstacle::Polyline { .. });
                samples
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| {
                        let shape = outline_at(o, s.t)?;
                        let d =
                            outline_distance(&footprint(sc, s.x, s.y, s.heading), &shape, closed);
                        Some((d, k, i))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The nearest obstacles, and the nearest road boundary apart (the kerbs along the
        // whole path would take every place).
        let boundary = |k: usize| matches!(sc.obstacles[k], Obstacle::Polyline { .. });
        let picked: Vec<(f64, usize, usize)> = near
            .iter()
            .filter(|n| n.0 < CLOSEST_WITHIN && !boundary(n.1))
            .take(CLOSEST)
            .chain(
                near.iter()
                    .filter(|n| n.0 < CLOSEST_WITHIN && boundary(n.1))
                    .take(1),
            )
            .copied()
            .collect();
        closest_drawn = !picked.is_empty();
        let _ = writeln!(out, r#"<g id="closest">"#);
        for (rank, &(d, k, i)) in picked.iter().enumerate() {
            let s = &samples[i];
            let o = &sc.obstacles[k];
            polygon(
                &mut out,
                &f,
                &footprint(sc, s.x, s.y, s.heading),
                r##"stroke="#000" stroke-dasharray="3 2" fill="none""##,
                &format!(
                    "closest to {}: {d:.2} m at t = {:.1} s (outlines)",
                    o.id(),
                    s.t
                ),
            );
            if let Some(shape) = outline_at(o, s.t).filter(|_| !o.trajectory().is_empty()) {
                polygon(
                    &mut out,
                    &f,
                    &shape,
                    r##"stroke="#000" stroke-dasharray="3 2" fill="none""##,
                    &format!("{} at its closest approach, t = {:.1} s", o.id(), s.t),
                );
            }
            let _ = writeln!(
                out,
                r#"<text x="{:.1}" y="{:.1}" font-size="10">{:.2} m to {} at {:.1} s</text>"#,
                f.x(s.x) + 4.0,
                // One line each, should two be at the same sample.
                f.y(s.y) - 8.0 - 12.0 * rank as f64,
                d,
                esc(o.id()),
                s.t
            );
        }
        out.push_str("</g>\n");
    }
    if let Some((_, Some((id, t)))) = &fig.failed {
        // The obstacle that blocks the run, at the time it blocks, and the plan then.
        let _ = writeln!(out, r#"<g id="blocking">"#);
        if let Some(o) = sc.obstacles.iter().find(|o| o.id() == id) {
            if let Some(shape) = outline_at(o, *t) {
                let style = r##"stroke="#000" stroke-width="3" fill="#e07070" fill-opacity="0.6""##;
                let tip = format!("{id} blocks at t = {t:.1} s");
                if matches!(o, Obstacle::Polyline { .. }) {
                    let _ = writeln!(out, "<g><title>{}</title>", esc(&tip));
                    polyline(
                        &mut out,
                        &f,
                        shape.iter().copied(),
                        r##"stroke="#000" stroke-width="4""##,
                    );
                    out.push_str("</g>\n");
                } else {
                    polygon(&mut out, &f, &shape, style, &tip);
                }
                let (lx, ly) = shape.first().copied().unwrap_or((0.0, 0.0));
                let _ = writeln!(
                    out,
                    r#"<text x="{:.1}" y="{:.1}" font-size="12" font-weight="bold">{} blocks at {t:.1} s</text>"#,
                    f.x(lx) + 4.0,
                    f.y(ly) - 6.0,
                    esc(id)
                );
            }
        }
        if let Some(s) = at(*t) {
            polygon(
                &mut out,
                &f,
                &footprint(sc, s.x, s.y, s.heading),
                r##"stroke="#000" stroke-width="2" fill="none""##,
                &format!("the unoptimised plan at t = {:.1} s", s.t),
            );
        }
        out.push_str("</g>\n");
    }
    if shown("targets") {
        let _ = writeln!(out, r#"<g id="targets">"#);
        for (k, t) in plan.targets.iter().enumerate() {
            let _ = writeln!(
                out,
                r##"<circle cx="{:.2}" cy="{:.2}" r="5" fill="none" stroke="#d60" stroke-width="2"><title>target {} ({:.1}, {:.1})</title></circle><text x="{:.1}" y="{:.1}" font-size="10" fill="#d60">{}</text>"##,
                f.x(t[0]),
                f.y(t[1]),
                k + 1,
                t[0],
                t[1],
                f.x(t[0]) + 7.0,
                f.y(t[1]) + 4.0,
                k + 1
            );
        }
        out.push_str("</g>\n");
    }
    if shown("start") {
        let (sx, sy, h) = (sc.start.x, sc.start.y, sc.start.heading);
        let l = 22.0;
        let (px, py) = (f.x(sx), f.y(sy));
        let (ex, ey) = (px + l * h.cos(), py - l * h.sin());
        let _ = writeln!(
            out,
            r##"<g id="start"><title>start: ({sx:.1}, {sy:.1}), heading {h:.2} rad, {:.1} m/s</title><circle cx="{px:.1}" cy="{py:.1}" r="4" fill="#1f5fbf"/><line x1="{px:.1}" y1="{py:.1}" x2="{ex:.1}" y2="{ey:.1}" stroke="#1f5fbf" stroke-width="2"/><polygon fill="#1f5fbf" points="{ex:.1},{ey:.1} {:.1},{:.1} {:.1},{:.1}"/></g>"##,
            sc.start.speed,
            ex - 7.0 * (h.cos() + 0.5 * h.sin()),
            ey + 7.0 * (h.sin() - 0.5 * h.cos()),
            ex - 7.0 * (h.cos() - 0.5 * h.sin()),
            ey + 7.0 * (h.sin() + 0.5 * h.cos()),
        );
    }
    out.push_str("</g>\n");
    if shown("inset") {
        inset(&mut out, sc, plan, &f);
    }
    // The legend.
    let ly = legend_y;
    // The legend: the layers drawn that have something in them.
    let has_boundary = sc
        .obstacles
        .iter()
        .any(|o| matches!(o, Obstacle::Polyline { .. }));
    let has_obstacle = sc
        .obstacles
        .iter()
        .any(|o| !matches!(o, Obstacle::Polyline { .. }));
    let has_human = sc.source.as_ref().is_some_and(|s| !s.reference.is_empty());
    let entries: Vec<(&str, &str)> = [
        (
            true,
            "path",
            r##"stroke="#1f5fbf" stroke-width="2""##,
            if fig.failed.is_some() {
                "the plan before optimising"
            } else {
                "path"
            },
        ),
        (
            true,
            "footprints",
            r##"stroke="#1f5fbf" stroke-width="6" stroke-opacity="0.3""##,
            "footprint each second",
        ),
        (
            fig.unoptimised.is_some() && fig.failed.is_none(),
            "unoptimised",
            r##"stroke="#888" stroke-dasharray="3 3""##,
            "before optimising",
        ),
        (
            has_human,
            "human",
            r##"stroke="#2a2" stroke-width="2" stroke-dasharray="6 3""##,
            "human",
        ),
        (
            has_obstacle,
            "obstacles",
            r##"stroke="#e07070" stroke-width="6""##,
            "obstacle (darker: later; label: t in s)",
        ),
        (
            has_boundary,
            "boundaries",
            r##"stroke="#555" stroke-width="2""##,
            "road boundary (ticks: free side)",
        ),
        (
            closest_drawn,
            "closest",
            r##"stroke="#000" stroke-dasharray="3 2""##,
            "closest approach",
        ),
        (
            !plan.targets.is_empty(),
            "targets",
            r##"stroke="#d60" stroke-width="2""##,
            "target",
        ),
    ]
    .into_iter()
    .filter(|(present, layer, _, _)| *present && shown(layer))
    .map(|(_, _, style, name)| (style, name))
    .collect();
    let _ = writeln!(out, r#"<g id="legend">"#);
    for (k, (style, name)) in entries.iter().enumerate() {
        let (x, y) = (PAD + (k % 3) as f64 * 290.0, ly + (k / 3) as f64 * 16.0);
        let _ = writeln!(
            out,
            r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" {style}/><text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#,
            x + 22.0,
            x + 27.0,
            y + 4.0,
            esc(name)
        );
    }
    out.push_str("</g>\n");

    // Time panels.
    let mut top = panels_y;
    let panel = |top: f64, lo: f64, hi: f64| {
        let pad = ((hi - lo) * 0.08).max(1e-3);
        Frame {
            x0: PAD,
            y0: top,
            w: pw,
            h: PLOT_H,
            xmin: 0.0,
            xmax: tmax,
            ymin: lo - if lo < 0.0 { pad } else { 0.0 },
            ymax: hi + pad,
        }
    };
    let joins = |out: &mut String, fr: &Frame| {
        for &t in plan.t0.iter().skip(1) {
            polyline(
                out,
                fr,
                [(t, fr.ymin), (t, fr.ymax)].into_iter(),
                r##"stroke="#999" stroke-dasharray="2 4""##,
            );
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{:.1}" font-size="9" fill="#777">join</text>"##,
                fr.x(t) + 2.0,
                fr.y0 + 10.0
            );
        }
    };
    let hline = |out: &mut String, fr: &Frame, v: f64, style: &str| {
        polyline(out, fr, [(0.0, v), (tmax, v)].into_iter(), style);
    };
    // Lateral offset from the start course.
    let (c, s) = (sc.start.heading.cos(), sc.start.heading.sin());
    let offset: Vec<(f64, f64)> = samples
        .iter()
        .map(|q| (q.t, -(q.x - sc.start.x) * s + (q.y - sc.start.y) * c))
        .collect();
    let (olo, ohi) = bounds(&offset.iter().map(|o| o.1).collect::<Vec<_>>());
    let fr = panel(top, olo.min(-1.0), ohi.max(1.0));
    axes(
        &mut out,
        &fr,
        "t (s)",
        "lateral offset from the start course (m, left positive)",
    );
    hline(&mut out, &fr, 0.0, r##"stroke="#bbb""##);
    polyline(
        &mut out,
        &fr,
        offset.into_iter(),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    joins(&mut out, &fr);
    top += PLOT_H + GAP;
    // Speed.
    let vmax = samples.iter().map(|s| s.speed).fold(1.0, f64::max);
    let fr = panel(top, 0.0, vmax);
    axes(&mut out, &fr, "t (s)", "speed (m/s)");
    polyline(
        &mut out,
        &fr,
        samples.iter().map(|s| (s.t, s.speed)),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    joins(&mut out, &fr);
    top += PLOT_H + GAP;
    // Accelerations: the checker's second differences of the output positions (the first
    // sample with the start velocity), not the model's own.
    let v0 = sc.start.velocity();
    let judged = crate::plan::check::accelerations(&plan.points(), plan.dt, v0);
    let norm: Vec<(f64, f64)> = judged
        .t
        .iter()
        .zip(&judged.a)
        .map(|(&t, a)| (t, a[0].hypot(a[1])))
        .collect();
    let limits = sc.limits;
    let mut amax = norm.iter().map(|a| a.1).fold(0.5, f64::max);
    if let Some(l) = limits {
        amax = amax.max(l.accel);
    }
    let lon_lat_lo = judged
        .lon
        .iter()
        .chain(&judged.lat)
        .copied()
        .fold(0.0, f64::min);
    let fr = panel(top, lon_lat_lo, amax);
    axes(
        &mut out,
        &fr,
        "t (s)",
        "acceleration from second differences (m/s^2): |a| blue, along the velocity green, across it purple; limits red",
    );
    hline(&mut out, &fr, 0.0, r##"stroke="#bbb""##);
    polyline(
        &mut out,
        &fr,
        norm.into_iter(),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    polyline(
        &mut out,
        &fr,
        judged.t.iter().copied().zip(judged.lon.iter().copied()),
        r##"stroke="#2a2" stroke-width="1.5""##,
    );
    polyline(
        &mut out,
        &fr,
        judged.t.iter().copied().zip(judged.lat.iter().copied()),
        r##"stroke="#a3a" stroke-width="1.5""##,
    );
    if let Some(l) = limits {
        hline(
            &mut out,
            &fr,
            l.accel,
            r##"stroke="#d00" stroke-width="1.5""##,
        );
        for v in [l.lon, l.lat].into_iter().flatten() {
            for sign in [1.0, -1.0] {
                if sign * v >= fr.ymin {
                    hline(
                        &mut out,
                        &fr,
                        sign * v,
                        r##"stroke="#d00" stroke-dasharray="5 3""##,
                    );
                }
            }
        }
    }
    joins(&mut out, &fr);
    top += PLOT_H + GAP;
    // Jerk: the change of consecutive second-difference accelerations over the interval.
    let jerk: Vec<(f64, f64)> = judged
        .a
        .windows(2)
        .zip(&judged.t)
        .map(|(w, &t)| (t, (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / plan.dt))
        .collect();
    let mut jmax = jerk.iter().map(|j| j.1).fold(1.0, f64::max);
    if let Some(j) = limits.and_then(|l| l.jerk) {
        jmax = jmax.max(j);
    }
    let fr = panel(top, 0.0, jmax);
    axes(&mut out, &fr, "t (s)", "jerk (m/s^3); limit red");
    polyline(
        &mut out,
        &fr,
        jerk.into_iter(),
        r##"stroke="#1f5fbf" stroke-width="2""##,
    );
    if let Some(j) = limits.and_then(|l| l.jerk) {
        hline(&mut out, &fr, j, r##"stroke="#d00" stroke-width="1.5""##);
    }
    joins(&mut out, &fr);
    out.push_str("</svg>\n");
    out
}

/// The whole scene, small, in the path view's top right corner, with the path view's extent.
fn inset(out: &mut String, sc: &Scenario, plan: &Plan, view: &Frame) {
    let mut xs: Vec<f64> = plan.samples.iter().map(|s| s.x).collect();
    let mut ys: Vec<f64> = plan.samples.iter().map(|s| s.y).collect();
    for o in &sc.obstacles {
        for (x, y) in outline_at(o, 0.0).unwrap_or_default() {
            xs.push(x);
            ys.push(y);
        }
    }
    let (x0, x1) = xs
        .iter()
        .fold((view.xmin, view.xmax), |(a, b), &v| (a.min(v), b.max(v)));
    let (y0, y1) = ys
        .iter()
        .fold((view.ymin, view.ymax), |(a, b), &v| (a.min(v), b.max(v)));
    // Nothing of the scene beyond the view: no inset.
    let within = |lo: f64, hi: f64, a: f64, b: f64| lo >= a - 1e-9 && hi <= b + 1e-9;
    if within(x0, x1, view.xmin, view.xmax) && within(y0, y1, view.ymin, view.ymax) {
        return;
    }
    let ih = (0.42 * view.h).min(130.0);
    let iw = ih * 1.7;
    let span = ((x1 - x0) / iw).max((y1 - y0) / ih).max(1e-3);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    // The corner of the view the path crosses least.
    let corners = [
        (view.x0 + view.w - iw - 6.0, view.y0 + 6.0),
        (view.x0 + 6.0, view.y0 + 6.0),
        (view.x0 + view.w - iw - 6.0, view.y0 + view.h - ih - 6.0),
        (view.x0 + 6.0, view.y0 + view.h - ih - 6.0),
    ];
    let crossing = |c: &(f64, f64)| {
        plan.samples
            .iter()
            .filter(|s| {
                let (px, py) = (view.x(s.x), view.y(s.y));
                px >= c.0 && px <= c.0 + iw && py >= c.1 && py <= c.1 + ih
            })
            .count()
    };
    let corner = corners
        .iter()
        .min_by_key(|c| crossing(c))
        .copied()
        .unwrap_or(corners[0]);
    let f = Frame {
        x0: corner.0,
        y0: corner.1,
        w: iw,
        h: ih,
        xmin: cx - span * iw / 2.0,
        xmax: cx + span * iw / 2.0,
        ymin: cy - span * ih / 2.0,
        ymax: cy + span * ih / 2.0,
    };
    let _ = writeln!(
        out,
        r##"<g id="inset"><title>the whole scene at t = 0 (the box: the path view)</title><rect x="{:.1}" y="{:.1}" width="{iw}" height="{ih}" fill="white" fill-opacity="0.9" stroke="#888"/>"##,
        f.x0, f.y0
    );
    for o in &sc.obstacles {
        let Some(shape) = outline_at(o, 0.0) else {
            continue;
        };
        match o {
            Obstacle::Polyline { .. } => polyline(out, &f, shape.into_iter(), r##"stroke="#555""##),
            _ => polygon(out, &f, &shape, r##"fill="#e07070" stroke="none""##, o.id()),
        }
    }
    polyline(
        out,
        &f,
        plan.samples.iter().map(|s| (s.x, s.y)),
        r##"stroke="#1f5fbf" stroke-width="1.5""##,
    );
    polyline(
        out,
        &f,
        [
            (view.xmin, view.ymin),
            (view.xmax, view.ymin),
            (view.xmax, view.ymax),
            (view.xmin, view.ymax),
            (view.xmin, view.ymin),
        ]
        .into_iter(),
        r##"stroke="#000" stroke-dasharray="2 2""##,
    );
    out.push_str("</g>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(
            ticks(-3.8, 75.0, 8),
            vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0]
        );
        assert_eq!(ticks(0.0, 1.0, 4), vec![0.0, 0.5, 1.0]);
        assert_eq!(ticks(-34.6, 38.2, 5), vec![-20.0, 0.0, 20.0]);
        assert_eq!(ticks(0.0, 0.3, 3), vec![0.0, 0.1, 0.2, 0.3]);
        assert_eq!(label(0.30000000000000004, 0.1), "0.3");
        assert_eq!(label(-0.0, 1.0), "0");
        assert!(ticks(1.0, 1.0, 4).is_empty());
        assert_eq!(num(2.4558762438282593), "2.456");
        assert_eq!(num(3.0), "3");
        assert_eq!(num(1.5), "1.5");
    }
}
