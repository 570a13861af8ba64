//! NGSIM replays: a recorded manoeuvre segment becomes a scenario. The ego vehicle starts
//! where the human started the segment, with the recorded speed and heading and the recorded
//! footprint; the sequence is one primitive of the segment's kind with the human's duration and
//! end point as its target, and a goal region around where and when the human ended (within
//! [`GOAL_RADIUS`] of the end point, within [`GOAL_TIME`] of the end time): a closed loop
//! (`primo drive`) that slows for traffic reaches it later than the human; every other vehicle of the recording is a moving box with its
//! recorded footprint and poses over the time it was recorded; the road boundaries are those of
//! [`super::road`] for the lanelets the human drove on. The acceleration limit is the human's
//! own: 1.25 times the hypotenuse of the segment's peak longitudinal and lateral accelerations
//! (1 s moving averages, as the data's index gives them). The human's trajectory is kept in
//! `[source] reference` for `primo eval replay`; the planner sees none of its intermediate
//! points.
//!
//! The data are the files of `data/ngsim/` (see its README for provenance and licence):
//! `segments_index.csv`, `scenarios_traffic.csv.gz`, `scenarios_lanelets.csv`.

use super::road::{self, Lanelet};
use super::{read_text, ImportError, Table};
use crate::scenario::{
    GoalState, Limits, Obstacle, Region, Scenario, SequenceEntry, Source, SourceKind, StartState,
    Vehicle,
};

/// A replay's goal region: a circle of this radius (m) about the human's end point.
pub const GOAL_RADIUS: f64 = 2.0;

/// A replay's goal time: the human's end time plus or minus this (s).
pub const GOAL_TIME: f64 = 1.0;
use std::path::Path;

pub use crate::model::library::LANE_KEEP_SPLIT;

/// Factor on the human's peak acceleration that makes a replay's limit.
pub const LIMIT_FACTOR: f64 = 1.25;

/// One segment of the index.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Segment id, e.g. `lane_change_029`.
    pub id: String,
    /// `lane_change`, `turn` or `lane_keep`.
    pub kind: String,
    /// `left`, `right` or `straight`.
    pub direction: String,
    /// The recording it belongs to.
    pub scenario: String,
    /// The driver's vehicle id.
    pub vehicle: u64,
    /// Start time in the recording, s.
    pub t_start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Peak longitudinal and lateral acceleration (1 s moving averages), m/s^2.
    pub peak_lon_lat: [f64; 2],
}

impl Segment {
    /// The library type of the segment's manoeuvre: `<kind>_<direction>`, and for lane keeping
    /// the speed class of the shipped library (`lane_keep_low` below [`LANE_KEEP_SPLIT`] at the
    /// start, `lane_keep_high` from it), as `primo demos ngsim` splits the demonstrations.
    pub fn primitive(&self, v_start: f64) -> String {
        match self.kind.as_str() {
            "lane_keep" if v_start < LANE_KEEP_SPLIT => "lane_keep_low".into(),
            "lane_keep" => "lane_keep_high".into(),
            k => format!("{k}_{}", self.direction),
        }
    }
}

/// One recorded sample of a vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Record {
    vehicle: u64,
    length: f64,
    width: f64,
    t: f64,
    x: f64,
    y: f64,
    speed: f64,
    heading: f64,
}

/// The NGSIM data of one directory.
pub struct Data {
    /// Every segment of the index.
    pub segments: Vec<Segment>,
    /// Records per recording.
    traffic: Vec<(String, Vec<Record>)>,
    lanelets: Vec<(String, Lanelet)>,
}

fn id_of(table: &Table, line: usize, row: &[&str], col: usize) -> Result<u64, ImportError> {
    let v = table.number(line, row, col)?;
    if v >= 0.0 && v.fract() == 0.0 {
        Ok(v as u64)
    } else {
        Err(ImportError::Format {
            file: table.file.clone(),
            at: Some(format!("line {line}")),
            problem: format!("{v} is not a vehicle id"),
        })
    }
}

