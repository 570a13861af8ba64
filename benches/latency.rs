//! The latency bench (issue 14): planning time over a fixed, seeded population of requests,
//! reported as a distribution (p50, p99, max), not a median of easy cases. Its own harness, not
//! criterion: `cargo bench --bench latency [-- OPTIONS]`.
//!
//! The generator (request `i` is a function of `SEED` and `i` alone, so any one can be
//! replayed by its index):
//! - 1 to 3 primitives of every shipped type, each used near the speeds it was learned at
//!   (start speed within 0.8-1.6 times its demonstrations' `speed0_range`; above every
//!   type's, the types learned at the highest speeds); turns only below 12 m/s;
//! - start speed 3-30 m/s, position in a 1 km square, any heading;
//! - each duration within its type's learned range (`nominal.duration_range`), 10 % of them
//!   outside it (0.5-0.9 of its low end or 1.1-1.5 of its high end);
//! - targets at the types' own reach: the chain of the types' nominal goals, each rotated into
//!   the heading the previous primitive ends with, its longitudinal part scaled by
//!   `speed * duration` over the type's `v0 * duration` (turns: the whole goal, by the same
//!   ratio clamped to 0.6-1.6), plus Gaussian noise of 0.5 m per axis; in 10 % of the requests
//!   the last target's longitudinal part is 1.8-2.5 times that, beyond what the limits allow;
//! - 0, 1, 5 or 20 obstacles, each at a random place along the targets' polyline: a static box
//!   or circle beside it (3.5-8 m to a side, 45 %) or on it (5 %), a moving box travelling
//!   along it (in a neighbouring lane, or ahead in the same lane, 25 %) or crossing it (25 %);
//! - limits: `accel` 1.0-4.0 m/s^2 always; `lon` 1.5-4.0 m/s^2, `lat` 1.5-4.0 m/s^2 and
//!   `jerk` 3-10 m/s^3 each in half of the requests.
//!
//! For each request it plans cold (a new `Planner`: no basis kept) and then the same request
//! again on that planner, warm (its basis kept, as a planning loop has it), and reports p50,
//! p99 and max of both, in the planning thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`: on a
//! busy machine the wall clock also counts the other processes' turns; the wall-clock figures
//! are reported beside it), the count of each outcome and, for the slowest 1 % of the cold plans,
//! which path they took (outer iterations, solves, cones, collision planes, direct solves).
//!
//! Options: `--requests N` (default 10000), `--only I,J,A-B,...` (only those requests), `--json` (the summary as one JSON document on
//! stdout), `--csv FILE` (one row per request: index, outcome, times, optimiser figures),
//! `--request I` (plan only request I, cold, once: what `--callgrind` runs), `--callgrind`
//! (runs valgrind's callgrind on the slowest 1 % and reports their instruction counts; needs
//! valgrind), `--show I` (prints request I as TOML).
//!
//! Times depend on the machine (and the wall-clock ones on its load): a bench, never a test.

use primo::model::library::Library;
use primo::plan::optimise::OptimiseError;
use primo::plan::planner::Planner;
use primo::plan::{Plan, PlanError};
use primo::scenario::{Limits, Obstacle, Scenario, SequenceEntry, StartState};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The generator's seed: a fixed population, the same on every machine.
const SEED: u64 = 0x5052_494d_4f31_3400;

/// SplitMix64: a small, fixed generator (no dependency whose stream could change).
struct Rng(u64);

