//! A plan or a drive as one self-contained HTML page (`primo plan|drive ... --html F`): the
//! ego vehicle's footprint and every obstacle animated over time on a canvas (equal aspect:
//! following the vehicle over 80 m, or the whole path), a time slider, play/pause, and the speed and acceleration plots
//! with a cursor that follows the time. No network access: the data is embedded as JSON, the
//! script is inline.
//!
//! The page keeps what it draws in `window.primo` (`t`, the sample index, the ego's pose and
//! each obstacle's outline centre), and with `#selftest` in its address it checks itself:
//! it moves the slider through the samples, reads the positions back and writes the result,
//! with any script error, into `<pre id="selftest">` (what a headless browser's `--dump-dom`
//! prints; `scripts/html/check.py` is the test).

use super::svg::{esc, outline_at};
use crate::plan::Plan;
use crate::scenario::{Obstacle, Scenario};
use serde_json::json;

/// Rounds to a millimetre (the page's data: no digits beyond what a picture shows).
fn mm(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// The page's data: samples, vehicle, obstacles at every sample time, limits.
pub fn data(sc: &Scenario, plan: &Plan) -> serde_json::Value {
    let s = &plan.samples;
    let col =
        |f: fn(&crate::plan::Sample) -> f64| -> Vec<f64> { s.iter().map(|x| mm(f(x))).collect() };
    let obstacles: Vec<serde_json::Value> = sc
        .obstacles
        .iter()
        .map(|o| {
            let kind = match o {
                Obstacle::Box { .. } => "box",
                Obstacle::Polygon { .. } => "polygon",
                Obstacle::Circle { .. } => "circle",
                Obstacle::Polyline { .. } => "polyline",
            };
            let moving = !o.trajectory().is_empty();
            // A static obstacle's outline once; a moving one's at every sample (null where it
            // does not exist).
            let at = |t: f64| -> serde_json::Value {
                match outline_at(o, t) {
                    Some(pts) => json!(pts
                        .iter()
                        .map(|(x, y)| [mm(*x), mm(*y)])
                        .collect::<Vec<_>>()),
                    None => serde_json::Value::Null,
                }
            };
            let frames: Vec<serde_json::Value> = if moving {
                s.iter().map(|x| at(x.t)).collect()
            } else {
                vec![at(0.0)]
            };
            json!({"id": o.id(), "kind": kind, "moving": moving, "frames": frames})
        })
        .collect();
    json!({
        "dt": plan.dt,
        "t": col(|x| x.t),
        "x": col(|x| x.x),
        "y": col(|x| x.y),
        "heading": s.iter().map(|x| (x.heading * 1e6).round() / 1e6).collect::<Vec<_>>(),
        "speed": col(|x| x.speed),
        "a": s.iter().map(|x| mm(x.a_lon.hypot(x.a_lat))).collect::<Vec<_>>(),
        "a_lon": col(|x| x.a_lon),
        "a_lat": col(|x| x.a_lat),
        "vehicle": {"length": sc.vehicle.length, "width": sc.vehicle.width},
        "accel_limit": plan.accel_kept.or(sc.limits.map(|l| l.accel)),
        "obstacles": obstacles,
    })
}

/// The page: `title`, the plan's verdict line `verdict`, the animation of `plan` in `sc`.
pub fn page(sc: &Scenario, plan: &Plan, title: &str, verdict: &str) -> String {
    // No `<`, `>` or `&` in the script's JSON (they only occur inside its strings, where the
    // escapes mean the same): no text of the data can end the script or open a comment.
    let data = data(sc, plan)
        .to_string()
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    // The template filled in one pass: a title holding `{{DATA}}` stays text.
    let mut out = String::with_capacity(PAGE.len() + data.len());
    let mut rest = PAGE;
    while let Some(i) = rest.find("{{") {
        out.push_str(&rest[..i]);
        let Some(j) = rest[i..].find("}}").map(|j| i + j) else {
            // No closing braces: the rest is text.
            out.push_str(&rest[i..]);
            return out;
        };
        match &rest[i + 2..j] {
            "TITLE" => out.push_str(&esc(title)),
            "VERDICT" => out.push_str(&esc(verdict)),
            "DATA" => out.push_str(&data),
            other => {
                out.push_str("{{");
                out.push_str(other);
                out.push_str("}}");
            }
        }
        rest = &rest[j + 2..];
    }
    out.push_str(rest);
    out
}

const PAGE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{{TITLE}}</title>
<style>
body { font-family: sans-serif; margin: 16px; color: #222; }
h1 { font-size: 18px; margin: 0 0 4px 0; }
p.verdict { margin: 0 0 8px 0; font-size: 13px; }
canvas { border: 1px solid #bbb; display: block; margin: 4px 0; }
#controls { display: flex; gap: 12px; align-items: center; font-size: 13px; }
#slider { width: 700px; }
pre#selftest { font-size: 11px; }
</style>
</head>
<body>
<h1>{{TITLE}}</h1>
<p class="verdict">{{VERDICT}}</p>
<canvas id="scene" width="960" height="480"></canvas>
<div id="controls">
<button id="play" type="button">play</button>
<button id="view" type="button">view</button>
<input id="slider" type="range" min="0" max="0" value="0" step="1">
<span id="time">t = 0.0 s</span>
</div>
<canvas id="speed" width="960" height="130"></canvas>
<canvas id="accel" width="960" height="130"></canvas>
<pre id="selftest"></pre>
<script id="data" type="application/json">{{DATA}}</script>
<script>
"use strict";
const errors = [];
window.addEventListener("error", e => errors.push(String(e.message)));
window.addEventListener("unhandledrejection", e => errors.push("unhandled rejection: " + String(e.reason)));
const consoleError = console.error.bind(console);
console.error = (...a) => { errors.push(a.map(String).join(" ")); consoleError(...a); };
const D = JSON.parse(document.getElementById("data").textContent);
const N = D.t.length;
const slider = document.getElementById("slider");
slider.max = String(Math.max(0, N - 1));
const scene = document.getElementById("scene");
const ctx = scene.getContext("2d");

// The view: equal aspect, either the whole path (with room for the footprint) or following
// the vehicle over a window of 80 m (the "view" button switches).
const pad = Math.max(D.vehicle.length, 10);
const wx0 = Math.min(...D.x) - pad, wx1 = Math.max(...D.x) + pad;
const wy0 = Math.min(...D.y) - pad, wy1 = Math.max(...D.y) + pad;
const kWhole = Math.min(scene.width / (wx1 - wx0), scene.height / (wy1 - wy0));
const kFollow = Math.max(kWhole, scene.width / 80);
let follow = kFollow > kWhole * 1.2;
let k = kWhole, cx = (wx0 + wx1) / 2, cy = (wy0 + wy1) / 2;
function view(i) {
  if (follow) { k = kFollow; cx = D.x[i]; cy = D.y[i]; }
  else { k = kWhole; cx = (wx0 + wx1) / 2; cy = (wy0 + wy1) / 2; }
}
const px = x => scene.width / 2 + (x - cx) * k;
const py = y => scene.height / 2 - (y - cy) * k;

function centre(pts) {
  let sx = 0, sy = 0;
  for (const p of pts) { sx += p[0]; sy += p[1]; }
  return [sx / pts.length, sy / pts.length];
}

function footprint(i) {
  const h = D.heading[i], c = Math.cos(h), s = Math.sin(h);
  const l = D.vehicle.length / 2, w = D.vehicle.width / 2;
  return [[l, w], [-l, w], [-l, -w], [l, -w]].map(([a, b]) =>
    [D.x[i] + c * a - s * b, D.y[i] + s * a + c * b]);
}

function shape(pts, closed, fill, stroke) {
  ctx.beginPath();
  pts.forEach((p, j) => j ? ctx.lineTo(px(p[0]), py(p[1])) : ctx.moveTo(px(p[0]), py(p[1])));
  if (closed) { ctx.closePath(); ctx.fillStyle = fill; ctx.fill(); }
  ctx.strokeStyle = stroke; ctx.stroke();
}

function plot(canvas, values, label, limit) {
  const g = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, m = 40;
  g.clearRect(0, 0, w, h);
  const top = Math.max(...values, limit || 0) * 1.1 || 1;
  const X = i => m + (D.t[i] - D.t[0]) / ((D.t[N - 1] - D.t[0]) || 1) * (w - 2 * m);
  const Y = v => h - 20 - v / top * (h - 40);
  g.strokeStyle = "#888"; g.strokeRect(m, 20, w - 2 * m, h - 40);
  g.fillStyle = "#222"; g.font = "12px sans-serif"; g.fillText(label, m, 14);
  g.fillText("0", m - 14, h - 20); g.fillText(top.toFixed(1), 2, 26);
  if (limit) { g.strokeStyle = "#d62728"; g.beginPath(); g.moveTo(m, Y(limit)); g.lineTo(w - m, Y(limit)); g.stroke(); }
  g.strokeStyle = "#1f77b4"; g.beginPath();
  values.forEach((v, i) => i ? g.lineTo(X(i), Y(v)) : g.moveTo(X(i), Y(v)));
  g.stroke();
  return (i) => { g.strokeStyle = "#000"; g.beginPath(); g.moveTo(X(i), 20); g.lineTo(X(i), h - 20); g.stroke(); };
}

window.primo = { t: 0, index: 0, ego: null, obstacles: {} };

function draw(i) {
  i = Math.max(0, Math.min(N - 1, i | 0));
  view(i);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, scene.width, scene.height);
  const seen = {};
  for (const o of D.obstacles) {
    const pts = o.moving ? o.frames[i] : o.frames[0];
    if (!pts) continue;
    if (o.kind === "polyline") shape(pts, false, null, "#555");
    else shape(pts, true, o.moving ? "rgba(214,39,40,0.45)" : "rgba(120,120,120,0.5)", "#333");
    seen[o.id] = centre(pts);
  }
  ctx.lineWidth = 1.5;
  shape(D.x.map((x, j) => [x, D.y[j]]), false, null, "#1f77b4");
  ctx.lineWidth = 1;
  const fp = footprint(i);
  shape(fp, true, "rgba(31,119,180,0.8)", "#08306b");
  // What was drawn: the footprint's centre, and its pixel's colour there.
  const [ex, ey] = centre(fp);
  const pixel = Array.from(ctx.getImageData(Math.round(px(ex)), Math.round(py(ey)), 1, 1).data);
  window.primo = { t: D.t[i], index: i, ego: { x: ex, y: ey, heading: D.heading[i], pixel }, obstacles: seen };
  document.getElementById("time").textContent =
    "t = " + D.t[i].toFixed(1) + " s, speed " + D.speed[i].toFixed(1) + " m/s, |a| " + D.a[i].toFixed(2) + " m/s\u00b2";
  plotSpeed(); cursorSpeed(i); plotAccel(); cursorAccel(i);
}

let cursorSpeed, cursorAccel;
function plotSpeed() { cursorSpeed = plot(document.getElementById("speed"), D.speed, "speed, m/s", null); }
function plotAccel() { cursorAccel = plot(document.getElementById("accel"), D.a, "|a|, m/s\u00b2 (limit in red)", D.accel_limit); }

slider.addEventListener("input", () => draw(Number(slider.value)));
document.getElementById("view").addEventListener("click", () => {
  follow = !follow;
  draw(Number(slider.value));
});
let timer = null;
document.getElementById("play").addEventListener("click", () => {
  const b = document.getElementById("play");
  if (timer) { clearInterval(timer); timer = null; b.textContent = "play"; return; }
  b.textContent = "pause";
  timer = setInterval(() => {
    let i = Number(slider.value) + 1;
    if (i >= N) i = 0;
    slider.value = String(i);
    draw(i);
  }, Math.max(10, D.dt * 1000));
});
draw(0);

// #selftest: move the slider, read back what is drawn, write the result into the page.
if (location.hash === "#selftest") {
  const r = scene.getBoundingClientRect();
  const out = { samples: N, frames: [], errors, scene: [r.left, r.top, r.width, r.height] };
  for (const i of [0, Math.floor((N - 1) / 2), N - 1]) {
    slider.value = String(i);
    slider.dispatchEvent(new Event("input"));
    const img = ctx.getImageData(0, 0, scene.width, scene.height).data;
    let inked = 0;
    for (let p = 0; p < img.length; p += 4) if (img[p] < 250 || img[p + 1] < 250 || img[p + 2] < 250) inked++;
    out.frames.push({ index: window.primo.index, t: window.primo.t, ego: window.primo.ego,
                      obstacles: window.primo.obstacles, inked });
  }
  document.getElementById("selftest").textContent = JSON.stringify(out);
}
</script>
</body>
</html>
"##;
