//! The joining evaluation of the paper's Table 2 (`primo eval joining`, SPEC.md §3): a
//! scenario planned with the simple joining (the paper's baseline), the proposed joining and,
//! where it sets limits, the optimiser; the figures of each and the ratio of the largest
//! acceleration within 1 s of the joins, proposed (or optimised) over simple. The Table 2
//! protocol's scenarios ([`table2_scenario`]) and the relearning with the paper's gate
//! (`m = 0`, [`paper_gate_library`]) live here too.

use crate::learn::{self, demo};
use crate::model::dynamics::Integrator;
use crate::model::library::Library;
use crate::plan::check::norm;
use crate::plan::join::{self, Aim, Entry, JoinError, Start};
use crate::plan::{self, JoinMode, Plan, PlanError};
use crate::scenario::{KernelWidth, Limits, Protocol, Scenario, SequenceEntry, StartState};
use serde::Serialize;

/// A scenario of the paper's Table 2 protocol (SPEC.md §3) for the types `ids` of `lib`:
/// each primitive with its type's mean duration rounded to `dt`, the first started at the
/// first type's mean initial speed (along the heading), and targets at the ends of the simple
/// chain of each type's mean goal and mean `s`, so that the simple joining meets them exactly
/// and the comparison is about the transitions alone.
pub fn table2_scenario(lib: &Library, ids: &[&str], dt: f64) -> Result<Scenario, PlanError> {
    if ids.is_empty() {
        return Err(PlanError::Join(JoinError::Empty));
    }
    let mut tys = vec![];
    for id in ids {
        tys.push(lib.get(id).map_err(PlanError::Library)?);
    }
    let v0 = tys[0].nominal.v0;
    let speed = norm(v0[0], v0[1]);
    let start = Start {
        pos: [0.0, 0.0],
        vel: [speed, 0.0],
        heading: 0.0,
    };
    let entries: Vec<Entry> = tys
        .iter()
        .map(|ty| Entry {
            ty,
            duration: join::round_duration(ty.nominal.duration, dt),
            goal: [0.0, 0.0],
            s_x: ty.shape.s_mean_x.clone(),
            s_y: ty.shape.s_mean_y.clone(),
        })
        .collect();
    let aims: Vec<Aim> = tys.iter().map(|t| Aim::Local(t.nominal.goal)).collect();
    let chain = join::simple(
        &start,
        &entries,
        &aims,
        Some([speed, 0.0]),
        dt,
        &Integrator::default(),
    )
    .map_err(PlanError::Join)?;
    let mut t_end = 0.0;
    let sequence = entries
        .iter()
        .map(|e| {
            t_end += e.duration;
            let i = (t_end / dt).round() as usize;
            SequenceEntry {
                primitive: e.ty.id.clone(),
                duration: e.duration,
                target: [chain.p[0][i], chain.p[1][i]],
                s: None,
            }
        })
        .collect();
    let mut sc = Scenario::new(
        StartState {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
            speed,
        },
        sequence,
    );
    sc.dt = dt;
    sc.protocol = Some(Protocol::Table2);
    Ok(sc)
}

/// The types of a scenario relearned from their own demonstrations with the paper's gate
/// (`m = 0`), every other learning setting as recorded with the type.
pub fn paper_gate_library(lib: &Library, sc: &Scenario) -> Result<Library, crate::Error> {
    let mut types = std::collections::BTreeMap::new();
    for e in &sc.sequence {
        if types.contains_key(&e.primitive) {
            continue;
        }
        let ty = lib.get(&e.primitive)?;
        let demos = demo::read_file(&ty.demos_path(&lib.dir))?;
        let mut settings = learn::settings_of(ty, None);
        settings.model.gate_delay = 0.0;
        let learned = learn::learn(&ty.id, &demos, &ty.learning.demos, &settings)?;
        types.insert(ty.id.clone(), learned.ty);
    }
    Ok(Library {
        dir: lib.dir.clone(),
        types,
    })
}