impl Rng {
    fn new(i: u64) -> Rng {
        let mut r = Rng(SEED ^ i.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        r.next();
        r
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn pick(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize % n
    }

    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Standard normal (Box-Muller).
    fn normal(&mut self) -> f64 {
        let u = 1.0 - self.unit();
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
    }
}

/// What the generator needs of a type: its ranges, nominal goal and speed, and the heading
/// change of its nominal regeneration.
struct TypeInfo {
    id: String,
    turn: bool,
    duration: f64,
    range: [f64; 2],
    goal: [f64; 2],
    v0: f64,
    turned: f64,
    speeds: [f64; 2],
}

fn type_infos(planner: &Planner) -> Vec<TypeInfo> {
    planner
        .library()
        .types
        .values()
        .map(|ty| {
            let n = &ty.nominal;
            let speed = (n.v0[0] * n.v0[0] + n.v0[1] * n.v0[1]).sqrt();
            let heading0 = n.v0[1].atan2(n.v0[0]);
            let sc = Scenario::new(
                StartState::new([0.0, 0.0], heading0, speed),
                vec![SequenceEntry::new(ty.id.clone(), n.duration, n.goal)],
            );
            let plan = planner.plan(&sc).expect("a type's nominal request plans");
            let last = plan.samples.last().expect("samples");
            let mut turned = last.heading - heading0;
            turned = (turned + PI).rem_euclid(2.0 * PI) - PI;
            TypeInfo {
                id: ty.id.clone(),
                turn: ty.id.starts_with("turn"),
                duration: n.duration,
                range: n.duration_range,
                goal: n.goal,
                v0: n.v0[0],
                turned,
                speeds: n.speed0_range,
            }
        })
        .collect()
}

/// What a request was generated with (reported per request).
#[derive(Clone, Debug)]
struct Meta {
    primitives: usize,
    obstacles: usize,
    beyond: bool,
    outside: bool,
}

/// Request `i` of the population.
fn request(i: u64, types: &[TypeInfo]) -> (Scenario, Meta) {
    let mut r = Rng::new(i);
    let n = 1 + r.pick(3);
    let speed = r.range(3.0, 30.0);
    let near = |t: &&TypeInfo| speed >= 0.8 * t.speeds[0] && speed <= 1.6 * t.speeds[1];
    let mut usable: Vec<&TypeInfo> = types
        .iter()
        .filter(|t| (!t.turn || speed < 12.0) && near(t))
        .collect();
    if usable.is_empty() {
        let top = types.iter().map(|t| t.speeds[1]).fold(0.0, f64::max);
        usable = types
            .iter()
            .filter(|t| !t.turn && t.speeds[1] >= 0.75 * top)
            .collect();
    }
    let (x0, y0, h0) = (
        r.range(-500.0, 500.0),
        r.range(-500.0, 500.0),
        r.range(-PI, PI),
    );
    let beyond = r.chance(0.1);
    let mut outside = false;
    let (mut px, mut py, mut h) = (x0, y0, h0);
    let mut seq = vec![];
    let mut path = vec![[x0, y0]];
    for k in 0..n {
        let ty = usable[r.pick(usable.len())];
        let duration = if r.chance(0.1) {
            outside = true;
            if r.chance(0.5) {
                (ty.range[0] * r.range(0.5, 0.9)).max(0.5)
            } else {
                ty.range[1] * r.range(1.1, 1.5)
            }
        } else {
            r.range(ty.range[0], ty.range[1])
        };
        let ratio = speed * duration / (ty.v0 * ty.duration);
        let mut g = if ty.turn {
            let k = ratio.clamp(0.6, 1.6);
            [ty.goal[0] * k, ty.goal[1] * k]
        } else {
            [ty.goal[0] * ratio, ty.goal[1]]
        };
        if beyond && k + 1 == n {
            g[0] *= r.range(1.8, 2.5);
        }
        g[0] += 0.5 * r.normal();
        g[1] += 0.5 * r.normal();
        let (c, s) = (h.cos(), h.sin());
        px += g[0] * c - g[1] * s;
        py += g[0] * s + g[1] * c;
        h += ty.turned;
        seq.push(SequenceEntry::new(ty.id.clone(), duration, [px, py]));
        path.push([px, py]);
    }
    let mut sc = Scenario::new(StartState::new([x0, y0], h0, speed), seq);
    let accel = r.range(1.0, 4.0);
    let mut limits = Limits::accel(accel);
    if r.chance(0.5) {
        limits = limits.with_lon(r.range(1.5, 4.0));
    }
    if r.chance(0.5) {
        limits = limits.with_lat(r.range(1.5, 4.0));
    }
    if r.chance(0.5) {
        limits = limits.with_jerk(r.range(3.0, 10.0));
    }
    sc.limits = Some(limits);
    let n_obs = [0, 1, 5, 20][r.pick(4)];
    for o in 0..n_obs {
        sc.obstacles.push(obstacle(&mut r, o, &path, speed));
    }
    (
        sc,
        Meta {
            primitives: n,
            obstacles: n_obs,
            beyond,
            outside,
        },
    )
}

/// One obstacle at a random place along `path` (the start and the targets).
fn obstacle(r: &mut Rng, o: usize, path: &[[f64; 2]], speed: f64) -> Obstacle {
    let seg = r.pick(path.len() - 1);
    let (a, b) = (path[seg], path[seg + 1]);
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2))
        .sqrt()
        .max(1e-6);
    let d = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
    let nrm = [-d[1], d[0]];
    let u = r.range(0.15, 1.0);
    let p = [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])];
    // The distance along the polyline to `p`, for the time the ego passes it.
    let before: f64 = path
        .windows(2)
        .take(seg)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    let along_p = before + u * len;
    let at = |off: f64, ahead: f64| {
        [
            p[0] + off * nrm[0] + ahead * d[0],
            p[1] + off * nrm[1] + ahead * d[1],
        ]
    };
    let heading = d[1].atan2(d[0]);
    let kind = r.unit();
    let id = format!("o{o}");
    if kind < 0.5 {
        // Static: beside the path (45 %) or on it (5 %).
        let off = if kind < 0.45 {
            (if r.chance(0.5) { 1.0 } else { -1.0 }) * r.range(3.5, 8.0)
        } else {
            r.range(-1.0, 1.0)
        };
        let c = at(off, 0.0);
        if r.chance(0.5) {
            Obstacle::circle(id, c, r.range(0.5, 1.5))
        } else {
            Obstacle::oriented_box(id, c, [r.range(2.0, 5.0), r.range(1.5, 2.5)], heading)
        }
    } else if kind < 0.75 {
        // Travelling along the path: in a neighbouring lane, or ahead in the same lane.
        let (off, ahead, v) = if r.chance(0.7) {
            (
                if r.chance(0.5) { 3.5 } else { -3.5 },
                r.range(-30.0, 30.0),
                speed * r.range(0.6, 1.2),
            )
        } else {
            (0.0, r.range(15.0, 40.0), speed * r.range(0.9, 1.3))
        };
        let c0 = at(off, ahead - along_p);
        let c1 = [c0[0] + 12.0 * v * d[0], c0[1] + 12.0 * v * d[1]];
        Obstacle::oriented_box(id, [0.0, 0.0], [4.5, 1.8], 0.0)
            .with_trajectory(vec![
                [0.0, c0[0], c0[1], heading],
                [12.0, c1[0], c1[1], heading],
            ])
            .with_hold(true)
    } else {
        // Crossing the path at `p`, about when the ego passes it.
        let v = r.range(3.0, 12.0);
        let tc = (along_p / speed.max(1.0) + r.range(-3.0, 3.0)).max(0.0);
        let side = if r.chance(0.5) { 1.0 } else { -1.0 };
        let dir = [side * nrm[0], side * nrm[1]];
        let c0 = [p[0] - dir[0] * v * tc, p[1] - dir[1] * v * tc];
        let c1 = [c0[0] + dir[0] * v * 12.0, c0[1] + dir[1] * v * 12.0];
        let hd = dir[1].atan2(dir[0]);
        Obstacle::oriented_box(id, [0.0, 0.0], [4.5, 1.8], 0.0)
            .with_trajectory(vec![[0.0, c0[0], c0[1], hd], [12.0, c1[0], c1[1], hd]])
            .with_hold(true)
    }
}

