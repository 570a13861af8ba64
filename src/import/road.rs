//! Lanelets (the road network of NGSIM's and CommonRoad's scenarios) and the road boundaries
//! made from them. A lanelet bound is a road boundary where the lanelet has no same-direction
//! neighbour on that side: lines between lanes of one direction are not obstacles. Only the
//! road the ego vehicle uses counts (the lanelets that hold its recorded path, start or goal,
//! their predecessors and successors, and their same-direction neighbours): the bounds of a
//! crossing road at an intersection are lines a turning vehicle crosses legally.

use crate::scenario::{Obstacle, Side};

/// How far the non-free side of an imported road boundary reaches, m: a lane's width, so that
/// a footprint wholly across the line still collides, while the lanes of another road beyond
/// it (a curved boundary seen from far away, an intersection) do not.
pub const BOUNDARY_DEPTH: f64 = 3.5;

/// One lanelet: its bounds along the driving direction and its neighbours.
#[derive(Clone, Debug, PartialEq)]
pub struct Lanelet {
    /// The lanelet's id.
    pub id: i64,
    /// Left bound, in the driving direction, m.
    pub left: Vec<[f64; 2]>,
    /// Right bound, m.
    pub right: Vec<[f64; 2]>,
    /// The same-direction neighbour on the left.
    pub left_same: Option<i64>,
    /// The same-direction neighbour on the right.
    pub right_same: Option<i64>,
    /// The opposite-direction neighbours the map declares (CommonRoad's `adjacentLeft` /
    /// `adjacentRight` with `drivingDir="opposite"`: the lanes across a two-way road's centre
    /// line); empty where the map declares none (NGSIM's lanelets).
    pub oncoming: Vec<i64>,
    /// Successor lanelets.
    pub successors: Vec<i64>,
    /// Predecessor lanelets.
    pub predecessors: Vec<i64>,
}

impl Lanelet {
    /// Whether `p` lies inside the lanelet's outline, the left bound then the right bound
    /// backwards (even-odd rule).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let (nl, n) = (self.left.len(), self.left.len() + self.right.len());
        if n < 3 {
            return false;
        }
        let at = |i: usize| {
            if i < nl {
                self.left[i]
            } else {
                self.right[n - 1 - i]
            }
        };
        let mut inside = false;
        for i in 0..n {
            let (a, b) = (at(i), at((i + 1) % n));
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The direction of the centre line near `p`, rad.
    pub fn direction_at(&self, p: [f64; 2]) -> f64 {
        let c = self.centre();
        let d = |m: usize| {
            let (a, b) = (c[m], c[m + 1]);
            let q = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            (q[0] - p[0]).hypot(q[1] - p[1])
        };
        let j = (0..c.len() - 1)
            .min_by(|a, b| d(*a).total_cmp(&d(*b)))
            .unwrap_or(0);
        (c[j + 1][1] - c[j][1]).atan2(c[j + 1][0] - c[j][0])
    }

    /// The centre line: midpoints of the bounds resampled at 21 equal fractions of their
    /// lengths.
    pub fn centre(&self) -> Vec<[f64; 2]> {
        let (l, r) = (resample(&self.left, 21), resample(&self.right, 21));
        l.iter()
            .zip(&r)
            .map(|(a, b)| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0])
            .collect()
    }
}

/// Sets `left_same` / `right_same` of every lanelet from an unordered list of its
/// same-direction neighbours (`neighbours[i]` for `lanelets[i]`, as the NGSIM lanelet file gives
/// them): a neighbour is on the left where its centre line's middle lies left of the lanelet's
/// centre line at the nearest point.
pub fn assign_sides(lanelets: &mut [Lanelet], neighbours: &[Vec<i64>]) {
    let centres: Vec<Vec<[f64; 2]>> = lanelets.iter().map(|l| l.centre()).collect();
    for i in 0..lanelets.len() {
        for n in &neighbours[i] {
            let Some(k) = lanelets.iter().position(|l| l.id == *n) else {
                continue;
            };
            let (c, q) = (&centres[i], centres[k][centres[k].len() / 2]);
            let j = (0..c.len() - 1)
                .min_by(|a, b| {
                    let d = |m: usize| (c[m][0] - q[0]).hypot(c[m][1] - q[1]);
                    d(*a).total_cmp(&d(*b))
                })
                .unwrap_or(0);
            let d = [c[j + 1][0] - c[j][0], c[j + 1][1] - c[j][1]];
            let cross = d[0] * (q[1] - c[j][1]) - d[1] * (q[0] - c[j][0]);
            if cross > 0.0 {
                lanelets[i].left_same = Some(*n);
            } else {
                lanelets[i].right_same = Some(*n);
            }
        }
    }
}

/// Largest distance of a dropped point from the simplified polyline, m.
const SIMPLIFY_TOLERANCE: f64 = 0.01;

/// A polyline without the points that lie within [`SIMPLIFY_TOLERANCE`] of the segment between
/// their kept neighbours (the probes' resampling adds many on straight bounds).
fn simplified(p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = vec![];
    for (k, q) in p.iter().enumerate() {
        if out.is_empty() || k + 1 == p.len() {
            out.push(*q);
            continue;
        }
        // Keep q when skipping it would move any point since the last kept one off the line.
        let a = *out.last().unwrap();
        let c = p[k + 1];
        let d = [c[0] - a[0], c[1] - a[1]];
        let len = d[0].hypot(d[1]);
        let start = p.iter().position(|x| *x == a).unwrap_or(0);
        let off = |x: &[f64; 2]| {
            if len == 0.0 {
                (x[0] - a[0]).hypot(x[1] - a[1])
            } else {
                (d[0] * (x[1] - a[1]) - d[1] * (x[0] - a[0])).abs() / len
            }
        };
        if p[start..=k].iter().any(|x| off(x) > SIMPLIFY_TOLERANCE) {
            out.push(*q);
        }
    }
    out
}

