//! The outer loop (SPEC.md §4): each outer iteration linearises at the current angles, screens
//! the samples near a limit into the working set, solves the program and adds every
//! constraint its solution breaks until none is, regenerates the output exactly with the new
//! `theta`, re-reads the angles, checks the output (limits, obstacles) and either returns it or
//! goes round again. An infeasible program is explained: which limit, and its smallest
//! feasible value.

use super::program::{
    dot, forward_rows, lon_lat_rows, objective, plane_row, priors, second_difference, Extra,
    ExtraCone, Key, Objective, Priors, Program,
};
use super::solve::{
    accel_norms, binding_of_duals, direct_solve, infeasible_status, solve, solve_with_duals,
    status_ok, Hint,
};
use super::{Active, OptimiseError, OptimiseSettings, Optimised, Problem, Report, Warm};
use crate::plan::check::{norm, Compliance, Violation, MOVING};
use crate::plan::collision::Hit;
use crate::plan::join::{self, Affine, Entry, Joined};
use crate::scenario::settings::{Solver, TimeLimit};
use clarabel::solver::SolverStatus;
use std::fmt;
use std::time::Instant;

/// A sample whose acceleration (or longitudinal, lateral part or jerk) is above this fraction
/// of its bound at the current iterate starts in the program: the solve moves the plan little,
/// so samples well below rarely bind, and each one screened in saves a re-solve; each one that
/// does not bind costs clarabel rows (its work grows with them: 0.7 screened in 2-4 times the
/// rows that bind on limit-saturated plans; 0.9 cut request 187's instructions by a fifth).
const SCREEN_FRACTION: f64 = 0.9;

/// A solution breaks an acceleration cone when it exceeds the bound by more than this
/// (relative): round-off of a binding cone must not add it again.
const CONE_TOL: f64 = 1e-9;

/// A solution crosses a trust-box bound when it is beyond it by more than this (absolute, in
/// `theta`'s units): round-off of a binding bound must not add it again.
const BOX_TOL: f64 = 1e-9;

/// The forward wedge's half-angle at a standstill ([`crate::scenario::Limits::forward`]), rad:
/// the velocity and step of a sample that stands at the iterate (slower than [`MOVING`]) point
/// within this of the direction of travel carried over the standstill, so that a plan slowing
/// to a stop neither backs up nor turns on the spot (a point-mass reader such as CommonRoad's
/// takes the vehicle's orientation from the velocity's direction).
const STANDING_WEDGE: f64 = 0.3;

/// The forward wedge's half-angle at a sample that moves at the iterate ([`MOVING`] or
/// faster), rad, about its own direction: a trust region on the direction, which a small
/// velocity turns far for a small change of `theta` (a sharper turn comes over the outer
/// iterations). Measured on the CommonRoad benchmark: 0.3 lost a tight turn at 1 m/s to its
/// goal direction (USA_Lanker-1_4), a half-plane (no step backwards only) lost a stop to a
/// sideways drift (DEU_Ffb-2_2_S-1).
const MOVING_WEDGE: f64 = 0.6;

/// Output samples slower than this (m/s) at the iterate get the forward rows; faster ones only
/// where a solution breaks them.
const FORWARD_SCREEN: f64 = 2.0;

/// Each collision half-plane asks for this much beyond the contact, m, so that the next iterate
/// clears the obstacle instead of grazing it.
const CLEARANCE: f64 = 0.05;

/// Margin-scaled limits of one program.
#[derive(Clone, Copy)]
struct Bounds {
    accel: f64,
    lon: Option<f64>,
    lat: Option<f64>,
    jerk: Option<f64>,
}

/// The limit a smallest-limit program leaves free (minimises).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Free {
    Accel,
    Lon,
    Lat,
    Jerk,
}

impl Free {
    /// Its name in [`OptimiseError::Infeasible`].
    fn name(self) -> &'static str {
        match self {
            Free::Accel => "accel",
            Free::Lon => "lon",
            Free::Lat => "lat",
            Free::Jerk => "jerk",
        }
    }
}

/// What was still wrong after the last outer iteration that returned no plan (the `problem`
/// of [`OptimiseError::Budget`]).
enum Unsettled {
    /// No outer iteration has ended yet.
    Nothing,
    /// The exact output touches an obstacle (the first contact).
    Touches(Hit),
    /// The output passes but the angles still move by this much, rad.
    AnglesMove(f64),
    /// A slow sample of a forward plan still turns from the direction of travel (its time).
    Turns(f64),
    /// The output breaks a limit (the first violation).
    Exceeds(Violation),
}

impl fmt::Display for Unsettled {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Unsettled::Nothing => Ok(()),
            Unsettled::Touches(h) => write!(
                f,
                "still touches obstacle {:?} at {:.1} s by {:.3} m",
                h.obstacle, h.t, h.depth
            ),
            Unsettled::AnglesMove(moved) => write!(f, "the angles still move by {moved:.2e} rad"),
            Unsettled::Turns(t) => write!(
                f,
                "a slow sample still turns from the direction of travel at {t:.1} s (limits.forward)"
            ),
            Unsettled::Exceeds(v) => v.fmt(f),
        }
    }
}

/// Adds the items of `new` that `list` does not hold yet, in order; whether any was added.
fn add_new(list: &mut Vec<usize>, new: impl IntoIterator<Item = usize>) -> bool {
    let mut added = false;
    for c in new {
        if !list.contains(&c) {
            list.push(c);
            added = true;
        }
    }
    added
}

/// Of the samples whose `values` are `over`, the largest of each run of consecutive ones:
/// neighbouring samples between the output samples move together, so one cone per run is
/// added at a time (its neighbours follow if the next solution still breaks them).
fn run_peaks(values: &[f64], over: impl Fn(f64) -> bool) -> Vec<usize> {
    let mut out = vec![];
    let mut best: Option<usize> = None;
    for (c, &v) in values.iter().enumerate() {
        if over(v) {
            if best.is_none_or(|b| v > values[b]) {
                best = Some(c);
            }
        } else if let Some(b) = best.take() {
            out.push(b);
        }
    }
    out.extend(best);
    out
}

impl Active {
    /// The constraints of a continuation of the same sequence `samples` output samples later
    /// (`per` samples between each two: the finer ones' shift is `samples * per`) whose
    /// decision vector starts `columns` columns later (the entries that ended dropped out):
    /// every sample and column moved back by those, the ones before the new start (and a
    /// sample's at the new start, whose second difference is the start's own) left out.
    pub fn shifted(&self, samples: usize, per: usize, columns: usize) -> Active {
        let back = |v: &[usize], by: usize| -> Vec<usize> {
            v.iter().filter(|&&c| c > by).map(|&c| c - by).collect()
        };
        Active {
            cones: back(&self.cones, samples),
            lon_lat: back(&self.lon_lat, samples),
            jerk: back(&self.jerk, samples),
            boxed: self
                .boxed
                .iter()
                .filter(|&&c| c >= columns)
                .map(|&c| c - columns)
                .collect(),
            planes: self
                .planes
                .iter()
                .filter(|p| p.0 > samples)
                .map(|&(c, away, reach)| (c - samples, away, reach))
                .collect(),
            fine_cones: back(&self.fine_cones, samples * per),
            forward: back(&self.forward, samples),
        }
    }

