//! `primo._primo`: the Python bindings of primo's library (not of its command line). The
//! package `primo` (python/primo) re-exports it; `primo/_primo.pyi` types it.
//!
//! What crosses the boundary: a request is parsed by the crate's own scenario reader (a TOML
//! file or string, or a dict turned into TOML first, so every request meets the same
//! validation and messages as `primo plan`'s); a plan stays a Rust value, its columns copied
//! into numpy arrays when asked for; figures and reports are the JSON the command line prints,
//! as Python objects. Planning releases the GIL. Every error is one exception class per kind
//! of the command line's contract (`primo::ErrorKind`), with the crate's message.

use numpy::PyArray1;
use primo::plan::drive::{DriveSettings, Replan, State};
use primo::plan::planner::Selection as CoreSelection;
use primo::scenario::{Obstacle, Scenario};
use primo::ErrorKind;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

pyo3::create_exception!(
    primo,
    PrimoError,
    PyException,
    "Any error of primo: `kind` is the command line's error kind, `status` its exit status."
);
pyo3::create_exception!(
    primo,
    InputError,
    PrimoError,
    "The input is wrong: a malformed or missing file, a bad value, an unknown type (exit 2)."
);
pyo3::create_exception!(
    primo,
    OutputError,
    PrimoError,
    "An output could not be written (exit 4)."
);
pyo3::create_exception!(
    primo,
    NoPlanError,
    PrimoError,
    "No plan was found (exit 3); the subclass says why."
);
pyo3::create_exception!(
    primo,
    InfeasibleError,
    NoPlanError,
    "No plan keeps the limits, proven; the message names the smallest feasible limit."
);
pyo3::create_exception!(
    primo,
    BlockedError,
    NoPlanError,
    "An obstacle blocks the plan: it cannot avoid it within the limits."
);
pyo3::create_exception!(
    primo,
    BudgetError,
    NoPlanError,
    "The optimiser's work budget or time limit ran out."
);
pyo3::create_exception!(
    primo,
    NoConvergenceError,
    NoPlanError,
    "An iteration did not settle."
);
pyo3::create_exception!(
    primo,
    SolverError,
    NoPlanError,
    "The convex solver stopped."
);
pyo3::create_exception!(
    primo,
    NoCandidateError,
    NoPlanError,
    "sequence = \"auto\": no candidate was planned at all."
);

/// The exception class of `kind`.
fn class_of(py: Python<'_>, kind: ErrorKind) -> Bound<'_, pyo3::types::PyType> {
    match kind {
        ErrorKind::Input => py.get_type::<InputError>(),
        ErrorKind::Output => py.get_type::<OutputError>(),
        ErrorKind::Infeasible => py.get_type::<InfeasibleError>(),
        ErrorKind::Blocked => py.get_type::<BlockedError>(),
        ErrorKind::Budget => py.get_type::<BudgetError>(),
        ErrorKind::NoConvergence => py.get_type::<NoConvergenceError>(),
        ErrorKind::Solver => py.get_type::<SolverError>(),
        ErrorKind::NoCandidate => py.get_type::<NoCandidateError>(),
        _ => py.get_type::<PrimoError>(),
    }
}

/// A failure on the Rust side: a crate error, one of these bindings' own, or a selection
/// without any candidate's plan (its ranking goes with the exception).
enum Fail {
    Core(primo::Error),
    Kind(ErrorKind, String),
    NoCandidate(String, Selection),
}

impl<E: Into<primo::Error>> From<E> for Fail {
    fn from(e: E) -> Self {
        Fail::Core(e.into())
    }
}

impl From<Fail> for PyErr {
    fn from(f: Fail) -> PyErr {
        Python::attach(|py| {
            let (kind, message, details, selection) = match f {
                Fail::Core(e) => (
                    e.kind(),
                    e.to_string(),
                    serde_json::Value::Object(e.details()),
                    None,
                ),
                Fail::Kind(k, m) => (k, m, serde_json::json!({}), None),
                Fail::NoCandidate(m, s) => {
                    (ErrorKind::NoCandidate, m, serde_json::json!({}), Some(s))
                }
            };
            let made = (|| -> PyResult<PyErr> {
                let e = class_of(py, kind).call1((message.clone(),))?;
                e.setattr("details", to_py(py, &details)?)?;
                if let Some(s) = selection {
                    e.setattr("selection", Py::new(py, s)?)?;
                }
                Ok(PyErr::from_value(e))
            })();
            made.unwrap_or_else(|e| e)
        })
    }
}

fn input(message: impl Into<String>) -> Fail {
    Fail::Kind(ErrorKind::Input, message.into())
}

/// A JSON value as the Python object `json.loads` makes of it.
fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

fn json_of<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

// ---------------------------------------------------------------------------------------------
// Library

/// A primitive library: a directory of learned types (`<type>.toml`).
#[pyclass(module = "primo._primo", frozen)]
struct Library {
    lib: Arc<primo::Library>,
}

#[pymethods]
impl Library {
    /// Loads and validates the library in directory `path`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Library> {
        let lib = py
            .detach(|| primo::Library::load(&path))
            .map_err(Fail::from)?;
        Ok(Library { lib: Arc::new(lib) })
    }

    /// The library's directory.
    #[getter]
    fn path(&self) -> String {
        self.lib.dir.display().to_string()
    }

    /// The ids of its types, sorted.
    fn types(&self) -> Vec<String> {
        self.lib.types.keys().cloned().collect()
    }

    /// The type `id` (an unknown id is an `InputError` naming the known ones).
    fn get(&self, id: &str) -> PyResult<PrimitiveType> {
        let ty = self.lib.get(id).map_err(Fail::from)?;
        Ok(PrimitiveType { ty: ty.clone() })
    }

    fn __len__(&self) -> usize {
        self.lib.types.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Library({:?}, types={:?})",
            self.lib.dir.display().to_string(),
            self.types()
        )
    }
}