/// `n` points at equal fractions of a polyline's length.
fn resample(p: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if p.len() < 2 {
        return vec![p.first().copied().unwrap_or([0.0, 0.0]); n];
    }
    let mut cum = vec![0.0];
    for w in p.windows(2) {
        cum.push(cum.last().unwrap() + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
    }
    let total = *cum.last().unwrap();
    (0..n)
        .map(|i| {
            let s = total * i as f64 / (n - 1) as f64;
            let k = cum.partition_point(|c| *c < s).clamp(1, p.len() - 1);
            let seg = cum[k] - cum[k - 1];
            let w = if seg > 0.0 {
                (s - cum[k - 1]) / seg
            } else {
                0.0
            };
            [
                p[k - 1][0] + w * (p[k][0] - p[k - 1][0]),
                p[k - 1][1] + w * (p[k][1] - p[k - 1][1]),
            ]
        })
        .collect()
}

/// Largest difference between a vehicle's heading and a lanelet's direction for the vehicle to
/// drive on it, rad (45 degrees): where lanelets of several directions overlap (an
/// intersection), a vehicle drives on those going its way.
pub const ON_LANELET: f64 = std::f64::consts::FRAC_PI_4;

/// The road of the poses `(x, y, heading)`: the lanelets that hold any of them going their way
/// (and the `extra` ids), then twice their predecessors and successors and the closure over
/// same-direction neighbours; indices into `lanelets`, in lanelet order.
pub fn road_of(lanelets: &[Lanelet], poses: &[[f64; 3]], extra: &[i64]) -> Vec<usize> {
    let index = |id: i64| lanelets.iter().position(|l| l.id == id);
    let mut used = vec![false; lanelets.len()];
    for (i, l) in lanelets.iter().enumerate() {
        let on = |p: &[f64; 3]| {
            l.contains([p[0], p[1]]) && {
                let d = l.direction_at([p[0], p[1]]) - p[2];
                d.sin().atan2(d.cos()).abs() <= ON_LANELET
            }
        };
        if extra.contains(&l.id) || poses.iter().any(on) {
            used[i] = true;
        }
    }
    // Twice: the predecessors and successors of what is used, then its same-direction
    // neighbours (so that a lane joining a neighbour's successor, such as an on-ramp, closes
    // the road's edge).
    for _ in 0..2 {
        let before = used.clone();
        for (i, l) in lanelets.iter().enumerate() {
            if before[i] {
                for id in l.successors.iter().chain(&l.predecessors) {
                    if let Some(k) = index(*id) {
                        used[k] = true;
                    }
                }
            }
        }
        loop {
            let mut grew = false;
            for i in 0..lanelets.len() {
                if !used[i] {
                    continue;
                }
                for id in [lanelets[i].left_same, lanelets[i].right_same]
                    .into_iter()
                    .flatten()
                {
                    if let Some(k) = index(id) {
                        if !used[k] {
                            used[k] = true;
                            grew = true;
                        }
                    }
                }
            }
            if !grew {
                break;
            }
        }
    }
    (0..lanelets.len()).filter(|i| used[*i]).collect()
}

/// [`road_of`], and then every lanelet ahead: the successors of the road and their
/// same-direction neighbours, until nothing is added (a CommonRoad planning problem may be
/// planned anywhere its vehicle can get to, and CommonRoad's own road boundary is the outline
/// of the whole lanelet network; two rounds of successors, as [`road_of`] takes, end the road
/// within a few lanelets of the start).
pub fn road_ahead(lanelets: &[Lanelet], poses: &[[f64; 3]], extra: &[i64]) -> Vec<usize> {
    let index = |id: i64| lanelets.iter().position(|l| l.id == id);
    let mut used = vec![false; lanelets.len()];
    for i in road_of(lanelets, poses, extra) {
        used[i] = true;
    }
    loop {
        let mut grew = false;
        for i in 0..lanelets.len() {
            if !used[i] {
                continue;
            }
            let l = &lanelets[i];
            for id in l
                .successors
                .iter()
                .copied()
                .chain(l.left_same)
                .chain(l.right_same)
            {
                if let Some(k) = index(id) {
                    if !used[k] {
                        used[k] = true;
                        grew = true;
                    }
                }
            }
        }
        if !grew {
            break;
        }
    }
    (0..lanelets.len()).filter(|i| used[*i]).collect()
}

/// Spacing of the probes along a bound, m.
pub const PROBE_STEP: f64 = 1.0;

/// The shortest boundary piece kept, m: shorter ones are gaps in the lanelet map (corners of
/// an intersection, where no lanelet covers the probe), not road edges.
pub const MIN_PIECE: f64 = 5.0;

/// How far beyond a bound a probe looks, m.
pub const PROBE_OUT: f64 = 1.0;

/// The step of the probes that find how deep a boundary's strip may reach before it meets road
/// beyond (between [`PROBE_OUT`] and [`BOUNDARY_DEPTH`]), m.
pub const DEPTH_STEP: f64 = 0.25;

/// The most probes along one bound or segment (a bound of absurd length is the map's error).
pub const MAX_PROBES: usize = 100_000;

/// Which lanelets beyond a bound make it a road edge although they are road.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Oncoming {
    /// Every lanelet going the opposite way (within an eighth of a turn of it): for maps that
    /// declare no opposite-direction neighbours (NGSIM's lanelets).
    ByDirection,
    /// Only the opposite-direction neighbours the lanelet declares, or that declare it
    /// ([`Lanelet::oncoming`]: the other side of a two-way road's centre line). Elsewhere an oncoming lanelet beyond a
    /// bound is road, as in CommonRoad's own road boundary (the outline of the union of every
    /// lanelet): the inner bound of a left turn across an intersection borders the oncoming
    /// lanes there, and is not an edge.
    Declared,
}

/// The road boundaries of the lanelets `road` (indices): each bound without a same-direction
/// neighbour on its side, as polylines whose free side faces the lanelet, where the road ends
/// there. A bound is probed every [`PROBE_STEP`] at [`PROBE_OUT`] beyond it: where the probe
/// lies in another lanelet (an intersection, a merging lane) the ground beyond is road and that
/// piece is no boundary, unless that lanelet is oncoming by the rule `oncoming`; where it lies
/// in no lanelet, it is. Pieces shorter than [`MIN_PIECE`] are dropped. A piece's strip is
/// [`BOUNDARY_DEPTH`] deep, or, where road lies closer beyond any of its probes (probed every
/// [`DEPTH_STEP`] outwards), as deep as the least free distance over the whole piece: a lane
/// past a narrow band that no lanelet covers is road, not boundary (the band itself is one of
/// [`gaps`]' pieces).
pub fn boundaries(lanelets: &[Lanelet], road: &[usize], oncoming: Oncoming) -> Vec<Obstacle> {
    let mut out = vec![];
    // Most probes lie in no lanelet's bounding box.
    let boxes = bounding_boxes(lanelets);
    for &i in road {
        let l = &lanelets[i];
        for (bound, neighbour, side, free_side, outward) in [
            (&l.left, l.left_same, "left", Side::Right, 1.0),
            (&l.right, l.right_same, "right", Side::Left, -1.0),
        ] {
            if neighbour.is_some() || bound.len() < 2 {
                continue;
            }
            let length: f64 = bound
                .windows(2)
                .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                .sum();
            // At most MAX_PROBES probes (a bound of absurd length is the map's error, which
            // the scenario's validation names).
            let n = ((length / PROBE_STEP).ceil().min(MAX_PROBES as f64) as usize).max(1) + 1;
            let pts = resample(bound, n);
            // Whether the ground at `q` beyond this bound is road (another lanelet that is not
            // oncoming by the rule `oncoming`; its bounding box first).
            let road_at = |q: [f64; 2], dir: f64| {
                lanelets.iter().zip(&boxes).enumerate().any(|(m, (o, bx))| {
                    m != i
                        && q[0] >= bx[0]
                        && q[0] <= bx[2]
                        && q[1] >= bx[1]
                        && q[1] <= bx[3]
                        && o.contains(q)
                        && match oncoming {
                            Oncoming::ByDirection => {
                                let diff = o.direction_at(q) - dir;
                                diff.sin().atan2(diff.cos()).abs() < 0.75 * std::f64::consts::PI
                            }
                            Oncoming::Declared => {
                                !l.oncoming.contains(&o.id) && !o.oncoming.contains(&l.id)
                            }
                        }
                })
            };
            // Probe `k`'s direction along the bound and its point `r` beyond it (left normal
            // times the side's sign); None where two probes coincide.
            let probe = |k: usize| {
                let (a, b) = (pts[k.saturating_sub(1)], pts[(k + 1).min(n - 1)]);
                let d = [b[0] - a[0], b[1] - a[1]];
                let len = d[0].hypot(d[1]);
                let pk = pts[k];
                (len > 0.0).then(|| {
                    let dir = d[1].atan2(d[0]);
                    let at = move |r: f64| {
                        [
                            pk[0] - outward * r * d[1] / len,
                            pk[1] + outward * r * d[0] / len,
                        ]
                    };
                    (dir, at)
                })
            };
            // An edge where the ground PROBE_OUT beyond is no road.
            let edge: Vec<bool> = (0..n)
                .map(|k| probe(k).is_none_or(|(dir, at)| !road_at(at(PROBE_OUT), dir)))
                .collect();
            // How deep an edge probe's strip may reach before it meets road (at most
            // BOUNDARY_DEPTH, probed every DEPTH_STEP beyond PROBE_OUT).
            let free = |k: usize| -> f64 {
                let Some((dir, at)) = probe(k) else {
                    return BOUNDARY_DEPTH;
                };
                let steps = ((BOUNDARY_DEPTH - PROBE_OUT) / DEPTH_STEP).ceil() as usize;
                let mut reach = PROBE_OUT;
                for j in 1..=steps {
                    let r = (PROBE_OUT + j as f64 * DEPTH_STEP).min(BOUNDARY_DEPTH);
                    if road_at(at(r), dir) {
                        break;
                    }
                    reach = r;
                }
                reach
            };
            // Runs of edge probes (a piece is its run's probes).
            let mut k = 0;
            let mut piece = 0;
            while k < n {
                if !edge[k] {
                    k += 1;
                    continue;
                }
                let start = k;
                while k < n && edge[k] {
                    k += 1;
                }
                let points = simplified(&pts[start..k]);
                if (k - start - 1) as f64 * length / (n - 1) as f64 >= MIN_PIECE {
                    piece += 1;
                    // The strip stops short of the road beyond (another lane past a
                    // narrow uncovered band, which `gaps` covers): it must not cover road.
                    let mut depth = BOUNDARY_DEPTH;
                    for q in start..k {
                        depth = depth.min(free(q));
                        if depth <= PROBE_OUT {
                            break;
                        }
                    }
                    out.push(Obstacle::polyline(
                        format!("lanelet {} {side} bound {piece}", l.id),
                        points,
                        free_side,
                        Some(depth),
                    ));
                }
            }
        }
    }
    out
}