/// A table whose first column is `scenario`, with the rows of `scenario` only when given.
fn recording_rows<'a>(
    file: &str,
    text: &'a str,
    scenario: Option<&str>,
) -> Result<Table<'a>, ImportError> {
    let t = Table::parse_where(file, text, scenario)?;
    if t.column("scenario")? != 0 {
        return Err(ImportError::Format {
            file: t.file.clone(),
            at: Some("line 1".into()),
            problem: "expected `scenario` as the first column".into(),
        });
    }
    Ok(t)
}

/// Ids in a cell, separated by spaces or semicolons.
fn ids(cell: &str) -> Vec<i64> {
    cell.split([' ', ';'])
        .filter_map(|c| c.parse::<i64>().ok())
        .collect()
}

impl Data {
    /// Reads `segments_index.csv`, `scenarios_traffic.csv.gz` and `scenarios_lanelets.csv` of
    /// `dir`.
    pub fn load(dir: &Path) -> Result<Data, ImportError> {
        Self::load_where(dir, None)
    }

    /// Like [`Data::load`], with the traffic and lanelets of recording `scenario` only (the
    /// index whole): what one replay needs.
    pub fn load_scenario(dir: &Path, scenario: &str) -> Result<Data, ImportError> {
        Self::load_where(dir, Some(scenario))
    }

    fn load_where(dir: &Path, scenario: Option<&str>) -> Result<Data, ImportError> {
        let read = |name: &str| -> Result<(String, String), ImportError> {
            let path = dir.join(name);
            Ok((path.display().to_string(), read_text(&path)?))
        };
        let (file, text) = read("segments_index.csv")?;
        let index = Table::parse(&file, &text)?;
        let c = |n: &str| index.column(n);
        let (cid, ckind, cdir, csc, cveh, ct0, cdur, clon, clat) = (
            c("segment_id")?,
            c("kind")?,
            c("direction")?,
            c("scenario")?,
            c("vehicle_id")?,
            c("t_start")?,
            c("duration")?,
            c("max_abs_a_lon")?,
            c("max_abs_a_lat")?,
        );
        let mut segments = vec![];
        for (line, r) in index.rows() {
            segments.push(Segment {
                id: r[cid].to_string(),
                kind: r[ckind].to_string(),
                direction: r[cdir].to_string(),
                scenario: r[csc].to_string(),
                vehicle: id_of(&index, line, r, cveh)?,
                t_start: index.number(line, r, ct0)?,
                duration: index.number(line, r, cdur)?,
                peak_lon_lat: [index.number(line, r, clon)?, index.number(line, r, clat)?],
            });
        }
        let (file, text) = read("scenarios_traffic.csv.gz")?;
        let tr = recording_rows(&file, &text, scenario)?;
        let c = |n: &str| tr.column(n);
        let cols = [
            c("scenario")?,
            c("vehicle_id")?,
            c("length")?,
            c("width")?,
            c("t")?,
            c("x")?,
            c("y")?,
            c("speed")?,
            c("heading")?,
        ];
        let mut traffic: Vec<(String, Vec<Record>)> = vec![];
        for (line, r) in tr.rows() {
            let n = |k: usize| tr.number(line, r, cols[k]);
            let group = match traffic.iter().rposition(|(s, _)| s == r[cols[0]]) {
                Some(g) => g,
                None => {
                    traffic.push((r[cols[0]].to_string(), vec![]));
                    traffic.len() - 1
                }
            };
            traffic[group].1.push(Record {
                vehicle: id_of(&tr, line, r, cols[1])?,
                length: n(2)?,
                width: n(3)?,
                t: n(4)?,
                x: n(5)?,
                y: n(6)?,
                speed: n(7)?,
                heading: n(8)?,
            });
        }
        let (file, text) = read("scenarios_lanelets.csv")?;
        let la = recording_rows(&file, &text, scenario)?;
        let c = |n: &str| la.column(n);
        let (csc, cid, cb, cx, cy, cadj, csucc) = (
            c("scenario")?,
            c("lanelet_id")?,
            c("bound")?,
            c("x")?,
            c("y")?,
            c("adjacent_same_dir")?,
            c("successors")?,
        );
        let mut lanelets: Vec<(String, Lanelet)> = vec![];
        let mut neighbours: Vec<Vec<i64>> = vec![];
        for (line, r) in la.rows() {
            let id = la.number(line, r, cid)? as i64;
            let p = [la.number(line, r, cx)?, la.number(line, r, cy)?];
            let k = match lanelets
                .iter()
                .rposition(|(s, l)| l.id == id && *s == r[csc])
            {
                Some(k) => k,
                None => {
                    lanelets.push((
                        r[csc].to_string(),
                        Lanelet {
                            id,
                            left: vec![],
                            right: vec![],
                            left_same: None,
                            right_same: None,
                            oncoming: vec![],
                            successors: ids(r[csucc]),
                            predecessors: vec![],
                        },
                    ));
                    neighbours.push(ids(r[cadj]));
                    lanelets.len() - 1
                }
            };
            let l = &mut lanelets[k].1;
            match r[cb] {
                "left" => l.left.push(p),
                "right" => l.right.push(p),
                other => {
                    return Err(ImportError::Format {
                        file: la.file.clone(),
                        at: Some(format!("line {line}")),
                        problem: format!("bound {other:?}: expected left or right"),
                    })
                }
            }
        }
        // Sides of the neighbours, per scenario.
        let mut names: Vec<String> = lanelets.iter().map(|(s, _)| s.clone()).collect();
        names.dedup();
        for name in names {
            let idx: Vec<usize> = (0..lanelets.len())
                .filter(|i| lanelets[*i].0 == name)
                .collect();
            let mut ls: Vec<Lanelet> = idx.iter().map(|i| lanelets[*i].1.clone()).collect();
            let ns: Vec<Vec<i64>> = idx.iter().map(|i| neighbours[*i].clone()).collect();
            road::assign_sides(&mut ls, &ns);
            for (i, l) in idx.into_iter().zip(ls) {
                lanelets[i].1 = l;
            }
        }
        // Predecessors from the successors, per scenario.
        let links: Vec<(String, i64, i64)> = lanelets
            .iter()
            .flat_map(|(s, l)| l.successors.iter().map(move |n| (s.clone(), l.id, *n)))
            .collect();
        for (s, from, to) in links {
            if let Some((_, l)) = lanelets.iter_mut().find(|(t, l)| *t == s && l.id == to) {
                l.predecessors.push(from);
            }
        }
        Ok(Data {
            segments,
            traffic,
            lanelets,
        })
    }

