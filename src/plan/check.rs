//! The independent checker (SPEC.md §3 metrics): judges a trajectory from its output positions
//! and the start state alone, never from what the planner meant to do. Second-difference
//! accelerations (the first sample with the start velocity), their longitudinal and lateral
//! parts, the maxima overall and within 1 s of the joins, each target's distance to the
//! polyline through the samples (the paper's Table 2 figures) and each target's end distance:
//! from the sample at the end of its primitive (the final target: from the last sample).

use crate::scenario::Limits;
use serde::Serialize;

/// `sqrt(x^2 + y^2)` for the checker's magnitudes (far from overflow; cheaper than `hypot`).
#[inline]
pub fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Tolerance of time comparisons (join windows), s.
const TIME_EPS: f64 = 1e-9;

/// Accelerations of a sampled path at every judged sample (all but the last).
#[derive(Clone, Debug, PartialEq)]
pub struct Accelerations {
    /// Sample times of the judged samples, s.
    pub t: Vec<f64>,
    /// Second-difference accelerations, m/s^2.
    pub a: Vec<[f64; 2]>,
    /// Longitudinal parts, along the central-difference velocity (at the first sample the
    /// start velocity), m/s^2.
    pub lon: Vec<f64>,
    /// Lateral parts, positive to the left, m/s^2.
    pub lat: Vec<f64>,
}

/// Accelerations from positions sampled every `h` from `t = 0`, with start velocity `v0`:
/// `a_c = (p_{c+1} - 2 p_c + p_{c-1}) / h^2`, `a_0 = 2 (p_1 - p_0 - v_0 h) / h^2`.
pub fn accelerations(p: &[[f64; 2]], h: f64, v0: [f64; 2]) -> Accelerations {
    let n = p.len();
    let mut out = Accelerations {
        t: vec![],
        a: vec![],
        lon: vec![],
        lat: vec![],
    };
    if n < 2 {
        return out;
    }
    for c in 0..n - 1 {
        let (a, d) = if c == 0 {
            (
                [
                    2.0 * (p[1][0] - p[0][0] - v0[0] * h) / (h * h),
                    2.0 * (p[1][1] - p[0][1] - v0[1] * h) / (h * h),
                ],
                v0,
            )
        } else {
            (
                [
                    (p[c + 1][0] - 2.0 * p[c][0] + p[c - 1][0]) / (h * h),
                    (p[c + 1][1] - 2.0 * p[c][1] + p[c - 1][1]) / (h * h),
                ],
                [
                    (p[c + 1][0] - p[c - 1][0]) / (2.0 * h),
                    (p[c + 1][1] - p[c - 1][1]) / (2.0 * h),
                ],
            )
        };
        let speed = norm(d[0], d[1]);
        let (lon, lat) = if speed > 0.0 {
            let (ux, uy) = (d[0] / speed, d[1] / speed);
            (a[0] * ux + a[1] * uy, -a[0] * uy + a[1] * ux)
        } else {
            // Standing still: no direction of travel; all of it counts as longitudinal.
            (norm(a[0], a[1]), 0.0)
        };
        out.t.push(c as f64 * h);
        out.a.push(a);
        out.lon.push(lon);
        out.lat.push(lat);
    }
    out
}

/// The smallest distance from `q` to the polyline through `p`.
pub fn distance_to_polyline(q: [f64; 2], p: &[[f64; 2]]) -> f64 {
    let mut best = f64::INFINITY;
    if p.len() == 1 {
        return norm(q[0] - p[0][0], q[1] - p[0][1]);
    }
    for w in p.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let s = if len2 > 0.0 {
            (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (cx, cy) = (a[0] + s * dx, a[1] + s * dy);
        best = best.min(norm(q[0] - cx, q[1] - cy));
    }
    best
}

/// The paper's Table 2 figures of one trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Largest `|a|` over the judged samples, m/s^2.
    pub a_max: f64,
    /// Its time, s.
    pub a_max_t: f64,
    /// Largest `|a_lon|`, m/s^2.
    pub a_lon_max: f64,
    /// Largest `|a_lat|`, m/s^2.
    pub a_lat_max: f64,
    /// Largest `|a|` within 1 s of any join (0 when there is no join), m/s^2.
    pub a_max_join: f64,
    /// Its time, s.
    pub a_max_join_t: f64,
    /// Largest `|a|` within 1 s of each join, m/s^2.
    pub a_max_per_join: Vec<f64>,
    /// Largest `|a_lon|` near the joins, m/s^2.
    pub a_lon_max_join: f64,
    /// Largest `|a_lat|` near the joins, m/s^2.
    pub a_lat_max_join: f64,
    /// Distance of each target to the polyline through the samples, m (SPEC's Δd).
    pub delta_d: Vec<f64>,
    /// End distance of each target, m: from the sample at the end of its primitive (target
    /// `k < last`: the sample at the join time `joins[k]`, rounded to the nearest sample; the
    /// final target: the last sample, the plan's end point).
    pub end_distance: Vec<f64>,
}

