//! The compliance suite of issue 4: a generated grid of requests (speeds within the library's
//! demonstrated speeds, durations, target offsets, limits 1-4 m/s^2, one to three primitives),
//! every returned plan checked on its output samples by the library's checker and by the
//! acceleration computed here from the positions alone; requests infeasible by construction
//! must end in the infeasible error.

use primo::model::library::Library;
use primo::plan::optimise::OptimiseError;
use primo::plan::{self, JoinMode, PlanError};
use primo::scenario::{Limits, Scenario, SequenceEntry, StartState};
use std::path::Path;

fn scenario(speed: f64, seq: &[(&str, f64, [f64; 2])], accel: f64) -> Scenario {
    let mut sc = Scenario::new(
        StartState::new([0.0, 0.0], 0.0, speed),
        seq.iter()
            .map(|(id, d, t)| SequenceEntry::new(id.to_string(), *d, *t))
            .collect(),
    );
    sc.limits = Some(Limits::accel(accel));
    sc
}

/// The grid: (description, scenario, infeasible by construction).
fn grid() -> Vec<(String, Scenario, bool)> {
    let mut out = vec![];
    // One primitive: lane keeping at highway speeds.
    for speed in [11.0, 14.0, 17.0] {
        for dur in [4.0, 6.0] {
            for lat in [0.0, 0.8] {
                for accel in [1.0, 2.5] {
                    let t = [speed * dur, lat];
                    out.push((
                        format!("keep v{speed} T{dur} y{lat} a{accel}"),
                        scenario(speed, &[("lane_keep_high", dur, t)], accel),
                        false,
                    ));
                }
            }
        }
    }
    // Two primitives: a lane change, then lane keeping.
    for speed in [12.0, 16.0] {
        for dur in [3.5, 5.0] {
            for lat in [3.0, 3.7] {
                for accel in [1.5, 3.0, 4.0] {
                    let x1 = speed * dur;
                    let seq = [
                        ("lane_change_left", dur, [x1, lat]),
                        ("lane_keep_high", 4.0, [x1 + 4.0 * speed, lat]),
                    ];
                    out.push((
                        format!("lc+keep v{speed} T{dur} y{lat} a{accel}"),
                        scenario(speed, &seq, accel),
                        false,
                    ));
                }
            }
        }
    }
    // Three primitives: keep, lane change right, keep.
    for speed in [13.0, 16.0] {
        for accel in [1.0, 2.0, 4.0] {
            let x1 = 3.0 * speed;
            let x2 = x1 + 4.5 * speed;
            let seq = [
                ("lane_keep_high", 3.0, [x1, 0.0]),
                ("lane_change_right", 4.5, [x2, -3.5]),
                ("lane_keep_high", 3.0, [x2 + 3.0 * speed, -3.5]),
            ];
            out.push((
                format!("keep+lcr+keep v{speed} a{accel}"),
                scenario(speed, &seq, accel),
                false,
            ));
        }
    }
    // Low speed: a left turn, then lane keeping.
    for speed in [6.0, 7.5] {
        for accel in [2.0, 3.0, 4.0] {
            let seq = [
                ("turn_left", 5.4, [27.3, 18.4]),
                ("lane_keep_low", 6.0, [42.2, 59.3]),
            ];
            out.push((
                format!("turn+keep v{speed} a{accel}"),
                scenario(speed, &seq, accel),
                false,
            ));
        }
    }
    // Infeasible by construction: a 90 degree turn at 7 m/s within 5.4 s needs a lateral
    // acceleration of about v * (pi/2) / T = 2 m/s^2 on average; limits far below what any
    // human-like primitive of the library can keep.
    for (speed, accel) in [(6.6, 0.05), (7.0, 0.1), (6.0, 0.15)] {
        let seq = [
            ("turn_left", 5.4, [27.3, 18.4]),
            ("lane_keep_low", 6.0, [42.2, 59.3]),
        ];
        out.push((
            format!("infeasible turn v{speed} a{accel}"),
            scenario(speed, &seq, accel),
            true,
        ));
    }
    for (speed, accel) in [(15.0, 0.05), (12.0, 0.05)] {
        let seq = [("lane_change_left", 3.0, [3.0 * speed, 3.5])];
        out.push((
            format!("infeasible lane change v{speed} a{accel}"),
            scenario(speed, &seq, accel),
            true,
        ));
    }
    out
}

/// The largest |a| from second differences of positions, written here independently of the
/// library (SPEC.md §3: the first sample with the start velocity, the last not judged).
fn a_max(p: &[[f64; 2]], h: f64, v0: [f64; 2]) -> f64 {
    let mut worst: f64 = 0.0;
    for c in 0..p.len() - 1 {
        let (ax, ay) = if c == 0 {
            (
                2.0 * (p[1][0] - p[0][0] - v0[0] * h) / (h * h),
                2.0 * (p[1][1] - p[0][1] - v0[1] * h) / (h * h),
            )
        } else {
            (
                (p[c + 1][0] - 2.0 * p[c][0] + p[c - 1][0]) / (h * h),
                (p[c + 1][1] - 2.0 * p[c][1] + p[c - 1][1]) / (h * h),
            )
        };
        worst = worst.max((ax * ax + ay * ay).sqrt());
    }
    worst
}