/// One learned primitive type and its figures.
#[pyclass(module = "primo._primo", frozen)]
struct PrimitiveType {
    ty: primo::PrimitiveType,
}

#[pymethods]
impl PrimitiveType {
    /// Its id, e.g. `lane_change_left`.
    #[getter]
    fn id(&self) -> String {
        self.ty.id.clone()
    }

    /// The number of basis shapes `J`.
    #[getter]
    fn j(&self) -> usize {
        self.ty.j()
    }

    /// The number of demonstrations it was learned from, `Q`.
    #[getter]
    fn q(&self) -> usize {
        self.ty.q()
    }

    /// The number of kernels.
    #[getter]
    fn kernels(&self) -> usize {
        self.ty.model.kernels()
    }

    /// The demonstrations' mean duration, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.ty.nominal.duration
    }

    /// The demonstrations' durations, `(min, max)`, s.
    #[getter]
    fn duration_range(&self) -> (f64, f64) {
        let r = &self.ty.nominal.duration_range;
        (r[0], r[1])
    }

    /// The demonstrations' start speeds, `(min, max)`, m/s.
    #[getter]
    fn speed_range(&self) -> (f64, f64) {
        let r = &self.ty.nominal.speed0_range;
        (r[0], r[1])
    }

    /// The mean goal (end point in the start's frame), m.
    #[getter]
    fn goal(&self) -> (f64, f64) {
        (self.ty.nominal.goal[0], self.ty.nominal.goal[1])
    }

    /// The singular values of the demonstrated forcing, `(x, y)`.
    #[getter]
    fn singular_values(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.ty.shape.singular_values_x.clone(),
            self.ty.shape.singular_values_y.clone(),
        )
    }

    /// The whole type as a dict (the fields of its TOML file).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.ty))
    }

    fn __repr__(&self) -> String {
        format!(
            "PrimitiveType({:?}, J={}, Q={}, kernels={}, duration={})",
            self.ty.id,
            self.ty.j(),
            self.ty.q(),
            self.ty.model.kernels(),
            self.ty.nominal.duration
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Requests

/// A planning request, validated: a scenario in primo's TOML format (docs/scenario.md).
#[pyclass(module = "primo._primo", frozen)]
#[derive(Clone)]
struct Request {
    sc: Arc<Scenario>,
    /// The file it was read from (relative `library` paths are relative to it).
    file: Option<PathBuf>,
}

/// Python data as JSON text (`json.dumps`, no NaN or infinity).
fn json_text(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let kwargs = PyDict::new(obj.py());
    kwargs.set_item("allow_nan", false)?;
    obj.py()
        .import("json")?
        .call_method("dumps", (obj,), Some(&kwargs))?
        .extract()
}

/// A dict as TOML text, through JSON (the crate's reader then validates it).
fn toml_of_mapping(obj: &Bound<'_, PyAny>) -> Result<String, Fail> {
    let text = json_text(obj).map_err(|e| {
        input(format!(
            "the request dict holds what a scenario file cannot (only str, int, float, bool, lists and dicts; no NaN or infinity): {e}"
        ))
    })?;
    let value: toml::Value = serde_json::from_str(&text).map_err(|e| {
        input(format!(
            "the request dict holds what a scenario file cannot (None is no TOML value): {e}"
        ))
    })?;
    toml::to_string(&value).map_err(|e| input(format!("the request dict cannot be TOML: {e}")))
}

impl Request {
    fn from_any(obj: &Bound<'_, PyAny>) -> Result<Request, Fail> {
        if let Ok(r) = obj.cast::<Request>() {
            return Ok(r.get().clone());
        }
        if obj.is_instance_of::<PyDict>() {
            let text = toml_of_mapping(obj)?;
            return Ok(Request {
                sc: Arc::new(Scenario::from_toml("<dict>", &text)?),
                file: None,
            });
        }
        if let Ok(s) = obj.cast::<PyString>() {
            let s = s.to_string();
            // An existing file is a path; else TOML text has a newline or a `key = value`, and
            // anything else is a path (a missing one: an error naming it).
            if !std::path::Path::new(&s).is_file() && (s.contains('\n') || s.contains('=')) {
                return Ok(Request {
                    sc: Arc::new(Scenario::from_toml("<string>", &s)?),
                    file: None,
                });
            }
            return Request::from_path(PathBuf::from(s));
        }
        if let Ok(p) = obj.extract::<PathBuf>() {
            return Request::from_path(p);
        }
        Err(input(format!(
            "a request is a primo.Request, a TOML file's path, TOML text or a dict, not {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        )))
    }

    fn from_path(path: PathBuf) -> Result<Request, Fail> {
        Ok(Request {
            sc: Arc::new(Scenario::load(&path)?),
            file: Some(path),
        })
    }
}

#[pymethods]
impl Request {
    /// A request from a TOML file, a dict, or TOML text (a string that names no file and has a
    /// newline or `=`; any other string is a path).
    #[new]
    fn new(request: &Bound<'_, PyAny>) -> PyResult<Request> {
        Ok(Request::from_any(request)?)
    }

    /// Reads the scenario file `path`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Request> {
        Ok(Request::from_path(path)?)
    }

    /// Parses scenario TOML; `name` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Request> {
        Ok(Request {
            sc: Arc::new(Scenario::from_toml(name, text).map_err(Fail::from)?),
            file: None,
        })
    }

    /// A request from a dict in the scenario file's layout.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Request> {
        Ok(Request::from_any(d.as_any())?)
    }

    /// The request as scenario TOML.
    fn to_toml(&self) -> String {
        self.sc.to_toml()
    }

    /// The request as a dict in the scenario file's layout.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&*self.sc))
    }

    /// The file it was read from, if any.
    #[getter]
    fn file(&self) -> Option<String> {
        self.file.as_ref().map(|f| f.display().to_string())
    }

    /// The library directory it names (`library`, relative to its file), if any.
    #[getter]
    fn library(&self) -> Option<String> {
        self.sc.library.as_ref().map(|_| {
            self.sc
                .library_dir(self.file.as_deref(), std::path::Path::new("library"))
                .display()
                .to_string()
        })
    }

    /// The output interval, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.sc.dt
    }

    /// What the scenario reader warns of (what `primo plan` prints as `warning: ...`).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.sc.warnings().iter().map(|w| w.to_string()).collect()
    }

    /// Whether the sequence is chosen by selection (`sequence = "auto"`).
    #[getter]
    fn selects(&self) -> bool {
        self.sc.select.is_some()
    }

    fn __repr__(&self) -> String {
        match &self.file {
            Some(f) => format!("Request.load({:?})", f.display().to_string()),
            None => format!(
                "Request(<{} primitives>)",
                if self.sc.select.is_some() {
                    "auto".to_string()
                } else {
                    self.sc.sequence.len().to_string()
                }
            ),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Plans

/// A planned trajectory: its samples as numpy arrays, its figures and verdict.
#[pyclass(module = "primo._primo", frozen)]
struct Plan {
    p: primo::Plan,
    /// The request it answers (for a selection: the chosen candidate's).
    request: Arc<Scenario>,
}

impl Plan {
    fn column<'py>(
        &self,
        py: Python<'py>,
        f: fn(&primo::plan::Sample) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.p.samples.iter().map(f).collect())
    }
}