    /// Keeps only the constraints that fit a sequence of `samples` output samples, `fine`
    /// samples between them (None: not judged there) and `n_cols` columns of `theta` (a
    /// re-plan's constraints of another sequence are dropped).
    fn fit(&mut self, samples: usize, fine: Option<usize>, n_cols: usize) {
        let judged = samples.saturating_sub(1);
        self.cones.retain(|&c| c < judged);
        self.lon_lat.retain(|&c| c < judged);
        self.jerk.retain(|&c| c + 1 < judged);
        self.boxed.retain(|&c| c < n_cols);
        self.planes.retain(|p| p.0 < samples);
        let fine_judged = fine.unwrap_or(0).saturating_sub(1);
        self.fine_cones.retain(|&c| c < fine_judged);
        self.forward.retain(|&c| c > 0 && c < samples);
    }
}

/// The samples between the output samples ([`super::Problem::fine`]) at one linearisation:
/// their rows of the affine map are made only for the samples that get a cone, and their
/// accelerations at an iterate from the finer basis's positions (no map of every sample).
struct FineLin<'b> {
    basis: &'b join::Basis,
    start: join::Start,
    /// The linearisation's angles.
    deltas: Vec<f64>,
}

impl FineLin<'_> {
    /// Its sample step, s.
    fn dt(&self) -> f64 {
        self.basis.dt()
    }

    /// Its samples whose acceleration is judged (all but the last).
    fn judged(&self) -> usize {
        self.basis.samples().saturating_sub(1)
    }

    /// The acceleration cone of its sample `c`: the second difference of the map's rows (at
    /// the first sample, with the start velocity).
    fn cone(&self, c: usize) -> ExtraCone {
        let row = |i: usize| self.basis.position_row(&self.start, &self.deltas, i);
        let rows: Vec<_> = if c == 0 {
            vec![row(0), row(1)]
        } else {
            vec![row(c - 1), row(c), row(c + 1)]
        };
        let (a0, gx, gy) = second_difference(&rows, self.start.vel, self.dt());
        ExtraCone {
            key: Key::Fine(c),
            a0,
            gx,
            gy,
        }
    }

    /// `|a|` at every judged sample for the iterate `theta`.
    fn norms(&self, theta: &[f64]) -> Vec<f64> {
        let pts = self.basis.positions(&self.start, &self.deltas, theta);
        crate::plan::check::accelerations(&pts, self.dt(), self.start.vel)
            .a
            .iter()
            .map(|a| norm(a[0], a[1]))
            .collect()
    }
}

/// One linearisation: the affine map at the current angles, the objective, the current
/// iterate and the headings of the longitudinal and lateral limits along it.
struct Linearisation<'b> {
    map: Affine,
    obj: Objective,
    /// The current iterate.
    theta: Vec<f64>,
    /// Unit headings per judged sample.
    heads: Vec<[f64; 2]>,
    /// The direction of travel at every output sample and the half-angle of its forward wedge
    /// (with [`crate::scenario::Limits::forward`]; else empty).
    travel: Vec<([f64; 2], f64)>,
    /// The samples between the output samples, when the limits hold there too.
    fine: Option<FineLin<'b>>,
}

/// Headings for the longitudinal and lateral limits at the iterate `theta` (SPEC.md §3: the
/// central-difference velocity, the start velocity `v0` at the first sample).
fn headings(map: &Affine, theta: &[f64], v0: [f64; 2]) -> Vec<[f64; 2]> {
    let pts0 = map.positions(theta);
    (0..map.t.len() - 1)
        .map(|c| {
            let d = if c == 0 {
                v0
            } else {
                [
                    pts0[c + 1][0] - pts0[c - 1][0],
                    pts0[c + 1][1] - pts0[c - 1][1],
                ]
            };
            let l = norm(d[0], d[1]);
            if l > 0.0 {
                [d[0] / l, d[1] / l]
            } else {
                [1.0, 0.0]
            }
        })
        .collect()
}

/// The direction of travel at every output sample of the velocities `vel` (unit vectors) and
/// the half-angle of its forward wedge: the start velocity's (at a standstill the start
/// heading's), then each sample's velocity at [`MOVING`] or faster that points less than a
/// right angle from the direction before, within [`MOVING_WEDGE`]; slower or reversing samples
/// carry the direction before them, within [`STANDING_WEDGE`]. The first sample is the start's.
fn travel(vel: &[[f64; 2]], v0: [f64; 2], heading: f64) -> Vec<([f64; 2], f64)> {
    let unit = |v: [f64; 2]| {
        let l = norm(v[0], v[1]);
        (l >= MOVING).then(|| [v[0] / l, v[1] / l])
    };
    let mut u = unit(v0).unwrap_or([heading.cos(), heading.sin()]);
    let mut out = Vec::with_capacity(vel.len());
    for (c, v) in vel.iter().enumerate() {
        let own = (c > 0 && u[0] * v[0] + u[1] * v[1] > 0.0)
            .then(|| unit(*v))
            .flatten();
        if let Some(d) = own {
            u = d;
        }
        out.push((
            u,
            if own.is_some() {
                MOVING_WEDGE
            } else {
                STANDING_WEDGE
            },
        ));
    }
    out
}

/// A forward plan's output is settled when every sample that does not stand
/// ([`join::STANDING`]) and does not move along the direction of travel of the output itself
/// ([`travel`]: at [`MOVING`] or faster, less than a right angle from it) points within
/// [`STANDING_WEDGE`] of that direction, up to this fraction of its speed (the rows hold about
/// the directions of the iterate they were linearised at). An output that is not settled is
/// returned only where the outer loop would return it before its angles settle (its last
/// iteration, a screening plan).
const FORWARD_SETTLED: f64 = 1e-2;

/// The output sample whose velocity the goal's rows hold within a direction interval
/// ([`super::EndGoal::directed`]), if any: the forward wedge leaves it to them.
fn directed_sample(p: &Problem) -> Option<usize> {
    p.goal.filter(|g| g.directed).map(|g| g.sample)
}

/// The time of the first sample of the output velocities `vel` (every `dt`) that is not settled
/// ([`FORWARD_SETTLED`]: a slow sample outside the standstill wedge about the output's own
/// direction of travel, or any sample that points a right angle or more from it), if any;
/// the sample `exempt` (the goal's directed one) is not judged.
fn forward_unsettled(
    vel: &[[f64; 2]],
    v0: [f64; 2],
    heading: f64,
    dt: f64,
    exempt: Option<usize>,
) -> Option<f64> {
    travel(vel, v0, heading)
        .iter()
        .zip(vel)
        .enumerate()
        .skip(1)
        .filter(|(c, _)| Some(*c) != exempt)
        .find(|(_, (&(u, wedge), v))| {
            let speed = norm(v[0], v[1]);
            speed > join::STANDING && forward_excess(u, **v, wedge) > FORWARD_SETTLED * speed
        })
        .map(|(c, _)| c as f64 * dt)
}

/// How far the velocity `v` lies outside the forward wedge of half-angle `half_angle` about
/// `u` (<= 0: inside), m/s: the larger of its two sides' shortfalls ([`forward_rows`]).
fn forward_excess(u: [f64; 2], v: [f64; 2], half_angle: f64) -> f64 {
    let along = u[0] * v[0] + u[1] * v[1];
    let k = half_angle.tan();
    let across = -u[1] * v[0] + u[0] * v[1];
    (across.abs() - k * along) / (1.0 + k * k).sqrt()
}