/// Each lanelet's bounding box `[x_min, y_min, x_max, y_max]` over both its bounds, so that
/// a point is tested only against the lanelets near it.
fn bounding_boxes(lanelets: &[Lanelet]) -> Vec<[f64; 4]> {
    lanelets
        .iter()
        .map(|l| {
            l.left.iter().chain(&l.right).fold(
                [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ],
                |b, p| {
                    [
                        b[0].min(p[0]),
                        b[1].min(p[1]),
                        b[2].max(p[0]),
                        b[3].max(p[1]),
                    ]
                },
            )
        })
        .collect()
}

/// Spacing of the samples along a bound where [`gaps`] looks for a gap, m.
pub const GAP_STEP: f64 = 0.5;

/// The narrowest gap [`gaps`] sees, m: bounds this close are one line.
pub const GAP_MIN: f64 = 1e-4;

/// The average width a merged piece of [`gaps`] may add to the strip it covers, m.
pub const GAP_SLACK: f64 = 0.01;

/// The longest merged piece of [`gaps`], m.
pub const GAP_PIECE: f64 = 20.0;

/// A change of a strip's width between two samples of [`gaps`], m, above which samples are
/// added between them.
pub const GAP_JUMP: f64 = 0.01;

/// The closest samples [`gaps`] adds where a strip's width jumps, m.
pub const GAP_FINE: f64 = 0.01;

/// How far inside a line [`gaps`] probes its two ends, m.
const CORNER: f64 = 1e-3;

