//! The bodies of the fuzz targets, shared by `fuzz/fuzz_targets/*.rs` (cargo fuzz) and by the
//! bounded run in `tests/fuzz_bodies.rs` (ordinary tests over the corpus and random bytes).
//! Each body panics only when primo breaks a promise: a panic inside primo, a non-finite
//! sample, an optimised plan the independent checks reject, or a parse that does not
//! round-trip.
#![allow(dead_code)]

use primo::model::library::Library;
use primo::plan::optimise::TimeLimit;
use primo::plan::{self, JoinMode, Plan};
use primo::scenario::{
    Limits, Obstacle, Scenario, SequenceEntry, ShapeParams, Side, StartState, Vehicle,
};
use std::sync::OnceLock;

/// The shipped library, loaded once.
pub fn library() -> &'static Library {
    static LIB: OnceLock<Library> = OnceLock::new();
    LIB.get_or_init(|| {
        // The crate root, or fuzz/ below it.
        let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = [here.join("library"), here.join("../library")]
            .into_iter()
            .find(|d| d.is_dir())
            .expect("the shipped library directory");
        Library::load(&dir).expect("the shipped library loads")
    })
}

/// Reads numbers and choices from fuzz bytes; past the end every byte reads 0x80 (a plain
/// mid-range value).
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

/// Values that break naive code.
const SPECIAL: [f64; 12] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    -1.0,
    1e300,
    -1e300,
    1e-300,
    f64::MIN_POSITIVE,
    f64::EPSILON,
    1e9,
];

impl<'a> Bytes<'a> {
    /// Reads from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, pos: 0 }
    }

    /// One byte.
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0x80);
        self.pos += 1;
        b
    }

    fn u16(&mut self) -> u16 {
        u16::from(self.u8()) << 8 | u16::from(self.u8())
    }

    /// A choice among `n` (n > 0).
    pub fn pick(&mut self, n: usize) -> usize {
        self.u8() as usize % n
    }

    /// Mostly a number in `[lo, hi]`; one time in 32 a special value (NaN, infinities, zero,
    /// negative, huge, tiny).
    pub fn num(&mut self, lo: f64, hi: f64) -> f64 {
        let sel = self.u8();
        if sel < 8 {
            return SPECIAL[sel as usize % SPECIAL.len()];
        }
        if sel == 8 {
            // A raw bit pattern.
            let mut b = [0u8; 8];
            for x in &mut b {
                *x = self.u8();
            }
            return f64::from_le_bytes(b);
        }
        lo + (hi - lo) * f64::from(self.u16()) / 65535.0
    }

    /// A number in `[lo, hi]`, never special.
    pub fn plain(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * f64::from(self.u16()) / 65535.0
    }
}

