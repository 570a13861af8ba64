//! The demonstration spike rule (docs/errors.md, `demo-spike`) on the shipped NGSIM turns: raw
//! (unsmoothed) every turn shows accelerations above 6 m/s^2; after the local quadratic
//! smoothing (sigma 0.3 s) a demonstration is learned from exactly when its smoothed peak is at
//! most the bound (8 m/s^2), and every other one is rejected with a spike reason naming its
//! peak above the bound.

use primo::learn::demo::{self, Preparation, Rejection, Smoothing};
use primo::model::library::Library;
use std::path::Path;

#[test]
fn shipped_turns_follow_the_spike_rule() {
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    for id in ["turn_left", "turn_right"] {
        let ty = lib.get(id).unwrap();
        let prep = ty.learning.preparation;
        assert_eq!(prep.smoothing, Smoothing::LocalQuadratic { sigma: 0.3 });
        assert_eq!(prep.max_accel, 8.0);
        let demos = demo::read_file(&ty.demos_path(&lib.dir)).unwrap();
        let raw = Preparation {
            smoothing: Smoothing::None,
            max_accel: 6.0,
        };
        let mut spikes = 0;
        for d in &demos {
            // Raw tracking noise: above 6 m/s^2 in every turn.
            assert!(
                matches!(demo::prepare(d, ty.model.samples, &raw), Err(Rejection::Spike { accel, .. }) if accel > 6.0),
                "{id} {}: raw peak not above 6 m/s^2",
                d.id
            );
            let learned = ty.learning.segments.contains(&d.id);
            match demo::prepare(d, ty.model.samples, &prep) {
                Ok(p) => {
                    assert!(learned, "{id} {}: usable but not learned from", d.id);
                    let peak = (0..p.t.len())
                        .map(|c| p.a[0][c].hypot(p.a[1][c]))
                        .fold(0.0, f64::max);
                    assert!(peak <= 8.0, "{id} {}: {peak}", d.id);
                }
                Err(Rejection::Spike { accel, bound, .. }) => {
                    assert!(!learned && accel > bound && bound == 8.0, "{id} {}", d.id);
                    let stored = ty
                        .learning
                        .rejected
                        .iter()
                        .find(|r| r.segment == d.id)
                        .expect("a rejected demonstration is listed with its reason");
                    assert!(
                        stored.reason.starts_with("acceleration spike"),
                        "{}",
                        stored.reason
                    );
                    spikes += 1;
                }
                Err(other) => assert!(!learned, "{id} {}: {other}", d.id),
            }
        }
        assert!(spikes > 0, "{id}: the rule rejected nothing");
    }
}