/// The gaps between lanelets of `road` (indices) and the ground beside them that the map
/// does not join, and the ends of the mapped road. Along a bound without a same-direction
/// neighbour that has other lanelets beyond it within [`PROBE_OUT`] (so that [`boundaries`]
/// calls it no edge, unless the lanelet beyond is a declared oncoming one) but not right at it, the strip between the bound and the nearest lanelet
/// beyond is no lanelet's ground; so is the strip between a lanelet's start or end edge and the
/// lanelet before or after it, and where none lies within [`PROBE_OUT`] the edge is an end of
/// the road. CommonRoad's road boundary (the complement of the union of every lanelet) has such
/// strips, a few millimetres wide where a ramp's bound misses the lane it joins, a wedge where
/// two lanelets part, a band where consecutive lanelets do not meet, and its checker calls a
/// footprint on one a collision; so they are obstacles here too, as static convex pieces
/// (samples [`GAP_STEP`] apart, the width found by bisection to [`GAP_MIN`], at a road end
/// [`PROBE_OUT`] deep; consecutive pieces merged into their convex hull where it adds at most
/// [`GAP_SLACK`] of width on average, up to [`GAP_PIECE`] long).
pub fn gaps(lanelets: &[Lanelet], road: &[usize]) -> Vec<Obstacle> {
    let boxes = bounding_boxes(lanelets);
    let covered = |i: usize, q: [f64; 2]| {
        lanelets.iter().enumerate().any(|(m, o)| {
            let b = boxes[m];
            m != i && q[0] >= b[0] && q[0] <= b[2] && q[1] >= b[1] && q[1] <= b[3] && o.contains(q)
        })
    };
    let at = |b: [f64; 2], n: [f64; 2], s: f64| [b[0] + s * n[0], b[1] + s * n[1]];
    let mut out = vec![];
    for &i in road {
        let l = &lanelets[i];
        let (Some(&l0), Some(&r0), Some(&l1), Some(&r1)) = (
            l.left.first(),
            l.right.first(),
            l.left.last(),
            l.right.last(),
        ) else {
            continue;
        };
        // Each line with the lanelet on its right (the outward normal is its left one), and
        // whether ground beyond it without any lanelet is a road end for this function.
        let mut lines: Vec<(Vec<[f64; 2]>, String, bool)> = vec![];
        if l.left_same.is_none() {
            lines.push((l.left.clone(), "left bound".into(), false));
        }
        if l.right_same.is_none() {
            lines.push((
                l.right.iter().rev().copied().collect(),
                "right bound".into(),
                false,
            ));
        }
        lines.push((vec![r0, l0], "start".into(), true));
        lines.push((vec![l1, r1], "end".into(), true));
        for (line, name, ends) in lines {
            // Samples at most GAP_STEP apart, the line's own points among them, each with
            // the outward normal of its segment.
            let mut samples: Vec<([f64; 2], [f64; 2])> = vec![];
            for w in line.windows(2) {
                let d = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
                let len = d[0].hypot(d[1]);
                if len == 0.0 || !len.is_finite() {
                    continue;
                }
                let n = [-d[1] / len, d[0] / len];
                let k = ((len / GAP_STEP).ceil().min(MAX_PROBES as f64) as usize).max(1);
                for j in 0..=k {
                    let f = j as f64 / k as f64;
                    samples.push(([w[0][0] + f * d[0], w[0][1] + f * d[1]], n));
                }
            }
            // The line's two ends a millimetre inside it: probed from a corner, a point just
            // beyond lies on the next lanelet's bound, neither in it nor out.
            let nudge = |s: &mut ([f64; 2], [f64; 2]), towards: [f64; 2]| {
                let d = [towards[0] - s.0[0], towards[1] - s.0[1]];
                let len = d[0].hypot(d[1]);
                if len > 2.0 * CORNER {
                    s.0 = [s.0[0] + CORNER * d[0] / len, s.0[1] + CORNER * d[1] / len];
                }
            };
            if samples.len() >= 2 {
                let (second, last_but_one) = (samples[1].0, samples[samples.len() - 2].0);
                nudge(&mut samples[0], second);
                let m = samples.len() - 1;
                nudge(&mut samples[m], last_but_one);
            }
            // The strip's width at a sample (0: a lanelet lies right beyond the line).
            let width = |b: [f64; 2], n: [f64; 2]| -> f64 {
                if covered(i, at(b, n, GAP_MIN)) {
                    return 0.0;
                }
                if !covered(i, at(b, n, PROBE_OUT)) {
                    // An end of the road: a strip PROBE_OUT deep (the side bounds' edges are
                    // `boundaries`' own).
                    return if ends { PROBE_OUT } else { 0.0 };
                }
                let (mut lo, mut hi) = (GAP_MIN, PROBE_OUT);
                while hi - lo > GAP_MIN {
                    let mid = 0.5 * (lo + hi);
                    if covered(i, at(b, n, mid)) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                hi
            };
            // Where the width jumps between two samples (a lanelet beyond begins or ends), more
            // samples between them, halving down to GAP_FINE apart: a piece's straight outer
            // edge across the jump would cut into that lanelet.
            let mut strip: Vec<([f64; 2], [f64; 2], f64)> = vec![];
            for &(b, n) in &samples {
                let next = (b, n, width(b, n));
                if let Some(&last) = strip.last() {
                    let mut todo = vec![(last, next)];
                    let mut between = vec![];
                    while let Some((a, c)) = todo.pop() {
                        if (a.2 - c.2).abs() <= GAP_JUMP
                            || (c.0[0] - a.0[0]).hypot(c.0[1] - a.0[1]) <= GAP_FINE
                        {
                            continue;
                        }
                        let m = [(a.0[0] + c.0[0]) / 2.0, (a.0[1] + c.0[1]) / 2.0];
                        let mid = (m, a.1, width(m, a.1));
                        between.push(mid);
                        todo.push((a, mid));
                        todo.push((mid, c));
                    }
                    // In order along the line (all lie on the segment from `last` to `next`).
                    let along = |q: &([f64; 2], [f64; 2], f64)| {
                        (q.0[0] - last.0[0]) * (next.0[0] - last.0[0])
                            + (q.0[1] - last.0[1]) * (next.0[1] - last.0[1])
                    };
                    between.sort_by(|p, q| along(p).total_cmp(&along(q)));
                    strip.extend(between);
                }
                strip.push(next);
            }
            // The area of the convex hull of some points, m^2.
            let area_of =
                |p: &[[f64; 2]]| crate::scenario::goal::polygon_area(&convex_hull(p)).abs() / 2.0;
            // Consecutive pieces merged while their hull adds at most GAP_SLACK of width on
            // average and spans at most GAP_PIECE.
            let mut piece = 0;
            let mut run: (Vec<[f64; 2]>, f64, f64) = (vec![], 0.0, 0.0);
            let mut flush = |run: &mut (Vec<[f64; 2]>, f64, f64), out: &mut Vec<Obstacle>| {
                let hull = convex_hull(&run.0);
                if hull.len() >= 3 {
                    piece += 1;
                    out.push(Obstacle::polygon(
                        format!("gap beyond lanelet {} {name} {piece}", l.id),
                        hull,
                    ));
                }
                *run = (vec![], 0.0, 0.0);
            };
            for k in 0..strip.len().saturating_sub(1) {
                let ((b0, n0, w0), (b1, n1, w1)) = (strip[k], strip[k + 1]);
                if w0 == 0.0 && w1 == 0.0 {
                    flush(&mut run, &mut out);
                    continue;
                }
                let quad = [b0, b1, at(b1, n1, w1), at(b0, n0, w0)];
                let (area, len) = (area_of(&quad), (b1[0] - b0[0]).hypot(b1[1] - b0[1]));
                let mut merged = run.0.clone();
                merged.extend(quad);
                let fits = !run.0.is_empty()
                    && run.2 + len <= GAP_PIECE
                    && area_of(&merged) - (run.1 + area) <= GAP_SLACK * (run.2 + len);
                if !fits {
                    flush(&mut run, &mut out);
                    merged = quad.to_vec();
                }
                run = (merged, run.1 + area, run.2 + len);
            }
            flush(&mut run, &mut out);
        }
    }
    out
}

/// The convex hull of `p`, counter-clockwise (Andrew's monotone chain; collinear points left
/// out).
pub fn convex_hull(p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut pts = p.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = vec![];
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Points closer than this are one vertex in [`convex_pieces`], m.
const PIECE_EPS: f64 = 1e-6;

/// A simple polygon `p` (either orientation, not closed) as convex pieces that cover exactly
/// it: ear clipping into triangles, then Hertel-Mehlhorn merging of neighbouring pieces while
/// the union stays convex (a straight vertex allowed). Coincident and collinear vertices are
/// dropped first, and so are pieces without area (the triangles of vertices collinear up to
/// round-off). `None` when `p` is not simple (two edges that are not neighbours meet), has no
/// area, or leaves a piece that is not convex; a convex `p` is one piece. Each piece is
/// counter-clockwise. Ear clipping is cubic in the vertices: a curved band of 200 + 200
/// vertices takes about 13 ms, of 40 (a CommonRoad occupancy's) well under one.
pub fn convex_pieces(p: &[[f64; 2]]) -> Option<Vec<Vec<[f64; 2]>>> {
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Clean: no repeated vertex, no closing duplicate, no collinear vertex; counter-clockwise.
    let mut pts: Vec<[f64; 2]> = vec![];
    for &q in p {
        if pts
            .last()
            .is_none_or(|l: &[f64; 2]| (q[0] - l[0]).hypot(q[1] - l[1]) > PIECE_EPS)
        {
            pts.push(q);
        }
    }
    while pts.len() > 1 {
        let (f, l) = (pts[0], pts[pts.len() - 1]);
        if (f[0] - l[0]).hypot(f[1] - l[1]) > PIECE_EPS {
            break;
        }
        pts.pop();
    }
    loop {
        let n = pts.len();
        if n < 3 {
            return None;
        }
        let flat = (0..n).find(|&i| {
            let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
            let scale = (b[0] - a[0]).hypot(b[1] - a[1]) * (c[0] - b[0]).hypot(c[1] - b[1]);
            cross(a, b, c).abs() <= 1e-12 * scale.max(1e-300)
        });
        match flat {
            Some(i) => {
                pts.remove(i);
            }
            None => break,
        }
    }
    let area2: f64 = (0..pts.len())
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    if area2.abs() <= 1e-12 {
        return None;
    }
    if area2 < 0.0 {
        pts.reverse();
    }
    let n = pts.len();
    // Simple: no two edges that are not neighbours meet.
    let meet = |a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]| {
        let (d1, d2) = (cross(a, b, c), cross(a, b, d));
        let (d3, d4) = (cross(c, d, a), cross(c, d, b));
        let on = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
            r[0] >= p[0].min(q[0])
                && r[0] <= p[0].max(q[0])
                && r[1] >= p[1].min(q[1])
                && r[1] <= p[1].max(q[1])
        };
        (d1 * d2 < 0.0 && d3 * d4 < 0.0)
            || (d1 == 0.0 && on(a, b, c))
            || (d2 == 0.0 && on(a, b, d))
            || (d3 == 0.0 && on(c, d, a))
            || (d4 == 0.0 && on(c, d, b))
    };
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if meet(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]) {
                return None;
            }
        }
    }
    // A turn counts as left beyond round-off of the edges' lengths.
    let left_turn = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        let scale = (b[0] - a[0]).hypot(b[1] - a[1]) * (c[0] - b[0]).hypot(c[1] - b[1]);
        cross(a, b, c) > 1e-9 * scale
    };
    if (0..n).all(|i| cross(pts[i], pts[(i + 1) % n], pts[(i + 2) % n]) > 0.0) {
        return Some(vec![pts]);
    }
    // Ear clipping: triangles of vertex indices.
    let inside = |q: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        cross(a, b, q) >= 0.0 && cross(b, c, q) >= 0.0 && cross(c, a, q) >= 0.0
    };
    let mut rest: Vec<usize> = (0..n).collect();
    let mut pieces: Vec<Vec<usize>> = vec![];
    while rest.len() > 3 {
        let m = rest.len();
        let ear = (0..m).find(|&k| {
            let (ia, ib, ic) = (rest[(k + m - 1) % m], rest[k], rest[(k + 1) % m]);
            let (a, b, c) = (pts[ia], pts[ib], pts[ic]);
            left_turn(a, b, c)
                && rest.iter().all(|&j| {
                    j == ia || j == ib || j == ic || {
                        let q = pts[j];
                        let same = |r: [f64; 2]| (q[0] - r[0]).hypot(q[1] - r[1]) <= PIECE_EPS;
                        same(a) || same(b) || same(c) || !inside(q, a, b, c)
                    }
                })
        })?;
        pieces.push(vec![
            rest[(ear + m - 1) % m],
            rest[ear],
            rest[(ear + 1) % m],
        ]);
        rest.remove(ear);
    }
    pieces.push(rest);
    // Pieces without area: vertices collinear up to round-off.
    let area_of = |idx: &[usize]| -> f64 {
        (0..idx.len())
            .map(|i| {
                let (a, b) = (pts[idx[i]], pts[idx[(i + 1) % idx.len()]]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
    };
    pieces.retain(|idx| area_of(idx) > 1e-12 * area2.abs());
    // Hertel-Mehlhorn: merge two pieces across their shared edge while the union is convex.
    let convex = |idx: &[usize]| {
        let m = idx.len();
        (0..m).all(|i| {
            let (a, b, c) = (pts[idx[i]], pts[idx[(i + 1) % m]], pts[idx[(i + 2) % m]]);
            let scale = (b[0] - a[0]).hypot(b[1] - a[1]) * (c[0] - b[0]).hypot(c[1] - b[1]);
            cross(a, b, c) >= -1e-12 * scale
        })
    };
    'merge: loop {
        for i in 0..pieces.len() {
            for j in i + 1..pieces.len() {
                let (a, b) = (&pieces[i], &pieces[j]);
                // An edge u -> v of `a` that `b` has as v -> u.
                for ka in 0..a.len() {
                    let (u, v) = (a[ka], a[(ka + 1) % a.len()]);
                    let Some(kb) = (0..b.len()).find(|&k| b[k] == v && b[(k + 1) % b.len()] == u)
                    else {
                        continue;
                    };
                    // a from v round to u, then b from u (exclusive) round to v (exclusive).
                    let mut merged: Vec<usize> =
                        (0..a.len()).map(|k| a[(ka + 1 + k) % a.len()]).collect();
                    merged.extend((1..b.len() - 1).map(|k| b[(kb + 1 + k) % b.len()]));
                    if convex(&merged) {
                        pieces[i] = merged;
                        pieces.remove(j);
                        continue 'merge;
                    }
                }
            }
        }
        break;
    }
    let out: Vec<Vec<[f64; 2]>> = pieces
        .into_iter()
        .map(|idx| idx.into_iter().map(|k| pts[k]).collect())
        .collect();
    out.iter()
        .all(|q| crate::scenario::is_convex(q))
        .then_some(out)
}

/// The boundaries of `boundaries` that a vehicle of `size` (length, width) at the pose
/// `(x, y, heading)` does not already cross, and the ids of those it does: a lanelet bound
/// that the start footprint touches, or that its centre is beyond within the boundary's
/// depth, or a static polygon (a [`gaps`] piece) that it touches, is not an edge this vehicle
/// can keep to (it is a line between lanes the map does not
/// join, or the vehicle starts off the mapped road), so a planning problem from that start
/// leaves it out, and says so.
pub fn clear_of_start(
    boundaries: Vec<Obstacle>,
    pose: [f64; 3],
    size: [f64; 2],
) -> (Vec<Obstacle>, Vec<String>) {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let (hl, hw) = (size[0] / 2.0, size[1] / 2.0);
    let corners: Vec<[f64; 2]> = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .iter()
        .map(|&(a, b)| [pose[0] + c * a - s * b, pose[1] + s * a + c * b])
        .collect();
    let inside = |p: [f64; 2]| {
        let d = [p[0] - pose[0], p[1] - pose[1]];
        (c * d[0] + s * d[1]).abs() <= hl && (-s * d[0] + c * d[1]).abs() <= hw
    };
    let crosses = |a: [f64; 2], b: [f64; 2]| {
        inside(a)
            || inside(b)
            || (0..4).any(|i| segments_cross(a, b, corners[i], corners[(i + 1) % 4]))
    };
    let mut kept = vec![];
    let mut dropped = vec![];
    for o in boundaries {
        let hit = match &o {
            Obstacle::Polyline {
                points,
                free_side,
                depth,
                trajectory,
                ..
            } if trajectory.is_empty() => points.windows(2).any(|w| {
                let (a, b) = (w[0], w[1]);
                let e = [b[0] - a[0], b[1] - a[1]];
                let l2 = e[0] * e[0] + e[1] * e[1];
                if l2 == 0.0 {
                    return inside(a);
                }
                let t = ((pose[0] - a[0]) * e[0] + (pose[1] - a[1]) * e[1]) / l2;
                // Signed distance of the centre to the left of the segment.
                let left = (e[0] * (pose[1] - a[1]) - e[1] * (pose[0] - a[0])) / l2.sqrt();
                let beyond = match free_side {
                    Side::Left => -left,
                    Side::Right => left,
                };
                crosses(a, b)
                    || ((0.0..=1.0).contains(&t)
                        && beyond >= 0.0
                        && beyond <= depth.unwrap_or(f64::INFINITY))
            }),
            // A gap piece: crossed by the footprint's outline, or holding its centre.
            Obstacle::Polygon {
                points, trajectory, ..
            } if trajectory.is_empty() && points.len() >= 3 => {
                let m = points.len();
                let side = |k: usize| {
                    let (a, b) = (points[k], points[(k + 1) % m]);
                    (b[0] - a[0]) * (pose[1] - a[1]) - (b[1] - a[1]) * (pose[0] - a[0])
                };
                // The centre inside: on one side of every edge, in either orientation.
                (0..m).any(|k| crosses(points[k], points[(k + 1) % m]))
                    || (0..m).all(|k| side(k) >= 0.0)
                    || (0..m).all(|k| side(k) <= 0.0)
            }
            _ => false,
        };
        if hit {
            dropped.push(o.id().to_string());
        } else {
            kept.push(o);
        }
    }
    (kept, dropped)
}

/// Whether two segments cross at a point inside both.
fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let cross = |o: [f64; 2], p: [f64; 2], q: [f64; 2]| {
        (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    };
    cross(c, d, a) * cross(c, d, b) < 0.0 && cross(a, b, c) * cross(a, b, d) < 0.0
}

/// What a lane change costs a route, in metres of travel: a route takes the fewest lane
/// changes, then the shortest way.
pub const LANE_CHANGE_COST: f64 = 1000.0;

/// A route over the lanelet network from a start pose to a goal: the lanelets driven, in
/// order, and the reference line through them (their centre lines; at a lane change the line
/// goes on along the neighbour's centre line from the middle of the stretch driven beside it).
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// The lanelets driven, by id.
    lanelets: Vec<i64>,
    /// The reference line's points (at least two, finite).
    points: Vec<[f64; 2]>,
    /// Arc length of each point along the line, m, from the start's projection; a lane change
    /// is a step between two points of the same arc length (it adds no travel).
    arc: Vec<f64>,
    /// The lane changes: arc length where each happens and its side (+1 left, -1 right).
    changes: Vec<(f64, i32)>,
    /// The arc interval of the line within the last lanelet (a goal lanelet), m.
    last: [f64; 2],
}