#[pymethods]
impl Plan {
    /// Times, s.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.t)
    }
    /// Positions x, m.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.x)
    }
    /// Positions y, m.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.y)
    }
    /// Velocities x, m/s.
    #[getter]
    fn vx<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.vx)
    }
    /// Velocities y, m/s.
    #[getter]
    fn vy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.vy)
    }
    /// Accelerations x, m/s^2.
    #[getter]
    fn ax<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.ax)
    }
    /// Accelerations y, m/s^2.
    #[getter]
    fn ay<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.ay)
    }
    /// Headings (the velocity's direction), rad.
    #[getter]
    fn heading<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.heading)
    }
    /// Speeds, m/s.
    #[getter]
    fn speed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.speed)
    }
    /// Accelerations along the velocity, m/s^2.
    #[getter]
    fn a_lon<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.a_lon)
    }
    /// Accelerations across the velocity (positive to the left), m/s^2.
    #[getter]
    fn a_lat<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.a_lat)
    }
    /// Jerk (the acceleration's rate of change), m/s^3.
    #[getter]
    fn jerk<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.jerk)
    }
    /// Path curvature, 1/m.
    #[getter]
    fn curvature<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.curvature)
    }

    /// The output interval, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.p.dt
    }

    /// The number of samples.
    fn __len__(&self) -> usize {
        self.p.samples.len()
    }

    /// Whether it is a success: keeps every limit, touches no obstacle and meets its goal
    /// (without one: ends at its final target), the command line's exit status 0.
    #[getter]
    fn ok(&self) -> bool {
        self.p.problems().is_empty()
    }

    /// Why it is not a success, a sentence each (the command line's exit-1 reasons).
    #[getter]
    fn problems(&self) -> Vec<String> {
        self.p.problems()
    }

    /// The verdict as `primo plan --json` gives it: `{"status": 0 or 1, "problems": [...]}`.
    #[getter]
    fn verdict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let problems = self.p.problems();
        let v = serde_json::json!({"status": if problems.is_empty() { 0 } else { 1 }, "problems": problems});
        to_py(py, &v)
    }

    /// Limit compliance: `None` without limits, else `True` when every limit holds.
    #[getter]
    fn compliant(&self) -> Option<bool> {
        self.p.compliance.as_ref().map(|c| c.compliant)
    }

    /// The checker's metrics (peaks, their times, end distances) as a dict.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.p.metrics))
    }

    /// The judgement against the request's goal region, part by part (time, position,
    /// speed, orientation), as a dict; `None` when the request has no goal.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.p.goal))
    }

    /// The first contact with an obstacle as a dict, `None` when collision-free.
    #[getter]
    fn collision<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.p.collision))
    }

    /// The optimiser's report as a dict (`None` for a plan that was not optimised).
    #[getter]
    fn optimiser<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.p.optimiser))
    }

    /// Every figure `primo plan --json` prints for a plan (metrics, compliance and violations,
    /// goal, collision, between-sample peaks, ...), as a dict.
    #[getter]
    fn figures<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &primo::output::samples::figures_json(&self.p))
    }

    /// The request the plan answers (for a selection: the chosen candidate's).
    #[getter]
    fn request(&self) -> Request {
        Request {
            sc: self.request.clone(),
            file: None,
        }
    }

    /// The samples as `primo plan --out plan.csv` writes them.
    fn to_csv(&self) -> String {
        primo::output::samples::to_string(&self.p, primo::output::samples::Format::Csv)
    }

    /// The samples as `primo plan --out plan.json` writes them.
    fn to_json(&self) -> String {
        primo::output::samples::to_string(&self.p, primo::output::samples::Format::Json)
    }

    /// Writes the samples to `path` (`.csv` or `.json`), atomically (`OutputError` when it
    /// cannot be written, `InputError` for another extension).
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        use primo::output::samples::{self, Format};
        let format = Format::of_path(&path).ok_or_else(|| {
            input(format!(
                "{}: the extension must be .csv or .json",
                path.display()
            ))
        })?;
        let text = samples::to_string(&self.p, format);
        py.detach(|| primo::model::library::write_atomic(&path, text.as_bytes()))
            .map_err(|source| {
                Fail::from(primo::Error::Write {
                    path: path.display().to_string(),
                    source,
                })
            })?;
        Ok(())
    }

    /// The plan as a CommonRoad solution document (XML), for a request imported from
    /// CommonRoad; `computation_time` in seconds is written into it.
    #[pyo3(signature = (computation_time = 0.0))]
    fn commonroad_solution(&self, computation_time: f64) -> PyResult<String> {
        Ok(
            primo::output::commonroad::solution(&self.request, &self.p, computation_time)
                .map_err(Fail::from)?,
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan({} samples, {:.2} s, ok={})",
            self.p.samples.len(),
            self.p.samples.last().map_or(0.0, |s| s.t),
            if self.ok() { "True" } else { "False" }
        )
    }
}