/// The goal region's rows ([`super::EndGoal`]) at the affine map `map`: `n . p_c <= d` as
/// `(n . M_c) theta <= d - n . p0_c`, the velocity rows likewise on the velocity map, and the
/// lower bound along the direction of the velocity at the iterate `theta`.
fn goal_rows(map: &Affine, g: &super::EndGoal, theta: &[f64]) -> Vec<(Vec<f64>, f64)> {
    let (n, c) = (map.n, g.sample.min(map.t.len() - 1));
    let row = |m: [&[f64]; 2], p0: [f64; 2], nrm: [f64; 2], d: f64| -> (Vec<f64>, f64) {
        let r: Vec<f64> = (0..n)
            .map(|col| nrm[0] * m[0][c * n + col] + nrm[1] * m[1][c * n + col])
            .collect();
        (r, d - nrm[0] * p0[0] - nrm[1] * p0[1])
    };
    let (pos, vel) = ([&map.mx[..], &map.my[..]], [&map.mvx[..], &map.mvy[..]]);
    let mut out: Vec<(Vec<f64>, f64)> = g
        .position
        .iter()
        .map(|&(nrm, d)| row(pos, map.p0[c], nrm, d))
        .collect();
    out.extend(
        g.velocity
            .iter()
            .map(|&(nrm, d)| row(vel, map.v0[c], nrm, d)),
    );
    if let Some(vmin) = g.along_min {
        let v = [
            map.v0[c][0] + dot(&map.mvx[c * n..(c + 1) * n], theta),
            map.v0[c][1] + dot(&map.mvy[c * n..(c + 1) * n], theta),
        ];
        let l = norm(v[0], v[1]);
        if l > 0.0 {
            out.push(row(vel, map.v0[c], [-v[0] / l, -v[1] / l], -vmin));
        }
    }
    out
}

/// The entries with the `s` and goals of `theta`.
fn entries_of<'a>(entries: &[Entry<'a>], map: &Affine, theta: &[f64]) -> Vec<Entry<'a>> {
    entries
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let j = e.ty.j();
            let o = map.offsets[k];
            Entry {
                s_x: theta[o..o + j].to_vec(),
                s_y: theta[o + j..o + 2 * j].to_vec(),
                goal: [theta[o + 2 * j], theta[o + 2 * j + 1]],
                ..e.clone()
            }
        })
        .collect()
}

/// The exact output of one outer iteration and its verdict.
struct Regenerated {
    out: Joined,
    /// The largest angle change, rad.
    moved: f64,
    check: Compliance,
    /// Whether the output touches an obstacle.
    colliding: bool,
    /// The output between its samples: the interval, the acceleration's peak, the positions.
    between: Option<crate::plan::BetweenSamples>,
    /// With [`crate::scenario::Limits::forward`], the time of the first sample that is not
    /// settled ([`forward_unsettled`]).
    turning: Option<f64>,
}

/// The outer loop's state.
struct Outer<'o, 'p, 'a> {
    p: &'o Problem<'p, 'a>,
    /// The limits, margin-scaled.
    bounds: Bounds,
    prior: Priors,
    /// The constraints of the program: acceleration cones, longitudinal/lateral rows, jerk
    /// cones and trust-box bounds are added when broken (or, at each linearisation, near
    /// binding); collision half-planes (sample `c` must move along `away` to at least `reach`,
    /// `away . p_c >= reach`) from the contacts of earlier iterates.
    working: Active,
    /// The last contact found.
    last_hit: Option<Hit>,
    /// Where the last solve ended, to start the next one's active set.
    hint: Option<Hint>,
    /// The current linearisation's angles.
    deltas: Vec<f64>,
    /// The current iterate.
    current: Vec<Entry<'a>>,
    report: Report,
    unsettled: Unsettled,
    /// Only for the wall-clock deadline (off by default) and the report's timings.
    started: Instant,
}

/// The outer loop of [`super::optimise_with`].
pub(super) fn run<'a>(
    p: &Problem<'_, 'a>,
    from: &Warm<'_, 'a>,
) -> Result<Optimised, OptimiseError> {
    let st = p.settings;
    let mut outer = Outer::new(p, from);
    let mut fixed_point = Anderson::default();
    // The angles read off the last output, when the linearisation is an extrapolation of them.
    let mut read: Option<Vec<f64>> = None;
    for k in 0..st.max_outer {
        outer.report.outer_iterations = k + 1;
        let at = outer.deltas.clone();
        let planes = outer.working.planes.len();
        let lin = outer.linearise();
        outer.screen(&lin);
        let theta = match outer.solve_working_set(&lin) {
            Ok(theta) => theta,
            // Infeasible at extrapolated angles says nothing of the request: go on from the
            // angles the last output has, where every earlier program was feasible.
            Err(OptimiseError::Infeasible { .. } | OptimiseError::Collision { .. })
                if read.is_some() =>
            {
                outer.deltas = read.take().unwrap_or(at);
                fixed_point.clear();
                continue;
            }
            Err(e) => return Err(e),
        };
        outer.report.cones = outer.working.cones.len() + outer.working.fine_cones.len();
        let step = outer.regenerate(&lin, &theta)?;
        // The next linearisation: the angles read off this output, extrapolated from the
        // last few (the map from linearised to read angles changes when a half-plane is
        // added, so its history restarts then).
        if outer.working.planes.len() != planes {
            fixed_point.clear();
        }
        let next = fixed_point.next(&at, &outer.deltas);
        // Converged; or, at the cap, a plan the checker passes (the output is the exact
        // joining of its theta whatever the angles did, so only optimality is at stake).
        if step.check.compliant
            && !step.colliding
            && (step.turning.is_none() || k + 1 == st.max_outer || from.first_compliant)
            && (step.moved <= st.angle_tol || k + 1 == st.max_outer || from.first_compliant)
        {
            return Ok(outer.finish(step));
        }
        outer.unsettled = outer.what_is_left(step);
        read = (next != outer.deltas).then(|| outer.deltas.clone());
        outer.deltas = next;
    }
    Err(outer.exhausted())
}

/// The most earlier outer iterations [`Anderson`] extrapolates from.
const ANDERSON_MEMORY: usize = 2;

/// The largest extrapolation [`Anderson`] takes, relative to the last residual.
const ANDERSON_MAX_STEP: f64 = 20.0;

