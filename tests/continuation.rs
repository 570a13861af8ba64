//! A running sequence continued from one of its samples ([`Basis::continued`]): the same joined
//! system from the executed state on. Checked against the sequence itself (the state it had
//! there continues it unchanged) and against a second integration that never uses the
//! continuation: classical Runge-Kutta from the executed state on the sequence's input (with
//! the eliminated knot at the continuation's value).

mod common;
use common::Rng;
use primo::model::dynamics::Integrator;
use primo::model::library::Library;
use primo::plan::join::{self, Basis, Continuation, Entry, JoinSettings, Joined, Start};
use std::path::Path;

const H: f64 = 0.1;

fn fixed() -> JoinSettings {
    JoinSettings {
        fixed_angles: true,
        max_iterations: 1,
        ..Default::default()
    }
}

/// The state `(p, v, a)` of a joined output at sample `i`.
fn state(j: &Joined, i: usize) -> [[f64; 2]; 3] {
    [
        [j.p[0][i], j.p[1][i]],
        [j.v[0][i], j.v[1][i]],
        [j.a[0][i], j.a[1][i]],
    ]
}

/// The three sequences of the tests, with random `s`, goals moved and random angles.
fn sequences(lib: &Library, rng: &mut Rng) -> Vec<(Start, Vec<Entry<'static>>, Vec<f64>)> {
    let lib: &'static Library = Box::leak(Box::new(lib.clone()));
    let seqs = common::SEQUENCES;
    seqs.iter()
        .map(|seq| {
            let start = Start {
                pos: [5.0, -2.0],
                vel: [14.0, 0.5],
                heading: 0.03,
            };
            let entries: Vec<Entry> = seq
                .iter()
                .map(|(id, d, g)| {
                    let ty = lib.get(id).unwrap();
                    Entry {
                        ty,
                        duration: *d,
                        goal: [g[0] + start.pos[0] + rng.sym(3.0), g[1] + start.pos[1]],
                        s_x: ty.shape.s_mean_x.iter().map(|v| v + rng.sym(0.3)).collect(),
                        s_y: ty.shape.s_mean_y.iter().map(|v| v + rng.sym(0.3)).collect(),
                    }
                })
                .collect();
            let deltas = (0..entries.len())
                .map(|k| if k == 0 { start.heading } else { rng.sym(0.4) })
                .collect();
            (start, entries, deltas)
        })
        .collect()
}

fn library() -> Library {
    Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library")).unwrap()
}

/// The largest position and velocity differences of `a` from sample `from` on and `b`.
fn apart(a: &Joined, from: usize, b: &Joined) -> (f64, f64) {
    let (mut dp, mut dv) = (0.0f64, 0.0f64);
    for i in 0..b.t.len() {
        for axis in 0..2 {
            dp = dp.max((a.p[axis][from + i] - b.p[axis][i]).abs());
            dv = dv.max((a.v[axis][from + i] - b.v[axis][i]).abs());
        }
    }
    (dp, dv)
}

/// The continuation of `entries` at sample `at` with the executed `state`, joined with the
/// continued entries as they are.
fn continue_at(
    basis: &Basis,
    start: &Start,
    entries: &[Entry],
    deltas: &[f64],
    at: usize,
    st: [[f64; 2]; 3],
) -> (Basis, usize, usize, Joined) {
    let targets: Vec<[f64; 2]> = entries.iter().map(|e| e.goal).collect();
    let cont = basis
        .continued(&Continuation {
            origin: start.pos,
            entries,
            targets: &targets,
            deltas,
            at,
            state: st,
        })
        .unwrap();
    let (first, knot) = cont.continued_from().unwrap();
    let here = Start {
        pos: st[0],
        vel: st[1],
        heading: 0.0,
    };
    let out = cont
        .join(&here, &entries[first..], &deltas[first..], &fixed())
        .unwrap();
    (cont, first, knot, out)
}

/// With the state the sequence itself has there, the continuation is the sequence from there
/// on, and the eliminated knot keeps its value.
#[test]
fn continuing_from_the_sequences_own_state_reproduces_it() {
    let lib = library();
    let integ = Integrator::default();
    let mut rng = Rng(0x2545f4914f6cdd1d);
    for (start, entries, deltas) in sequences(&lib, &mut rng) {
        let basis = Basis::new(&entries, H, &fixed(), &integ).unwrap();
        let whole = basis.join(&start, &entries, &deltas, &fixed()).unwrap();
        let n = whole.t.len();
        // At the sequence's start there is nothing to continue: that is a plan of its own.
        let targets: Vec<[f64; 2]> = entries.iter().map(|e| e.goal).collect();
        let at_start = basis.continued(&Continuation {
            origin: start.pos,
            entries: &entries,
            targets: &targets,
            deltas: &deltas,
            at: 0,
            state: state(&whole, 0),
        });
        assert!(at_start.is_err());
        for at in [1, 7, 23, 40, 41, 50, 64, n - 2] {
            let (cont, first, knot, out) =
                continue_at(&basis, &start, &entries, &deltas, at, state(&whole, at));
            assert_eq!(out.t.len(), n - at);
            let (dp, dv) = apart(&whole, at, &out);
            assert!(dp < 1e-9 && dv < 1e-9, "at {at}: {dp:e} m, {dv:e} m/s");
            // The first entry is the one running at the sample, its angle held.
            assert!(whole.t0[first] <= whole.t[at] + 1e-9);
            assert!(first + 1 == entries.len() || whole.t0[first + 1] > whole.t[at] + 1e-9);
            assert!((out.deltas[0] - deltas[first]).abs() < 1e-15);
            // The eliminated knot is one of the running segment's (not the origin) and keeps
            // its value.
            assert!(knot == first || knot == first + 1);
            assert!(knot > 0);
            let here = Start {
                pos: state(&whole, at)[0],
                vel: state(&whole, at)[1],
                heading: 0.0,
            };
            let tie = cont.tie(&here, &deltas[first..]).unwrap();
            let theta = join::theta_of(&entries[first..]);
            let value = if knot == 0 {
                start.pos
            } else {
                entries[knot - 1].goal
            };
            let g = tie.at(&theta);
            assert!(
                (g[0] - value[0]).abs() < 1e-8 && (g[1] - value[1]).abs() < 1e-8,
                "at {at}: knot {knot} {g:?} vs {value:?}"
            );
        }
    }
}