/// Each target's end distance (see [`Metrics::end_distance`]): target `k` from the sample
/// nearest the time `joins[k]` (clamped to the samples), the last target (`k = joins.len()`
/// or beyond) from the last sample.
pub fn end_distances(p: &[[f64; 2]], h: f64, joins: &[f64], targets: &[[f64; 2]]) -> Vec<f64> {
    let Some(last) = p.last() else {
        return vec![f64::NAN; targets.len()];
    };
    targets
        .iter()
        .enumerate()
        .map(|(k, q)| {
            let at = if k + 1 < targets.len() {
                joins
                    .get(k)
                    .map(|&t| &p[((t / h).round().max(0.0) as usize).min(p.len() - 1)])
                    .unwrap_or(last)
            } else {
                last
            };
            norm(q[0] - at[0], q[1] - at[1])
        })
        .collect()
}

/// Computes the metrics of positions `p` sampled every `h` from 0 with start velocity `v0`;
/// `joins` are the start times of every primitive after the first (the end times of every
/// primitive but the last), `targets` the targets.
pub fn metrics(
    p: &[[f64; 2]],
    h: f64,
    v0: [f64; 2],
    joins: &[f64],
    targets: &[[f64; 2]],
) -> Metrics {
    let acc = accelerations(p, h, v0);
    let mut m = Metrics {
        a_max: 0.0,
        a_max_t: 0.0,
        a_lon_max: 0.0,
        a_lat_max: 0.0,
        a_max_join: 0.0,
        a_max_join_t: 0.0,
        a_max_per_join: vec![0.0; joins.len()],
        a_lon_max_join: 0.0,
        a_lat_max_join: 0.0,
        delta_d: targets
            .iter()
            .map(|&q| distance_to_polyline(q, p))
            .collect(),
        end_distance: end_distances(p, h, joins, targets),
    };
    for c in 0..acc.t.len() {
        let (t, a) = (acc.t[c], norm(acc.a[c][0], acc.a[c][1]));
        let (lon, lat) = (acc.lon[c].abs(), acc.lat[c].abs());
        if a > m.a_max {
            m.a_max = a;
            m.a_max_t = t;
        }
        m.a_lon_max = m.a_lon_max.max(lon);
        m.a_lat_max = m.a_lat_max.max(lat);
        let mut near = false;
        for (j, &tj) in joins.iter().enumerate() {
            if (t - tj).abs() <= 1.0 + TIME_EPS {
                near = true;
                m.a_max_per_join[j] = m.a_max_per_join[j].max(a);
            }
        }
        if near {
            if a > m.a_max_join {
                m.a_max_join = a;
                m.a_max_join_t = t;
            }
            m.a_lon_max_join = m.a_lon_max_join.max(lon);
            m.a_lat_max_join = m.a_lat_max_join.max(lat);
        }
    }
    m
}

/// Whether the checker's figures keep the limits (each within 1e-6 relative).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Compliance {
    /// Every limit kept.
    pub compliant: bool,
    /// The limits that are exceeded, with the worst value and its time.
    pub violations: Vec<Violation>,
}

/// One exceeded limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violation {
    /// `accel`, `lon`, `lat`, `jerk` or `forward` ([`Limits::forward`]: the plan moves
    /// backwards; `bound` is [`BACKWARDS_TOL`] and `worst` the fastest step backwards, m/s).
    pub limit: &'static str,
    /// The limit, in its unit.
    pub bound: f64,
    /// The worst value.
    pub worst: f64,
    /// Its time, s.
    pub t: f64,
    /// Found on the trajectory re-sampled between the output samples ([`between_samples`]),
    /// not at the output samples themselves.
    pub between_samples: bool,
}