/// What became of a plan.
fn outcome(r: &Result<Plan, PlanError>) -> &'static str {
    match r {
        Ok(p) => {
            let limits_ok = p.compliance.as_ref().is_none_or(|c| c.compliant);
            if !limits_ok || p.collision.is_some() {
                "plan breaking a limit or colliding"
            } else if !p.missed_targets().is_empty() {
                "plan missing its target"
            } else {
                "compliant plan"
            }
        }
        Err(PlanError::Optimise(OptimiseError::Infeasible { .. })) => "infeasible",
        Err(PlanError::Optimise(OptimiseError::Collision { .. })) => "blocked",
        Err(PlanError::Optimise(OptimiseError::Budget { .. })) => "budget exhausted",
        Err(PlanError::Optimise(OptimiseError::TimeLimit { .. })) => "time limit",
        Err(_) => "other error",
    }
}

/// The optimiser's path: (outer iterations, solves, cones, collision planes, direct solves).
fn path_of(r: &Result<Plan, PlanError>) -> Option<[usize; 5]> {
    let rep = r.as_ref().ok()?.optimiser.as_ref()?;
    Some([
        rep.outer_iterations,
        rep.solves,
        rep.cones,
        rep.collision_planes,
        rep.direct_solves,
    ])
}

/// One request's figures.
struct Row {
    index: u64,
    meta: Meta,
    outcome: &'static str,
    /// CPU ms.
    cold: f64,
    warm: f64,
    /// Wall-clock ms.
    cold_wall: f64,
    warm_wall: f64,
    path: Option<[usize; 5]>,
    error: String,
}