/// The result of a selection: every candidate ranked, the best (or, without an accepted
/// one, the one closest to the goal).
#[pyclass(module = "primo._primo", frozen)]
struct Selection {
    sel: CoreSelection,
    request: Arc<Scenario>,
}

impl Selection {
    fn plan_at(&self, i: Option<usize>) -> Option<Plan> {
        let r = &self.sel.ranking[i?];
        Some(Plan {
            p: r.plan()?.clone(),
            request: Arc::new(r.request(&self.request)),
        })
    }
}

#[pymethods]
impl Selection {
    /// The best accepted candidate's plan, `None` when no candidate is compliant and
    /// collision-free.
    #[getter]
    fn best(&self) -> Option<Plan> {
        self.plan_at(self.sel.best)
    }

    /// Without an accepted candidate, the plan closest to the goal.
    #[getter]
    fn closest(&self) -> Option<Plan> {
        self.plan_at(self.sel.closest)
    }

    /// The plan `primo plan` returns: the best, else the closest (`None`: no candidate has a
    /// plan).
    #[getter]
    fn plan(&self) -> Option<Plan> {
        self.plan_at(self.sel.best.or(self.sel.closest))
    }

    /// Every candidate, in rank order, as `primo plan --json`'s `ranking` gives them (dicts).
    #[getter]
    fn ranking<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.sel.ranking))
    }

    fn __repr__(&self) -> String {
        format!(
            "Selection({} candidates, best={})",
            self.sel.ranking.len(),
            self.sel.best.map_or("None".to_string(), |b| b.to_string())
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The planner

/// The embedded planner: a library and the bases it keeps between calls. Thread-safe.
#[pyclass(module = "primo._primo", frozen)]
struct Planner {
    inner: Arc<primo::Planner>,
    library: Arc<primo::Library>,
}

/// A request planned as `primo plan` plans it: a selection request's chosen candidate (the best,
/// else the closest to the goal), else the request's own sequence.
fn plan_as_cli(planner: &primo::Planner, sc: &Arc<Scenario>) -> Result<Plan, Fail> {
    if sc.select.is_some() {
        let sel = planner.select(sc)?;
        let s = Selection {
            sel,
            request: sc.clone(),
        };
        return match s.plan() {
            Some(p) => Ok(p),
            None => Err(Fail::NoCandidate(
                "no candidate is compliant and collision-free (the exception's selection ranks them with the reasons): raise the limits, add longer durations or other sequences".into(),
                s,
            )),
        };
    }
    Ok(Plan {
        p: planner.plan_verified(sc)?,
        request: sc.clone(),
    })
}

#[pymethods]
impl Planner {
    /// A planner over `library` (a `primo.Library` or a library directory's path).
    #[new]
    fn new(py: Python<'_>, library: &Bound<'_, PyAny>) -> PyResult<Planner> {
        let lib = match library.cast::<Library>() {
            Ok(l) => l.get().lib.clone(),
            Err(_) => Library::load(py, library.extract()?)?.lib,
        };
        Ok(Planner {
            inner: Arc::new(primo::Planner::new((*lib).clone())),
            library: lib,
        })
    }

    /// Its library.
    #[getter]
    fn library(&self) -> Library {
        Library {
            lib: self.library.clone(),
        }
    }

    /// Plans `request` (a `primo.Request`, a TOML path, TOML text or a dict) as `primo plan
    /// --library DIR` does: with `[limits]` the optimiser's plan, otherwise the proposed
    /// joining; a `sequence = "auto"` request's chosen candidate. The planner's library is
    /// used whatever `library` the request names. A returned plan may still miss (see
    /// `Plan.ok`); no plan at all is a `NoPlanError` (a `NoCandidateError` carries the
    /// `selection` that ranks the candidates), wrong input an `InputError`; every exception
    /// has the command line's JSON error keys beside kind and message as `details`.
    fn plan(&self, py: Python<'_>, request: &Bound<'_, PyAny>) -> PyResult<Plan> {
        let sc = Request::from_any(request)?.sc;
        let planner = self.inner.clone();
        Ok(py.detach(move || plan_as_cli(&planner, &sc))?)
    }

    /// Selects the sequence of a `sequence = "auto"` request: every candidate planned and
    /// ranked.
    fn select(&self, py: Python<'_>, request: &Bound<'_, PyAny>) -> PyResult<Selection> {
        let sc = Request::from_any(request)?.sc;
        let planner = self.inner.clone();
        let sel = py.detach(|| planner.select(&sc)).map_err(Fail::from)?;
        Ok(Selection { sel, request: sc })
    }

    /// Re-plans `previous`'s request from a new start (position, heading in rad, speed in
    /// m/s), warm-started from it (`Planner::replan`).
    fn replan(
        &self,
        py: Python<'_>,
        previous: &Plan,
        position: [f64; 2],
        heading: f64,
        speed: f64,
    ) -> PyResult<Plan> {
        let start = primo::scenario::StartState::new(position, heading, speed);
        let planner = self.inner.clone();
        let p = py
            .detach(|| planner.replan(&previous.p, start))
            .map_err(Fail::from)?;
        let mut request = (*previous.request).clone();
        request.start = start;
        Ok(Plan {
            p,
            request: Arc::new(request),
        })
    }

    /// Forgets the kept bases.
    fn clear(&self) {
        self.inner.clear()
    }

    /// How many bases it keeps.
    #[getter]
    fn cached_bases(&self) -> usize {
        self.inner.cached_bases()
    }

    fn __repr__(&self) -> String {
        format!("Planner({:?})", self.library.dir.display().to_string())
    }
}

/// The times, in seconds, of `n` calls of the Rust `Planner::plan` (or the selection) on
/// `request`, timed in Rust: the overhead benchmark's reference (python/bench/overhead.py).
#[pyfunction]
fn _time_rust_plans(
    py: Python<'_>,
    planner: &Planner,
    request: &Request,
    n: usize,
) -> PyResult<Vec<f64>> {
    if n > 1_000_000 {
        return Err(input(format!("n = {n}: at most a million calls")).into());
    }
    let planner = planner.inner.clone();
    let sc = request.sc.clone();
    Ok(py.detach(move || -> Result<Vec<f64>, Fail> {
        let mut times = Vec::with_capacity(n);
        for _ in 0..n {
            let started = std::time::Instant::now();
            let p = plan_as_cli(&planner, &sc)?;
            times.push(started.elapsed().as_secs_f64());
            drop(p);
        }
        Ok(times)
    })?)
}

// ---------------------------------------------------------------------------------------------
// Driving

/// The vehicle's executed state at a step.
fn state_of(position: [f64; 2], velocity: [f64; 2], acceleration: [f64; 2]) -> State {
    State {
        pos: position,
        vel: velocity,
        acc: acceleration,
    }
}

/// The obstacles of a step: the request's own (their trajectories as it gives them), or a
/// list of dicts in the scenario's `[[obstacles]]` layout.
fn world_of(
    request: &Scenario,
    obstacles: Option<&Bound<'_, PyAny>>,
) -> Result<Vec<Obstacle>, Fail> {
    let Some(o) = obstacles else {
        return Ok(request.obstacles.clone());
    };
    let text = json_text(o).map_err(|e| input(format!("obstacles: not a list of dicts: {e}")))?;
    serde_json::from_str(&text).map_err(|e| {
        input(format!(
            "obstacles: not a list of the scenario's [[obstacles]] tables: {e}"
        ))
    })
}

/// The request a drive drives: a selection request's chosen candidate, else the request.
fn driven_request(planner: &primo::Planner, sc: &Arc<Scenario>) -> Result<Scenario, Fail> {
    if sc.select.is_none() {
        return Ok((**sc).clone());
    }
    let sel = planner.select(sc)?;
    let pick = sel.best.or(sel.closest).ok_or_else(|| {
        Fail::Kind(
            ErrorKind::NoCandidate,
            "no candidate of the selection has a plan to drive".into(),
        )
    })?;
    Ok(sel.ranking[pick].request(sc))
}

fn replan_of(replan: &str) -> Result<Replan, Fail> {
    match replan {
        "when_needed" => Ok(Replan::WhenNeeded),
        "always" => Ok(Replan::Always),
        other => Err(input(format!(
            "replan = {other:?}: expected \"when_needed\" or \"always\""
        ))),
    }
}

/// A request driven in a closed loop: call `step` every cycle with the executed state.
#[pyclass(module = "primo._primo", frozen)]
struct Drive {
    inner: Mutex<primo::plan::drive::Drive>,
    planner: Arc<primo::Planner>,
    /// The request driven (the drive never changes it): read without the lock.
    request: Arc<Scenario>,
}

#[pymethods]
impl Drive {
    /// A drive of `request` by `planner`; `horizon` (s) is how far each step plans at least,
    /// `replan` `"when_needed"` (re-optimise only when the running plan no longer holds) or
    /// `"always"`. A `sequence = "auto"` request is selected first.
    #[new]
    #[pyo3(signature = (planner, request, horizon = None, replan = "when_needed"))]
    fn new(
        py: Python<'_>,
        planner: &Planner,
        request: &Bound<'_, PyAny>,
        horizon: Option<f64>,
        replan: &str,
    ) -> PyResult<Drive> {
        let sc = Request::from_any(request)?.sc;
        let mut settings = DriveSettings::default();
        if let Some(h) = horizon {
            settings.horizon = h;
        }
        settings.replan = replan_of(replan)?;
        let inner = planner.inner.clone();
        let request = py.detach(|| driven_request(&inner, &sc))?;
        let request = Arc::new(request);
        let drive = primo::plan::drive::Drive::with_settings((*request).clone(), settings)
            .map_err(Fail::from)?;
        Ok(Drive {
            inner: Mutex::new(drive),
            planner: inner,
            request,
        })
    }

    /// One cycle at time `t` (s, the request's clock; later steps on its output interval):
    /// the executed `position`, `velocity` and `acceleration`, and the `obstacles` then (None:
    /// the request's own, their trajectories as it gives them; else a list of dicts in the
    /// scenario's `[[obstacles]]` layout, their trajectories in the same clock). Returns the
    /// step's plan and how it came about; an error only for bad input or when not even a
    /// braking plan exists.
    #[pyo3(signature = (t, position, velocity, acceleration = [0.0, 0.0], obstacles = None))]
    fn step(
        &self,
        py: Python<'_>,
        t: f64,
        position: [f64; 2],
        velocity: [f64; 2],
        acceleration: [f64; 2],
        obstacles: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Step> {
        let state = state_of(position, velocity, acceleration);
        let request = self.request.clone();
        // The lock is taken with the GIL released: a step of another thread blocks only this one.
        let world = world_of(&request, obstacles)?;
        let planner = self.planner.clone();
        let inner = &self.inner;
        let step = py.detach(|| match inner.lock() {
            Ok(mut drive) => drive.step(&planner, &state, t, &world).map_err(Fail::from),
            Err(_) => Err(poisoned()),
        })?;
        let (how, why) = match step.how {
            primo::plan::drive::Stepped::Planned => ("planned", None),
            primo::plan::drive::Stepped::Kept { why } => ("kept", Some(why)),
            primo::plan::drive::Stepped::Braking { why } => ("braking", Some(why)),
        };
        Ok(Step {
            plan: Py::new(
                py,
                Plan {
                    p: step.plan,
                    request,
                },
            )?,
            how,
            why,
        })
    }

    /// The request driven (for a selection: the chosen candidate's).
    #[getter]
    fn request(&self) -> Request {
        Request {
            sc: self.request.clone(),
            file: None,
        }
    }
}

fn poisoned() -> Fail {
    Fail::Kind(
        ErrorKind::Input,
        "the drive was stopped by a panic in an earlier step and cannot go on: make a new Drive"
            .into(),
    )
}

/// One step's result.
#[pyclass(module = "primo._primo", frozen)]
struct Step {
    /// The plan from the step's time on (its times in the request's clock).
    #[pyo3(get)]
    plan: Py<Plan>,
    /// `"planned"`, `"kept"` (the last plan goes on) or `"braking"`.
    #[pyo3(get)]
    how: &'static str,
    /// Why the step did not plan (None when it did).
    #[pyo3(get)]
    why: Option<String>,
}

#[pymethods]
impl Step {
    fn __repr__(&self) -> String {
        format!("Step(how={:?})", self.how)
    }
}

/// A whole closed-loop drive, as `primo drive` runs it.
#[pyclass(module = "primo._primo", frozen)]
struct DriveRun {
    run: primo::eval::drive::Run,
}

#[pymethods]
impl DriveRun {
    /// The executed trajectory, judged.
    #[getter]
    fn executed(&self) -> Plan {
        Plan {
            p: self.run.executed.clone(),
            request: Arc::new(self.run.request.clone()),
        }
    }

    /// Why it ended: `"goal"` or `"time"`.
    #[getter]
    fn ended(&self) -> &'static str {
        self.run.ended
    }

    /// Every cycle (`t`, `how`, `why`, `optimised`) as dicts.
    #[getter]
    fn cycles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.run.cycles))
    }

    /// The cycles' planning times, ms (wall clock).
    #[getter]
    fn cycle_ms(&self) -> Vec<f64> {
        self.run.cycles.iter().map(|c| c.ms).collect()
    }

    /// The executed trajectory at its re-planning instants (acceleration steps, jerk), as a
    /// dict; None when the plans had no fine re-sampling.
    #[getter]
    fn seams<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.run.seams))
    }

    /// A replay's deviation from the human (`mean`, `max`, m), else None.
    #[getter]
    fn deviation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &json_of(&self.run.deviation))
    }
}