/// How a scenario is evaluated ([`evaluate`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Options {
    /// Relearn the scenario's types with the paper's gate (`m = 0`) first; a Table 2
    /// scenario is then made anew from the relearned types, so that the simple joining meets
    /// its targets again.
    pub paper_gate: bool,
    /// The kernel-width variant, instead of the scenario's.
    pub width: Option<KernelWidth>,
    /// The acceleration limit, instead of the scenario's (adds `[limits]` when it has none).
    pub accel: Option<f64>,
}

/// The Table 2 figures of one plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Figures {
    /// Largest acceleration, m/s^2.
    pub a_max: f64,
    /// Largest acceleration within 1 s of the joins, m/s^2.
    pub a_max_join: f64,
    /// Each target's distance to the path, m.
    pub dd: Vec<f64>,
    /// Generations of the angle iteration.
    pub iterations: usize,
    /// Whether the plan keeps the scenario's limits (none without limits).
    pub compliant: Option<bool>,
}

impl Figures {
    /// The figures of `p`.
    pub fn of(p: &Plan) -> Figures {
        Figures {
            a_max: p.metrics.a_max,
            a_max_join: p.metrics.a_max_join,
            dd: p.metrics.delta_d.clone(),
            iterations: p.iterations,
            compliant: p.compliance.as_ref().map(|c| c.compliant),
        }
    }
}

/// One scenario's joining evaluation.
#[derive(Debug)]
pub struct Joining {
    /// The scenario as evaluated (after the options).
    pub scenario: Scenario,
    /// The simple joining's figures.
    pub simple: Figures,
    /// The proposed joining's figures.
    pub proposed: Figures,
    /// `proposed.a_max_join / simple.a_max_join`.
    pub ratio_join: f64,
    /// With limits: the optimised plan's figures and its ratio over the simple joining's, or
    /// why the optimiser found no plan (a result of the evaluation, not its failure).
    pub optimised: Option<Result<(Figures, f64), PlanError>>,
}

/// Evaluates the joining of `sc` with the types of `lib` (see the module's text). `Err` when
/// the scenario cannot be planned at all (wrong input, a type that cannot be relearned);
/// an optimised plan that cannot be had is in [`Joining::optimised`] instead.
pub fn evaluate(sc: &Scenario, lib: &Library, options: &Options) -> Result<Joining, crate::Error> {
    let mut sc = sc.clone();
    if let Some(w) = options.width {
        sc.planner.kernel_width = w;
    }
    let relearned;
    let lib = if options.paper_gate {
        relearned = paper_gate_library(lib, &sc)?;
        if sc.protocol == Some(Protocol::Table2) {
            let ids: Vec<&str> = sc.sequence.iter().map(|e| e.primitive.as_str()).collect();
            let mut again = table2_scenario(&relearned, &ids, sc.dt)?;
            again.planner = sc.planner;
            again.limits = sc.limits;
            again.optimiser = sc.optimiser;
            sc = again;
        }
        &relearned
    } else {
        lib
    };
    if let Some(a) = options.accel {
        let mut l = sc.limits.unwrap_or(Limits::accel(a));
        l.accel = a;
        sc.limits = Some(l);
    }
    let simple = plan::plan(&sc, lib, JoinMode::Simple)?;
    let proposed = plan::plan(&sc, lib, JoinMode::Proposed)?;
    let optimised = sc.limits.map(|_| {
        plan::plan_optimised(&sc, lib).map(|(optimised, _)| {
            let ratio = optimised.metrics.a_max_join / simple.metrics.a_max_join;
            (Figures::of(&optimised), ratio)
        })
    });
    Ok(Joining {
        ratio_join: proposed.metrics.a_max_join / simple.metrics.a_max_join,
        simple: Figures::of(&simple),
        proposed: Figures::of(&proposed),
        optimised,
        scenario: sc,
    })
}