impl std::fmt::Display for Violation {
    /// `accel limit 3 exceeded between the samples: 3.0170 at 4.19 s`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.limit == "forward" {
            return write!(
                f,
                "moves backwards (limits.forward): {:.4} m/s against the direction of travel at {:.2} s",
                self.worst, self.t
            );
        }
        write!(
            f,
            "{} limit {} exceeded{}: {:.4} at {:.2} s",
            self.limit,
            self.bound,
            if self.between_samples {
                " between the samples"
            } else {
                ""
            },
            self.worst,
            self.t
        )
    }
}

/// The speed from which a step's direction is the direction of travel ([`backwards`]), m/s:
/// slower steps carry the direction before them.
pub const MOVING: f64 = 0.5;

/// The fastest step backwards [`Limits::forward`] allows ([`backwards`]), m/s: round-off of a
/// plan standing still.
pub const BACKWARDS_TOL: f64 = 0.01;

/// The fastest step backwards of positions `p` every `h` from the start velocity `v0` and
/// heading `heading` (rad), m/s, and the time of the step's start: each step's mean velocity
/// `(p[k+1] - p[k]) / h` against the direction of travel, which is the start velocity's (the
/// start heading's when it is slower than [`MOVING`]) and then each step's at [`MOVING`] or
/// faster that turns less than a right angle from it (a sharp turn therefore stays forwards,
/// and a step backwards never becomes the direction). `(0, 0)` when no step moves against it.
pub fn backwards(p: &[[f64; 2]], h: f64, v0: [f64; 2], heading: f64) -> (f64, f64) {
    let unit = |v: [f64; 2]| {
        let l = norm(v[0], v[1]);
        (l >= MOVING).then(|| [v[0] / l, v[1] / l])
    };
    let mut u = unit(v0).unwrap_or([heading.cos(), heading.sin()]);
    let mut worst = (0.0, 0.0);
    for (k, w) in p.windows(2).enumerate() {
        let v = [(w[1][0] - w[0][0]) / h, (w[1][1] - w[0][1]) / h];
        let along = u[0] * v[0] + u[1] * v[1];
        if -along > worst.0 || along.is_nan() {
            worst = (-along, k as f64 * h);
        }
        if along > 0.0 {
            if let Some(n) = unit(v) {
                u = n;
            }
        }
    }
    worst
}

/// The interval at which a plan's trajectory is re-sampled to judge its accelerations between
/// the output samples, s.
pub const FINE_DT: f64 = 0.01;

/// The interval the trajectory between samples every `dt` is judged at: `dt` divided into
/// the fewest equal steps of at most [`FINE_DT`] (`dt` itself when it is no longer).
pub fn fine_interval(dt: f64) -> f64 {
    let steps = (dt / FINE_DT * (1.0 - 1e-9)).ceil().max(1.0);
    dt / steps
}

/// The limits judged between the output samples: the Euclidean acceleration limit alone (the
/// longitudinal and lateral parts are taken along the output samples' central-difference
/// velocity, SPEC.md §3, and with the jerk are judged on the output samples).
fn between_limits(limits: &Limits) -> Limits {
    Limits {
        lon: None,
        lat: None,
        jerk: None,
        ..*limits
    }
}

/// The peak of `|a|` of a trajectory's positions `fine` re-sampled every `h_fine` from the
/// same start (the accelerations between its output samples: the same second differences at
/// the finer interval), with its margin to `limits.accel` (the longitudinal, lateral and jerk
/// limits are judged on the output samples only).
pub fn between_samples(
    fine: &[[f64; 2]],
    h_fine: f64,
    v0: [f64; 2],
    limits: &Limits,
) -> Vec<LimitPeak> {
    limit_peaks(fine, h_fine, v0, &between_limits(limits))
}

/// The peaks between the samples ([`between_samples`]) over their limits, judged as
/// [`compliance`] judges the output samples (1e-6 relative), as violations marked
/// [`Violation::between_samples`].
pub fn between_samples_violations(peaks: &[LimitPeak]) -> Vec<Violation> {
    peaks
        .iter()
        .filter(|k| k.peak.is_nan() || k.peak > k.bound * (1.0 + 1e-6))
        .map(|k| Violation {
            limit: k.limit,
            bound: k.bound,
            worst: k.peak,
            t: k.t,
            between_samples: true,
        })
        .collect()
}