/// The q-quantile (nearest rank) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// This thread's CPU time, ms.
fn cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

/// Plans `sc`, timed: the result, CPU ms, wall ms.
fn timed(planner: &Planner, sc: &Scenario) -> (Result<Plan, PlanError>, f64, f64) {
    let (c, w) = (cpu_ms(), Instant::now());
    let r = measured(planner, sc);
    (r, cpu_ms() - c, w.elapsed().as_secs_f64() * 1e3)
}

#[inline(never)]
fn measured(planner: &Planner, sc: &Scenario) -> Result<Plan, PlanError> {
    planner.plan(sc)
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let lib = Library::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("library"))
        .expect("the shipped library loads");
    let types = type_infos(&Planner::new(lib.clone()));
    if let Some(i) = arg::<u64>(&args, "--show") {
        let (sc, meta) = request(i, &types);
        eprintln!("{meta:?}");
        println!("{}", toml::to_string(&sc).expect("a scenario serialises"));
        return;
    }
    if let Some(i) = arg::<u64>(&args, "--request") {
        let (sc, _) = request(i, &types);
        let planner = Planner::new(lib);
        let r = measured(&planner, &sc);
        println!("{}", outcome(&r));
        return;
    }
    let n: u64 = arg(&args, "--requests").unwrap_or(10_000);
    let json = args.iter().any(|a| a == "--json");
    let indices: Vec<u64> = match arg::<String>(&args, "--only") {
        Some(list) => list
            .split(',')
            .flat_map(|v| {
                let index = |w: &str| -> u64 {
                    w.trim()
                        .parse()
                        .expect("--only takes request indices and ranges A-B")
                };
                match v.split_once('-') {
                    Some((a, b)) => (index(a)..=index(b)).collect::<Vec<u64>>(),
                    None => vec![index(v)],
                }
            })
            .collect(),
        None => (0..n).collect(),
    };
    let n = indices.len();
    let mut rows = Vec::with_capacity(n);
    for (done, i) in indices.into_iter().enumerate() {
        if done > 0 && done % 500 == 0 {
            eprintln!("{done} of {n} requests planned");
        }
        let (sc, meta) = request(i, &types);
        let planner = Planner::new(lib.clone());
        let (r, cold, cold_wall) = timed(&planner, &sc);
        let (w, warm, warm_wall) = timed(&planner, &sc);
        assert_eq!(
            outcome(&r),
            outcome(&w),
            "request {i}: a kept basis changed the outcome"
        );
        rows.push(Row {
            index: i,
            meta,
            outcome: outcome(&r),
            cold,
            warm,
            cold_wall,
            warm_wall,
            path: path_of(&r),
            error: r.as_ref().err().map(|e| e.to_string()).unwrap_or_default(),
        });
    }
    if let Some(file) = arg::<String>(&args, "--csv") {
        let mut s = String::from(
            "index,primitives,obstacles,beyond,outside,outcome,cold_ms,warm_ms,cold_wall_ms,warm_wall_ms,outer,solves,cones,planes,direct,error\n",
        );
        for r in &rows {
            let p = r.path.map_or(",,,,".to_string(), |p| {
                format!("{},{},{},{},{}", p[0], p[1], p[2], p[3], p[4])
            });
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{},\"{}\"",
                r.index,
                r.meta.primitives,
                r.meta.obstacles,
                r.meta.beyond,
                r.meta.outside,
                r.outcome,
                r.cold,
                r.warm,
                r.cold_wall,
                r.warm_wall,
                p,
                r.error.replace('"', "'")
            );
        }
        std::fs::write(&file, s).expect("the CSV file is writable");
    }
    let sorted = |f: fn(&Row) -> f64| {
        let mut v: Vec<f64> = rows.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let (cold, warm) = (sorted(|r| r.cold), sorted(|r| r.warm));
    let (cold_wall, warm_wall) = (sorted(|r| r.cold_wall), sorted(|r| r.warm_wall));
    let mut outcomes: BTreeMap<&str, usize> = BTreeMap::new();
    for r in &rows {
        *outcomes.entry(r.outcome).or_default() += 1;
    }
    let mut slow: Vec<&Row> = rows.iter().collect();
    slow.sort_by(|a, b| b.cold.total_cmp(&a.cold));
    slow.truncate((rows.len() / 100).max(1));
    let counts: Vec<Option<u64>> = if args.iter().any(|a| a == "--callgrind") {
        slow.iter().map(|r| callgrind(r.index)).collect()
    } else {
        vec![None; slow.len()]
    };
    let stats = |v: &[f64]| {
        serde_json::json!({
            "p50_ms": quantile(v, 0.5),
            "p90_ms": quantile(v, 0.9),
            "p99_ms": quantile(v, 0.99),
            "max_ms": quantile(v, 1.0),
        })
    };
    if json {
        let slowest: Vec<_> = slow
            .iter()
            .zip(&counts)
            .map(|(r, c)| {
                serde_json::json!({
                    "index": r.index,
                    "cold_ms": r.cold,
                    "warm_ms": r.warm,
                    "outcome": r.outcome,
                    "primitives": r.meta.primitives,
                    "obstacles": r.meta.obstacles,
                    "path": r.path.map(|p| serde_json::json!({
                        "outer_iterations": p[0], "solves": p[1], "cones": p[2],
                        "collision_planes": p[3], "direct_solves": p[4]})),
                    "error": r.error,
                    "instructions": c,
                })
            })
            .collect();
        let doc = serde_json::json!({
            "requests": n,
            "seed": SEED,
            "cpu": {"cold": stats(&cold), "warm": stats(&warm)},
            "wall": {"cold": stats(&cold_wall), "warm": stats(&warm_wall)},
            "outcomes": outcomes,
            "slowest_1_percent": slowest,
        });
        println!("{doc:#}");
        return;
    }
    println!("{n} requests (seed {SEED:#x})");
    for (name, v) in [
        ("cold, CPU", &cold),
        ("warm, CPU", &warm),
        ("cold, wall", &cold_wall),
        ("warm, wall", &warm_wall),
    ] {
        println!(
            "{name}: p50 {:.3} ms, p90 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            quantile(v, 0.5),
            quantile(v, 0.9),
            quantile(v, 0.99),
            quantile(v, 1.0)
        );
    }
    for (k, c) in &outcomes {
        println!("  {k}: {c}");
    }
    println!(
        "slowest 1 % (cold): index, cold ms, warm ms, outcome, primitives, obstacles, \
         outer/solves/cones/planes/direct, instructions, error"
    );
    for (r, c) in slow.iter().zip(&counts) {
        println!(
            "  {} {:.2} {:.2} {} {}p {}o {} {} {}",
            r.index,
            r.cold,
            r.warm,
            r.outcome,
            r.meta.primitives,
            r.meta.obstacles,
            r.path.map_or("-".to_string(), |p| format!(
                "{}/{}/{}/{}/{}",
                p[0], p[1], p[2], p[3], p[4]
            )),
            c.map_or("-".to_string(), |c| c.to_string()),
            r.error
        );
    }
}

/// Callgrind's instruction count of `measured` for request `i` planned cold (this executable
/// run with `--request i` under valgrind); None when valgrind is missing or fails.
fn callgrind(i: u64) -> Option<u64> {
    let exe = std::env::current_exe().ok()?;
    let out = std::env::temp_dir().join(format!("primo-latency-{}-{i}.cg", std::process::id()));
    let status = std::process::Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg("--toggle-collect=latency::measured")
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&exe)
        .args(["--request", &i.to_string()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .ok()?;
    let text = std::fs::read_to_string(&out).ok();
    let _ = std::fs::remove_file(&out);
    if !status.success() {
        return None;
    }
    text?
        .lines()
        .find_map(|l| {
            l.strip_prefix("totals: ")
                .or_else(|| l.strip_prefix("summary: "))
        })
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}