/// From another state (position, velocity and acceleration moved), the continuation starts
/// there exactly, for any `s` and free goals; it is the whole sequence from the start state
/// that passes through that position and velocity, with the eliminated knot at its value; and
/// its affine map is its joined output.
#[test]
fn a_continuation_from_a_moved_state_is_the_sequence_through_that_state() {
    let lib = library();
    let integ = Integrator::default();
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let mut checked = 0;
    for (start, entries, deltas) in sequences(&lib, &mut rng) {
        let basis = Basis::new(&entries, H, &fixed(), &integ).unwrap();
        let whole = basis.join(&start, &entries, &deltas, &fixed()).unwrap();
        let n = whole.t.len();
        for at in [3, 31, 33, 35, 41, 47, 52, 66, 80, n - 2] {
            if at + 1 >= n {
                continue;
            }
            let mut st = state(&whole, at);
            for (part, spread) in st.iter_mut().zip([0.5, 0.8, 1.5]) {
                for v in part.iter_mut() {
                    *v += rng.sym(spread);
                }
            }
            // Some other s and free goals: the continuation starts at the state all the same.
            let (_, first, _, _) = continue_at(&basis, &start, &entries, &deltas, at, st);
            let mut moved = entries.clone();
            for e in &mut moved[first..] {
                for v in e.s_x.iter_mut().chain(e.s_y.iter_mut()) {
                    *v += rng.sym(0.3);
                }
                e.goal[0] += rng.sym(2.0);
                e.goal[1] += rng.sym(1.0);
            }
            let (cont, first, knot, out) = continue_at(&basis, &start, &moved, &deltas, at, st);
            for (k, (got, want)) in state(&out, 0).iter().zip(&st).enumerate() {
                let tol = if k == 2 { 1e-8 } else { 1e-9 };
                assert!(
                    (got[0] - want[0]).abs() < tol && (got[1] - want[1]).abs() < tol,
                    "at {at}: state part {k} {got:?} vs {want:?}"
                );
            }
            let here = Start {
                pos: st[0],
                vel: st[1],
                heading: 0.0,
            };
            // The affine map at these angles is the output.
            let map = cont.affine(&here, &deltas[first..]);
            let theta = join::theta_of(&moved[first..]);
            for (i, q) in map.positions(&theta).iter().enumerate() {
                assert!((q[0] - out.p[0][i]).abs() < 1e-9 && (q[1] - out.p[1][i]).abs() < 1e-9);
            }
            let g = map.tie.as_ref().unwrap().at(&theta);
            // The input after the sample, u = a + alpha beta p + alpha v, depends on the knots
            // and s alone (not on the state): the whole sequence with the eliminated knot at
            // its value, joined every millisecond.
            let mut tied = moved.clone();
            let mut origin = start.pos;
            match knot {
                0 => origin = g,
                k => tied[k - 1].goal = g,
            }
            let fine_h = 1e-3;
            let s0 = Start {
                pos: origin,
                ..start
            };
            let fine = join::join(&s0, &tied, &deltas, fine_h, &fixed(), &integ).unwrap();
            let (al, ab) = (
                entries[0].ty.model.alpha,
                entries[0].ty.model.alpha * entries[0].ty.model.beta,
            );
            let u = |i: usize, axis: usize| {
                fine.a[axis][i] + ab * fine.p[axis][i] + al * fine.v[axis][i]
            };
            // Classical Runge-Kutta on x'' = u - alpha beta x - alpha x' from the moved state,
            // steps of 2 ms (the input at their ends and middles is on the millisecond grid).
            let per = (H / fine_h).round() as usize;
            let mut i = at * per;
            let (mut dp, mut dv) = (0.0f64, 0.0f64);
            for (axis, (&x0, &v0)) in st[0].iter().zip(&st[1]).enumerate() {
                let (mut x, mut v) = (x0, v0);
                let f = |x: f64, v: f64, i: usize| (v, u(i, axis) - ab * x - al * v);
                i = at * per;
                loop {
                    if (i - at * per).is_multiple_of(per) {
                        let o = (i - at * per) / per;
                        dp = dp.max((x - out.p[axis][o]).abs());
                        dv = dv.max((v - out.v[axis][o]).abs());
                    }
                    if i + 2 >= fine.t.len() {
                        break;
                    }
                    let h = 2.0 * fine_h;
                    let k1 = f(x, v, i);
                    let k2 = f(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1, i + 1);
                    let k3 = f(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1, i + 1);
                    let k4 = f(x + h * k3.0, v + h * k3.1, i + 2);
                    x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
                    v += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
                    i += 2;
                }
            }
            assert_eq!(i + 1, fine.t.len());
            assert!(dp < 1e-7 && dv < 1e-7, "at {at}: {dp:e} m, {dv:e} m/s");
            checked += 1;
        }
    }
    assert!(
        checked >= 25,
        "{checked} continuations checked by the second construction"
    );
}