/// Judges positions sampled every `h` with start velocity `v0` (and start heading `heading`,
/// rad, read only by [`Limits::forward`]'s [`backwards`]) against `limits`, from the positions
/// alone (SPEC.md §3): second-difference accelerations, their parts along and across the
/// central-difference velocity, and jerk as the change of consecutive second-difference
/// accelerations over `h`.
pub fn compliance(
    p: &[[f64; 2]],
    h: f64,
    v0: [f64; 2],
    heading: f64,
    limits: &Limits,
) -> Compliance {
    let worst = worst(&accelerations(p, h, v0), h);
    let mut violations = vec![];
    for (k, (name, bound)) in [
        ("accel", Some(limits.accel)),
        ("lon", limits.lon),
        ("lat", limits.lat),
        ("jerk", limits.jerk),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some(b) = bound {
            let (w, t) = worst[k];
            if w.is_nan() || w > b * (1.0 + 1e-6) {
                violations.push(Violation {
                    limit: name,
                    bound: b,
                    worst: w,
                    t,
                    between_samples: false,
                });
            }
        }
    }
    if limits.forward {
        let (w, t) = backwards(p, h, v0, heading);
        if w.is_nan() || w > BACKWARDS_TOL {
            violations.push(Violation {
                limit: "forward",
                bound: BACKWARDS_TOL,
                worst: w,
                t,
                between_samples: false,
            });
        }
    }
    Compliance {
        compliant: violations.is_empty(),
        violations,
    }
}

/// The worst value and its time of `|a|`, `|a_lon|`, `|a_lat|` and the jerk (the change of
/// consecutive second-difference accelerations over `h`), in that order; a NaN is the worst.
fn worst(acc: &Accelerations, h: f64) -> [(f64, f64); 4] {
    let mut worst: [(f64, f64); 4] = [(0.0, 0.0); 4];
    for c in 0..acc.t.len() {
        let t = acc.t[c];
        let vals = [
            norm(acc.a[c][0], acc.a[c][1]),
            acc.lon[c].abs(),
            acc.lat[c].abs(),
            if c + 1 < acc.t.len() {
                norm(acc.a[c + 1][0] - acc.a[c][0], acc.a[c + 1][1] - acc.a[c][1]) / h
            } else {
                0.0
            },
        ];
        for (w, v) in worst.iter_mut().zip(vals) {
            if v > w.0 || v.is_nan() {
                *w = (v, t);
            }
        }
    }
    worst
}

/// How far a checked plan's first sample may lie from its scenario's start, m (`primo check
/// --scenario`: farther, it is not a plan of that scenario).
pub const START_TOLERANCE: f64 = 1e-3;

/// The peak of one limited quantity of a checked plan and its margin to the limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimitPeak {
    /// `accel`, `lon`, `lat` or `jerk`.
    pub limit: &'static str,
    /// The limit.
    pub bound: f64,
    /// The largest value over the plan (the same figure [`compliance`] judges).
    pub peak: f64,
    /// Its time, s.
    pub t: f64,
    /// `bound - peak` (negative: exceeded).
    pub margin: f64,
    /// The unit of all three.
    pub unit: &'static str,
}