/// Anderson acceleration of the fixed point of the angles: an outer iteration linearises at
/// the angles `x` and reads the angles `g(x)` off its exact output, and the angles settle where
/// `g(x) = x`. Plain iteration (`x <- g(x)`) converges linearly, at a rate near one half to
/// two thirds on long sequences; Anderson's method takes the combination of the last few
/// `g` whose residuals `g - x` cancel best, which converges in a few iterations where `g` is
/// smooth. It falls back to the plain step when the residual grows or the extrapolation is
/// out of scale. Only the linearisation point changes: every output is still the exact joining
/// of its `theta`, and convergence is still judged by the residual `|g(x) - x|`.
#[derive(Default)]
struct Anderson {
    /// The last linearisation angles and the angles read off their outputs, oldest first.
    history: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Anderson {
    /// Forgets the history (the map `g` changed).
    fn clear(&mut self) {
        self.history.clear();
    }

    /// The next linearisation angles after the iteration at `x` read `g`.
    fn next(&mut self, x: &[f64], g: &[f64]) -> Vec<f64> {
        let residual = |(x, g): &(Vec<f64>, Vec<f64>)| -> Vec<f64> {
            g.iter().zip(x).map(|(a, b)| a - b).collect()
        };
        let size = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if let Some(last) = self.history.last() {
            if last.0.len() != x.len()
                || size(&residual(last)) <= size(&residual(&(x.to_vec(), g.to_vec())))
            {
                self.history.clear();
            }
        }
        self.history.push((x.to_vec(), g.to_vec()));
        if self.history.len() > ANDERSON_MEMORY + 1 {
            self.history.remove(0);
        }
        let m = self.history.len() - 1;
        if m == 0 {
            return g.to_vec();
        }
        let f: Vec<Vec<f64>> = self.history.iter().map(residual).collect();
        let d = x.len();
        // Columns: differences of residuals and of read angles between successive iterations.
        let df: Vec<Vec<f64>> = (0..m)
            .map(|j| (0..d).map(|i| f[j + 1][i] - f[j][i]).collect())
            .collect();
        let dg: Vec<Vec<f64>> = (0..m)
            .map(|j| {
                (0..d)
                    .map(|i| self.history[j + 1].1[i] - self.history[j].1[i])
                    .collect()
            })
            .collect();
        // gamma minimises |f_last - dF gamma| (normal equations, a touch of ridge).
        let fl = &f[m];
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let mut a = nalgebra::DMatrix::<f64>::from_fn(m, m, |r, c| dot(&df[r], &df[c]));
        let trace: f64 = (0..m).map(|r| a[(r, r)]).sum();
        for r in 0..m {
            a[(r, r)] += 1e-12 * trace + 1e-300;
        }
        let rhs = nalgebra::DVector::<f64>::from_fn(m, |r, _| dot(&df[r], fl));
        let Some(gamma) = a.cholesky().map(|c| c.solve(&rhs)) else {
            return g.to_vec();
        };
        let out: Vec<f64> = (0..d)
            .map(|i| g[i] - (0..m).map(|j| gamma[j] * dg[j][i]).sum::<f64>())
            .collect();
        let step: Vec<f64> = out.iter().zip(g).map(|(a, b)| a - b).collect();
        if out.iter().all(|v| v.is_finite()) && size(&step) <= ANDERSON_MAX_STEP * size(fl) {
            out
        } else {
            g.to_vec()
        }
    }
}

impl<'o, 'p, 'a> Outer<'o, 'p, 'a> {
    /// The state before the first outer iteration: `from`'s iterate, angles and (where they
    /// fit this sequence) constraints.
    fn new(p: &'o Problem<'p, 'a>, from: &Warm<'_, 'a>) -> Self {
        let st = p.settings;
        let bounds = Bounds {
            accel: p.limits.accel * st.margin,
            lon: p.limits.lon.map(|v| v * st.margin),
            lat: p.limits.lat.map(|v| v * st.margin),
            jerk: p.limits.jerk.map(|v| v * st.margin),
        };
        let mut working = from.active.cloned().unwrap_or_default();
        working.fit(
            p.basis.samples(),
            p.fine.map(|b| b.samples()),
            join::theta_of(from.entries).len(),
        );
        Outer {
            p,
            bounds,
            prior: priors(p.entries, st.cov_eps),
            working,
            last_hit: None,
            hint: None,
            deltas: from.deltas.to_vec(),
            current: from.entries.to_vec(),
            report: Report {
                outer_iterations: 0,
                solves: 0,
                cones: 0,
                setup_time: 0.0,
                solve_time: 0.0,
                converged: false,
                angle_change: f64::NAN,
                collision_planes: 0,
                direct_solves: 0,
            },
            unsettled: Unsettled::Nothing,
            started: Instant::now(),
        }
    }

    /// The affine map and objective at the current angles, the current iterate and its
    /// headings.
    fn linearise(&mut self) -> Linearisation<'p> {
        let p = self.p;
        let t_setup = Instant::now();
        let map = p.basis.affine(p.start, &self.deltas);
        let obj = objective(
            &map,
            p.entries,
            &self.prior,
            p.targets,
            p.start.vel,
            p.dt,
            p.settings,
        );
        let theta = join::theta_of(&self.current);
        let heads = headings(&map, &theta, p.start.vel);
        let travel = if p.limits.forward {
            travel(&map.velocities(&theta), p.start.vel, p.start.heading)
        } else {
            vec![]
        };
        let fine = p.fine.map(|basis| FineLin {
            basis,
            start: *p.start,
            deltas: self.deltas.clone(),
        });
        self.report.setup_time += t_setup.elapsed().as_secs_f64();
        Linearisation {
            map,
            obj,
            theta,
            heads,
            travel,
            fine,
        }
    }

    /// Starts the working set of a new linearisation: of the constraints so far, those that
    /// bound the last solution (collision half-planes and trust-box bounds stay), and the
    /// samples near or over a limit at the current iterate. Constraints that stopped binding
    /// are dropped so that programs do not grow with every outer iteration; any that the
    /// next solution breaks is added again.
    fn screen(&mut self, lin: &Linearisation) {
        if let Some(h) = &self.hint {
            let binds = |k: Key| h.binding.contains(&k);
            self.working.cones.retain(|&c| binds(Key::Cone(c)));
            self.working.jerk.retain(|&c| binds(Key::Jerk(c)));
            self.working
                .lon_lat
                .retain(|&c| (0..4).any(|j| binds(Key::LonLat(c, j))));
            self.working.fine_cones.retain(|&c| binds(Key::Fine(c)));
            self.working
                .forward
                .retain(|&c| (0..4).any(|j| binds(Key::Forward(c, j))));
        }
        if lin.fine.is_some() {
            // Every output sample's acceleration is a weighted mean of those between
            // ([`super::Problem::fine`]): their cones hold the output samples' too.
            self.working.cones.clear();
            let near = self.fine_over(lin, &lin.theta, SCREEN_FRACTION);
            add_new(&mut self.working.fine_cones, near);
        } else {
            let bound = self.bounds.accel;
            let norms0 = accel_norms(&lin.map, &lin.theta, self.p.start.vel, self.p.dt);
            let near = norms0
                .iter()
                .enumerate()
                .filter(|&(_, &a)| a > SCREEN_FRACTION * bound);
            add_new(&mut self.working.cones, near.map(|(c, _)| c));
            self.working.cones.sort_unstable();
        }
        let (ll0, jk0) = self.near_lon_lat_jerk(lin, &lin.theta);
        add_new(&mut self.working.lon_lat, ll0);
        add_new(&mut self.working.jerk, jk0);
        let slow = self.outside_wedge(lin, &lin.theta, true);
        add_new(&mut self.working.forward, slow);
        self.working.forward.sort_unstable();
    }

    /// With [`crate::scenario::Limits::forward`], the output samples (after the first, which is
    /// the start's) whose velocity or step at `theta` breaks their forward rows
    /// ([`forward_rows`]); with `screening`, also every one slower than [`FORWARD_SCREEN`].
    fn outside_wedge(&self, lin: &Linearisation, theta: &[f64], screening: bool) -> Vec<usize> {
        if lin.travel.is_empty() {
            return vec![];
        }
        let vel = lin.map.velocities(theta);
        let pts = lin.map.positions(theta);
        let dt = self.p.dt;
        (1..vel.len())
            .filter(|&c| !self.goal_directs(c))
            .filter(|&c| {
                let (u, wedge) = lin.travel[c];
                let outside = |v: [f64; 2]| {
                    forward_excess(u, v, wedge) > CONE_TOL * norm(v[0], v[1]).max(1.0)
                };
                let step = pts
                    .get(c + 1)
                    .map(|q| [(q[0] - pts[c][0]) / dt, (q[1] - pts[c][1]) / dt]);
                (screening && norm(vel[c][0], vel[c][1]) < FORWARD_SCREEN)
                    || outside(vel[c])
                    || step.is_some_and(outside)
            })
            .collect()
    }