/// A request built in code from fuzz bytes: mostly plausible (shipped types, targets ahead
/// along the heading, limits a car keeps), with malformed values mixed in at every field.
pub fn request(b: &mut Bytes) -> Scenario {
    let ids: Vec<&String> = library().types.keys().collect();
    let heading = b.num(-3.2, 3.2);
    let start = StartState::new(
        [b.num(-100.0, 100.0), b.num(-100.0, 100.0)],
        heading,
        b.num(0.0, 30.0),
    );
    let n = 1 + b.pick(3);
    let mut seq = vec![];
    let (mut px, mut py) = (start.x, start.y);
    for _ in 0..n {
        let primitive = match b.pick(16) {
            0 => String::new(),
            1 => "no_such_type".into(),
            k => ids[k % ids.len()].clone(),
        };
        let duration = b.num(0.5, 8.0);
        let (ahead, side) = (b.num(-5.0, 90.0), b.num(-10.0, 10.0));
        let h = if heading.is_finite() { heading } else { 0.0 };
        let target = [
            px + ahead * h.cos() - side * h.sin(),
            py + ahead * h.sin() + side * h.cos(),
        ];
        (px, py) = (target[0], target[1]);
        let s = match b.pick(8) {
            0 => {
                let j = b.pick(7);
                Some(ShapeParams::new(
                    (0..j).map(|_| b.num(-2.0, 2.0)).collect(),
                    (0..j).map(|_| b.num(-2.0, 2.0)).collect(),
                ))
            }
            _ => None,
        };
        let mut entry = SequenceEntry::new(primitive, duration, target);
        entry.s = s;
        seq.push(entry);
    }
    let mut sc = Scenario::new(start, seq);
    if b.pick(8) == 0 {
        sc.dt = b.num(0.01, 0.5);
    }
    if b.pick(4) == 0 {
        sc.vehicle = Vehicle::new(b.num(1.0, 10.0), b.num(0.5, 3.0)).with_margin(b.num(0.0, 1.0));
    }
    if b.pick(2) == 0 {
        let opt = |b: &mut Bytes, lo: f64, hi: f64| (b.pick(3) == 0).then(|| b.num(lo, hi));
        // Drawn in this order: accel, lon, lat, jerk.
        let mut l = Limits::accel(b.num(0.5, 8.0));
        l.lon = opt(b, 0.5, 6.0);
        l.lat = opt(b, 0.5, 6.0);
        l.jerk = opt(b, 1.0, 20.0);
        sc.limits = Some(l);
    }
    if b.pick(8) == 0 {
        sc.planner.gate_delay = Some(b.num(0.0, 10.0));
    }
    if b.pick(6) == 0 {
        let o = &mut sc.optimiser;
        match b.pick(7) {
            0 => o.target = b.num(1e-9, 1e3),
            1 => o.prior = b.num(1e-12, 1.0),
            2 => o.goal = b.num(1e-12, 1.0),
            3 => o.time_limit = time_limit(b),
            4 => o.margin = b.num(0.5, 1.0),
            5 => o.max_outer = b.pick(30),
            _ => o.max_solves = b.pick(30),
        }
    }
    for i in 0..b.pick(4) {
        let id = format!("o{i}");
        let c = [px - b.num(0.0, 80.0), py + b.num(-8.0, 8.0)];
        let obstacle = match b.pick(4) {
            0 => {
                Obstacle::oriented_box(id, c, [b.num(0.5, 6.0), b.num(0.5, 3.0)], b.num(-3.2, 3.2))
            }
            1 => Obstacle::circle(id, c, b.num(0.2, 3.0)),
            2 => Obstacle::polygon(
                id,
                (0..3 + b.pick(3))
                    .map(|k| {
                        let a = k as f64 * 1.9;
                        let r = b.num(0.5, 3.0);
                        [c[0] + r * a.cos(), c[1] + r * a.sin()]
                    })
                    .collect(),
            ),
            _ => Obstacle::polyline(
                id,
                vec![
                    [start.x - 50.0, c[1]],
                    [px + b.num(0.0, 100.0), c[1] + b.num(-1.0, 1.0)],
                ],
                if b.pick(2) == 0 {
                    Side::Left
                } else {
                    Side::Right
                },
                if b.pick(2) == 0 {
                    None
                } else {
                    Some(b.num(0.5, 10.0))
                },
            ),
        };
        sc.obstacles.push(obstacle);
    }
    sc
}

/// A wall-clock deadline whose effect does not depend on the machine's speed or load: off,
/// one that always trips (1 ns, less than any optimisation's set-up before its first solve)
/// or one validation rejects (NaN, infinite, zero, negative, over 3600 s). The tiny valid
/// values of `SPECIAL` (1e-300, the smallest normal, epsilon) always trip too.
fn time_limit(b: &mut Bytes) -> TimeLimit {
    match b.pick(4) {
        0 => TimeLimit::Off,
        1 => TimeLimit::Seconds(1e-9),
        2 => TimeLimit::Seconds(SPECIAL[b.pick(SPECIAL.len())]),
        _ => TimeLimit::Seconds(b.plain(3600.5, 1e6)),
    }
}

