//! The affine map of SPEC.md §4: for random decision vectors, `p0 + M theta` equals the joined
//! sequence regenerated with that theta (same angles) to 1e-9 m.

mod common;
use common::Rng;
use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::plan::join::{self, Entry, JoinSettings, KernelWidth, Start};
use std::path::Path;

#[test]
fn affine_map_equals_regeneration() {
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap();
    let integ = Integrator::default();
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let sequences = common::SEQUENCES;
    for (n, seq) in sequences.iter().enumerate() {
        let start = Start {
            pos: [5.0, -2.0],
            vel: [14.0, 0.5],
            heading: 0.03,
        };
        for width in [KernelWidth::Squared, KernelWidth::Paper] {
            let settings = JoinSettings {
                width,
                ..Default::default()
            };
            let entries: Vec<Entry> = seq
                .iter()
                .map(|(id, d, g)| {
                    let ty = lib.get(id).unwrap();
                    Entry {
                        ty,
                        duration: *d,
                        goal: [g[0] + start.pos[0], g[1] + start.pos[1]],
                        s_x: ty.shape.s_mean_x.clone(),
                        s_y: ty.shape.s_mean_y.clone(),
                    }
                })
                .collect();
            let deltas: Vec<f64> = (0..entries.len())
                .map(|k| if k == 0 { start.heading } else { rng.sym(0.3) })
                .collect();
            let map = join::affine(&start, &entries, &deltas, 0.1, &settings, &integ).unwrap();
            for trial in 0..4 {
                // A random theta: s near the demonstrations' spread, goals moved by metres.
                let moved: Vec<Entry> = entries
                    .iter()
                    .map(|e| Entry {
                        s_x: e.s_x.iter().map(|v| v + rng.sym(0.3)).collect(),
                        s_y: e.s_y.iter().map(|v| v + rng.sym(0.3)).collect(),
                        goal: [e.goal[0] + rng.sym(5.0), e.goal[1] + rng.sym(2.0)],
                        ..e.clone()
                    })
                    .collect();
                let theta = join::theta_of(&moved);
                assert_eq!(theta.len(), map.n);
                let fixed = JoinSettings {
                    fixed_angles: true,
                    max_iterations: 1,
                    ..settings
                };
                let joined = join::join(&start, &moved, &deltas, 0.1, &fixed, &integ).unwrap();
                let p = map.positions(&theta);
                let mut worst: f64 = 0.0;
                for (i, q) in p.iter().enumerate() {
                    worst = worst
                        .max((q[0] - joined.p[0][i]).abs())
                        .max((q[1] - joined.p[1][i]).abs());
                }
                assert!(
                    worst < 1e-9,
                    "sequence {n} {width:?} trial {trial}: {worst:e} m"
                );
                assert_eq!(joined.deltas, deltas);
            }
            // The map at the finer interval (0.01 s, the samples between the output samples)
            // passes through the output samples' map: every tenth row is theirs, so the
            // output samples' second differences are weighted means of the finer ones (to the
            // integrator's accuracy on two grids: 1e-8 m is 1e-6 m/s^2 over 0.1 s).
            let fine = join::affine(&start, &entries, &deltas, 0.01, &settings, &integ).unwrap();
            assert_eq!(fine.n, map.n);
            assert_eq!(fine.t.len(), (map.t.len() - 1) * 10 + 1);
            let mut worst: f64 = 0.0;
            for i in 0..map.t.len() {
                let (a, b) = (i * map.n, 10 * i * map.n);
                for col in 0..map.n {
                    worst = worst
                        .max((map.mx[a + col] - fine.mx[b + col]).abs())
                        .max((map.my[a + col] - fine.my[b + col]).abs());
                }
                worst = worst
                    .max((map.p0[i][0] - fine.p0[10 * i][0]).abs())
                    .max((map.p0[i][1] - fine.p0[10 * i][1]).abs());
            }
            assert!(worst < 1e-8, "sequence {n} {width:?}: {worst:e}");
            // The finer basis's positions at fixed angles are the direct joining's.
            let fixed = JoinSettings {
                fixed_angles: true,
                max_iterations: 1,
                ..settings
            };
            let basis = join::Basis::new(&entries, 0.01, &settings, &integ).unwrap();
            let direct = join::join(&start, &entries, &deltas, 0.01, &fixed, &integ).unwrap();
            let by_basis = basis.positions(&start, &deltas, &join::theta_of(&entries));
            assert_eq!(by_basis.len(), direct.t.len());
            let worst = by_basis
                .iter()
                .zip(direct.points())
                .map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs()))
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-9,
                "sequence {n} {width:?}: positions {worst:e} m"
            );
        }
    }
}