    /// Whether the goal's rows hold the velocity of output sample `c` within its direction
    /// interval: there they, not the forward rows, say where the vehicle heads.
    fn goal_directs(&self, c: usize) -> bool {
        directed_sample(self.p) == Some(c)
    }

    /// Samples of `theta` near or over the longitudinal or lateral limits, and the jerk limit.
    fn near_lon_lat_jerk(&self, lin: &Linearisation, theta: &[f64]) -> (Vec<usize>, Vec<usize>) {
        let Bounds { lon, lat, jerk, .. } = self.bounds;
        if lon.is_none() && lat.is_none() && jerk.is_none() {
            return (vec![], vec![]);
        }
        let dt = self.p.dt;
        let acc =
            crate::plan::check::accelerations(&lin.map.positions(theta), dt, self.p.start.vel);
        let mut ll = vec![];
        let mut jk = vec![];
        for (c, &u) in lin.heads.iter().enumerate().take(acc.t.len()) {
            let a = acc.a[c];
            let (al, at) = (u[0] * a[0] + u[1] * a[1], -u[1] * a[0] + u[0] * a[1]);
            if lon.is_some_and(|b| al.abs() > SCREEN_FRACTION * b)
                || lat.is_some_and(|b| at.abs() > SCREEN_FRACTION * b)
            {
                ll.push(c);
            }
            if c + 1 < acc.t.len() {
                let j = norm(acc.a[c + 1][0] - a[0], acc.a[c + 1][1] - a[1]) / dt;
                if jerk.is_some_and(|b| j > SCREEN_FRACTION * b) {
                    jk.push(c);
                }
            }
        }
        (ll, jk)
    }

    /// The constraints beyond the box and the acceleration cones: longitudinal/lateral rows at
    /// the samples `lon_lat`, every collision half-plane, the working set's forward wedges, the
    /// goal's rows, jerk cones at the samples `jerk`.
    fn extra(&self, lin: &Linearisation, lon_lat: &[usize], jerk: &[usize]) -> Extra {
        let (map, v0, dt, b) = (&lin.map, self.p.start.vel, self.p.dt, self.bounds);
        let mut linear = vec![];
        let mut keys = vec![];
        for &c in lon_lat {
            for (j, row) in lon_lat_rows(map, v0, dt, c, lin.heads[c], b.lon, b.lat)
                .into_iter()
                .enumerate()
            {
                linear.push(row);
                keys.push(Key::LonLat(c, j as u8));
            }
        }
        for (i, &(c, away, reach)) in self.working.planes.iter().enumerate() {
            linear.push(plane_row(map, c, away, reach));
            keys.push(Key::Plane(i));
        }
        for &c in &self.working.forward {
            if let Some(&(u, wedge)) = lin.travel.get(c) {
                let k = wedge.tan();
                for (j, row) in forward_rows(map, c, u, k).into_iter().enumerate() {
                    linear.push(row);
                    keys.push(Key::Forward(c, j as u8));
                }
            }
        }
        if let Some(g) = self.p.goal {
            for (i, row) in goal_rows(map, g, &lin.theta).into_iter().enumerate() {
                linear.push(row);
                keys.push(Key::Goal(i));
            }
        }
        Extra {
            linear,
            keys,
            jerk: jerk.to_vec(),
            jerk_bound: b.jerk.unwrap_or(f64::INFINITY),
            ..Extra::default()
        }
    }

    /// Adds the working set's acceleration cones between the output samples to `extra`.
    fn with_fine(&self, lin: &Linearisation, extra: &mut Extra) {
        if let Some(f) = &lin.fine {
            extra
                .cones
                .extend(self.working.fine_cones.iter().map(|&c| f.cone(c)));
        }
    }

    /// The samples between the output samples whose acceleration at `theta` is above
    /// `fraction` of the bound (the largest of each run).
    fn fine_over(&self, lin: &Linearisation, theta: &[f64], fraction: f64) -> Vec<usize> {
        let Some(f) = &lin.fine else { return vec![] };
        let norms = f.norms(theta);
        run_peaks(&norms, |a| a > fraction * self.bounds.accel)
    }

    /// Solves the program of the working set, adds every constraint its solution breaks and
    /// solves again until none is: that solution.
    fn solve_working_set(&mut self, lin: &Linearisation) -> Result<Vec<f64>, OptimiseError> {
        loop {
            let mut extra = self.extra(lin, &self.working.lon_lat, &self.working.jerk);
            self.with_fine(lin, &mut extra);
            // The work budget first: it is the same on every machine.
            self.within_budget()?;
            let remaining = self.time_left()?;
            let (theta, status) = self.solve_once(lin, &extra, remaining)?;
            if infeasible_status(status) {
                return Err(self.infeasibility(lin).unwrap_or_else(|e| e));
            }
            if !status_ok(status) {
                return Err(OptimiseError::Solver {
                    status: format!("{status:?}"),
                });
            }
            if !self.add_broken(lin, &theta) {
                return Ok(theta);
            }
            self.working.cones.sort_unstable();
        }
    }

    /// [`OptimiseError::Budget`] when `optimiser.max_solves` is used up.
    fn within_budget(&self) -> Result<(), OptimiseError> {
        let st = self.p.settings;
        if self.report.solves >= st.max_solves {
            return Err(OptimiseError::Budget {
                setting: "max_solves",
                limit: st.max_solves,
                outer_iterations: self.report.outer_iterations,
                solves: self.report.solves,
                problem: self.unsettled.to_string(),
            });
        }
        Ok(())
    }

    /// What is left of the wall-clock deadline; [`OptimiseError::TimeLimit`] when nothing.
    fn time_left(&self) -> Result<TimeLimit, OptimiseError> {
        match self.p.settings.time_limit {
            TimeLimit::Off => Ok(TimeLimit::Off),
            TimeLimit::Seconds(limit) => {
                let left = limit - self.started.elapsed().as_secs_f64();
                if left <= 0.0 {
                    return Err(self.time_out());
                }
                Ok(TimeLimit::Seconds(left))
            }
        }
    }

    fn time_out(&self) -> OptimiseError {
        OptimiseError::TimeLimit {
            limit: self.p.settings.time_limit.seconds(),
            solves: self.report.solves,
        }
    }

    /// One solve of the working set's program with `extra`: its solution and status.
    fn solve_once(
        &mut self,
        lin: &Linearisation,
        extra: &Extra,
        remaining: TimeLimit,
    ) -> Result<(Vec<f64>, SolverStatus), OptimiseError> {
        let prog = Program {
            map: &lin.map,
            obj: &lin.obj,
            v0: self.p.start.vel,
            dt: self.p.dt,
            samples: &self.working.cones,
            bound: Some(self.bounds.accel),
            extra,
            boxed: &self.working.boxed,
        };
        // The program is strictly convex with smooth constraints: a point that meets the KKT
        // conditions is its minimiser. Tried first (unless `solver = "clarabel"`): the
        // objective's unconstrained minimiser, then an active-set solve; clarabel when
        // neither is certified.
        let t_direct = Instant::now();
        let direct = if self.p.settings.solver == Solver::Auto {
            direct_solve(&prog, self.hint.as_ref())
        } else {
            None
        };
        let (x, status, time) = match direct {
            Some((x, binding)) => {
                self.report.direct_solves += 1;
                self.hint = Some(Hint {
                    theta: x.clone(),
                    binding,
                });
                (x, SolverStatus::Solved, t_direct.elapsed().as_secs_f64())
            }
            None => {
                let (x, duals, status, time) = solve_with_duals(&prog, remaining)?;
                if status_ok(status) && self.p.settings.solver == Solver::Auto {
                    let keys: Vec<Key> = prog
                        .constraints(self.bounds.accel)
                        .into_iter()
                        .map(|(k, _)| k)
                        .collect();
                    if keys.len() == duals.len() {
                        self.hint = Some(Hint {
                            binding: binding_of_duals(&keys, &duals),
                            theta: x[..lin.map.n].to_vec(),
                        });
                    }
                }
                (x, status, time)
            }
        };
        self.report.solves += 1;
        self.report.solve_time += time;
        if status == SolverStatus::MaxTime {
            return Err(self.time_out());
        }
        Ok((x, status))
    }