impl Route {
    /// The lanelets driven, by id.
    pub fn lanelets(&self) -> &[i64] {
        &self.lanelets
    }

    /// The lane changes: the arc length where each happens, m, and its side (+1 left, -1
    /// right).
    pub fn changes(&self) -> &[(f64, i32)] {
        &self.changes
    }

    /// The arc interval of the line within the last lanelet, m.
    pub fn last(&self) -> [f64; 2] {
        self.last
    }

    /// The line's length, m.
    pub fn length(&self) -> f64 {
        self.arc.last().copied().unwrap_or(0.0)
    }

    /// The point of the line at arc length `s` (clamped to the line).
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let k = self.segment_at(s);
        let (a, b) = (self.points[k], self.points[k + 1]);
        let (sa, sb) = (self.arc[k], self.arc[k + 1]);
        let w = if sb > sa {
            ((s - sa) / (sb - sa)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    }

    /// The line's direction at arc length `s`, rad.
    pub fn heading_at(&self, s: f64) -> f64 {
        let k = self.segment_at(s);
        let (a, b) = (self.points[k], self.points[k + 1]);
        (b[1] - a[1]).atan2(b[0] - a[0])
    }

    /// The arc length of the point of the line nearest to `p`, m.
    pub fn arc_of(&self, p: [f64; 2]) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..self.points.len() - 1 {
            if self.arc[k + 1] <= self.arc[k] {
                continue;
            }
            let (a, b) = (self.points[k], self.points[k + 1]);
            let (q, w) = project(a, b, p);
            let d = (q[0] - p[0]).hypot(q[1] - p[1]);
            if d < best.0 {
                best = (d, self.arc[k] + w * (self.arc[k + 1] - self.arc[k]));
            }
        }
        best.1
    }

    /// The index of the travelling segment (positive length) that holds arc length `s`.
    fn segment_at(&self, s: f64) -> usize {
        let n = self.points.len() - 1;
        (0..n)
            .filter(|&k| self.arc[k + 1] > self.arc[k])
            .find(|&k| s <= self.arc[k + 1])
            .or_else(|| (0..n).rev().find(|&k| self.arc[k + 1] > self.arc[k]))
            .unwrap_or(0)
    }
}

