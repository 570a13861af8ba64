//! Property tests (proptest) over random requests built in code: planning never panics; every
//! plan has finite samples and reports what the independent checker and the collision check
//! find from its positions alone; every optimised plan passes both; the same request twice
//! gives the same bits. Malformed requests (any field replaced by any f64, NaN and infinities
//! included) end in a typed error or a plan that passes the same checks.

#[path = "../fuzz/bodies.rs"]
mod bodies;

use primo::plan::optimise::TimeLimit;
use primo::scenario::{Limits, Obstacle, Scenario, SequenceEntry, StartState};
use proptest::prelude::*;

fn entry() -> impl Strategy<Value = (String, f64, f64, f64)> {
    let ids: Vec<String> = bodies::library().types.keys().cloned().collect();
    (
        prop::sample::select(ids),
        1.0..8.0f64,
        5.0..90.0f64,
        -8.0..8.0f64,
    )
}

/// A plausible request: shipped types, targets ahead along the heading, limits a car keeps,
/// circles near the path.
fn request() -> impl Strategy<Value = Scenario> {
    (
        (
            -1000.0..1000.0f64,
            -1000.0..1000.0f64,
            -3.2..3.2f64,
            0.0..30.0f64,
        ),
        prop::collection::vec(entry(), 1..=3),
        prop::option::of((1.0..6.0f64, prop::option::of(0.5..4.0f64))),
        prop::collection::vec((0.0..1.0f64, -6.0..6.0f64, 0.3..2.5f64), 0..3),
    )
        .prop_map(|((x, y, heading, speed), entries, limits, circles)| {
            let (c, s) = (heading.cos(), heading.sin());
            let (mut px, mut py) = (x, y);
            let mut seq = vec![];
            for (primitive, duration, ahead, side) in entries {
                px += ahead * c - side * s;
                py += ahead * s + side * c;
                seq.push(SequenceEntry::new(primitive, duration, [px, py]));
            }
            let mut sc = Scenario::new(StartState::new([x, y], heading, speed), seq);
            sc.limits = limits.map(|(accel, lat)| {
                let mut l = Limits::accel(accel);
                l.lat = lat;
                l
            });
            for (i, (along, off, radius)) in circles.into_iter().enumerate() {
                let (ex, ey) = (x + along * (px - x), y + along * (py - y));
                sc.obstacles.push(Obstacle::circle(
                    format!("c{i}"),
                    [ex - off * s, ey + off * c],
                    radius,
                ));
            }
            sc
        })
}

/// A request with one number replaced by any f64 (NaN, infinities, zero, huge, subnormal).
fn malformed() -> impl Strategy<Value = Scenario> {
    (request(), 0..12usize, any::<f64>()).prop_map(|(mut sc, field, v)| {
        match field {
            0 => sc.start.x = v,
            1 => sc.start.heading = v,
            2 => sc.start.speed = v,
            3 => sc.sequence[0].duration = v,
            4 => sc.sequence[0].target[1] = v,
            5 => sc.dt = v,
            6 => sc.vehicle.width = v,
            7 => sc.vehicle.margin = v,
            // A deadline that validation rejects or that always trips (1 ns or less, below
            // any optimisation's set-up before its first solve): never one whose effect
            // depends on the machine's load.
            8 => {
                let v = if v > 1e-9 && v <= 3600.0 { 1e-9 } else { v };
                sc.optimiser.time_limit = TimeLimit::Seconds(v)
            }
            9 => sc.optimiser.prior = v,
            10 => sc.planner.gate_delay = Some(v),
            _ => sc.limits = Some(Limits::accel(v)),
        }
        sc
    })
}

/// The outcome with the wall-clock figures of the optimiser's report zeroed (the only
/// figures that may differ between two runs), as text.
fn bits(o: &bodies::Outcome) -> String {
    let clean = |r: &Result<primo::plan::Plan, String>| {
        r.clone().map(|mut p| {
            if let Some(rep) = &mut p.optimiser {
                rep.setup_time = 0.0;
                rep.solve_time = 0.0;
            }
            p
        })
    };
    format!(
        "{:?}",
        (
            clean(&o.proposed),
            clean(&o.simple),
            o.optimised.as_ref().map(clean)
        )
    )
}

/// Runs `cases` of a strategy through `body`, which returns (plans, optimised plans); returns
/// the totals.
fn run(
    strategy: impl Strategy<Value = Scenario>,
    cases: u32,
    body: impl Fn(&Scenario) -> Result<(usize, usize), TestCaseError>,
) -> (usize, usize) {
    use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
    let (plans, optimised) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    });
    runner
        .run(&strategy, |sc| {
            let (p, o) = body(&sc)?;
            plans.fetch_add(p, Relaxed);
            optimised.fetch_add(o, Relaxed);
            Ok(())
        })
        .unwrap();
    (plans.into_inner(), optimised.into_inner())
}

fn optimised_ok(o: &bodies::Outcome) -> usize {
    o.optimised.as_ref().is_some_and(|r| r.is_ok()) as usize
}

#[test]
fn plausible_requests_plan_and_pass_the_checks_bit_identically() {
    let cases = 1500;
    let (plans, optimised) = run(request(), cases, |sc| {
        let first = bodies::plan_all(sc);
        let second = bodies::plan_all(sc);
        prop_assert_eq!(bits(&first), bits(&second));
        Ok((bodies::count_ok(&first), optimised_ok(&first)))
    });
    // The checks ran on real plans: most requests plan, and many optimised plans exist.
    eprintln!("{cases} plausible requests: {plans} plans, {optimised} optimised");
    assert!(plans > cases as usize, "{plans} plans");
    assert!(
        optimised > cases as usize / 10,
        "{optimised} optimised plans"
    );
}

#[test]
fn malformed_requests_end_in_an_error_or_a_checked_plan() {
    let cases = 3000;
    let (plans, _) = run(malformed(), cases, |sc| {
        let o = bodies::plan_all(sc);
        Ok((bodies::count_ok(&o), optimised_ok(&o)))
    });
    eprintln!("{cases} malformed requests: {plans} plans");
}

/// Ill-conditioned programs end in a plan that passes the checks or in a clear error: a target
/// 10 um from the previous one, weights of 1e-12, a limit of 1e300 m/s^2.
#[test]
fn ill_conditioned_programs_end_in_a_plan_or_a_clear_error() {
    let base = Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/parked_car.toml"),
    )
    .unwrap();
    let mut near = base.clone();
    near.sequence[1].target = [
        near.sequence[0].target[0] + 1e-5,
        near.sequence[0].target[1],
    ];
    let mut tiny = base.clone();
    tiny.optimiser.prior = 1e-12;
    tiny.optimiser.goal = 1e-12;
    tiny.optimiser.target = 1e-9;
    let mut huge = base.clone();
    huge.limits.as_mut().unwrap().accel = 1e300;
    for (what, sc) in [
        ("near-duplicate target", near),
        ("tiny weights", tiny),
        ("huge limit", huge),
    ] {
        let o = bodies::plan_all(&sc);
        match o.optimised.expect("the scenario has limits") {
            Ok(p) => assert!(p.compliance.unwrap().compliant, "{what}"),
            Err(e) => assert!(e.contains("limit") || e.contains("obstacle"), "{what}: {e}"),
        }
    }
}