/// What planning one request gave, for the checks and for comparing two runs.
#[derive(Debug, PartialEq)]
pub struct Outcome {
    /// The proposed joining (or its error message).
    pub proposed: Result<Plan, String>,
    /// The simple joining.
    pub simple: Result<Plan, String>,
    /// The optimised plan, when the request has limits.
    pub optimised: Option<Result<Plan, String>>,
}

/// Whether an outcome is a plan.
pub fn count_ok(o: &Outcome) -> usize {
    [Some(&o.proposed), Some(&o.simple), o.optimised.as_ref()]
        .into_iter()
        .flatten()
        .filter(|r| r.is_ok())
        .count()
}

/// Checks one plan of `sc`: finite samples, the reported figures equal to an independent
/// recomputation from the positions, and (for an optimised plan) compliance and no contact.
pub fn check_plan(sc: &Scenario, p: &Plan) {
    assert!(!p.samples.is_empty(), "a plan has samples");
    for s in &p.samples {
        assert!(
            s.values().iter().all(|v| v.is_finite()),
            "non-finite sample {s:?} in a plan of {}",
            sc.to_toml()
        );
    }
    let v0 = [
        sc.start.speed * sc.start.heading.cos(),
        sc.start.speed * sc.start.heading.sin(),
    ];
    let pts = p.points();
    let world =
        primo::plan::collision::World::new(sc).expect("a planned scenario builds its world");
    let contact = world.first_contact(&p.poses());
    if let Some(l) = &sc.limits {
        let c = plan::compliance(&pts, sc.dt, v0, sc.start.heading, l);
        assert_eq!(
            p.compliance.as_ref().map(|c| c.compliant),
            Some(c.compliant),
            "reported compliance differs from the checker's"
        );
        if p.join == JoinMode::Optimised {
            assert!(
                c.compliant,
                "an optimised plan breaks the limits: {:?}\n{}",
                c.violations,
                sc.to_toml()
            );
        }
    }
    assert_eq!(p.collision.is_some(), contact.is_some(), "reported contact");
    if p.join == JoinMode::Optimised {
        assert!(
            contact.is_none(),
            "an optimised plan touches {contact:?}\n{}",
            sc.to_toml()
        );
    }
}

/// Plans `sc` every way it can be planned and checks every plan.
pub fn plan_all(sc: &Scenario) -> Outcome {
    let lib = library();
    let run = |mode| plan::plan(sc, lib, mode).map_err(|e| e.to_string());
    let proposed = run(JoinMode::Proposed);
    let simple = run(JoinMode::Simple);
    let optimised = sc.limits.map(|_| {
        plan::plan_optimised(sc, lib)
            .map(|(p, _)| p)
            .map_err(|e| e.to_string())
    });
    for r in [Some(&proposed), Some(&simple), optimised.as_ref()]
        .into_iter()
        .flatten()
    {
        match r {
            Ok(p) => check_plan(sc, p),
            Err(msg) => assert!(!msg.is_empty(), "an error says what is wrong"),
        }
    }
    Outcome {
        proposed,
        simple,
        optimised,
    }
}

/// The planner target: a request from bytes, planned every way.
pub fn planner(data: &[u8]) -> Outcome {
    plan_all(&request(&mut Bytes::new(data)))
}

/// The scenario parser target: any text; a scenario it accepts writes and reads back equal,
/// and its error (if any) names the file.
pub fn parser(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    match Scenario::from_toml("fuzz.toml", &text) {
        Ok(sc) => {
            let again = Scenario::from_toml("again.toml", &sc.to_toml())
                .expect("a scenario primo accepts reads back");
            assert_eq!(again, sc, "a scenario round-trips through TOML");
        }
        Err(e) => assert!(e.to_string().starts_with("fuzz.toml"), "{e}"),
    }
}