    /// The segments recorded in `scenario` whose driver's record is in the traffic file (those
    /// that can be replayed).
    pub fn replayable(&self) -> Vec<&Segment> {
        self.segments
            .iter()
            .filter(|s| {
                self.traffic
                    .iter()
                    .any(|(sc, r)| *sc == s.scenario && r.iter().any(|r| r.vehicle == s.vehicle))
            })
            .collect()
    }

    /// The replay scenario of segment `segment` of recording `scenario`.
    pub fn replay(&self, scenario: &str, segment: &str) -> Result<Scenario, ImportError> {
        let seg = self
            .segments
            .iter()
            .find(|s| s.id == segment)
            .ok_or_else(|| {
                let mut here: Vec<&str> = self
                    .replayable()
                    .iter()
                    .filter(|s| s.scenario == scenario)
                    .map(|s| s.id.as_str())
                    .collect();
                here.sort();
                ImportError::NotFound {
                    what: format!("segment {segment:?}"),
                    known: if here.is_empty() {
                        format!("no segment of {scenario:?} has its traffic in the data")
                    } else {
                        format!(
                            "the replayable segments of {scenario:?} are {}",
                            here.join(", ")
                        )
                    },
                }
            })?;
        if seg.scenario != scenario {
            return Err(ImportError::NotFound {
                what: format!("segment {segment:?} in scenario {scenario:?}"),
                known: format!("it was recorded in {:?}", seg.scenario),
            });
        }
        let Some((_, recs)) = self.traffic.iter().find(|(s, _)| s == scenario) else {
            let have: Vec<&str> = self.traffic.iter().map(|(s, _)| s.as_str()).collect();
            return Err(ImportError::NotFound {
                what: format!("traffic of scenario {scenario:?}"),
                known: format!("the traffic file has {}", have.join(", ")),
            });
        };
        let eps = 1e-6;
        let t_end = seg.t_start + seg.duration;
        let ego: Vec<&Record> = recs
            .iter()
            .filter(|r| r.vehicle == seg.vehicle && r.t >= seg.t_start - eps && r.t <= t_end + eps)
            .collect();
        if ego.len() < 2 {
            return Err(ImportError::Unusable(format!(
                "segment {segment:?}: the traffic file has {} samples of vehicle {} between {} s and {t_end} s; expected the whole segment",
                ego.len(),
                seg.vehicle,
                seg.t_start
            )));
        }
        let first = ego[0];
        let last = ego[ego.len() - 1];
        // Times from the plan's start, on the recording's 1 us grid (no round-off tails).
        let since = |t: f64| ((t - first.t) * 1e6).round() / 1e6;
        let reference: Vec<[f64; 4]> = ego
            .iter()
            .map(|r| [since(r.t), r.x, r.y, r.heading])
            .collect();
        // Other vehicles: one moving box each, its poses over its whole record.
        let mut obstacles: Vec<Obstacle> = vec![];
        // Records grouped by vehicle, in order of first appearance.
        let mut by_vehicle: Vec<(u64, Vec<&Record>)> = vec![];
        for r in recs.iter().filter(|r| r.vehicle != seg.vehicle) {
            match by_vehicle.iter().rposition(|(v, _)| *v == r.vehicle) {
                Some(g) => by_vehicle[g].1.push(r),
                None => by_vehicle.push((r.vehicle, vec![r])),
            }
        }
        for (v, mine) in by_vehicle {
            obstacles.push(
                Obstacle::oriented_box(
                    format!("vehicle {v}"),
                    [0.0, 0.0],
                    [mine[0].length, mine[0].width],
                    0.0,
                )
                .with_trajectory(
                    mine.iter()
                        .map(|r| [since(r.t), r.x, r.y, r.heading])
                        .collect(),
                ),
            );
        }
        let lanelets: Vec<Lanelet> = self
            .lanelets
            .iter()
            .filter(|(s, _)| s == scenario)
            .map(|(_, l)| l.clone())
            .collect();
        let path: Vec<[f64; 3]> = ego.iter().map(|r| [r.x, r.y, r.heading]).collect();
        let roads = road::road_of(&lanelets, &path, &[]);
        // The road's boundaries are map data: a plan may graze them as the human's own
        // recorded trajectory does (`collision::MAP_GRAZE`).
        obstacles.extend(
            road::boundaries(&lanelets, &roads, road::Oncoming::ByDirection)
                .into_iter()
                .map(Obstacle::from_map),
        );
        let peak = seg.peak_lon_lat[0].hypot(seg.peak_lon_lat[1]);
        if peak.is_nan() || peak <= 0.0 {
            return Err(ImportError::Unusable(format!(
                "segment {segment:?}: the index gives no peak acceleration, so there is no human limit"
            )));
        }
        let mut sc = Scenario::new(
            StartState::new([first.x, first.y], first.heading, first.speed),
            vec![SequenceEntry::new(
                seg.primitive(first.speed),
                since(last.t),
                [last.x, last.y],
            )],
        );
        sc.goal = vec![GoalState::new()
            .with_region(Region::Circle {
                center: [last.x, last.y],
                radius: GOAL_RADIUS,
            })
            .with_time(
                (since(last.t) - GOAL_TIME).max(0.0),
                since(last.t) + GOAL_TIME,
            )];
        sc.vehicle = Vehicle::new(first.length, first.width);
        sc.limits = Some(Limits::accel(LIMIT_FACTOR * peak));
        sc.obstacles = obstacles;
        sc.source = Some(Source {
            kind: SourceKind::Ngsim,
            name: scenario.into(),
            segment: Some(segment.into()),
            ego: Some(seg.vehicle),
            t_start: Some(first.t),
            planning_problem: None,
            time_step: None,
            initial_time_step: None,
            version: None,
            human_peak_lon_lat: Some(seg.peak_lon_lat),
            unsupported: vec![],
            reference,
        });
        sc.validate().map_err(|inv| {
            ImportError::Unusable(format!(
                "segment {segment:?}: the replay is not a valid scenario: {inv}"
            ))
        })?;
        Ok(sc)
    }
}