/// The projection of `p` on the segment `a b` and its fraction along it.
fn project(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> ([f64; 2], f64) {
    let e = [b[0] - a[0], b[1] - a[1]];
    let l2 = e[0] * e[0] + e[1] * e[1];
    let w = if l2 > 0.0 {
        (((p[0] - a[0]) * e[0] + (p[1] - a[1]) * e[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([a[0] + w * e[0], a[1] + w * e[1]], w)
}

/// A polyline's arc lengths at its points.
fn arcs(p: &[[f64; 2]]) -> Vec<f64> {
    let mut out = vec![0.0];
    for w in p.windows(2) {
        let l = out[out.len() - 1] + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        out.push(l);
    }
    out
}

/// The fraction of a polyline's length at which `p` projects onto it.
fn fraction_of(line: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let a = arcs(line);
    let total = a[a.len() - 1];
    if total <= 0.0 {
        return 0.0;
    }
    let mut best = (f64::INFINITY, 0.0);
    for k in 0..line.len() - 1 {
        let (q, w) = project(line[k], line[k + 1], p);
        let d = (q[0] - p[0]).hypot(q[1] - p[1]);
        if d < best.0 {
            best = (d, (a[k] + w * (a[k + 1] - a[k])) / total);
        }
    }
    best.1
}

/// The part of a polyline between two fractions of its length.
fn piece(line: &[[f64; 2]], from: f64, to: f64) -> Vec<[f64; 2]> {
    let a = arcs(line);
    let total = a[a.len() - 1];
    let at = |f: f64| -> [f64; 2] {
        let s = f * total;
        let k = (0..line.len() - 1)
            .find(|&k| s <= a[k + 1])
            .unwrap_or(line.len() - 2);
        let l = a[k + 1] - a[k];
        let w = if l > 0.0 {
            ((s - a[k]) / l).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [
            line[k][0] + w * (line[k + 1][0] - line[k][0]),
            line[k][1] + w * (line[k + 1][1] - line[k][1]),
        ]
    };
    let mut out = vec![at(from)];
    for k in 1..line.len() - 1 {
        let f = if total > 0.0 { a[k] / total } else { 0.0 };
        if f > from && f < to {
            out.push(line[k]);
        }
    }
    out.push(at(to));
    out
}

/// The route from the pose `(x, y, heading)` to any lanelet of `goal` (ids): Dijkstra over
/// successors (costing the lanelet's length) and same-direction neighbours (costing
/// [`LANE_CHANGE_COST`]), from every lanelet the start lies on heading its way (within
/// [`ON_LANELET`]). With `goal` empty, the straightest chain of successors from the start
/// lanelet, at least `reach` m long where the map goes that far. None when the start is on no
/// lanelet or no goal lanelet can be reached.
pub fn route(lanelets: &[Lanelet], start: [f64; 3], goal: &[i64], reach: f64) -> Option<Route> {
    let index = |id: i64| lanelets.iter().position(|l| l.id == id);
    let p0 = [start[0], start[1]];
    let starts: Vec<usize> = (0..lanelets.len())
        .filter(|&i| {
            let l = &lanelets[i];
            l.left.len() >= 2 && l.right.len() >= 2 && l.contains(p0) && {
                let d = l.direction_at(p0) - start[2];
                d.sin().atan2(d.cos()).abs() <= ON_LANELET
            }
        })
        .collect();
    if starts.is_empty() {
        return None;
    }
    let centres: Vec<Vec<[f64; 2]>> = lanelets.iter().map(|l| l.centre()).collect();
    // A lanelet whose bounds are not lines (fewer than two points, or not finite) is no
    // geometry to drive along.
    let usable = |i: usize| {
        let l = &lanelets[i];
        l.left.len() >= 2
            && l.right.len() >= 2
            && centres[i]
                .iter()
                .all(|p| p[0].is_finite() && p[1].is_finite())
    };
    let index = |id: i64| index(id).filter(|&k| usable(k));
    let length = |i: usize| arcs(&centres[i]).last().copied().unwrap_or(0.0);
    // Steps into each lanelet: (previous lanelet, side of the change: 0 successor).
    let mut path: Vec<(usize, i32)> = vec![];
    if goal.is_empty() {
        let mut at = starts[0];
        path.push((at, 0));
        let mut s = (1.0 - fraction_of(&centres[at], p0)) * length(at);
        while s < reach && path.len() < 64 {
            let h_end = {
                let c = &centres[at];
                let n = c.len();
                (c[n - 1][1] - c[n - 2][1]).atan2(c[n - 1][0] - c[n - 2][0])
            };
            let next = lanelets[at]
                .successors
                .iter()
                .filter_map(|&id| index(id))
                .filter(|k| !path.iter().any(|(q, _)| q == k))
                .min_by(|&a, &b| {
                    let turn = |k: usize| {
                        let c = &centres[k];
                        let d = (c[1][1] - c[0][1]).atan2(c[1][0] - c[0][0]) - h_end;
                        d.sin().atan2(d.cos()).abs()
                    };
                    turn(a).total_cmp(&turn(b))
                });
            let Some(k) = next else { break };
            path.push((k, 0));
            s += length(k);
            at = k;
        }
    } else {
        let n = lanelets.len();
        let mut cost = vec![f64::INFINITY; n];
        let mut from: Vec<Option<(usize, i32)>> = vec![None; n];
        let mut done = vec![false; n];
        for &i in &starts {
            cost[i] = 0.0;
        }
        let mut reached = None;
        while let Some(u) = (0..n)
            .filter(|&i| !done[i] && cost[i].is_finite())
            .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
        {
            done[u] = true;
            if goal.contains(&lanelets[u].id) {
                reached = Some(u);
                break;
            }
            let l = &lanelets[u];
            let steps = l
                .successors
                .iter()
                .map(|&id| (id, 0, length(u)))
                .chain(l.left_same.map(|id| (id, 1, LANE_CHANGE_COST)))
                .chain(l.right_same.map(|id| (id, -1, LANE_CHANGE_COST)));
            for (id, side, c) in steps {
                if let Some(k) = index(id) {
                    if !done[k] && cost[u] + c < cost[k] {
                        cost[k] = cost[u] + c;
                        from[k] = Some((u, side));
                    }
                }
            }
        }
        let mut at = reached?;
        let mut back = vec![];
        loop {
            match from[at] {
                Some((u, side)) => {
                    back.push((at, side));
                    at = u;
                }
                None => {
                    back.push((at, 0));
                    break;
                }
            }
        }
        back.reverse();
        path = back;
        // A goal of several lanelets (a lanelet and its successors): on along them while the
        // line is shorter than `reach`.
        let mut s = (1.0 - fraction_of(&centres[path[0].0], p0)) * length(path[0].0)
            + path[1..].iter().map(|&(k, _)| length(k)).sum::<f64>();
        while s < reach && path.len() < 64 {
            let at = path[path.len() - 1].0;
            let next = lanelets[at]
                .successors
                .iter()
                .filter_map(|&id| index(id))
                .find(|k| goal.contains(&lanelets[*k].id) && !path.iter().any(|(q, _)| q == k));
            let Some(k) = next else { break };
            path.push((k, 0));
            s += length(k);
        }
    }
    // The reference line: each lanelet's centre from where it is entered to where it is left.
    let mut spans: Vec<(usize, f64, f64)> = vec![];
    let f0 = fraction_of(&centres[path[0].0], p0);
    spans.push((path[0].0, f0, 1.0));
    let mut sides = vec![];
    for &(k, side) in &path[1..] {
        let last = spans.len() - 1;
        if side == 0 {
            spans.push((k, 0.0, 1.0));
        } else {
            // Halfway along the stretch still to drive on the current lanelet, across to the
            // neighbour's centre line where it is beside that point.
            let (cur, from, _) = spans[last];
            let mid = (from + 1.0) / 2.0;
            spans[last].2 = mid;
            let at = piece(&centres[cur], mid, mid)[0];
            spans.push((k, fraction_of(&centres[k], at), 1.0));
        }
        sides.push(side);
    }
    let mut points: Vec<[f64; 2]> = vec![];
    let mut arc: Vec<f64> = vec![];
    let mut changes = vec![];
    let mut last = [0.0, 0.0];
    for (j, &(k, from, to)) in spans.iter().enumerate() {
        let part = piece(&centres[k], from, to);
        let s_in = arc.last().copied().unwrap_or(0.0);
        if j > 0 && sides[j - 1] != 0 {
            changes.push((s_in, sides[j - 1]));
        }
        for (m, q) in part.iter().enumerate() {
            match points.last() {
                None => arc.push(0.0),
                // A successor's first point repeats the last one; a lane change's first point
                // is the step across, which adds no travel.
                Some(_) if m == 0 => {
                    if j > 0 && sides[j - 1] == 0 {
                        continue;
                    }
                    arc.push(s_in);
                }
                Some(p) => {
                    let s = arc[arc.len() - 1] + (q[0] - p[0]).hypot(q[1] - p[1]);
                    arc.push(s);
                }
            }
            points.push(*q);
        }
        last = [s_in, arc.last().copied().unwrap_or(s_in)];
    }
    let finite = points.iter().all(|p| p[0].is_finite() && p[1].is_finite())
        && arc.iter().all(|a| a.is_finite())
        && last.iter().all(|a| a.is_finite());
    if points.len() < 2 || !finite || arc[arc.len() - 1] <= 0.0 {
        return None;
    }
    Some(Route {
        lanelets: path.iter().map(|&(k, _)| lanelets[k].id).collect(),
        points,
        arc,
        changes,
        last,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Whether `q` is inside the polygon `p` (even-odd ray casting: a second method, not the
    /// pieces' half-planes).
    fn in_polygon(p: &[[f64; 2]], q: [f64; 2]) -> bool {
        let mut inside = false;
        for i in 0..p.len() {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            if (a[1] > q[1]) != (b[1] > q[1])
                && q[0] < a[0] + (q[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            {
                inside = !inside;
            }
        }
        inside
    }

    #[test]
    fn convex_pieces_cover_a_non_convex_polygon_exactly() {
        // A curved band (an occupancy along a turn, clockwise as CommonRoad files may have
        // them), an L, a comb with a repeated and a collinear vertex; each against ray
        // casting on a grid and by area.
        let band: Vec<[f64; 2]> = (0..=10)
            .map(|k| {
                let a = k as f64 * 0.15;
                [10.0 * a.cos(), 10.0 * a.sin()]
            })
            .chain((0..=10).rev().map(|k| {
                let a = k as f64 * 0.15;
                [6.0 * a.cos(), 6.0 * a.sin()]
            }))
            .rev()
            .collect();
        let ell = vec![
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        let comb = vec![
            [0.0, 0.0],
            [5.0, 0.0],
            [5.0, 3.0],
            [4.0, 3.0],
            [4.0, 1.0],
            [3.0, 1.0],
            [3.0, 3.0],
            [2.0, 3.0],
            [2.0, 3.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        // The comb turned by 0.7 rad and moved 1 km away: its collinear vertices are collinear
        // up to round-off only.
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        let turned: Vec<[f64; 2]> = comb
            .iter()
            .map(|p| [1000.0 + c * p[0] - s * p[1], 1000.0 + s * p[0] + c * p[1]])
            .collect();
        for poly in [band, ell, comb, turned] {
            let pieces = convex_pieces(&poly).expect("a simple polygon");
            assert!(pieces.len() > 1);
            let area = |p: &[[f64; 2]]| {
                (0..p.len())
                    .map(|i| {
                        let (a, b) = (p[i], p[(i + 1) % p.len()]);
                        a[0] * b[1] - b[0] * a[1]
                    })
                    .sum::<f64>()
                    / 2.0
            };
            let total: f64 = pieces.iter().map(|q| area(q)).sum();
            assert!(
                (total - area(&poly).abs()).abs() < 1e-9,
                "{total} vs {}",
                area(&poly)
            );
            for q in &pieces {
                assert!(crate::scenario::is_convex(q) && area(q) > 0.0, "{q:?}");
            }
            let (lo, hi) =
                poly.iter()
                    .fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(l, h), p| {
                        (
                            [l[0].min(p[0]), l[1].min(p[1])],
                            [h[0].max(p[0]), h[1].max(p[1])],
                        )
                    });
            for i in 0..=57 {
                for j in 0..=53 {
                    let q = [
                        lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.31) / 58.0,
                        lo[1] + (hi[1] - lo[1]) * (j as f64 + 0.27) / 54.0,
                    ];
                    let in_piece = pieces.iter().any(|p| {
                        (0..p.len()).all(|k| {
                            let (a, b) = (p[k], p[(k + 1) % p.len()]);
                            (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= 0.0
                        })
                    });
                    assert_eq!(in_piece, in_polygon(&poly, q), "{q:?}");
                }
            }
        }
        // Convex: itself; a bow tie (not simple) and a line: none.
        assert_eq!(
            convex_pieces(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]).map(|p| p.len()),
            Some(1)
        );
        assert_eq!(
            convex_pieces(&[[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]]),
            None
        );
        // Not simple though of non-zero area: an asymmetric bow tie, a pentagram.
        assert_eq!(
            convex_pieces(&[[0.0, 0.0], [3.0, 2.0], [3.0, 0.0], [0.0, 1.0]]),
            None
        );
        let star: Vec<[f64; 2]> = (0..5)
            .map(|k| {
                let a = k as f64 * 4.0 * std::f64::consts::PI / 5.0;
                [a.cos(), a.sin()]
            })
            .collect();
        assert_eq!(convex_pieces(&star), None);
        assert_eq!(convex_pieces(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), None);
    }

    /// A straight lanelet from x0 to x1 between y = lo (right bound) and y = hi (left bound).
    pub(crate) fn straight(id: i64, x0: f64, x1: f64, lo: f64, hi: f64) -> Lanelet {
        Lanelet {
            id,
            left: vec![[x0, hi], [x1, hi]],
            right: vec![[x0, lo], [x1, lo]],
            left_same: None,
            right_same: None,
            oncoming: vec![],
            successors: vec![],
            predecessors: vec![],
        }
    }

    /// Whether `q` lies in the convex polygon `p` (either orientation), up to `eps`.
    fn in_convex(p: &[[f64; 2]], q: [f64; 2], eps: f64) -> bool {
        let m = p.len();
        let side = |k: usize| {
            let (a, b) = (p[k], p[(k + 1) % m]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            ((b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])) / len
        };
        (0..m).all(|k| side(k) >= -eps) || (0..m).all(|k| side(k) <= eps)
    }

    #[test]
    fn gaps_are_the_ground_between_lanelets_and_beyond_the_road_ends() {
        // Lane 1 (x 0..100) and its successor 3 (x 100..200) meet exactly; lane 2 beside
        // lane 1 is 5 mm off its bound and not declared its neighbour; nothing lies before
        // x = 0, after lane 2 (x > 100, y > 1.755) or after lane 3 (x > 200).
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let b = straight(2, 0.0, 100.0, 1.755, 5.25);
        let mut c = straight(3, 100.0, 200.0, -1.75, 1.75);
        a.successors = vec![3];
        c.predecessors = vec![1];
        let lanelets = [a, b, c];
        let pieces: Vec<Vec<[f64; 2]>> = gaps(&lanelets, &[0, 1, 2])
            .into_iter()
            .map(|o| match o {
                Obstacle::Polygon { points, .. } => points,
                other => panic!("not a polygon: {other:?}"),
            })
            .collect();
        let hit = |q: [f64; 2]| pieces.iter().any(|p| in_convex(p, q, 1e-9));
        // The 5 mm strip is covered along its length, and nothing of lane 1 or 2 is.
        for k in 0..200 {
            let x = 0.25 + 0.5 * k as f64;
            assert!(hit([x, 1.7525]), "the strip at x = {x}");
            let bad: Vec<_> = pieces
                .iter()
                .filter(|p| in_convex(p, [x, 1.7499], 1e-9) || in_convex(p, [x, 1.7551], 1e-9))
                .collect();
            assert!(bad.is_empty(), "beside the strip at x = {x}: {bad:?}");
        }
        // The road ends are strips PROBE_OUT deep: before lanes 1 and 2, after 2 and 3.
        for q in [[-0.5, 0.0], [-0.5, 3.0], [100.5, 3.0], [200.5, 0.0]] {
            assert!(hit(q), "the road end at {q:?}");
        }
        for q in [[-PROBE_OUT - 0.01, 0.0], [201.01, 0.0], [101.01, 3.0]] {
            assert!(!hit(q), "beyond the road end at {q:?}");
        }
        // Where lanes 1 and 3 meet, nothing.
        for y in [-1.5, 0.0, 1.5] {
            assert!(!hit([100.0, y]) && !hit([99.99, y]) && !hit([100.01, y]));
        }
    }

    #[test]
    fn a_gap_piece_keeps_out_of_a_lanelet_that_begins_beside_it() {
        // Lane 1 (x 0..100); beside it lanelet 2, 0.9 m off, up to x = 50.2, then lanelet 3
        // right at the bound: the strip's width jumps from 0.9 m to 0 between two samples.
        let a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let b = straight(2, 0.0, 50.2, 2.65, 5.25);
        let c = straight(3, 50.2, 100.0, 1.75, 5.25);
        let lanelets = [a, b, c];
        let pieces: Vec<Vec<[f64; 2]>> = gaps(&lanelets, &[0])
            .into_iter()
            .filter_map(|o| match o {
                Obstacle::Polygon { points, .. } => Some(points),
                _ => None,
            })
            .collect();
        let hit = |q: [f64; 2]| pieces.iter().any(|p| in_convex(p, q, 1e-12));
        // No piece reaches 2 cm into lanelet 2 or 3 (the added samples are 1 cm apart).
        for k in 0..=1000 {
            let x = 0.1 * k as f64;
            let q = if x < 50.2 {
                [x, 2.67]
            } else {
                [x + 0.02, 1.77]
            };
            assert!(!hit(q), "a piece covers {q:?}");
        }
        // And the strip beside lanelet 2 is covered up to within 2 cm of its end.
        for x in [0.5, 10.0, 50.0, 50.18] {
            assert!(hit([x, 2.2]), "x = {x}");
        }
    }

    #[test]
    fn a_boundary_strip_stops_short_of_a_lane_beyond_a_narrow_band() {
        // Lane 1 (y -1.75..1.75) and, 1.2 m beyond its left bound, lane 2 (not its
        // neighbour): both facing bounds are edges (the ground 1 m beyond is no lanelet), but
        // their strips must not cover the other lane; lane 1's right bound has nothing beyond.
        let a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let b = straight(2, 0.0, 100.0, 2.95, 6.45);
        let edges = boundaries(&[a, b], &[0, 1], Oncoming::Declared);
        let depth = |id: &str| match edges.iter().find(|o| o.id() == id) {
            Some(Obstacle::Polyline { depth, .. }) => depth.unwrap(),
            other => panic!("{id}: {other:?}"),
        };
        for id in ["lanelet 1 left bound 1", "lanelet 2 right bound 1"] {
            let d = depth(id);
            assert!((PROBE_OUT..=1.2).contains(&d), "{id}: {d}");
        }
        assert_eq!(depth("lanelet 1 right bound 1"), BOUNDARY_DEPTH);
        assert_eq!(depth("lanelet 2 left bound 1"), BOUNDARY_DEPTH);
    }

    #[test]
    fn an_oncoming_lane_beyond_a_bound_is_an_edge_only_across_a_declared_centre_line() {
        // Lane 1 going +x; lane 2 beyond its left bound going -x (its bounds reversed).
        let a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let mut b = straight(2, 0.0, 100.0, 1.75, 5.25);
        (b.left, b.right) = (
            b.right.iter().rev().copied().collect(),
            b.left.iter().rev().copied().collect(),
        );
        let left_edges = |lanelets: &[Lanelet], rule| {
            boundaries(lanelets, &[0], rule)
                .iter()
                .filter(|o| o.id().starts_with("lanelet 1 left"))
                .count()
        };
        let (undeclared, mut declared, mut declared_by_other) = (a.clone(), a.clone(), b.clone());
        declared.oncoming = vec![2];
        declared_by_other.oncoming = vec![1];
        assert_eq!(
            left_edges(&[undeclared.clone(), b.clone()], Oncoming::ByDirection),
            1
        );
        assert_eq!(
            left_edges(&[undeclared.clone(), b.clone()], Oncoming::Declared),
            0
        );
        assert_eq!(left_edges(&[declared, b.clone()], Oncoming::Declared), 1);
        assert_eq!(
            left_edges(&[undeclared, declared_by_other], Oncoming::Declared),
            1
        );
    }

    #[test]
    fn a_route_changes_lane_halfway_along_the_stretch_beside() {
        // Right lane 1 then 4; left lane 2 then 3; 1 and 2 are neighbours, 4 and 3 are not.
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let mut b = straight(2, 0.0, 100.0, 1.75, 5.25);
        let c = straight(3, 100.0, 200.0, 1.75, 5.25);
        let d = straight(4, 100.0, 200.0, -1.75, 1.75);
        a.left_same = Some(2);
        a.successors = vec![4];
        b.right_same = Some(1);
        b.successors = vec![3];
        let net = vec![a, b, c, d];
        let r = route(&net, [10.0, 0.0, 0.0], &[3], 0.0).unwrap();
        assert_eq!(r.lanelets, vec![1, 2, 3]);
        // From x = 10 the stretch beside the left lane ends at 100: the change is at x = 55.
        assert_eq!(r.changes.len(), 1);
        assert!((r.changes[0].0 - 45.0).abs() < 1e-9 && r.changes[0].1 == 1);
        assert!((r.length() - 190.0).abs() < 1e-9, "{}", r.length());
        let close = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9;
        assert!(close(r.point_at(20.0), [30.0, 0.0]));
        assert!(close(r.point_at(100.0), [110.0, 3.5]));
        assert!(r.heading_at(100.0).abs() < 1e-12);
        assert!((r.arc_of([150.0, 3.6]) - 140.0).abs() < 1e-9);
        assert!((r.last[0] - 90.0).abs() < 1e-9 && (r.last[1] - 190.0).abs() < 1e-9);
        // No goal: the lane ahead (successors only).
        let ahead = route(&net, [10.0, 0.0, 0.0], &[], 150.0).unwrap();
        assert_eq!(ahead.lanelets, vec![1, 4]);
        assert!(ahead.changes.is_empty());
        // From the left lane to the right one ahead: back across, then its successor.
        let back = route(&net, [10.0, 3.5, 0.0], &[4], 0.0).unwrap();
        assert_eq!(back.lanelets, vec![2, 1, 4]);
        assert_eq!(back.changes.len(), 1);
        assert_eq!(back.changes[0].1, -1);
        // Unreachable (nothing leads back from 4), and off every lanelet: none.
        assert!(route(&net, [150.0, 0.0, 0.0], &[2], 0.0).is_none());
        assert!(route(&net, [10.0, 30.0, 0.0], &[3], 0.0).is_none());
        // Heading the wrong way: not on the lanelet.
        assert!(route(&net, [10.0, 0.0, 3.0], &[3], 0.0).is_none());
    }

    #[test]
    fn a_route_crosses_to_a_neighbour_where_it_is_beside_and_follows_goal_successors() {
        // The left neighbour starts 50 m further on: the change at x = 55 lands on its centre
        // line at x = 55 too (5 % of its length), not at the same fraction of both.
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let mut b = straight(2, 50.0, 150.0, 1.75, 5.25);
        a.left_same = Some(2);
        b.right_same = Some(1);
        let r = route(&[a.clone(), b], [10.0, 0.0, 0.0], &[2], 0.0).unwrap();
        assert!((r.length() - 140.0).abs() < 1e-9, "{}", r.length());
        let close = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) < 1e-9;
        assert!(
            close(r.point_at(50.0), [60.0, 3.5]),
            "{:?}",
            r.point_at(50.0)
        );
        // A goal of a lanelet and its successor, the start on the first: on along the goal
        // lanelets while the line is shorter than the reach; a successor whose bounds are not
        // lines (one point) is not driven onto.
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        let mut d = straight(4, 100.0, 200.0, -1.75, 1.75);
        let mut e = straight(5, 200.0, 300.0, -1.75, 1.75);
        a.successors = vec![4];
        d.successors = vec![5];
        e.left = vec![[200.0, 1.75]];
        let net = vec![a, d, e];
        let r = route(&net, [90.0, 0.0, 0.0], &[1, 4], 150.0).unwrap();
        assert_eq!(r.lanelets(), &[1, 4]);
        assert!((r.length() - 110.0).abs() < 1e-9);
        assert_eq!(r.last(), [10.0, 110.0]);
        let ahead = route(&net, [90.0, 0.0, 0.0], &[], 1000.0).unwrap();
        assert_eq!(ahead.lanelets(), &[1, 4]);
        // Coordinates so large that the centre line overflows: no route, not a NaN line.
        let mut far = straight(4, 100.0, 200.0, -1.75, 1.75);
        far.left = vec![[1.6e308, 1.75], [1.7e308, 1.75]];
        far.right = vec![[1.6e308, -1.75], [1.7e308, -1.75]];
        let mut a = straight(1, 0.0, 100.0, -1.75, 1.75);
        a.successors = vec![4];
        match route(&[a, far], [10.0, 0.0, 0.0], &[4], 0.0) {
            None => {}
            Some(r) => panic!("{r:?}"),
        }
    }

    #[test]
    fn boundaries_the_start_already_crosses_are_left_out() {
        // The vehicle (4 x 2 m) at the origin heading +x; free sides face the road (y = 0).
        let line = |id: &str, y: f64, free: Side| {
            Obstacle::polyline(id, vec![[-20.0, y], [20.0, y]], free, Some(3.5))
        };
        let (kept, dropped) = clear_of_start(
            vec![
                // 0.5 m left of the centre: the footprint (half width 1 m) touches it.
                line("through", 0.5, Side::Right),
                // 3 m to the left, free side towards the vehicle: clear.
                line("left kerb", 3.0, Side::Right),
                // 3 m to the right with its free side away from the vehicle: the centre is
                // beyond it within the depth (3.5 m), as if it had started across the kerb.
                line("behind", -3.0, Side::Right),
                // The same line with the free side towards the vehicle: clear.
                line("right kerb", -3.0, Side::Left),
            ],
            [0.0, 0.0, 0.0],
            [4.0, 2.0],
        );
        assert_eq!(dropped, vec!["through".to_string(), "behind".to_string()]);
        let ids: Vec<&str> = kept.iter().map(|o| o.id()).collect();
        assert_eq!(ids, vec!["left kerb", "right kerb"]);
        // Turned a quarter turn, the 4 m length reaches 2 m across: now the kerb at 3 m is
        // clear and one at 1.9 m is touched.
        let (_, dropped) = clear_of_start(
            vec![
                line("at 1.9", 1.9, Side::Right),
                line("left kerb", 3.0, Side::Right),
            ],
            [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            [4.0, 2.0],
        );
        assert_eq!(dropped, vec!["at 1.9".to_string()]);
    }
}