    /// Adds to the working set every cone, trust-box bound, longitudinal/lateral row, jerk cone
    /// and forward wedge that `theta` breaks (or, for the lon/lat rows and jerk cones, nearly
    /// binds); whether any was new.
    fn add_broken(&mut self, lin: &Linearisation, theta: &[f64]) -> bool {
        let bound = self.bounds.accel;
        let obj = &lin.obj;
        let mut added = if lin.fine.is_some() {
            // The cones between the samples hold the output samples' too.
            let over = self.fine_over(lin, theta, 1.0 + CONE_TOL);
            add_new(&mut self.working.fine_cones, over)
        } else {
            let norms = accel_norms(&lin.map, theta, self.p.start.vel, self.p.dt);
            let over = norms
                .iter()
                .enumerate()
                .filter(|&(_, &a)| a > bound * (1.0 + CONE_TOL));
            add_new(&mut self.working.cones, over.map(|(c, _)| c))
        };
        // The trust region: every bound theta crosses.
        let crossed = theta
            .iter()
            .enumerate()
            .take(lin.map.n)
            .filter(|&(col, &v)| v < obj.lo[col] - BOX_TOL || v > obj.hi[col] + BOX_TOL);
        added |= add_new(&mut self.working.boxed, crossed.map(|(col, _)| col));
        let (ll, jk) = self.near_lon_lat_jerk(lin, theta);
        added |= add_new(&mut self.working.lon_lat, ll);
        added |= add_new(&mut self.working.jerk, jk);
        let outside = self.outside_wedge(lin, theta, false);
        added |= add_new(&mut self.working.forward, outside);
        added
    }

    /// Why the working set's program is infeasible: the obstacle last touched, or the limit
    /// that makes it so with its smallest feasible value. Err: a solve failed meanwhile.
    fn infeasibility(&self, lin: &Linearisation) -> Result<OptimiseError, OptimiseError> {
        let limits = self.p.limits;
        if !self.p.diagnose {
            return Ok(OptimiseError::Infeasible {
                limit: "accel",
                bound: limits.accel,
                smallest: None,
                at: None,
                likely_causes: vec![],
            });
        }
        if !self.working.planes.is_empty() {
            if let Some(h) = &self.last_hit {
                return Ok(OptimiseError::Collision {
                    obstacle: h.obstacle.clone(),
                    t: h.t,
                    problem: format!(
                        "every plan that clears it breaks the limits (accel {})",
                        limits.accel
                    ),
                });
            }
        }
        let (jerk, lon_lat) = (&self.working.jerk, &self.working.lon_lat);
        // Which limit makes it infeasible: the acceleration cones alone, or with one of the
        // other limits.
        let other_limits = !(lon_lat.is_empty() && jerk.is_empty());
        if other_limits && !self.infeasible_with(lin, &Extra::default())? {
            let jerk_only = Extra {
                jerk: jerk.clone(),
                jerk_bound: self.bounds.jerk.unwrap_or(f64::INFINITY),
                ..Extra::default()
            };
            // The smallest feasible value of the limit that is the cause, every other limit
            // as given.
            let (free, value, found) =
                if !jerk.is_empty() && self.infeasible_with(lin, &jerk_only)? {
                    (
                        Free::Jerk,
                        limits.jerk,
                        self.smallest(lin, Free::Jerk, true)?,
                    )
                } else if limits.lat.is_some() && limits.lon.is_none() {
                    (Free::Lat, limits.lat, self.smallest(lin, Free::Lat, true)?)
                } else if limits.lat.is_none() {
                    (Free::Lon, limits.lon, self.smallest(lin, Free::Lon, true)?)
                } else {
                    // Both: the one that needs the smaller raise, relative to its value.
                    let by_lon = self.smallest(lin, Free::Lon, true)?;
                    let by_lat = self.smallest(lin, Free::Lat, true)?;
                    let rel = |f: Option<(f64, f64)>, v: Option<f64>| {
                        f.zip(v).map_or(f64::INFINITY, |(f, v)| f.0 / v)
                    };
                    if rel(by_lon, limits.lon) <= rel(by_lat, limits.lat) {
                        (Free::Lon, limits.lon, by_lon)
                    } else {
                        (Free::Lat, limits.lat, by_lat)
                    }
                };
            return Ok(OptimiseError::Infeasible {
                limit: free.name(),
                bound: value.unwrap_or(f64::NAN),
                smallest: found.map(|f| f.0),
                at: found.map(|f| f.1),
                likely_causes: vec![],
            });
        }
        // The smallest feasible acceleration limit with the other limits as given; when they
        // are infeasible whatever it is, without them.
        let found = match self.smallest(lin, Free::Accel, true)? {
            Some(f) => Some(f),
            None => self.smallest(lin, Free::Accel, false)?,
        };
        Ok(OptimiseError::Infeasible {
            limit: "accel",
            bound: limits.accel,
            smallest: found.map(|f| f.0),
            at: found.map(|f| f.1),
            likely_causes: vec![],
        })
    }

    /// Whether the working set's acceleration cones with `extra` (and the whole trust box)
    /// alone are infeasible.
    fn infeasible_with(&self, lin: &Linearisation, extra: &Extra) -> Result<bool, OptimiseError> {
        let all_cols: Vec<usize> = (0..lin.map.n).collect();
        let mut with_fine = Extra {
            linear: extra.linear.clone(),
            keys: extra.keys.clone(),
            jerk: extra.jerk.clone(),
            jerk_bound: extra.jerk_bound,
            ..Extra::default()
        };
        if let Some(f) = &lin.fine {
            with_fine
                .cones
                .extend(self.working.fine_cones.iter().map(|&c| f.cone(c)));
        }
        let extra = &with_fine;
        let prog = Program {
            map: &lin.map,
            obj: &lin.obj,
            v0: self.p.start.vel,
            dt: self.p.dt,
            samples: &self.working.cones,
            bound: Some(self.bounds.accel),
            extra,
            boxed: &all_cols,
        };
        let (_, s, _) = solve(&prog, self.p.settings.time_limit)?;
        Ok(infeasible_status(s))
    }

    /// The smallest feasible value of the limit `free` at these angles and headings, over
    /// every judged sample, with the other limits as given (`others`) or off.
    fn smallest(
        &self,
        lin: &Linearisation,
        free: Free,
        others: bool,
    ) -> Result<Option<(f64, f64)>, OptimiseError> {
        let given = |v: Option<f64>| v.filter(|_| others);
        let b = Bounds {
            accel: self.bounds.accel,
            lon: given(self.bounds.lon),
            lat: given(self.bounds.lat),
            jerk: given(self.bounds.jerk),
        };
        let planes = self.extra(lin, &[], &[]).linear;
        let w = &self.working;
        smallest_limit(
            lin,
            self.p.start.vel,
            self.p.dt,
            &planes,
            b,
            free,
            self.p.settings,
            [&w.cones, &w.lon_lat, &w.jerk, &w.fine_cones],
        )
    }

