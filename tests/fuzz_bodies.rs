//! The fuzz targets' bodies (`fuzz/bodies.rs`) as ordinary tests, bounded for CI: the scenario
//! parser over every shipped scenario and thousands of mutations of them (truncations, byte
//! flips, spliced lines, numbers replaced by NaN, inf, 0, negatives and huge values), and the
//! planner over random byte strings. A panic anywhere fails the test. The unbounded runs are
//! `cargo +nightly fuzz run <target>` in `fuzz/` (see docs/errors.md).

#[path = "../fuzz/bodies.rs"]
mod bodies;

use std::path::Path;

/// SplitMix64: a fixed, seedable source of test inputs (no dependency, same bits everywhere).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn corpus() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

const NUMBERS: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "-1",
    "1e308",
    "1e-320",
    "\"x\"",
    "[]",
    "{}",
    "9999999999999999999999",
];

fn mutate(rng: &mut Rng, text: &str) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    match rng.below(5) {
        0 => b.truncate(rng.below(b.len())),
        1 => {
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(b.len());
                b[i] = rng.next() as u8;
            }
        }
        2 => {
            // Replace one number with a hostile value.
            let lines: Vec<&str> = text.lines().collect();
            let k = rng.below(lines.len());
            let mut out = vec![];
            for (i, l) in lines.iter().enumerate() {
                if i == k {
                    if let Some(eq) = l.find('=') {
                        out.push(format!(
                            "{} = {}",
                            &l[..eq],
                            NUMBERS[rng.below(NUMBERS.len())]
                        ));
                        continue;
                    }
                }
                out.push(l.to_string());
            }
            b = out.join("\n").into_bytes();
        }
        3 => {
            // Duplicate or drop a line.
            let mut lines: Vec<&str> = text.lines().collect();
            let k = rng.below(lines.len());
            if rng.below(2) == 0 {
                lines.insert(k, lines[k]);
            } else {
                lines.remove(k);
            }
            b = lines.join("\n").into_bytes();
        }
        _ => {
            let junk = [
                "[[sequence]]\n",
                "bogus = 1\n",
                "[limits]\naccel = 0\n",
                "\u{0}",
                "=\n",
                "dt = 1e-9\n",
            ];
            let at = rng.below(b.len());
            let j = junk[rng.below(junk.len())];
            b.splice(at..at, j.bytes());
        }
    }
    b
}

#[test]
fn scenario_parser_over_the_corpus_and_its_mutations() {
    let corpus = corpus();
    assert!(corpus.len() >= 5);
    let mut rng = Rng(1);
    let mut accepted = 0;
    let n = 6000;
    for text in &corpus {
        bodies::parser(text.as_bytes());
    }
    for _ in 0..n {
        let base = &corpus[rng.below(corpus.len())];
        let input = mutate(&mut rng, base);
        bodies::parser(&input);
        accepted += primo::scenario::Scenario::from_toml("f", &String::from_utf8_lossy(&input))
            .is_ok() as usize;
    }
    // Both outcomes are exercised.
    assert!(
        accepted > n / 20 && accepted < n * 19 / 20,
        "{accepted} of {n} accepted"
    );
}

/// The planner over random byte strings. A slow request is bounded by work, not by the clock:
/// every optimisation stays within its budgets (`max_outer`, `max_solves`), and one that runs
/// out of them says so with the budget's figures.
#[test]
fn planner_over_random_bytes() {
    let mut rng = Rng(2);
    let n = 5000;
    let (mut plans, mut optimised, mut out_of_budget, mut most_solves) = (0, 0, 0, 0);
    for _i in 0..n {
        let len = rng.below(120);
        let data: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        let sc = bodies::request(&mut bodies::Bytes::new(&data));
        if std::env::var_os("PRIMO_FUZZ_TRACE").is_some() {
            eprintln!("request {_i}:\n{}", sc.to_toml());
        }
        let o = bodies::plan_all(&sc);
        plans += bodies::count_ok(&o);
        let (max_outer, max_solves) = (sc.optimiser.max_outer, sc.optimiser.max_solves);
        match &o.optimised {
            Some(Ok(p)) => {
                let r = p
                    .optimiser
                    .as_ref()
                    .expect("an optimised plan has a report");
                assert!(
                    r.outer_iterations >= 1
                        && r.outer_iterations <= max_outer
                        && r.solves >= 1
                        && r.solves <= max_solves
                        && r.direct_solves <= r.solves,
                    "work beyond the budget ({max_outer} outer, {max_solves} solves): {r:?}\n{}",
                    sc.to_toml()
                );
                optimised += 1;
                most_solves = most_solves.max(r.solves);
            }
            Some(Err(e)) if e.contains("work budget") => {
                // "... optimiser.max_solves = N (S solves in K outer iterations) ..."
                let figures: Vec<usize> = e
                    .split(|c: char| !c.is_ascii_digit())
                    .filter_map(|w| w.parse().ok())
                    .collect();
                let [limit, solves, outer] = figures[..3] else {
                    panic!("{e}")
                };
                if e.contains("optimiser.max_solves") {
                    assert!(
                        limit == max_solves && solves == limit && outer <= max_outer,
                        "{e}"
                    );
                } else {
                    assert!(e.contains("optimiser.max_outer"), "{e}");
                    assert!(
                        limit == max_outer && outer == limit && solves <= max_solves,
                        "{e}"
                    );
                }
                out_of_budget += 1;
            }
            _ => {}
        }
    }
    eprintln!(
        "{n} requests: {plans} plans, {optimised} optimised (at most {most_solves} solves), {out_of_budget} out of budget"
    );
    assert!(plans > n / 4, "only {plans} plans from {n} requests");
}