/// Drives `request` in a closed loop as `primo drive` does: `hz` cycles per second, each
/// planning at least `horizon` s ahead, obstacles predicted at constant velocity
/// (`prediction="constant_velocity"`, a moving one `prediction_horizon` s ahead, default 3) or
/// by their recorded future (`"recorded"`); with `noise_position` (m) or `noise_speed` (m/s) a
/// seeded tracking disturbance.
#[pyfunction]
#[pyo3(signature = (planner, request, hz = 10.0, horizon = None, prediction = "constant_velocity", prediction_horizon = primo::eval::drive::PREDICTION_HORIZON, replan = "when_needed", noise_position = 0.0, noise_speed = 0.0, seed = 1))]
#[allow(clippy::too_many_arguments)]
fn drive(
    py: Python<'_>,
    planner: &Planner,
    request: &Bound<'_, PyAny>,
    hz: f64,
    horizon: Option<f64>,
    prediction: &str,
    prediction_horizon: f64,
    replan: &str,
    noise_position: f64,
    noise_speed: f64,
    seed: u64,
) -> PyResult<DriveRun> {
    use primo::eval::drive::{Noise, Prediction, Settings};
    for (name, v) in [
        ("noise_position", noise_position),
        ("noise_speed", noise_speed),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(input(format!("{name} = {v}: not a standard deviation (>= 0)")).into());
        }
    }
    let sc = Request::from_any(request)?.sc;
    let mut settings = Settings {
        hz,
        ..Settings::default()
    };
    if let Some(h) = horizon {
        settings.drive.horizon = h;
    }
    settings.drive.replan = replan_of(replan)?;
    settings.prediction = match prediction {
        "constant_velocity" => Prediction::ConstantVelocity,
        "recorded" => Prediction::Recorded,
        other => {
            return Err(input(format!(
                "prediction = {other:?}: expected \"constant_velocity\" or \"recorded\""
            ))
            .into())
        }
    };
    primo::eval::drive::check_prediction_horizon(prediction_horizon)
        .map_err(|why| input(format!("prediction_horizon: {why}")))?;
    settings.prediction_horizon = prediction_horizon;
    settings.noise = (noise_position > 0.0 || noise_speed > 0.0).then_some(Noise {
        seed,
        position: noise_position,
        speed: noise_speed,
    });
    settings
        .drive
        .check()
        .map_err(|why| input(format!("horizon: {why}")))?;
    let planner = planner.inner.clone();
    let run = py
        .detach(|| primo::eval::drive::drive(&planner, &sc, &settings))
        .map_err(Fail::from)?;
    Ok(DriveRun { run })
}