    /// Regenerates the output exactly with the new `theta`, re-reads the angles, checks the
    /// output and adds a half-plane for each contact with an obstacle.
    fn regenerate(
        &mut self,
        lin: &Linearisation,
        theta: &[f64],
    ) -> Result<Regenerated, OptimiseError> {
        let p = self.p;
        let next = entries_of(p.entries, &lin.map, theta);
        let out = p
            .basis
            .join(p.start, &next, &self.deltas, p.join)
            .map_err(OptimiseError::Join)?;
        let moved = out
            .deltas
            .iter()
            .zip(&self.deltas)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        self.current = next;
        self.deltas = out.deltas.clone();
        let pts = out.points();
        let mut check =
            crate::plan::check::compliance(&pts, p.dt, p.start.vel, p.start.heading, p.limits);
        // Between the samples: the same trajectory (its angles fixed) at the finer interval.
        let between = match p.fine {
            None => None,
            Some(b) => {
                let fine = b.positions(p.start, &out.deltas, theta);
                let h = b.dt();
                use crate::plan::check::{between_samples, between_samples_violations};
                let peaks = between_samples(&fine, h, p.start.vel, p.limits);
                check.violations.extend(between_samples_violations(&peaks));
                check.compliant = check.violations.is_empty();
                Some(crate::plan::BetweenSamples {
                    interval: h,
                    peaks,
                    points: fine,
                })
            }
        };
        self.report.angle_change = moved;
        let colliding = self.add_contacts(&out, &pts);
        let turning = if p.limits.forward {
            let vel: Vec<[f64; 2]> = out.v[0]
                .iter()
                .zip(&out.v[1])
                .map(|(&x, &y)| [x, y])
                .collect();
            forward_unsettled(&vel, p.start.vel, p.start.heading, p.dt, directed_sample(p))
        } else {
            None
        };
        Ok(Regenerated {
            out,
            moved,
            check,
            colliding,
            between,
            turning,
        })
    }

    /// Collisions of the exact output `out` (positions `pts`): a half-plane on each touching
    /// sample's position; whether there was any.
    fn add_contacts(&mut self, out: &Joined, pts: &[[f64; 2]]) -> bool {
        let Some(w) = self.p.world else {
            return false;
        };
        let headings = out.headings(self.p.start.heading);
        let poses: Vec<[f64; 4]> = (0..out.t.len())
            .map(|i| [out.t[i], out.p[0][i], out.p[1][i], headings[i]])
            .collect();
        let hits = w.contacts(&poses);
        // One half-plane per sample and obstacle: the deepest of its contacts (the footprint is
        // checked every 0.1 m of travel between samples, so a sample's contacts with one
        // obstacle come in runs with nearly one direction, whose deepest asks the most).
        let mut deepest: Vec<(usize, &Hit)> = vec![];
        for (c, h) in &hits {
            match deepest
                .iter_mut()
                .find(|(d, g)| d == c && g.obstacle == h.obstacle)
            {
                Some(slot) if slot.1.depth < h.depth => slot.1 = h,
                Some(_) => {}
                None => deepest.push((*c, h)),
            }
        }
        for (c, h) in deepest {
            let reach = h.away[0] * pts[c][0] + h.away[1] * pts[c][1] + h.depth + CLEARANCE;
            self.working.planes.push((c, h.away, reach));
        }
        if let Some((_, h)) = hits.first() {
            self.last_hit = Some(h.clone());
        }
        self.report.collision_planes = self.working.planes.len();
        !hits.is_empty()
    }

    /// What was still wrong with the output of an outer iteration that is not returned.
    fn what_is_left(&self, step: Regenerated) -> Unsettled {
        if step.colliding {
            Unsettled::Touches(self.last_hit.clone().expect("colliding has a hit"))
        } else if !step.check.compliant {
            Unsettled::Exceeds(step.check.violations[0].clone())
        } else if let Some(t) = step.turning {
            Unsettled::Turns(t)
        } else {
            Unsettled::AnglesMove(step.moved)
        }
    }

    /// The optimised sequence of the accepted output.
    fn finish(self, step: Regenerated) -> Optimised {
        let mut report = self.report;
        report.converged = step.moved <= self.p.settings.angle_tol;
        Optimised {
            joined: step.out,
            theta: join::theta_of(&self.current),
            report,
            active: self.working,
            between_samples: step.between,
        }
    }

    /// Why no plan was found in `optimiser.max_outer` outer iterations.
    fn exhausted(self) -> OptimiseError {
        let st = self.p.settings;
        if let Unsettled::Touches(h) = self.unsettled {
            return OptimiseError::Collision {
                obstacle: h.obstacle,
                t: h.t,
                problem: format!("not cleared in {} outer iterations", st.max_outer),
            };
        }
        OptimiseError::Budget {
            setting: "max_outer",
            limit: st.max_outer,
            outer_iterations: self.report.outer_iterations,
            solves: self.report.solves,
            problem: self.unsettled.to_string(),
        }
    }
}

/// The most rounds of [`smallest_limit`]'s lazy constraints (each one solve).
const SMALLEST_ROUNDS: usize = 12;