#[test]
fn compliance_grid() {
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    let g = grid();
    assert!(g.len() >= 50, "{} requests", g.len());
    let (mut planned, mut violating_before, mut infeasible_ok, mut not_worse, mut compliant_before) =
        (0, 0, 0, 0, 0);
    let mut failures = vec![];
    for (name, sc, infeasible) in &g {
        let limit = sc.limits.unwrap().accel;
        let v0 = [sc.start.speed, 0.0];
        match plan::plan_optimised(sc, &lib) {
            Ok((p, before)) => {
                assert!(
                    !infeasible,
                    "{name}: infeasible by construction, but a plan came back"
                );
                planned += 1;
                let c = p.compliance.as_ref().unwrap();
                assert!(
                    c.compliant,
                    "{name}: returned plan fails the checker: {:?}",
                    c.violations
                );
                let a = a_max(&p.points(), sc.dt, v0);
                assert!(
                    a <= limit * (1.0 + 1e-6),
                    "{name}: |a| {a} over the limit {limit}"
                );
                assert!(p.samples.iter().all(|s| s.x.is_finite() && s.y.is_finite()));
                if a_max(&before.points(), sc.dt, v0) > limit * (1.0 + 1e-6) {
                    violating_before += 1;
                } else {
                    compliant_before += 1;
                    // Where the unoptimised plan complied, the optimised one is no farther from
                    // its targets.
                    if p.metrics
                        .delta_d
                        .iter()
                        .zip(&before.metrics.delta_d)
                        .all(|(a, b)| *a <= b + 1e-3)
                    {
                        not_worse += 1;
                    } else {
                        failures.push(format!(
                            "{name}: dd {:?} vs unoptimised {:?}",
                            p.metrics.delta_d, before.metrics.delta_d
                        ));
                    }
                }
            }
            Err(PlanError::Optimise(OptimiseError::Infeasible { smallest, .. })) => {
                if *infeasible {
                    infeasible_ok += 1;
                    if let Some(s) = smallest {
                        assert!(s > limit, "{name}: smallest feasible limit {s} <= {limit}");
                    }
                } else {
                    failures.push(format!("{name}: infeasible"));
                }
            }
            Err(e) => {
                assert!(
                    !infeasible,
                    "{name}: expected the infeasible error, got {e}"
                );
                failures.push(format!("{name}: {e}"));
            }
        }
        // The unoptimised joining is never affected by the limits.
        let _ = plan::plan(sc, &lib, JoinMode::Proposed).unwrap();
    }
    let feasible = g.iter().filter(|x| !x.2).count();
    eprintln!(
        "grid {}: planned {planned} of {feasible} feasible ({violating_before} violated before), infeasible errors {infeasible_ok}, not worse {not_worse} of {compliant_before}; {failures:?}",
        g.len()
    );
    assert!(
        planned as f64 >= 0.8 * g.len() as f64,
        "{planned} of {} planned: {failures:?}",
        g.len()
    );
    assert!(
        violating_before >= 20,
        "{violating_before} requests violated their limit before optimising"
    );
    assert!(
        infeasible_ok >= 5,
        "{infeasible_ok} infeasible requests ended in the infeasible error"
    );
}

/// The checker's `backwards` on positions whose steps are known in closed form: 2 m/s along
/// +x for 1 s, then 1 m/s back (1.0 m/s backwards, from the step at 1.0 s); a circle of
/// radius 5 m at 3 m/s, once round (a sharp but forward turn: none); from a standstill the
/// start heading is the direction: facing -y, 1 m/s along -y, then 0.25 m/s along +y (0.25
/// m/s backwards from 0.5 s); facing +y, the first steps are backwards (1 m/s, in the first 0.5 s).
#[test]
fn backwards_steps_are_measured_against_the_direction_of_travel() {
    use primo::plan::check::backwards;
    let h = 0.1;
    let mut p = vec![[0.0, 0.0]];
    for k in 1..=20 {
        let x = if k <= 10 {
            0.2 * k as f64
        } else {
            2.0 - 0.1 * (k - 10) as f64
        };
        p.push([x, 0.0]);
    }
    let (w, t) = backwards(&p, h, [2.0, 0.0], 0.0);
    assert!(
        (w - 1.0).abs() < 1e-9 && (t - 1.0).abs() < 1e-9,
        "{w} at {t}"
    );
    let circle: Vec<[f64; 2]> = (0..=105)
        .map(|k| {
            let a = 3.0 / 5.0 * k as f64 * h;
            [5.0 * a.sin(), 5.0 - 5.0 * a.cos()]
        })
        .collect();
    assert_eq!(backwards(&circle, h, [3.0, 0.0], 0.0).0, 0.0);
    let mut q = vec![[0.0, 0.0]];
    for k in 1..=5 {
        q.push([0.0, -0.1 * k as f64]);
    }
    for k in 1..=5 {
        q.push([0.0, -0.5 + 0.025 * k as f64]);
    }
    let down = -std::f64::consts::FRAC_PI_2;
    let (w, t) = backwards(&q, h, [0.0, 0.0], down);
    assert!(
        (w - 0.25).abs() < 1e-9 && (t - 0.5).abs() < 1e-9,
        "{w} at {t}"
    );
    let (w, t) = backwards(&q, h, [0.0, 0.0], -down);
    assert!((w - 1.0).abs() < 1e-9 && t < 0.45, "{w} at {t}");
}