/// The peaks of `|a|`, `|a_lon|`, `|a_lat|` and the jerk of positions `p` (every `h`, start
/// velocity `v0`) for each limit given, with their margins.
pub fn limit_peaks(p: &[[f64; 2]], h: f64, v0: [f64; 2], limits: &Limits) -> Vec<LimitPeak> {
    let worst = worst(&accelerations(p, h, v0), h);
    [
        ("accel", Some(limits.accel), "m/s^2"),
        ("lon", limits.lon, "m/s^2"),
        ("lat", limits.lat, "m/s^2"),
        ("jerk", limits.jerk, "m/s^3"),
    ]
    .into_iter()
    .zip(worst)
    .filter_map(|((limit, bound, unit), (peak, t))| {
        bound.map(|bound| LimitPeak {
            limit,
            bound,
            peak,
            t,
            margin: bound - peak,
            unit,
        })
    })
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(accel: f64) -> Limits {
        Limits::accel(accel)
    }

    #[test]
    fn the_fine_interval_divides_the_output_interval() {
        for (dt, h) in [
            (0.1, 0.01),
            (0.04, 0.01),
            (0.025, 0.025 / 3.0),
            (0.01, 0.01),
            (0.005, 0.005),
        ] {
            assert!(
                (fine_interval(dt) - h).abs() < 1e-15,
                "{dt}: {}",
                fine_interval(dt)
            );
        }
    }

    /// The second difference of samples every m h is the mean of those every h around it with
    /// the weights (m - |j|) / m^2 (at the first sample, with the start velocity: 1 / m for the
    /// first and 2 (m - i) / m^2 for the i-th), derived by summing the finer differences: so a
    /// bound on every finer one bounds it (what the optimiser's cones between the samples rely
    /// on).
    #[test]
    fn an_output_samples_acceleration_is_a_weighted_mean_of_the_finer_ones() {
        // Positions of a smooth, non-polynomial path every 0.01 s, from a start velocity.
        let (h, m) = (0.01, 10usize);
        let p = |t: f64| [3.0 * t + (2.0 * t).sin(), 0.5 * t * t * t - (3.0 * t).cos()];
        let v0 = [3.0 + 2.0, 0.0];
        let fine: Vec<[f64; 2]> = (0..=200).map(|i| p(i as f64 * h)).collect();
        let coarse: Vec<[f64; 2]> = fine.iter().step_by(m).copied().collect();
        let af = accelerations(&fine, h, v0).a;
        let ac = accelerations(&coarse, h * m as f64, v0).a;
        let mf = m as f64;
        for (c, a) in ac.iter().enumerate() {
            // The first sample: a_f0 / m + sum (2 (m - i) / m^2) a_fi; elsewhere the weights
            // (m - |j|) / m^2 around the sample (both sum to one).
            let mut mean = [0.0; 2];
            let mut weights = 0.0;
            let mut add = |w: f64, x: [f64; 2]| {
                mean[0] += w * x[0];
                mean[1] += w * x[1];
                weights += w;
            };
            if c == 0 {
                add(1.0 / mf, af[0]);
                for (i, &x) in af.iter().enumerate().take(m).skip(1) {
                    add(2.0 * (mf - i as f64) / (mf * mf), x);
                }
            } else {
                for j in -(m as i64 - 1)..=(m as i64 - 1) {
                    let w = (mf - j.abs() as f64) / (mf * mf);
                    add(w, af[((c * m) as i64 + j) as usize]);
                }
            }
            assert!((weights - 1.0).abs() < 1e-12, "{weights}");
            assert!(
                (mean[0] - a[0]).abs() < 1e-6 && (mean[1] - a[1]).abs() < 1e-6,
                "sample {c}: {mean:?} vs {a:?}"
            );
            let around = if c == 0 {
                0..m
            } else {
                c * m - (m - 1)..c * m + m
            };
            let top = around.map(|i| norm(af[i][0], af[i][1])).fold(0.0, f64::max);
            assert!(norm(a[0], a[1]) <= top + 1e-9);
        }
    }

    /// On a circle of radius R at speed v, |a| = v^2 / R; second differences of positions
    /// every h give 2 (1 - cos(w h)) R / h^2 with w = v / R, the start sample (with the start
    /// velocity) 2 |(R sin(w h) - v h, R (1 - cos(w h)))| / h^2; the peak is the larger.
    #[test]
    fn the_peaks_between_samples_on_a_circle_are_its_closed_form() {
        let (r, v) = (50.0, 20.0);
        let w = v / r;
        let circle = |h: f64, n: usize| -> Vec<[f64; 2]> {
            (0..n)
                .map(|i| {
                    let t = i as f64 * h;
                    [r * (w * t).sin(), r * (1.0 - (w * t).cos())]
                })
                .collect()
        };
        for h in [0.1, 0.01] {
            let p = circle(h, (5.0 / h) as usize);
            let inner = 2.0 * (1.0 - (w * h).cos()) * r / (h * h);
            let first =
                2.0 * (r * (w * h).sin() - v * h).hypot(r * (1.0 - (w * h).cos())) / (h * h);
            let mut l = limits(4.0);
            l.jerk = Some(1.0);
            let peaks = between_samples(&p, h, [v, 0.0], &l);
            assert_eq!(peaks.len(), 1, "the jerk is not judged between samples");
            let k = &peaks[0];
            assert_eq!(k.limit, "accel");
            assert!((k.peak - inner.max(first)).abs() < 1e-6, "h {h}: {k:?}");
            assert!((k.margin - (4.0 - k.peak)).abs() < 1e-12);
        }
    }
}