// ---------------------------------------------------------------------------------------------
// CommonRoad

/// Imports planning problem `problem` (None: the first) of the CommonRoad document `xml`
/// (text, as commonroad-io writes it) with the crate's CommonRoad import, the types checked
/// against `library`; `search` is `"proposals"` or `"wide"`.
#[pyfunction]
#[pyo3(signature = (xml, library, problem = None, search = "proposals", name = "<commonroad>"))]
fn import_commonroad(
    py: Python<'_>,
    xml: &str,
    library: &Library,
    problem: Option<u64>,
    search: &str,
    name: &str,
) -> PyResult<Request> {
    use primo::import::commonroad::{import_text, Search};
    let search = match search {
        "proposals" => Search::Proposals,
        "wide" => Search::Wide,
        other => {
            return Err(input(format!(
                "search = {other:?}: expected \"proposals\" or \"wide\""
            ))
            .into())
        }
    };
    let lib = library.lib.clone();
    let sc = py
        .detach(|| import_text(name, xml, None, problem, search, &lib))
        .map_err(Fail::from)?;
    Ok(Request {
        sc: Arc::new(sc),
        file: None,
    })
}

#[pymodule]
fn _primo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Library>()?;
    m.add_class::<PrimitiveType>()?;
    m.add_class::<Request>()?;
    m.add_class::<Plan>()?;
    m.add_class::<Selection>()?;
    m.add_class::<Planner>()?;
    m.add_class::<Drive>()?;
    m.add_class::<Step>()?;
    m.add_class::<DriveRun>()?;
    m.add_function(wrap_pyfunction!(drive, m)?)?;
    m.add_function(wrap_pyfunction!(import_commonroad, m)?)?;
    m.add_function(wrap_pyfunction!(_time_rust_plans, m)?)?;
    m.add("PrimoError", py.get_type::<PrimoError>())?;
    m.add("NoPlanError", py.get_type::<NoPlanError>())?;
    // Each class's kind and exit status, as class attributes.
    py.get_type::<PrimoError>().setattr("kind", py.None())?;
    py.get_type::<PrimoError>().setattr("status", py.None())?;
    py.get_type::<NoPlanError>().setattr("status", 3)?;
    for k in ErrorKind::ALL {
        let class = class_of(py, k);
        class.setattr("kind", k.name())?;
        class.setattr("status", k.status())?;
        m.add(class.name()?.to_string(), class)?;
    }
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