/// The smallest value of the limit `free` for which the program at these angles and headings
/// (`lin`) is feasible, over every judged sample, with the other limits of `b` (margin-scaled)
/// and the collision rows `planes`, and the time where it binds: a program that minimises the
/// limit as a variable `tau`. Its constraints are added lazily, as the outer loop's are: it
/// starts with the samples `start` (acceleration cones, longitudinal/lateral rows, jerk cones)
/// and re-solves with every sample its solution breaks until none is, so the value is the one
/// over every sample (a program with fewer constraints has a smaller or equal optimum; once
/// its solution breaks none, it is the whole program's). The value is the limit a scenario
/// states (`tau / margin`, so the planner aims at `tau`). None: infeasible whatever its value
/// (already with a subset of the constraints), or the solver failed. Between the output
/// samples (`lin.fine`) the acceleration cones are added the same way, starting with
/// `start[3]` (and those of the output samples are left out: they are implied).
#[allow(clippy::too_many_arguments)]
fn smallest_limit(
    lin: &Linearisation,
    v0: [f64; 2],
    dt: f64,
    planes: &[(Vec<f64>, f64)],
    b: Bounds,
    free: Free,
    st: &OptimiseSettings,
    start: [&[usize]; 4],
) -> Result<Option<(f64, f64)>, OptimiseError> {
    let (map, heads) = (&lin.map, &lin.heads);
    let judged = map.t.len() - 1;
    let (lon, lat) = match free {
        Free::Lon => (None, b.lat),
        Free::Lat => (b.lon, None),
        _ => (b.lon, b.lat),
    };
    let jerk_on = free == Free::Jerk || b.jerk.is_some();
    let fine = lin.fine.as_ref();
    // Between the samples, the output samples' cones are implied.
    let coarse = |c: &usize| *c < judged && fine.is_none();
    let mut cones: Vec<usize> = start[0].iter().copied().filter(coarse).collect();
    let mut rows: Vec<usize> = start[1].iter().copied().filter(|&c| c < judged).collect();
    let mut jerks: Vec<usize> = if jerk_on {
        start[2]
            .iter()
            .copied()
            .filter(|&c| c + 1 < judged)
            .collect()
    } else {
        vec![]
    };
    let lon_lat_on = lon.is_some() || lat.is_some() || matches!(free, Free::Lon | Free::Lat);
    let cols: Vec<usize> = (0..map.n).collect();
    let fine_judged = fine.map_or(0, |f| f.judged());
    let mut fine_cones: Vec<usize> = start[3]
        .iter()
        .copied()
        .filter(|&c| c < fine_judged)
        .collect();
    for _ in 0..SMALLEST_ROUNDS {
        let linear: Vec<(Vec<f64>, f64)> = rows
            .iter()
            .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], lon, lat))
            .chain(planes.iter().cloned())
            .collect();
        // `|d . a_c| <= tau` as rows `r . theta - tau <= rhs`: the rows of a zero bound.
        let tau_rows: Vec<(Vec<f64>, f64)> = match free {
            Free::Lon => rows
                .iter()
                .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], Some(0.0), None))
                .collect(),
            Free::Lat => rows
                .iter()
                .flat_map(|&c| lon_lat_rows(map, v0, dt, c, heads[c], None, Some(0.0)))
                .collect(),
            _ => vec![],
        };
        let extra = Extra {
            linear,
            keys: vec![],
            jerk: jerks.clone(),
            jerk_bound: b.jerk.unwrap_or(f64::INFINITY),
            tau_rows,
            jerk_tau: free == Free::Jerk,
            cones: fine.map_or(vec![], |f| fine_cones.iter().map(|&c| f.cone(c)).collect()),
        };
        let prog = Program {
            map,
            obj: &lin.obj,
            v0,
            dt,
            samples: &cones,
            bound: (free != Free::Accel).then_some(b.accel),
            extra: &extra,
            boxed: &cols,
        };
        let (y, status, _) = solve(&prog, st.time_limit)?;
        if !status_ok(status) {
            return Ok(None);
        }
        let tau = y[map.n];
        let acc = crate::plan::check::accelerations(&map.positions(&y[..map.n]), dt, v0).a;
        let over = |v: f64, bound: f64| v > bound * (1.0 + CONE_TOL) + 1e-12;
        // The free limit's value at a sample, and whether the sample breaks a constraint the
        // program does not have yet.
        let lon_of = |c: usize| {
            let (a, u) = (acc[c], heads[c]);
            (u[0] * a[0] + u[1] * a[1]).abs()
        };
        let lat_of = |c: usize| {
            let (a, u) = (acc[c], heads[c]);
            (-u[1] * a[0] + u[0] * a[1]).abs()
        };
        let jerk_of = |c: usize| {
            if c + 1 < acc.len() {
                norm(acc[c + 1][0] - acc[c][0], acc[c + 1][1] - acc[c][1]) / dt
            } else {
                0.0
            }
        };
        let accel_bound = if free == Free::Accel { tau } else { b.accel };
        let n_judged = acc.len().min(judged);
        let mut added = fine.is_none()
            && add_new(
                &mut cones,
                (0..n_judged).filter(|&c| over(norm(acc[c][0], acc[c][1]), accel_bound)),
            );
        if lon_lat_on {
            let lon_b = if free == Free::Lon { Some(tau) } else { lon };
            let lat_b = if free == Free::Lat { Some(tau) } else { lat };
            added |= add_new(
                &mut rows,
                (0..n_judged).filter(|&c| {
                    lon_b.is_some_and(|v| over(lon_of(c), v))
                        || lat_b.is_some_and(|v| over(lat_of(c), v))
                }),
            );
        }
        if jerk_on {
            let jb = if free == Free::Jerk {
                tau
            } else {
                b.jerk.unwrap_or(f64::INFINITY)
            };
            added |= add_new(
                &mut jerks,
                (0..n_judged.saturating_sub(1)).filter(|&c| over(jerk_of(c), jb)),
            );
        }
        if let Some(f) = fine {
            let norms = f.norms(&y[..map.n]);
            added |= add_new(&mut fine_cones, run_peaks(&norms, |a| over(a, accel_bound)));
        }
        if added {
            cones.sort_unstable();
            continue;
        }
        // The free limit's largest value at the solution, and where.
        let value = |c: usize| -> f64 {
            match free {
                Free::Lon => lon_of(c),
                Free::Lat => lat_of(c),
                Free::Jerk => jerk_of(c),
                Free::Accel => norm(acc[c][0], acc[c][1]),
            }
        };
        let (c, v) = (0..n_judged)
            .map(|c| (c, value(c)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, 0.0));
        // Between the samples, the acceleration binds where the finer samples peak.
        if let (Free::Accel, Some(f)) = (free, fine) {
            let norms = f.norms(&y[..map.n]);
            if let Some((cf, vf)) = norms
                .iter()
                .copied()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(&b.1))
            {
                return Ok(Some((vf.max(tau) / st.margin, cf as f64 * f.dt())));
            }
        }
        return Ok(Some((v.max(tau) / st.margin, c as f64 * dt)));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::Anderson;

    /// The read-off map of a linear contraction `g(x) = A x + b` (the first angle fixed, as
    /// the start heading is), whose fixed point is `(I - A)^-1 b` in closed form.
    fn g(x: &[f64]) -> Vec<f64> {
        vec![
            0.3,
            0.7 * x[1] + 0.2 * x[2] + 0.05,
            -0.1 * x[1] + 0.85 * x[2] - 0.02,
        ]
    }

    /// Anderson's method reaches the fixed point of a linear contraction in a few iterations,
    /// where plain iteration (rate 0.8: the spectral radius of A) needs about a hundred for
    /// the same accuracy.
    #[test]
    fn anderson_finds_the_fixed_point_of_a_linear_contraction() {
        // (I - A) x = b for the free part: [[0.3, -0.2], [0.1, 0.15]] x = [0.05, -0.02].
        let det = 0.3 * 0.15 + 0.2 * 0.1;
        let star = [
            0.3,
            (0.15 * 0.05 + 0.2 * -0.02) / det,
            (0.3 * -0.02 - 0.1 * 0.05) / det,
        ];
        let dist = |x: &[f64]| (1..3).map(|i| (x[i] - star[i]).abs()).fold(0.0, f64::max);
        let mut acc = Anderson::default();
        let mut x = vec![0.3, 1.0, -1.0];
        let mut iterations = 0;
        while dist(&x) > 1e-10 && iterations < 100 {
            let gx = g(&x);
            x = acc.next(&x, &gx);
            iterations += 1;
        }
        assert!(dist(&x) <= 1e-10, "{x:?} vs {star:?}");
        assert!(iterations <= 6, "{iterations} iterations");
        // Plain iteration for comparison.
        let mut y = vec![0.3, 1.0, -1.0];
        let mut plain = 0;
        while dist(&y) > 1e-10 {
            y = g(&y);
            plain += 1;
        }
        assert!(plain > 50, "{plain}");
    }

    /// A step whose residual grows restarts the history: the next point is the plain step.
    #[test]
    fn a_growing_residual_falls_back_to_the_plain_step() {
        let mut acc = Anderson::default();
        let _ = acc.next(&[0.0, 0.0], &[0.0, 0.1]);
        let next = acc.next(&[0.0, 0.1], &[0.0, 0.5]);
        assert_eq!(next, vec![0.0, 0.5]);
    }
}
